"""The spin balance (docs/model.md section 9) against Eringen's exact channel solution.

Measured (relative L2 errors, channel-micropolar, kappa = eta0 = 1):

    N L = 0.5:  vy 1.3e-2, 3.3e-3, 8.3e-4, 2.1e-4;  omega 6.1e-2, 1.5e-2, 3.9e-3, 9.7e-4
    N L = 3:    vy 4.3e-3, 9.9e-4, 2.4e-4, 6.0e-5;  omega 5.2e-2, 1.5e-2, 3.9e-3, 9.7e-4

at n = 10, 20, 40, 80: second order, as the half-cell wall distance of the
Dirichlet conditions makes it; N L = 20 (a spin layer 1/N = 0.025 thin): vy
1.2e-3, 3.2e-4 and omega 6.3e-3, 1.7e-3 at n = 80, 160 (order 1.89, 1.86).
"""

import numpy as np
import pytest

import fipymodel as fm
from conftest import observed_order
from fipymodel.balances.base import FLUX
from fipymodel.verification.exact import micropolar_channel

ETA, L = 1.0, 0.5


def channel_errors(n, NL, kappa=1.0):
    """Relative L2 errors of vy and omega for N L = ``NL`` (gamma chosen for it)."""
    N = NL / L
    gamma = kappa * (2 * ETA + kappa) / (N ** 2 * (ETA + kappa))
    sc = fm.scene("channel-micropolar", n=n, kappa=kappa, gamma=gamma)
    ds = fm.solve(sc)
    assert ds.attrs["converged"] == 1
    x, _ = np.meshgrid(ds.x, ds.y)
    vy, omega = micropolar_channel(x, S=sc.g + sc.p0 / sc.H, eta=ETA, kappa=kappa,
                                   gamma=gamma, L=L)
    rel = lambda a, b: float(np.sqrt(np.nansum((a - b) ** 2) / np.nansum(b ** 2)))
    return rel(ds["vy"].values, vy), rel(ds["omega"].values, omega), ds


@pytest.mark.parametrize("NL", [0.5, 3.0])
def test_channel_exact_solution_at_n40(NL):
    e_vy, e_omega, ds = channel_errors(40, NL)
    assert e_vy < 5e-3 and e_omega < 1e-2
    # omega is odd in x, vy even (the exact solution is; so is the discrete one)
    omega = ds["omega"].values
    assert np.nanmax(np.abs(omega + omega[:, ::-1])) <= 1e-10 * np.nanmax(np.abs(omega))


def test_channel_observed_order():
    ns = (10, 20, 40, 80)
    errors = [channel_errors(n, 3.0)[:2] for n in ns]
    assert observed_order(ns, [e[0] for e in errors]) >= 1.8
    assert observed_order(ns, [e[1] for e in errors]) >= 1.8


@pytest.mark.slow
def test_thin_spin_layer_at_n160():
    """N L = 20: the spin layer 1/N = 0.025 is half a cell at n = 20."""
    e80, o80, _ = channel_errors(80, 20.0)
    e160, o160, _ = channel_errors(160, 20.0)
    assert e160 < 5e-3 and o160 < 1e-2
    assert np.log2(e80 / e160) >= 1.8 and np.log2(o80 / o160) >= 1.8


def test_small_kappa_recovers_hagen_poiseuille():
    sc = fm.scene("channel-micropolar", n=20, kappa=1e-8, gamma=1.0)
    ds = fm.solve(sc)
    newtonian = fm.solve(fm.scene("channel", n=20))
    scale = np.nanmax(np.abs(newtonian["vy"].values))
    assert np.nanmax(np.abs(ds["vy"].values - newtonian["vy"].values)) <= 1e-7 * scale


def test_kappa_zero_leaves_the_spin_balance_out():
    model = fm.Model(fm.scene("channel", n=10))
    assert model.balance("spin") is None
    assert any("spin balance: kappa = 0" in line for line in model.describe()["left out"])
    spin = fm.Model(fm.scene("channel-micropolar", n=10)).describe()
    assert "spin" in spin["equations"] and "walls: omega = 0" in spin["boundary conditions"]


