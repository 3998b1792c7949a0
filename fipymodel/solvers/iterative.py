"""The iterative path: GMRES with a block preconditioner, for grids the direct path cannot hold.

The Newton system (``newton_system.py``) with ``u = (vx, vy)``, pressure
``p`` and the other balances' unknowns ``y`` (J ...)::

    [ Kuu Kup  Bu ] [du]   [r_u]
    [ Kpu Kpp  Bp ] [dp] = [r_p]
    [ Cu  Cp   A  ] [dy]   [r_y]

is solved by right-preconditioned GMRES (``krylov.py``) with the block
triangular preconditioner

    p  = S^-1 r_p,                 S = Kpp + W + diag(W),  W = -Kpu diag(Kuu)^-1 Kup
    vx = Kxx^-1 (r_x - Kxp p)
    vy = Kyy^-1 (r_y - Kyp p - Kyx vx)
    y  = A^-1 (r_y - C [u; p])

where ``Kxx^-1``, ``Kyy^-1``, ``S^-1`` are one V-cycle of smoothed-aggregation
AMG (pyamg, nonsymmetric) each and ``A^-1`` a sparse LU of each transported
balance's block, forward Gauss-Seidel over the balances
(``linear.BalanceGaussSeidel``).  ``Kpp + W`` is SIMPLE's Schur
complement; it is right for rough pressure modes but too small by ``O(1/h^2)``
for smooth ones, where the Schur complement of a viscous flow is the
viscosity-weighted mass matrix ``V / (h eta)`` (``div (eta lap)^-1 grad =
1/eta``); ``diag(W)`` has that scale and is added.  Measured on the paper
scene (the last Newton system; studies/benchmark_iterative.py for whole runs):

- Schur complement, n = 50, exact inner solves, flow block to 1e-8: the
  preconditioned Schur complement's eigenvalues lie in [0.91, 480] with
  SIMPLE's S (91 GMRES iterations), in [0.78, 3.5] with ``diag(W)`` added
  (28); weights 1, 2, 4 on ``diag(W)``: 52, 53, 77 iterations (whole system
  to 1e-10 with AMG; n = 100: 59, 62, 72).
- velocity AMG, flow block to 1e-8, n = 50 / 100: smoothed aggregation of
  vx and vy apart 31 / 36 iterations, of the coupled 2x2 velocity block 94 /
  193, air 33 / 37 (3-10x the setup time), Ruge-Stuben 40 / 62.
- whole system with J to 1e-10 in a run, n = 50 / 100 / 150: 45 / 53 / 60
  iterations (LU instead of the V-cycles at n = 100: 59 against 62, weight
  2: the V-cycles lose almost nothing; the Schur approximation sets the count).

The preconditioner is rebuilt at each Newton iteration: reusing the first
one saved its setup (0.4 of 6 s at n = 100) but cost 2-3 more iterations
per system.

A closed domain's mean-pressure multiplier has no block here: refused.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from fipymodel.solvers.krylov import KrylovResult, gmres
from fipymodel.solvers.linear import (LARGE_SYSTEM, BalanceGaussSeidel, DirectSolver,
                                      LinearSolveError, fix_mmap_threshold)
from fipymodel.solvers.report import LinearWork

__all__ = ["BlockPreconditioner", "CLOSED_DOMAIN", "IterativeSolver", "KrylovSolveError"]

#: GMRES restart length (the basis holds RESTART + 1 vectors: 1.1 GB at n = 800
#: with J) and iteration limit; the paper scene needs 10-61 iterations per
#: correction at n = 50 ... 150
RESTART, MAX_ITERATIONS = 60, 600
#: the refusal of a closed domain (``linear_strategy.make_strategy``, ``IterativeStrategy``)
CLOSED_DOMAIN = ("linear_solver='iterative' cannot solve a closed domain (domain='cavity'): "
                 "its mean-pressure multiplier has no preconditioner block; use "
                 "linear_solver='auto', 'superlu' or 'pardiso'")
#: GMRES's relative tolerance when the caller gives none (newton_system.ETA_MIN)
DEFAULT_RTOL = 1e-10


class KrylovSolveError(LinearSolveError):
    """GMRES stopped without reaching its tolerance; ``reason`` is GMRES's (``krylov.py``)."""

    def __init__(self, result: KrylovResult, rtol: float):
        self.reason = result.reason
        super().__init__(f"GMRES stopped ({result.reason}) after {result.iterations} iterations "
                         f"at relative residual {result.residual:.3g}, asked {rtol:.3g}")


def _v_cycle(M: sp.spmatrix):
    """One smoothed-aggregation V-cycle for ``M`` (a fixed linear operator)."""
    import pyamg
    # "local" weighting of the prolongation smoother: no spectral-radius estimate
    # (Arnoldi on each level; paper n = 100, 4 systems: setup 0.35-0.56 s against
    # 0.55-1.1 s, same iterations)
    ml = pyamg.smoothed_aggregation_solver(sp.csr_matrix(M), symmetry="nonsymmetric",
                                           smooth=("jacobi", {"weighting": "local"}))
    return ml.aspreconditioner(cycle="V")


