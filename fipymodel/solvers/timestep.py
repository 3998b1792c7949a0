"""One time-step controller for the transient and the pseudo-transient start.

Switched evolution relaxation: after a step that converged in at most
``easy`` Newton iterations (and was not cut short to land on a snapshot
time) dt grows by ``growth`` up to ``dt_max``; after a failed step it
shrinks by ``shrink``, and below ``min_dt`` the march gives up.
"""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["StepController"]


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