def test_omega_is_in_the_dataset():
    ds = fm.solve(fm.scene("channel-micropolar", n=10))
    assert ds["omega"].attrs["long_name"] == "microrotation rate"
    assert ds.attrs["balances"] == "flow, spin"


@pytest.mark.parametrize("changes, words", [
    (dict(kappa=-1.0), "kappa=-1.0 is out of range"),
    (dict(kappa=1.0, gamma=0.0), "gamma=0.0 must be > 0 when kappa=1.0 > 0"),
    (dict(s=-1.0), "s=-1.0 is out of range"),
    (dict(kappa=1.0, gamma=0.1, spin_walls="slip"), "spin_walls='slip'"),
    (dict(kappa=1.0, gamma=0.1, spin_inlet="spinning"), "spin_inlet='spinning'"),
])
def test_bad_spin_input_names_the_parameter(changes, words):
    with pytest.raises(fm.ParameterError, match=words):
        fm.scene("channel", n=10, **changes)


def test_paper_micropolar_flows_less_and_spins_antisymmetrically():
    """kappa = eta0 makes the medium look more viscous (docs/model.md section 9): measured at
    n = 20, outflow 0.2412 against the paper scene's 0.2606 (7.4 % less); omega is odd
    in x to rounding (1.6e-15 of its maximum, 3.18)."""
    ds = fm.solve(fm.scene("paper-micropolar", n=20))
    paper = fm.solve(fm.scene("paper", n=20))
    assert ds.attrs["converged"] == 1
    assert ds.attrs["outflow_rate"] < 0.95 * paper.attrs["outflow_rate"]
    omega = ds["omega"].values
    assert np.nanmax(np.abs(omega + omega[:, ::-1])) <= 1e-10 * np.nanmax(np.abs(omega))


def test_omega_map_is_diverging_and_centred_on_zero():
    from fipymodel import plotting
    ds = fm.solve(fm.scene("channel-micropolar", n=10))
    ax = plotting.field_map(ds, "omega")
    mesh = ax.collections[0]
    low, high = mesh.norm.vmin, mesh.norm.vmax
    assert low == -high == -float(np.nanmax(np.abs(ds["omega"].values)))
    assert mesh.get_cmap().name == "RdBu_r"
    assert plotting.field_map(ds, "vy").collections[0].get_cmap().name == "viridis"


# -- half-vorticity walls --------------------------------------------------------------

def half_vorticity_errors(n):
    """With omega = curl(v)/2 on the walls the exact channel solution is plane
    Poiseuille flow with viscosity eta + kappa/2 and omega = curl(v)/2 everywhere
    (then gamma omega'' = 0 = kappa (curl v - 2 omega) and (eta + kappa) vy'' -
    kappa omega' = (eta + kappa/2) vy'' = S)."""
    sc = fm.scene("channel-micropolar", n=n, spin_walls="half-vorticity")
    ds = fm.solve(sc)
    assert ds.attrs["converged"] == 1
    x, _ = np.meshgrid(ds.x, ds.y)
    S, eta = sc.g + sc.p0 / sc.H, ETA + sc.kappa / 2
    vy = np.where(ds["mask"].values == 1, -S * (L ** 2 - x ** 2) / (2 * eta), np.nan)
    rel = lambda a, b: float(np.sqrt(np.nansum((a - b) ** 2) / np.nansum(b ** 2)))
    return rel(ds["vy"].values, vy), rel(ds["omega"].values, S * x / (2 * eta)), ds


