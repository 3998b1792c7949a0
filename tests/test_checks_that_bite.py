"""Checks that bite: fast guards that fail when a physics or numerics choice is wrong.

Each test holds one choice that, before it, only a stored regression file, a
pinned iteration count or a slow test caught (``studies/mutation_study.py``
plants the bugs; its mutant ids are named here).  Every number asserted is
computed independently of the code under test (a series solution, an
independent 1-D scheme, the classical Rhie-Chow formula written out), with a
tolerance from the method's order or measured with a stated margin.
"""

import numpy as np
import pytest

from conftest import random_direction, rhs_by_name
import fipymodel as fm
from fipymodel.geometry.mesh import build_grid
from fipymodel.geometry.polygon import Polygon

G, ETA, L = 0.907, 1.0, 0.5          # the channel scene: g, eta0 = 1, half-width


# -- (a) compression-only grinding where the medium is under tension ------------------

def inverted_funnel(x, y):
    """The paper funnel upside down: a hopper fed through a 0.4 wide slot on top,
    whose wide part gravity pulls away from the slot (p < 0 in most cells)."""
    return fm.Funnel().contains(x, 1.0 - y)


@pytest.fixture(scope="module")
def hopper():
    """Both laws on the inverted funnel, n = 20, Stokes, p0 = 0.5 (about 2 s each)."""
    return {law: fm.solve(fm.scene("paper", n=20, grinding=law, mask=inverted_funnel,
                                   inertia=False, p0=0.5))
            for law in ("compression-only", "literal")}


def test_compression_only_grinding_keeps_J_in_bounds_under_tension(hopper):
    """Mutant ``compression-only-tension`` (Max(p, 0) -> p).  Along a streamline
    J - 1 = (J0 - 1) exp(-alpha int p dt): under tension (p < 0) the literal law
    grows J above J0, the compression-only one only holds it.  Measured at
    n = 20: p < 0 in 97 % of the cells; compression-only J in [19.78, 19.93]
    (ground a little near the slot, where p > 0), literal max J = 84.5."""
    ds, literal = hopper["compression-only"], hopper["literal"]
    assert ds.attrs["converged"] == 1 and literal.attrs["converged"] == 1
    J0 = ds.attrs["J0"]
    for result in (ds, literal):
        p = result["p"].values[result["mask"].values == 1]
        assert result.attrs["fraction_p_negative"] == pytest.approx(np.mean(p < 0))
        assert np.mean(p < 0) > 0.9                     # the scene is under tension
    J = ds["J"].values[ds["mask"].values == 1]
    assert J.min() >= 1 - 1e-9 and J.max() <= J0 + 1e-9
    assert J.min() < J0 - 0.1                           # grinding did happen (p > 0 near the slot)
    # the literal law leaves [1, J0] by far (84.5 measured: 2 x J0 leaves a margin of 2)
    Jl = literal["J"].values[literal["mask"].values == 1]
    assert Jl.max() > 2 * J0 and literal.attrs["max_J"] == pytest.approx(Jl.max())
    assert np.mean(Jl > J0 + 1e-9) > 0.5


# -- (b) the polygon rule with cell centres exactly on a vertex's height ----------------

#: a funnel whose corners lie at y = 0.25, exactly a row of centres at n = 10
#: (0.25 = 2.5 h is exact in binary; the paper's H2 = 0.30000000000000004 is not)
CORNER = Polygon([(-0.5, 1.0), (0.5, 1.0), (0.5, 0.25), (0.2, 0.0), (-0.2, 0.0), (-0.5, 0.25)])


def test_a_point_on_a_vertex_row_is_inside_once():
    """Mutant ``polygon-half-open-wrong-end``: the crossing rule must be half-open
    in y, so a ray through a vertex where the outline passes monotonically (the
    corner between the vertical and the slanted wall) counts one crossing, not
    two.  At y = 0.25 the medium spans |x| < 0.5 (both walls meet there)."""
    x = np.array([0.0, 0.3, -0.3, 0.45, -0.45, 0.55, 0.5])
    inside = CORNER.contains(x, np.full(x.shape, 0.25))
    assert inside.tolist() == [True, True, True, True, True, False, False]
    # just above and below the corner row: the same decision (|x| < 0.5 above,
    # |x| < 0.2 + 0.3 y / 0.25 below)
    assert CORNER.contains([0.45, 0.45], [0.25 + 1e-6, 0.25 - 1e-3]).tolist() == [True, True]
    assert CORNER.contains([0.49], [0.25 - 0.01]).tolist() == [False]


