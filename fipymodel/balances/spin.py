"""Spin balance: the micropolar medium (MODEL.md section 9, Eringen's isotropic fluid).

    s J (d omega/dt + v . grad omega) = gamma lap omega + kappa (curl v - 2 omega)

with vortex viscosity kappa > 0, spin-gradient viscosity gamma > 0 and spin
inertia s J.  The momentum balance gains ``kappa lap v + kappa rot omega``,
``rot omega = (d omega/dy, -d omega/dx)``: :class:`SpinCoupling` holds those
two terms for the flow balance (the vortex viscosity joins the momentum
``DiffusionTerm``; rot omega is a Gauss gradient of omega's face values).

FiPy terms of the omega rows: ``-DiffusionTerm(gamma) + ImplicitSourceTerm(2
kappa)`` (plus ``s J`` times ``UpwindConvectionTerm`` when s > 0), and the
source ``kappa curl v`` with curl v = d vy/dx - d vx/dy from Gauss gradients
of the velocity face values.  Boundary conditions: walls omega = 0
(``spin_walls = "zero"``), inlet omega = 0 (``spin_inlet = "zero"``) or zero
normal gradient (``"zero-gradient"``: fully developed inflow), outlet zero
normal gradient.  Steady Newton path; SIMPLE and transients with the spin
balance are not built yet (the scene refuses them, naming why).
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp
import fipy

from fipymodel.balances.base import (FLUX, Balance, Linearization, Rows, State, StepContext,
                                     Unknown, scale_free_norm)
from fipymodel.fv.operators import Affine, term_matrix
from fipymodel.parameter import choice, number, used_by

__all__ = ["SpinBalance", "SpinCoupling"]


class SpinCoupling:
    """The micropolar terms of the momentum rows: kappa lap v (in the diffusion
    coefficient) and kappa rot omega, and omega's face values (its boundary conditions)."""

    def __init__(self, disc, *, kappa: float, inlet: str):
        self.disc = disc
        self.kappa = float(kappa)
        ops = disc.ops
        inlet_faces = np.asarray(disc.grid.inlet, dtype=bool)
        #: faces where omega has zero normal gradient (the rest: omega = 0)
        self.zero_gradient = np.asarray(disc.grid.outlet, dtype=bool) | (
            inlet_faces if inlet == "zero-gradient" else np.zeros_like(inlet_faces))
        zero_grad_pick = sp.diags(self.zero_gradient.astype(float)) @ ops.first
        face = Affine((ops.average + zero_grad_pick).tocsr(), np.zeros(ops.nf))
        V = sp.diags(ops.volumes)
        #: V d omega / dx and V d omega / dy (Gauss)
        self.v_grad = [Affine((V @ ops.cell_gradient(face, k).M).tocsr(), np.zeros(ops.nc))
                       for k in (0, 1)]

    def rot(self, omega: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """V kappa rot omega = V kappa (d omega/dy, -d omega/dx)."""
        return (self.kappa * self.v_grad[1](omega), -self.kappa * self.v_grad[0](omega))

    def momentum_blocks(self) -> tuple[sp.csr_matrix, sp.csr_matrix]:
        """d(R_x, R_y)/d omega: the residual carries -V kappa rot omega."""
        return (-self.kappa * self.v_grad[1].M, self.kappa * self.v_grad[0].M)


class SpinBalance(Balance):
    """The microrotation rate omega on the flow discretisation."""

    name = "spin"
    residual_names = ("spin",)
    unknowns = (Unknown("omega", "microrotation rate", "1"),)
    parameters = used_by(
        "spin",
        number("kappa", float, 0.0, 0.0, 1e6,
               "vortex viscosity (0: no micro-rotation coupling, spin balance left out)"),
        number("gamma", float, 0.0, 0.0, 1e6,
               "spin-gradient viscosity (required > 0 when kappa > 0)"),
        number("s", float, 0.0, 0.0, 1e6,
               "spin inertia factor J*/H^2 (squared radius of gyration over H^2)"),
        choice("spin_walls", ("zero",), "zero", "omega on the walls: zero (strict adherence)"),
        choice("spin_inlet", ("zero", "zero-gradient"), "zero",
               "omega on the inlet: zero (fresh grains without spin) or zero-gradient "
               "(fully developed inflow)"))

    def __init__(self, disc, coupling: SpinCoupling, *, gamma: float, s: float):
        self.bind(disc)
        self.coupling = coupling
        self.kappa, self.gamma, self.s = coupling.kappa, float(gamma), float(s)
        mesh = disc.mesh
        self.var = fipy.CellVariable(mesh=mesh, name="omega")
        fixed = np.asarray(mesh.exteriorFaces, dtype=bool) & ~coupling.zero_gradient
        self.var.constrain(0.0, where=fipy.FaceVariable(mesh=mesh, value=fixed) > 0.5)
        self.var.faceGrad.constrain(
            0.0, where=fipy.FaceVariable(mesh=mesh, value=coupling.zero_gradient) > 0.5)
        ops = disc.ops
        A, _ = term_matrix(-fipy.DiffusionTerm(coeff=self.gamma)
                           + fipy.ImplicitSourceTerm(coeff=2 * self.kappa), self.var)
        #: the steady, field-independent part of the omega rows
        self.operator = A
        V = sp.diags(ops.volumes)
        #: V d vx/dy and V d vy/dx (Gauss, with the velocity's face values)
        self.v_dvx_dy = (V @ ops.cell_gradient(disc.v_face[0], 1).M).tocsr()
        self.v_dvy_dx = (V @ ops.cell_gradient(disc.v_face[1], 0).M).tocsr()
        if self.s:
            raise NotImplementedError("spin inertia s > 0 is not built yet")

    def initial_fields(self, kind: str) -> dict[str, np.ndarray]:
        return {"omega": np.zeros(self.disc.nc)}

    def curl_source(self, state: State) -> np.ndarray:
        """V kappa curl v = V kappa (d vy/dx - d vx/dy)."""
        return self.kappa * (self.v_dvy_dx @ state["vy"] - self.v_dvx_dy @ state["vx"])

    def linearize(self, state: State, ctx: StepContext) -> Linearization:
        omega = state["omega"]
        source = self.curl_source(state)
        r = self.operator @ omega - source
        residuals = {"spin": scale_free_norm(r, abs(self.operator) @ np.abs(omega)
                                             + np.abs(source))}

        def rows(columns) -> Rows:
            return Rows({"omega": -r}, {("omega", "omega"): self.operator,
                                        ("omega", "vx"): self.kappa * self.v_dvx_dy,
                                        ("omega", "vy"): -self.kappa * self.v_dvy_dx})
        return Linearization(residuals, rows)

    def residuals(self, state: State, ctx: StepContext) -> dict[str, float]:
        return self.linearize(state, ctx).residuals

    def segregated_system(self, state: State, ctx: StepContext) -> dict[str, tuple]:
        return {"omega": (self.operator, self.curl_source(state))}

    def terms(self, transient: bool) -> dict[str, list[str]]:
        return {"spin": [f"DiffusionTerm: gamma lap omega, gamma = {self.gamma:g}",
                         f"ImplicitSourceTerm: 2 kappa omega, kappa = {self.kappa:g}",
                         "source: kappa curl v (Gauss gradients of the velocity)"]}

    def boundary_conditions(self) -> list[str]:
        inlet = "zero normal gradient" if self.coupling.zero_gradient[
            np.asarray(self.disc.grid.inlet, dtype=bool)].any() else "omega = 0"
        return ["walls: omega = 0", f"inlet: {inlet} of omega" if "gradient" in inlet
                else "inlet: omega = 0", "outlet: zero normal gradient of omega"]
