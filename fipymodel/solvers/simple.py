"""SIMPLE / SIMPLEC pressure-velocity coupling (segregated steady solver).

One sweep, with under-relaxation alpha_u of the momentum and alpha_p of the
pressure:

1. momentum predictor: ``(A + (1 - alpha_u)/alpha_u a_P) v* = b - V grad p + T(v)
   [+ V kappa rot omega] + (1 - alpha_u)/alpha_u a_P v`` for both components with
   one factorisation (the transpose viscous term T and a micropolar medium's
   rot omega are lagged; its vortex viscosity kappa joins the diffusion in A);
2. Rhie-Chow fluxes F* of (v*, p) with the unrelaxed D = V / a_P;
3. pressure correction, a FiPy ``DiffusionTerm(coeff=Dc_f)`` for p' with
   p' = 0 on open faces (assembled through its map of ``fv/term_maps.py``, read
   from FiPy once): ``div(Dc grad p') = sum_f F*``; ``Dc = alpha_u V / a_P``
   (SIMPLE) or ``V / (a_P / alpha_u - sum a_nb)`` (SIMPLEC);
4. corrections ``v = v* - Dc grad p'``, ``p += alpha_p p'``, ``F = F* - Dc_f A_f dp'/dn``.

A compressible medium (``simple_compressible.py``): the predictor carries the
weight rho g and the bulk term grad(lambda div v) of the last volume fluxes
(explicit); the correction balances the mass fluxes m' = rho_f* F' + F* (d rho/dp)_f p'.

The relaxation only shapes the path: the converged fields make the same
unrelaxed residuals vanish as the coupled solver (see ``coupled.py``).
Matrices and factorisations are reused while their coefficients are frozen
(constant viscosity without inertia).
"""

from __future__ import annotations

import time

import numpy as np
import scipy.sparse as sp
import fipy

from fipymodel.balances.base import State, StepContext
from fipymodel.fv.term_maps import DiffusionMap
from fipymodel.laws.law_vocabulary import LawRangeError
from fipymodel.laws.viscosity import ViscosityError
from fipymodel.parameter import choice
from fipymodel.parameter_tables.solvers import (RELAX_PRESSURE, RELAX_VELOCITY, SIMPLE_PARAMETERS,
                                                VARIANTS)
from fipymodel.solvers.convergence import Monitor, SolverDivergedError, Tolerances
from fipymodel.solvers.linear import DirectSolver, LinearSolveError
from fipymodel.solvers.newton import segregated_update, transport_solver
from fipymodel.solvers.report import SolveReport
from fipymodel.solvers.simple_compressible import CompressibleCorrection

__all__ = ["solve_simple", "SIMPLE_PARAMETERS", "VARIANTS"]

#: ``solve_simple``'s ``variant``: the ``solver`` parameter's SIMPLE values
VARIANT = choice("variant", VARIANTS, "simplec", "SIMPLE or SIMPLEC correction",
                 used_by="simple")

#: sweeps within which a SIMPLE(C) residual not yet at round-off halves: the
#: paper and funnel scenes at n = 20 (SIMPLEC, 0.9) lose a factor 0.64 per 4
#: sweeps near 1e-14, so 50 sweeps (a factor 3e-3) without halving is stagnation
SWEEPS_PER_HALVING = 50


class _PressureCorrection:
    """``div(Dc grad p') = sum_f F*`` as a FiPy ``DiffusionTerm`` with p' = 0 on open faces
    (its map: the matrix of ``Dc_f`` is a sparse product)."""

    def __init__(self, disc):
        self.disc = disc
        mesh = disc.mesh
        self.var = fipy.CellVariable(mesh=mesh, name="p'")
        if not disc.closed:
            self.var.constrain(0.0, where=fipy.FaceVariable(mesh=mesh, value=disc.ops.open) > 0.5)
        self.diffusion = None                 # DiffusionMap(p'), built on first use
        self.solver = DirectSolver()

    def factorize(self, dc_face: np.ndarray) -> None:
        if self.diffusion is None:
            self.diffusion = DiffusionMap(self.var)
        L = self.diffusion.matrix(dc_face)
        if self.disc.closed:
            col, row = self.disc.mean_pressure_border()
            L = sp.bmat([[L, col], [row, None]])
        self.solver.factorize(L)

    def solve(self, flux_star: np.ndarray) -> np.ndarray:
        rhs = self.disc.ops.S @ flux_star
        if self.disc.closed:
            rhs = np.append(rhs, 0.0)
        return self.solver.solve(rhs)[:self.disc.nc]


