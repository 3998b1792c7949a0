"""The Newton system of any list of balances at one iterate.

The balances' rows (``Balance.linearize``) are joined into

    [ K  B ] [dx]     [r_flow ]
    [ C  A ] [dy] = - [r_other]

with ``x`` the unknowns of the flux owner (the flow: vx, vy, p) and ``y``
those of the other balances.  A block keyed by ``(row, FLUX)`` is the row's
derivative with respect to the face fluxes; it is chained with the flux
Jacobian ``dF / d(vx, vy, p)`` here, so the momentum convection, continuity
and every transported balance reach the flow unknowns the same way.

The joined system is a ``linear_strategy.BlockSystem``; its solve is the
linear strategy's (``linear_strategy.py``: a numbered list of attempts, from
GMRES preconditioned by the kept factorisation to a flow-only correction whose
other balances the caller updates by their segregated solve).
"""

from __future__ import annotations

import time

import numpy as np
import scipy.sparse as sp

from fipymodel.balances.base import FLUX, State, StepContext
from fipymodel.solvers.linear import DirectSolver
from fipymodel.solvers.iterative import IterativeSolver
from fipymodel.solvers.linear_strategy import (WHOLE_SYSTEM, BlockSystem, DirectStrategy,
                                               IterativeStrategy, as_strategy)
from fipymodel.solvers.report import Timings

__all__ = ["ETA_MAX", "ETA_MIN", "NewtonSystem", "assemble", "forcing_term"]

#: GMRES's relative tolerance on the block system when the caller gives none
BLOCK_RTOL = 1e-10
#: bounds of the inexact-Newton forcing term (GMRES's relative tolerance)
ETA_MAX, ETA_MIN = 1e-3, 1e-10
#: residual (in tolerances) below which the correction is solved to ETA_MIN: the
#: next iterate is likely the last, and solved exactly it lands where the exact
#: Newton path does (an inexact last step leaves the answer anywhere within the
#: tolerance, and J in slow wall cells is ill-conditioned: 1.8e-5 at n = 200)
EXACT_BELOW = 1e3
#: a time step's last corrections need no exact solve: its answer is anywhere within
#: the tolerance of the step's equations either way (the time error is far larger);
#: GMRES stops where the linear residual is this fraction of the tolerance
STEP_FRACTION = 1e-2
#: Eisenstat-Walker "choice 2" constants
EW_GAMMA, EW_ALPHA = 0.9, 2.0


def forcing_term(residual: float, previous: float | None = None,
                 previous_eta: float | None = None, tolerance: float | None = None,
                 exact_last: bool = True) -> float:
    """GMRES's relative tolerance for the next Newton correction (inexact Newton).

    Eisenstat and Walker's choice 2, ``eta = gamma (r_k / r_{k-1})^alpha``, kept
    from falling faster than ``gamma eta_{k-1}^alpha`` when that is above 0.1
    (their safeguard) and clipped to [ETA_MIN, ETA_MAX]; ETA_MAX without a
    previous residual.  A linearly converging Newton (the steady paper scene:
    ~1/20 per iteration) needs no more accurate steps; a quadratic one gets
    tighter tolerances as it converges.  Within ``EXACT_BELOW`` tolerances of the
    answer: ETA_MIN (``exact_last``, a steady solve), or else (a time step)
    ``STEP_FRACTION tolerance / residual`` in [ETA_MIN, ETA_MAX], a linear residual
    of a hundredth of the tolerance.
    """
    if tolerance is not None and residual <= EXACT_BELOW * tolerance:
        if exact_last:
            return ETA_MIN
        return float(min(ETA_MAX, max(ETA_MIN, STEP_FRACTION * tolerance / residual)))
    if previous is None or not previous > 0 or not np.isfinite(residual):
        return ETA_MAX
    eta = EW_GAMMA * (residual / previous) ** EW_ALPHA
    if previous_eta is not None and EW_GAMMA * previous_eta ** EW_ALPHA > 0.1:
        eta = max(eta, EW_GAMMA * previous_eta ** EW_ALPHA)
    return float(min(ETA_MAX, max(ETA_MIN, eta)))


def _check_block_keys(model, rows: list, known: set) -> None:
    """ValueError naming the balance whose Jacobian block names a row or column that is no
    unknown of the model (a misspelt key would otherwise be dropped without a word)."""
    for balance, part in zip(model.balances, rows):
        for key in part.blocks:
            bad = [name for name in key if name not in known and name != FLUX]
            if bad:
                raise ValueError(f"balance {balance.name!r} returned the Jacobian block {key!r}, "
                                 f"but {bad[0]!r} is no unknown of the model; its unknowns: "
                                 f"{', '.join(sorted(known))} (and FLUX for the face fluxes)")


