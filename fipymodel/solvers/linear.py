"""Sparse direct solves of the coupled systems, with their timing.

The velocity-pressure Jacobian is a saddle-point matrix whose continuity rows
are O(h) smaller than the momentum rows; the caller scales them to O(1).
Backends:

``superlu`` (always there): SciPy's SuperLU with the caller's ordering
    (the flow block: nested dissection on the grid, ``geometry/ordering.py``;
    paper n = 200: 4.7 s per factorisation of the full Jacobian, 1.1 s of the
    compact one that preconditions it) or else ``MMD_AT_PLUS_A`` (8.2 s;
    COLAMD 14 s) and a small diagonal pivot threshold (FIPY_NOTES.md), on the
    row- and column-equilibrated matrix (a viscosity contrast of 1e6 made
    the unscaled factorisation 140x slower).
``pardiso`` (``pip install fipymodel[fast]``, by name only): Intel MKL
    PARDISO through pypardiso, nested-dissection ordering, both cores (2.0 s
    for the full Jacobian at n = 200, 1.0 s for the compact one, whose solves
    take 50 ms against SuperLU's 39 ms: paper n = 200 steady 14.9 s against
    8.9 s, paper-startup 307 s against 232 s).
``auto``: superlu, or the iterative path above 100,000 cells or where the
    direct one would not fit (``linear_strategy.iterative_path``).
``iterative``: not a factorisation: GMRES with an AMG block preconditioner
    (``iterative.py``; ``linear_strategy.make_strategy`` builds either kind).

``reuse=True`` turns a sequence of nearby matrices (Newton iterations) into
one factorisation plus preconditioned GMRES: the last factorisation
preconditions the new matrix, and a fresh factorisation is made when GMRES
does not reach ``krylov_rtol`` within ``krylov_maxiter`` iterations
(``budgeted_gmres``: the right-preconditioned ``krylov.gmres``, whose residual
is the true one) or when the last solve was slow against the factorisation's
first (``DirectSolver.count_krylov``).
"""

from __future__ import annotations

import ctypes
import functools
import time
from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from fipymodel.parameter import ParameterError
from fipymodel.parameter_tables.solvers import LINEAR_SOLVER
from fipymodel.solvers.krylov import gmres
from fipymodel.solvers.report import LinearWork
from fipymodel.solvers.transport_order import transport_order

__all__ = ["BalanceGaussSeidel", "DirectSolver", "LINEAR_SOLVER", "LinearSolveError",
           "available_backends", "block_gauss_seidel_gmres", "budgeted_gmres",
           "face_neighbour_part"]



#: a kept factorisation is replaced after a GMRES solve that took more than
#: REFRESH_FACTOR times as many iterations per decade of residual reduction as
#: its first solve (at least REFRESH_FLOOR per decade) and more than REFRESH_MIN
#: iterations: paper-startup n = 200, the compact factorisation's first solves
#: take 1.2-2 iterations per decade, a stale one 3-5, and then one fails at the
#: budget (41 iterations, 2.9 s, then a factorisation all the same)
REFRESH_FACTOR, REFRESH_FLOOR, REFRESH_MIN = 2.0, 1.5, 10

#: SuperLU's diagonal pivot threshold for a balance's block in a given order (nested
#: dissection, or along the flow: ``BalanceGaussSeidel``): upwind transport rows are
#: diagonally dominant
BALANCE_PIVOT = 0.01

#: unknowns above which a factorisation is large: its freed memory goes back to the OS
#: (``fix_mmap_threshold``).  The flow block of 100,000 cells, where the direct path
#: needs the compact Jacobian (``geometry/memory.py``): below it the fixed threshold
#: costs time and saves little memory (paper-startup n = 200, 109,020 unknowns:
#: 127 s with it against 87 s without, peak 0.80 against 0.83 GB on the steady solve)
LARGE_SYSTEM = 300_000

#: _QUIET_KRYLOV: GMRES on the matrix of a far-off Newton iterate may overflow;
#: its answer is checked (finite, residual reached) and a failed
#: one is replaced, visibly: a fresh factorisation (``factorizations``) or,
#: for the block system, a Picard J step (the caller's ``gmres_fallbacks``).
#: Only ``budgeted_gmres`` has numpy's overflow/invalid warnings silenced.


class LinearSolveError(RuntimeError):
    """The factorisation or the solve failed (singular or non-finite)."""


