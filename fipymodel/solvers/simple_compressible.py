"""The pressure correction of SIMPLE / SIMPLEC for a compressible medium.

With the predictor's volume fluxes F* (Rhie-Chow, ``simple.py``), the density
rho* at the current pressure and the mass fluxes m* = rho_f* F*, a pressure
correction p' changes the mass fluxes by

    m'_f = rho_f* F'_f + F*_f (d rho / dp)_f p'_f,    F'_f = -Dc_f A_f (grad p')_f . n_f

(the face density's weights of ``density.CompressibleMedium``: the mean of the
face's two cells, or the upwind cell; nothing on inflow faces, whose density is
the boundary's).  Continuity of the corrected mass fluxes, sum_f (m* + m')_f = 0,
is the pressure-correction equation

    sum_f [ rho_f* Dc_f A_f (grad p')_f . n_f - F*_f (d rho / dp)_f p'_f ] = sum_f m*_f

with p' = 0 on open faces: a diffusion of p' with the coefficient rho_f* Dc_f and
a convection of p' by the volume fluxes (the medium's compressibility).  Then
p += alpha_p p', F = F* + F', rho from the law at the new p and m = rho_f F.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from fipymodel.balances.base import State
from fipymodel.solvers.linear import DirectSolver

__all__ = ["CompressibleCorrection"]


class CompressibleCorrection:
    """``L p' = S m*``, ``L = S diag(rho_f* Dc_f A_f) N - S diag(F*) W diag(d rho/dp)``
    (N the normal gradient with p' = 0 on open faces, W the face density's weights),
    refactorised every sweep (rho* and F* change)."""

    def __init__(self, disc, medium):
        self.disc, self.medium = disc, medium
        self.solver = DirectSolver()

    def density_term(self, state: State, flux_star: np.ndarray) -> sp.csr_matrix:
        """``S diag(F*) W diag(d rho/dp)``: the mass fluxes' change through the density
        at the faces, per unit p' (cells x cells)."""
        d_rho_f = self.medium.face_rho_jacobian(state, flux_star).get("p")
        if d_rho_f is None:                 # a density law without p: incompressible by pressure
            return sp.csr_matrix((self.disc.nc, self.disc.nc))
        return (self.disc.ops.S @ sp.diags(flux_star) @ d_rho_f).tocsr()

    def solve(self, state: State, flux_star: np.ndarray, dc_face: np.ndarray) -> np.ndarray:
        """p' of the predictor's volume fluxes ``flux_star`` at ``state`` (its p and J)."""
        disc, ops = self.disc, self.disc.ops
        rho_f = self.medium.face_rho(state, flux_star)
        L = (ops.S @ sp.diags(rho_f * dc_face * ops.areas) @ disc.p_normal_grad.M
             - self.density_term(state, flux_star))
        self.solver.factorize(L.tocsc())
        return self.solver.solve(ops.S @ (rho_f * flux_star))

    def correct(self, state: State, star: State, dc_cell, dc_face, flux_star, alpha_p) -> None:
        """Corrected velocity, pressure, volume fluxes F = F* + F' and mass fluxes
        m = rho_f F with rho from the law at the new pressure."""
        disc = self.disc
        p_corr = self.solve(state, flux_star, dc_face)
        state["vx"] = star["vx"] - dc_cell * (disc.grad_p[0].M @ p_corr)
        state["vy"] = star["vy"] - dc_cell * (disc.grad_p[1].M @ p_corr)
        state["p"] = state["p"] + alpha_p * p_corr
        F = flux_star - dc_face * disc.ops.areas * (disc.p_normal_grad.M @ p_corr)
        state.volume_flux = F
        state.flux = self.medium.face_rho(state, F) * F