def test_half_vorticity_walls_give_poiseuille_with_eta_plus_half_kappa():
    """Measured vy errors 1.37e-2, 3.42e-3, 8.56e-4 at n = 10, 20, 40 (order 2.0);
    omega is exact to rounding (3e-14): the wall value is the normal derivative
    taken as the viscous wall flux takes it, so the discrete wall shear is exact."""
    ns = (10, 20, 40)
    out = [half_vorticity_errors(n) for n in ns]
    assert observed_order(ns, [e[0] for e in out]) >= 1.8 and out[-1][0] < 2e-3
    assert max(e[1] for e in out) < 1e-12
    ds = out[-1][2]
    omega, half = ds["omega"].values, ds["half_vorticity"].values
    # the cell curl of the discrete velocity is omega inside (central differences of
    # a quadratic); in the wall cells the Gauss gradient uses the wall value: O(h)
    inner = np.abs(ds.x.values) < L - ds.attrs["h"]
    assert np.nanmax(np.abs(omega[:, inner] - half[:, inner])) < 1e-10 * np.nanmax(np.abs(omega))
    assert "walls: omega = curl(v)/2 (half the vorticity)" in fm.Model(
        fm.scene("channel-micropolar", n=10, spin_walls="half-vorticity")).describe()[
        "boundary conditions"]


# -- the same discrete answer by every path -------------------------------------------

def max_difference(a, b, fields=("vx", "vy", "p", "omega")):
    """Largest difference of the fields relative to the largest |value| of any of them."""
    scale = max(np.nanmax(np.abs(a[f].values)) for f in fields)
    return max(float(np.nanmax(np.abs(a[f].values - b[f].values))) for f in fields) / scale


def test_simplec_reaches_the_coupled_answer_on_the_channel():
    """Both to residuals 1e-12: measured 3.6e-10 apart (SIMPLEC: 444 sweeps)."""
    tight = dict(n=20, tolerance=1e-12, max_iterations=20000)
    coupled = fm.solve(fm.scene("channel-micropolar", **tight))
    simplec = fm.solve(fm.scene("channel-micropolar", solver="simplec", **tight))
    assert simplec.attrs["converged"] == 1
    assert max_difference(coupled, simplec) < 1e-8


@pytest.mark.slow
def test_coupled_simplec_and_transient_agree_on_paper_micropolar():
    """paper-micropolar at n = 20, each driven to residuals 1e-12 (measured: SIMPLEC
    1.0e-11 from coupled in 20 s; the transient from the filled crusher to t = 3000,
    77 steps, 50 s: 1.2e-11 with J)."""
    tight = dict(n=20, tolerance=1e-12, max_iterations=20000)
    coupled = fm.solve(fm.scene("paper-micropolar", **tight))
    simplec = fm.solve(fm.scene("paper-micropolar", solver="simplec", **tight))
    transient = fm.solve(fm.scene("paper-micropolar", transient=True, initial="filled",
                                  t_end=3000.0, dt=0.01, dt_max=1000.0, **tight)).isel(time=-1)
    fields = ("vx", "vy", "p", "omega", "J")
    assert max_difference(coupled, simplec, fields) < 1e-8
    assert max_difference(coupled, transient, fields) < 1e-8


# -- the Newton blocks ------------------------------------------------------------------

def finite_difference_check(linearization_at, state, row, unknown, blocks, eps=1e-6,
                            walls=None, columns=None):
    """Relative mismatch of ``block @ d`` and the central difference of the row's
    residual along a random direction ``d`` of ``unknown`` (``FLUX``: the face
    fluxes off the ``walls``, where no flux ever passes)."""
    rng = np.random.default_rng(7)
    base = state.flux if unknown == FLUX else state[unknown]
    d = rng.standard_normal(base.size) * (np.abs(base).max() or 1.0)
    if unknown == FLUX:
        d[walls] = 0.0
    residual = []
    for sign in (1, -1):
        trial = state.copy()
        if unknown == FLUX:
            trial.flux = base + sign * eps * d
        else:
            trial[unknown] = base + sign * eps * d
        residual.append(-linearization_at(trial).rows(columns or COLUMNS).rhs[row])
    fd = (residual[0] - residual[1]) / (2 * eps)
    exact = blocks[(row, unknown)] @ d
    return float(np.abs(fd - exact).max() / max(np.abs(exact).max(), 1e-300))


COLUMNS = ("vx", "vy", "p", "omega", "J")