@functools.lru_cache(maxsize=1)
def available_backends() -> tuple[str, ...]:
    out = ["superlu"]
    try:
        import pypardiso  # noqa: F401  (availability check)
        out.append("pardiso")
    except ImportError:
        pass
    return tuple(out)


@functools.lru_cache(maxsize=1)
def fix_mmap_threshold() -> bool:
    """Keep large arrays out of the heap so that freed memory returns to the OS.

    glibc raises its mmap threshold after each large free (up to 32 MB), so
    later large numpy arrays come from the heap, whose fragments stay
    resident: measured on the paper scene at n = 400 as 0.4 GB of a 4.4 GB
    peak.  Fixing the threshold at 128 KiB (``mallopt(M_MMAP_THRESHOLD)``)
    removes that; called once, before the first factorisation above
    ``LARGE_SYSTEM`` unknowns.  Its price: every array above 128 KiB is mapped
    afresh and its pages faulted in, so a Newton correction's sparse assembly
    took twice as long (paper-startup n = 200: 0.27 s against 0.13 s).
    """
    try:
        return bool(ctypes.CDLL("libc.so.6").mallopt(-3, 128 * 1024))
    except (OSError, AttributeError):     # not glibc
        return False


def _equilibration(A: sp.spmatrix):
    """Row and column scalings r, c with max |r_i A_ij c_j| = 1 in every row and column.

    The Jacobian's rows span the viscosity range (eta*/eta0 = 1e6 gives rows
    1e6 apart): unscaled, SuperLU's threshold pivoting leaves the diagonal and
    the fill explodes (measured: 7 s instead of 0.05 s per factorisation at
    n = 50 for that case).
    """
    A = sp.csr_matrix(A)
    r = 1.0 / np.maximum(abs(A).max(axis=1).toarray().ravel(), 1e-300)
    c = 1.0 / np.maximum(abs(sp.diags(r) @ A).max(axis=0).toarray().ravel(), 1e-300)
    return r, c


class _SuperLU:
    def __init__(self, A, permc_spec, diag_pivot_thresh, ordering=None):
        self.r, self.c = _equilibration(A)
        scaled = sp.diags(self.r) @ A @ sp.diags(self.c)
        #: a symmetric permutation given by the caller (``geometry/ordering.py``), kept by
        #: SuperLU's NATURAL column order; None: SuperLU's own ``permc_spec``
        self.perm = ordering
        if ordering is not None:
            scaled, permc_spec = sp.csr_matrix(scaled)[ordering][:, ordering], "NATURAL"
        try:
            self.lu = spla.splu(sp.csc_matrix(scaled), permc_spec=permc_spec,
                                diag_pivot_thresh=diag_pivot_thresh,
                                options={"SymmetricMode": diag_pivot_thresh < 1})
        except RuntimeError as exc:          # "Factor is exactly singular"
            raise LinearSolveError(f"sparse LU failed: {exc}") from exc

    def solve(self, b):
        rb = self.r * b
        if self.perm is None:
            return self.c * self.lu.solve(rb)
        x = np.empty_like(rb)
        x[self.perm] = self.lu.solve(rb[self.perm])
        return self.c * x


class _Pardiso:
    def __init__(self, A):
        import pypardiso
        self.A = sp.csr_matrix(A)
        self.A.sort_indices()
        self.solver = pypardiso.PyPardisoSolver()
        try:
            self.solver.factorize(self.A)
        except Exception as exc:             # pypardiso raises PyPardisoError
            raise LinearSolveError(f"PARDISO factorisation failed: {exc}") from exc

    def free(self):
        """Release MKL's memory for this factorisation (pypardiso never does it
        by itself: every discarded solver used to keep its factors alive)."""
        if self.solver is not None:
            self.solver.free_memory(everything=True)
            self.solver = None

    def __del__(self):
        try:
            self.free()
        except Exception:  # noqa: BLE001 - interpreter shutdown
            pass

    def solve(self, b):
        # phase 33 (solve with the stored factors) without pypardiso's
        # per-call matrix comparison
        self.solver.set_phase(33)
        return self.solver._call_pardiso(self.A, np.ascontiguousarray(b, dtype=np.float64))


