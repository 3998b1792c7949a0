"""The transient of a compressible medium (docs/model.md section 15): the mass stored in the
cells is the mass that crossed the open faces, the march ends on the steady answer, a stiff
medium follows the incompressible transient at O(1/K), the march is first order in dt, the
storage's Newton blocks are the derivatives of its residuals, and strong compaction converges
or stops by name.

The density law is written out here, ``rho = exp(p/K) (1 + delta (J0 - J)/(J0 - 1))``; the
fields, the face fluxes and the cell volumes come from the model."""

import numpy as np
import pytest
from scipy.optimize import brentq

from conftest import random_direction, rhs_by_name
import fipymodel as fm
from fipymodel.balances.base import StepContext
from fipymodel.solvers.newton_system import assemble
from fipymodel.solvers.transient import implicit_euler_step


def density(state, sc):
    """The default law, on its own."""
    return np.exp(state["p"] / sc.K) * (1 + sc.delta * (sc.J0 - state["J"]) / (sc.J0 - 1))


def march(model, state, dt, steps, tolerance=1e-8):
    """``steps`` implicit-Euler steps of ``dt``; the states after each."""
    out = []
    for _ in range(steps):
        state = implicit_euler_step(model, state, dt, tolerance=tolerance).state
        out.append(state)
    return out


# -- 1. the mass in the cells changes by the mass through the open faces ------------------

def test_the_mass_stored_is_the_mass_that_flowed_in_less_what_flowed_out():
    """paper-compressible-startup, K = 2, delta = 0.5 (strong compaction), n = 20, 10 steps
    of dt = 0.01 from the empty crusher.  M(t) = sum_cells V rho(p, J) with rho from the
    law here; the flows from the open faces' mass fluxes, integrated as implicit Euler does
    (the step's end value times dt).  Interior faces cancel, walls carry nothing, so the
    balance closes to the Newton tolerance: each step's continuity residual is below
    1e-8 of its scale, |sum_cells R| <= sqrt(cells) 1e-8 |scale| ~ 2e-7 of the flows.
    Measured: the mass gained 2.09e-3 of 4.58e-3 that flowed in (the crusher fills and
    compacts), the balance's error 1.5e-11 absolute, 3.4e-9 of the inflow."""
    sc = fm.scene("paper-compressible-startup", n=20, K=2.0, delta=0.5)
    model = fm.Model(sc)
    disc = model.disc
    V = np.asarray(disc.mesh.cellVolumes)
    start = model.initial_state("empty")
    M0, inflow, net = float(V @ density(start, sc)), 0.0, 0.0
    dt = 0.01
    for state in march(model, start, dt, 10):
        m_in = -float(state.flux[disc.inlet_faces].sum())
        m_out = float(state.flux[disc.outlet_faces].sum())
        inflow, net = inflow + dt * m_in, net + dt * (m_in - m_out)
    gained = float(V @ density(state, sc)) - M0
    assert gained > 1e-4 and inflow > 1e-3            # the medium did move and compact
    assert abs(gained - net) < 2e-7 * inflow, (gained, net, inflow)


# -- 2. late times: the steady answer; a stiff medium: the incompressible transient --------

def test_the_startup_ends_at_the_steady_compressible_answer():
    """paper-compressible-startup at n = 20 to t = 200 (adaptive dt) against the steady
    paper-compressible solve: the storage vanishes once rho, v and J stop changing, so the
    two meet at the Newton tolerance (1e-8 scale-free; J in the slow wall cells amplifies
    it, as in the steady solve).  Measured: vx, vy, p, rho 1.1e-7, J 6.1e-7 relative to each
    field's largest value, the mass outflow 0.3123087 both; bound 1e-5."""
    ds = fm.solve(fm.scene("paper-compressible-startup", n=20, t_end=200.0,
                           snapshots=(150.0, 200.0)), progress=False)
    steady = fm.solve(fm.scene("paper-compressible", n=20), progress=False)
    assert ds.attrs["reason"] == "converged" and steady.attrs["converged"] == 1
    assert ds.attrs["relative_change_last_snapshots"] < 1e-8
    last = ds.isel(time=-1)
    for name in ("vx", "vy", "p", "J", "rho"):
        a, b = last[name].values, steady[name].values
        assert np.nanmax(np.abs(a - b)) < 1e-5 * np.nanmax(np.abs(b)), name
    assert ds.attrs["mass_outflow_rate"] == pytest.approx(steady.attrs["mass_outflow_rate"],
                                                          rel=1e-6)


@pytest.fixture(scope="module")
def incompressible_startup():
    return fm.solve(fm.scene("paper-startup", n=20, dt=0.01, adaptive_dt=False, t_end=0.1,
                             snapshots=(0.1,)), progress=False)


