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
