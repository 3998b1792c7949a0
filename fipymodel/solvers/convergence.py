"""Stop criteria, divergence detection and named convergence reasons.

Every solve ends with a reason (in the spirit of PETSc's
``SNESConvergedReason``):

``converged``              every residual below its tolerance (for the coupled
                           solver: with no J projected in the last step)
``max-iterations``         the iteration limit came first
``stagnated``              the residuals sit at round-off, above a tolerance
                           that double precision cannot reach
``diverged-nan``           a residual or a law became NaN/inf
``diverged-growth``        the worst residual grew by ``growth_limit``
``diverged-stalled``       a Newton solve's worst residual has not fallen to half
                           its best for ``stall_window`` iterations (stuck far from
                           any solution: a cold start is retried from a
                           pseudo-transient start)
``diverged-linear-solve``  a singular or non-finite linear system
``diverged-law``           a user production law returned NaN/inf for finite J, p
``diverged-bounds``        the residuals fell below the tolerances only for a J
                           projected onto its bounds (coupled solver)
``diverged-time-step``     a transient step failed down to the smallest dt
``diverged-continuation``  the pseudo-transient start failed

Any reason but ``converged`` raises :class:`SolverDivergedError` (its
subclass :class:`SolverNotConvergedError` for ``max-iterations`` and
``stagnated``), which carries the reason, the iteration, the last residuals
and a hint; a solve never hands back a silently wrong field.
"""

from __future__ import annotations

import dataclasses
import logging
import math
import time
from dataclasses import dataclass, field

import numpy as np

__all__ = ["Tolerances", "Monitor", "SolverDivergedError", "SolverNotConvergedError",
           "SolverStagnatedError", "STAGNATION_LEVEL", "law_stop"]

log = logging.getLogger("fipymodel")

#: worst scale-free residual below which a stalled iteration is round-off:
#: evaluating r = A x - b rounds each entry by about eps (|A||x| + |b|), and
#: the scale-free norm of that rounding measured 0.3-0.6 eps (paper, stiff
#: sink and eta*/eta0 = 1e6 scenes, n = 20-50); 100 eps = 2.2e-14 leaves room
#: for the linear solves' error and lies 10^6 below the default tolerance
STAGNATION_LEVEL = 100 * float(np.finfo(float).eps)


#: the residual tolerances of :class:`Tolerances`
RESIDUAL_FIELDS = ("momentum", "continuity", "microinertia", "others")


@dataclass(frozen=True)
class Tolerances:
    """Relative residual tolerances and iteration limits of a steady solve.

    Residuals are scale-free (see ``FlowDiscretization.residuals``): 1e-8 on
    continuity means the net outflow of each cell is 1e-8 of its face fluxes.
    """

    momentum: float = 1e-8
    continuity: float = 1e-8
    microinertia: float = 1e-8
    #: the tolerance of every other balance's residual
    others: float = 1e-8
    max_iterations: int = 200
    #: a residual this many times larger than its smallest value so far
    #: (at least 1e-6) is divergence
    growth_limit: float = 1e4

    def __post_init__(self):
        for name in RESIDUAL_FIELDS:
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and 0 < value < 1):
                raise ValueError(f"tolerance {name}={value!r} must lie in (0, 1)")
        if not (isinstance(self.max_iterations, int) and self.max_iterations >= 1):
            raise ValueError(f"max_iterations={self.max_iterations!r} must be a positive integer")


    def for_residuals(self, names) -> dict[str, float]:
        """The tolerance of each residual by name."""
        return {name: getattr(self, name, self.others) for name in names}

    def at_least(self, value: float) -> "Tolerances":
        """These limits with every residual tolerance raised to at least ``value``."""
        return dataclasses.replace(self, **{name: max(getattr(self, name), value)
                                            for name in RESIDUAL_FIELDS})

    @classmethod
    def uniform(cls, value: float, max_iterations: int) -> "Tolerances":
        """The same tolerance on every residual."""
        return cls(**{name: value for name in RESIDUAL_FIELDS}, max_iterations=max_iterations)


class SolverDivergedError(RuntimeError):
    """The solve diverged: what, when, the last residuals, and a hint."""

    def __init__(self, reason: str, iteration: int, residuals: dict, hint: str, detail: str = ""):
        self.reason = reason
        self.iteration = iteration
        self.residuals = dict(residuals)
        self.hint = hint
        res = ", ".join(f"{k}={v:.3e}" for k, v in self.residuals.items())
        text = f"{reason} at iteration {iteration}"
        if detail:
            text += f": {detail}"
        text += (f" (last residuals: {res})" if res else "") + f". Hint: {hint}"
        super().__init__(text)


class SolverNotConvergedError(SolverDivergedError):
    """The iteration stopped before the tolerances without diverging
    (``max-iterations`` or ``stagnated``)."""


class SolverStagnatedError(SolverNotConvergedError):
    """The residuals stopped falling at round-off, above the tolerance."""