def test_a_stiff_medium_starts_up_as_the_incompressible_one_at_order_one_over_k(
        incompressible_startup):
    """delta = 0, K = 1e4, 1e5, 1e6, ten steps of dt = 0.01 from the empty crusher, n = 20:
    rho = exp(p/K) = 1 + p/K + ..., so the storage, the weight and the mass fluxes differ
    from the incompressible ones by O(1/K), and so do the fields at t = 0.1.  The pressure
    storage V (d rho/dp) (p - p_old) / dt is O(1/(K dt)): the limit needs K dt >> 1 (a sound
    speed sqrt(K) that crosses the crusher within a step); at K = 1e2, 1e3 (K dt = 1, 10) the
    outflow differs by 8.8e-2, 2.5e-3, faster than 1/K.  Measured (max |vy| difference,
    outflow relative, max |p| difference): 4.71e-5, 4.71e-6, 4.71e-7; 1.61e-4, 1.61e-5,
    1.61e-6; 4.09e-5, 3.94e-6, 3.93e-7 (slopes -1.00, -1.00, -1.01)."""
    ref = incompressible_startup.isel(time=-1)
    q0 = float(ref["outlet_flux"].sum())
    changes = []
    for K in (1e4, 1e5, 1e6):
        ds = fm.solve(fm.scene("paper-compressible-startup", n=20, K=K, delta=0.0, dt=0.01,
                               adaptive_dt=False, t_end=0.1, snapshots=(0.1,)), progress=False)
        assert ds.attrs["reason"] == "converged"
        last = ds.isel(time=-1)
        changes.append((np.nanmax(np.abs(last["vy"].values - ref["vy"].values)),
                        abs(float(last["outlet_flux"].sum()) / q0 - 1),
                        np.nanmax(np.abs(last["p"].values - ref["p"].values))))
    for k in (0, 1, 2):
        slope = np.polyfit(np.log([1e4, 1e5, 1e6]), np.log([c[k] for c in changes]), 1)[0]
        assert -1.05 < slope < -0.95, (k, changes)
    assert changes[-1][0] < 1e-5 * np.nanmax(np.abs(ref["vy"].values))


# -- 3. implicit Euler: first order in dt ---------------------------------------------------

def observed_order(error_coarse, error_fine, ratio):
    """p with (dt^p - r^p) / ((dt/2)^p - r^p) = error_coarse / error_fine, dt = ratio r: the
    order of errors measured against a reference of step r, whose own error is accounted."""
    return brentq(lambda p: (ratio ** p - 1) / ((ratio / 2) ** p - 1)
                  - error_coarse / error_fine, 0.2, 4.0)


def time_errors(steps, reference, t_end=0.05):
    """Relative L2 differences at ``t_end`` of the fields after ``steps`` steps from those
    after ``reference`` steps: K = 2, delta = 0.5, n = 10, from the filled crusher."""
    sc = fm.scene("paper-compressible-startup", n=10, K=2.0, delta=0.5)
    model = fm.Model(sc)
    start = model.initial_state("filled")
    ref = march(model, start, t_end / reference, reference)[-1]
    out = []
    for n in steps:
        s = march(model, start, t_end / n, n)[-1]
        out.append({f: np.linalg.norm(s[f] - ref[f]) / np.linalg.norm(ref[f])
                    for f in ("vx", "vy", "p", "J")}
                   | {"rho": np.linalg.norm(density(s, sc) - density(ref, sc))
                      / np.linalg.norm(density(ref, sc))})
    return out


def test_the_march_is_first_order_in_dt():
    """Implicit Euler: the error at t = 0.05 falls as dt.  Steps 0.05/4 and 0.05/8 against
    0.05/64 (the reference's own error accounted, :func:`observed_order`); the bound
    0.85 ... 1.15 leaves room for the O(dt^2) part of the error at these steps.  Measured
    errors at 0.05/8 (relative L2) vx 1.9e-1, vy 7.1e-3, p 6.9e-2, J 3.6e-5, rho 1.8e-4;
    orders vx 0.96, vy 0.95, p 0.92, J 1.05, rho 0.93."""
    coarse, fine = time_errors((4, 8), 64)
    for f in coarse:
        assert 0.85 < observed_order(coarse[f], fine[f], 16.0) < 1.15, (f, coarse[f], fine[f])


@pytest.mark.slow
def test_the_march_is_first_order_in_dt_on_finer_steps():
    """As above with 0.05/16, 0.05/32 against 0.05/512: the O(dt^2) part shrinks, the bound
    with it (0.93 ... 1.07).  Measured: vx 0.99, vy 0.99, p 0.98, J 1.02, rho 0.98."""
    coarse, fine = time_errors((16, 32), 512)
    for f in coarse:
        assert 0.93 < observed_order(coarse[f], fine[f], 32.0) < 1.07, (f, coarse[f], fine[f])


