"""A compressible medium: the bulk density from a declared law, and the mass fluxes.

    rho = R(p, J, ...)       default  exp(p / K) (1 + delta (J0 - J) / (J0 - 1))

relative to the feed's density (rho = 1 at p = 0, J = J0; docs/model.md
section 15).  The pressure stays the unknown: the law gives rho and its
derivatives from the law parser's symbolic rules.  The mass flux through a
face is

    m_f = rho_f F_f,    rho_f = rho of the upwind cell (F_f >= 0: the face's first
                        cell), or on an inflow face the law at the boundary's
                        p and J (the inlet's p0 and J0)

with F_f the Rhie-Chow volume flux.  Upwinding keeps the mass balance's
matrix an M-matrix in the density (a dense medium carried into a loose one,
never the reverse) and is what pressure-based compressible solvers do for
rho at the faces; it is first order where rho varies.  The derivatives of m
with respect to the cell fields are ``diag(F) U diag(d rho / d field)``, U the
upwind selection (zero on inflow faces, whose rho is the boundary's).
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from fipymodel.laws.expression import LawExpression
from fipymodel.laws.law_vocabulary import LawRangeError
from fipymodel.parameter_tables.balances import DEFAULT_DENSITY

__all__ = ["DEFAULT_DENSITY", "CompressibleMedium", "DensityError"]



class DensityError(LawRangeError):
    """The density law gave a non-positive or non-finite density."""

    hint = "fix the density law: it must be positive and finite wherever p and J go"


class CompressibleMedium:
    """The density law on the flow discretisation ``disc``.

    ``parameters``: the scene's numbers; ``fields``: the fields the law may name;
    ``given``: values of fields the scene fixes (J = J0 without grinding);
    ``boundary``: the fields' values on the open faces (p, J, ...) for the
    inflow density."""

    def __init__(self, disc, text: str, *, parameters: dict, fields: tuple[str, ...],
                 given: dict, boundary: dict[str, np.ndarray]):
        self.disc = disc
        self.text = text
        self.law = LawExpression(text, fields=fields, parameters=parameters,
                                 what="density law")
        self.arguments = tuple(self.law.arguments)
        self.given = dict(given)
        ops = disc.ops
        values = {f: np.broadcast_to(boundary.get(f, self.given.get(f, 0.0)), (ops.nf,))
                  for f in self.arguments}
        self.boundary_rho = np.broadcast_to(self.law.value(**values), (ops.nf,)).copy()
        self.interior = ops.interior
        self.id0 = ops.id0
        self.id1 = np.where(ops.id1 >= 0, ops.id1, ops.id0)

    def _inputs(self, state) -> dict[str, np.ndarray]:
        nc = self.disc.nc
        return {f: np.broadcast_to(state.get(f, self.given.get(f)), (nc,)) for f in self.arguments}

    def rho(self, state) -> np.ndarray:
        """rho per cell; DensityError where it is not positive and finite."""
        inputs = self._inputs(state)
        rho = np.broadcast_to(self.law.value(**inputs), (self.disc.nc,))
        bad = ~(np.isfinite(rho) & (rho > 0))
        if bad.any():
            i = int(np.flatnonzero(bad)[0])
            where = ", ".join(f"{k} = {v[i]:.4g}" for k, v in inputs.items())
            raise DensityError(f"density law {self.text!r} gave rho = {rho[i]:.4g} at cell {i} "
                               f"({where}) and {int(bad.sum())} cells in all; a density must "
                               "be positive and finite")
        return np.array(rho, dtype=float)

    def derivatives(self, state) -> dict[str, np.ndarray]:
        """d rho / d field per cell, for each field the law names that the state holds."""
        inputs = self._inputs(state)
        return {f: np.broadcast_to(self.law.derivative(f, **inputs), (self.disc.nc,)).copy()
                for f in self.arguments if f in state}

    def upwind(self, flux: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(cell, inflow)``: each face's upwind cell and whether it is an inflow boundary
        face (its rho the boundary's)."""
        inflow = ~self.interior & (flux < 0)
        cell = np.where(flux >= 0, self.id0, self.id1)
        return cell, inflow

    def face_rho(self, state, flux: np.ndarray) -> np.ndarray:
        """rho_f: the upwind cell's, the boundary's on inflow faces."""
        cell, inflow = self.upwind(flux)
        return np.where(inflow, self.boundary_rho, self.rho(state)[cell])

    def face_rho_jacobian(self, state, flux: np.ndarray) -> dict[str, sp.csr_matrix]:
        """d rho_f / d field: ``U diag(d rho / d field)`` (faces x cells), U the upwind
        selection (zero on inflow faces)."""
        cell, inflow = self.upwind(flux)
        nf = flux.size
        U = sp.csr_matrix(((~inflow).astype(float), (np.arange(nf), cell)),
                          shape=(nf, self.disc.nc))
        return {f: (U @ sp.diags(d)).tocsr() for f, d in self.derivatives(state).items()}

    def mass_flux_jacobian(self, state, flux: np.ndarray) -> dict[str, sp.csr_matrix]:
        """d m_f / d field through rho_f: ``diag(F) d rho_f / d field`` (faces x cells)."""
        F = sp.diags(flux)
        return {f: (F @ J).tocsr() for f, J in self.face_rho_jacobian(state, flux).items()}
