"""Spin balance: the micropolar medium (docs/model.md section 9, Eringen's isotropic fluid).

    s J (d omega/dt + v . grad omega) = gamma lap omega + kappa (curl v - 2 omega)

with vortex viscosity kappa > 0, spin-gradient viscosity gamma > 0 and spin
inertia s J.  The momentum balance gains ``kappa lap v + kappa rot omega``,
``rot omega = (d omega/dy, -d omega/dx)``: :class:`SpinCoupling` holds those
two terms for the flow balance (the vortex viscosity joins the momentum
``DiffusionTerm``; rot omega is a Gauss gradient of omega's face values).

The omega rows are a transported scalar (``scalar_transport.py``) with the
capacity s J: ``s J [TransientTerm + UpwindConvectionTerm(F)]`` (only when
s > 0; the convection through its map of ``fv/term_maps.py``) plus the
constant rows ``- DiffusionTerm(gamma) + ImplicitSourceTerm(2 kappa)`` and
the source ``kappa curl v``
with curl v = d vy/dx - d vx/dy from Gauss gradients of the velocity face
values.  Boundary conditions: walls omega = 0 (``spin_walls = "zero"``) or
omega = curl(v)/2 (``"half-vorticity"``: the wall's normal derivative of the
tangential velocity, as the viscous wall flux takes it), inlet omega = 0
(``spin_inlet = "zero"``) or zero normal gradient (``"zero-gradient"``: fully
developed inflow), outlet zero normal gradient.

Newton blocks: ``d/d omega`` (the operator), ``d/d(vx, vy)`` (curl source and
half-vorticity wall values), ``d/dF`` (convection, ``s J S diag(omega_up)``)
and ``d/dJ`` (``s (C omega + V (omega - omega_old)/dt)``).

In a compressible medium (docs/model.md section 15) omega is per unit mass:
the fluxes F are the mass fluxes m, so the inertia is ``s J div(m omega)``
(rho s J D omega/Dt with the mass balance), a time step stores
``s J V (rho omega - rho_old omega_old) / dt``; the couples (gamma lap omega,
kappa (curl v - 2 omega)) stay per unit volume.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp
import fipy

from fipymodel.balances.base import State, StepContext, Unknown
from fipymodel.balances.scalar_transport import ScalarTransportBalance, SourceRates
from fipymodel.fv.operators import Affine, term_matrix
from fipymodel.parameter_tables.balances import SPIN_PARAMETERS, SPIN_WALLS

__all__ = ["SpinBalance", "SpinCoupling", "SPIN_WALLS"]



def _half_vorticity(disc):
    """omega on the wall faces, ``curl(v)/2 = Wx vx + Wy vy + w0``, as (Wx, Wy, w0).

    On a wall v is uniform along the face, so curl v is the outward normal
    derivative of the tangential component, ``n_x dvy/dn - n_y dvx/dn``, taken
    as the momentum's viscous wall flux takes it, ``(v_b - v_P)/d``: the
    discrete wall shear balances the load exactly, so plane Poiseuille flow
    keeps omega = curl(v)/2 to round-off (a second-order one-sided derivative
    of the discrete velocity made omega first order).
    """
    ops = disc.ops
    on = ops.wall.astype(float)
    gx, gy = disc.v_normal_grad
    Wx = (sp.diags(-0.5 * on * ops.normals[1]) @ gx.M).tocsr()
    Wy = (sp.diags(0.5 * on * ops.normals[0]) @ gy.M).tocsr()
    return Wx, Wy, 0.5 * on * (ops.normals[0] * gy.c - ops.normals[1] * gx.c)


class SpinCoupling:
    """The micropolar terms of the momentum rows: kappa lap v (in the diffusion
    coefficient) and kappa rot omega, and omega's face values (its boundary conditions)."""

    def __init__(self, disc, *, kappa: float, inlet: str, walls: str = "zero",
                 wall_value: np.ndarray | None = None):
        """``wall_value``: omega prescribed on the wall faces (default 0; a
        manufactured solution's exact values); half-vorticity walls add curl(v)/2."""
        self.disc = disc
        self.kappa = float(kappa)
        self.walls = walls
        ops = disc.ops
        # only open faces are inlet or outlet: in a closed box they are walls
        inlet_faces = disc.inlet_faces
        #: faces where omega has zero normal gradient (the rest: a prescribed value)
        self.zero_gradient = disc.outlet_faces | (
            inlet_faces if inlet == "zero-gradient" else np.zeros_like(inlet_faces))
        #: faces where omega = 0 is prescribed as inflow value (the zero inlet)
        self.inflow = np.where(inlet_faces & ~self.zero_gradient, 0.0, np.nan)
        zero_grad_pick = sp.diags(self.zero_gradient.astype(float)) @ ops.first
        face = Affine((ops.average + zero_grad_pick).tocsr(), np.zeros(ops.nf))
        V = sp.diags(ops.volumes)
        #: V d omega / dx and V d omega / dy: the Gauss sums of omega's face values (on an
        #: axisymmetric section the radial one is (1/r) d(r omega)/dr, the axial component of
        #: the curl of the azimuthal omega: rot omega keeps its plane form)
        self.v_grad = [Affine((V @ ops.gauss_gradient(face, k).M).tocsr(), np.zeros(ops.nc))
                       for k in (0, 1)]
        #: omega / r per cell of an axisymmetric section (the Gauss sum less it is d omega/dr)
        self.over_r = ops.area_moment[0] if ops.area_moment[0].any() else None
        #: omega prescribed on the wall faces, and the half-vorticity walls'
        #: dependence on the velocity (or None)
        self.wall_value = (np.zeros(ops.nf) if wall_value is None
                           else np.where(ops.wall, np.asarray(wall_value, dtype=float), 0.0))
        self.wall_rate = _half_vorticity(disc) if walls == "half-vorticity" else None
        #: whether omega on the walls is anything but zero
        self.walls_nonzero = self.wall_rate is not None or bool(self.wall_value.any())
        #: V d(wall omega)/d(x, y): S diag(A n_k) on the wall faces
        self.wall_gauss = [(ops.S @ sp.diags(ops.areas * ops.normals[k])).tocsr()
                           for k in (0, 1)]

    def wall_omega(self, state: State) -> np.ndarray:
        """omega on the faces from the wall condition (zero off the walls)."""
        if self.wall_rate is None:
            return self.wall_value
        Wx, Wy, w0 = self.wall_rate
        return self.wall_value + Wx @ state["vx"] + Wy @ state["vy"] + w0

    def _volume_gradient(self, state: State) -> tuple[np.ndarray, np.ndarray]:
        """V grad omega (Gauss, with the wall values)."""
        omega = state["omega"]
        gx, gy = self.v_grad[0](omega), self.v_grad[1](omega)
        if self.walls_nonzero:
            wall = self.wall_omega(state)
            gx, gy = gx + self.wall_gauss[0] @ wall, gy + self.wall_gauss[1] @ wall
        return gx, gy

    def omega_gradient(self, state: State) -> tuple[np.ndarray, np.ndarray]:
        """grad omega per cell (Gauss, with omega's boundary values; less omega / r
        radially on an axisymmetric section)."""
        V = self.disc.ops.volumes
        gx, gy = self._volume_gradient(state)
        if self.over_r is not None:
            return gx / V - self.over_r * state["omega"], gy / V
        return gx / V, gy / V

    def omega_gradient_matrices(self) -> tuple[sp.csr_matrix, sp.csr_matrix]:
        """d(grad omega)/d omega per cell (the wall values' velocity part left out)."""
        inv = sp.diags(1.0 / self.disc.ops.volumes)
        Mx = inv @ self.v_grad[0].M
        if self.over_r is not None:
            Mx = Mx - sp.diags(self.over_r)
        return Mx.tocsr(), (inv @ self.v_grad[1].M).tocsr()

    def rot(self, state: State) -> tuple[np.ndarray, np.ndarray]:
        """V kappa rot omega = V kappa (d omega/dy, -d omega/dx)."""
        gx, gy = self._volume_gradient(state)
        return self.kappa * gy, -self.kappa * gx

    def momentum_blocks(self, columns) -> dict[tuple[str, str], sp.spmatrix]:
        """d(R_x, R_y)/d(omega, vx, vy): the residual carries -V kappa rot omega
        (omega's blocks when omega is in the system's ``columns``)."""
        k = self.kappa
        blocks = ({("vx", "omega"): -k * self.v_grad[1].M, ("vy", "omega"): k * self.v_grad[0].M}
                  if "omega" in columns else {})
        if self.wall_rate is not None:
            Gx, Gy = self.wall_gauss
            for name, W in (("vx", self.wall_rate[0]), ("vy", self.wall_rate[1])):
                blocks[("vx", name)] = (-k * Gy @ W).tocsr()
                blocks[("vy", name)] = (k * Gx @ W).tocsr()
        return blocks