def smooth_state(model):
    """A state with every field smooth and nonzero (J too, which the spin inertia weighs)."""
    from fipymodel.balances.base import State
    x, y = (np.asarray(c) for c in model.grid.mesh.cellCenters)
    # no face flux near zero (the upwind side would flip under the differences)
    fields = {"vx": 0.1 * (1.5 + np.sin(3 * x)) * (0.2 + y), "vy": -(0.25 - x ** 2) * (1 + y),
              "p": 1 - y, "omega": np.sin(2 * np.pi * x) * (1 + y), "J": 2 + x + y ** 2}
    return State(fields, model.disc.velocity_flux(fields["vx"], fields["vy"]))


@pytest.mark.parametrize("walls", ["zero", "half-vorticity"])
def test_spin_jacobian_blocks_match_finite_differences(walls):
    """Every block of the omega rows (transient, s > 0: the inertia s J weighs
    the flux and J blocks) and the momentum rows' omega and velocity blocks
    agree with central differences of the residuals (the rows are affine in each
    unknown, so only rounding is left: measured below 1e-8)."""
    from fipymodel.balances.base import StepContext
    model = fm.Model(fm.scene("channel-micropolar", n=10, s=1.0, spin_walls=walls))
    state = smooth_state(model)
    old = state.copy()
    old["omega"] = 0.5 * old["omega"]
    ctx = StepContext(0.1, old)
    spin, flow = model.balance("spin"), model.flow
    spin_blocks = spin.linearize(state, ctx).rows(COLUMNS).blocks
    for unknown in ("vx", "vy", "omega", "J"):
        assert finite_difference_check(lambda s: spin.linearize(s, ctx), state, "omega",
                                       unknown, spin_blocks) < 1e-8, unknown
    assert finite_difference_check(lambda s: spin.linearize(s, ctx), state, "omega", FLUX,
                                   spin_blocks, walls=model.disc.ops.wall) < 1e-8
    # Stokes momentum rows: linear in (vx, vy, omega); the fluxes do not enter them
    flow_blocks = flow.linearize(state.copy(), ctx).rows(COLUMNS).blocks
    for row in ("vx", "vy"):
        for unknown in ("vx", "vy", "omega"):
            if flow_blocks.get((row, unknown)) is not None:
                assert finite_difference_check(lambda s: flow.linearize(s, ctx), state, row,
                                               unknown, flow_blocks) < 1e-8, (row, unknown)


def test_describe_names_the_spin_inertia_terms_or_why_they_are_left_out():
    steady = fm.Model(fm.scene("channel-micropolar", n=10)).describe()
    assert "spin inertia s J (d omega/dt + v . grad omega): s = 0" in steady["left out"]
    moving = fm.Model(fm.scene("channel-micropolar", n=10, s=0.5, transient=True,
                               t_end=0.1)).describe()
    assert moving["equations"]["spin"][:2] == [
        "TransientTerm: s J d omega/dt, s = 0.5",
        "UpwindConvectionTerm: s J v . grad omega (Rhie-Chow fluxes)"]


def test_a_closed_cavity_holds_the_spin_balance():
    """omega needs no inflow: the lid-driven cavity spins (clockwise under a lid
    moving +x, so omega < 0 in the bulk), and the lid's velocity enters curl v."""
    ds = fm.solve(fm.scene("cavity", n=16, kappa=0.01, gamma=1e-3))
    assert ds.attrs["converged"] == 1 and ds.attrs["balances"] == "flow, spin"
    omega, half = ds["omega"].values, ds["half_vorticity"].values
    assert np.nanmean(omega) < 0 and np.nanmean(half) < 0
    assert np.nanmin(half[-1]) < 2 * np.nanmin(half[:-1])       # the lid's shear layer
    bcs = fm.Model(fm.scene("cavity", n=16, kappa=0.01, gamma=1e-3)).describe()
    assert "walls: omega = 0 (a closed domain: every boundary face is a wall)" in bcs[
        "boundary conditions"]


# -- spin layers thinner than a cell ------------------------------------------------------

