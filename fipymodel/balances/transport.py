"""The balance of a declared field (``scenes/fields.py``; docs/model.md section 12).

    s dc/dt + div(c F) - div(Gamma grad c) = q(c, other fields, x, y)

Discretised by FiPy's terms on the flow's mesh and Rhie-Chow face fluxes F:
``UpwindConvectionTerm`` (when ``transport``) and ``-DiffusionTerm(Gamma)``
(when a diffusivity is declared; Gamma is evaluated at the face centres and
may depend on x, y and parameters only), with the inlet, wall and outlet
conditions of the declaration as FiPy constraints; the transient term
``V (c - c_old) / dt`` is added here, by the base, so no declaration can
forget it.  The residual and every Newton block follow from the one
declaration (rows scaled by 1/h like continuity):

    R = A c - b - V q,      dR/dc = A - V diag(dq/dc),   (A: transport, diffusion, dt)
    dR/df = -V diag(dq/df) for each other unknown f that q names,
    dR/dF = S diag(c_upwind)  (the flux block, chained by the driver),

with dq/d(field) from the law parser's symbolic derivatives.  A cell with no
equation (nothing flows through it, no diffusion, dq/dc = 0: a medium at rest)
keeps its value (``base.hold_undetermined``, as for J).
"""

from __future__ import annotations

import math

import numpy as np
import scipy.sparse as sp
import fipy

from fipymodel.balances.base import (FLUX, Balance, Linearization, Rows, State, StepContext,
                                     Unknown, hold_undetermined, scale_free_norm)
from fipymodel.fv.operators import constrain_faces, term_matrix
from fipymodel.laws.expression import LawExpression
from fipymodel.parameter import ParameterError

__all__ = ["TransportBalance", "ZERO_GRADIENT", "ZERO_FLUX"]

#: the inlet condition that takes the cell's own value (a developed inflow)
ZERO_GRADIENT = "zero-gradient"
#: the wall condition with no diffusive flux (no convective one passes a wall anyway)
ZERO_FLUX = "zero-flux"
#: coordinates every declared expression may name
COORDINATES = ("x", "y")


