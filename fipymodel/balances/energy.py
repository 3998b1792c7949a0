"""Energy balance: the temperature rise of the medium (docs/model.md section 10).

    dT/dt + v . grad T = (1/Pe) lap T + Ec Phi

with the dissipation Phi of ``dissipation.py`` (the spin terms included when
the spin balance is on): a transported scalar (``scalar_transport.py``: FiPy's
``UpwindConvectionTerm`` on the Rhie-Chow fluxes F through its map, the
implicit-Euler ``V (T - T_old) / dt``, ``thermal_scheme = "tvd"``'s van Leer
deferred correction, the residual and the segregated system) with the
conduction rows ``-DiffusionTerm(1/Pe)`` built once and the source Ec Phi
evaluated at the current state (explicit in a segregated solve).
Boundary conditions: inlet T = 0 (``thermal_inlet = "fixed"``) or zero normal
gradient (``"zero-gradient"``: fully developed inflow), walls T = 0
(``thermal_walls = "isothermal"``) or no flux (``"adiabatic"``), outlet free
outflow.  The viscosity law gains ``exp(-beta T)`` (``laws/viscosity.py``
``with_temperature``) so the flow feels the heat when beta > 0.

Newton rows (not scaled by 1/h): ``d/dT = A - Ec V dPhi/d eta d eta/dT``,
``d/dF = S diag(T_upwind)``, ``d/d(vx, vy, omega) = -Ec V dPhi/d(...)`` and
``d/dJ = -Ec V dPhi/d eta d eta/dJ``.

In a compressible medium (docs/model.md section 15) T is per unit mass and
the heating per unit volume: the fluxes F are the mass fluxes m, so the rows
are the conservative ``div(m T) = (1/Pe) lap T + Ec Phi`` (rho DT/Dt with the
mass balance), Phi gains the bulk term ``lambda (div v)^2`` and the rows its
derivatives through m and the face density (``Dissipation.bulk_jacobian``);
a time step stores ``V (rho T - rho_old T_old) / dt``.  The pressure work
-p div v is left out: the compaction law is elastic (rho of p, J, T), so that
work is stored in the packing and given back, not turned into heat.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp
import fipy

from fipymodel.balances.base import Linearization, State, StepContext, Unknown
from fipymodel.balances.dissipation import Dissipation
from fipymodel.balances.scalar_transport import ScalarTransportBalance, SourceRates
from fipymodel.fv.operators import constrain_faces, term_matrix
from fipymodel.parameter_tables.balances import ENERGY_PARAMETERS

__all__ = ["EnergyBalance", "MAXIMUM_PRINCIPLE_SLACK"]

#: relative undershoot of T below its least boundary value accepted as round-off
MAXIMUM_PRINCIPLE_SLACK = 1e-6


class EnergyBalance(ScalarTransportBalance):
    """The temperature rise T, heated by the flow's dissipation."""

    name = "energy"
    residual_names = ("energy",)
    unknowns = (Unknown("T", "temperature rise", "1"),)
    needs_inflow = False
    rows_per_h = False
    holds_idle_cells = False
    parameters = ENERGY_PARAMETERS

    def __init__(self, disc, flow, *, Pe: float, Ec: float, inlet: str = "fixed",
                 walls: str = "isothermal", scheme: str = "upwind", spin=None,
                 gamma: float = 0.0, source: np.ndarray | None = None,
                 wall_value: np.ndarray | None = None):
        """``flow``: the flow balance (its viscosity); ``spin``: the spin
        coupling with ``gamma`` (Phi's spin terms); ``source``: an extra heat
        source per unit volume and ``wall_value``: T on isothermal walls per
        face (default 0), for manufactured solutions."""
        self.bind(disc)
        self.flow = flow
        self.Pe, self.Ec = float(Pe), float(Ec)
        self.inlet, self.walls, self.scheme = inlet, walls, scheme
        self.dissipation = Dissipation(disc, spin, gamma, bulk=flow.compressible)
        mesh, ops = disc.mesh, disc.ops
        inlet_faces, outlet_faces = disc.inlet_faces, disc.outlet_faces
        fixed = inlet_faces & (inlet == "fixed")
        if walls == "isothermal":
            fixed = fixed | disc.wall_faces
        zero_gradient = outlet_faces | (inlet_faces & (inlet == "zero-gradient"))
        var = fipy.CellVariable(mesh=mesh, name="T")
        values = np.zeros(ops.nf) if wall_value is None else np.where(
            disc.wall_faces, np.asarray(wall_value, dtype=float), 0.0)
        constrain_faces(var, values, fixed, zero_gradient)
        #: T on the faces where it is prescribed (inflow and TVD gradients)
        self.boundary_value = np.where(fixed, values, np.nan)
        # the conduction rows are built once (they do not change)
        self.setup_transport(var, field="T", inflow=self.boundary_value,
                             diffusion=term_matrix(-fipy.DiffusionTerm(coeff=1.0 / self.Pe), var))
        self.extra = np.zeros(ops.nc) if source is None else np.asarray(source, dtype=float)

    def initial_fields(self, kind: str) -> dict[str, np.ndarray]:
        return {"T": np.zeros(self.disc.nc)}

    # -- assembly ------------------------------------------------------------------
    def heating(self, state: State) -> np.ndarray:
        """Ec Phi per cell (and the extra source)."""
        return self.Ec * self.dissipation.value(state, self.flow.eta_cell(state)) + self.extra

    def source_rates(self, state: State) -> SourceRates:
        """Ec Phi at the current state, explicit (its T-dependence through eta(T) is in
        the Newton rows only, :meth:`source_derivatives`)."""
        q = self.heating(state)
        zero = np.zeros_like(q)
        return SourceRates(zero, q, zero)

    def source_derivatives(self, state: State, rates: SourceRates, columns) -> dict:
        """Ec dPhi/d(vx, vy, omega) (sparse: Phi holds velocity gradients) and
        Ec dPhi/d eta d eta/d(T, J, ...) through the viscosity law."""
        flow = self.flow
        d = self.dissipation.derivatives(state, flow.eta_cell(state))
        out = {name: self.Ec * d[name] for name in ("vx", "vy", "omega") if name in d}
        if flow.varies:
            for name in flow.viscosity.arguments:
                if name in columns:
                    deta = flow.viscosity.derivative(name, **flow.law_arguments(state))
                    out[name] = self.Ec * d["eta"] * deta
        return out

    def storage_density(self, state: State, ctx: StepContext) -> tuple | None:
        """``(rho, rho_old, {f: d rho/df})`` of a compressible medium's storage
        V (rho T - rho_old T_old) / dt (T per unit mass, the heating per volume)."""
        medium = getattr(self.disc, "medium", None)
        if medium is None or not ctx.transient:
            return None
        old = ctx.old if ctx.old is not None else state
        return medium.rho(state), medium.rho(old), medium.derivatives(state)

    def linearize(self, state: State, ctx: StepContext) -> Linearization:
        """The transported scalar's rows, with a compressible medium's bulk dissipation's
        ``-Ec V dPhi/d(m, f)`` through the mass fluxes and the face density."""
        lin = super().linearize(state, ctx)
        if self.dissipation.bulk is None:
            return lin
        frozen, rows = state.copy(), lin.rows

        def with_bulk(columns):
            out = rows(columns)
            eta = self.flow.eta_cell(frozen)
            V = self.disc.ops.volumes
            for name, d in self.dissipation.bulk_jacobian(frozen, eta, columns).items():
                block = sp.diags(-self.Ec * V) @ d
                key = ("T", name)
                out.blocks[key] = (block if out.blocks.get(key) is None
                                   else out.blocks[key] + block).tocsr()
            return out
        return Linearization(lin.residuals, with_bulk)

    # -- results ---------------------------------------------------------------------
    def derived_fields(self, state: State) -> dict[str, tuple]:
        phi = self.dissipation.value(state, self.flow.eta_cell(state))
        return {"Phi": (phi, "dissipation per unit volume", "1")}

    def diagnostics(self, state: State) -> dict[str, float]:
        """Outlet mean temperature (flux-weighted), max T and the dissipated power int Phi dV."""
        ops = self.disc.ops
        outlet = self.disc.outlet_faces
        F = state.flux[outlet]
        T_out = state["T"][ops.id0[outlet]]
        phi = self.dissipation.value(state, self.flow.eta_cell(state))
        mean = float(np.sum(F * T_out) / np.sum(F)) if np.sum(F) > 0 else float("nan")
        return {"outlet_mean_T": mean, "max_T": float(np.max(state["T"])),
                "dissipated_power": float(np.sum(phi * ops.volumes))}

    def steady_obstacle(self) -> str | None:
        """A closed box with adiabatic walls: the heat has no way out (with Ec Phi > 0, T
        rises without bound; without heating, T is fixed only up to a constant)."""
        if self.disc.closed and not np.isfinite(self.boundary_value).any():
            return ("the box is closed and its walls are adiabatic (thermal_walls = "
                    "'adiabatic'): the heat of dissipation has no way out, so T rises without "
                    "bound; use thermal_walls = 'isothermal', or run the scene as a transient "
                    "(transient = true) to follow the heating")
        return None

    def rejects(self, state: State) -> str | None:
        """T below the least prescribed boundary temperature although the only source,
        Ec Phi, is >= 0 (maximum principle; upwind convection and conduction keep it
        discretely on the grid)."""
        prescribed = self.boundary_value[np.isfinite(self.boundary_value)]
        if self.extra.any() or self.scheme != "upwind" or prescribed.size == 0:
            return None
        T = state["T"]
        floor = float(prescribed.min()) - MAXIMUM_PRINCIPLE_SLACK * max(1.0, float(np.max(np.abs(T))))
        if float(np.min(T)) >= floor:
            return None
        return (f"T falls to {float(np.min(T)):.4g}, below the boundary value "
                f"{float(prescribed.min()):g}, although dissipation only heats: not a "
                "physical temperature field")

    # -- words -----------------------------------------------------------------------
    def terms(self, transient: bool) -> dict[str, list[str]]:
        mass = self.dissipation.bulk is not None
        lines = ([("storage d(rho T)/dt: V (rho T - rho_old T_old) / dt" if mass
                   else "TransientTerm: dT/dt")] if transient else [])
        lines += [("UpwindConvectionTerm: div(rho v T) (mass fluxes)" if mass else
                   "UpwindConvectionTerm: v . grad T (Rhie-Chow fluxes)")
                  + (" + van Leer deferred correction" if self.scheme == "tvd" else ""),
                  f"DiffusionTerm: (1/Pe) lap T, Pe = {self.Pe:g}",
                  f"source: Ec Phi, Ec = {self.Ec:g}, Phi = "
                  + ("(2 eta + kappa) D:D + 2 kappa (curl(v)/2 - omega)^2 + gamma |grad omega|^2"
                     if self.dissipation.spin is not None else "2 eta D:D")
                  + (" + lambda (div v)^2, lambda = zeta - 2 eta / 3 (capped: Phi >= 0; no "
                     "pressure work -p div v)" if mass else "")]
        return {"energy": lines}

    def left_out(self, transient: bool) -> list[str]:
        out = [] if transient else ["TransientTerm of the energy balance: steady scene"]
        if "T" not in self.flow.viscosity.arguments:
            out.append("temperature in the viscosity: beta = 0 (T does not act on the flow)")
        return out

    def boundary_conditions(self) -> list[str]:
        walls = ("walls: T = 0 (isothermal)" if self.walls == "isothermal"
                 else "walls: no heat flux (adiabatic)")
        if self.disc.closed:
            return [walls + " (a closed domain: every boundary face is a wall)"]
        inlet = ("inlet: T = 0" if self.inlet == "fixed"
                 else "inlet: zero normal gradient of T (fully developed inflow)")
        return [inlet, walls, "outlet: free outflow of T"]