#: vortex viscosity of the thin-layer channels (kappa / (eta + kappa) = 0.565)
KAPPA_THIN = 1.3


def layer_errors(n, gamma, kappa=KAPPA_THIN):
    """Relative L2 and max-norm errors of vy and omega in the channel against
    Eringen's solution, and how many cells from the wall omega's largest error sits."""
    sc = fm.scene("channel-micropolar", n=n, kappa=kappa, gamma=gamma)
    ds = fm.solve(sc)
    assert ds.attrs["converged"] == 1
    x, _ = np.meshgrid(ds.x, ds.y)
    exact = micropolar_channel(x, S=sc.g + sc.p0 / sc.H, eta=ETA, kappa=kappa, gamma=gamma, L=L)
    out = {}
    for name, e in zip(("vy", "omega"), exact):
        d = ds[name].values - e
        out[name] = float(np.sqrt(np.nansum(d ** 2) / np.nansum(e ** 2)))
        out[name + "_max"] = float(np.nanmax(np.abs(d)) / np.nanmax(np.abs(e)))
    worst = np.unravel_index(np.nanargmax(np.abs(ds["omega"].values - exact[1])), x.shape)
    out["worst_omega_cells_from_wall"] = float((L - abs(x[worst])) * n)
    return out


def unresolved_limits(h, kappa=KAPPA_THIN, eta=ETA, gamma=0.0):
    """What the scheme delivers when the spin layer 1/N is far below the cell
    (N h >> 1): the wall cell cannot hold the layer, so its omega takes half of
    the Gauss curl of the discrete velocity, whose wall part is the momentum's
    wall flux (eta + kappa) v_P / (h/2) = S L (the total wall stress).  With
    a = kappa / (eta + kappa), the wall cell's omega is short by

        eps = 2 a / (8 - a)                 (of omega_max = S L / (2 eta + kappa))

    (0.152 for kappa = 1.3): an O(1) error in one column of cells, so omega's
    max-norm error does not converge and its L2 error is eps sqrt(3 h / L)
    (order 1/2; int omega^2 = omega_max^2 2L/3).  The velocity inherits the
    wrong wall slope, S L / (eta + kappa) instead of 2 S L / (2 eta + kappa),
    over half a cell (and over the first interior face through the wall cell's
    omega), less the layer's true slip S kappa L / ((eta + kappa)(2 eta + kappa) N):
    an offset of the whole profile, relative to max |vy|

        a ((1 + eps) h / 2 - 1/N) / (L + a / N)     (first order).

    Neglected: terms of relative size h / L (the wall cell's x against L) and
    (l/h)^2, l^2 = gamma / kappa (the layer's diffusion into the wall cell)."""
    a = kappa / (eta + kappa)
    N = np.sqrt(kappa * (2 * eta + kappa) / (gamma * (eta + kappa))) if gamma else np.inf
    eps = 2 * a / (8 - a)
    return {"omega_max": eps, "omega": eps * np.sqrt(3 * h / L),
            "vy_max": a * ((1 + eps) * h / 2 - 1 / N) / (L + a / N)}


#: kappa = 1.3, gamma = 0.004: the spin layer 1/N = 0.046 (N L = 10.8) is 0.46 of a
#: cell at n = 10 and 3.7 cells at n = 80
THIN_NS = (10, 20, 40, 80)


@pytest.fixture(scope="module")
def thin_layer():
    return [layer_errors(n, 0.004) for n in THIN_NS]


