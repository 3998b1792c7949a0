"""Continuation in the heating number Ec, and the thermal-runaway stop.

When temperature thins the medium (``beta > 0``), the steady problem can
have no solution above a critical heating: the branch of steady states
through Ec = 0 ends at a fold (thermal runaway of Nahme-Griffith type,
docs/model.md section 10).  A Newton solve that fails on such a scene is
continued in Ec instead of in pseudo-time (a pseudo-transient march above
the fold runs away): Newton steps from the last converged state at Ec
values that double their step after a success and halve it after a
failure.  Either the requested Ec is reached (the lower branch, followed
from Ec = 0), or the step falls below ``BRACKET`` times the last converged
Ec: the fold is bracketed and the solve stops with the named reason
``no-steady-state`` (:class:`NoSteadyStateError`, with the bracket; for a
straight channel also Lambda = beta Pe Ec S^2 L^4 / eta0 of docs/model.md
section 10).  No field is returned above the fold.

:func:`branch` tells the lower branch from an upper one by the branch's
tangent: d<T>/dEc from J dx/dEc = -dR/dEc at the answer (one factorisation
of the Newton Jacobian J) is positive on the branch through Ec = 0 (more
heating, a hotter medium) and negative past the fold, where Ec falls as the
medium heats; :func:`determinant_sign` gives the sign of det J (which changes
once at the fold) and :func:`smallest_singular_value` measures how close J
is to singular (it vanishes like sqrt(Ec_c - Ec) at the fold).
"""

from __future__ import annotations

import dataclasses
import logging
import time
from contextlib import contextmanager

import numpy as np
import scipy.sparse.linalg as spla

from fipymodel.balances.base import StepContext
from fipymodel.solvers.acceptance import NO_STEADY_STATE
from fipymodel.solvers.convergence import SolverDivergedError
from fipymodel.solvers.newton import solve_newton
from fipymodel.solvers.newton_system import assemble

__all__ = ["BRACKET", "FIRST_ITERATIONS", "NO_STEADY_STATE", "NoSteadyStateError", "branch",
           "heating_continuation", "runs_away", "smallest_singular_value", "start_heating"]

log = logging.getLogger("fipymodel")

#: relative width of the Ec bracket of the fold at which the continuation stops
BRACKET = 1e-3
#: Newton iterations a continuation step may take before it counts as failed
STEP_ITERATIONS = 12
#: Newton iterations of the first (direct) attempt on a scene that may run away
FIRST_ITERATIONS = 30
#: a narrow bracket is a fold when max T rises this much faster than at Ec = 0
FOLD_SLOPE = 5.0
#: continuation attempts (converged or not) before the march gives up
MAX_ATTEMPTS = 4 * 80
#: continuation steps before the march gives up
MAX_STEPS = 80
#: the branch "through Ec = 0" is started at this fraction of the requested Ec (of 1 at most)
START = 1e-6
#: systems up to this many unknowns get their determinant's sign (one LU)
DETERMINANT_SIZE = 20_000


class NoSteadyStateError(SolverDivergedError):
    """No steady state: the branch through Ec = 0 ends at a fold below the requested Ec."""

    def __init__(self, iteration: int, residuals: dict, *, requested: float,
                 last_converged: float, first_failed: float, lambda_of=None):
        self.requested, self.last_converged = requested, last_converged
        self.fold_bracket = (last_converged, first_failed)
        detail = (f"thermal runaway: the steady branch through Ec = 0 was followed by "
                  f"continuation in Ec up to Ec = {last_converged:.6g} (the last converged); "
                  f"none exists at Ec = {first_failed:.6g}, so the fold lies in "
                  f"[{last_converged:.6g}, {first_failed:.6g}] and the requested Ec = "
                  f"{requested:.6g} is above it")
        if lambda_of is not None:
            detail += (f" (channel: Lambda = beta Pe Ec S^2 L^4 / eta0 = {lambda_of(requested):.6g}"
                       f" requested, fold in [{lambda_of(last_converged):.6g}, "
                       f"{lambda_of(first_failed):.6g}])")
        super().__init__(NO_STEADY_STATE, iteration, residuals,
                         f"lower Ec below {last_converged:.6g} (or beta, or Pe), or run the scene "
                         "as a transient to watch the runaway", detail)


