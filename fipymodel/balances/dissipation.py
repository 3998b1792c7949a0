"""The dissipation of the medium per unit volume (docs/model.md section 10).

    Phi = (2 eta + kappa) D:D + 2 kappa (curl(v)/2 - omega)^2 + gamma |grad omega|^2,
    D   = (grad v + grad v^T) / 2,   D:D = vx_x^2 + vy_y^2 + (vx_y + vy_x)^2 / 2

(without the spin balance kappa = gamma = 0 and Phi = 2 eta D:D), from the
cell gradients of the velocity's and omega's face values (the wall values
included); on an axisymmetric section D:D gains the hoop strain (v_r / r)^2
and the spin part gamma (omega / r)^2 (the azimuthal omega's gradient).
A compressible medium adds the bulk term's dissipation lambda (div v)^2,
lambda = zeta - 2 eta / 3, written so that Phi >= 0:

    Phi += zeta (div v)^2 - (2 eta / 3) min((div v)^2, 3 D:D)

with div v the momentum's (the Rhie-Chow volume fluxes' sum over the cell,
zero in the incompressible limit exactly).  The fields themselves have
(tr D)^2 <= 3 D:D, so the min is the plain (div v)^2; it caps only where the
discrete div v and the Gauss gradients of D part by more than their error.
Its derivatives with respect to the cell values of
vx, vy and omega (sparse) and to eta (per cell) for the Newton rows of the
energy balance, and (:meth:`Dissipation.bulk_jacobian`) those of the bulk
term through the mass fluxes and the face density.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from fipymodel.balances.base import FLUX, State

__all__ = ["Dissipation"]


class Dissipation:
    """Phi on the flow discretisation, with the spin terms when ``spin`` (a
    ``spin.SpinCoupling``) is given with the spin-gradient viscosity ``gamma``, and the
    bulk term's when ``bulk`` (a compressible medium's ``CompressibleFlow``) is."""

    def __init__(self, disc, spin=None, gamma: float = 0.0, bulk=None):
        ops = disc.ops
        #: G[k][a]: d v_k / d x_a in the cells (Gauss, the velocity's face values)
        self.G = [[ops.cell_gradient(disc.v_face[k], a) for a in (0, 1)] for k in (0, 1)]
        self.spin = spin
        #: the cells' radii on an axisymmetric section (None: plane)
        self.radius = (np.asarray(disc.mesh.cellCenters[0]) if disc.grid.axisymmetric
                       else None)
        self.kappa = 0.0 if spin is None else spin.kappa
        self.gamma = float(gamma) if spin is not None else 0.0
        self.bulk = bulk

    def _parts(self, state: State):
        (Gux, Guy), (Gwx, Gwy) = self.G
        u, w = state["vx"], state["vy"]
        ux, uy, wx, wy = Gux(u), Guy(u), Gwx(w), Gwy(w)
        strain = ux ** 2 + wy ** 2 + 0.5 * (uy + wx) ** 2            # D:D
        if self.radius is not None:
            strain = strain + (u / self.radius) ** 2                  # the hoop strain
        parts = {"ux": ux, "uy": uy, "wx": wx, "wy": wy, "strain": strain}
        if self.spin is not None:
            parts["q"] = 0.5 * (wx - uy) - state["omega"]               # curl(v)/2 - omega
            parts["grad_omega"] = self.spin.omega_gradient(state)
        if self.bulk is not None:
            div = self.bulk.divergence(state)
            parts["div"] = div
            parts["capped"] = div ** 2 > 3 * strain      # min((div v)^2, 3 D:D) = 3 D:D
        return parts

    def value(self, state: State, eta: np.ndarray) -> np.ndarray:
        """Phi per cell for the cell viscosity ``eta``."""
        parts = self._parts(state)
        phi = (2 * eta + self.kappa) * parts["strain"]
        if self.spin is not None:
            gx, gy = parts["grad_omega"]
            phi = phi + 2 * self.kappa * parts["q"] ** 2 + self.gamma * (gx ** 2 + gy ** 2)
            if self.radius is not None:                              # the azimuthal omega
                phi = phi + self.gamma * (state["omega"] / self.radius) ** 2
        if self.bulk is not None:            # zeta (div v)^2 - (2 eta/3) min((div v)^2, 3 D:D)
            div2 = parts["div"] ** 2
            capped = np.minimum(div2, 3 * parts["strain"])
            phi = phi + self.bulk.zeta * div2 - 2.0 / 3.0 * eta * capped
        return phi

    def derivatives(self, state: State, eta: np.ndarray) -> dict:
        """d Phi / d(vx, vy, omega) as sparse matrices (cells x cells) and
        d Phi / d eta per cell (key ``"eta"``)."""
        p = self._parts(state)
        c = 2 * eta + self.kappa
        if self.bulk is not None:            # a capped cell's -2 eta D:D cancels 2 eta D:D
            c = c - 2 * eta * p["capped"]
        (Gux, Guy), (Gwx, Gwy) = ([g.M for g in row] for row in self.G)
        shear = p["uy"] + p["wx"]
        out = {"vx": sp.diags(2 * c * p["ux"]) @ Gux + sp.diags(c * shear) @ Guy,
               "vy": sp.diags(2 * c * p["wy"]) @ Gwy + sp.diags(c * shear) @ Gwx,
               "eta": 2 * p["strain"]}
        if self.bulk is not None:
            out["eta"] = out["eta"] - 2.0 / 3.0 * np.minimum(p["div"] ** 2, 3 * p["strain"])
        if self.radius is not None:
            out["vx"] = out["vx"] + sp.diags(2 * c * state["vx"] / self.radius ** 2)
        if self.spin is not None:
            q, k = p["q"], self.kappa
            out["vx"] = out["vx"] - sp.diags(2 * k * q) @ Guy
            out["vy"] = out["vy"] + sp.diags(2 * k * q) @ Gwx
            gx, gy = p["grad_omega"]
            Mx, My = self.spin.omega_gradient_matrices()
            out["omega"] = (sp.diags(-4 * k * q)
                            + 2 * self.gamma * (sp.diags(gx) @ Mx + sp.diags(gy) @ My))
            if self.radius is not None:
                out["omega"] = out["omega"] + sp.diags(2 * self.gamma * state["omega"]
                                                       / self.radius ** 2)
        return {k: (v.tocsr() if sp.issparse(v) else v) for k, v in out.items()}

    def bulk_jacobian(self, state: State, eta: np.ndarray, columns) -> dict:
        """d Phi / d(m, f) per cell of the bulk term through div v = S (m / rho_f) / V:
        ``w S diag(1 / rho_f)`` for the mass fluxes (key ``FLUX``) and
        ``w S diag(-F / rho_f) d rho_f / df`` for each field f of the density law in
        ``columns``, w = 2 div v (zeta - 2 eta / 3 uncapped) / V ({} without the term)."""
        if self.bulk is None:
            return {}
        p = self._parts(state)
        medium, ops = self.bulk.medium, self.bulk.disc.ops
        F = state.volume_flux
        rho_f = medium.face_rho(state, F)
        lam = self.bulk.zeta - 2.0 / 3.0 * eta * ~p["capped"]
        weight = sp.diags(2 * p["div"] * lam / ops.volumes) @ ops.S
        out = {FLUX: (weight @ sp.diags(1.0 / rho_f)).tocsr()}
        per_rho = weight @ sp.diags(-F / rho_f)
        for name, J in medium.face_rho_jacobian(state, F).items():
            if name in columns:
                out[name] = (per_rho @ J).tocsr()
        return out
