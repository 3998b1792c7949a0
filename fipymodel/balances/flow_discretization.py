"""The discrete incompressible-flow equations shared by every solver.

On each cell (volume V), with face fluxes F (Rhie-Chow, below):

    x-momentum  R_x = A u - b_x + V dp/dx - T_x(u, w)             = 0
    y-momentum  R_y = A w - b_y + V dp/dy - T_y(u, w) + g V       = 0
    continuity  R_c = sum_f F_f                                   = 0

``A u - b`` is FiPy's discretisation of the terms
``[TransientTerm] + [UpwindConvectionTerm(F)] - DiffusionTerm(eta_f)``,
assembled through the maps of ``fv/term_maps.py`` (read from FiPy once per
velocity component, then a sparse product of eta_f and F per assembly; the
transient part is ``V / dt`` on the diagonal, ``V rho / dt`` for a compressible
medium, whose right-hand side holds ``V rho_old v_old / dt``);
``T = div(eta (grad v)^T)`` is present only when eta varies (for constant eta
it is ``eta grad(div v) = 0``); dp/dx is the cell gradient (``FaceOperators.cell_gradient``).

On the r-weighted mesh of an axisymmetric section (x the radius r) the same
terms are the cylindrical ones, and the radial equation gains the hoop stress
as an implicit sink on its diagonal,

    R_x += H u,   H = (c eta_P + kappa) V / r_P^2,

c = 2 with the transpose term (the full stress eta (grad v + grad v^T)), c = 1
without it (eta lap v, the vector Laplacian), kappa the vortex viscosity of a
micropolar medium (``hoop`` of :meth:`FlowDiscretization.momentum`).

Rhie-Chow face flux (relaxation independent: D_f from the *unrelaxed*
momentum diagonal a_P of the steady terms, averaged to faces):

    F_f = A_f [ n . v_f  -  D_f ( dp/dn_f - n . avg(grad p)_f ) ],  D = V / a_P

with v_f the face velocity (average inside, cell value on open faces,
prescribed on walls, where D_f = 0).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp
import fipy

from fipymodel.fv.operators import Affine, FaceOperators
from fipymodel.fv.term_maps import DiffusionMap, UpwindConvectionMap, assemble
from fipymodel.geometry.mesh import MaskedGrid
from fipymodel.balances.base import State

__all__ = ["FlowDiscretization", "MomentumSystem"]


@dataclass
class MomentumSystem:
    """Assembled momentum operator ``A`` with its right-hand sides."""

    A: sp.csr_matrix
    bx: np.ndarray
    by: np.ndarray
    a_p: np.ndarray          # diagonal of the steady part (for Rhie-Chow)
    terms: list = field(default_factory=list)
    hoop: np.ndarray | None = None     # the radial equation's hoop diagonal (axisymmetric)

    def matrix(self, component: int) -> sp.csr_matrix:
        """The operator of velocity ``component`` (0: x or r, 1: y or z): ``A``, plus the
        hoop diagonal in the radial equation."""
        if component or self.hoop is None:
            return self.A
        if not hasattr(self, "_radial"):
            self._radial = (self.A + sp.diags(self.hoop)).tocsr()
        return self._radial


class FlowDiscretization:
    """Operators of the flow equations on a masked grid.

    Parameters
    ----------
    grid : the masked grid.
    g : gravity (acts in -y).
    p_open : pressure on each face (used on open faces only).
    wall_velocity : (2, nfaces) prescribed velocity on wall faces (no slip: 0).
    inertia : include ``div(F v)`` (upwind) in the momentum equations.
    A closed domain (no open face) fixes the pressure by its zero mean.
    body_force : optional (2, ncells) extra force per unit volume (manufactured
        solutions).
    cut_faces : inlet and outlet faces whose velocity is prescribed (a feed): walls
        for the velocity and the pressure (``wall_velocity`` holds their values), but
        inlet and outlet faces for the transported fields (:attr:`inlet_faces`,
        :attr:`outlet_faces`, :attr:`wall_faces`).
    """

    def __init__(self, grid: MaskedGrid, *, g: float, p_open: np.ndarray,
                 wall_velocity: np.ndarray | None = None, inertia: bool = True,
                 open_faces=None, body_force: np.ndarray | None = None,
                 cut_faces: np.ndarray | None = None):
        self.grid = grid
        mesh = grid.mesh
        self.mesh = mesh
        if open_faces is None:
            open_faces = np.asarray(grid.inlet) | np.asarray(grid.outlet)
        open_faces = np.asarray(open_faces, dtype=bool)
        walls = np.asarray(mesh.exteriorFaces, dtype=bool) & ~open_faces
        self.ops = ops = FaceOperators(mesh, walls, open_faces)
        #: a compressible medium's density law (``density.CompressibleMedium``), set by
        #: the model; None: incompressible
        self.medium = None
        self.cut_faces = (np.zeros(ops.nf, dtype=bool) if cut_faces is None
                          else np.asarray(cut_faces, dtype=bool) & ops.wall)
        #: where the transported fields enter and leave (open or prescribed-velocity
        #: faces), and their walls
        self.inlet_faces = np.asarray(grid.inlet, dtype=bool) & (ops.open | self.cut_faces)
        self.outlet_faces = np.asarray(grid.outlet, dtype=bool) & (ops.open | self.cut_faces)
        self.wall_faces = ops.wall & ~self.cut_faces
        self.g = float(g)
        self.inertia = bool(inertia)
        self.nc = ops.nc
        self.closed = not ops.open.any()
        nf = ops.nf
        self.wall_velocity = (np.zeros((2, nf)) if wall_velocity is None
                              else np.asarray(wall_velocity, dtype=float))
        self.p_open = np.broadcast_to(np.asarray(p_open, dtype=float), (nf,)).copy()
        self.body_force = (np.zeros((2, self.nc)) if body_force is None
                           else np.asarray(body_force, dtype=float))

        # FiPy variables carrying the velocity boundary conditions.
        self.vx = fipy.CellVariable(mesh=mesh, name="vx")
        self.vy = fipy.CellVariable(mesh=mesh, name="vy")
        wall_mask = fipy.FaceVariable(mesh=mesh, value=walls) > 0.5
        open_mask = fipy.FaceVariable(mesh=mesh, value=open_faces) > 0.5
        for var, vb in ((self.vx, self.wall_velocity[0]), (self.vy, self.wall_velocity[1])):
            var.constrain(fipy.FaceVariable(mesh=mesh, value=vb), where=wall_mask)
            if open_faces.any():
                var.faceGrad.constrain(0.0, where=open_mask)
        self.flux_velocity = fipy.FaceVariable(mesh=mesh, rank=1, name="face velocity")
        self.eta_face_var = fipy.FaceVariable(mesh=mesh, name="eta_f")

        # Constant operators.
        self.p_face = ops.pressure_face_value(self.p_open)
        self.p_normal_grad = ops.pressure_normal_gradient(self.p_open)
        self.grad_p = [ops.cell_gradient(self.p_face, k) for k in (0, 1)]
        V = ops.volumes
        self.vgrad_p = [Affine(sp.diags(V) @ G.M, V * G.c) for G in self.grad_p]
        self.v_face = [ops.velocity_face_value(self.wall_velocity[k]) for k in (0, 1)]
        self.v_normal_grad = [ops.velocity_normal_gradient(self.wall_velocity[k])
                              for k in (0, 1)]
        # n . avg(grad p) on faces (averaged inside, adjacent cell on open faces).
        T = ops.cell_to_face
        n = ops.normals
        navg = Affine((sp.diags(n[0]) @ T @ self.grad_p[0].M
                       + sp.diags(n[1]) @ T @ self.grad_p[1].M).tocsr(),
                      n[0] * (T @ self.grad_p[0].c) + n[1] * (T @ self.grad_p[1].c))
        # Rhie-Chow pressure part, before the D_f A_f scaling: -(dp/dn - n.avg grad p).
        self.rc_pressure = Affine((navg.M - self.p_normal_grad.M).tocsr(),
                                   navg.c - self.p_normal_grad.c)
        self.not_wall = (ops.interior | ops.open).astype(float)
        A = ops.areas
        self.flux_vx = Affine(sp.diags(A * n[0]) @ self.v_face[0].M, A * n[0] * self.v_face[0].c)
        self.flux_vy = Affine(sp.diags(A * n[1]) @ self.v_face[1].M, A * n[1] * self.v_face[1].c)
        self._face_grad = None
        self._curl = None
        self._term_maps = None

    # -- state -------------------------------------------------------------
    def velocity_flux(self, vx: np.ndarray, vy: np.ndarray) -> np.ndarray:
        """Face fluxes ``A_f n . v_f`` of the face velocities (no Rhie-Chow part)."""
        return self.flux_vx(vx) + self.flux_vy(vy)

    def zero_state(self) -> State:
        """Velocity and pressure zero (fluxes of the prescribed wall velocity)."""
        zero = np.zeros(self.nc)
        return State({"vx": zero, "vy": zero.copy(), "p": zero.copy()},
                     self.velocity_flux(zero, zero))

    # -- momentum ------------------------------------------------------------
    def momentum_terms(self, eta_face: np.ndarray, dt: float | None = None):
        """The FiPy terms of the momentum operator of this scene, as :meth:`momentum`
        assembles them through the term maps of :meth:`momentum_maps` (the convection
        term's coefficient ``flux_velocity`` is not set here: the maps take the fluxes)."""
        self.eta_face_var.setValue(eta_face)
        terms = []
        if dt is not None:
            terms.append(("transient", fipy.TransientTerm(coeff=1.0)))
        if self.inertia:
            terms.append(("convection", fipy.UpwindConvectionTerm(coeff=self.flux_velocity)))
        terms.append(("viscous", -fipy.DiffusionTerm(coeff=self.eta_face_var)))
        return terms

    def momentum_term_names(self, dt: float | None = None) -> list[str]:
        """The names of :meth:`momentum_terms`, without building FiPy terms."""
        return ((["transient"] if dt is not None else []) + (["convection"] if self.inertia else [])
                + ["viscous"])

    def momentum_maps(self) -> list[tuple[DiffusionMap, UpwindConvectionMap | None]]:
        """``(viscous, convection)`` term maps of vx, and of vy where its wall values
        differ from vx's (its right-hand side differs); built on first use."""
        if self._term_maps is None:
            same = np.array_equal(self.wall_velocity[0], self.wall_velocity[1])
            self._term_maps = [
                (DiffusionMap(var), UpwindConvectionMap(var) if self.inertia else None)
                for var in ((self.vx,) if same else (self.vx, self.vy))]
        return self._term_maps

    def momentum(self, state: State, eta_face: np.ndarray, dt: float | None = None,
                 old: State | None = None, hoop: np.ndarray | None = None,
                 rho: np.ndarray | None = None,
                 rho_old: np.ndarray | None = None) -> MomentumSystem:
        """Assemble ``A`` and ``b`` of FiPy's terms at the current fluxes (term maps);
        ``hoop``: the radial equation's diagonal H of an axisymmetric section; ``rho``:
        a compressible medium's density per cell (its weight rho g; the fluxes are then
        mass fluxes; with ``dt`` the storage V (rho v - rho_old v_old) / dt, ``rho_old``
        the old step's density)."""
        ops = self.ops
        maps = self.momentum_maps()

        def parts(viscous, convection):
            out = [(viscous, -np.asarray(eta_face, dtype=float))]   # -DiffusionTerm(eta_f)
            return out if convection is None else [(convection, state.flux)] + out

        A, bx = assemble(*parts(*maps[0]))
        if len(maps) == 1:
            by = bx.copy()
        else:
            by = sum(term_map.rhs(coeff) for term_map, coeff in parts(*maps[1]))
        a_p = A.diagonal().copy()
        if dt is not None:
            old = old if old is not None else state
            vdt = ops.volumes / dt
            # a compressible medium's storage: V rho / dt on the diagonal, V rho_old v_old / dt
            A = (A + sp.diags(vdt if rho is None else vdt * rho)).tocsr()
            old_vdt = vdt if rho is None else vdt * (rho if rho_old is None else rho_old)
            bx = bx + old_vdt * old["vx"]
            by = by + old_vdt * old["vy"]
        bx = bx + ops.volumes * self.body_force[0]
        by = by + ops.volumes * (self.body_force[1] - self.g * (1.0 if rho is None else rho))
        return MomentumSystem(A=A, bx=bx, by=by, a_p=a_p, terms=self.momentum_term_names(dt),
                              hoop=hoop)

    # -- a compressible medium's divergence -------------------------------------
    def divergence_operators(self):
        """``(Mx, My, c)``: div v per cell, (1/V) sum_f A_f n . v_f, of the face velocities,
        and ``(Gx, Gy)``: V d q/dx_k of a cell field q with zero-gradient boundary faces."""
        if getattr(self, "_divergence", None) is None:
            ops = self.ops
            inv_S = sp.diags(1.0 / ops.volumes) @ ops.S
            div = ((inv_S @ self.flux_vx.M).tocsr(), (inv_S @ self.flux_vy.M).tocsr(),
                   inv_S @ (self.flux_vx.c + self.flux_vy.c))
            face = Affine(ops.cell_to_face, np.zeros(ops.nf))
            V = sp.diags(ops.volumes)
            grad = tuple((V @ ops.cell_gradient(face, k).M).tocsr() for k in (0, 1))
            self._divergence = (div, grad)
        return self._divergence

    # -- the transpose viscous term -----------------------------------------
    def face_gradients(self):
        """Face gradient operators grad_f[k][axis] of the velocity components."""
        if self._face_grad is None:
            self._face_grad = [[self.ops.face_gradient(self.v_face[k], self.v_normal_grad[k], axis)
                                for axis in (0, 1)] for k in (0, 1)]
        return self._face_grad

    def transpose_operator(self, eta_face: np.ndarray):
        """Blocks of ``T_i(u, w) = sum_f eta_f A_f n_j (d u_j / d x_i)_f``.

        Returns ``[[Txu, Txw], [Tyu, Tyw]]`` (matrices) and ``(cx, cy)``; the
        last result is kept for the same ``eta_face`` array (residual and
        Jacobian of one iteration share it).
        """
        cached = getattr(self, "_transpose_cache", None)
        if cached is not None and cached[0] is eta_face:
            return cached[1]
        result = self._build_transpose(eta_face)
        self._transpose_cache = (eta_face, result)
        return result

    def _build_transpose(self, eta_face: np.ndarray):
        ops = self.ops
        fg = self.face_gradients()
        blocks, consts = [], []
        for i in (0, 1):               # momentum component
            row, c = [], np.zeros(self.nc)
            for j in (0, 1):           # velocity component u_j
                W = ops.S @ sp.diags(eta_face * ops.areas * ops.normals[j])
                row.append((W @ fg[j][i].M).tocsr())
                c = c + W @ fg[j][i].c
            blocks.append(row)
            consts.append(c)
        return blocks, consts

    # -- vorticity -------------------------------------------------------------
    def curl_operators(self) -> tuple[Affine, Affine]:
        """Gauss cell gradients ``d vy/dx`` (of vy) and ``d vx/dy`` (of vx) with
        the velocity's face values: curl v = d vy/dx - d vx/dy."""
        if self._curl is None:
            self._curl = (self.ops.cell_gradient(self.v_face[1], 0),
                          self.ops.cell_gradient(self.v_face[0], 1))
        return self._curl

    def half_vorticity(self, state: State) -> np.ndarray:
        """curl(v)/2 per cell: the medium's local rotation rate (docs/model.md section 9)."""
        dvy_dx, dvx_dy = self.curl_operators()
        return 0.5 * (dvy_dx(state["vy"]) - dvx_dy(state["vx"]))

    # -- Rhie-Chow fluxes ---------------------------------------------------
    def face_D(self, a_p: np.ndarray) -> np.ndarray:
        """D_f = average of V / a_P over the face's cells (zero on walls)."""
        d_cell = self.ops.volumes / a_p
        return self.ops.interpolate_cell_field(d_cell) * self.not_wall

    def flux_viscosity_jacobian(self, state: State, a_p: np.ndarray) -> sp.csr_matrix:
        """dF/d(eta per cell) of the Rhie-Chow fluxes (faces x cells), through D = V / a_P.

        ``a_P`` holds ``sum_f eta_f A_f / d_f`` over the cell's interior and wall
        faces (FiPy's diffusion diagonal; open faces have zero gradient), with
        eta_f the face average: ``dF = diag(A_f rc_f(p)) W diag(-V / a_P^2) |S|
        diag(A_f / d_f) interp``, W the face averaging of D."""
        ops = self.ops
        diffusive = (ops.interior | ops.wall).astype(float)
        da_deta_face = abs(ops.S) @ sp.diags(diffusive * ops.areas / ops.dist)
        interp = ops.cell_to_face
        W = sp.diags(self.not_wall) @ interp
        rc = ops.areas * self.rc_pressure(state["p"])
        return (sp.diags(rc) @ W @ sp.diags(-ops.volumes / a_p ** 2)
                @ da_deta_face @ interp).tocsr()

    def flux_operator(self, D_face: np.ndarray):
        """Face flux ``F = Fu u + Fw w + Fp p + f0`` (Rhie-Chow)."""
        s = D_face * self.ops.areas
        Fp = (sp.diags(s) @ self.rc_pressure.M).tocsr()
        f0 = self.flux_vx.c + self.flux_vy.c + s * self.rc_pressure.c
        return self.flux_vx.M, self.flux_vy.M, Fp, f0

    def face_flux(self, state: State, D_face: np.ndarray) -> np.ndarray:
        Fu, Fw, Fp, f0 = self.flux_operator(D_face)
        return Fu @ state["vx"] + Fw @ state["vy"] + Fp @ state["p"] + f0

    def mean_pressure_border(self):
        """Border of a closed domain's system: column ``V`` (a uniform
        multiplier in continuity) and row ``V^T / sum V`` (zero-mean pressure)."""
        V = self.ops.volumes
        col = sp.csr_matrix(V.reshape(-1, 1))
        row = sp.csr_matrix((V / V.sum()).reshape(1, -1))
        return col, row

    # -- residuals ------------------------------------------------------------
    def residuals(self, state: State, mom: MomentumSystem, eta_face=None,
                  transpose: bool = False):
        """Raw residual vectors (R_x, R_y, R_c) and their scales.

        The scale of a momentum residual is the norm of the sum of the
        absolute values of its terms, so the relative residual is 1 for noise
        and 0 at the exact discrete solution, whatever the units.
        """
        Gx, Gy = self.vgrad_p
        Ax, Ay = mom.matrix(0), mom.matrix(1)
        rx = Ax @ state["vx"] - mom.bx + Gx(state["p"])
        ry = Ay @ state["vy"] - mom.by + Gy(state["p"])
        sx = abs(Ax) @ abs(state["vx"]) + abs(mom.bx) + abs(Gx.M) @ abs(state["p"]) + abs(Gx.c)
        sy = abs(Ay) @ abs(state["vy"]) + abs(mom.by) + abs(Gy.M) @ abs(state["p"]) + abs(Gy.c)
        if transpose:
            ((Txu, Txw), (Tyu, Tyw)), (cx, cy) = self.transpose_operator(eta_face)
            tx = Txu @ state["vx"] + Txw @ state["vy"] + cx
            ty = Tyu @ state["vx"] + Tyw @ state["vy"] + cy
            rx, ry = rx - tx, ry - ty
            sx, sy = sx + abs(tx), sy + abs(ty)
        rc = self.ops.S @ state.flux
        sc = abs(self.ops.S) @ abs(state.flux)
        return (rx, ry, rc), (sx, sy, sc)

    # -- diagnostics --------------------------------------------------------
    def boundary_flow_rates(self, flux: np.ndarray):
        """(inflow, outflow) volume rates through the open faces (>= 0)."""
        return float(-flux[self.inlet_faces].sum()), float(flux[self.outlet_faces].sum())