class SpinBalance(ScalarTransportBalance):
    """The microrotation rate omega on the flow discretisation."""

    name = "spin"
    residual_names = ("spin",)
    #: a closed domain is fine: omega needs no inflow
    needs_inflow = False
    unknowns = (Unknown("omega", "microrotation rate", "1"),)
    rows_per_h = False
    holds_idle_cells = False
    parameters = SPIN_PARAMETERS

    def __init__(self, disc, coupling: SpinCoupling, *, gamma: float, s: float,
                 J0: float = 1.0, source: np.ndarray | None = None):
        """``J0``: the microinertia where the state has no J field (no grinding);
        ``source``: an extra couple per unit volume on the right-hand side
        (manufactured solutions)."""
        self.bind(disc)
        self.coupling = coupling
        self.kappa, self.gamma, self.s = coupling.kappa, float(gamma), float(s)
        self.J0 = float(J0)
        mesh = disc.mesh
        var = fipy.CellVariable(mesh=mesh, name="omega")
        fixed = np.asarray(mesh.exteriorFaces, dtype=bool) & ~coupling.zero_gradient
        var.constrain(0.0, where=fipy.FaceVariable(mesh=mesh, value=fixed) > 0.5)
        var.faceGrad.constrain(
            0.0, where=fipy.FaceVariable(mesh=mesh, value=coupling.zero_gradient) > 0.5)
        ops = disc.ops
        A, _ = term_matrix(-fipy.DiffusionTerm(coeff=self.gamma)
                           + fipy.ImplicitSourceTerm(coeff=2 * self.kappa), var)
        if disc.grid.axisymmetric:          # the azimuthal omega's -gamma omega / r^2
            r = np.asarray(mesh.cellCenters[0])
            A = (A + sp.diags(self.gamma * ops.volumes / r ** 2)).tocsr()
        #: the steady, field-independent part of the omega rows
        self.operator = A
        self.transported = self.stores = bool(self.s)       # the inertia s J, when s > 0
        self.setup_transport(var, field="omega", inflow=coupling.inflow,
                             transported=self.transported, diffusion=(A, np.zeros(ops.nc)))
        V = sp.diags(ops.volumes)
        dvy_dx, dvx_dy = disc.curl_operators()
        #: V d vx/dy and V d vy/dx (Gauss, with the velocity's face values)
        self.v_dvx_dy = (V @ dvx_dy.M).tocsr()
        self.v_dvy_dx = (V @ dvy_dx.M).tocsr()
        # the diffusion's wall part with omega_b: -S diag(gamma A_f / d_f) omega_b
        on = ops.wall.astype(float)
        self.wall_diffusion = (-ops.S @ sp.diags(on * self.gamma * ops.areas / ops.dist)).tocsr()
        self.source = (np.zeros(ops.nc) if source is None
                       else ops.volumes * np.asarray(source, dtype=float))
        self._velocity_derivatives = None

    def initial_fields(self, kind: str) -> dict[str, np.ndarray]:
        return {"omega": np.zeros(self.disc.nc)}

    def curl_source(self, state: State) -> np.ndarray:
        """V kappa curl v = V kappa (d vy/dx - d vx/dy) (with a moving wall's part)."""
        return 2 * self.kappa * self.disc.ops.volumes * self.disc.half_vorticity(state)

    def capacity(self, state: State):
        """sigma = s J (J0 where the state has no J), dsigma/dJ = s."""
        J = state.get("J")
        sJ = self.s * (J if J is not None else np.full(self.disc.nc, self.J0))
        return sJ, ({"J": np.full(self.disc.nc, self.s)} if J is not None else {})

    def storage_density(self, state: State, ctx: StepContext) -> tuple | None:
        """``(rho, rho_old, {f: d rho/df})`` of a compressible medium's storage
        s J V (rho omega - rho_old omega_old) / dt (omega per unit mass)."""
        medium = getattr(self.disc, "medium", None)
        if medium is None or not (ctx.transient and self.stores):
            return None
        old = ctx.old if ctx.old is not None else state
        return medium.rho(state), medium.rho(old), medium.derivatives(state)

    def source_rates(self, state: State) -> SourceRates:
        """V q = V kappa curl v + the extra couple - the walls' omega through the
        diffusion; explicit (the vorticity is the flow's)."""
        b = self.curl_source(state) + self.source
        if self.coupling.walls_nonzero:
            b = b - self.wall_diffusion @ self.coupling.wall_omega(state)
        zero = np.zeros(self.disc.nc)
        return SourceRates(zero, b / self.disc.ops.volumes, zero)

    def source_derivatives(self, state: State, rates: SourceRates, columns) -> dict:
        """dq/d(vx, vy): the curl source and the half-vorticity walls (per volume;
        constant, built on first use)."""
        if self._velocity_derivatives is None:
            k, inv_V = self.kappa, sp.diags(1.0 / self.disc.ops.volumes)
            d_vx, d_vy = -k * self.v_dvx_dy, k * self.v_dvy_dx
            if self.coupling.wall_rate is not None:
                Wx, Wy, _ = self.coupling.wall_rate
                d_vx, d_vy = d_vx - self.wall_diffusion @ Wx, d_vy - self.wall_diffusion @ Wy
            self._velocity_derivatives = {"vx": (inv_V @ d_vx).tocsr(),
                                          "vy": (inv_V @ d_vy).tocsr()}
        return self._velocity_derivatives

    def terms(self, transient: bool) -> dict[str, list[str]]:
        lines = []
        mass = getattr(self.disc, "medium", None) is not None
        if self.s:
            if transient:
                lines.append(f"storage s J d(rho omega)/dt, s = {self.s:g}" if mass else
                             f"TransientTerm: s J d omega/dt, s = {self.s:g}")
            lines.append("UpwindConvectionTerm: s J div(rho v omega) (mass fluxes)" if mass
                         else "UpwindConvectionTerm: s J v . grad omega (Rhie-Chow fluxes)")
        lines += [f"DiffusionTerm: gamma lap omega, gamma = {self.gamma:g}"]
        if self.disc.grid.axisymmetric:
            lines.append("ImplicitSourceTerm: gamma omega / r^2 (the azimuthal omega; "
                         "axisymmetric)")
        lines += [
                  f"ImplicitSourceTerm: 2 kappa omega, kappa = {self.kappa:g}",
                  "source: kappa curl v (Gauss gradients of the velocity)"]
        return {"spin": lines}

    def left_out(self, transient: bool) -> list[str]:
        if not self.s:
            return ["spin inertia s J (d omega/dt + v . grad omega): s = 0"]
        return [] if transient else ["TransientTerm of the spin balance: steady scene"]

    def boundary_conditions(self) -> list[str]:
        inlet_zero_gradient = self.coupling.zero_gradient[
            np.asarray(self.disc.grid.inlet, dtype=bool)].any()
        walls = ("walls: omega = curl(v)/2 (half the vorticity)"
                 if self.coupling.wall_rate is not None else "walls: omega = 0")
        if self.disc.closed:
            return [walls + " (a closed domain: every boundary face is a wall)"]
        return [walls, "inlet: zero normal gradient of omega" if inlet_zero_gradient
                else "inlet: omega = 0", "outlet: zero normal gradient of omega"]