def runs_away(model) -> bool:
    """Whether the scene can have a thermal fold: T acts on the viscosity and heats."""
    energy = model.balance("energy")
    return (energy is not None and energy.Ec > 0
            and "T" in model.flow.viscosity.arguments and model.flow.varies)


@contextmanager
def _heating(model, Ec: float):
    energy = model.balance("energy")
    saved = energy.Ec
    energy.Ec = float(Ec)
    try:
        yield
    finally:
        energy.Ec = saved


def start_heating(Ec: float) -> float:
    """The Ec the branch "through Ec = 0" starts from: ``START`` times the requested Ec,
    and at most ``START`` (Ec = 1e9 started at 1e3, far above the paper scene's fold)."""
    return START * min(Ec, 1.0)


def channel_lambda(scene):
    """Lambda(Ec) = beta Pe Ec S^2 L^4 / eta0 for a straight channel of constant eta0, else None."""
    straight = scene.L0 == scene.L and scene.H1 == scene.H and scene.viscosity == "constant"
    if not straight:
        return None
    S = scene.g + scene.p0 / scene.H
    return lambda Ec: scene.beta * scene.Pe * Ec * S ** 2 * scene.L ** 4 / scene.eta0


def _predicted(state, previous, ratio: float):
    """Secant predictor: ``state + ratio (state - previous)`` (the state itself without
    a previous one)."""
    guess = state.copy()
    if previous is not None:
        for name in guess.fields:
            guess[name] = state[name] + ratio * (state[name] - previous[name])
        guess.flux = state.flux + ratio * (state.flux - previous.flux)
    return guess


def heating_continuation(model, tolerances, *, linear_backend: str = "auto", progress=None):
    """Follow the steady branch from Ec = 0 to the scene's Ec: ``(state, report)``
    on the lower branch, or :class:`NoSteadyStateError` at a fold.

    Each step starts from the secant prediction of the last two states; the
    step doubles after a success and halves after a failure, never reaching
    the smallest Ec that failed.  A bracket narrower than ``BRACKET`` is a
    fold only if max T grows there at least ``FOLD_SLOPE`` times faster in Ec
    than it did from Ec = 0 (at a fold dT/dEc is unbounded); otherwise the
    failure was a step too long, and the march goes on past it."""
    target = model.balance("energy").Ec
    t0 = time.perf_counter()
    step_tol = dataclasses.replace(tolerances,
                                   max_iterations=min(tolerances.max_iterations, STEP_ITERATIONS))
    # the branch starts at a tiny Ec, not at 0: T = 0 solves the homogeneous T rows,
    # whose scale-free residual is O(1) for any rounding noise in T
    start = start_heating(target)
    try:
        with _heating(model, start):
            state, report = solve_newton(model, tolerances=tolerances,
                                         linear_backend=linear_backend)
    except SolverDivergedError as exc:            # a fold below even the start
        raise NoSteadyStateError(0, exc.residuals, requested=target, last_converged=0.0,
                                 first_failed=start,
                                 lambda_of=channel_lambda(model.scene)) from exc
    path = [(start, state, float(np.max(state["T"])))]     # (Ec, state, max T) converged
    failed, failure, step = np.inf, None, 0.5 * min(target, 1.0)
    steps, attempts, iterations = 0, 0, report.iterations
    last_residuals = dict(report.residuals)
    while path[-1][0] < target:
        done = path[-1][0]
        if failed - done <= BRACKET * max(done, start):
            if _at_fold(path):
                raise NoSteadyStateError(steps, last_residuals, requested=target,
                                         last_converged=done, first_failed=failed,
                                         lambda_of=channel_lambda(model.scene)) from failure
            failed, step = np.inf, 4 * (failed - done)          # a step too long, not a fold
        attempts += 1
        if steps >= MAX_STEPS or attempts > MAX_ATTEMPTS:
            raise SolverDivergedError(
                "diverged-continuation", steps, last_residuals,
                f"lower Ec (the branch was followed to Ec = {done:.6g}), or run the scene as a "
                "transient to watch it heat",
                f"continuation in Ec reached Ec = {done:.6g} of {target:.6g} in {steps} steps "
                f"({attempts - 1} attempts) without finding a fold")
        trial = min(done + step, target)
        previous = path[-2] if len(path) > 1 else None
        guess = _predicted(path[-1][1], previous and previous[1],
                           (trial - done) / (done - previous[0]) if previous else 0.0)
        try:
            with _heating(model, trial):
                new, report = solve_newton(model, guess, tolerances=step_tol,
                                           linear_backend=linear_backend, progress=progress)
        except SolverDivergedError as exc:
            log.info("continuation in Ec: no steady state found at Ec = %.6g (%s)", trial,
                     exc.reason)
            last_residuals = dict(exc.residuals) or last_residuals
            failed, failure = trial, exc
            step = 0.5 * (failed - done)
            continue
        steps += 1
        path.append((trial, new, float(np.max(new["T"]))))
        iterations += report.iterations
        last_residuals = dict(report.residuals)
        log.info("continuation in Ec: converged at Ec = %.6g (%d iterations, max T %.6g)", trial,
                 report.iterations, path[-1][2])
        step = min(2.0 * step, 0.5 * (failed - trial)) if np.isfinite(failed) else 2.0 * step
    report.heating_continuation = {"steps": steps, "iterations": iterations,
                                   "wall_time_s": time.perf_counter() - t0}
    return path[-1][1], report


