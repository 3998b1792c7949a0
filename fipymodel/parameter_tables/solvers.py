"""The parameters of the solvers: the linear backend, SIMPLE(C), the steady solve and
the time march."""

from __future__ import annotations

from fipymodel.geometry.memory import AUTO_ITERATIVE_FRACTION
from fipymodel.parameter import FLOATS, choice, number, switch, used_by

__all__ = ["LINEAR_SOLVER", "RELAX_PRESSURE", "RELAX_VELOCITY", "SIMPLE_PARAMETERS", "SOLVER",
           "STEADY_PARAMETERS", "TRANSIENT_PARAMETERS", "VARIANTS"]

#: the backend parameter (a scene's ``linear_solver``; ``DirectSolver(backend=...)``)
LINEAR_SOLVER = choice("linear_solver", ("auto", "superlu", "pardiso", "iterative"), "auto",
                       "linear solver of the coupled solver: sparse direct (superlu, pardiso) or "
                       "GMRES with AMG (iterative; not a closed domain); auto: superlu, or "
                       "iterative above 100,000 cells or where the direct path's memory "
                       "estimate exceeds "
                       f"{100 * AUTO_ITERATIVE_FRACTION:.0f} % of the machine's",
                       used_by="newton")

#: the values of the steady ``solver`` parameter that are SIMPLE sweeps
VARIANTS = ("simplec", "simple")
RELAX_VELOCITY = number("relax_velocity", float, 0.9, 0.0, 0.999, "SIMPLE velocity relaxation",
                        low_open=True, used_by="simple")
RELAX_PRESSURE = number("relax_pressure", float, 0.2, 0.0, 1.0, "SIMPLE pressure relaxation",
                        low_open=True, used_by="simple")
#: the relaxation factors (scene parameters)
SIMPLE_PARAMETERS = (RELAX_VELOCITY, RELAX_PRESSURE)

#: the steady solver: the block-Newton solver or SIMPLE(C) sweeps
SOLVER = choice("solver", ("coupled",) + VARIANTS, "coupled", "steady solver", used_by="solver")
#: the steady solve's parameters: the solver and its stop, then the Newton
#: solver's options (the backend, which ``solvers/linear.py`` checks)
STEADY_PARAMETERS = (
    SOLVER,
    number("tolerance", float, 1e-8, 0.0, 0.1, "relative residual tolerance", low_open=True,
           used_by="solver"),
    number("max_iterations", int, 200, 1, 10**7, "iteration limit of the steady solver",
           used_by="solver"),
    LINEAR_SOLVER,
    choice("jacobian", ("auto", "full", "compact"), "auto",
           "Newton Jacobian of the coupled solver: full Rhie-Chow flux, or its 5-point "
           "pressure part only (less LU memory, more iterations, same answer); auto: "
           "compact above 300,000 flow unknowns (n > ~330) on the direct path", used_by="newton"),
    switch("continuation", True,
           "retry a coupled steady solve that diverged from a cold start from a "
           "pseudo-transient start (implicit-Euler steps of growing dt)", used_by="newton"),
    switch("grid_sequencing", True, "start the coupled solver from coarser-grid solutions",
           used_by="newton"),
    choice("thermal_branch", ("check", "off"), "check",
           "name the steady branch of a scene with a thermal fold (lower or upper: one "
           "factorisation of the Newton Jacobian), or off: skip that check", used_by="solver"))

#: the time march's parameters
TRANSIENT_PARAMETERS = used_by(
    "transient",
    switch("transient", False, "march in time instead of solving the steady state"),
    number("dt", float, 0.001, 0.0, 1e6, "(initial) time step", low_open=True),
    number("t_end", float, 105.0, 0.0, 1e9, "final time of a transient run", low_open=True),
    switch("adaptive_dt", True, "grow dt while the fields settle"),
    number("time_tolerance", float, None, 0.0, 1.0,
           "local time error per step: dt from implicit Euler's error estimate, a step above "
           "it retried (needs adaptive_dt); none: dt doubles while steps converge easily",
           low_open=True, optional=True),
    number("dt_max", float, 10.0, 0.0, 1e9, "largest adaptive time step (>= dt)", low_open=True),
    choice("initial", ("empty", "filled"), "empty",
           "initial state: v = 0 and J = 0 (empty) or J = J0"),
    number("snapshots", FLOATS, (), 0.0, 1e9,
           "times at which the fields are kept, each <= t_end (none: t_end only; "
           "--set snapshots=0.1,1,105)", low_open=True),
    number("max_steps", int, 100_000, 1, 10**9,
           "most time steps a transient may take: a fixed-step run of more (t_end / dt) is "
           "refused before it starts, an adaptive one stops with 'max-steps' at it or when "
           "its last max_steps/100 steps' mean dt would need more"))
