"""The balance of one transported cell field c: what the J equation and every
declared field share (docs/model.md sections 2 and 12).

    sigma [dc/dt + div(c F)] - div(Gamma grad c) = q

on the flow's mesh and Rhie-Chow face fluxes F: FiPy's ``UpwindConvectionTerm``
(through its map of ``fv/term_maps.py``, read from FiPy once, then a sparse
product of F per assembly; with ``scheme = "tvd"``, a van Leer deferred
correction), a diffusion term (built once by the subclass when Gamma is fixed;
FiPy's ``DiffusionTerm`` through its map at every assembly when the subclass's
:meth:`face_diffusivity` makes Gamma_f a function of the unknowns), the transient term
``V (c - c_old) / dt`` (``V (rho c - rho_old c_old) / dt`` for a field per unit mass in
a compressible medium, with the rows ``dR/df += V c (d rho/df) / dt``) and the source,
linearised about the current c,

    q ~ -s c + e  (s = max(-dq/dc, 0) implicit),   g = max(dq/dc, 0) explicit,

so a segregated solve keeps its matrix an M-matrix whatever the law.  The
capacity sigma (1 unless a subclass says otherwise, e.g. the spin inertia s J)
multiplies the storage and convection rows.  The residual and every Newton
block follow from that one linearisation (rows scaled by 1/h like continuity):

    R = A c - b,   A = A_transport + V s,   b = b_transport + V e,
    dR/dc = A - V g,   dR/df = -V dq/df + diag(dsigma/df) R_inertia (each other unknown f),
    dR/dF = sigma S diag(c_upwind),
    dR/df += -D_c diag(dGamma_f/df_f) I     (a diffusivity of the unknowns),

with D_c = d(A_D(Gamma) c - b_D(Gamma))/dGamma the diffusion rows per unit face
coefficient (``DiffusionMap.coefficient_rows``) and I the face interpolation
of the unknown f (``face_diffusivity``'s second part),

with R_inertia = (C c - b_C) + V (c - c_old)/dt the storage and convection rows
per unit capacity.

A cell with no equation (nothing flows through it, nothing diffuses, no
source acts: a medium at rest) keeps its value (``hold_undetermined``); its
row holds no other derivative (a subclass whose rows always have an equation,
the energy balance with its conduction, sets ``holds_idle_cells = False``).  A subclass gives the variable with its
constraints, the inflow values and the diffusion rows, and :meth:`source_rates`.
"""

from __future__ import annotations

from dataclasses import dataclass, field as dataclass_field

import numpy as np
import scipy.sparse as sp

from fipymodel.balances.base import (FLUX, Balance, Linearization, Rows, State, StepContext,
                                     hold_undetermined, scale_free_norm)
from fipymodel.fv.operators import tvd_correction
from fipymodel.fv.term_maps import DiffusionMap, UpwindConvectionMap

__all__ = ["ScalarTransportBalance", "SourceRates"]


@dataclass
class SourceRates:
    """A source q linearised about the current c: ``q ~ -implicit c + explicit``
    (``implicit >= 0``), ``growth``: the part of dq/dc kept explicit in a segregated
    solve and added in the Newton rows (``split`` makes it max(dq/dc, 0)), and
    ``others``: dq/df of each other unknown f (a cell array, or a sparse matrix
    for a source that depends on neighbouring cells' values)."""

    implicit: np.ndarray
    explicit: np.ndarray
    growth: np.ndarray
    others: dict[str, np.ndarray] = dataclass_field(default_factory=dict)

    @classmethod
    def split(cls, q: np.ndarray, slope: np.ndarray, c: np.ndarray,
              others: dict[str, np.ndarray] | None = None) -> "SourceRates":
        """The rates of a source ``q`` with ``slope = dq/dc`` at ``c``."""
        s = np.maximum(-slope, 0.0)
        return cls(s, q + s * c, np.maximum(slope, 0.0), dict(others or {}))


