"""The balance of a declared field (``scenes/fields.py``; docs/model.md section 12).

    s dc/dt + div(c F) - div(Gamma grad c) = q(c, other fields, x, y)

a transported scalar (``scalar_transport.py``: FiPy's ``UpwindConvectionTerm``
on the Rhie-Chow fluxes when ``transport``, the transient term, the residual
and every Newton block) with ``-DiffusionTerm(Gamma)`` when a diffusivity is
declared and the inlet, wall and outlet conditions of the declaration as FiPy
constraints.  Gamma is evaluated at the face centres: once, when it names
only x, y and parameters; at every assembly, with the fields it names
interpolated to the faces (the mean of the two cells, the cell's value on a
boundary face), when it names fields, its derivatives chained into the Newton
blocks.  The source is the declared expression, linearised with the law
parser's symbolic derivatives: dq/dc for the field's own rows,
dR/df = -V dq/df for each other unknown f that q names.
"""

from __future__ import annotations

import math

import numpy as np
import fipy

from fipymodel.balances.base import State, Unknown
from fipymodel.balances.scalar_transport import ScalarTransportBalance, SourceRates
from fipymodel.fv.operators import constrain_faces, term_matrix
from fipymodel.laws.expression import LawExpression
from fipymodel.laws.law_vocabulary import LawRangeError
from fipymodel.parameter import ParameterError

__all__ = ["DiffusivityError", "TransportBalance", "ZERO_GRADIENT", "ZERO_FLUX"]

#: the inlet condition that takes the cell's own value (a developed inflow)
ZERO_GRADIENT = "zero-gradient"
#: the wall condition with no diffusive flux (no convective one passes a wall anyway)
ZERO_FLUX = "zero-flux"
#: coordinates every declared expression may name
COORDINATES = ("x", "y")


class DiffusivityError(LawRangeError):
    """A declared diffusivity that depends on the fields turned negative in a state."""

    hint = "fix the diffusivity: it must be >= 0 wherever the fields go"


class TransportBalance(ScalarTransportBalance):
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
        self.gamma = self.gamma_law = None
        if d.diffusivity is not None:
            law = LawExpression(d.diffusivity, fields=tuple(fields) + COORDINATES,
                                parameters=names, what=f"field {d.name}: diffusivity")
            if any(f not in COORDINATES for f in law.arguments):
                self.gamma_law = law
                self.face_xy = {"x": faces[0], "y": faces[1]}
                self.to_faces = disc.ops.cell_to_face
            else:
                self.gamma = place(d.diffusivity, "diffusivity", faces)
                if np.any(self.gamma < 0):
                    raise ParameterError(f"field {d.name}: diffusivity {d.diffusivity!r} is "
                                         f"negative (down to {self.gamma.min():.4g}); it must "
                                         "be >= 0")
        var = fipy.CellVariable(mesh=mesh, name=d.name)
        inlet, outlet = disc.inlet_faces, disc.outlet_faces
        inflow = np.full(ops.nf, np.nan)
        fixed = np.zeros(ops.nf, dtype=bool)
        values = np.zeros(ops.nf)
        zero_gradient = outlet.copy()
        if d.inlet == ZERO_GRADIENT:
            zero_gradient |= inlet
        else:
            values = np.where(inlet, place(d.inlet, "inlet", faces), values)
            fixed |= inlet
            inflow = np.where(inlet, values, np.nan)
        if d.walls != ZERO_FLUX:
            values = np.where(disc.wall_faces, place(d.walls, "walls", faces), values)
            fixed |= disc.wall_faces
        constrain_faces(var, values, fixed, zero_gradient)
        self.fixed_faces, self.fixed_values = fixed, values
        # a closed domain gives the field its values through fixed walls only
        self.needs_inflow = d.walls == ZERO_FLUX
        # the diffusion rows are built once when Gamma does not change
        diffusion = (term_matrix(-fipy.DiffusionTerm(
            coeff=fipy.FaceVariable(mesh=mesh, value=self.gamma)), var)
            if self.gamma is not None else None)
        self.scheme = d.scheme
        self.setup_transport(var, field=d.name, inflow=inflow, transported=d.transport,
                             diffusion=diffusion)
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

    # -- a diffusivity of the fields ------------------------------------------------------
    def face_diffusivity(self, state: State):
        """Gamma_f at the fields interpolated to the faces, with its derivatives."""
        law = self.gamma_law
        if law is None:
            return None
        names = [f for f in law.arguments if f not in COORDINATES]
        inputs = {f: self.to_faces @ np.asarray(state.get(f, self.given.get(f)), dtype=float)
                  for f in names}
        if self.name in inputs:                     # the field's own boundary values
            inputs[self.name] = np.where(self.fixed_faces, self.fixed_values,
                                         inputs[self.name])
        inputs.update(self.face_xy)
        gamma = np.broadcast_to(law.value(**inputs), self.disc.ops.nf)
        if np.any(gamma < 0):
            f = int(np.argmin(gamma))
            raise DiffusivityError(
                f"field {self.name}: diffusivity {self.declaration.diffusivity!r} is "
                f"{gamma[f]:.4g} < 0 at the face ({self.face_xy['x'][f]:.4g}, "
                f"{self.face_xy['y'][f]:.4g}) "
                + ", ".join(f"{k} = {inputs[k][f]:.4g}" for k in names)
                + "; a diffusivity must be >= 0")
        slopes = {f: (np.broadcast_to(law.derivative(f, **inputs), gamma.shape)
                      * (~self.fixed_faces if f == self.name else 1.0), self.to_faces)
                  for f in names if f in state}
        return gamma, slopes

    # -- the source ------------------------------------------------------------------
    #: a declared field per unit mass: rho q in a compressible medium
    per_unit_mass = True

    def source_rates(self, state: State) -> SourceRates:
        """q and its derivatives by the declared expression's symbolic rules."""
        inputs = {f: state.get(f, self.given.get(f)) for f in self.arguments}
        inputs.update(self.cell_xy)
        c = state[self.name]
        q = self.source.value(**inputs)
        own = (self.source.derivative(self.name, **inputs) if self.name in self.arguments
               else np.zeros_like(c))
        others = {f: self.source.derivative(f, **inputs)
                  for f in self.arguments if f != self.name and f in state}
        return SourceRates.split(np.broadcast_to(q, c.shape), np.broadcast_to(own, c.shape),
                                 c, others)

    # -- results -----------------------------------------------------------------
    def diagnostics(self, state: State) -> dict[str, float]:
        """Min, max, the outlet's flux-weighted mean and, with bounds, the share outside."""
        ops, c = self.disc.ops, state[self.name]
        outlet = self.disc.outlet_faces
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
        lines = [f"equation: {d.equation}"] if d.equation is not None else []
        mass = getattr(self.disc, "medium", None) is not None
        lines += ([f"storage d(rho {d.name})/dt: V (rho {d.name} - rho_old {d.name}_old) / dt"
                   if mass else f"TransientTerm: d{d.name}/dt"] if transient else [])
        if d.transport:
            lines.append(f"UpwindConvectionTerm: div({d.name} v) (Rhie-Chow fluxes)"
                         + (" + van Leer deferred correction" if d.scheme == "tvd" else ""))
        if d.diffusivity is not None:
            lines.append(f"DiffusionTerm: div(Gamma grad {d.name}), Gamma = {d.diffusivity}"
                         + (" (fields at the faces)" if self.gamma_law is not None else ""))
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
