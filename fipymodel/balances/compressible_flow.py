"""The terms a compressible medium adds to the flow balance (docs/model.md section 15).

    div(rho v) = 0:  the face fluxes are mass fluxes m_f = rho_f F_f (``density.py``)
    rho g:           the weight (``FlowDiscretization.momentum``'s ``rho``)
    grad(lambda div v),  lambda = zeta - 2 eta / 3,  div v = (1/V) sum_f F_f

with F the Rhie-Chow volume fluxes (so div v vanishes with the density's
changes: the incompressible limit exactly).  Its Newton rows: the mass
fluxes' Jacobian ``diag(rho_f) dF + diag(F) d rho_f``, the weight's
``V g d rho``, and the bulk term ``-G diag(lambda / V) S diag(1/rho_f) m``
through the mass fluxes (chained by the driver), rho_f and eta.

A time step (implicit Euler, the old step's density rho_old) stores mass and
momentum in conservative form:

    continuity  V (rho - rho_old) / dt + sum_f m_f = 0
    momentum    V (rho v - rho_old v_old) / dt + ...   (``FlowDiscretization.momentum``)

whose rows gain ``diag(V d rho/df / dt)`` (continuity, scaled by 1/h like its
rows) and ``diag(V v d rho/df / dt)`` (momentum) for each field f of the law.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from fipymodel.balances.base import FLUX, State

__all__ = ["CompressibleFlow", "plus"]


def plus(block, extra):
    """``block + extra`` (``extra`` alone where there is no block yet), CSR."""
    return (extra if block is None else block + extra).tocsr()


class CompressibleFlow:
    """A compressible ``medium``'s terms in the flow balance ``flow`` (a ``FlowBalance``:
    its viscosity and discretisation), with the bulk viscosity zeta."""

    def __init__(self, flow, medium, *, bulk_viscosity: float = 0.0):
        self.flow = flow
        self.medium = medium
        self.disc = flow.disc
        self.zeta = float(bulk_viscosity)

    def bulk_lambda(self, state: State) -> np.ndarray:
        """lambda = zeta - 2 eta / 3 per cell."""
        return self.zeta - 2.0 / 3.0 * self.flow.eta_cell(state)

    def divergence(self, state: State) -> np.ndarray:
        """div v per cell: the Rhie-Chow volume fluxes' sum over the volume."""
        return (self.disc.ops.S @ state.volume_flux) / self.disc.ops.volumes

    def bulk_force(self, state: State) -> tuple[np.ndarray, np.ndarray]:
        """V grad(lambda div v) per cell (x, y): the isotropic viscous stress."""
        _, (Gx, Gy) = self.disc.divergence_operators()
        q = self.bulk_lambda(state) * self.divergence(state)
        return Gx @ q, Gy @ q

    def derived_fields(self, state: State) -> dict[str, tuple]:
        """The density and the divergence of the velocity."""
        return {"rho": (self.medium.rho(state), "bulk density relative to the feed's", "1"),
                "div_v": (self.divergence(state), "divergence of the velocity, -D ln(rho)/Dt "
                          "(negative where the medium compacts)", "1")}

    def diagnostics(self, state: State) -> dict[str, float]:
        """The mass flows, the densities at the inlet and the outlet (mass over volume
        flow) and the compaction rho_out / rho_in."""
        disc = self.disc
        m, F = state.flux, state.volume_flux
        inlet, outlet = disc.inlet_faces, disc.outlet_faces
        rho_in = float(m[inlet].sum() / F[inlet].sum())
        rho_out = float(m[outlet].sum() / F[outlet].sum())
        turn = 2 * np.pi if disc.grid.axisymmetric else 1.0
        return {"mass_inflow_rate": float(-turn * m[inlet].sum()),
                "mass_outflow_rate": float(turn * m[outlet].sum()),
                "inlet_density": rho_in, "outlet_density": rho_out,
                "compaction": rho_out / rho_in}

    def old_density(self, state: State, ctx) -> np.ndarray | None:
        """rho_old, the density of the step's old state (None: steady)."""
        if ctx is None or not ctx.transient:
            return None
        return self.medium.rho(ctx.old if ctx.old is not None else state)

    def storage(self, state: State, ctx) -> np.ndarray | None:
        """V (rho - rho_old) / dt per cell, the continuity row's mass storage (None: steady)."""
        rho_old = self.old_density(state, ctx)
        if rho_old is None:
            return None
        return self.disc.ops.volumes * (self.medium.rho(state) - rho_old) / ctx.dt

    def storage_rows(self, state: State, blocks: dict, columns, dt: float) -> None:
        """d/df of the storage in continuity, V (d rho/df) / (dt h), and in momentum,
        V v (d rho/df) / dt, added to ``blocks`` for each field f of the law."""
        V, h = self.disc.ops.volumes, self.disc.grid.h
        for name, d_rho in self.medium.derivatives(state).items():
            if name not in columns:
                continue
            rate = V * d_rho / dt
            blocks[("p", name)] = plus(blocks.get(("p", name)), sp.diags(rate / h))
            for row in ("vx", "vy"):
                blocks[(row, name)] = plus(blocks.get((row, name)), sp.diags(rate * state[row]))

    def rows(self, state: State, blocks: dict, fluxes: dict, compact, columns, dt=None):
        """The flow rows' compressible parts: ``(flux Jacobian, its compact stand-in)``
        of the mass fluxes, the weight's, the bulk term's and (a time step ``dt``) the
        storage's blocks added to ``blocks``."""
        disc, ops, medium, flow = self.disc, self.disc.ops, self.medium, self.flow
        if dt is not None:
            self.storage_rows(state, blocks, columns, dt)
        F = state.volume_flux
        rho_f = medium.face_rho(state, F)
        scale = sp.diags(rho_f)
        out = {name: (scale @ block).tocsr() for name, block in fluxes.items()}
        compact = (scale @ compact).tocsr()
        for name, block in medium.mass_flux_jacobian(state, F).items():
            if name in columns:
                out[name] = plus(out.get(name), block)
                if name == "p":
                    compact = plus(compact, block)
        for name, d_rho in medium.derivatives(state).items():
            if name in columns:
                blocks[("vy", name)] = plus(blocks.get(("vy", name)),
                                            sp.diags(disc.g * ops.volumes * d_rho))
        # the bulk term -G diag(lambda / V) S F, F = m / rho_f: through the mass flux
        # (chained by the driver) and through rho_f
        _, (Gx, Gy) = disc.divergence_operators()
        weight = sp.diags(self.bulk_lambda(state) / ops.volumes) @ ops.S
        per_mass = weight @ sp.diags(1.0 / rho_f)
        per_rho = weight @ sp.diags(-F / rho_f)
        d_rho_f = medium.face_rho_jacobian(state, F)
        for row, G in (("vx", Gx), ("vy", Gy)):
            blocks[(row, FLUX)] = plus(blocks.get((row, FLUX)), -(G @ per_mass))
            for name, J in d_rho_f.items():
                if name in columns:
                    blocks[(row, name)] = plus(blocks.get((row, name)), -(G @ per_rho @ J))
        div = self.divergence(state)
        for name in flow.viscosity.arguments:
            if name in columns and flow.varies:
                deta = flow.viscosity.derivative(name, **flow.law_arguments(state))
                for row, G in (("vx", Gx), ("vy", Gy)):
                    blocks[(row, name)] = plus(blocks.get((row, name)),
                                               G @ sp.diags(2.0 / 3.0 * div * deta))
        return out, compact
