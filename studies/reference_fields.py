"""Reference fields of the paper scene, for checking a refactoring that must not change them.

    python studies/reference_fields.py      # -> studies/output/reference/paper_n{50,100}_tol1e-12.nc

Written by the code after issue 10 ("Nothing silent"), commit named in each
file's ``source_commit`` attribute; the "Balances as modules" redesign must
reproduce them to 1e-10 (max norm relative to each field's maximum) when it
solves the same scenes with tolerance 1e-12.
"""

import argparse
import pathlib
import subprocess

import fipymodel as fm

OUT = pathlib.Path(__file__).parent / "output" / "reference"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--n", type=int, nargs="+", default=[50, 100])
    parser.add_argument("--out-dir", type=pathlib.Path, default=OUT)
    args = parser.parse_args()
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
