"""Prescribed velocities on the inlet and outlet cuts (a feeder, a controlled discharge).

A scene's ``inlet_velocity = [vx, vy]`` or ``outlet_velocity`` (expressions in
x, y and the scene's parameters, through the law parser) makes that cut a
Dirichlet boundary of the velocity, in place of its pressure: its faces are
walls for the flow (the prescribed value, zero normal pressure gradient, no
Rhie-Chow correction) and stay the inlet or outlet of the transported fields.
``feed_rate = Q`` prescribes the inlet's normal velocity instead:

    uniform:    vy = -Q / A,                      A = sum of the inlet's face areas
    parabolic:  vy = -Q w(x) / sum_f w_f A_f,     w = 1 - (x / x_edge)^2

(areas per length of depth, or the full turn 2 pi r h of an axisymmetric
section; the discrete inflow is Q exactly).  With both cuts prescribed the
domain is closed and its pressure is fixed by its zero mean.  Refused by
name: an inlet velocity that leaves the medium, an outlet velocity that
enters it, and two cuts whose flows differ by more than ``IMBALANCE``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from fipymodel.laws.expression import LawExpression
from fipymodel.parameter import ParameterError

__all__ = ["IMBALANCE", "PrescribedCuts", "prescribed_cuts"]

#: the largest relative difference of two prescribed cuts' volume flows
IMBALANCE = 1e-3


@dataclass
class PrescribedCuts:
    """The faces with a prescribed velocity and their values (2, nfaces)."""

    faces: np.ndarray
    velocity: np.ndarray
    inflow: float
    outflow: float | None

    @property
    def closed(self) -> bool:
        return self.outflow is not None and self.inflow is not None


def _expression_values(texts, scene, centres, what: str) -> np.ndarray:
    """(2, nfaces) of the expressions ``texts`` = [vx, vy] at the face centres."""
    if len(texts) != 2:
        raise ParameterError(f"{what}={list(texts)!r} must be two expressions [vx, vy]")
    names = scene.numbers()
    out = []
    for text, component in zip(texts, ("vx", "vy")):
        law = LawExpression(text, fields=("x", "y"), parameters=names,
                            what=f"{what} ({component})")
        out.append(np.broadcast_to(law.value(x=centres[0], y=centres[1]), centres[0].shape))
    return np.array(out, dtype=float)


def _feed(scene, faces, centres, areas, turn) -> np.ndarray:
    """(2, nfaces): the inlet's normal velocity of ``feed_rate`` (see the module docstring)."""
    x = centres[0]
    edge = np.max(np.abs(x[faces])) + 0.5 / scene.n       # the inlet's edge
    weight = np.where(faces, 1.0 - (x / edge) ** 2 if scene.feed_profile == "parabolic"
                      else 1.0, 0.0)
    vy = -scene.feed_rate * weight / np.sum(weight * areas * turn)
    return np.array([np.zeros_like(x), vy])


def prescribed_cuts(scene, grid, normals, areas) -> PrescribedCuts | None:
    """The scene's prescribed cuts on ``grid`` (None if it prescribes none)."""
    given = {"inlet": scene.inlet_velocity, "outlet": scene.outlet_velocity}
    if scene.feed_rate is not None and scene.inlet_velocity is not None:
        raise ParameterError("feed_rate and inlet_velocity both prescribe the inlet; give one")
    if scene.feed_rate is None and not any(v is not None for v in given.values()):
        return None
    if scene.domain == "cavity":
        raise ParameterError("a cavity has no inlet or outlet to prescribe a velocity on")
    centres = np.asarray(grid.mesh.faceCenters)
    turn = 2 * np.pi if grid.axisymmetric else 1.0
    faces = np.zeros(areas.size, dtype=bool)
    velocity = np.zeros((2, areas.size))
    rates = {}
    for cut in ("inlet", "outlet"):
        on = np.asarray(getattr(grid, cut), dtype=bool)
        if cut == "inlet" and scene.feed_rate is not None:
            values = _feed(scene, on, centres, areas, turn)
        elif given[cut] is not None:
            values = _expression_values(given[cut], scene, centres, f"{cut}_velocity")
        else:
            continue
        outward = np.sum(values * normals, axis=0) * areas * turn      # flux out of the medium
        wrong = on & ((outward > 0) if cut == "inlet" else (outward < 0))
        if wrong.any():
            f = int(np.flatnonzero(wrong)[0])
            sense = "leaves the medium through the inlet" if cut == "inlet" else \
                "enters the medium through the outlet"
            raise ParameterError(
                f"{cut}_velocity {sense} at x = {centres[0, f]:.4g} (v = ({values[0, f]:.4g}, "
                f"{values[1, f]:.4g})): a prescribed {cut} must carry the medium "
                + ("in (vy <= 0 on y = H)" if cut == "inlet" else "out (vy <= 0 on y = 0)"))
        faces |= on
        velocity[:, on] = values[:, on]
        rates[cut] = float(abs(outward[on].sum()))
    if len(rates) == 2:
        inflow, outflow = rates["inlet"], rates["outlet"]
        if abs(inflow - outflow) > IMBALANCE * max(inflow, outflow):
            raise ParameterError(
                f"the prescribed inflow {inflow:.6g} and outflow {outflow:.6g} differ by "
                f"{abs(inflow - outflow) / max(inflow, outflow):.2%} (allowed {IMBALANCE:.1%}): "
                "an incompressible medium cannot store the difference; prescribe one cut and "
                "leave the other's pressure")
    return PrescribedCuts(faces, velocity, rates.get("inlet"), rates.get("outlet"))
