"""Mass and momentum: the flow balance (docs/model.md section 2, paper eqs. 2.12-2.13).

    [dv/dt] + [(v . grad) v] = -grad p + div(eta (grad v + [(grad v)^T])) - g e_y,   div v = 0

on the discretisation of ``flow_discretization.py`` (FiPy's ``TransientTerm``,
``UpwindConvectionTerm`` and ``DiffusionTerm`` for the momentum operator,
Rhie-Chow face fluxes for continuity).  The Newton rows, for the correction
(dvx, dvy, dp) and the unknowns the viscosity law depends on (J):

    [ A - T_xu      - T_xw     V Gx ]              [ dR_x/dJ ]
    [   - T_yu    A - T_yw     V Gy ]  + d/dF ...  [ dR_y/dJ ]
    [ 0             0          0    ]              [ 0       ]

where ``d/dF`` are the flux blocks (convection ``S diag(v_upwind)`` with
inertia, continuity ``S``), which the driver chains with the Rhie-Chow flux
Jacobian :meth:`FlowLinearization.flux_jacobian`, and ``dR/dJ =
-S diag(A_f stress_f) interp diag(d eta / dJ)``.  Continuity rows are scaled
by 1/h (O(1) like the momentum rows).
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from fipymodel.balances.base import (FLUX, Balance, Linearization, Rows, State, StepContext,
                                     Unknown, scale_free_norm)
from fipymodel.balances.compressible_flow import CompressibleFlow
from fipymodel.balances.flow_discretization import FlowDiscretization
from fipymodel.laws.viscosity import ViscosityError, ViscosityLaw, nonpositive_viscosity_message
from fipymodel.parameter_tables.balances import FLOW_PARAMETERS

__all__ = ["FlowBalance", "FlowLinearization", "ViscosityError", "face_fluxes"]

#: fields whose effect on the Rhie-Chow fluxes (through eta in D = V / a_P, an O(h^2)
#: term) is in the Jacobian: T, so that Newton stays quadratic near a thermal fold;
#: not J: there the extra coupling defeats the block Gauss-Seidel preconditioner
#: (paper n = 200: 2 GMRES fallbacks, 33.8 s against 22.0 s without the term)
FLUX_ETA_FIELDS = ("T",)

#: the unknown of a closed domain's zero-mean pressure condition (a Lagrange multiplier)
MEAN_PRESSURE = "mean-pressure multiplier"


class FlowLinearization(Linearization):
    """The flow's rows, and what the driver needs of the face fluxes."""

    def __init__(self, residuals, rows, D_face, disc, medium=None):
        super().__init__(residuals, rows)
        self.D_face = D_face
        self.disc = disc
        self.medium = medium

    def flux_of(self, state: State) -> np.ndarray:
        """Rhie-Chow fluxes of ``state`` with this iterate's D (a trial step's fluxes)."""
        return face_fluxes(self.disc, self.medium, state, self.D_face)


def face_fluxes(disc, medium, state: State, D_face: np.ndarray) -> np.ndarray:
    """The Rhie-Chow fluxes F of ``state``, or for a compressible ``medium`` its mass
    fluxes rho_f F_f (``state.volume_flux`` set to F)."""
    F = disc.face_flux(state, D_face)
    if medium is None:
        return F
    state.volume_flux = F
    return medium.face_rho(state, F) * F


