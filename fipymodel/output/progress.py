"""Progress of a run: a tqdm bar on a terminal, a few plain lines elsewhere.

A steady solve shows its Newton (or SIMPLE) iterations and the worst
scale-free residual, with no total: how many iterations it takes is not
known beforehand.  A transient shows the simulated time t against t_end, so
that the bar's rate and ETA are in simulated time, and the worst residual.
Output that is not a terminal (a log file, a pipe) gets a plain line at every
tenth of t_end, or every ``PLAIN_EVERY`` iterations, instead of a stream of
carriage returns.
"""

from __future__ import annotations

import sys
import time

__all__ = ["PLAIN_EVERY", "Progress"]

#: iterations between two plain lines of a steady solve
PLAIN_EVERY = 10


class Progress:
    """``progress(iteration, residuals)`` as the solvers call it; ``close()`` at the end.

    ``residuals`` may hold ``t`` (a transient's simulated time)."""

    def __init__(self, name: str, n: int, *, t_end: float | None = None, stream=None):
        self.stream = stream if stream is not None else sys.stderr
        self.t_end = t_end
        self.label = f"{name} n={n}"
        self.started = time.perf_counter()
        self.next_plain = 0.1 if t_end else 0
        self.bar = None
        isatty = getattr(self.stream, "isatty", lambda: False)
        if isatty():
            from tqdm.auto import tqdm
            self.bar = (tqdm(total=t_end, desc=self.label, unit="t", leave=False,
                             file=self.stream, bar_format="{l_bar}{bar}| t = {n:.4g}/{total:.4g} "
                             "[{elapsed}<{remaining}{postfix}]")
                        if t_end else
                        tqdm(total=None, desc=self.label, unit="it", leave=False,
                             file=self.stream))

    def __call__(self, iteration: int, residuals) -> None:
        residuals = dict(residuals)
        t = residuals.pop("t", None)
        worst = max(residuals.values()) if residuals else float("nan")
        if self.bar is not None:
            if t is not None and self.t_end:
                self.bar.update(min(t, self.t_end) - self.bar.n)
            else:
                self.bar.update(1)
            self.bar.set_postfix({"step" if t is not None else "it": iteration,
                                  "worst": f"{worst:.1e}"})
            return
        if t is not None and self.t_end:
            if t / self.t_end + 1e-12 < self.next_plain:
                return
            self.next_plain = min(1.0, (int(t / self.t_end * 10 + 1e-9) + 1) / 10)
            where = f"t = {t:.4g} of {self.t_end:g} ({100 * t / self.t_end:.0f} %), step {iteration}"
        else:
            if iteration < self.next_plain:
                return
            self.next_plain = iteration + PLAIN_EVERY
            where = f"iteration {iteration}"
        print(f"{self.label}: {where}, worst residual {worst:.1e}, "
              f"{time.perf_counter() - self.started:.1f} s", file=self.stream, flush=True)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()
