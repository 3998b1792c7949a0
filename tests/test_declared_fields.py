"""Declared fields: exact solutions, the built-in J balance as a declaration, the Newton
blocks against differences, the transient term, the scene file and the refusals."""

import numpy as np
import pytest

import fipymodel as fm
from fipymodel.balances.base import StepContext
from conftest import observed_order
from fipymodel.verification.exact import poiseuille_vy
from fipymodel.cli import main

DECAY = {"source": "q - r*c", "diffusivity": "D", "walls": "0", "inlet": "zero-gradient",
         "parameters": {"q": 1.0, "r": 4.0, "D": 0.2}}
FINES = {"long_name": "fines concentration", "source": "k * Max(p, 0) * (J - 1) - r * c",
         "diffusivity": "D", "bounds": [0, 10], "parameters": {"D": 0.01, "k": 0.5, "r": 0.0}}


def decay_error(n: int) -> float:
    """Max error of c(x) = (q/r) (1 - cosh(m x)/cosh(m L)), m = sqrt(r/D), across the channel:
    with zero-gradient inlet and outlet c does not vary along the flow, so v . grad c = 0."""
    ds = fm.solve(fm.scene("channel", n=n, fields={"c": DECAY}))
    q, r, D, L = 1.0, 4.0, 0.2, 0.5
    c = ds["c"].values
    x = np.broadcast_to(ds["x"].values, c.shape)
    exact = q / r * (1 - np.cosh(np.sqrt(r / D) * x) / np.cosh(np.sqrt(r / D) * L))
    inside = np.isfinite(c)
    return float(np.max(np.abs(c[inside] - exact[inside])))


def test_decay_diffusion_across_the_channel_is_second_order():
    errors = [decay_error(n) for n in (20, 40)]
    order = np.log2(errors[0] / errors[1])
    # measured: 1.33e-3, 3.62e-4 (order 1.88; 1.94 from n = 40 to 80): central diffusion with
    # the face value at the wall, O(h^2)
    assert errors[1] < 4e-4 and order >= 1.8


def nonlinear_diffusion_error(n: int) -> float:
    """Max error of c = cos(k x), k = pi / (2 L), across the channel with Gamma = D (1 + a c):
    the source q = -(Gamma(c) c')' written in x makes it exact (c = 0 on the walls, no
    variation along the flow)."""
    L, D, a = 0.5, 0.2, 2.0
    ds = fm.solve(fm.scene("channel", n=n, fields={"c": {
        "diffusivity": "D*(1 + a*c)", "walls": "0", "inlet": "zero-gradient",
        "source": "D*k*k*((1 + a*cos(k*x))*cos(k*x) - a*sin(k*x)**2)",
        "parameters": {"D": D, "a": a, "k": np.pi / (2 * L)}}}))
    c = ds["c"].values
    x = np.broadcast_to(ds["x"].values, c.shape)
    inside = np.isfinite(c)
    return float(np.max(np.abs(c[inside] - np.cos(np.pi / (2 * L) * x[inside]))))


def test_a_diffusivity_of_the_field_itself_is_second_order():
    errors = [nonlinear_diffusion_error(n) for n in (20, 40)]
    # measured: 3.42e-3, 8.56e-4 (order 2.00; 2.00 from n = 40 to 80).  Gamma on a wall face
    # from the cell's value instead of the wall's c = 0 gave 9.38e-3, 2.66e-3 (order 1.82)
    assert observed_order([20, 40], errors) >= 1.9 and errors[1] < 1e-3


def transported_profile_error(n: int) -> float:
    """Max error above y = 0.3 H, relative to max |c|, of the transported profile
    c = a y + f(x): constant source q, diffusivity D, walls zero flux, D f'' = a vy(x) - q,
    f'(+-L) = 0, so a = 2 L q / integral(vy dx) = 3 q / (2 V0) with the Poiseuille centre
    velocity V0.  The outlet has no diffusive flux where the exact c has D dc/dy = D a: a
    layer of its own, thin (D / |vy|) in the core, reaching up along the walls where vy
    vanishes (there the error does not fall: 1.5e-2 to 2.2e-2 of max |c| from n = 20 to 80)."""
    sc = fm.scene("channel", n=n)
    L, q, D = 0.5, 1.0, 1e-3
    V0 = float(poiseuille_vy(0.0, p0=sc.p0, g=sc.g, eta=sc.eta0, L=L, H=sc.H))
    a = 3 * q / (2 * V0)
    profile = "a*y + (a*V0*(x**2/2 - x**4/(12*Lw**2)) - q*x**2/2)/D"
    ds = fm.solve(fm.scene("channel", n=n, fields={"c": {
        "source": "q", "diffusivity": "D", "inlet": profile,
        "parameters": {"q": q, "D": D, "a": a, "V0": V0, "Lw": L}}}))
    c = ds["c"].values
    x = np.broadcast_to(ds["x"].values, c.shape)
    y = np.broadcast_to(ds["y"].values[:, None], c.shape)
    exact = a * y + (a * V0 * (x ** 2 / 2 - x ** 4 / (12 * L ** 2)) - q * x ** 2 / 2) / D
    inside = np.isfinite(c) & (y > 0.3 * sc.H)
    return float(np.max(np.abs(c - exact)[inside]) / np.max(np.abs(exact[inside])))