# -- 4. the storage's Newton blocks -----------------------------------------------------------

def _residual_vectors(model, system, state, ctx):
    """The raw residuals by row of ``state`` evaluated as a trial iterate (``flux_of``)."""
    trial = state.copy()
    trial.flux = system.flow.flux_of(trial)
    return {name: -value for name, value in rhs_by_name(assemble(model, trial, ctx)).items()}


def _jacobian_errors(name, changes, drop_storage=False, monkeypatch=None):
    """A transient step's J d against central differences of its residuals along a random
    d, at a perturbed iterate of a step of dt = 0.01 (K = 2, delta = 0.5, n = 10): the
    whole rows' errors, and the storage's alone (the transient's rows less the steady
    ones, both assembled at the same iterate)."""
    model = fm.Model(fm.scene(name, n=10, transient=True, compressible=True, K=2.0,
                              delta=0.5, **changes))
    old = march(model, model.initial_state("filled"), 0.05, 3)[-1]
    dt = 0.01
    new = march(model, old, dt, 1)[-1]
    rng = np.random.default_rng(1)
    state = new.copy()
    for c in ("vx", "vy", "p", "J"):
        state[c] = state[c] + 0.02 * np.abs(state[c]).max() * rng.standard_normal(state[c].size)
    if drop_storage:
        from fipymodel.balances.compressible_flow import CompressibleFlow
        monkeypatch.setattr(CompressibleFlow, "storage_rows", lambda *a, **k: None)
    contexts = {"step": StepContext(dt, old), "steady": StepContext()}
    systems = {k: assemble(model, state.copy(), ctx) for k, ctx in contexts.items()}
    cols, sizes, d, shifted = random_direction(state, systems["step"], rng)
    e = 1e-6
    jd, diff = {}, {}
    for k, ctx in contexts.items():
        plus = _residual_vectors(model, systems[k], shifted(+1), ctx)
        minus = _residual_vectors(model, systems[k], shifted(-1), ctx)
        jd[k] = systems[k].matrix() @ np.concatenate([d[c] for c in cols])
        diff[k] = np.concatenate([(plus[c] - minus[c]) / (2 * e) for c in cols])
    whole, storage, start = {}, {}, 0
    for c in cols:
        part = slice(start, start + sizes[c])
        start += sizes[c]
        whole[c] = np.linalg.norm(jd["step"][part] - diff["step"][part]) / np.linalg.norm(
            diff["step"][part])
        s_jd, s_diff = (jd["step"] - jd["steady"])[part], (diff["step"] - diff["steady"])[part]
        storage[c] = np.linalg.norm(s_jd - s_diff) / np.linalg.norm(s_diff)
    return whole, storage


@pytest.mark.parametrize("name, changes", [("paper", {"zeta": 0.01}), ("cone-crusher", {})])
def test_the_storage_blocks_are_the_derivatives_of_the_storage(name, changes):
    """The storage V (rho - rho_old)/dt, V (rho v - rho_old v_old)/dt, V (rho J -
    rho_old J_old)/dt is smooth in (p, J, v) and D = V / a_P does not see it, so its
    blocks match the central difference to its O(e^2) and round-off: measured 3.4e-11 (vx)
    ... 2.8e-10 (J) on the funnel and the cone; bound 1e-7.  The whole step's rows (with
    the steady rows' frozen D and upwind kinks) measure 3.9e-4 ... 1.5e-3; bound 3e-2, as
    for the steady Jacobian (test_checks_that_bite.py)."""
    whole, storage = _jacobian_errors(name, changes)
    assert max(storage.values()) < 1e-7, storage
    assert max(whole.values()) < 3e-2, whole


def test_a_storage_without_its_density_blocks_is_caught(monkeypatch):
    """Without d rho/d(p, J) in the continuity and momentum storage rows the storage's
    Jacobian misses its density part: measured p rows 1.0 (all of it), vy 0.46, vx 0.28
    (the J rows' storage blocks, in scalar_transport.py, stay: 2.4e-10)."""
    _, storage = _jacobian_errors("paper", {}, drop_storage=True, monkeypatch=monkeypatch)
    assert storage["p"] > 0.5 and storage["vy"] > 0.1, storage


# -- 5. strong compaction: converged or stopped by name ------------------------------------

