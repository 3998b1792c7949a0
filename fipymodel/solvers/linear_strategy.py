"""How a Newton correction's linear system is solved: one strategy, a numbered list of attempts.

Assembly (``newton_system.py``) gives the block system

    [ K  B ] [dx]   [r_x]
    [ C  A ] [dy] = [r_y]

(``x`` the flow's unknowns, ``y`` the other balances'; B, C, A absent when the
correction holds the flow alone) as a :class:`BlockSystem`.  A strategy tries
its attempts in their order until one solves it; every attempt tried is
tallied in its :class:`~fipymodel.solvers.report.LinearWork` (``attempts``:
``"<number> <name>: <outcome>"``), so the report says which path each
correction took and why the earlier ones failed (GMRES's reason).

:class:`DirectStrategy` (sparse LU, the kept factorisation reused):

1. ``kept factorisation`` - GMRES (``linear.budgeted_gmres``, right-
   preconditioned) on the system, preconditioned by the last factorisation
   (block Gauss-Seidel with the other balances, one LU per balance:
   ``linear.block_gauss_seidel_gmres``);
   only with ``reuse`` and a factorisation that is not stale;
2. ``compact factorisation`` - the same after factorising the compact
   Jacobian (``BlockSystem.compact``: a quarter of the full one's factor time);
3. ``full factorisation`` - ``K`` factorised: alone, solved exactly; with the
   other balances, GMRES from the exact flow solve;
4. ``whole system`` - ``[[K, B], [C, A]]`` factorised whole, when it has at most
   ``DIRECT_SIZE`` unknowns and no unknown is kept in a range;
5. ``flow only`` - the exact flow solve of attempt 3; the caller updates the
   other balances by their segregated solve.

:class:`IterativeStrategy` (no factorisation of the flow block):

1. ``AMG GMRES`` - GMRES with the AMG block preconditioner (``iterative.py``);
2. ``AMG GMRES, flow only`` - with the other balances: the flow block alone,
   the others segregated; if it fails too, :class:`KrylovSolveError`.

:func:`make_strategy` holds the path policy: the iterative path by name, or
for ``linear_solver="auto"`` where the direct path would not fit
(:func:`iterative_path`, from the estimates of ``geometry/memory.py``).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np
import scipy.sparse as sp

from fipymodel.geometry import memory
from fipymodel.geometry.ordering import unknown_ordering
from fipymodel.parameter import ParameterError
from fipymodel.solvers.iterative import CLOSED_DOMAIN, IterativeSolver, KrylovSolveError
from fipymodel.solvers.linear import DirectSolver, block_gauss_seidel_gmres

__all__ = ["BlockSystem", "DIRECT_SIZE", "DirectStrategy", "IterativeStrategy",
           "WHOLE_SYSTEM", "as_strategy", "iterative_path", "make_strategy"]

#: unknowns up to which a system whose block-GMRES failed is factorised whole
#: (the channel-thermal and paper scenes at n = 40: 6,400 and about 18,000)
DIRECT_SIZE = 40_000

#: cells the other balances' factorised blocks reach: a cell's face neighbours
#: (``linear.face_neighbour_part``)
BALANCE_REACH = 1

#: the direct strategy's attempts, by number (the module docstring)
KEPT, COMPACT, FULL, WHOLE_SYSTEM, FLOW_ONLY = 1, 2, 3, 4, 5


@dataclass
class BlockSystem:
    """One Newton correction's linear system and what its solvers need to know of it."""

    K: sp.csr_matrix
    rhs_flow: np.ndarray
    #: ``(B, C, A, r_y)`` of the other balances, or None (the flow alone)
    coupling: tuple | None
    #: builds the flow block with the flux Jacobian's compact stand-in (None: none declared)
    compact_matrix: Callable[[], sp.csr_matrix] | None
    #: the cells' integer coordinates (i, j), for the nested-dissection orders
    cells_ij: np.ndarray
    #: unknowns of the flow block that belong to no cell (a closed domain's multiplier)
    extra: int
    #: cells the flow block's stencil reaches, full and compact (the orders' separator widths)
    reach: tuple[int, int]
    #: whether an unknown of the other balances is kept in a range (J in [1, J0])
    limited: bool
    #: the other balances' unknowns, a block each in ``coupling``'s order (J, T, ...)
    other_sizes: tuple[int, ...] = ()

    @property
    def size(self) -> int:
        """Unknowns of the whole block system."""
        return self.K.shape[0] + (0 if self.coupling is None else self.coupling[2].shape[0])