@dataclass
class DirectSolver(LinearWork):
    """Direct sparse solves, optionally reused as a GMRES preconditioner; the counts of
    :class:`LinearWork`."""

    backend: str = "superlu"
    permc_spec: str = "MMD_AT_PLUS_A"
    diag_pivot_thresh: float = 0.01
    reuse: bool = False
    krylov_rtol: float = 1e-8
    krylov_maxiter: int = 25
    used_backend: str = "none"
    #: a fill-reducing permutation of the unknowns for SuperLU (``geometry/ordering.py``),
    #: used for matrices of its size; PARDISO orders by itself
    ordering: np.ndarray | None = field(default=None, repr=False)
    #: the orders made for this solver's systems, by (size, separator width)
    #: (``linear_strategy.DirectStrategy``)
    orders: dict = field(default_factory=dict, repr=False)
    #: the kept factorisation's last GMRES was slow (``count_krylov``)
    refresh_due: bool = field(default=False, repr=False)
    #: iterations per decade of the first GMRES after the last factorisation
    _fresh_rate: float | None = field(default=None, repr=False)
    _lu: object = field(default=None, repr=False)

    def __post_init__(self):
        LINEAR_SOLVER.check(self.backend)
        if self.backend == "iterative":
            raise ValueError("linear backend 'iterative' is not a direct solver: "
                             "build it with fipymodel.solvers.linear_strategy.make_strategy")
        if self.backend == "pardiso" and "pardiso" not in available_backends():
            raise ParameterError("linear backend 'pardiso' needs pypardiso: "
                                 "pip install 'fipymodel[fast]'")

    def factorize(self, A: sp.spmatrix):
        t = time.perf_counter()
        self.release()
        if A.shape[0] > LARGE_SYSTEM:
            fix_mmap_threshold()
        self.used_backend = "superlu" if self.backend == "auto" else self.backend
        try:
            if self.used_backend == "pardiso":
                self._lu = _Pardiso(A)
            else:
                ordering = self.ordering
                if ordering is not None and len(ordering) != A.shape[0]:
                    ordering = None
                self._lu = _SuperLU(A, self.permc_spec, self.diag_pivot_thresh, ordering)
        finally:
            self.factor_time += time.perf_counter() - t
        self.factorizations += 1
        self.refresh_due, self._fresh_rate = False, None
        return self._lu

    @property
    def factor_entries(self) -> int | None:
        """Entries in L + U of the kept SuperLU factorisation (None: none kept, or PARDISO)."""
        lu = getattr(self._lu, "lu", None)
        return None if lu is None else int(lu.L.nnz + lu.U.nnz)

    @property
    def has_factorization(self) -> bool:
        """Whether a kept factorisation preconditions the next system: one is kept
        and its last GMRES was not slow (:meth:`count_krylov`)."""
        return self._lu is not None and not self.refresh_due

    def count_krylov(self, iterations: int, rtol: float) -> None:
        """Count a GMRES solve preconditioned by the kept factorisation.  One that took
        ``REFRESH_FACTOR`` times as many iterations per decade of ``rtol`` as the
        factorisation's first solve (and more than ``REFRESH_MIN``) marks it stale:
        the next system factorises afresh instead of running GMRES into its budget
        (a modified Newton's convergence-rate test)."""
        self.krylov_iterations += iterations
        rate = iterations / max(-np.log10(max(rtol, 1e-16)), 1.0)
        if self._fresh_rate is None:
            self._fresh_rate = rate
        elif iterations > REFRESH_MIN and rate > REFRESH_FACTOR * max(self._fresh_rate,
                                                                       REFRESH_FLOOR):
            self.refresh_due = True

    def release(self):
        """Drop the kept factorisation (before making the next: one in memory at a time)."""
        if hasattr(self._lu, "free"):
            self._lu.free()
        self._lu = None

    def direct(self, b):
        """The kept factorisation's solve of ``b`` (timed)."""
        t = time.perf_counter()
        x = self._lu.solve(np.asarray(b, dtype=float))
        self.solve_time += time.perf_counter() - t
        return x

    def krylov(self, A, b, rtol: float):
        """GMRES on ``A`` preconditioned by the kept factorisation: ``(x, iterations)``,
        ``x`` None on failure."""
        t = time.perf_counter()
        x, iterations = budgeted_gmres(lambda v: A @ v, self.apply_factorization, b,
                                       rtol=rtol, limit=self.krylov_maxiter)
        self.solve_time += time.perf_counter() - t
        self.count_krylov(iterations, rtol)
        return x, iterations      # |b - A x| <= rtol |b| (or None)

    def solve(self, b: np.ndarray, A: sp.spmatrix | None = None,
              rtol: float | None = None, factor: sp.spmatrix | None = None) -> np.ndarray:
        """Solve ``A x = b`` (``A=None``: with the kept factorisation); with ``reuse``,
        GMRES stops at the relative residual ``rtol`` (default ``krylov_rtol``),
        preconditioned by the kept factorisation, else by a new one of ``factor``
        (a sparser matrix near ``A``), else ``A`` is factorised and solved directly."""
        x = None
        rtol = self.krylov_rtol if rtol is None else rtol
        if A is not None and self.reuse and self.has_factorization:
            x, _ = self.krylov(A, np.asarray(b, dtype=float), rtol)
        if x is None and A is not None and self.reuse and factor is not None:
            self.factorize(factor)
            x, _ = self.krylov(A, np.asarray(b, dtype=float), rtol)
        if x is None:
            if A is not None:
                self.factorize(A)
            if self._lu is None:
                raise LinearSolveError("no factorisation to solve with")
            x = self.direct(b)
        self.solves += 1
        if not np.all(np.isfinite(x)):
            raise LinearSolveError("the linear solve returned non-finite values")
        return x

    def apply_factorization(self, b: np.ndarray) -> np.ndarray:
        """The kept factorisation's solve of ``b`` (a preconditioner; not counted)."""
        return self._lu.solve(np.asarray(b, dtype=float))



