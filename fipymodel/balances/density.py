"""A compressible medium: the bulk density from a declared law, and the mass fluxes.

    rho = R(p, J, ...)       default  exp(p / K) (1 + delta (J0 - J) / (J0 - 1))

relative to the feed's density (rho = 1 at p = 0, J = J0; docs/model.md
section 15).  The pressure stays the unknown: the law gives rho and its
derivatives from the law parser's symbolic rules.  The mass flux through a
face is

    m_f = rho_f F_f,    rho_f = the mean of the face's two cells' rho (the cell's
                        own on an outflow boundary face), or on an inflow face
                        the law at the boundary's p and J (the inlet's p0 and J0)

with F_f the Rhie-Chow volume flux.  By default (``face_density =
"central"``) the density is interpolated, not upwinded: the mass flux is then
second order where rho varies (a manufactured solution on the funnel,
tests/test_compressible_mms.py: every field of order 2.0 to n = 80, where the
upwind cell's rho leaves pressure and rho of order 1.2 and the velocity 1.7
and falling).  ``face_density = "upwind"`` takes the upwind cell's rho (first
order).  Strongly compacting media (K of order 1) on coarse grids may converge
with one and not the other, either way round: paper-thermal with K = 2,
zeta = 0.05 at n = 10 diverges with central and converges with upwind; at
n = 20 central converges and upwind reports a thermal runaway; at n = 40 both
converge (their mass outflows 2.17 and 2.67: such a medium needs finer grids).  The
derivatives of m with respect to the cell fields are ``diag(F) W diag(d rho /
d field)``, W the face weights (zero on inflow faces, whose rho is the
boundary's).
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
    inflow density; ``face_density``: ``"central"`` or ``"upwind"``."""

    def __init__(self, disc, text: str, *, parameters: dict, fields: tuple[str, ...],
                 given: dict, boundary: dict[str, np.ndarray], face_density: str = "central"):
        self.disc = disc
        self.face_density = face_density
        self.text = text
        self.law = LawExpression(text, fields=fields, parameters=parameters,
                                 what="density law")
        self.arguments = tuple(self.law.arguments)
        self.given = dict(given)
        ops = disc.ops
        self._boundary = {f: np.broadcast_to(boundary.get(f, self.given.get(f, 0.0)),
                                             (ops.nf,)).copy() for f in self.arguments}
        self.boundary_rho = self._boundary_density()
        self.interior = ops.interior
        self.id0 = ops.id0
        self.id1 = np.where(ops.id1 >= 0, ops.id1, ops.id0)

    def _boundary_density(self) -> np.ndarray:
        return np.broadcast_to(self.law.value(**self._boundary), (self.disc.ops.nf,)).copy()

    def set_inflow(self, name: str, values: np.ndarray) -> None:
        """A field's prescribed values on the inflow faces (NaN elsewhere: kept), for the
        inflow density: a declared field's inlet value, known once its balance is built."""
        if name in self._boundary:
            given = np.isfinite(values)
            self._boundary[name] = np.where(given, values, self._boundary[name])
            self.boundary_rho = self._boundary_density()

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

    def inflow(self, flux: np.ndarray) -> np.ndarray:
        """Whether each face is an inflow boundary face (its rho the boundary's)."""
        return ~self.interior & (flux < 0)

    def face_weights(self, flux: np.ndarray) -> sp.csr_matrix:
        """W (faces x cells): rho_f = W rho away from the inflow faces.  Central: a half on
        each of an interior face's cells; upwind: the whole upwind cell (F_f >= 0: the
        face's first); the whole cell on an outflow boundary face, nothing on an inflow
        face."""
        inflow = self.inflow(flux)
        nf = flux.size
        if self.face_density == "upwind":
            cell = np.where(flux >= 0, self.id0, self.id1)
            return sp.csr_matrix(((~inflow).astype(float), (np.arange(nf), cell)),
                                 shape=(nf, self.disc.nc))
        half = np.where(inflow, 0.0, 0.5)            # a boundary face: id1 = id0, 0.5 + 0.5
        return sp.csr_matrix((np.concatenate([half, half]),
                              (np.tile(np.arange(nf), 2), np.concatenate([self.id0, self.id1]))),
                             shape=(nf, self.disc.nc))

    def face_rho(self, state, flux: np.ndarray) -> np.ndarray:
        """rho_f: the mean of the face's cells, the boundary's on inflow faces."""
        inflow = self.inflow(flux)
        return np.where(inflow, self.boundary_rho, self.face_weights(flux) @ self.rho(state))

    def face_rho_jacobian(self, state, flux: np.ndarray) -> dict[str, sp.csr_matrix]:
        """d rho_f / d field: ``W diag(d rho / d field)`` (faces x cells)."""
        W = self.face_weights(flux)
        return {f: (W @ sp.diags(d)).tocsr() for f, d in self.derivatives(state).items()}

    def mass_flux_jacobian(self, state, flux: np.ndarray) -> dict[str, sp.csr_matrix]:
        """d m_f / d field through rho_f: ``diag(F) d rho_f / d field`` (faces x cells)."""
        F = sp.diags(flux)
        return {f: (F @ J).tocsr() for f, J in self.face_rho_jacobian(state, flux).items()}
