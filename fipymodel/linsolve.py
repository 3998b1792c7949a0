"""Sparse direct solves of the coupled systems, with their timing.

The velocity-pressure Jacobian is a saddle-point matrix whose continuity rows
are O(h) smaller than the momentum rows; SuperLU's fill-reducing ordering
and threshold pivoting behave far better once those rows are scaled to O(1)
(FIPY_NOTES.md: 4 s instead of minutes at n = 200).  The ordering and pivot
threshold are parameters so the benchmark can compare them.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

__all__ = ["DirectSolver", "LinearSolveError"]


class LinearSolveError(RuntimeError):
    """The factorisation or the solve failed (singular or non-finite)."""


@dataclass
class DirectSolver:
    """SuperLU with a chosen column ordering and pivot threshold.

    ``reuse=True`` keeps the last factorisation and re-solves with it while
    ``refactor()`` is not called (for frozen matrices, e.g. Stokes SIMPLE).
    """

    permc_spec: str = "MMD_AT_PLUS_A"
    diag_pivot_thresh: float = 0.01
    factor_time: float = 0.0
    solve_time: float = 0.0
    factorizations: int = 0
    solves: int = 0
    _lu: object = field(default=None, repr=False)

    def factorize(self, A: sp.spmatrix):
        t = time.perf_counter()
        try:
            self._lu = spla.splu(sp.csc_matrix(A), permc_spec=self.permc_spec,
                                 diag_pivot_thresh=self.diag_pivot_thresh,
                                 options={"SymmetricMode": self.diag_pivot_thresh < 1})
        except RuntimeError as exc:          # "Factor is exactly singular"
            raise LinearSolveError(f"sparse LU failed: {exc}") from exc
        finally:
            self.factor_time += time.perf_counter() - t
        self.factorizations += 1
        return self._lu

    def solve(self, b: np.ndarray, A: sp.spmatrix | None = None) -> np.ndarray:
        """Solve with a new factorisation of ``A`` (or the kept one)."""
        if A is not None:
            self.factorize(A)
        if self._lu is None:
            raise LinearSolveError("no factorisation to solve with")
        t = time.perf_counter()
        x = self._lu.solve(np.asarray(b, dtype=float))
        self.solve_time += time.perf_counter() - t
        self.solves += 1
        if not np.all(np.isfinite(x)):
            raise LinearSolveError("the linear solve returned non-finite values")
        return x

    def stats(self) -> dict:
        return {"factorizations": self.factorizations, "solves": self.solves,
                "factor_time_s": self.factor_time, "solve_time_s": self.solve_time}