def iterative_path(cells: int, linear_solver: str) -> bool:
    """Whether a solve on ``cells`` cells takes the iterative path: by name, or for
    ``auto`` (with pyamg installed) above ``memory.COMPACT_ABOVE_CELLS`` cells or where
    the direct path's estimated peak exceeds ``memory.AUTO_ITERATIVE_FRACTION`` of
    the machine's memory."""
    if linear_solver != "auto":
        return linear_solver == "iterative"
    large = (cells > memory.COMPACT_ABOVE_CELLS
             or memory.estimate_peak_bytes(cells)
             > memory.AUTO_ITERATIVE_FRACTION * memory.available_bytes())
    return large and memory.pyamg_available()


def make_strategy(backend: str, *, cells: int, closed: bool,
                  reuse: bool = False) -> "DirectStrategy | IterativeStrategy":
    """The linear strategy of a model with ``cells`` cells: :class:`IterativeStrategy`
    for ``backend='iterative'``, or for ``auto`` where :func:`iterative_path` says so
    (never for a ``closed`` domain); else a :class:`DirectStrategy` (``reuse``: keep
    the factorisation between systems)."""
    if backend == "iterative" or (backend == "auto" and not closed
                                  and iterative_path(cells, backend)):
        if closed:
            raise ParameterError(CLOSED_DOMAIN)
        if not memory.pyamg_available():
            raise ParameterError("linear_solver='iterative' needs pyamg: pip install pyamg")
        return IterativeStrategy()
    return DirectStrategy(DirectSolver(backend=backend, reuse=reuse))


def as_strategy(solver) -> "DirectStrategy | IterativeStrategy":
    """``solver`` as a strategy: a :class:`DirectSolver` or :class:`IterativeSolver`
    given by a caller is wrapped (its counts stay its own); a strategy is itself."""
    if isinstance(solver, DirectSolver):
        return DirectStrategy(solver)
    if isinstance(solver, IterativeSolver):
        return IterativeStrategy(solver)
    return solver


class _Strategy:
    """The common part: the solver whose work is counted, and the tally of attempts."""

    solver: DirectSolver | IterativeSolver

    def stats(self):
        return self.solver.stats()

    def release(self) -> None:
        self.solver.release()

    def tally(self, number: int, name: str, outcome: str) -> None:
        key = f"{number} {name}: {outcome}"
        self.solver.attempts[key] = self.solver.attempts.get(key, 0) + 1