def test_the_grid_with_centres_on_the_vertex_row_has_the_funnel_mask():
    """The same polygon on a grid: n = 10 puts the row of centres y = 0.25 on the
    corners; the mask must be the funnel's (H1 = 0.75), row by row, and that row
    holds all 10 cells."""
    grid = build_grid(CORNER, 10)
    y = np.asarray(grid.mesh.cellCenters)[1]
    assert np.any(y == 0.25)                            # the corner row exists exactly
    funnel = build_grid(fm.Funnel(H1=0.75), 10)
    assert np.array_equal(grid.mask, funnel.mask)
    mask = np.asarray(grid.mask).reshape(10, 10)        # (y, x), bottom row first
    assert mask[2].sum() == 10 and mask[1].sum() == 8


# -- (c) the transient term: start-up of plane Poiseuille flow from rest ---------------

def series_vy(x, t, terms=2001):
    """Start-up of plane Poiseuille flow (dv/dt = eta v'' - g, v(+-L) = 0, v(0) = 0):
    v = -g (L^2 - x^2)/(2 eta) + g/(2 eta) sum_k c_k cos(k pi x/(2L)) exp(-eta (k pi/(2L))^2 t),
    k odd, c_k = 32 L^2 (-1)^((k-1)/2) / (k pi)^3 (the cosine series of L^2 - x^2)."""
    v = -G * (L ** 2 - x ** 2) / (2 * ETA)
    for k in range(1, terms, 2):
        c = 32 * L ** 2 * (-1) ** ((k - 1) // 2) / (k * np.pi) ** 3
        v = v + G / (2 * ETA) * c * np.cos(k * np.pi * x / (2 * L)) \
            * np.exp(-ETA * (k * np.pi / (2 * L)) ** 2 * t)
    return v


def implicit_euler_1d(n, dt, steps):
    """The 1-D finite-volume scheme written out on its own: cells of h = 2L/n,
    (v_W - 2 v_P + v_E)/h^2 inside, the wall at h/2: (v_E - 3 v_P)/h^2; implicit Euler."""
    h = 2 * L / n
    A = (np.diag(-2.0 * np.ones(n)) + np.diag(np.ones(n - 1), 1) + np.diag(np.ones(n - 1), -1))
    A[0, 0] = A[-1, -1] = -3.0
    M = np.eye(n) - dt * ETA * A / h ** 2
    v = np.zeros(n)
    for _ in range(steps):
        v = np.linalg.solve(M, v - dt * G)
    return v


def startup(dt, t_end=0.05):
    ds = fm.solve(fm.scene("channel", n=10, transient=True, dt=dt, t_end=t_end,
                           adaptive_dt=False, snapshots=(t_end,)))
    return ds["vy"].isel(time=-1).values, ds["x"].values


def test_the_transient_term_is_implicit_euler_and_first_order_in_dt():
    """Mutant ``transient-half`` (V/(2 dt)): that run follows the flow at twice the
    time.  The channel's start-up from rest is 1-D (every row alike), equals the
    1-D implicit Euler scheme above to round-off (measured 7e-17), and its centre
    velocity at t = 0.05 approaches the series solution at first order in dt:
    errors 1.50e-3 (dt = 0.01) and 7.79e-4 (0.005), order 0.95 (the spatial error
    at n = 10 is 8e-6).  The halved term takes steps of 2 dt: at dt = 0.01 its
    centre velocity is -0.0655 (the scheme's value at t = 0.1) against -0.0402
    (measured by the mutation study: 0.0253 off the 1-D scheme)."""
    t_end, errors = 0.05, []
    for dt in (0.01, 0.005):
        vy, x = startup(dt, t_end)
        assert np.abs(vy - vy[:1]).max() < 1e-12               # every row alike
        mine = implicit_euler_1d(10, dt, round(t_end / dt))
        assert np.abs(vy - mine[None, :]).max() < 1e-12 * np.abs(mine).max()
        centre = 0.5 * (vy[0, 4] + vy[0, 5])                   # x = +-0.05
        exact = series_vy(x[5], t_end)
        errors.append(abs(centre - exact))
        assert errors[-1] < 0.05 * abs(exact)                  # 3.6 % at dt = 0.01
    order = np.log(errors[0] / errors[1]) / np.log(2.0)
    assert 0.85 < order < 1.15


# -- (d) the Rhie-Chow face flux -------------------------------------------------------------

def test_the_rhie_chow_flux_is_the_classical_fourth_difference():
    """Mutants ``rc-double``, ``rc-D-squared``: with the medium at rest and a cubic
    pressure p = y^3, the face flux is the Rhie-Chow pressure term alone,
    F_f = A_f D_f (n . avg(grad p)_f - dp/dn_f), D = V / a_P.  Written out here on
    the uniform channel grid (eta = 1, Stokes): a_P = eta sum_f A_f/d_f with A/d = 1
    across interior faces and 2 across walls (the wall at h/2), 0 across open
    faces (zero gradient), grad p the central difference of interior cells.  For a
    cubic this is 1.5 h^2 times A_f D_f, i.e. 0.375 h^5 = 3.75e-6 at h = 0.1 between
    cells away from the walls; the doubled coefficient gives 7.5e-6."""
    model = fm.Model(fm.scene("channel", n=10))
    disc, ops = model.disc, model.disc.ops
    h = disc.grid.h
    xc, yc = (np.asarray(c) for c in disc.mesh.cellCenters)
    state = disc.zero_state()
    state["p"] = yc ** 3
    eta_face = model.flow.eta_face(state)
    mom = disc.momentum(state, model.flow.diffusion_face(eta_face))
    F = disc.face_flux(state, disc.face_D(mom.a_p))
    # my a_P: 1 per interior neighbour, 2 per wall face (left/right), 0 for open faces
    a_p = 2.0 + np.where(np.abs(np.abs(xc) - (L - h / 2)) < 1e-9, 3.0, 2.0)
    D = h * h / (ETA * a_p)
    grad = (((yc + h) ** 3 - (yc - h) ** 3) / (2 * h))       # central difference of y^3
    i0, i1 = ops.id0, ops.id1
    ny = ops.normals[1]
    checked = 0
    for f in np.flatnonzero(ops.interior & (np.abs(ny) > 0.5)):
        a, b = i0[f], i1[f]
        if min(yc[a], yc[b]) < 1.5 * h or max(yc[a], yc[b]) > 1 - 1.5 * h:
            continue                                          # a cell on the open rows
        # the normal points from a to b: dp/dn = (p_b - p_a) / h
        expected = h * 0.5 * (D[a] + D[b]) * (ny[f] * 0.5 * (grad[a] + grad[b])
                                               - (yc[b] ** 3 - yc[a] ** 3) / h)
        assert F[f] == pytest.approx(expected, rel=1e-9, abs=1e-15), f
        checked += 1
    assert checked == 10 * 7                              # face rows 1|2 ... 7|8
    # the number itself, away from the walls: 0.375 h^5 in magnitude
    fx, fy = np.asarray(disc.mesh.faceCenters)
    inner = ops.interior & (np.abs(ny) > 0.5) & (np.abs(fx) < 0.3) & (fy > 0.15) & (fy < 0.85)
    assert np.abs(F[inner]) == pytest.approx(np.full(inner.sum(), 0.375 * h ** 5), rel=1e-9)


# -- (e) the Newton Jacobian against differences of the residual --------------------------

def _residual_vectors(model, system, state):
    """The raw residual vectors, by row name, of ``state`` as the Newton iteration
    evaluates a trial state: fluxes of this iterate's D (``flux_of``), then assembled."""
    from fipymodel.balances.base import StepContext
    from fipymodel.solvers.newton_system import assemble
    trial = state.copy()
    trial.flux = system.flow.flux_of(trial)
    rhs = rhs_by_name(assemble(model, trial, StepContext()))
    return {name: -value for name, value in rhs.items()}


@pytest.mark.parametrize("name, changes, columns, limits", [
    ("paper", {}, ["vx", "vy", "p", "J"], None),
    ("paper-thermal", {"beta": 1.0}, ["vx", "vy", "p", "J", "T"], None),
    ("paper-micropolar", {}, ["vx", "vy", "p", "J", "omega"], None),
    ("cone-crusher", {}, ["vx", "vy", "p", "J"], None),
    ("paper-thermal", {"beta": 1.0, "geometry": "axisymmetric"}, ["vx", "vy", "p", "J", "T"], None),
    ("paper-micropolar", {"geometry": "axisymmetric", "energy": True},
     ["vx", "vy", "p", "J", "omega", "T"], None),
    ("paper", {"compressible": True, "K": 2.0, "delta": 0.5, "zeta": 0.01},
     ["vx", "vy", "p", "J"], {"vx": 2.5e-2, "vy": 5e-3}),
    ("cone-crusher", {"compressible": True, "K": 2.0, "delta": 0.5}, ["vx", "vy", "p", "J"], None)])
def test_the_newton_jacobian_is_the_derivative_of_the_residuals(name, changes, columns, limits):
    """Mutants ``continuity-jacobian-half``, ``J-flux-jacobian-half``,
    ``J-dchi-dp-sign``, ``viscous-jacobian-half``, ``convection-jacobian-missing``,
    ``transpose-never-assembled`` (a residual without the term its Jacobian has):
    before this only a pinned iteration count saw a wrong block.  J d against the
    central difference (R(x + e d) - R(x - e d)) / 2e along a random direction d of
    every unknown (vx, vy, p, J), on the paper funnel at n = 10, row block by row
    block, relative to that block's difference.  Not exact by design: D = V / a_P
    is frozen in the Jacobian (a_P depends on the fluxes and on eta(J)), and the
    upwind and Max(p, 0) switches are kinks; measured 8.3e-3 (x-momentum), 7e-8
    (y-momentum), 3.0e-3 (continuity), 2.2e-3 (J), stable from e = 1e-4 to 1e-8.
    Bound 3e-2 (a margin of 3.6 over the largest).  Measured with the mutants
    (studies/mutation_study.py, this test alone): continuity block halved 0.50
    (continuity rows), J flux block halved 0.47 (J rows), transpose term missing
    from the residual 0.44 (y-momentum), convection blocks missing 0.24,
    d(momentum)/dJ halved 0.087, d R_J/dp sign 0.065, upwind taken downwind 0.055.
    With thermal thinning (paper-thermal, beta = 1) the T rows measure 6.2e-3 and
    ``energy-eta-jacobian-sign`` (d/dT through eta(T) with the wrong sign) 0.20, a
    mutant that otherwise only slows Newton down (the study timed it out); with the
    spin (paper-micropolar) the omega rows measure 4.8e-4, the others as above.  On the
    axisymmetric section (the hoop term c eta V v_r / r^2 and its d/dJ, the hoop strain
    in Phi) the rows measure vx 3.4e-11, vy 1.3e-11, p 2.8e-3, J 1.1e-3 (T 5.5e-3 with
    thermal thinning); the hoop term's d/dJ left out makes the vx rows 3.7e-2.  The
    micropolar cone with energy (the azimuthal omega's gamma omega / r^2, the hoop parts
    of Phi): vx 3.8e-11, p 2.7e-3, J 7.2e-4, omega 9.0e-7, T 1.7e-3.  A compressible
    medium (K = 2, delta = 0.5, zeta = 0.01; mass fluxes rho_f F, rho g, the bulk term,
    rho chi): paper vx 1.4e-2, vy 5.4e-4, p 8.3e-3, J 5.5e-3 (the cone 1.2e-3 ... 7.5e-3);
    without d rho_f/d(p, J) in the mass fluxes p 0.17, without the weight's d rho/dp vy
    1.75e-2 (hence its bound 5e-3), without the bulk term's d rho_f vx 3.7e-2."""
    from fipymodel.balances.base import StepContext
    from fipymodel.solvers.newton_system import assemble
    model = fm.Model(fm.scene(name, n=10, **changes))
    state, report = fm.solve_steady(model)
    assert report.converged
    system = assemble(model, state.copy(), StepContext())
    cols, sizes, d, shifted = random_direction(state, system, np.random.default_rng(0))
    assert cols == columns
    e = 1e-6
    plus = _residual_vectors(model, system, shifted(+1))
    minus = _residual_vectors(model, system, shifted(-1))
    Jd = system.matrix() @ np.concatenate([d[c] for c in cols])
    start, errors = 0, {}
    for c in cols:
        diff = (plus[c] - minus[c]) / (2 * e)
        errors[c] = np.linalg.norm(Jd[start:start + sizes[c]] - diff) / np.linalg.norm(diff)
        start += sizes[c]
    assert max(errors.values()) < 3e-2, errors
    for row, limit in (limits or {}).items():
        assert errors[row] < limit, (row, errors)



# -- (f) the thermal fold is declared only where the branch turns ------------------------

def _continuation(monkeypatch, max_T, fails):
    """``heating_continuation`` to Ec = 1 with the Newton solve replaced by a stand-in
    whose steady "state" at Ec is max T = ``max_T(Ec)`` and which fails where
    ``fails(Ec)``: the stop rule alone, in milliseconds."""
    from types import SimpleNamespace
    from fipymodel.balances.base import State
    from fipymodel.solvers import thermal_fold
    from fipymodel.solvers.convergence import SolverDivergedError, Tolerances
    energy = SimpleNamespace(Ec=1.0)
    scene = SimpleNamespace(L0=0.2, L=0.5, H1=0.7, H=1.0, viscosity="exponential")
    model = SimpleNamespace(balance=lambda name: energy, scene=scene)

    def stand_in(model, state=None, **kw):
        Ec = energy.Ec
        if fails(Ec):
            raise SolverDivergedError("diverged-nan", 3, {"energy": 1.0}, "stand-in")
        return (State({"T": np.array([max_T(Ec)])}, np.zeros(1)),
                SimpleNamespace(iterations=3, residuals={"energy": 1e-9}))
    monkeypatch.setattr(thermal_fold, "solve_newton", stand_in)
    return thermal_fold.heating_continuation(model, Tolerances())


def test_a_narrow_bracket_without_a_turn_is_not_a_fold(monkeypatch):
    """Mutant ``fold-at-first-narrow-bracket``: before this only slow tests ran the
    rule.  A solve that fails in a thin window of Ec (0.5, 0.5001] on a branch
    whose max T rises linearly (no turn: dT/dEc constant) narrows the bracket
    below BRACKET = 1e-3 at Ec = 0.5; the rule must step past it (4 x the bracket)
    and reach Ec = 1, where max T = 1."""
    state, report = _continuation(monkeypatch, lambda Ec: Ec, lambda Ec: 0.5 < Ec <= 0.5001)
    assert float(state["T"][0]) == pytest.approx(1.0)
    assert report.heating_continuation["steps"] > 5


def test_a_branch_that_turns_ends_at_a_fold_inside_its_bracket(monkeypatch):
    """The other side: max T = -log(1 - Ec/0.6) steepens without bound at 0.6, where
    no solve exists above; the rule names no-steady-state with a bracket of
    relative width <= 1e-3 holding 0.6."""
    from fipymodel.solvers.thermal_fold import NoSteadyStateError
    with pytest.raises(NoSteadyStateError) as stop:
        _continuation(monkeypatch, lambda Ec: -np.log(1 - Ec / 0.6), lambda Ec: Ec >= 0.6)
    low, high = stop.value.fold_bracket
    assert low < 0.6 <= high and high - low <= 1e-3 * low