def test_a_transported_profile_converges():
    """Measured at n = 10, 20, 40, 80: 2.1e-2, 9.1e-3, 3.6e-3, 1.3e-3 of max |c| (orders
    1.23, 1.34, 1.50, rising towards 2).  Two errors mix: the outlet's upwind value and
    missing diffusive flux shift the whole field by O(h) (the balance of c sets the shift),
    and the flow's own O(h^2) error in vy enters f'' amplified by a / D.  Upwind itself is
    exact here (c is linear along the flow)."""
    errors = [transported_profile_error(n) for n in (20, 40)]
    assert observed_order([20, 40], errors) >= 1.2 and errors[1] < 4e-3


@pytest.fixture(scope="module")
def fines():
    return fm.solve(fm.scene("paper", n=20, fields={"c": FINES}))


def test_the_fines_leave_as_they_are_made(fines):
    """Steady, no flux through the walls, none in at the inlet (c = 0 there, and the only
    diffusive flux there is the inlet's): what the source makes leaves through the outlet.
    The balance of the discrete fluxes closes to the solver's tolerance."""
    ds = fines
    out = float(fm.outlet(ds)["mean_c"] * fm.outlet(ds)["outflow_rate"])
    c, p, J = (ds[k].values for k in ("c", "p", "J"))
    h = float(ds.attrs["h"])
    made = np.nansum(0.5 * np.maximum(p, 0) * (J - 1)) * h * h
    # the inlet's diffusive flux D (c_cell - 0) / (h/2): small, positive into the cells
    top = c[-1][np.isfinite(c[-1])]
    into = 0.01 * np.sum(top / (h / 2)) * h
    assert out == pytest.approx(made - into, rel=1e-6)
    assert 0 < into < 0.05 * made


def test_a_declared_field_reaches_the_vtk_file_and_the_map(fines, tmp_path):
    """c is a cell field of the VTK file (its medium cells' values exactly) and of the
    field map, whose colour bar names it by its long_name and units."""
    import meshio
    from fipymodel.output import plotting
    mesh = meshio.read(fm.to_vtk(fines, tmp_path / "fines.vtu"))
    (c,) = mesh.cell_data["c"]
    inside = fines["mask"].values == 1
    np.testing.assert_array_equal(np.sort(c), np.sort(fines["c"].values[inside]))
    ax = plotting.field_map(fines, "c")
    assert ax.figure.axes[-1].get_ylabel() == "fines concentration [1]"
    drawn = np.ma.asarray(ax.collections[0].get_array()).reshape(inside.shape)
    np.testing.assert_array_equal(drawn[inside], fines["c"].values[inside])


def test_the_j_balance_declared_as_a_field_is_the_built_in_one():
    """The same discrete equations, both solved to 1e-11: the fields agree to that
    (measured 3.3e-13 for J, 2.4e-12 for vx).  At 1e-8 they differ by up to 3.2e-9:
    the built-in J is bounded by [1, J0] and one coupled step that would have left it
    took the segregated update, which the declared (judged, never projected) field
    does not, so the two Newton paths end at different points within the tolerance."""
    built = fm.solve(fm.scene("paper", n=20, tolerance=1e-11))
    declared = fm.solve(fm.scene(
        "paper", n=20, grinding="none", viscosity="eta0 + (eta_star - eta0)*exp(-lam*(Jd - 1))",
        fields={"Jd": {"source": "-alpha*Max(p, 0)*(Jd - 1)", "inlet": "J0", "initial": "J0"}},
        tolerance=1e-11))
    for a, b in (("J", "Jd"), ("vx", "vx"), ("vy", "vy"), ("p", "p")):
        x, y = built[a].values, declared[b].values
        assert np.nanmax(np.abs(x - y)) <= 1e-10 * np.nanmax(np.abs(x)), a
    assert declared.attrs["iterations"] == built.attrs["iterations"]