def face_neighbour_part(A: sp.spmatrix, cells_ij: np.ndarray) -> sp.csr_matrix:
    """The entries ``A_kl`` of a block of one unknown per cell between a cell and
    itself or a cell beside it (``|i_k - i_l| + |j_k - j_l| <= 1``), the rest dropped.

    A transported balance's row reaches two cells on: its face fluxes depend on
    the viscosity of the cells beside each face and of theirs (the Rhie-Chow
    flux).  Those far couplings are small (paper-thermal n = 200, the T block:
    5.5e-10 of its entries' sum) but they widen the stencil from 5 to 13 cells
    and double the LU: in the nested-dissection order with separators one cell
    wide, 0.10 s and 2.5 M entries in L + U against 0.38 s and 7.6 M for the
    whole block in its order two cells wide; one solve with the smaller LU
    leaves a residual 1e-7 of the whole block's.
    """
    A = sp.csr_matrix(A).tocoo()
    near = np.abs(cells_ij[A.row] - cells_ij[A.col]).sum(axis=1) <= 1
    return sp.csr_matrix((A.data[near], (A.row[near], A.col[near])), shape=A.shape)


class BalanceGaussSeidel:
    """Forward block Gauss-Seidel over the other balances, one LU per balance.

    ``A`` is the block of the other balances' rows and unknowns, in blocks of
    ``sizes`` (J, then T, omega, declared fields: one block each).  ``solve(r)``
    returns ``y`` with ``A_ff y_f = r_f - sum_{g<f} A_fg y_g`` for each balance
    ``f`` in order: exact when ``A`` is block lower triangular; the blocks above
    the diagonal (the J rows' reach to T through the viscosity in the
    Rhie-Chow flux, the spin's coupling back) are left to GMRES.  The LUs of the
    balances alone, of their face neighbours' couplings, hold a ninth of the
    whole block's entries (paper-thermal n = 200: 2.6 M against 24 M in L + U,
    0.12 s against 3 s a factorisation) and GMRES takes the same iterations.
    Each block is ordered along the flow where its cells depend on those upwind
    only (``transport_order``: the J balance, whose LU then has no fill); else
    by ``ordering``, a fill-reducing order of one balance's cells
    (``geometry/ordering.py``), for the blocks of its size; else COLAMD
    (SuperLU's NATURAL order on a given one).  With ``cells_ij`` (the cells'
    integer coordinates) a block of one unknown per cell is factorised without
    its couplings between cells that share no face
    (:func:`face_neighbour_part`).  ``None`` sizes: one block, the whole ``A``.
    Raises :class:`LinearSolveError` when a balance's LU fails.
    """

    def __init__(self, A, sizes=None, ordering: np.ndarray | None = None,
                 cells_ij: np.ndarray | None = None):
        A = sp.csr_matrix(A)
        sizes = [A.shape[0]] if not sizes else list(sizes)
        if sum(sizes) != A.shape[0]:
            raise ValueError(f"block sizes {sizes} do not add up to {A.shape[0]} unknowns")
        self.bounds = np.concatenate([[0], np.cumsum(sizes)])
        self.factors, self.lower = [], []
        for f, size in enumerate(sizes):
            rows = slice(self.bounds[f], self.bounds[f + 1])
            block = A[rows, rows]
            if cells_ij is not None and size == len(cells_ij):
                block = face_neighbour_part(block, cells_ij)
            order = transport_order(block)
            if order is None and ordering is not None and len(ordering) == size:
                order = ordering
            self.factors.append(_SuperLU(block, "COLAMD", 1.0 if order is None
                                         else BALANCE_PIVOT, order))
            self.lower.append(A[rows, :self.bounds[f]] if f else None)

    def solve(self, r: np.ndarray) -> np.ndarray:
        y = np.empty(self.bounds[-1])
        for f, (lu, lower) in enumerate(zip(self.factors, self.lower)):
            lo, hi = self.bounds[f], self.bounds[f + 1]
            rf = r[lo:hi] if lower is None else r[lo:hi] - lower @ y[:lo]
            y[lo:hi] = lu.solve(rf)
        return y