class _Sweep:
    """One SIMPLE(C) sweep's algorithm steps (see the module docstring)."""

    def __init__(self, model, variant: str, alpha_u: float, alpha_p: float, report: SolveReport):
        self.model, self.flow, self.disc = model, model.flow, model.flow.disc
        self.variant, self.alpha_u, self.alpha_p = variant, alpha_u, alpha_p
        self.report = report
        self.momentum_solver = DirectSolver()
        self.radial_solver = DirectSolver()       # vx of an axisymmetric section (hoop term)
        self.correction = _PressureCorrection(self.disc)
        medium = self.flow.medium
        #: a compressible medium's pressure correction (None: incompressible)
        self.compressible = None if medium is None else CompressibleCorrection(self.disc, medium)
        self.transport = transport_solver()
        #: momentum coefficients frozen: constant viscosity, no inertia (the
        #: other balances change only the momentum's right-hand side)
        self.frozen = not self.disc.inertia and not self.flow.varies
        self.mom = None

    def residuals(self, state: State) -> dict[str, float]:
        """Assemble the momentum system at ``state`` (new fluxes) and every residual."""
        t0 = time.perf_counter()
        self.eta_face = self.flow.eta_face(state)
        # (a compressible medium's weight rho g changes the right-hand side)
        if not (self.frozen and self.mom is not None) or self.compressible is not None:
            self.mom = self.flow.momentum(state, self.eta_face)
        self.D = self.disc.face_D(self.mom.a_p)
        state.flux = self.disc.face_flux(state, self.D)
        if self.compressible is not None:       # mass fluxes m = rho_f F of the volume fluxes F
            state.volume_flux = state.flux
            state.flux = self.flow.medium.face_rho(state, state.flux) * state.flux
        lin = self.flow.residuals_of(state, self.mom, self.eta_face)
        self.report.timings.add("assembly", time.perf_counter() - t0)
        for balance in self.model.transported:
            lin.update(balance.residuals(state, StepContext()))
        return lin

    def predictor(self, state: State):
        """Relaxed momentum predictor v* (transpose term lagged) and the correction coefficient."""
        t0 = time.perf_counter()
        disc, mom, alpha_u = self.disc, self.mom, self.alpha_u
        extra = (1.0 - alpha_u) / alpha_u * mom.a_p
        bx = mom.bx - disc.vgrad_p[0](state["p"]) + extra * state["vx"]
        by = mom.by - disc.vgrad_p[1](state["p"]) + extra * state["vy"]
        if self.flow.transpose_term:
            ((Txu, Txw), (Tyu, Tyw)), (cx, cy) = disc.transpose_operator(self.eta_face)
            bx += Txu @ state["vx"] + Txw @ state["vy"] + cx
            by += Tyu @ state["vx"] + Tyw @ state["vy"] + cy
        spin = self.flow.spin_force(state)
        if spin is not None:           # kappa rot omega, lagged like the transpose term
            bx, by = bx + spin[0], by + spin[1]
        if self.compressible is not None:    # V grad(lambda div v) of the last volume fluxes
            tx, ty = self.flow.compressible.bulk_force(state)
            bx, by = bx + tx, by + ty
        if self.variant == "simplec":
            neighbours = -(np.asarray(mom.A.sum(axis=1)).ravel() - mom.A.diagonal())
            dc_cell = disc.ops.volumes / (mom.a_p / alpha_u - neighbours)
        else:
            dc_cell = alpha_u * disc.ops.volumes / mom.a_p
        dc_face = disc.ops.interpolate_cell_field(dc_cell) * disc.not_wall
        self.report.timings.add("assembly", time.perf_counter() - t0)
        if not (self.frozen and self.momentum_solver.factorizations):
            self.momentum_solver.factorize(mom.A + sp.diags(extra))
            if mom.hoop is not None:      # the radial equation has a diagonal of its own
                self.radial_solver.factorize(mom.matrix(0) + sp.diags(extra))
        radial = self.momentum_solver if mom.hoop is None else self.radial_solver
        star = State({"vx": radial.solve(bx), "vy": self.momentum_solver.solve(by),
                      "p": state["p"]}, state.flux)
        return star, dc_cell, dc_face

    def correct(self, state: State, star: State, dc_cell, dc_face) -> None:
        """Pressure correction p' and the corrected velocity, pressure and fluxes."""
        disc = self.disc
        flux_star = disc.face_flux(star, self.D)
        if self.compressible is not None:
            self.compressible.correct(state, star, dc_cell, dc_face, flux_star, self.alpha_p)
            return
        if not (self.frozen and self.correction.solver.factorizations):
            t0 = time.perf_counter()
            self.correction.factorize(dc_face)
            self.report.timings.add("assembly", time.perf_counter() - t0)
        p_corr = self.correction.solve(flux_star)
        state["vx"] = star["vx"] - dc_cell * (disc.grad_p[0].M @ p_corr)
        state["vy"] = star["vy"] - dc_cell * (disc.grad_p[1].M @ p_corr)
        state["p"] = state["p"] + self.alpha_p * p_corr
        state.flux = flux_star - dc_face * disc.ops.areas * (disc.p_normal_grad.M @ p_corr)

    def transport_update(self, state: State) -> None:
        if self.model.transported:
            t0 = time.perf_counter()
            segregated_update(self.model, state, StepContext(), self.transport)
            self.report.timings.add(self.model.transported[0].name, time.perf_counter() - t0)