def test_a_spin_layer_through_the_cell_size(thin_layer):
    """kappa = 1.3, gamma = 0.004, the layer crossing from below a cell to
    resolved (N h = 2.16, 1.08, 0.54, 0.27 at n = 10, 20, 40, 80).  Measured:

        n    vy L2      vy max     omega L2   omega max
        10   2.897e-2   2.391e-2   2.835e-2   4.174e-2
        20   9.560e-3   7.644e-3   2.755e-2   5.577e-2
        40   2.623e-3   2.079e-3   1.068e-2   3.002e-2
        80   6.729e-4   5.319e-4   3.001e-3   1.024e-2
        160  1.846e-4   1.481e-4   7.738e-4   2.930e-3   (slow test)

    The velocity sees the layer only through its slip, O(1/N) (5 % of
    max |vy|), and keeps order 2 (1.60, 1.87, 1.96 from pair to pair).  omega's
    largest error sits in the wall cells at every n: from n = 10 to 20 it does
    not converge (L2 order 0.04, max -0.42), as the unresolved regime
    (test_a_spin_layer_far_below_the_cell) makes it, and once the layer spans
    two cells (N h <= 0.54) it is second order, the max norm approaching it
    from below (1.55 over 40 -> 80, 1.80 over 80 -> 160; L2 1.83, 1.96).
    The bounds: velocity order 1.8 over 20 ... 80 (measured 1.91, 1.92),
    omega order 1.7 (L2) and 1.4 (max) over the resolved pair 40 -> 80 (measured
    1.83, 1.55), the n = 80 errors 25 % above the measured ones, and at every n
    omega below half the unresolved regime's limit (measured 0.07 ... 0.33 of it
    in L2, 0.07 ... 0.37 in max)."""
    errors = {k: [e[k] for e in thin_layer] for k in thin_layer[0]}
    for key in ("vy", "vy_max"):
        assert observed_order(THIN_NS[1:], errors[key][1:]) >= 1.8, key
    resolved = THIN_NS[2:]
    assert observed_order(resolved, errors["omega"][2:]) >= 1.7
    assert observed_order(resolved, errors["omega_max"][2:]) >= 1.4
    bounds = {"vy": 8.4e-4, "vy_max": 6.6e-4, "omega": 3.75e-3, "omega_max": 1.28e-2}
    for key, bound in bounds.items():
        assert errors[key][-1] < bound, key
    for n, e in zip(THIN_NS, thin_layer):
        limits = unresolved_limits(1.0 / n, gamma=0.004)
        assert e["omega"] < 0.5 * limits["omega"] and e["omega_max"] < 0.5 * limits["omega_max"]
        assert e["worst_omega_cells_from_wall"] == pytest.approx(0.5) or n == 10


def test_a_spin_layer_far_below_the_cell():
    """kappa = 1.3, gamma = 4e-6: the layer 1/N = 1.46e-3 (N L = 341) is
    N h = 68, 34, 17 times thinner than a cell at n = 10, 20, 40 (8.5 at 80,
    4.3 at 160), and the scene warns that it is not resolved.  Measured:

        n    vy L2      vy max     omega L2   omega max
        10   7.275e-2   5.575e-2   1.197e-1   1.703e-1
        20   3.942e-2   2.937e-2   8.478e-2   1.622e-1
        40   1.969e-2   1.452e-2   6.103e-2   1.610e-1
        80   9.135e-3   6.705e-3   4.277e-2   1.594e-1
        160  3.819e-3   2.798e-3   1.893e-2   9.635e-2   (N h = 4.3: the layer begins to show)

    what unresolved_limits derives: the velocity first order (0.88, 1.00, 1.11;
    max 0.92, 1.02, 1.11), omega's max error O(1) in the wall cells and not
    converging (the limit 0.152; orders 0.07, 0.01, 0.01), its L2 error order
    1/2 (0.50, 0.47, 0.51).  Measured over predicted: omega L2 1.016, 1.018,
    1.036, 1.027; omega max 1.12, 1.07, 1.06, 1.05; vy max 0.88, 0.95, 0.99,
    1.04 at n = 10 ... 80, the deviations shrinking with h / L, the term the
    prediction neglects (0.2 at n = 10).  The bounds: within 15 % of the
    prediction for vy max and omega max, 8 % for omega L2, and the velocity
    error at most C h with C from n = 10 (25 % slack: measured 1.08 and 1.08
    times 10 e(10) / n at n = 20, 40 in L2, 1.05 and 1.04 in max)."""
    from fipymodel.geometry.gridcheck import ResolutionWarning
    ns = (10, 20, 40)
    errors = []
    for n in ns:
        with pytest.warns(ResolutionWarning, match="spin layers at the walls are not resolved"):
            errors.append(layer_errors(n, 4e-6))
    for n, e in zip(ns, errors):
        predicted = unresolved_limits(1.0 / n, gamma=4e-6)
        assert e["vy_max"] == pytest.approx(predicted["vy_max"], rel=0.15), n
        assert e["omega_max"] == pytest.approx(predicted["omega_max"], rel=0.15), n
        assert e["omega"] == pytest.approx(predicted["omega"], rel=0.08), n
        assert e["worst_omega_cells_from_wall"] == pytest.approx(0.5), n
        for key in ("vy", "vy_max"):
            assert e[key] <= 1.25 * errors[0][key] * ns[0] / n, (n, key)
    assert observed_order(ns, [e["vy"] for e in errors]) >= 0.85           # measured 0.94
    assert observed_order(ns, [e["omega"] for e in errors]) >= 0.4         # measured 0.49


