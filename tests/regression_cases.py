"""The stored regression set: a few small results compared field by field.

Regenerate (only on purpose, with the reason in the commit message)::

    python tests/regression_cases.py             # rewrites tests/data/regression/*.nc
    python tests/regression_cases.py NAME ...    # rewrites only the cases named

``tests/test_regression.py`` solves the same scenes and compares every field
with the stored one.  The scenes are solved to a relative residual of 1e-10,
so two codes that reach the same discrete answer agree to about 1e-8 of each
field's scale (measured between solver paths: 1e-8); the comparison allows
1e-6, far below any change of the discretisation (a different grid rule, law
or boundary condition moves the fields by 1e-3 or more).

Why each case is there (the bug class it holds; "moves" = measured relative
max change of a field when the bug is planted, against the 1e-6 allowed):

- ``paper_n20``, ``paper_n30_literal``: the paper funnel (exponential
  viscosity, grinding, inertia; the literal grinding law).
- ``cavity_n20``: a moving lid, a closed box (pressure level), Re = 100.
- ``funnel_newtonian_n20``: the stair-stepped funnel walls at constant eta
  (the Laplacian form's outlet).
- ``channel_n20_inertia``: an inlet pressure p0 and the convective terms in a
  straight channel.
- ``startup_n20``: the transient flow and grinding from the empty crusher.
- ``paper_micropolar_n20``: the spin balance (``balances/spin.py``) on the
  funnel, steady.  The sign of the vortex coupling: flipping kappa curl v in
  the spin rows, or kappa rot omega in the momentum rows, moves vy by 8 %
  and omega by 195 % (resp. 7 %); leaving out the convective spin inertia
  (s = 0) moves omega by 1.4e-3.
- ``paper_thermal_n20``: the energy balance (``balances/energy.py``) on the
  funnel, steady: the dissipation source Ec Phi (halved: T moves by 50 %,
  vy by 2.8e-4 through eta exp(-beta T)) and the thermal wall conditions
  (adiabatic walls move T by 64 %); beta = 1 is weak here (beta T < 2e-3:
  beta = 0 moves vy by 5.6e-4) and the next case holds it.
- ``channel_thermal_transient_n20``: channel-thermal, beta = 1, Ec = 0.5
  (Lambda = 0.46 of the fold, the lower branch), transient from the filled
  channel to t = 2 and 20 (steady T = 0.26 is not reached: max T 0.058 and
  0.214): dT/dt (the time term halved moves vy by 2.5 %, T by 26 %) and the
  two-way coupling of T and the flow (the dissipation halved moves vy by 7 %).
- ``startup_micropolar_n20``: the startup with the paper-micropolar
  constants to t = 0.01 and 0.02: the transient spin balance, s J d omega/dt
  (its time term halved moves omega by 2.4e-5, only omega: it is compared as
  well), and the vortex coupling during the startup (either sign flipped:
  vy moves 0.5-1.3 %).

A case takes 0.2-4 s (measured in the default run, two cores shared).
"""

from __future__ import annotations

import pathlib

import fipymodel as fm

DATA = pathlib.Path(__file__).parent / "data" / "regression"

#: relative tolerance of the field comparison (see the module docstring)
RTOL = 1e-6

#: the paper scene's micropolar constants (scene "paper-micropolar")
MICROPOLAR = dict(kappa=0.01, gamma=9e-6, s=4e-6)

#: name -> scene; small grids, valid for the funnel (n a multiple of 10)
CASES = {
    "paper_n20": dict(name="paper", n=20),
    "paper_n30_literal": dict(name="paper", n=30, grinding="literal"),
    "cavity_n20": dict(name="cavity", n=20),
    "funnel_newtonian_n20": dict(name="funnel-newtonian", n=20),
    "channel_n20_inertia": dict(name="channel", n=20, p0=1.0, inertia=True),
    "startup_n20": dict(name="paper-startup", n=20, t_end=0.1, snapshots=(0.01, 0.1)),
    "paper_micropolar_n20": dict(name="paper-micropolar", n=20),
    "paper_thermal_n20": dict(name="paper-thermal", n=20),
    "channel_thermal_transient_n20": dict(name="channel-thermal", n=20, beta=1.0, Ec=0.5,
                                          transient=True, initial="filled", t_end=20.0,
                                          dt=1.0, snapshots=(2.0, 20.0)),
    "startup_micropolar_n20": dict(name="paper-startup", n=20, t_end=0.02,
                                   snapshots=(0.01, 0.02), **MICROPOLAR),
}

#: the fields compared where the case has them (omega: spin balance; T, Phi: energy balance)
FIELDS = ("vx", "vy", "p", "J", "eta", "omega", "T", "Phi")
#: the flow's headline numbers, in every case
NUMBERS = ("outflow_rate", "inflow_rate", "max_p", "min_p")
#: the energy balance's headline numbers, in the cases with energy = true
THERMAL_NUMBERS = ("max_T", "outlet_mean_T", "dissipated_power")


def case_scene(name: str) -> fm.Scene:
    spec = dict(CASES[name])
    return fm.scene(spec.pop("name"), tolerance=1e-10, **spec)


def main(names: list[str] | None = None) -> None:
    """Solve and write the cases ``names`` (default: every case)."""
    DATA.mkdir(parents=True, exist_ok=True)
    for name in names or list(CASES):
        ds = fm.solve(case_scene(name))
        keep = [v for v in (*FIELDS, "mask") if v in ds]
        numbers = [k for k in (*NUMBERS, *THERMAL_NUMBERS) if k in ds.attrs]
        ds[keep].assign_attrs({k: ds.attrs[k] for k in numbers}).to_netcdf(DATA / f"{name}.nc")
        print(f"{name}: {ds.attrs['reason']}, written {DATA / (name + '.nc')}")


if __name__ == "__main__":
    import sys
    unknown = [a for a in sys.argv[1:] if a not in CASES]
    if unknown:
        sys.exit(f"unknown case(s) {', '.join(unknown)}; cases: {', '.join(CASES)}")
    main(sys.argv[1:])
