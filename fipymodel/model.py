"""Assembly by need: turn a Scene into the list of balances it needs.

Only what a scene needs exists: the flow balance always (mass + momentum; no
transient term in a steady run, no convection in a Stokes scene, no
transpose viscous term when eta is constant), the microinertia balance when
something is ground, and any balance the caller adds
(``Model(scene, extra_balances=[...])``).  :meth:`Model.describe` reads the
assembled terms of each balance and says what was left out, and why.
"""

from __future__ import annotations

import math
import warnings

import numpy as np

from fipymodel.balances.base import Balance, State, Unknown
from fipymodel.balances.energy import EnergyBalance
from fipymodel.balances.flow import FlowBalance
from fipymodel.balances.flow_discretization import FlowDiscretization
from fipymodel.balances.microinertia import MicroinertiaBalance
from fipymodel.balances.spin import SpinBalance, SpinCoupling
from fipymodel.balances.transport import TransportBalance
from fipymodel.geometry.gridcheck import ResolutionWarning
from fipymodel.geometry.memory import large_grid_iterative
from fipymodel.geometry.mesh import build_grid
from fipymodel.balances.density import CompressibleMedium
from fipymodel.balances.feed import prescribed_cuts
from fipymodel.geometry.shapes import GeometryError
from fipymodel.laws.production import production_law
from fipymodel.laws.viscosity import (THERMAL_FIELDS, VISCOSITY_FIELDS, viscosity_law,
                                      with_temperature)
from fipymodel.scenes.scene import Scene

__all__ = ["Model"]

#: flow unknowns (3 x cells) above which ``jacobian="auto"`` is compact: at
#: n = 400 (436,000 unknowns) the full Jacobian's factors need 1.8 GB and the
#: run peaks at 4.0 GB (84 s); the compact one needs 1.3 GB (see README)
AUTO_COMPACT_SIZE = 300_000