@pytest.mark.slow
def test_spin_layers_at_n160():
    """The layer of gamma = 0.004 resolved at n = 160 (N h = 0.135): orders
    80 -> 160 measured vy 1.87, omega 1.96 (L2) and 1.80 (max); gamma = 4e-6
    at N h = 8.5 and 4.3 (n = 80, 160): omega's max error still 0.16 and 0.096
    of its maximum, the velocity first order (1.26)."""
    e80, e160 = (layer_errors(n, 0.004) for n in (80, 160))
    assert np.log2(e80["vy"] / e160["vy"]) >= 1.8
    assert np.log2(e80["omega"] / e160["omega"]) >= 1.8
    assert np.log2(e80["omega_max"] / e160["omega_max"]) >= 1.6
    assert e160["omega"] < 9.7e-4 and e160["omega_max"] < 3.7e-3
    import warnings
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        thin = [layer_errors(n, 4e-6) for n in (80, 160)]
    predicted = unresolved_limits(1.0 / 80, gamma=4e-6)
    assert thin[0]["omega_max"] == pytest.approx(predicted["omega_max"], rel=0.15)
    assert thin[0]["omega"] == pytest.approx(predicted["omega"], rel=0.08)
    assert 0.5 * predicted["omega_max"] < thin[1]["omega_max"] < thin[0]["omega_max"]
    assert np.log2(thin[0]["vy"] / thin[1]["vy"]) >= 0.9


@pytest.mark.parametrize("name", ["paper-micropolar", "cavity"])
def test_half_vorticity_wall_value_is_half_the_wall_vorticity(name):
    """omega_b = curl(v)/2 on every wall face, computed here from its definition: v is
    uniform along a wall, so curl v = n_x dvy/dn - n_y dvx/dn with dv/dn = (v_b - v_P)/d
    (d: centre-to-face distance, as the viscous wall flux takes it).  The funnel's
    staircase has horizontal and vertical wall faces and the cavity a moving lid, so
    both velocity components and the wall velocity enter; any velocity field will do."""
    scene = fm.scene(name, n=20, spin_walls="half-vorticity",
                     **({} if name == "paper-micropolar" else dict(kappa=0.5, gamma=0.01)))
    model = fm.Model(scene)
    ops, disc = model.disc.ops, model.disc
    rng = np.random.default_rng(3)
    state = model.initial_state()
    state["vx"], state["vy"] = rng.normal(size=disc.nc), rng.normal(size=disc.nc)
    wall = ops.wall
    P, d, (nx, ny) = ops.id0[wall], ops.dist[wall], ops.normals[:, wall]
    vxb, vyb = disc.wall_velocity[0][wall], disc.wall_velocity[1][wall]
    expected = 0.5 * (nx * (vyb - state["vy"][P]) / d - ny * (vxb - state["vx"][P]) / d)
    assert np.abs(nx * ny).max() == 0 and np.abs(ny).max() == 1 and np.abs(nx).max() == 1
    got = model.balance("spin").coupling.wall_omega(state)[wall]
    assert np.abs(got - expected).max() <= 1e-12 * np.abs(expected).max()
