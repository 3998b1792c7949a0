"""The transported-scalar base (fipymodel/balances/scalar_transport.py) used from
Python: a tracer decaying along the channel's streamlines, v . grad c = -k c,
c = 1 at the inlet, exact c = exp(-k (H - y) / |vy(x)|) with the Hagen-Poiseuille
vy (constant viscosity, p0 = 1).  Measured relative L1 errors: 4.55e-2, 2.37e-2,
1.22e-2 at n = 20, 40, 80 (first-order upwind: orders 0.94, 0.96)."""

import numpy as np
import fipy

import fipymodel as fm
from conftest import observed_order

K = 0.5


class DecayingTracer(fm.ScalarTransportBalance):
    name = "tracer"
    residual_names = ("tracer",)
    unknowns = (fm.Unknown("c", "decaying tracer", "1"),)

    def __init__(self, k, growth=0.0):
        self.k, self.growth = k, growth

    def bind(self, disc):
        super().bind(disc)
        mesh = disc.mesh
        inlet, outlet = (np.asarray(f, dtype=bool) for f in (disc.grid.inlet, disc.grid.outlet))
        var = fipy.CellVariable(mesh=mesh, name="c")
        var.constrain(1.0, where=fipy.FaceVariable(mesh=mesh, value=inlet) > 0.5)
        var.faceGrad.constrain(0.0, where=fipy.FaceVariable(mesh=mesh, value=outlet) > 0.5)
        self.setup_transport(var, field="c", inflow=np.where(inlet, 1.0, np.nan))

    def initial_fields(self, kind):
        return {"c": np.ones(self.disc.nc)}

    def source_rates(self, state):
        # q = -k c + growth c^2 / 2: the increasing part is explicit in a segregated solve
        c = state["c"]
        return fm.SourceRates.split(-self.k * c + 0.5 * self.growth * c ** 2,
                                    -self.k + self.growth * c, c)

    def terms(self, transient):
        return {"tracer": ["UpwindConvectionTerm: div(c v)", "source: q = -k c"]}

    def boundary_conditions(self):
        return ["inlet: c = 1", "outlet: free outflow", "walls: no flux"]


def tracer_error(n, **kw):
    scene = fm.scene("channel", n=n, p0=1.0, viscosity="constant", eta0=1.0, **kw)
    model = fm.Model(scene, extra_balances=[DecayingTracer(K)])
    state, report = fm.solve_steady(model)
    assert report.converged
    x, y = (np.asarray(c) for c in model.grid.mesh.cellCenters)
    vy = -(scene.p0 + scene.g) * (scene.L ** 2 - x ** 2) / (2 * scene.eta0)
    exact = np.exp(-K * (scene.H - y) / np.abs(vy))
    return np.abs(state["c"] - exact).sum() / exact.sum()


def test_the_decaying_tracer_converges_at_first_order():
    errors = [tracer_error(n) for n in (20, 40)]
    assert observed_order([20, 40], errors) >= 0.9       # measured 0.94
    assert errors[-1] < 0.03                             # measured 2.37e-2


def test_the_newton_blocks_are_the_derivatives_of_the_residual():
    """dR/dc of the base (implicit, explicit and growth parts together) against
    central differences of the residual, on a source whose slope changes sign."""
    from fipymodel.balances.base import State, StepContext
    model = fm.Model(fm.scene("channel", n=10), extra_balances=[DecayingTracer(K, growth=0.2)])
    tracer = model.balances[-1]
    state, _ = fm.solve_steady(model)
    rng = np.random.default_rng(1)
    state["c"] = 0.2 + 4.8 * rng.random(model.disc.nc)     # slope -k + 0.2 c of both signs
    ctx, h = StepContext(), model.disc.grid.h

    def residual(c):
        s = State({**state.fields, "c": c}, state.flux)
        A, b = tracer.segregated_system(s, ctx)["c"]
        return (A @ c - b) / h
    J = tracer.linearize(state, ctx).rows({"c"}).blocks[("c", "c")].toarray()
    c0, eps = state["c"], 1e-6
    for j in rng.choice(model.disc.nc, 6, replace=False):
        e = np.zeros_like(c0)
        e[j] = eps
        column = (residual(c0 + e) - residual(c0 - e)) / (2 * eps)
        assert np.abs(column - J[:, j]).max() <= 1e-6 * np.abs(J[:, j]).max()