class TransportBalance(Balance):
    """A declared field's balance, built from its :class:`FieldDeclaration`.

    ``parameters``: the scene's numbers (its own parameters take precedence under
    their short names); ``fields``: every field of the model an expression may
    name; ``given``: values of fields the scene fixes (J = J0 without grinding)."""

    def __init__(self, disc, declaration, *, parameters: dict, fields: tuple[str, ...],
                 given: dict | None = None):
        self.bind(disc)
        d = self.declaration = declaration
        self.name = d.name
        self.residual_names = (d.name,)
        self.given = dict(given or {})
        names = {**parameters, **d.own}
        mesh, ops = disc.mesh, disc.ops
        cells = np.asarray(mesh.cellCenters)
        faces = np.asarray(mesh.faceCenters)
        self.cell_xy = {"x": cells[0], "y": cells[1]}
        self.source = LawExpression(d.source, fields=tuple(fields) + COORDINATES,
                                    parameters=names, what=f"field {d.name}: source")
        self.arguments = [f for f in self.source.arguments if f not in COORDINATES]
        place = lambda text, what, at: self._on(text, names, what, at)
        self.gamma = None
        if d.diffusivity is not None:
            self.gamma = place(d.diffusivity, "diffusivity", faces)
            if np.any(self.gamma < 0):
                raise ParameterError(f"field {d.name}: diffusivity {d.diffusivity!r} is negative "
                                     f"(down to {self.gamma.min():.4g}); it must be >= 0")
        self.var = fipy.CellVariable(mesh=mesh, name=d.name)
        inlet = np.asarray(disc.grid.inlet, dtype=bool) & ops.open
        outlet = np.asarray(disc.grid.outlet, dtype=bool) & ops.open
        self.inflow = np.full(ops.nf, np.nan)
        fixed = np.zeros(ops.nf, dtype=bool)
        values = np.zeros(ops.nf)
        zero_gradient = outlet.copy()
        if d.inlet == ZERO_GRADIENT:
            zero_gradient |= inlet
        else:
            values = np.where(inlet, place(d.inlet, "inlet", faces), values)
            fixed |= inlet
            self.inflow = np.where(inlet, values, np.nan)
        if d.walls != ZERO_FLUX:
            values = np.where(ops.wall, place(d.walls, "walls", faces), values)
            fixed |= ops.wall
        constrain_faces(self.var, values, fixed, zero_gradient)
        self.face_velocity = fipy.FaceVariable(mesh=mesh, rank=1, name=f"{d.name} face velocity")
        #: the diffusion rows, built once (Gamma does not change)
        self.diffusion = (term_matrix(-fipy.DiffusionTerm(
            coeff=fipy.FaceVariable(mesh=mesh, value=self.gamma)), self.var)
            if self.gamma is not None else None)
        self.initial = place(d.initial, "initial", cells)

    def _on(self, text: str, names: dict, what: str, at: np.ndarray) -> np.ndarray:
        """An expression of x, y and parameters evaluated at the points ``at``."""
        law = LawExpression(text, fields=COORDINATES, parameters=names,
                            what=f"field {self.name}: {what}")
        return np.broadcast_to(law.value(x=at[0], y=at[1]), at[0].shape).astype(float)

    @property
    def unknowns(self) -> tuple[Unknown, ...]:
        d = self.declaration
        lo, hi = d.bounds if d.bounds is not None else (-math.inf, math.inf)
        return (Unknown(d.name, d.label, d.units, expected=(lo, hi),
                        expected_label=f"[{lo:g}, {hi:g}]"),)

    def initial_fields(self, kind: str) -> dict[str, np.ndarray]:
        return {self.name: self.initial.copy()}

    # -- assembly ----------------------------------------------------------------
    def _inputs(self, state: State) -> dict[str, np.ndarray]:
        out = {f: state.get(f, self.given.get(f)) for f in self.arguments}
        return {**out, **self.cell_xy}

    def _system(self, state: State, ctx: StepContext):
        """(A, b): the transport, diffusion and transient rows, without the source."""
        ops, nc = self.disc.ops, self.disc.nc
        A, b = sp.csr_matrix((nc, nc)), np.zeros(nc)
        if self.declaration.transport:
            self.face_velocity.setValue(ops.normals * (state.flux / ops.areas))
            # a fresh term each time (FiPy issue #1223: a reused term may keep its stencil)
            A, b = term_matrix(fipy.UpwindConvectionTerm(coeff=self.face_velocity), self.var)
        if self.diffusion is not None:
            A, b = A + self.diffusion[0], b + self.diffusion[1]
        if ctx.transient:                           # owned by the base: V (c - c_old) / dt
            old = ctx.old[self.name] if ctx.old is not None else state[self.name]
            A = A + sp.diags(ops.volumes / ctx.dt)
            b = b + ops.volumes / ctx.dt * old
        return A.tocsr(), b

    def _source(self, state: State):
        inputs = self._inputs(state)
        return self.source.value(**inputs), inputs

    def _linearised(self, state: State, ctx: StepContext):
        """``(A', b', idle, inputs)``: ``A' c = b'`` with the source linearised about the
        current c (``A' = A - V dq/dc``), cells without an equation held (``idle``)."""
        A, b = self._system(state, ctx)
        V = self.disc.ops.volumes
        q, inputs = self._source(state)
        c = state[self.name]
        dq = (self.source.derivative(self.name, **inputs) if self.name in self.arguments
              else np.zeros_like(c))
        A, b, idle = hold_undetermined((A - sp.diags(V * dq)).tocsr(), b + V * (q - dq * c), c)
        return A, b, idle, inputs

    def linearize(self, state: State, ctx: StepContext) -> Linearization:
        A, b, idle, inputs = self._linearised(state, ctx)
        c = state[self.name]
        r = A @ c - b
        residuals = {self.name: scale_free_norm(r, abs(A) @ np.abs(c) + np.abs(b))}
        frozen = State({k: np.array(v, copy=True) for k, v in state.fields.items()},
                       state.flux.copy())

        def rows(columns) -> Rows:
            ops, h = self.disc.ops, self.disc.grid.h
            keep = sp.diags((~idle) / h)
            blocks = {(self.name, self.name): (A / h).tocsr()}
            for f in self.arguments:
                if f != self.name and f in columns:
                    dq = self.source.derivative(f, **inputs)
                    blocks[(self.name, f)] = keep @ sp.diags(-ops.volumes * dq)
            if self.declaration.transport:
                up = ops.upwind_face_values(frozen[self.name], frozen.flux, self.inflow)
                blocks[(self.name, FLUX)] = (keep @ ops.S @ sp.diags(up)).tocsr()
            return Rows({self.name: -r / h}, blocks)
        return Linearization(residuals, rows)

    def residuals(self, state: State, ctx: StepContext) -> dict[str, float]:
        return self.linearize(state, ctx).residuals

    def segregated_system(self, state: State, ctx: StepContext) -> dict[str, tuple]:
        """``A' c = b'`` with the source linearised about the current c."""
        A, b, _, _ = self._linearised(state, ctx)
        return {self.name: (A, b)}

    # -- results -----------------------------------------------------------------
    def diagnostics(self, state: State) -> dict[str, float]:
        """Min, max, the outlet's flux-weighted mean and, with bounds, the share outside."""
        ops, c = self.disc.ops, state[self.name]
        outlet = np.asarray(self.disc.grid.outlet, dtype=bool) & ops.open
        F = state.flux[outlet]
        mean = float(np.sum(F * c[ops.id0[outlet]]) / np.sum(F)) if np.sum(F) > 0 else math.nan
        out = {f"min_{self.name}": float(c.min()), f"max_{self.name}": float(c.max()),
               f"outlet_mean_{self.name}": mean}
        if self.declaration.bounds is not None:
            lo, hi = self.declaration.bounds
            margin = 1e-9 * max(1.0, abs(lo), abs(hi))
            out[f"fraction_{self.name}_outside"] = float(np.mean((c < lo - margin)
                                                                 | (c > hi + margin)))
        return out

    # -- words (from the declaration) -------------------------------------------------
    def terms(self, transient: bool) -> dict[str, list[str]]:
        d = self.declaration
        lines = [f"TransientTerm: d{d.name}/dt"] if transient else []
        if d.transport:
            lines.append(f"UpwindConvectionTerm: div({d.name} v) (Rhie-Chow fluxes)")
        if d.diffusivity is not None:
            lines.append(f"DiffusionTerm: div(Gamma grad {d.name}), Gamma = {d.diffusivity}")
        lines.append(f"source: q = {d.source}"
                     + (f" ({', '.join(f'{k} = {v:g}' for k, v in d.parameters)})"
                        if d.parameters else ""))
        return {d.name: lines}

    def left_out(self, transient: bool) -> list[str]:
        d, out = self.declaration, []
        if not d.transport:
            out.append(f"convection of {d.name}: transport = false")
        if d.diffusivity is None:
            out.append(f"diffusion of {d.name}: no diffusivity declared")
        if not transient:
            out.append(f"TransientTerm of {d.name}: steady scene")
        return out

    def boundary_conditions(self) -> list[str]:
        d = self.declaration
        inlet = (f"inlet: zero normal gradient of {d.name}" if d.inlet == ZERO_GRADIENT
                 else f"inlet: {d.name} = {d.inlet}")
        walls = (f"walls: no flux of {d.name}" if d.walls == ZERO_FLUX
                 else f"walls: {d.name} = {d.walls}")
        return [inlet, walls, f"outlet: free outflow of {d.name}"]
