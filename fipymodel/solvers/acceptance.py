"""A converged answer is a checked answer: what a steady state must meet beyond its residuals.

Before a steady solve, each balance may name why its scene has no steady state
at all (``Balance.steady_obstacle``: a closed box heated by dissipation behind
adiabatic walls); the solve then stops at once with the reason
``no-steady-state``.  After it, each balance may reject the converged state as
a spurious branch of the discrete equations (``Balance.rejects``: a crusher
whose medium flows up through its outlet against gravity and the inlet
pressure; a temperature below every boundary value although dissipation only
heats).  The steady strategy then retries from a pseudo-transient start, the
physical path from rest, and stops with ``wrong-branch`` if that ends there too.
"""

from __future__ import annotations

from fipymodel.solvers.convergence import SolverDivergedError

__all__ = ["NO_STEADY_STATE", "WRONG_BRANCH", "check_steady_state_exists", "rejection",
           "wrong_branch_error"]

#: the stop reason of a scene that has no steady state
NO_STEADY_STATE = "no-steady-state"
#: the stop reason of a converged state that is not the physical answer
WRONG_BRANCH = "wrong-branch"


def check_steady_state_exists(model) -> None:
    """Raise ``no-steady-state`` if a balance says its scene has no steady state."""
    reasons = [f"{b.name} balance: {why}" for b in model.balances
               if (why := b.steady_obstacle()) is not None]
    if reasons:
        raise SolverDivergedError(NO_STEADY_STATE, 0, {}, "change the scene as said above",
                                  "; ".join(reasons))


def rejection(model, state) -> str | None:
    """Why the balances reject ``state`` as their physical answer, or None."""
    reasons = [f"{b.name} balance: {why}" for b in model.balances
               if (why := b.rejects(state)) is not None]
    return "; ".join(reasons) or None


def wrong_branch_error(report, why: str, tried_from_rest: bool) -> SolverDivergedError:
    """The ``wrong-branch`` stop of a solve whose converged state was rejected."""
    hint = ("the pseudo-transient start from rest reached the same branch: check the scene's "
            "parameters, or run it as a transient (transient = true) to follow it"
            if tried_from_rest else
            "solve from rest: continuation = true and no first guess, or a transient run")
    return SolverDivergedError(WRONG_BRANCH, report.iterations, report.residuals, hint,
                               f"the residuals meet the tolerances but {why}")