@dataclass
class Monitor:
    """Watch residuals; decide converged / diverged; log at a cadence.

    ``check(iteration, residuals)`` returns True when every residual is below
    its tolerance, raises :class:`SolverDivergedError` on NaN/inf or on growth
    by ``growth_limit`` over the best value seen (best values below
    ``growth_floor`` count as the floor: the scale-free residuals lie in
    [0, 1], so a rise from 1e-12 to 1e-5 is a perturbation, not divergence),
    raises :class:`SolverStagnatedError` when the worst residual has stayed
    below ``stagnation_level`` for ``stagnation_window`` iterations without
    halving (a tolerance below round-off), and otherwise returns False.
    """

    tolerances: dict
    growth_limit: float = 1e4
    growth_floor: float = 1e-6
    max_iterations: int = 200
    label: str = "solve"
    hint: str = "lower the relaxation factors or use a smaller time step"
    log_every: float = 2.0
    stagnation_level: float = STAGNATION_LEVEL
    #: Newton gains orders of magnitude per iteration; SIMPLE needs tens of sweeps
    stagnation_window: int = 5
    #: iterations without the worst residual falling to half its best before them
    #: that stop the solve as ``diverged-stalled`` (None: never; Newton's solves)
    stall_window: int | None = None
    progress: object = None
    history: list = field(default_factory=list)
    reason: str = "running"

    def __post_init__(self):
        self._best = {}
        self._t0 = time.perf_counter()
        self._last_log = self._t0

    def check(self, iteration: int, residuals: dict) -> bool:
        self.history.append(dict(residuals))
        for name, value in residuals.items():
            if not math.isfinite(value):
                self.reason = "diverged-nan"
                raise SolverDivergedError(self.reason, iteration, residuals, self.hint,
                                          f"the {name} residual is {value}")
        # growth is judged on the worst residual: one equation converged to
        # 1e-9 while another is still O(1) may legitimately rise again
        worst_name = max(residuals, key=residuals.get) if residuals else None
        worst = residuals[worst_name] if residuals else 0.0
        best = self._best.get("worst")
        if best is not None and worst > self.growth_limit * max(best, self.growth_floor):
            self.reason = "diverged-growth"
            raise SolverDivergedError(
                self.reason, iteration, residuals, self.hint,
                f"the worst residual ({worst_name}) grew from {best:.3e} to {worst:.3e}")
        if worst > 0:                          # an exactly zero start says nothing
            self._best["worst"] = worst if best is None else min(best, worst)
        converged = all(residuals[k] <= tol for k, tol in self.tolerances.items() if k in residuals)
        now = time.perf_counter()
        if converged or now - self._last_log >= self.log_every or iteration == 0:
            self._last_log = now
            res = " ".join(f"{k}={v:.2e}" for k, v in residuals.items())
            log.info("%s it %d: %s (%.1f s)", self.label, iteration, res, now - self._t0)
        if self.progress is not None:
            self.progress(iteration, residuals)
        if converged:
            self.reason = "converged"
        else:
            self._check_stagnation(iteration, residuals)
            self._check_stall(iteration, residuals)
        return converged

    def _check_stall(self, iteration: int, residuals: dict):
        k = self.stall_window
        if k is None or len(self.history) <= k:
            return
        worst = [max(h.values(), default=0.0) for h in self.history]
        before, recent = min(worst[:-k]), min(worst[-k:])
        if before > 0 and recent > 0.5 * before:
            self.reason = "diverged-stalled"
            raise SolverDivergedError(
                self.reason, iteration, residuals,
                "the iteration is stuck far from a solution: a pseudo-transient start "
                "(continuation = true, the default, retries a cold start so), or check "
                "the scene",
                f"the worst residual has not fallen below {0.5 * before:.2e}, half its best "
                f"before, in {k} iterations (best since: {recent:.2e})")

    def _check_stagnation(self, iteration: int, residuals: dict):
        k = self.stagnation_window
        worst = [max(h.values(), default=0.0) for h in self.history[-(k + 1):]]
        if len(worst) <= k or max(worst) >= self.stagnation_level:
            return
        if min(worst[1:]) > 0.5 * worst[0]:
            self.reason = "stagnated"
            unmet = {name: tol for name, tol in self.tolerances.items()
                     if name in residuals and residuals[name] > tol}
            raise SolverStagnatedError(
                self.reason, iteration, residuals,
                f"use a tolerance above {10 * min(worst):.0e}: double precision does not "
                "reach the requested one for these residuals",
                f"the worst residual stayed between {min(worst):.1e} and {max(worst):.1e} "
                f"(round-off, below {self.stagnation_level:.1e}) for {k} iterations without "
                f"halving; tolerances not met: {unmet}")

    def veto(self, iteration: int, why: str):
        """Undo a ``converged`` verdict that the caller knows to be wrong."""
        self.reason = "running"
        log.info("%s it %d: residuals below tolerance, but %s", self.label, iteration, why)

    def not_converged(self, iteration: int, residuals: dict, strict: bool = True,
                      detail: str = ""):
        """Record (and with ``strict`` raise) ``max-iterations``; ``detail`` is appended."""
        self.reason = "max-iterations"
        if strict:
            raise SolverNotConvergedError(
                self.reason, iteration, residuals,
                "raise max_iterations, loosen the tolerances, or check the scene "
                "(a steady laminar solution may not exist at this viscosity)",
                f"{self.max_iterations} iterations without reaching the tolerances "
                f"{self.tolerances}{detail}")



def law_stop(error: Exception, iteration: int, residuals: dict) -> SolverDivergedError:
    """The named stop (``diverged-law``) of a solve whose user law returned NaN/inf."""
    return SolverDivergedError("diverged-law", iteration, residuals,
                               f"fix the law {error.law_name!r}: it must be finite wherever "
                               "its arguments are", str(error))