class BlockPreconditioner:
    """The block triangular preconditioner of the module docstring, built for one system.

    ``K``: the flow block over (vx, vy, p), ``nc`` unknowns each; ``coupling``:
    ``(B, C, A)`` of the other balances, or None; ``sizes``: their unknowns, a
    block each (``A^-1`` by ``linear.BalanceGaussSeidel``).
    """

    def __init__(self, K: sp.spmatrix, nc: int, coupling=None, sizes=None):
        K = sp.csr_matrix(K)
        x, y, p, u = (slice(0, nc), slice(nc, 2 * nc), slice(2 * nc, 3 * nc),
                      slice(0, 2 * nc))
        self.nc = nc
        self.Kup, self.Kyx = K[u, p], K[y, x]
        diagonal = K.diagonal()[u]
        if not np.all(np.isfinite(diagonal)) or np.any(diagonal == 0):
            raise LinearSolveError("the momentum block has a zero or non-finite diagonal")
        W = -(K[p, u] @ sp.diags(1.0 / diagonal) @ self.Kup)
        schur = (K[p, p] + W + sp.diags(W.diagonal())).tocsr()
        self.vx, self.vy, self.p = _v_cycle(K[x, x]), _v_cycle(K[y, y]), _v_cycle(schur)
        self.C = self.others = None
        if coupling is not None:
            _, self.C, A = coupling
            try:
                self.others = BalanceGaussSeidel(A, sizes)
            except LinearSolveError as exc:
                raise LinearSolveError(f"LU of a transported balance failed: {exc}") from exc

    def flow(self, r: np.ndarray) -> np.ndarray:
        """The flow part: pressure from S, then vx, then vy (Gauss-Seidel)."""
        nc = self.nc
        dp = self.p @ r[2 * nc:3 * nc]
        ru = r[:2 * nc] - self.Kup @ dp
        dvx = self.vx @ ru[:nc]
        dvy = self.vy @ (ru[nc:] - self.Kyx @ dvx)
        return np.concatenate([dvx, dvy, dp])

    def __call__(self, r: np.ndarray) -> np.ndarray:
        n_flow = 3 * self.nc
        z = self.flow(r[:n_flow])
        if self.others is None:
            return z
        return np.concatenate([z, self.others.solve(r[n_flow:] - self.C @ z)])


@dataclass
class IterativeSolver(LinearWork):
    """GMRES with :class:`BlockPreconditioner`; the counts of :class:`LinearWork`
    (a preconditioner setup counts as a factorisation)."""

    restart: int = RESTART
    max_iterations: int = MAX_ITERATIONS
    used_backend: str = "iterative"

    def preconditioner(self, K: sp.spmatrix, nc: int, coupling=None,
                       sizes=None) -> BlockPreconditioner:
        """The block preconditioner of one system (its setup counts as a factorisation);
        ``coupling``: ``(B, C, A, r_y)`` of the other balances, or None; ``sizes``:
        their unknowns, a block each."""
        if K.shape[0] > LARGE_SYSTEM:          # a large system: freed arrays go back to the OS
            fix_mmap_threshold()
        t0 = time.perf_counter()
        preconditioner = BlockPreconditioner(K, nc, None if coupling is None else coupling[:3],
                                             sizes)
        self.factor_time += time.perf_counter() - t0
        self.factorizations += 1
        return preconditioner

    def gmres_system(self, K: sp.spmatrix, rhs_flow: np.ndarray, coupling, precondition,
                     rtol: float | None = None) -> KrylovResult:
        """GMRES on the flow block, or with ``coupling = (B, C, A, r_y)`` on the whole
        ``[[K, B], [C, A]]``, to the relative residual ``rtol`` (default 1e-10)."""
        rtol = DEFAULT_RTOL if rtol is None else rtol
        if coupling is None:
            return self._gmres(lambda v: K @ v, precondition, rhs_flow, rtol)
        B, C, A, r_other = coupling
        n_flow = K.shape[0]

        def apply(v):                # [[K, B], [C, A]] v without forming the block matrix
            return np.concatenate([K @ v[:n_flow] + B @ v[n_flow:],
                                   C @ v[:n_flow] + A @ v[n_flow:]])
        return self._gmres(apply, precondition, np.concatenate([rhs_flow, r_other]), rtol)

    def _gmres(self, apply, precondition, rhs, rtol: float) -> KrylovResult:
        t = time.perf_counter()
        # keep=False: the basis alone, as the memory estimate of this path holds it
        # (geometry/memory.py); a V-cycle more per cycle of 10-61 iterations
        with np.errstate(over="ignore", invalid="ignore"):       # a NaN ends GMRES, named
            result = gmres(apply, precondition, rhs, rtol=rtol, restart=self.restart,
                           maxiter=self.max_iterations, keep=False)
        self.solve_time += time.perf_counter() - t
        self.krylov_iterations += result.iterations
        self.solves += 1
        return result

    def release(self) -> None:
        """Nothing is kept between systems (the interface of ``DirectSolver``)."""