def block_gauss_seidel_gmres(flow_solver: DirectSolver, K, B, C, AJ, rhs_flow, rhs_J, *,
                             sizes=None, ordering=None, cells_ij=None, first_flow=None,
                             rtol: float = 1e-10, maxiter: int = 40):
    """Solve ``[[K, B], [C, AJ]] [x; j] = [rhs_flow; rhs_J]`` by GMRES.

    ``K`` is the flow block, ``AJ`` the block of the other balances' rows and
    unknowns (in blocks of ``sizes``, one per balance, ``ordering`` the order of
    one balance's cells, ``cells_ij`` their coordinates).  Preconditioner:
    ``x = K^-1 r_x`` with the factorisation ``flow_solver`` already holds for
    ``K``, then ``j`` from ``AJ j = r_J - C x`` by :class:`BalanceGaussSeidel`.
    Returns ``((x, j), iterations)``, ``(x, j)`` None if GMRES fails.
    """
    n_flow = K.shape[0]
    try:
        others = BalanceGaussSeidel(AJ, sizes, ordering, cells_ij)
    except LinearSolveError:
        return None, 0
    t = time.perf_counter()

    def precondition(r):
        r = np.asarray(r, dtype=float).ravel()
        x = flow_solver.apply_factorization(r[:n_flow])
        return np.concatenate([x, others.solve(r[n_flow:] - C @ x)])

    def product(v):          # [[K, B], [C, AJ]] v without forming the block matrix
        v = np.asarray(v, dtype=float).ravel()
        x, j = v[:n_flow], v[n_flow:]
        return np.concatenate([K @ x + B @ j, C @ x + AJ @ j])

    b = np.concatenate([rhs_flow, rhs_J])
    x0 = None
    if first_flow is not None:
        x0 = np.concatenate([first_flow, others.solve(rhs_J - C @ first_flow)])
    sol, iterations = budgeted_gmres(product, precondition, b, rtol=rtol, limit=maxiter, x0=x0)
    flow_solver.solve_time += time.perf_counter() - t
    flow_solver.count_krylov(iterations, rtol)
    if sol is None:
        return None, iterations
    return (sol[:n_flow], sol[n_flow:]), iterations


def budgeted_gmres(apply, precondition, b, *, rtol: float, limit: int, x0=None):
    """``krylov.gmres`` (right-preconditioned: its residual is the true one) to
    ``|b - A x| <= rtol |b|`` within ``limit`` iterations, one cycle.

    Returns ``(x, iterations)``, ``x`` None if the budget ran out, GMRES stagnated
    or the answer is not finite (a far-off iterate's matrix may overflow: see
    ``_QUIET_KRYLOV``)."""
    with np.errstate(over="ignore", invalid="ignore"):
        result = gmres(apply, precondition, np.asarray(b, dtype=float), rtol=rtol,
                       restart=limit, maxiter=limit, x0=x0)
    if not result.converged or not np.all(np.isfinite(result.x)):
        return None, result.iterations
    return result.x, result.iterations