def _at_fold(path) -> bool:
    """Whether max T rose at least ``FOLD_SLOPE`` times faster over the last step
    than over the first (from Ec = 0): the branch turns vertical at a fold."""
    if len(path) < 3:
        return False
    (e0, _, t0), (e1, _, t1) = path[0], path[1]
    (ea, _, ta), (eb, _, tb) = path[-2], path[-1]
    first, last = (t1 - t0) / (e1 - e0), (tb - ta) / (eb - ea)
    return last >= FOLD_SLOPE * first


def newton_matrix(model, state):
    """The Newton Jacobian of every balance at ``state`` (all blocks, one sparse matrix)."""
    return assemble(model, state.copy(), StepContext()).matrix()


def determinant_sign(matrix) -> int:
    """The sign of det(matrix) from its LU factors (SuperLU, rows and columns permuted)."""
    lu = spla.splu(matrix.tocsc(), permc_spec="COLAMD")
    sign = int(np.prod(np.sign(lu.U.diagonal())))
    for perm in (lu.perm_r, lu.perm_c):
        sign *= _parity(perm)
    return sign


def _parity(perm: np.ndarray) -> int:
    seen = np.zeros(perm.size, dtype=bool)
    parity = 1
    for start in range(perm.size):
        if seen[start]:
            continue
        length, i = 0, start
        while not seen[i]:
            seen[i] = True
            i = perm[i]
            length += 1
        parity *= -1 if length % 2 == 0 else 1
    return parity


def branch(model, state) -> str:
    """"lower" or "upper" by the sign of d<T>/dEc along the branch at ``state``: the
    tangent dx/dEc = J^-1 d(-R)/dEc (R is linear in Ec: a difference of two
    assemblies), <T> the volume mean of T; or why it was not determined."""
    if not runs_away(model):
        return "only branch (no thermal fold: beta = 0 or Ec = 0)"
    size = sum(n for _, n in model.flow.system_unknowns) + model.disc.nc * (
        len(model.unknowns) - 3)
    if size > DETERMINANT_SIZE:
        return f"not determined ({size} unknowns: above {DETERMINANT_SIZE} for one LU)"
    Ec = model.balance("energy").Ec
    system = assemble(model, state.copy(), StepContext())
    with _heating(model, 2.0 * Ec):
        hotter = assemble(model, state.copy(), StepContext()).vector()
    lu = spla.splu(system.matrix().tocsc(), permc_spec="COLAMD")
    tangent = system.by_name(lu.solve((hotter - system.vector()) / Ec))["T"]
    volumes = np.asarray(model.disc.mesh.cellVolumes)
    return "lower" if float(np.sum(volumes * tangent)) > 0 else "upper"


def smallest_singular_value(model, state, iterations: int = 40) -> float:
    """sigma_min of the Newton Jacobian by inverse iteration on (J^T J)^-1 (one LU)."""
    J = newton_matrix(model, state).tocsc()
    lu = spla.splu(J, permc_spec="COLAMD")
    x = np.random.default_rng(0).standard_normal(J.shape[0])
    sigma = np.inf
    for _ in range(iterations):
        y = lu.solve(lu.solve(x, trans="T"))
        norm = np.linalg.norm(y)
        sigma, x = 1.0 / np.sqrt(norm / np.linalg.norm(x)), y / norm
    return float(sigma)