def _block_matrix(rows: list, cols: list, blocks: dict, sizes: dict) -> sp.csr_matrix:
    """The sparse matrix of ``blocks[(row, col)]`` (missing blocks are zero)."""
    grid = [[blocks.get((r, c)) for c in cols] for r in rows]
    for i, r in enumerate(rows):           # bmat drops an all-None block row silently
        if all(b is None for b in grid[i]):
            grid[i][0] = sp.csr_matrix((sizes[r], sizes[cols[0]]))
    for j, c in enumerate(cols):
        if all(grid[i][j] is None for i in range(len(rows))):
            grid[0][j] = sp.csr_matrix((sizes[rows[0]], sizes[c]))
    return sp.bmat(grid, format="csr")


class NewtonSystem:
    """The residuals of one iterate and, on demand, its Newton correction."""

    def __init__(self, model, linearizations: list, coupled: bool):
        self.model = model
        self.linearizations = linearizations
        #: True when the other balances are unknowns of the Newton system
        self.coupled = coupled and len(linearizations) > 1
        self.residuals = {}
        for lin in linearizations:
            self.residuals.update(lin.residuals)
        #: True when GMRES failed and the correction lacks the other balances' part
        self.gmres_fallback = False
        #: True when GMRES failed and the whole system was factorised instead
        self.direct_solve = False

    @property
    def flow(self):
        """The flux owner's linearisation (its fluxes of a trial state)."""
        return self.linearizations[0]

    def settled_where_projected(self, projected: dict[str, np.ndarray],
                                tolerances: dict[str, float]) -> bool:
        """Whether each cell the last correction projected onto a bound (``projected``:
        cells by field) meets its own equation to that equation's tolerance,
        |r_i| <= tol s_i (``Linearization.cell_residuals``).  A scale-free norm
        over all cells would hide a few clipped cells that are off their
        equation; a clipped value that meets it is as good as any other.  A field
        whose balance gives no cell residuals is not settled."""
        for name, cells in projected.items():
            found = [lin.cell_residuals[name] for lin in self.linearizations
                     if name in lin.cell_residuals]
            if not found:
                return False
            equation, r, terms = found[0]
            if not np.all(np.abs(r[cells]) <= tolerances[equation] * terms[cells]):
                return False
        return True

    def _assemble(self):
        flow_balance = self.model.flow
        flow_cols = [name for name, _ in flow_balance.system_unknowns]
        sizes = dict(flow_balance.system_unknowns)
        other_cols = []
        if self.coupled:
            for balance in self.model.transported:
                for unknown in balance.unknowns:
                    other_cols.append(unknown.name)
                    sizes[unknown.name] = self.model.disc.nc
        columns = set(flow_cols) | set(other_cols)
        flow_rows = self.flow.rows(columns)
        rows = [flow_rows] + ([lin.rows(columns) for lin in self.linearizations[1:]]
                              if self.coupled else [])
        _check_block_keys(self.model, rows, set(sizes) | {u.name for u in self.model.unknowns})
        blocks, rhs = {}, {}
        for part in rows:
            rhs.update(part.rhs)
            for (row, col), block in part.blocks.items():
                if col != FLUX:
                    blocks[(row, col)] = _add(blocks.get((row, col)), block)
        stand_in = flow_rows.preconditioner_flux or {}
        direct = dict(blocks)                 # the blocks without the flux chain
        chained = [(row, block) for part in rows for (row, col), block in part.blocks.items()
                   if col == FLUX]
        for row, block in chained:
            for name, dF in flow_rows.flux_jacobian.items():
                blocks[(row, name)] = _add(blocks.get((row, name)), block @ dF)

        def preconditioner():
            """The flow rows' blocks with the stand-in flux Jacobian (made on demand:
            only a factorisation needs them)."""
            changed = {}
            for row, block in ((r, b) for r, b in chained if r in flow_cols):
                for name, dF in stand_in.items():
                    changed[(row, name)] = _add(changed.get((row, name), direct.get((row, name))),
                                                block @ dF)
            return {**blocks, **changed}
        return flow_cols, other_cols, sizes, blocks, rhs, preconditioner if stand_in else None

    def matrix(self) -> sp.csr_matrix:
        """The whole Jacobian (flow and other balances' unknowns, in the system's order)."""
        flow_cols, other_cols, sizes, blocks, _, _ = self._assemble()
        cols = flow_cols + other_cols
        return _block_matrix(cols, cols, blocks, sizes)

    def columns(self) -> tuple[list[str], dict[str, int]]:
        """The unknowns of :meth:`matrix` in its order, and their sizes."""
        flow_cols, other_cols, sizes, _, _, _ = self._assemble()
        return flow_cols + other_cols, sizes

    def vector(self) -> np.ndarray:
        """The right-hand side -R of :meth:`matrix`, in its order."""
        flow_cols, other_cols, sizes, _, rhs, _ = self._assemble()
        return np.concatenate([rhs[c] for c in flow_cols + other_cols])

    def by_name(self, x: np.ndarray) -> dict[str, np.ndarray]:
        """A vector in :meth:`matrix`'s order split by unknown."""
        flow_cols, other_cols, sizes, _, _, _ = self._assemble()
        return _split(x, flow_cols + other_cols, sizes)

    def flow_matrices(self) -> tuple[sp.csr_matrix, sp.csr_matrix | None]:
        """The flow block ``K`` and the matrix a direct solver factorises to precondition
        GMRES on it (``K`` with the flux Jacobian's stand-in, ``Rows.preconditioner_flux``;
        None without one)."""
        flow_cols, _, sizes, blocks, _, stand_in = self._assemble()
        return (_block_matrix(flow_cols, flow_cols, blocks, sizes),
                None if stand_in is None else _block_matrix(flow_cols, flow_cols, stand_in(),
                                                            sizes))

    def block_system(self) -> tuple[BlockSystem, list, list, dict]:
        """The assembled :class:`BlockSystem` and the names and sizes of its unknowns
        (flow columns, other columns, sizes)."""
        flow_cols, other_cols, sizes, blocks, rhs, stand_in = self._assemble()
        K = _block_matrix(flow_cols, flow_cols, blocks, sizes)
        coupling = None
        if other_cols:
            coupling = (_block_matrix(flow_cols, other_cols, blocks, sizes),
                        _block_matrix(other_cols, flow_cols, blocks, sizes),
                        _block_matrix(other_cols, other_cols, blocks, sizes),
                        np.concatenate([rhs[c] for c in other_cols]))
        flow = self.model.flow
        system = BlockSystem(
            K=K, rhs_flow=np.concatenate([rhs[c] for c in flow_cols]), coupling=coupling,
            compact_matrix=None if stand_in is None else (
                lambda: _block_matrix(flow_cols, flow_cols, stand_in(), sizes)),
            cells_ij=flow.cell_coordinates(), extra=K.shape[0] - 3 * self.model.disc.nc,
            reach=flow.jacobian_reach,
            limited=any(u.bounded or np.isfinite(u.expected).any() for u in self.model.unknowns),
            other_sizes=tuple(sizes[c] for c in other_cols))
        return system, flow_cols, other_cols, sizes

    def correction(self, strategy: DirectStrategy | IterativeStrategy | DirectSolver
                   | IterativeSolver, timings: Timings,
                   rtol: float | None = None) -> dict[str, np.ndarray]:
        """Solve the Newton system by ``strategy`` (``linear_strategy.py``: its numbered
        attempts; a bare solver is wrapped in its strategy) to GMRES's relative tolerance ``rtol`` (default 1e-10; a direct solve is
        exact): the correction of each unknown by name.  Without the other balances'
        part when the strategy left them to their segregated update
        (:attr:`gmres_fallback`)."""
        t0 = time.perf_counter()
        system, flow_cols, other_cols, sizes = self.block_system()
        timings.add("assembly", time.perf_counter() - t0)
        strategy = as_strategy(strategy)
        x, y, attempt = strategy.solve(system, BLOCK_RTOL if rtol is None else rtol)
        self.gmres_fallback = system.coupling is not None and y is None
        self.direct_solve = attempt == WHOLE_SYSTEM and isinstance(strategy, DirectStrategy)
        out = _split(x, flow_cols, sizes)
        return out if y is None else {**out, **_split(y, other_cols, sizes)}


def _add(a, b):
    return b if a is None else (a if b is None else a + b)


def _split(x: np.ndarray, cols: list, sizes: dict) -> dict[str, np.ndarray]:
    out, start = {}, 0
    for c in cols:
        out[c] = x[start:start + sizes[c]]
        start += sizes[c]
    return out


def assemble(model, state: State, ctx: StepContext, *, coupled: bool = True,
             timings: Timings | None = None) -> NewtonSystem:
    """Every balance linearised at ``state`` (the flow first: it sets ``state.flux``)."""
    timings = timings if timings is not None else Timings()
    linearizations = []
    for balance in model.balances:
        t0 = time.perf_counter()
        linearizations.append(balance.linearize(state, ctx))
        timings.add("assembly" if balance.owns_flux else balance.name, time.perf_counter() - t0)
    return NewtonSystem(model, linearizations, coupled)