def _density_stop(exc: LawRangeError, iteration: int, residuals: dict,
                  compressible: bool) -> SolverDivergedError:
    """``diverged-law``: a compressible medium's law (the density's) out of its range, at the
    first guess (the law's fault) or where the sweeps carried the fields; a ViscosityError
    (``steady.py`` asks whether T ran away) and an incompressible medium's go on as they are."""
    if isinstance(exc, ViscosityError) or not compressible:
        raise exc
    hint = (exc.hint if iteration == 0 else "the sweeps drove a law out of its range: lower "
            "relax_velocity (e.g. 0.8) and relax_pressure (e.g. 0.1), or use solver='coupled'")
    return SolverDivergedError("diverged-law", iteration, residuals, hint, str(exc))


def solve_simple(model, state: State | None = None, *,
                 tolerances: Tolerances = Tolerances(max_iterations=20000),
                 relax_velocity: float = RELAX_VELOCITY.default,
                 relax_pressure: float = RELAX_PRESSURE.default,
                 variant: str = VARIANT.default, strict: bool = True,
                 progress=None) -> tuple[State, SolveReport]:
    """Steady flow (and the other balances) by SIMPLE or SIMPLEC sweeps.

    ``variant="simplec"`` (default) uses the SIMPLEC correction coefficient
    and full pressure correction (``relax_pressure`` is then ignored: the
    report's ``relaxation`` holds the factors used).
    """
    variant = VARIANT.check(variant)
    alpha_u = RELAX_VELOCITY.check(relax_velocity)
    relax_pressure = RELAX_PRESSURE.check(relax_pressure)    # checked even when SIMPLEC ignores it
    alpha_p = 1.0 if variant == "simplec" else relax_pressure
    state = state if state is not None else model.initial_state()
    report = SolveReport(solver=variant, relaxation={"velocity": alpha_u, "pressure": alpha_p})
    names = list(model.flow.residual_names) + [n for b in model.transported
                                               for n in b.residual_names]
    monitor = Monitor(tolerances=tolerances.for_residuals(names),
                      growth_limit=tolerances.growth_limit,
                      max_iterations=tolerances.max_iterations, label=variant,
                      hint="lower relax_velocity (e.g. 0.7) and relax_pressure (e.g. 0.1)",
                      progress=progress, stagnation_window=SWEEPS_PER_HALVING,
                      history=report.history)
    sweep = _Sweep(model, variant, alpha_u, alpha_p, report)
    compressible = sweep.compressible is not None
    t_start = time.perf_counter()
    residuals = {}
    iteration = 0
    for iteration in range(tolerances.max_iterations + 1):
        try:
            residuals = sweep.residuals(state)
        except LawRangeError as exc:     # a density out of range
            raise _density_stop(exc, iteration, residuals, compressible) from exc
        if monitor.check(iteration, residuals):
            break
        if iteration == tolerances.max_iterations:
            monitor.not_converged(iteration, residuals, strict)
            break
        try:
            star, dc_cell, dc_face = sweep.predictor(state)
            sweep.correct(state, star, dc_cell, dc_face)
        except LinearSolveError as exc:
            raise SolverDivergedError("diverged-linear-solve", iteration, residuals,
                                      "lower the relaxation factors", str(exc)) from exc
        except LawRangeError as exc:     # a density out of range
            raise _density_stop(exc, iteration, residuals, compressible) from exc
        sweep.transport_update(state)
    report.reason, report.iterations, report.residuals = monitor.reason, iteration, residuals
    report.linear = sweep.momentum_solver.stats()
    report.linear += sweep.correction.solver.stats()
    if sweep.compressible is not None:
        report.linear += sweep.compressible.solver.stats()
    report.timings.linear = report.linear.factor_time + report.linear.solve_time
    report.linear += sweep.transport.stats()
    report.timings.total = time.perf_counter() - t_start
    return state, report
