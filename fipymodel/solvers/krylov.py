"""Right-preconditioned restarted GMRES that ends with a named reason.

For ``A x = b`` with a preconditioner ``P ~ A^-1`` (a fixed linear operator:
fixed V-cycles and LU solves), each restart cycle minimises the true residual
``|| b - A P z ||`` over the Krylov space of ``A P`` (Saad, Iterative Methods,
alg. 9.5), and ``x += P z``: the residual GMRES reports is the residual of
``x`` itself, which is what an inexact Newton step's forcing term bounds
(SciPy's ``gmres`` is left-preconditioned and measures ``|| P (b - A x) ||``).
The preconditioned vectors ``P v_j`` are kept beside the basis, so ``P z`` is
their combination, not one more preconditioner solve per cycle (as in
flexible GMRES, alg. 9.6): with an LU solve as ``P`` (paper-startup n = 200,
45 ms) one solve in every seven, for twice the basis memory; ``keep=False``
keeps the basis only.
Orthogonalisation is classical Gram-Schmidt, repeated when a pass cancels
most of the vector (CGS2 with the DGKS test: as stable as modified
Gram-Schmidt, but BLAS matrix-vector products instead of a Python loop over
the basis).

Reasons (PETSc's ``KSPConvergedReason`` in spirit): ``converged`` (the true
residual at most ``rtol || b ||``), ``max-iterations``, ``stagnated`` (a
whole restart cycle reduced the true residual by less than
``STAGNATION_RATIO``: the preconditioner misses a coupling; measured on a
stiff paper scene, 0.024 after one cycle of 60, 0.020 after ten; at half per
cycle ten cycles would not reach 1e-3 anyway), ``diverged-nan`` (a
non-finite basis vector: the matrix or the preconditioner overflowed).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np

__all__ = ["KrylovResult", "gmres"]

Operator = Callable[[np.ndarray], np.ndarray]

#: a restart cycle whose true residual is above this share of the last one's stops GMRES
STAGNATION_RATIO = 0.5
#: a Gram-Schmidt pass that leaves less than this share of the vector's norm is repeated
#: (Daniel, Gragg, Kaufman and Stewart's criterion, 1/sqrt(2))
REORTHOGONALIZE = 0.7071
#: a new basis vector (or a pivot) at or below this share of its column's norm is round-off:
#: the Krylov space is invariant
BREAKDOWN = 1e-14


@dataclass
class KrylovResult:
    """The answer of :func:`gmres`, its iterations, relative true residual and reason."""

    x: np.ndarray
    iterations: int
    residual: float
    reason: str

    @property
    def converged(self) -> bool:
        return self.reason == "converged"


def _rotation(a: float, b: float) -> tuple[float, float]:
    """Givens rotation ``(c, s)`` with ``[c s; -s c] [a; b] = [r; 0]``."""
    r = np.hypot(a, b)
    return (1.0, 0.0) if r == 0 else (a / r, b / r)


def gmres(apply: Operator, precondition: Operator, b: np.ndarray, *, rtol: float,
          restart: int = 60, maxiter: int = 400, x0: np.ndarray | None = None,
          keep: bool = True) -> KrylovResult:
    """Solve ``A x = b`` from ``x0`` (default 0) to ``|| b - A x || <= rtol || b ||``.

    ``apply(v) = A v``, ``precondition(v) = P v``; at most ``maxiter``
    iterations in cycles of ``restart`` (the basis holds ``restart + 1``
    vectors of ``b``'s size, and with ``keep`` a preconditioned one per
    iteration of the cycle beside it: the method's memory).
    """
    b = np.asarray(b, dtype=float)
    size = b.size
    bnorm = float(np.linalg.norm(b))
    x = np.zeros(size) if x0 is None else np.array(x0, dtype=float)
    if bnorm == 0.0:
        return KrylovResult(np.zeros(size), 0, 0.0, "converged")
    V = np.empty((restart + 1, size))
    r = b.copy() if x0 is None else b - apply(x)
    iterations, last = 0, np.inf
    while True:
        beta = float(np.linalg.norm(r))
        if not np.isfinite(beta):
            return KrylovResult(x, iterations, float("nan"), "diverged-nan")
        if beta <= rtol * bnorm:
            return KrylovResult(x, iterations, beta / bnorm, "converged")
        if iterations >= maxiter:
            return KrylovResult(x, iterations, beta / bnorm, "max-iterations")
        if beta > STAGNATION_RATIO * last:
            return KrylovResult(x, iterations, beta / bnorm, "stagnated")
        last = beta
        H = np.zeros((restart + 1, restart))
        g = np.zeros(restart + 1)
        g[0] = beta
        rotations = []
        Z = []                                   # with keep: Z[j] = P V[j]
        V[0] = r / beta
        k = 0
        for k in range(restart):
            z = precondition(V[k])
            if keep:
                Z.append(z)
            w = np.array(apply(z), dtype=float)      # a copy: ``apply`` may return z
            basis = V[:k + 1]
            before = np.linalg.norm(w)
            h = basis @ w
            w -= basis.T @ h
            wnorm = float(np.linalg.norm(w))
            if wnorm < REORTHOGONALIZE * before:      # cancellation: a second pass (CGS2)
                again = basis @ w
                w -= basis.T @ again
                h += again
                wnorm = float(np.linalg.norm(w))
            H[:k + 1, k] = h
            H[k + 1, k] = wnorm
            if not np.all(np.isfinite(H[:k + 2, k])):
                return KrylovResult(x, iterations, float("nan"), "diverged-nan")
            for i, (c, s) in enumerate(rotations):
                H[i, k], H[i + 1, k] = c * H[i, k] + s * H[i + 1, k], -s * H[i, k] + c * H[i + 1, k]
            c, s = _rotation(H[k, k], H[k + 1, k])
            rotations.append((c, s))
            H[k, k], H[k + 1, k] = c * H[k, k] + s * H[k + 1, k], 0.0
            g[k], g[k + 1] = c * g[k], -s * g[k]
            iterations += 1
            # breakdown: the Krylov space is invariant (exact if H[k, k] != 0; else
            # singular, and the zero pivot leaves its component out)
            breakdown = wnorm <= BREAKDOWN * float(np.linalg.norm(H[:k + 1, k]))
            if not breakdown:
                V[k + 1] = w / wnorm
            if abs(g[k + 1]) <= rtol * bnorm or iterations >= maxiter or breakdown:
                break
        m = k + 1
        y = _back_substitute(H[:m, :m], g[:m])
        if keep:
            for yj, zj in zip(y, Z):
                x += yj * zj
        else:
            x += precondition(V[:m].T @ y)
        r = b - apply(x)


def _back_substitute(R: np.ndarray, g: np.ndarray) -> np.ndarray:
    """``R y = g`` for an upper-triangular ``R``; a zero pivot leaves its component 0.

    A pivot counts as zero at or below ``BREAKDOWN`` times the largest one: at
    a breakdown on a singular operator the pivot is round-off (2e-19 against
    1 seen with one BLAS, exactly 0 with another), and dividing by it would
    throw the iterate far off instead of leaving that direction out.
    """
    y = np.zeros_like(g)
    if R.size == 0:
        return y
    tiny = BREAKDOWN * float(np.max(np.abs(np.diag(R))))
    for i in range(g.size - 1, -1, -1):
        if abs(R[i, i]) > tiny:
            y[i] = (g[i] - R[i, i + 1:] @ y[i + 1:]) / R[i, i]
    return y