@pytest.mark.parametrize("diffusivity", ["D", "D*(1 + c*c) + 0.01*J*Max(p, 0)"],
                         ids=["constant", "of-c-J-p"])
def test_newton_blocks_against_central_differences(diffusivity):
    """Every block of the c rows, with a constant diffusivity and one of c, J and p
    (its derivatives chained through the face interpolation)."""
    sc = fm.scene("paper", n=10, fields={"c": {**FINES, "source": "k*Max(p, 0)*(J - 1) - r*c*c",
                                               "diffusivity": diffusivity,
                                               "parameters": {"D": 0.01, "k": 0.5, "r": 2.0}}})
    model = fm.Model(sc)
    state, _ = fm.solve_steady(model)
    rng = np.random.default_rng(1)
    state["c"] = state["c"] + 0.1 * rng.random(model.disc.nc)
    balance = model.balance("c")
    rows = balance.linearize(state, StepContext()).rows([u.name for u in model.unknowns])
    for column in ("c", "J", "p"):
        direction = rng.standard_normal(model.disc.nc)
        eps = 1e-6 * max(1.0, float(np.max(np.abs(state[column]))))

        def minus_rhs(sign):
            moved = state.copy()
            moved[column] = state[column] + sign * eps * direction
            return -balance.linearize(moved, StepContext()).rows(["c"]).rhs["c"]
        difference = (minus_rhs(1) - minus_rhs(-1)) / (2 * eps)
        block = rows.blocks[("c", column)] @ direction
        assert np.linalg.norm(block - difference) <= 1e-6 * np.linalg.norm(difference), column
    flux = rows.blocks[("c", fm.FLUX)]
    # no flux crosses a wall; on the symmetry line the flux is 0 (to 1e-17) and upwinding
    # switches there (a kink, no derivative): perturb the other faces only
    still = model.disc.ops.wall | (np.abs(state.flux) < 1e-12)
    direction = np.where(still, 0.0, rng.standard_normal(flux.shape[1]))
    moved = [state.copy(), state.copy()]
    eps = 1e-7
    for sign, m in zip((1, -1), moved):
        m.flux = state.flux + sign * eps * direction
    r = [-balance.linearize(m, StepContext()).rows(["c"]).rhs["c"] for m in moved]
    difference = (r[0] - r[1]) / (2 * eps)
    assert np.linalg.norm(flux @ direction - difference) <= 1e-6 * np.linalg.norm(difference)


def test_the_transient_term_is_the_base_s():
    """dc/dt = q - r c alone (no transport, no diffusion): implicit Euler with a fixed dt gives
    c_n = (q/r) (1 - (1 + r dt)^-n) exactly; a term V/(2 dt) or a forgotten one breaks it."""
    dt, steps, q, r = 0.01, 20, 1.0, 3.0
    ds = fm.solve(fm.scene("channel", n=10, transient=True, adaptive_dt=False, dt=dt,
                           t_end=dt * steps, fields={"c": {"source": "q - r*c", "transport": False,
                                                            "parameters": {"q": q, "r": r}}}))
    c = ds["c"].isel(time=-1).values
    exact = q / r * (1 - (1 + r * dt) ** -steps)
    assert np.nanmax(np.abs(c - exact)) < 1e-10 * exact


def test_the_transient_settles_on_the_steady_answer():
    steady = fm.solve(fm.scene("channel", n=10, fields={"c": DECAY}))
    late = fm.solve(fm.scene("channel", n=10, fields={"c": DECAY}, transient=True, t_end=20.0))
    diff = np.nanmax(np.abs(late["c"].isel(time=-1).values - steady["c"].values))
    assert diff < 1e-6 * np.nanmax(steady["c"].values)      # e^(-r t) = e^-80 of the start


def test_a_scene_file_declares_and_re_runs_a_field(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "fines.toml").write_text(
        'base = "paper"\nn = 10\n[fields.c]\nlong_name = "fines concentration"\n'
        'source = "k * Max(p, 0) * (J - 1) - r * c"\ndiffusivity = "D"\n'
        "[fields.c.parameters]\nD = 0.01\nk = 0.5\nr = 0.0\n")
    assert main(["run", "fines.toml", "--quiet", "--out", "a.nc", "--set", "c.k=1.0",
                 "--save-scene", "a.toml"]) == 0
    assert "c           outlet mean" in capsys.readouterr().out
    assert main(["run", "a.toml", "--quiet", "--out", "b.nc"]) == 0
    a, b = fm.open_result("a.nc"), fm.open_result("b.nc")
    assert a["c"].attrs["long_name"] == "fines concentration"
    np.testing.assert_array_equal(a["c"].values, b["c"].values)
    assert fm.scene_from_attrs(b.attrs).fields[0].own == {"D": 0.01, "k": 1.0, "r": 0.0}
    assert main(["describe", "fines.toml"]) == 0
    text = capsys.readouterr().out
    assert "source: q = k * Max(p, 0) * (J - 1) - r * c (D = 0.01, k = 0.5, r = 0)" in text
    assert "DiffusionTerm: div(Gamma grad c), Gamma = D" in text


