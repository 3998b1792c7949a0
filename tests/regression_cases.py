"""The stored regression set: a few small results compared field by field.

Regenerate (only on purpose, with the reason in the commit message)::

    python tests/regression_cases.py        # rewrites tests/data/regression/*.nc

``tests/test_regression.py`` solves the same scenes and compares every field
with the stored one.  The scenes are solved to a relative residual of 1e-10,
so two codes that reach the same discrete answer agree to about 1e-8 of each
field's scale (measured between solver paths: 1e-8); the comparison allows
1e-6, far below any change of the discretisation (a different grid rule, law
or boundary condition moves the fields by 1e-3 or more).
"""

from __future__ import annotations

import pathlib

import fipymodel as fm

DATA = pathlib.Path(__file__).parent / "data" / "regression"

#: relative tolerance of the field comparison (see the module docstring)
RTOL = 1e-6

#: name -> scene; small grids, valid for the funnel (n a multiple of 10)
CASES = {
    "paper_n20": dict(name="paper", n=20),
    "paper_n30_literal": dict(name="paper", n=30, grinding="literal"),
    "cavity_n20": dict(name="cavity", n=20),
    "funnel_newtonian_n20": dict(name="funnel-newtonian", n=20),
    "channel_n20_inertia": dict(name="channel", n=20, p0=1.0, inertia=True),
    "startup_n20": dict(name="paper-startup", n=20, t_end=0.1, snapshots=(0.01, 0.1)),
}

FIELDS = ("vx", "vy", "p", "J", "eta")
NUMBERS = ("outflow_rate", "inflow_rate", "max_p", "min_p")


def case_scene(name: str) -> fm.Scene:
    spec = dict(CASES[name])
    return fm.scene(spec.pop("name"), tolerance=1e-10, **spec)


def main() -> None:
    DATA.mkdir(parents=True, exist_ok=True)
    for name in CASES:
        ds = fm.solve(case_scene(name))
        keep = [v for v in (*FIELDS, "mask") if v in ds]
        ds[keep].assign_attrs({k: ds.attrs[k] for k in NUMBERS}).to_netcdf(DATA / f"{name}.nc")
        print(f"{name}: {ds.attrs['reason']}, written {DATA / (name + '.nc')}")


if __name__ == "__main__":
    main()
