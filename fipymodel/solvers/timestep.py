"""One time-step controller for the transient and the pseudo-transient start.

Switched evolution relaxation: after a step that converged in at most
``easy`` Newton iterations (and was not cut short to land on a snapshot
time) dt grows by ``growth`` up to ``dt_max``; after a failed step it
shrinks by ``shrink``, and below ``min_dt`` the march gives up.

With a ``time_tolerance`` the transient takes :class:`ErrorController`
instead: dt from backward Euler's local-error estimate (:func:`local_error`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["ErrorController", "StepController", "local_error"]


@dataclass
class StepController:
    dt: float
    dt_max: float
    min_dt: float = 1e-9
    adaptive: bool = True
    growth: float = 2.0
    shrink: float = 0.25
    easy: int = 5

    def step_to(self, t: float, target: float) -> float:
        """The next step from ``t``: dt, cut to land on ``target``."""
        return min(self.dt, target - t)

    def failed(self, step: float) -> bool:
        """Shrink dt after a failed ``step``; False when it may not (not adaptive,
        or the new dt would fall below ``min_dt``)."""
        new = step * self.shrink
        if not self.adaptive or new < self.min_dt:
            return False
        self.dt = new
        return True

    def accepted(self, step: float, iterations: int) -> None:
        """Grow dt after an easy full-length step."""
        if self.adaptive and iterations <= self.easy and step >= self.dt * (1 - 1e-12):
            self.dt = min(self.dt * self.growth, self.dt_max)


#: the error controller's factors: dt_next = dt min(MAX_GROWTH, max(MIN_SHRINK, SAFETY norm^(-1/2)))
SAFETY, MAX_GROWTH, MIN_SHRINK = 0.9, 2.0, 0.2
#: the smallest field scale of the error norm (a field at rest: an absolute error)
FLOOR = 1e-8


def local_error(older: dict, old: dict, new: dict, dt_prev: float, dt: float) -> float:
    """The scaled local-error estimate of one backward-Euler step from ``old`` to ``new``.

    Against the linear predictor x^P = x_n + dt (x_n - x_{n-1}) / dt_prev (from
    ``older`` = x_{n-1}, ``old`` = x_n), err = dt / (dt + dt_prev) (x_{n+1} - x^P),
    the size dt^2/2 |x''| of the step's local error to leading order
    (x_{n+1} - x^P = dt (dt + dt_prev)/2 x'' for values on a smooth curve);
    returned as max over the fields f of max_i |err_i| / s_f,
    s_f = max(max_i |x_{n+1,i}|, FLOOR): each field's error relative to its own
    size (J grows from 0 to J0 = 20 while the velocities stay below 1; a field
    at rest is measured absolutely).  Chosen over step doubling: no extra
    solves (step doubling costs two more Newton solves per step).  Nor does
    step doubling check the first step: from the empty crusher vx and J grow
    like t^2, and step doubling puts a first step's relative error at 2/3
    whatever its dt (measured on paper-startup, n = 10, dt = 1e-3 ... 1e-7).
    """
    worst = 0.0
    for name, x in new.items():
        predicted = old[name] + (dt / dt_prev) * (old[name] - older[name])
        err = (dt / (dt + dt_prev)) * (x - predicted)
        scale = max(float(np.max(np.abs(x), initial=0.0)), FLOOR)
        value = float(np.max(np.abs(err), initial=0.0)) / scale
        if not np.isfinite(value):
            return np.inf                         # a NaN or overflow: reject
        worst = max(worst, value)
    return worst


@dataclass
class ErrorController:
    """dt from the local-error estimate (``time_tolerance``): a step whose
    ``norm = estimate / tolerance`` exceeds 1 is rejected and retried with
    dt max(MIN_SHRINK, SAFETY norm^(-1/2)); an accepted one sets the next dt to
    dt min(MAX_GROWTH, max(MIN_SHRINK, SAFETY norm^(-1/2))), at most ``dt_max``.
    A step cut to land on a snapshot may be followed by the dt planned before it.
    A step without an estimate (no history) keeps dt; a failed Newton solve
    shrinks it by ``shrink``."""

    dt: float
    dt_max: float
    tolerance: float
    min_dt: float = 1e-9
    shrink: float = 0.25

    def step_to(self, t: float, target: float) -> float:
        """dt, or the rest to ``target`` when it is shorter; half the rest when it
        is between dt and 2 dt (no sliver of a step before a snapshot)."""
        rest = target - t
        if rest <= self.dt:
            return rest
        return rest / 2 if rest < 2 * self.dt else self.dt

    def failed(self, step: float) -> bool:
        """Shrink dt after a failed Newton solve; False below ``min_dt``."""
        new = step * self.shrink
        if new < self.min_dt:
            return False
        self.dt = new
        return True

    def judge(self, step: float, estimate: float) -> bool:
        """Accept (True) or reject ``step`` by its ``estimate`` (NaN: none), and set dt."""
        if not np.isfinite(estimate):
            if np.isnan(estimate):
                return True                       # no history: dt as planned
            self.dt = step * MIN_SHRINK
            return False
        norm = estimate / self.tolerance
        factor = SAFETY / np.sqrt(norm) if norm > 0 else np.inf
        if norm > 1.0:
            self.dt = step * max(MIN_SHRINK, factor)
            return False
        cut = step < self.dt * (1 - 1e-12)
        ceiling = max(step * MAX_GROWTH, self.dt if cut else 0.0)
        self.dt = min(max(step * MIN_SHRINK, min(step * factor, ceiling)), self.dt_max)
        return True
