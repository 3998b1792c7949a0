"""Reference fields of the paper scene, for checking a refactoring that must not change them.

    python studies/reference_fields.py          # -> studies/output/reference/paper_n{50,100}_tol1e-12.nc
    python studies/reference_fields.py --check  # compare the present code with those files

Written by the code after issue 10 ("Nothing silent"), commit named in each
file's ``source_commit`` attribute; the "Balances as modules" redesign must
reproduce them to 1e-10 (max norm relative to each field's maximum) when it
solves the same scenes with tolerance 1e-12.
"""

import argparse
import pathlib
import subprocess

import numpy as np
import xarray as xr

import fipymodel as fm

OUT = pathlib.Path(__file__).parent / "output" / "reference"
FIELDS = ("vx", "vy", "p", "J", "eta")


def largest_difference(ds: xr.Dataset, reference: xr.Dataset) -> dict[str, float]:
    """Max-norm difference of each field relative to the reference field's maximum."""
    return {f: float(np.nanmax(np.abs(ds[f].values - reference[f].values))
                     / np.nanmax(np.abs(reference[f].values))) for f in FIELDS if f in reference}


def check(ns, out_dir: pathlib.Path) -> None:
    """Print the present code's difference from the stored fields (the same
    scene at tolerance 1e-12; the criterion is 1e-10).  At the default
    tolerance old and new code are compared side by side by
    ``studies/benchmark_steady.py``."""
    for n in ns:
        reference = xr.load_dataset(out_dir / f"paper_n{n}_tol1e-12.nc")
        ds = fm.solve(fm.scene("paper", n=n, tolerance=1e-12))
        diff = largest_difference(ds, reference)
        worst = max(diff.values())
        print(f"RESULT n={n} tolerance=1e-12 iterations={ds.attrs['iterations']} "
              + " ".join(f"{k}={v:.2e}" for k, v in diff.items())
              + f" worst={worst:.2e} {'within' if worst <= 1e-10 else 'ABOVE'} 1e-10")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--n", type=int, nargs="+", default=[50, 100])
    parser.add_argument("--out-dir", type=pathlib.Path, default=OUT)
    parser.add_argument("--check", action="store_true",
                        help="compare the present code with the stored files instead of writing")
    args = parser.parse_args()
    if args.check:
        check(args.n, args.out_dir)
        return
    args.out_dir.mkdir(parents=True, exist_ok=True)
    commit = subprocess.run(["git", "rev-parse", "HEAD"], capture_output=True, text=True,
                            cwd=pathlib.Path(__file__).parent).stdout.strip() or "unknown"
    for n in args.n:
        ds = fm.solve(fm.scene("paper", n=n, tolerance=1e-12))
        keep = [v for v in ("vx", "vy", "p", "J", "eta", "mask") if v in ds]
        path = args.out_dir / f"paper_n{n}_tol1e-12.nc"
        ds[keep].assign_attrs(ds.attrs, source_commit=commit).to_netcdf(path)
        print(f"n = {n}: {ds.attrs['reason']} in {ds.attrs['iterations']} iterations, written {path}")


if __name__ == "__main__":
    main()