class ScalarTransportBalance(Balance):
    """Base of a transported scalar's balance (see the module docstring).

    A subclass calls :meth:`setup_transport` in its constructor and implements
    :meth:`source_rates`; ``residual_names[0]`` names the residual, the first
    unknown the field."""

    #: convection scheme: "upwind" or "tvd" (van Leer deferred correction)
    scheme: str = "upwind"
    #: the Newton rows divided by h, like continuity (False: the rows as assembled)
    rows_per_h: bool = True
    #: hold the cells without an equation (False where diffusion gives every row one)
    holds_idle_cells: bool = True
    #: whether the field has a time derivative (False: quasi-static, e.g. spin without inertia)
    stores: bool = True

    def setup_transport(self, var, *, field: str, inflow: np.ndarray, transported: bool = True,
                        diffusion: tuple | None = None) -> None:
        """``var``: the FiPy variable with its boundary constraints; ``inflow``: the
        prescribed face values (NaN elsewhere); ``diffusion``: the constant
        ``(A, b)`` of the diffusion term, or None."""
        self.var = var
        self.field = field
        self.inflow = inflow
        self.transported = bool(transported)
        self.diffusion = diffusion
        self._convection = None
        self._diffusion_map = None
        self.centres = np.asarray(self.disc.mesh.cellCenters)

    def source_rates(self, state: State) -> SourceRates:
        """The source linearised about the state's field."""
        raise NotImplementedError

    def capacity(self, state: State) -> tuple[np.ndarray | None, dict]:
        """``(sigma, {f: dsigma/df})``: the per-cell factor of the storage and convection
        rows and its derivatives; ``(None, {})`` for sigma = 1."""
        return None, {}

    def face_diffusivity(self, state: State) -> tuple[np.ndarray, dict] | None:
        """``(Gamma_f, {f: (dGamma_f/df_f, I_f)})`` of a diffusivity that depends on the
        unknowns (``I_f``: the faces x cells interpolation of f the derivative is taken
        through); None (the default): the constant rows of :meth:`setup_transport`."""
        return None

    #: whether the source is per unit mass (rho q in the rows of a compressible medium:
    #: J and the declared fields) rather than per unit volume (the heat source)
    per_unit_mass: bool = False

    def source_weight(self, state: State) -> tuple[np.ndarray, dict] | None:
        """``(rho, {f: d rho/df})`` that multiplies a source per unit mass in a
        compressible medium (the flow discretisation's ``medium``), else None."""
        medium = getattr(self.disc, "medium", None)
        if medium is None or not self.per_unit_mass:
            return None
        return medium.rho(state), medium.derivatives(state)

    def source_derivatives(self, state: State, rates: SourceRates, columns) -> dict:
        """dq/df by unknown for the Newton rows, asked only when they are built: by
        default ``rates.others``; a source whose derivatives are costly computes them
        here (the field's own entry, if any, adds to ``growth``)."""
        return rates.others

    # -- assembly ------------------------------------------------------------------
    def diffusion_map(self) -> DiffusionMap:
        """The map Gamma_f -> FiPy's ``DiffusionTerm`` rows of the field (built once)."""
        if self._diffusion_map is None:
            self._diffusion_map = DiffusionMap(self.var)
        return self._diffusion_map

    def convection(self) -> UpwindConvectionMap:
        """The map F -> FiPy's ``UpwindConvectionTerm`` rows of the field (built once)."""
        if self._convection is None:
            self._convection = UpwindConvectionMap(self.var)
        return self._convection

    def inertia_rows(self, state: State, ctx: StepContext):
        """``(A, b)``: the convection and storage rows per unit capacity, or None."""
        ops, nc = self.disc.ops, self.disc.nc
        if not (self.transported or (ctx.transient and self.stores)):
            return None
        A, b = sp.csr_matrix((nc, nc)), np.zeros(nc)
        if self.transported:
            A, b = self.convection().system(state.flux)
        if ctx.transient and self.stores:           # V (c - c_old) / dt
            c = state[self.field]
            old = ctx.old[self.field] if ctx.old is not None else c
            density = self.storage_density(state, ctx)
            if density is None:
                A = A + sp.diags(ops.volumes / ctx.dt)
                b = b + ops.volumes / ctx.dt * old
            else:                                   # V (rho c - rho_old c_old) / dt
                A = A + sp.diags(ops.volumes * density[0] / ctx.dt)
                b = b + ops.volumes * density[1] / ctx.dt * old
        return A, b

    def storage_density(self, state: State, ctx: StepContext) -> tuple | None:
        """``(rho, rho_old, {f: d rho/df})`` of the storage V (rho c - rho_old c_old) / dt
        of a field per unit mass in a compressible medium's time step, else None."""
        medium = getattr(self.disc, "medium", None)
        if medium is None or not self.per_unit_mass or not (ctx.transient and self.stores):
            return None
        old = ctx.old if ctx.old is not None else state
        return medium.rho(state), medium.rho(old), medium.derivatives(state)

    def transport_system(self, state: State, ctx: StepContext, inertia=None):
        """``(A, b)``: the convection, storage (times the capacity) and diffusion rows,
        without the source; ``inertia``: :meth:`inertia_rows` if already made."""
        nc = self.disc.nc
        inertia = inertia if inertia is not None else self.inertia_rows(state, ctx)
        A, b = sp.csr_matrix((nc, nc)), np.zeros(nc)
        if inertia is not None:
            A, b = inertia
            sigma, _ = self.capacity(state)
            if sigma is not None:
                A, b = sp.diags(sigma) @ A, sigma * b
        varying = self.face_diffusivity(state)
        diffusion = (self.diffusion_map().system(-varying[0]) if varying is not None
                     else self.diffusion)
        if diffusion is not None:
            A, b = A + diffusion[0], b + diffusion[1]
        return A.tocsr(), b

    def deferred_correction(self, state: State) -> np.ndarray:
        """Per-volume van Leer correction of the upwind flux (0 for "upwind")."""
        c = state[self.field]
        if self.scheme != "tvd" or not self.transported:
            return np.zeros_like(c)
        return tvd_correction(self.disc.ops, self.centres, c, state.flux, self.inflow)

    def _linearised(self, state: State, ctx: StepContext):
        """``(A, b, growth, idle, rates, inertia)`` of the module docstring, idle cells held."""
        inertia = self.inertia_rows(state, ctx)
        A, b = self.transport_system(state, ctx, inertia)
        V = self.disc.ops.volumes
        rates = self.source_rates(state)
        weight = self.source_weight(state)
        if weight is not None:                   # rho q: a source per unit mass
            rho = weight[0]
            rates = SourceRates(rho * rates.implicit, rho * rates.explicit, rho * rates.growth,
                                {f: (sp.diags(rho) @ d if sp.issparse(d) else rho * d)
                                 for f, d in rates.others.items()})
        A = (A + sp.diags(V * rates.implicit)).tocsr()
        b = b + V * (rates.explicit + self.deferred_correction(state))
        if self.holds_idle_cells:
            A, b, idle = hold_undetermined(A, b, state[self.field])
        else:
            idle = np.zeros(A.shape[0], dtype=bool)
        return A, b, np.where(idle, 0.0, rates.growth), idle, rates, inertia

    # -- the balance -----------------------------------------------------------------
    def linearize(self, state: State, ctx: StepContext) -> Linearization:
        A, b, growth, idle, rates, inertia = self._linearised(state, ctx)
        c = state[self.field]
        r = A @ c - b
        terms = abs(A) @ np.abs(c) + np.abs(b)
        equation = self.residual_names[0]
        residuals = {equation: scale_free_norm(r, terms)}
        frozen = state.copy()

        def rows(columns) -> Rows:
            ops = self.disc.ops
            scale = 1.0 / self.disc.grid.h if self.rows_per_h else 1.0
            minus_V = sp.diags(-ops.volumes)
            keep = sp.diags((~idle) * scale)
            dR_dc = (A - sp.diags(ops.volumes * growth)) if growth.any() else A
            blocks = {}
            for f, dq in self.source_derivatives(frozen, rates, columns).items():
                block = keep @ minus_V @ (dq if sp.issparse(dq) else sp.diags(dq))
                if f == self.field:
                    dR_dc = dR_dc + block / scale
                elif f in columns:
                    blocks[(self.field, f)] = block.tocsr()
            blocks[(self.field, self.field)] = (dR_dc * scale).tocsr()
            weight = self.source_weight(frozen)
            if weight is not None:                 # d(rho q)/df through rho: q d rho/df
                rho, drho = weight
                c = frozen[self.field]
                q = (rates.explicit - rates.implicit * c) / rho
                for f, d in drho.items():
                    block = keep @ minus_V @ sp.diags(q * d)
                    if f == self.field:
                        blocks[(f, f)] = (blocks[(f, f)] + block).tocsr()
                    elif f in columns:
                        blocks[(self.field, f)] = (blocks.get((self.field, f), 0) + block).tocsr()
            sigma, dsigma = self.capacity(frozen)
            density = self.storage_density(frozen, ctx)
            if density is not None:                # d(V rho c / dt)/df = V c (d rho/df) / dt
                rate = ops.volumes * frozen[self.field] / ctx.dt
                rate = rate if sigma is None else sigma * rate
                for f, d in density[2].items():
                    if f in columns or f == self.field:
                        key = (self.field, f)
                        blocks[key] = (blocks.get(key, 0) + keep @ sp.diags(rate * d)).tocsr()
            if inertia is not None and dsigma:
                A_in, b_in = inertia
                r_in = A_in @ frozen[self.field] - b_in
                for f, ds in dsigma.items():
                    if f in columns:
                        blocks[(self.field, f)] = (blocks.get((self.field, f), 0)
                                                   + keep @ sp.diags(ds * r_in)).tocsr()
            varying = self.face_diffusivity(frozen)
            if varying is not None:                 # -div(Gamma(f) grad c): dR/dGamma_f = -D_c
                D_c = self.diffusion_map().coefficient_rows(frozen[self.field])
                for f, (slope, interpolation) in varying[1].items():
                    if f in columns:
                        block = -keep @ D_c @ sp.diags(slope) @ interpolation
                        blocks[(self.field, f)] = (blocks.get((self.field, f), 0)
                                                   + block).tocsr()
            if self.transported:
                upwind = ops.upwind_face_values(frozen[self.field], frozen.flux, self.inflow)
                flux_rows = keep if sigma is None else keep @ sp.diags(sigma)
                blocks[(self.field, FLUX)] = (flux_rows @ ops.S @ sp.diags(upwind)).tocsr()
            return Rows({self.field: -r * scale}, blocks)
        return Linearization(residuals, rows, {self.field: (equation, r, terms)})

    def residuals(self, state: State, ctx: StepContext) -> dict[str, float]:
        return self.linearize(state, ctx).residuals

    def segregated_system(self, state: State, ctx: StepContext) -> dict[str, tuple]:
        """``A c = b`` with the other fields held and the growth part explicit."""
        A, b = self._linearised(state, ctx)[:2]
        return {self.field: (A, b)}