def test_a_strongly_compacting_startup_converges_early_on():
    """K = 1, delta = 3 (rho up to ~20 later): the first 0.2 time units from the empty
    crusher at n = 10 converge at every snapshot (measured 9 steps, rho up to 4.70)."""
    ds = fm.solve(fm.scene("paper-compressible-startup", n=10, K=1.0, delta=3.0, t_end=0.2,
                           snapshots=(0.1, 0.2)), progress=False)
    assert ds.attrs["reason"] == "converged"
    assert list(ds["snapshot_reason"].values) == ["converged", "converged"]
    assert float(ds["rho"].max()) > 1.0 + 3.0       # compacted beyond the ground packing


@pytest.mark.slow
@pytest.mark.parametrize("K, delta", [(1.0, 1.0), (1.0, 3.0), (5.0, 1.0), (5.0, 3.0)])
def test_strongly_compacting_startups_reach_their_steady_state(K, delta):
    """The whole start-up to t = 120 at n = 10 with the upwind face density: each converges,
    ending steady: the mass inflow equals the outflow to the tolerance and the last two
    snapshots agree.  Measured 289, 843, 94, 939 steps (25, 67, 7, 99 s on one core),
    mass flows 4.068, 4.144, 0.623, 3.392, the largest rho 18.9, 21.7, 2.34, 7.90.  The
    central face density (the default) has no damping in the continuity equation's
    transport of rho and fails on this coarse grid: K = 1, delta = 1 stops with
    diverged-time-step at t = 6.9; delta = 3 crawls at t = 2.4 in steps of 2e-6."""
    ds = fm.solve(fm.scene("paper-compressible-startup", n=10, K=K, delta=delta,
                           face_density="upwind"), progress=False)
    assert ds.attrs["reason"] == "converged"
    assert set(ds["snapshot_reason"].values) == {"converged"}
    assert ds.attrs["relative_change_last_snapshots"] < 1e-6
    assert ds.attrs["mass_inflow_rate"] == pytest.approx(ds.attrs["mass_outflow_rate"],
                                                         rel=1e-6)


@pytest.mark.slow
def test_a_hard_compressible_start_stops_by_name():
    """K = 100, delta = 3 at n = 10, steady from a cold start with its pseudo-transient
    start capped at 20 steps (10-35 s on a shared core): the march carries the density
    storage, is recorded as not settled (measured: t = 1.79, 3 failed steps, the last
    change 0.10 per step), and Newton from it stops with a named reason, not silently
    (measured diverged-nan).  Where the block preconditioner's GMRES gives up on the strong
    d rho/dJ coupling, the segregated fallback of a step cycles to max-iterations."""
    from fipymodel.solvers.continuation import pseudo_transient_start
    model = fm.Model(fm.scene("paper", n=10, compressible=True, K=100.0, delta=3.0))
    start, report = pseudo_transient_start(model, max_steps=20)
    assert not report.settled and report.steps == 20
    with pytest.raises(fm.SolverDivergedError) as err:
        fm.solve_steady(model, state=start)
    assert err.value.reason.startswith("diverged")


def test_describe_names_the_storage():
    from fipymodel.cli import main
    import io
    import contextlib
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        assert main(["describe", "paper-compressible-startup", "--n", "10"]) == 0
    text = out.getvalue()
    assert "d rho/dt + div(rho v) = 0 (storage V (rho - rho_old) / dt)" in text
    assert "V (rho v - rho_old v_old) / dt" in text and "V (rho J - rho_old J_old) / dt" in text


def test_j_declared_as_a_field_per_unit_mass_follows_the_built_in_one():
    """A declared field Jd with the J equation beside the built-in J (the density law and
    the viscosity in J): its storage V (rho Jd - rho_old Jd_old)/dt and rho q go through
    transport.py, the built-in J's through microinertia.py, on the same rho and mass
    fluxes, so the two agree to the step tolerance: five steps of dt = 0.02 from the
    filled crusher, K = 2, delta = 0.5, n = 10, to 1e-11.  Measured: 3.6e-15 (Jd - J)."""
    ds = fm.solve(fm.scene(
        "paper-compressible-startup", n=10, K=2.0, delta=0.5, dt=0.02, adaptive_dt=False,
        t_end=0.1, snapshots=(0.1,), initial="filled", tolerance=1e-11,
        fields={"Jd": {"source": "-alpha*Max(p, 0)*(Jd - 1)", "inlet": "J0", "initial": "J0"}}),
        progress=False)
    assert ds.attrs["reason"] == "converged"
    J, Jd = ds["J"].isel(time=-1).values, ds["Jd"].isel(time=-1).values
    assert np.nanmax(np.abs(J - Jd)) < 1e-9 * ds.attrs["J0"], np.nanmax(np.abs(J - Jd))
    assert np.nanmin(J) < ds.attrs["J0"] - 0.05         # ground (19.91): the source acted
