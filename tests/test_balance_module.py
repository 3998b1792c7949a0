"""A balance is a module: a passive scalar added from outside the package.

    v . grad c = D lap c + q        in the straight channel (vx = 0, vy = vy(x))

with c = c* on the whole boundary (FiPy's convection term takes the fixed
value on an outflow face too, so the outlet carries the exact flux).  For c*(x, y) = a y + s (L^2 - x^2) / (2 D) and q = a vy(x) + s,
with vy the Hagen-Poiseuille profile, c* is the exact solution: the upwind
convection of a field linear in y is exact, and so is the 5-point diffusion
of a parabola, so the error comes from the wall conditions (half a cell from
the wall centres: second order) and from the discrete vy.

The balance uses only public names (``fm.Balance``, ``fm.Unknown``,
``fm.Parameter``, ``fm.Rows``, ``fm.Linearization``, ``fm.FLUX``,
``fm.term_matrix``, ``fm.scale_free_norm``) and joins the flow through
``fm.Model(scene, extra_balances=[...])``; the block-Newton driver solves it
coupled with the flow (its flux block reaches the velocity and pressure
through the driver's chain rule).
"""

import numpy as np
import pytest
import scipy.sparse as sp
import fipy

import fipymodel as fm
from conftest import observed_order
from fipymodel.verification.exact import poiseuille_vy

A_SLOPE, S_SOURCE = 1.0, 1.0


class PassiveScalar(fm.Balance):
    """v . grad c = D lap c + q with c = c* on the boundary."""

    name = "scalar"
    residual_names = ("scalar",)
    unknowns = (fm.Unknown("c", "passive scalar", "1"),)
    parameters = (fm.Parameter("D", float, 0.1, low=0.0, low_open=True, unit="1",
                               used_by="scalar", doc="diffusivity of the scalar"),)

    def __init__(self, exact, source, **values):
        self.values = self.check_parameters(values)
        self.exact, self.source_of = exact, source

    def bind(self, disc):
        super().bind(disc)
        mesh = disc.mesh
        xf, yf = (np.asarray(c) for c in mesh.faceCenters)
        x, y = (np.asarray(c) for c in mesh.cellCenters)
        self.var = fipy.CellVariable(mesh=mesh, name="c")
        self.var.constrain(fipy.FaceVariable(mesh=mesh, value=self.exact(xf, yf)),
                           where=mesh.exteriorFaces)
        #: the value each boundary face's convective flux carries
        self.boundary_value = np.where(np.asarray(mesh.exteriorFaces), self.exact(xf, yf), np.nan)
        self.velocity = fipy.FaceVariable(mesh=mesh, rank=1)
        self.q = fipy.CellVariable(mesh=mesh, value=self.source_of(x, y))

    def initial_fields(self, kind):
        return {"c": np.zeros(self.disc.nc)}

    def _system(self, state):
        ops = self.disc.ops
        self.velocity.setValue(ops.normals * (state.flux / ops.areas))
        term = (fipy.UpwindConvectionTerm(coeff=self.velocity)
                - fipy.DiffusionTerm(coeff=self.values["D"]) - self.q)
        return fm.term_matrix(term, self.var)

    def linearize(self, state, ctx):
        A, b = self._system(state)
        c = state["c"]
        r = A @ c - b
        ops, h = self.disc.ops, self.disc.grid.h
        c_up = np.where(np.isnan(self.boundary_value), ops.upwind_face_values(c, state.flux),
                        self.boundary_value)
        return fm.Linearization(
            {"scalar": fm.scale_free_norm(r, abs(A) @ np.abs(c) + np.abs(b))},
            lambda columns: fm.Rows({"c": -r / h}, {("c", "c"): (A / h).tocsr(),
                                                    ("c", fm.FLUX): ops.S @ sp.diags(c_up / h)}))

    def segregated_system(self, state, ctx):
        return {"c": self._system(state)}

    def terms(self, transient):
        return {"passive scalar": ["UpwindConvectionTerm: v . grad c",
                                   f"DiffusionTerm: D lap c, D = {self.values['D']:g}",
                                   "source q(x, y)"]}

    def boundary_conditions(self):
        return ["walls, inlet and outlet: c = c*"]