class Model:
    """The grid and the balances of a scene: the flow first, then the others.

    ``body_force`` and ``wall_velocity`` (arrays, or callables of the grid),
    ``open_faces``, and the spin balance's ``spin_source`` (per cell) and
    ``spin_wall_value`` (per face) and the energy balance's ``heat_source``
    (per cell) and ``heat_wall_value`` (T on isothermal walls, per face) serve
    verification (manufactured solutions);
    ``transpose_term=False`` drops div(eta (grad v)^T) to show that it
    matters; ``extra_balances`` are :class:`~fipymodel.balances.base.Balance`
    instances solved coupled with the others (each is handed the flow
    discretisation with ``bind``).
    """

    def __init__(self, scene: Scene, *, body_force=None, wall_velocity=None, open_faces=None,
                 transpose_term: bool | None = None, extra_balances: list[Balance] = (),
                 spin_source=None, spin_wall_value=None, heat_source=None,
                 heat_wall_value=None):
        self.scene = scene
        self._extras = dict(body_force=body_force, wall_velocity=wall_velocity,
                            open_faces=open_faces, transpose_term=transpose_term,
                            spin_source=spin_source, spin_wall_value=spin_wall_value,
                            heat_source=heat_source, heat_wall_value=heat_wall_value)
        self.grid = grid = build_grid(scene.section, scene.n, inside=scene.mask,
                                      linear_solver=self._linear_path(scene),
                                      kind=scene.geometry)
        self.disc = disc = self._discretisation(grid, body_force, wall_velocity, open_faces)
        x, y = (np.asarray(c) for c in grid.mesh.cellCenters)
        ground = scene.grinding != "none"
        #: fields the scene fixes (a J_field without grinding)
        self.given = ({"J": np.asarray(scene.J_field(x, y), dtype=float) * np.ones_like(x)}
                      if scene.J_field is not None and not ground else {})
        values = scene.numbers()             # the symbols of expression laws (user ones too)
        declared = tuple(d.name for d in scene.fields)
        law = viscosity_law(scene.viscosity, parameters=values,
                            fields=(THERMAL_FIELDS if scene.energy else VISCOSITY_FIELDS)
                            + declared)
        if scene.energy:                  # eta(J) exp(-beta T), or a law of T as written
            law = with_temperature(law, scene.beta, values)
        J_varies = ((ground or "J" in self.given) or "T" in law.arguments
                    or any(name in law.arguments for name in declared))
        varies = (not law.constant) and J_varies
        spin_source, spin_wall_value, heat_source, heat_wall_value = (
            f(grid) if callable(f) else f
            for f in (spin_source, spin_wall_value, heat_source, heat_wall_value))
        coupling = (SpinCoupling(disc, kappa=scene.kappa, inlet=scene.spin_inlet,
                                 walls=scene.spin_walls, wall_value=spin_wall_value)
                    if scene.kappa > 0 else None)
        if coupling is not None and math.sqrt(scene.gamma / scene.kappa) < 0.5 * grid.h:
            length = math.sqrt(scene.gamma / scene.kappa)
            warnings.warn(ResolutionWarning(
                f"the micropolar length sqrt(gamma/kappa) = {length:.3g} is below half a cell "
                f"(h = {grid.h:.3g}): the spin layers at the walls are not resolved; use "
                f"n >= {math.ceil(0.5 / length)} or a larger gamma"), stacklevel=2)
        medium = None
        if scene.compressible:
            fy = np.asarray(grid.mesh.faceCenters[1])
            medium = CompressibleMedium(
                disc, scene.density, parameters=values, face_density=scene.face_density,
                fields=("p", "J") + (("T",) if scene.energy else ()) + declared,
                given={"J": scene.J0, **self.given},
                boundary={"p": disc.p_open, "J": np.where(fy > 0.5 * scene.H, scene.J0, 1.0)})
        disc.medium = medium
        if transpose_term is None:        # eta grad(div v) and eta's gradient need it
            transpose_term = varies or medium is not None
        self.flow = FlowBalance(disc, law, given={"J": scene.J0}, varies=J_varies,
                                transpose_term=transpose_term,
                                compact_jacobian=self._compact(scene, grid), spin=coupling,
                                medium=medium, bulk_viscosity=scene.zeta)
        self.balances: list[Balance] = [self.flow]
        #: what assembly by need left out, and why
        self.absent = []
        if ground:
            low = 0.0 if (scene.transient and scene.initial == "empty") else 1.0
            self.balances.append(MicroinertiaBalance(
                disc, J0=scene.J0, law=production_law(scene.grinding, alpha=scene.alpha,
                                                  parameters=values),
                scheme=scene.scheme, lower_bound=low))
        else:
            self.absent.append("microinertia equation: nothing is ground (grinding = 'none')")
        if coupling is not None:
            self.balances.append(SpinBalance(disc, coupling, gamma=scene.gamma, s=scene.s,
                                             J0=scene.J0, source=spin_source))
        else:
            self.absent.append("spin balance: kappa = 0 (no vortex viscosity), so omega does "
                               "not act on the flow and is not solved")
        if scene.energy:
            self.balances.append(EnergyBalance(
                disc, self.flow, Pe=scene.Pe, Ec=scene.Ec, inlet=scene.thermal_inlet,
                walls=scene.thermal_walls, scheme=scene.thermal_scheme, spin=coupling,
                gamma=scene.gamma, source=heat_source, wall_value=heat_wall_value))
        else:
            self.absent.append("energy balance: energy = false (no temperature)")
        solved = [u.name for b in self.balances for u in b.unknowns] + list(declared)
        fixed = {"J": self.given.get("J", scene.J0)} if not ground else {}
        for declaration in scene.fields:
            self.balances.append(TransportBalance(disc, declaration, parameters=values,
                                                  fields=tuple(solved + list(fixed)),
                                                  given=fixed))
            if medium is not None:        # a density law of the field: its inflow value
                medium.set_inflow(declaration.name, self.balances[-1].inflow)
        self.extra_balances = list(extra_balances)
        for balance in self.extra_balances:
            balance.bind(disc)
            self.balances.append(balance)
        names = [u.name for b in self.balances for u in b.unknowns]
        if len(set(names)) != len(names):
            raise ValueError(f"two balances declare the same unknown: {names}")
        inflow = [b.name for b in self.balances[1:] if b.needs_inflow]
        if disc.closed and inflow:
            raise GeometryError("a closed domain has no inflow for a transported field: "
                                f"drop the balances {inflow}")

    def _discretisation(self, grid, body_force, wall_velocity, open_faces) -> FlowDiscretization:
        scene = self.scene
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
        wall_velocity, body_force, open_faces = (
            f(grid) if callable(f) else f for f in (wall_velocity, body_force, open_faces))
        cuts = prescribed_cuts(scene, grid, np.asarray(mesh.faceNormals),
                               np.asarray(mesh.scaledFaceAreas))
        if cuts is not None:
            if wall_velocity is not None or open_faces is not None:
                raise ValueError("a scene that prescribes a cut's velocity takes no "
                                 "wall_velocity or open_faces hooks")
            open_faces = (np.asarray(grid.inlet) | np.asarray(grid.outlet)) & ~cuts.faces
            wall_velocity = cuts.velocity
        self.cuts = cuts
        return FlowDiscretization(grid, g=scene.g, p_open=p_open, inertia=scene.inertia,
                                  wall_velocity=wall_velocity, open_faces=open_faces,
                                  body_force=body_force,
                                  cut_faces=None if cuts is None else cuts.faces)

    @staticmethod
    def _compact(scene: Scene, grid) -> bool:
        """Whether the scene's ``jacobian`` setting asks for the compact Jacobian
        (``auto``: above AUTO_COMPACT_SIZE on the direct path only; the compact
        Jacobian saves LU fill, which the iterative path has none of, and costs
        Newton iterations: paper n = 100, 15 instead of 4)."""
        if scene.jacobian == "auto":
            cells = grid.number_of_cells
            return (3 * cells > AUTO_COMPACT_SIZE
                    and not large_grid_iterative(Model._linear_path(scene)))
        return scene.jacobian == "compact"

    @staticmethod
    def _linear_path(scene: Scene) -> str:
        """The scene's ``linear_solver``, as the path policy reads it: a closed domain
        always takes the direct path (``linear_strategy.make_strategy``)."""
        return "superlu" if scene.domain == "cavity" else scene.linear_solver

    def at_resolution(self, n: int) -> "Model | None":
        """The same model on another grid (None if an extra is a fixed array or a balance)."""
        extras = self._extras
        if self.extra_balances or any(v is not None and not callable(v) and not isinstance(v, bool)
                                      for v in extras.values()):
            return None
        return Model(self.scene.replace(n=n), **extras)

    # -- unknowns and fields ------------------------------------------------------
    @property
    def unknowns(self) -> list[Unknown]:
        return [u for b in self.balances for u in b.unknowns]

    @property
    def transported(self) -> list[Balance]:
        """The balances after the flow (joined to it in the Newton system)."""
        return self.balances[1:]

    def balance(self, name: str) -> Balance | None:
        """The balance called ``name`` (None if the scene does not need it)."""
        return next((b for b in self.balances if b.name == name), None)

    def initial_state(self, kind: str = "filled") -> State:
        """Every balance's first values (``filled``: J = J0; ``empty``: J = 0) and the given fields."""
        fields = {}
        for balance in self.balances:
            fields.update(balance.initial_fields(kind))
        fields.update({k: v.copy() for k, v in self.given.items()})
        return State(fields, self.disc.velocity_flux(fields["vx"], fields["vy"]))

    def eta_cell(self, state: State) -> np.ndarray:
        return self.flow.eta_cell(state)

    # -- description ----------------------------------------------------------
    def describe(self) -> dict:
        """Assembled terms per equation, boundary conditions, and what was left out with the reason."""
        transient = self.scene.transient
        equations, bcs, left_out = {}, [], []
        for balance in self.balances:
            equations.update(balance.terms(transient))
            bcs.extend(balance.boundary_conditions())
            left_out.extend(balance.left_out(transient))
        unused = [f"parameter {name} = {getattr(self.scene, name)!r}: set, but has no effect "
                  f"because {why}" for name, why in self.scene.unused_parameters().items()]
        return {"equations": equations, "boundary conditions": bcs,
                "left out": left_out + self.absent + unused}