class FlowBalance(Balance):
    """Mass and momentum of the medium, with a viscosity law of the other fields."""

    name = "flow"
    residual_names = ("momentum", "continuity")
    owns_flux = True
    unknowns = (Unknown("vx", "horizontal velocity"), Unknown("vy", "vertical velocity"),
                Unknown("p", "pressure"))
    parameters = FLOW_PARAMETERS

    def __init__(self, disc: FlowDiscretization, viscosity: ViscosityLaw, *,
                 given: dict[str, float], varies: bool, transpose_term: bool,
                 compact_jacobian: bool = False, spin=None, medium=None,
                 bulk_viscosity: float = 0.0):
        """``given``: values of the law's arguments where no field supplies them
        (J = J0 without grinding); ``varies``: whether eta varies in space;
        ``compact_jacobian``: the Rhie-Chow flux Jacobian without its averaged
        cell-gradient part (less LU fill, same converged answer); ``spin``: the
        micropolar terms (``spin.SpinCoupling``: kappa lap v + kappa rot omega);
        ``medium``: a compressible medium (``density.CompressibleMedium``), whose
        fluxes are mass fluxes and whose momentum gains grad((zeta - 2 eta / 3) div v),
        ``bulk_viscosity`` zeta."""
        self.bind(disc)
        self.spin = spin
        self.viscosity = viscosity
        self.given = dict(given)
        self.varies = bool(varies)
        self.transpose_term = bool(transpose_term)
        self.compact_jacobian = bool(compact_jacobian)
        self.medium = medium
        #: the compressible medium's terms (None: incompressible)
        self.compressible = (None if medium is None else
                             CompressibleFlow(self, medium, bulk_viscosity=bulk_viscosity))
        #: the cells' radii r_P of an axisymmetric section (None: plane)
        self.radius = (np.asarray(disc.mesh.cellCenters[0]) if disc.grid.axisymmetric
                       else None)
        if not self.varies:
            args = {name: np.array([value]) for name, value in self.given.items()}
            eta = float(np.asarray(viscosity(**args))[0])
            self.constant_eta_face = np.full(disc.ops.nf, eta)

    # -- viscosity -------------------------------------------------------------
    @property
    def variable_viscosity(self) -> bool:
        """Whether eta varies in space (a law of a field that varies)."""
        return self.varies and not self.viscosity.constant

    def law_arguments(self, state: State) -> dict[str, np.ndarray]:
        return {name: state.get(name, self.given.get(name)) for name in self.viscosity.arguments}

    def eta_cell(self, state: State) -> np.ndarray:
        if not self.varies:
            return np.full(self.disc.nc, self.constant_eta_face[0])
        return self.viscosity(**self.law_arguments(state))

    def eta_face(self, state: State) -> np.ndarray:
        """Face viscosity: arithmetic mean of the two cells (cell value outside)."""
        if not self.varies:
            return self.constant_eta_face
        eta = self.eta_cell(state)
        bad = ~(np.isfinite(eta) & (eta > 0))
        if bad.any():
            raise ViscosityError(nonpositive_viscosity_message(
                self.viscosity.name, eta, bad, np.asarray(self.disc.mesh.cellCenters),
                self.law_arguments(state)))
        return self.disc.ops.interpolate_cell_field(eta)

    # -- the balance -------------------------------------------------------------
    @property
    def system_unknowns(self) -> tuple[tuple[str, int], ...]:
        """(name, size) of the Newton unknowns: vx, vy, p (and a closed domain's multiplier)."""
        nc = self.disc.nc
        out = (("vx", nc), ("vy", nc), ("p", nc))
        return out + ((MEAN_PRESSURE, 1),) if self.disc.closed else out

    def initial_fields(self, kind: str) -> dict[str, np.ndarray]:
        return dict(self.disc.zero_state().fields)

    @property
    def jacobian_reach(self) -> tuple[int, int]:
        """Cells two coupled unknowns of the Jacobian lie apart at most, of the full
        Jacobian and of its compact stand-in (``Rows.preconditioner_flux``): 2 and 1
        (the Rhie-Chow flux's averaged cell gradients couple cells two apart; 1 with
        the compact Jacobian), one more each for a compressible medium, whose bulk
        term grad(lambda div v) takes the gradient of a cell's flux sum.  The LU's
        nested-dissection separators are as wide (``linear_strategy``): narrower ones
        let the fill grow (paper-compressible n = 70: 12.7 M entries in L + U and
        2.0 s per factorisation of the preconditioner with separators 1 cell wide,
        4.1 M and 0.23 s with 2)."""
        bulk = 0 if self.medium is None else 1
        return (1 if self.compact_jacobian else 2) + bulk, 1 + bulk

    def cell_coordinates(self) -> np.ndarray:
        """The cells' integer grid coordinates (i, j), shape (cells, 2)."""
        grid = self.disc.grid
        return np.stack([grid.cell_index % grid.nx, grid.cell_index // grid.nx], axis=1)

    def residuals(self, state: State, ctx: StepContext) -> dict[str, float]:
        return self.linearize(state, ctx).residuals

    def linearize(self, state: State, ctx: StepContext) -> FlowLinearization:
        """Assemble at ``state`` and set ``state.flux`` to its Rhie-Chow fluxes."""
        disc = self.disc
        eta_face = self.eta_face(state)
        mom = self.momentum(state, eta_face, dt=ctx.dt, old=ctx.old)
        D = disc.face_D(mom.a_p)
        state.flux = face_fluxes(disc, self.medium, state, D)
        (rx, ry, rc), residuals = self._residuals(state, mom, eta_face, ctx)
        frozen = state.copy()

        def rows(columns):
            return self._newton_rows(frozen, mom, eta_face, D, (rx, ry, rc), columns, ctx.dt)
        return FlowLinearization(residuals, rows, D, disc, self.medium)

    def momentum(self, state: State, eta_face: np.ndarray, dt: float | None = None,
                 old: State | None = None):
        """The momentum system at ``state`` (with the hoop diagonal of an axisymmetric
        section)."""
        rho = rho_old = None
        if self.medium is not None:
            rho = self.medium.rho(state)
            rho_old = self.compressible.old_density(state, StepContext(dt, old))
        return self.disc.momentum(state, self.diffusion_face(eta_face), dt=dt, old=old,
                                  hoop=self.hoop(state), rho=rho, rho_old=rho_old)

    def hoop_factor(self) -> float:
        """c of the hoop stress c eta v_r / r^2: 2 with the transpose term, 1 without."""
        return 2.0 if self.transpose_term else 1.0

    def hoop(self, state: State) -> np.ndarray | None:
        """``(c eta_P + kappa) V / r_P^2`` per cell on an axisymmetric section, else None."""
        if self.radius is None:
            return None
        kappa = 0.0 if self.spin is None else self.spin.kappa
        eta = self.eta_cell(state)
        return (self.hoop_factor() * eta + kappa) * self.disc.ops.volumes / self.radius ** 2

    def diffusion_face(self, eta_face: np.ndarray) -> np.ndarray:
        """The momentum ``DiffusionTerm``'s coefficient: eta, plus the vortex
        viscosity kappa of a micropolar medium (kappa lap v)."""
        return eta_face if self.spin is None else eta_face + self.spin.kappa

    def spin_force(self, state: State) -> tuple[np.ndarray, np.ndarray] | None:
        """``V kappa rot omega`` per cell (x, y), or None without the spin balance."""
        return None if self.spin is None else self.spin.rot(state)

    def derived_fields(self, state: State) -> dict[str, tuple]:
        """A compressible medium's density and the divergence of its velocity."""
        return {} if self.compressible is None else self.compressible.derived_fields(state)

    def diagnostics(self, state: State) -> dict[str, float]:
        """A compressible medium's mass flows, densities and compaction."""
        return {} if self.compressible is None else self.compressible.diagnostics(state)

    def residuals_of(self, state: State, mom, eta_face: np.ndarray) -> dict[str, float]:
        """The scale-free residuals of an assembled momentum system ``mom`` (SIMPLE)."""
        return self._residuals(state, mom, eta_face)[1]

    def _residuals(self, state, mom, eta_face, ctx=None):
        (rx, ry, rc), (sx, sy, sc) = self.disc.residuals(state, mom, eta_face, self.transpose_term)
        if self.spin is not None:
            tx, ty = self.spin_force(state)
            rx, ry, sx, sy = rx - tx, ry - ty, sx + np.abs(tx), sy + np.abs(ty)
        if self.medium is not None:
            tx, ty = self.compressible.bulk_force(state)
            rx, ry, sx, sy = rx - tx, ry - ty, sx + np.abs(tx), sy + np.abs(ty)
            stored = self.compressible.storage(state, ctx)      # V (rho - rho_old) / dt
            if stored is not None:
                rc, sc = rc + stored, sc + np.abs(stored)
        norms = {"momentum": scale_free_norm(np.concatenate([rx, ry]), np.concatenate([sx, sy])),
                 "continuity": scale_free_norm(rc, sc)}
        return (rx, ry, rc), norms

    def _newton_rows(self, state, mom, eta_face, D, r, columns, dt=None) -> Rows:
        """The flow rows for the system's ``columns`` (``dt``: a time step's)."""
        disc, ops = self.disc, self.disc.ops
        h = disc.grid.h
        Gx, Gy = disc.vgrad_p
        Axu, Axw, Ayu, Ayw = mom.matrix(0), None, None, mom.matrix(1)
        if self.transpose_term:
            ((Txu, Txw), (Tyu, Tyw)), _ = disc.transpose_operator(eta_face)
            Axu, Axw, Ayu, Ayw = Axu - Txu, -Txw, -Tyu, Ayw - Tyw
        blocks = {("vx", "vx"): Axu, ("vx", "vy"): Axw, ("vx", "p"): Gx.M,
                  ("vy", "vx"): Ayu, ("vy", "vy"): Ayw, ("vy", "p"): Gy.M,
                  ("p", FLUX): ops.S / h}
        if disc.inertia:
            blocks[("vx", FLUX)] = ops.S @ sp.diags(ops.upwind_face_values(state["vx"], state.flux))
            blocks[("vy", FLUX)] = ops.S @ sp.diags(ops.upwind_face_values(state["vy"], state.flux))
        rhs = {"vx": -r[0], "vy": -r[1], "p": -r[2] / h}
        if disc.closed:
            # zero-mean pressure via a Lagrange multiplier that spreads any
            # boundary-flux inconsistency uniformly over the cells
            col, row = disc.mean_pressure_border()
            blocks[("p", MEAN_PRESSURE)] = col / h
            blocks[(MEAN_PRESSURE, "p")] = row
            rhs[MEAN_PRESSURE] = -np.atleast_1d(row @ state["p"]).ravel()
        flux_jacobian = {}
        for name in self.viscosity.arguments:
            if name in columns and self.varies:
                blocks[("vx", name)], blocks[("vy", name)] = self._viscous_derivative(state, name)
                if name in FLUX_ETA_FIELDS:
                    # the Rhie-Chow fluxes feel eta through D = V / a_P
                    deta = self.viscosity.derivative(name, **self.law_arguments(state))
                    flux_jacobian[name] = (disc.flux_viscosity_jacobian(state, mom.a_p)
                                           @ sp.diags(deta)).tocsr()
        if self.spin is not None:
            for key, block in self.spin.momentum_blocks(columns).items():
                blocks[key] = block if blocks.get(key) is None else (blocks[key] + block).tocsr()
        Fu, Fw, Fp, _ = disc.flux_operator(D)
        # the Rhie-Chow flux without its averaged cell-gradient part: a 5-point
        # pressure stencil, far less LU fill (paper n = 200: 23.6 M entries in L + U
        # and 1.1 s against 57.6 M and 4.3 s); the residual keeps the full flux, so
        # the converged answer is unchanged.  The compact Jacobian uses it in the
        # Newton step (linear convergence); the full one only in the factorised
        # preconditioner of GMRES (Newton's convergence, GMRES to 1e-10 in 17
        # iterations on the first fine-grid system at n = 200)
        compact = (sp.diags(D * ops.areas) @ (-disc.p_normal_grad.M)).tocsr()
        fluxes = {"vx": Fu, "vy": Fw, "p": Fp, **flux_jacobian}
        if self.medium is not None:
            fluxes, compact = self.compressible.rows(state, blocks, fluxes, compact, columns, dt)
        if self.compact_jacobian:
            return Rows(rhs, blocks, {**fluxes, "p": compact})
        return Rows(rhs, blocks, fluxes, preconditioner_flux={"p": compact})

    def _viscous_derivative(self, state: State, name: str):
        """d(R_x, R_y)/d(name) through eta: -S diag(A_f stress_f) interp diag(d eta/d name)."""
        disc, ops = self.disc, self.disc.ops
        u, w = state["vx"], state["vy"]
        deta = sp.diags(self.viscosity.derivative(name, **self.law_arguments(state)))
        interp = ops.cell_to_face
        stress = [disc.v_normal_grad[0](u), disc.v_normal_grad[1](w)]
        if self.transpose_term:
            fg = disc.face_gradients()
            for i in (0, 1):
                stress[i] = stress[i] + ops.normals[0] * fg[0][i](u) + ops.normals[1] * fg[1][i](w)
        dx, dy = (-(ops.S @ sp.diags(ops.areas * s) @ interp @ deta) for s in stress)
        if self.radius is not None:             # the hoop term c eta V u / r^2
            dx = dx + sp.diags(self.hoop_factor() * ops.volumes * u / self.radius ** 2) @ deta
        return dx.tocsr(), dy

    # -- words -------------------------------------------------------------------
    def terms(self, transient: bool) -> dict[str, list[str]]:
        disc = self.disc
        names = [name for name, _ in disc.momentum_terms(self.constant_eta_face
                                                         if not self.varies else
                                                         np.ones(disc.ops.nf),
                                                         dt=1.0 if transient else None)]
        words = {"transient": ("TransientTerm: dv/dt" if self.medium is None else "storage "
                               "d(rho v)/dt: V (rho v - rho_old v_old) / dt (implicit Euler)"),
                 "convection": "UpwindConvectionTerm: (v . grad) v with Rhie-Chow face fluxes",
                 "viscous": (f"DiffusionTerm: div(eta grad v), eta = {self.viscosity.formula}"
                             if self.varies else
                             f"DiffusionTerm: div(eta grad v), eta = "
                             f"{self.constant_eta_face[0]:g} (constant)")}
        momentum = [words[n] for n in names]
        if self.transpose_term:
            momentum.append("transpose viscous term: div(eta (grad v)^T) = grad eta . grad v^T "
                            "(variable eta; paper eqs. 2.12-2.13)")
        if self.radius is not None:
            c = "2 eta" if self.transpose_term else "eta"
            kappa = " + kappa" if self.spin is not None else ""
            momentum.append(f"hoop stress: -({c}{kappa}) v_r / r^2 in the radial equation "
                            "(implicit; axisymmetric)")
        momentum.append("pressure gradient: -grad p (the Gauss sum less p / r radially "
                        "on an axisymmetric section)" if self.radius is not None else
                        "pressure gradient: -grad p (Gauss)")
        if disc.g:
            momentum.append(f"gravity: -g e_y, g = {disc.g}" if self.medium is None else
                            f"gravity: -rho g e_y, g = {disc.g}")
        if self.medium is None:
            return {"momentum (x, y)": momentum,
                    "continuity": ["div v = 0 with Rhie-Chow face fluxes "
                                   "(relaxation-independent D = V / a_P)"]}
        momentum.append("bulk term: grad((zeta - 2 eta / 3) div v), zeta = "
                        f"{self.compressible.zeta:g}")
        momentum[0:0] = ["convection with the mass fluxes: div(rho v v)"] if disc.inertia else []
        return {"momentum (x, y)": momentum,
                "continuity": [("d rho/dt + " if transient else "") + "div(rho v) = 0"
                               + (" (storage V (rho - rho_old) / dt)" if transient else "")
                               + ": mass fluxes rho_f F_f, rho_f upwind (the "
                               "inflow's from the law at p0, J0), F_f the Rhie-Chow fluxes",
                               f"rho = {self.medium.text}"]}

    def left_out(self, transient: bool) -> list[str]:
        out = []
        if not transient:
            out.append("TransientTerm: steady scene")
        if not self.disc.inertia:
            out.append("convection (v . grad) v: Stokes scene (inertia = false)")
        if not self.transpose_term:
            out.append("transpose viscous term grad eta . grad v^T: eta is constant, "
                       "so div(eta (grad v)^T) = eta grad(div v) = 0")
        if not self.disc.g:
            out.append("gravity: g = 0")
        return out

    def rejects(self, state: State) -> str | None:
        """A crusher pushed down (p0 + g H > 0, no body force of its own) whose net flow
        goes up through the outlet: with inertia the open outlet admits a spurious
        branch fed by the momentum that enters there (paper n = 10, alpha = 1e8: outflow
        -2.52 where +0.177 is the answer); without inertia the dissipated power
        (p0 + g H) Q >= 0 forbids it."""
        disc = self.disc
        if disc.closed or np.any(disc.body_force):
            return None
        p0, depth = float(np.max(disc.p_open)), float(np.ptp(disc.mesh.faceCenters[1]))
        if p0 + disc.g * depth <= 0:
            return None
        inflow, outflow = disc.boundary_flow_rates(state.flux)
        if outflow > 0:
            return None
        return (f"the medium flows up through the outlet (outflow rate {outflow:.4g}) although "
                f"gravity (g = {disc.g:g}) and the inlet pressure (p0 = {p0:g}) push it down: a "
                "spurious branch fed by momentum entering through the open outlet")

    def boundary_conditions(self) -> list[str]:
        disc = self.disc
        cut = {name: bool(np.any(disc.cut_faces & np.asarray(getattr(disc.grid, name), bool)))
               for name in ("inlet", "outlet")}
        prescribed = "velocity prescribed (the scene's {}), zero normal pressure gradient"
        out = []
        if disc.closed:
            out.append("closed domain: pressure fixed by its zero mean (Lagrange multiplier)")
            if np.any(disc.wall_velocity) and not any(cut.values()):
                out.append("lid y = H: vx = 1, vy = 0")
        if cut["inlet"]:
            out.append("inlet: " + prescribed.format("inlet_velocity or feed_rate"))
        elif not disc.closed:
            out.append(f"inlet: p = p0 = {float(np.max(disc.p_open)):g}, zero-gradient velocity")
        if cut["outlet"]:
            out.append("outlet: " + prescribed.format("outlet_velocity"))
        elif not disc.closed:
            out.append("outlet: p = 0, zero-gradient velocity")
        out = out + ["walls: no slip"]
        if self.radius is not None:
            out.append("axis r = 0: symmetry (its faces have zero area: no flux of anything; "
                       "v_r -> 0 through the hoop term)")
        return out

