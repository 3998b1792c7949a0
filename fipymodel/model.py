"""Assembly by need: turn a Scene into the discrete equations it needs.

Only the terms a scene needs exist: no transient term in a steady run, no
convection term in a Stokes scene, no transpose viscous term (grad eta .
grad v^T) when eta is constant, no J equation when nothing is ground.
:meth:`Model.describe` lists what was assembled and what was left out, and why.
"""

from __future__ import annotations

import numpy as np

from .flow import FlowDiscretization, FlowState
from .geometry import GeometryError
from .mesh import build_grid
from .microinertia import MicroinertiaEquation
from .scene import Scene
from .viscosity import viscosity_law

__all__ = ["Model", "build_model"]


class Model:
    """The grid, flow discretisation, laws and (optional) J equation of a scene."""

    def __init__(self, scene: Scene, *, body_force=None, wall_velocity=None, open_faces=None,
                 transpose_term: bool | None = None):
        """``body_force`` and ``wall_velocity`` (arrays, or callables of the grid)
        and ``open_faces`` serve verification (manufactured solutions);
        ``transpose_term=False`` drops div(eta (grad v)^T) to show that it matters."""
        self.scene = scene
        self._extras = dict(body_force=body_force, wall_velocity=wall_velocity,
                            open_faces=open_faces, transpose_term=transpose_term)
        self.grid = grid = build_grid(scene.geometry, scene.n, inside=scene.mask)
        mesh = grid.mesh
        if scene.domain != "cavity" and open_faces is None:
            missing = [name for name, faces in (("inlet (y = H)", grid.inlet),
                                                ("outlet (y = 0)", grid.outlet))
                       if not np.any(np.asarray(faces.value))]
            if missing:
                raise GeometryError(
                    f"the medium does not reach the {' or the '.join(missing)}: nothing can flow "
                    "through it; a mask must touch the top and bottom edges of the rectangle "
                    "(or use domain='cavity' for a closed box)")
        fy = np.asarray(mesh.faceCenters[1])
        p_open = np.where(fy > 0.5 * scene.H, scene.p0, 0.0)
        if scene.domain == "cavity" and wall_velocity is None and open_faces is None:
            # closed box; the lid (y = H) moves with speed 1 in +x
            open_faces = np.zeros(mesh.numberOfFaces, dtype=bool)
            lid = np.abs(fy - scene.H) < 1e-9 * grid.h
            wall_velocity = np.array([lid.astype(float), np.zeros(mesh.numberOfFaces)])
        if callable(wall_velocity):
            wall_velocity = wall_velocity(grid)
        if callable(body_force):
            body_force = body_force(grid)
        if callable(open_faces):
            open_faces = open_faces(grid)
        self.disc = FlowDiscretization(grid, g=scene.g, p_open=p_open, inertia=scene.inertia,
                                       wall_velocity=wall_velocity, open_faces=open_faces,
                                       body_force=body_force)
        self.law = viscosity_law(scene.viscosity, eta0=scene.eta0, eta_star=scene.eta_star,
                                 lam=scene.lam)
        grinding = scene.grinding != "none"
        self.micro = (MicroinertiaEquation(self.disc, J0=scene.J0, alpha=scene.alpha,
                                           law=scene.grinding, scheme=scene.scheme)
                      if grinding else None)
        x, y = (np.asarray(c) for c in mesh.cellCenters)
        if scene.J_field is not None and not grinding:
            self.fixed_J = np.asarray(scene.J_field(x, y), dtype=float) * np.ones_like(x)
        else:
            self.fixed_J = None
        self.J_varies = grinding or self.fixed_J is not None
        self.variable_viscosity = (not self.law.constant) and self.J_varies
        self.transpose_term = self.variable_viscosity if transpose_term is None else bool(transpose_term)
        if not self.J_varies:
            eta = float(np.asarray(self.law(np.array([scene.J0])))[0])
            self._constant_eta = np.full(self.disc.ops.nf, eta)
        if self.micro is not None:
            self.micro.var.setValue(scene.J0)
        # bounds the discrete J of a built-in law keeps (the coupled solver
        # projects iterates onto them): >= min(1, initial J), and <= J0 for
        # compression-only grinding (the literal law grows J under tension);
        # nothing is known of a user law's J, and the TVD deferred correction
        # is not bounded in 2-D (channel, n = 80: J down to 1 - 5e-6), so
        # neither is projected at all
        low = 0.0 if (scene.transient and scene.initial == "empty") else 1.0
        high = scene.J0 if scene.grinding == "compression-only" else np.inf
        unbounded = callable(scene.grinding) or scene.scheme == "tvd"
        self.J_bounds = (-np.inf, np.inf) if unbounded else (low, high)

    def at_resolution(self, n: int) -> "Model | None":
        """The same model on another grid (None if an extra is a fixed array)."""
        extras = self._extras
        if any(v is not None and not callable(v) and not isinstance(v, bool)
               for v in extras.values()):
            return None
        return Model(self.scene.replace(n=n), **extras)

    # -- fields ----------------------------------------------------------------
    def J_of(self, state: FlowState) -> np.ndarray:
        if state.J is not None:
            return state.J
        if self.fixed_J is not None:
            return self.fixed_J
        return np.full(self.disc.nc, self.scene.J0)

    def eta_cell(self, J: np.ndarray | None) -> np.ndarray:
        if not self.J_varies:
            return np.full(self.disc.nc, self._constant_eta[0])
        J = self.fixed_J if J is None else J
        return self.law(J)

    def eta_face(self, J: np.ndarray | None) -> np.ndarray:
        """Face viscosity: arithmetic mean of the two cells (cell value outside)."""
        if not self.J_varies:
            return self._constant_eta
        eta = self.eta_cell(J)
        if not np.all(np.isfinite(eta)) or np.any(eta <= 0):
            bad = eta[~(np.isfinite(eta) & (eta > 0))][:3]
            raise FloatingPointError(f"viscosity law {self.law.name!r} gave non-positive "
                                     f"or non-finite values {bad}")
        return self.disc.ops.interpolate_cell_field(eta)

    def initial_state(self, kind: str = "steady") -> FlowState:
        """Zero velocity and pressure; J = J0 (``filled``) or J = 0 (``empty``)."""
        state = self.disc.zero_state()
        if self.micro is not None:
            value = 0.0 if kind == "empty" else self.scene.J0
            state.J = np.full(self.disc.nc, value)
        elif self.fixed_J is not None:
            state.J = self.fixed_J.copy()
        return state

    # -- description ----------------------------------------------------------
    def describe(self) -> dict:
        """Assembled terms per equation, and what was left out with the reason."""
        s = self.scene
        transient = s.transient
        mom = []
        if transient:
            mom.append("TransientTerm: dv/dt")
        if s.inertia:
            mom.append("UpwindConvectionTerm: (v . grad) v with Rhie-Chow face fluxes")
        mom.append(f"DiffusionTerm: div(eta grad v), eta = {self.law.formula}"
                   if self.J_varies else
                   f"DiffusionTerm: div(eta grad v), eta = {self._constant_eta[0]:g} (constant)")
        if self.transpose_term:
            mom.append("transpose viscous term: div(eta (grad v)^T) = grad eta . grad v^T "
                       "(variable eta; paper eqs. 2.12-2.13)")
        mom.append("pressure gradient: -grad p (Gauss)")
        if s.g:
            mom.append(f"gravity: -g e_y, g = {s.g}")
        left_out = []
        if not transient:
            left_out.append("TransientTerm: steady scene")
        if not s.inertia:
            left_out.append("convection (v . grad) v: Stokes scene (inertia = false)")
        if not self.transpose_term:
            left_out.append("transpose viscous term grad eta . grad v^T: eta is constant, "
                            "so div(eta (grad v)^T) = eta grad(div v) = 0")
        if self.micro is None:
            left_out.append("microinertia equation: nothing is ground (grinding = 'none')")
        if not s.g:
            left_out.append("gravity: g = 0")
        eqs = {"momentum (x, y)": mom,
               "continuity": ["div v = 0 with Rhie-Chow face fluxes "
                              "(relaxation-independent D = V / a_P)"]}
        if self.micro is not None:
            eqs["microinertia"] = self.micro.describe(transient)
        bcs = []
        if self.disc.closed:
            bcs.append("closed domain: pressure fixed by its zero mean (Lagrange multiplier)")
            if s.domain == "cavity":
                bcs.append("lid y = H: vx = 1, vy = 0")
        else:
            bcs.append(f"inlet: p = p0 = {s.p0}, zero-gradient velocity"
                       + (f", J = J0 = {s.J0}" if self.micro is not None else ""))
            bcs.append("outlet: p = 0, zero-gradient velocity" +
                       (", free outflow of J" if self.micro is not None else ""))
        bcs.append("walls: no slip" + (", no flux of J" if self.micro is not None else ""))
        return {"equations": eqs, "boundary conditions": bcs, "left out": left_out}


def build_model(scene: Scene, **kwargs) -> Model:
    return Model(scene, **kwargs)