FINES_EQUATION = {"long_name": "fines concentration", "bounds": [0, 10],
                  "equation": "dt(c) + div(c*v) = div(D*grad(c)) + k*Max(p, 0)*(J - 1) - r*c",
                  "parameters": {"D": 0.01, "k": 0.5, "r": 0.0}}


def test_the_equation_form_is_the_table_form(fines, tmp_path, monkeypatch, capsys):
    """One equation text gives the table's balance (the same fields, bit for bit), its
    result re-runs from a scene file, and describe prints it."""
    ds = fm.solve(fm.scene("paper", n=20, fields={"c": FINES_EQUATION}))
    np.testing.assert_array_equal(ds["c"].values, fines["c"].values)
    assert ds.attrs["iterations"] == fines.attrs["iterations"]
    monkeypatch.chdir(tmp_path)
    (tmp_path / "again.toml").write_text(fm.scene_to_toml(fm.scene_from_attrs(ds.attrs)))
    text = (tmp_path / "again.toml").read_text()
    assert "equation = " in text and "source = " not in text
    assert main(["run", "again.toml", "--quiet", "--out", "again.nc"]) == 0
    np.testing.assert_array_equal(fm.open_result("again.nc")["c"].values, ds["c"].values)
    assert main(["describe", "again.toml"]) == 0
    assert "equation: dt(c) + div(c*v) = div(D*grad(c))" in capsys.readouterr().out


@pytest.mark.parametrize("equation, words", [
    ("div(c*v) = q", "has no dt\\(c\\) term"),
    ("2*dt(c) = q", "uses dt outside the forms"),
    ("dt(c) = -div(D*grad(c))", "is anti-diffusion"),
    ("dt(c) = div(D*grad(J))", "is not a term a declared balance has"),
    ("dt(c) + div(c*v) = grad(c)", "uses grad outside"),
    ("dt(c) + div(c*v) == q", "one '='"),
    ("dt(c) = c + b", "unknown symbol 'b'"),
])
def test_an_equation_it_cannot_express_is_refused_by_name(equation, words):
    with pytest.raises(fm.ParameterError, match=words):
        fm.solve(fm.scene("channel", n=10, fields={"c": {"equation": equation,
                                                           "parameters": {"q": 1.0, "D": 1.0}}}))


def test_a_diffusivity_that_turns_negative_stops_by_name():
    """Gamma = D (c - 0.5) is negative at the first guess c = 0: a named stop, the face,
    the field values and the law in the message."""
    with pytest.raises(fm.SolverDivergedError) as err:
        fm.solve(fm.scene("channel", n=10, fields={"c": {**DECAY, "diffusivity": "D*(c - 0.5)"}}))
    assert err.value.reason == "diverged-law"
    assert "diffusivity 'D*(c - 0.5)' is -0.1 < 0 at the face" in str(err.value)
    assert "c = 0" in str(err.value) and "must be >= 0" in str(err.value)


def test_an_equation_and_its_parts_are_not_given_together():
    with pytest.raises(fm.ParameterError, match="either equation or source"):
        fm.scene("channel", fields={"c": {"equation": "dt(c) = 1", "source": "1"}})


@pytest.mark.parametrize("fields, words", [
    ({"J": {"source": "0"}}, "clashes with a field"),
    ({"alpha": {"source": "0"}}, "clashes with a scene parameter"),
    ({"exp": {"source": "0"}}, "clashes with a field, function"),
    ({"c": {"sorce": "0"}}, "unknown key 'sorce'"),
    ({"c": {"source": "T"}}, "the field 'T' .* is not available"),
    ({"c": {"source": "0", "diffusivity": "-D", "parameters": {"D": 1.0}}}, "is negative"),
    ({"c": {"source": "0", "parameters": {"D": float("nan")}}}, "must be a finite number"),
    ({"c": {"source": "c + b"}}, "unknown symbol 'b'"),
])
def test_bad_declarations_are_refused_by_name(fields, words):
    with pytest.raises(fm.ParameterError, match=words):
        fm.Model(fm.scene("paper", n=10, fields=fields))