def channel_scalar(n, D=0.1, **changes):
    scene = fm.scene("channel", n=n, **changes)
    L = scene.L

    def vy(x):
        return poiseuille_vy(x, p0=scene.p0, g=scene.g, eta=scene.eta0, L=L, H=scene.H)

    def exact(x, y):
        return A_SLOPE * y + S_SOURCE * (L ** 2 - x ** 2) / (2 * D)

    def source(x, y):
        return A_SLOPE * vy(x) + S_SOURCE

    return scene, PassiveScalar(exact, source, D=D), exact


def solve_scalar(n, **kwargs):
    scene, balance, exact = channel_scalar(n, **kwargs)
    model = fm.Model(scene, extra_balances=[balance])
    state, report = fm.solve_steady(model)
    x, y = (np.asarray(c) for c in model.grid.mesh.cellCenters)
    c_exact = exact(x, y)
    error = np.linalg.norm(state["c"] - c_exact) / np.linalg.norm(c_exact)
    return error, model, state, report


def test_scalar_balance_is_solved_coupled_with_the_flow_to_its_exact_solution():
    error, model, state, report = solve_scalar(20)
    assert report.reason == "converged" and set(report.residuals) == {
        "momentum", "continuity", "scalar"}
    assert report.counters.gmres_fallbacks == 0           # solved in the block system
    # Newton: the coupled system converges in a few iterations (a linear problem)
    assert report.iterations <= 3
    assert error < 2e-3


def test_scalar_error_is_second_order():
    errors = [solve_scalar(n)[0] for n in (10, 20, 40)]
    assert observed_order((10, 20, 40), errors) >= 1.8


def test_picard_coupling_reaches_the_same_discrete_answer():
    from fipymodel.solvers.newton import solve_newton
    _, model, coupled, _ = solve_scalar(20)
    scene, balance, _ = channel_scalar(20)
    picard, report = solve_newton(fm.Model(scene, extra_balances=[balance]), coupled=False,
                                  tolerances=fm.Tolerances.uniform(1e-10, 200))
    assert report.reason == "converged"
    assert np.abs(picard["c"] - coupled["c"]).max() <= 1e-7 * np.abs(coupled["c"]).max()


def test_the_balance_declares_its_parameters_and_terms():
    with pytest.raises(fm.ParameterError, match="D=-1.0"):
        PassiveScalar(None, None, D=-1.0)
    with pytest.raises(fm.ParameterError, match="has no parameter 'kappa'"):
        PassiveScalar(None, None, kappa=1.0)
    scene, balance, _ = channel_scalar(20)
    described = fm.Model(scene, extra_balances=[balance]).describe()
    assert "DiffusionTerm: D lap c, D = 0.1" in described["equations"]["passive scalar"]
    assert "walls, inlet and outlet: c = c*" in described["boundary conditions"]


def test_the_scalar_field_is_in_the_dataset():
    scene, balance, exact = channel_scalar(20)
    ds = fm.solve(scene, extra_balances=[balance])
    assert ds["c"].attrs["long_name"] == "passive scalar"
    assert ds.attrs["balances"] == "flow, scalar"
    x, y = np.meshgrid(ds.x, ds.y)
    c = exact(x, y)
    assert float(np.nanmax(np.abs(ds["c"] - c)) / np.max(c)) < 5e-3


def test_a_closed_domain_refuses_a_balance_that_needs_inflow():
    """``needs_inflow`` (default True) keeps a user's transported field out of a
    cavity; the spin balance declares False and is accepted (tests/test_spin.py)."""
    _, balance, _ = channel_scalar(10)
    with pytest.raises(fm.GeometryError, match=r"no inflow .* drop the balances \['scalar'\]"):
        fm.Model(fm.scene("cavity", n=10), extra_balances=[balance])