class DirectStrategy(_Strategy):
    """Sparse LU with the kept factorisation reused (the attempts of the module docstring)."""

    def __init__(self, solver: DirectSolver | None = None):
        self.solver = solver if solver is not None else DirectSolver()

    def _order(self, system: BlockSystem, width: int) -> np.ndarray:
        """The nested-dissection order with separators ``width`` cells wide (kept by the
        solver: one per grid and width)."""
        key = (system.K.shape[0], width)
        if key not in self.solver.orders:
            self.solver.orders[key] = unknown_ordering(system.cells_ij, fields=3,
                                                       extra=system.extra, width=width)
        return self.solver.orders[key]

    def _balance_order(self, system: BlockSystem) -> np.ndarray:
        """The nested-dissection order of one balance's cells, separators
        ``BALANCE_REACH`` cells wide (kept by the solver)."""
        key = ("balance", system.cells_ij.shape[0])
        if key not in self.solver.orders:
            self.solver.orders[key] = unknown_ordering(system.cells_ij, fields=1, extra=0,
                                                       width=BALANCE_REACH)
        return self.solver.orders[key]

    def _gmres(self, number: int, name: str, system: BlockSystem, rtol: float, first=None):
        """GMRES preconditioned by the kept factorisation: (x, y) or None, tallied."""
        K, coupling = system.K, system.coupling
        if coupling is None:
            x, iterations = self.solver.krylov(K, system.rhs_flow, rtol)
            result = None if x is None else (x, None)
        else:
            B, C, A, r_other = coupling
            result, iterations = block_gauss_seidel_gmres(
                self.solver, K, B, C, A, system.rhs_flow, r_other, sizes=system.other_sizes,
                ordering=self._balance_order(system), cells_ij=system.cells_ij,
                first_flow=first, rtol=rtol)
        self.tally(number, name, "solved" if result is not None
                   else f"failed after {iterations} GMRES iterations")
        return result

    def solve(self, system: BlockSystem, rtol: float) -> tuple[np.ndarray, np.ndarray | None, int]:
        """``(dx, dy, attempt)``: ``dy`` None when the other balances are left to their
        segregated update (attempt 5); ``attempt`` the number of the one that solved."""
        solver, reuse = self.solver, self.solver.reuse
        solver.solves += 1
        if reuse and solver.has_factorization:
            result = self._gmres(KEPT, "kept factorisation", system, rtol)
            if result is not None:
                return result + (KEPT,)
        if reuse and system.compact_matrix is not None:
            solver.ordering = self._order(system, system.reach[1])
            solver.factorize(system.compact_matrix())
            result = self._gmres(COMPACT, "compact factorisation", system, rtol)
            if result is not None:
                return result + (COMPACT,)
        solver.ordering = self._order(system, system.reach[0])
        solver.factorize(system.K)
        first = solver.direct(system.rhs_flow)
        if system.coupling is None:
            self.tally(FULL, "full factorisation", "solved exactly")
            return first, None, FULL
        result = self._gmres(FULL, "full factorisation", system, rtol, first=first)
        if result is not None:
            return result + (FULL,)
        B, C, A, r_other = system.coupling
        if system.size <= DIRECT_SIZE and not system.limited:
            # strong two-way coupling defeats the block Gauss-Seidel preconditioner: a
            # small system is factorised whole (a Newton step, not a Picard one); with an
            # unknown kept in a range the segregated update stays the fallback: it keeps
            # J in range where a full step would need projection
            whole = DirectSolver(permc_spec="COLAMD")
            z = whole.solve(np.concatenate([system.rhs_flow, r_other]),
                            sp.bmat([[system.K, B], [C, A]], format="csc"))
            whole.release()
            self.tally(WHOLE_SYSTEM, "whole system", "solved exactly")
            n = system.K.shape[0]
            return z[:n], z[n:], WHOLE_SYSTEM
        self.tally(FLOW_ONLY, "flow only", "the other balances segregated")
        return first, None, FLOW_ONLY


class IterativeStrategy(_Strategy):
    """GMRES with the AMG block preconditioner (the attempts of the module docstring)."""

    def __init__(self, solver: IterativeSolver | None = None):
        self.solver = solver if solver is not None else IterativeSolver()

    def solve(self, system: BlockSystem, rtol: float) -> tuple[np.ndarray, np.ndarray | None, int]:
        nc = system.cells_ij.shape[0]
        if system.K.shape[0] != 3 * nc:
            raise ParameterError(CLOSED_DOMAIN)
        preconditioner = self.solver.preconditioner(system.K, nc, system.coupling,
                                                     system.other_sizes)
        result = self.solver.gmres_system(system.K, system.rhs_flow, system.coupling,
                                          preconditioner, rtol)
        self.tally(1, "AMG GMRES", f"{result.reason} after {result.iterations} iterations")
        n = system.K.shape[0]
        if result.converged:
            return result.x[:n], (None if system.coupling is None else result.x[n:]), 1
        if system.coupling is None:
            raise KrylovSolveError(result, rtol)
        result = self.solver.gmres_system(system.K, system.rhs_flow, None,
                                          preconditioner.flow, rtol)
        self.tally(2, "AMG GMRES, flow only", f"{result.reason} after {result.iterations} "
                   "iterations")
        if not result.converged:
            raise KrylovSolveError(result, rtol)
        return result.x, None, 2