def test_a_parameter_of_an_undeclared_field_is_refused():
    with pytest.raises(fm.ParameterError, match="no declared field 'c'"):
        fm.scene("paper", **{"c.D": 1.0})
    with pytest.raises(fm.ParameterError, match="field 'c' has no parameter 'E'"):
        fm.scene("paper", fields={"c": FINES}, **{"c.E": 1.0})


def test_the_fines_example_file_runs(tmp_path, monkeypatch, capsys):
    """studies/specs/fines.toml, the example of docs/extending.md, at n = 10."""
    from pathlib import Path
    spec = Path(__file__).resolve().parent.parent / "studies" / "specs" / "fines.toml"
    monkeypatch.chdir(tmp_path)
    assert main(["run", str(spec), "--n", "10", "--quiet", "--out", "fines.nc"]) == 0
    ds = fm.open_result("fines.nc")
    assert ds.attrs["name"] == "paper-fines" and ds.attrs["converged"]
    # c is made where p > 0 and J > 1 and leaves with the flow: positive, below its bound
    assert 0 < float(ds.attrs["outlet_mean_c"]) <= float(ds.attrs["max_c"]) < 10
    assert float(ds.attrs["fraction_c_outside"]) == 0.0


def test_a_sweep_over_a_field_parameter():
    """c.D swept: the decay-diffusion layer thickens with D, so the peak c = max falls (the
    exact peaks (q/r)(1 - 1/cosh(m L)) are 0.2176 and 0.1899 for D = 0.1, 0.2)."""
    sc = fm.scene("channel", n=10, fields={"c": DECAY})
    ds = fm.sweep(sc, workers=1, **{"c.D": [0.1, 0.2]})
    peaks = ds["max_c"].values
    exact = [0.25 * (1 - 1 / np.cosh(np.sqrt(4.0 / D) * 0.5)) for D in (0.1, 0.2)]
    np.testing.assert_allclose(peaks, exact, rtol=0.05)       # n = 10: the cell nearest x = 0
    assert list(ds["c.D"].values) == [0.1, 0.2]


def test_a_misspelt_block_key_is_refused_by_name(monkeypatch):
    """A balance whose block names no unknown (("c", "j") for ("c", "J")) stops the solve
    instead of being dropped while the solve still 'converges'."""
    model = fm.Model(fm.scene("paper", n=10, fields={"c": FINES}))
    balance = model.balance("c")
    original = balance.linearize

    def misspelt(state, ctx):
        lin = original(state, ctx)

        def rows(columns):
            out = lin.rows(columns)
            out.blocks[("c", "j")] = out.blocks.pop(("c", "J"))
            return out
        return fm.Linearization(lin.residuals, rows)
    monkeypatch.setattr(balance, "linearize", misspelt)
    with pytest.raises(ValueError, match="balance 'c' returned the Jacobian block \\('c', 'j'\\)"):
        fm.solve_steady(model)


def decaying_field_error(n, scheme):
    """A field decaying along the channel's streamlines, v . grad c = -k c, c = 1 at the
    inlet: exact c = exp(-k (H - y)/|vy(x)|) with the Hagen-Poiseuille vy."""
    k = 0.5
    sc = fm.scene("channel", n=n, p0=1.0, viscosity="constant", eta0=1.0,
                  fields={"c": {"source": "-k*c", "inlet": "1", "initial": "1",
                                "scheme": scheme, "parameters": {"k": k}}})
    ds = fm.solve(sc)
    X, Y = np.meshgrid(ds.x.values, ds.y.values)
    exact = np.exp(-k * (sc.H - Y) / np.abs(-(sc.p0 + sc.g) * (sc.L ** 2 - X ** 2) / (2 * sc.eta0)))
    inside = np.isfinite(ds["c"].values)
    return np.abs(ds["c"].values - exact)[inside].sum() / exact[inside].sum()


def test_a_declared_field_with_tvd_is_second_order():
    """Measured relative L1 errors at n = 20, 40, 80: upwind 4.55e-2, 2.37e-2, 1.22e-2
    (first order; the same numbers as the Python subclass of tests/test_scalar_transport.py),
    tvd 5.82e-3, 1.55e-3, 4.14e-4 (orders 1.91, 1.91)."""
    tvd = [decaying_field_error(n, "tvd") for n in (20, 40)]
    assert observed_order([20, 40], tvd) >= 1.8 and tvd[-1] < 2e-3
    assert tvd[0] < 0.2 * decaying_field_error(20, "upwind")
