"""The spin and energy balances of a compressible medium (docs/model.md section 15):
the incompressible limit at O(1/K), the mass and heat balances, the Newton blocks in T
(d rho/dT of a thermal expansion law) against central differences, and what thermal
expansion and the bulk viscosity do.  Steady, coupled Newton, n = 10."""

import functools

import numpy as np
import pytest

from conftest import random_direction, rhs_by_name
import fipymodel as fm
from fipymodel.balances.base import FLUX, StepContext
from fipymodel.balances.dissipation import Dissipation

#: a density law with thermal expansion a_T (T the temperature rise)
EXPANDING = "exp(p/K)*(1+delta*(J0-J)/(J0-1))*(1-a_T*T)"
#: strongly compacting, with thermal expansion and bulk viscosity: a_T T ~ 0.03 at the
#: paper-thermal heating, ~ 0.2 at paper-micropolar's (Ec = 1)
#: strongly compacting hot media at n = 10; the hot paper-thermal takes the upwind face
#: density: with the central one Newton does not converge on this coarse grid (measured:
#: diverged-continuation, and diverged-nan with K = 2, zeta = 0.05, balances/density.py)
HOT = {"paper-thermal": dict(compressible=True, K=2.0, delta=0.5, zeta=0.01, density=EXPANDING,
                             user_parameters={"a_T": 30.0}, face_density="upwind"),
       "paper-micropolar": dict(compressible=True, K=5.0, delta=0.3, zeta=0.01, energy=True,
                                density=EXPANDING, user_parameters={"a_T": 0.5})}


def _key(changes: dict) -> tuple:
    return tuple(sorted((k, tuple(v.items()) if isinstance(v, dict) else v)
                        for k, v in changes.items()))


@functools.lru_cache(maxsize=None)
def _solved(name: str, key: tuple):
    changes = {k: dict(v) if k == "user_parameters" else v for k, v in key}
    model = fm.Model(fm.scene(name, n=10, **changes))
    state, report = fm.solve_steady(model)
    assert report.converged
    return model, state, report


def solved(name: str, **changes):
    """``(model, state, report)`` of the converged steady state at n = 10 (cached)."""
    return _solved(name, _key(changes))


# -- 1. the incompressible limit ------------------------------------------------------------

@pytest.mark.parametrize("name, fields", [("paper-thermal", ("vy", "T")),
                                          ("paper-micropolar", ("vy", "omega"))])
def test_a_stiff_medium_with_energy_or_spin_is_the_incompressible_one_at_order_one_over_k(
        name, fields):
    """delta = 0, K = 1e2, 1e3, 1e4: max |f - f_incompressible| / max |f_incompressible|
    falls tenfold per decade of K.  Measured: paper-thermal vy 1.56e-3, 1.54e-4, 1.54e-5,
    T 3.16e-3, 3.16e-4, 3.16e-5; paper-micropolar vy 1.79e-3, 1.77e-4, 1.76e-5, omega
    1.04e-3, 1.03e-4, 1.02e-5 (ratios 9.99-10.14); the incompressible Newton iterations."""
    _, ref, ref_report = solved(name)
    changes = {f: [] for f in fields}
    for K in (1e2, 1e3, 1e4):
        _, state, report = solved(name, compressible=True, K=K, delta=0.0)
        assert report.iterations == ref_report.iterations
        for f in fields:
            changes[f].append(np.abs(state[f] - ref[f]).max() / np.abs(ref[f]).max())
    for f in fields:
        c = changes[f]
        assert 9.0 < c[0] / c[1] < 11.0 and 9.5 < c[1] / c[2] < 10.5, (f, c)
        assert c[0] < 5e-3


# -- 2. global balances ---------------------------------------------------------------------

def boundary_heat(model, state) -> float:
    """The heat leaving through the boundary: the mass outflow m T (T of the upwind cell;
    the fixed inlet brings T = 0) and the conduction (1/Pe) T_P A / d into the faces held
    at T = 0 (walls; a fixed inlet), d the centre-to-face distance (FiPy's mesh)."""
    mesh, disc, sc = model.disc.mesh, model.disc, model.scene
    outside = np.asarray(mesh.exteriorFaces, dtype=bool)
    cell = np.asarray(mesh.faceCellIDs[0])
    T, m = state["T"][cell], state.flux
    held = np.asarray(disc.wall_faces) | (np.asarray(disc.inlet_faces)
                                          & (sc.thermal_inlet == "fixed"))
    conduction = np.asarray(mesh._faceAreas) * T / np.asarray(mesh._cellDistances) / sc.Pe
    return float(np.sum((m * T)[outside & (m > 0)]) + np.sum(conduction[outside & held]))


@pytest.mark.parametrize("name", ["paper-thermal", "paper-micropolar"])
def test_the_mass_and_the_heat_leaving_the_crusher_balance_to_the_solver_tolerance(name):
    """K = 2 or 5, grinding's packing, thermal expansion and zeta = 0.01 (compaction
    1.62 / 1.07): the mass flow in = out (measured 1.6e-8, 2.2e-9) and the heat leaving
    through the boundaries = Ec int Phi dV (measured 1.3e-8, 1.3e-9), the conservative form
    div(m T) = (1/Pe) lap T + Ec Phi on the mass fluxes.  (With the volume fluxes in the
    convection the heat would miss by the outlet density, 60 %.)"""
    model, state, _ = solved(name, **HOT[name])
    flow = model.flow.compressible.diagnostics(state)
    assert flow["compaction"] > 1.05
    assert flow["mass_outflow_rate"] == pytest.approx(flow["mass_inflow_rate"], rel=1e-7)
    energy = model.balance("energy")
    phi = energy.dissipation.value(state, model.flow.eta_cell(state))
    heating = model.scene.Ec * float(np.sum(phi * np.asarray(model.disc.mesh.cellVolumes)))
    assert boundary_heat(model, state) == pytest.approx(heating, rel=1e-7)


@pytest.mark.parametrize("name", ["paper-thermal", "paper-micropolar"])
def test_phi_gains_the_bulk_dissipation_and_stays_non_negative(name):
    """Phi - Phi(incompressible form) = (zeta - 2 eta / 3) (div v)^2 per cell, div v the
    sum of the volume fluxes over the cell, and Phi >= 0 (measured (div v)^2 / 3 D:D at
    most 0.36 and 0.16: the cap of Phi >= 0 is never reached here)."""
    model, state, _ = solved(name, **HOT[name])
    energy = model.balance("energy")
    eta = model.flow.eta_cell(state)
    phi = energy.dissipation.value(state, eta)
    plain = Dissipation(model.disc, model.flow.spin, model.scene.gamma).value(state, eta)
    ops = model.disc.ops
    div = (ops.S @ state.volume_flux) / np.asarray(model.disc.mesh.cellVolumes)
    assert np.abs(div).max() > 0.05
    expected = (model.scene.zeta - 2.0 * eta / 3.0) * div ** 2
    assert phi - plain == pytest.approx(expected, rel=1e-10, abs=1e-14)
    assert phi.min() >= 0.0


# -- 3. the Newton blocks against central differences ---------------------------------------

def _raw_residuals(model, system, state):
    from fipymodel.solvers.newton_system import assemble
    trial = state.copy()
    trial.flux = system.flow.flux_of(trial)
    return {k: -v for k, v in rhs_by_name(assemble(model, trial, StepContext())).items()}


def jacobian_errors(model, state, along) -> dict[str, float]:
    """Per row block: |J d - (R(x + e d) - R(x - e d)) / 2e| / |difference| for a random
    direction d in the unknowns ``along`` (zero in the others), e = 1e-6; a row block whose
    difference is below 1e-9 of the largest is measured against the largest."""
    from fipymodel.solvers.newton_system import assemble
    system = assemble(model, state.copy(), StepContext())
    cols, sizes, d, shifted = random_direction(state, system, np.random.default_rng(0), along)
    e = 1e-6
    plus, minus = _raw_residuals(model, system, shifted(1)), _raw_residuals(model, system, shifted(-1))
    Jd = system.matrix() @ np.concatenate([d[c] for c in cols])
    diffs, start = {}, 0
    for c in cols:
        diffs[c] = ((plus[c] - minus[c]) / (2 * e), Jd[start:start + sizes[c]])
        start += sizes[c]
    largest = max(np.linalg.norm(diff) for diff, _ in diffs.values())
    return {c: float(np.linalg.norm(jd - diff) / max(np.linalg.norm(diff), 1e-9 * largest))
            for c, (diff, jd) in diffs.items()}


@pytest.mark.parametrize("name, along, limits", [
    ("paper-thermal", ("T",), {"T": 1e-8, "vx": 1e-5, "vy": 1e-6, "p": 1e-6, "J": 1e-6}),
    ("paper-micropolar", ("T",), {"T": 1e-8, "omega": 1e-6, "vy": 1e-6, "p": 1e-6, "J": 1e-6}),
    ("paper-micropolar", ("omega",), {"omega": 1e-8, "T": 1e-6, "vx": 1e-8, "vy": 1e-8}),
], ids=["thermal-T", "micropolar-T", "micropolar-omega"])
def test_the_blocks_in_t_and_omega_are_the_derivatives_of_the_residuals(name, along, limits):
    """Stokes (inertia = false: no convection in a_P, so the frozen Rhie-Chow D = V / a_P
    does not enter along T), the HOT media.  Along T the blocks carry d rho/dT in the mass
    fluxes, the weight, the bulk term, rho chi and the bulk dissipation.  Measured: thermal
    vx 1.4e-7, vy 1.4e-8, p 1.7e-9, J 1.9e-9, T 2.6e-11; without d m/dT (the mass flux
    Jacobian's T entry) vx 23, p 1.0, T 1.3e-2; without the bulk dissipation's
    d Phi/d(m, rho_f) T 4.4e-7.  The micropolar medium along T: 1.4e-10 ... 2.8e-10,
    omega 9.3e-9, T 2.6e-11; along omega 1.2e-11 ... 2.1e-11, T 2.5e-9."""
    model, state, _ = solved(name, inertia=False, **HOT[name])
    errors = jacobian_errors(model, state, along)
    for row, limit in limits.items():
        assert errors[row] < limit, (row, errors)


def test_every_block_of_the_micropolar_heated_compressible_medium_is_close():
    """Every unknown at once, with inertia (D = V / a_P frozen in the Jacobian, as in
    tests/test_checks_that_bite.py's bound 3e-2): measured vx 7.4e-3, vy 4.2e-4, p 4.4e-3,
    J 2.3e-3, omega 5.3e-4, T 5.1e-3."""
    model, state, _ = solved("paper-micropolar", **HOT["paper-micropolar"])
    errors = jacobian_errors(model, state, ("vx", "vy", "p", "J", "omega", "T"))
    assert max(errors.values()) < 3e-2, errors


def test_the_energy_rows_flux_block_holds_the_bulk_dissipation():
    """The T rows' d/dm (convection S diag(T_upwind) and -Ec V dPhi/dm of the bulk term,
    div v = S (m / rho_f) / V) against the central difference along a random change of the
    mass fluxes off the walls (rho_f held: the upwind sides do not flip).  Measured 3.8e-10;
    without the bulk term's part 9.5e-2."""
    model, state, _ = solved("paper-micropolar", **HOT["paper-micropolar"])
    energy, ops = model.balance("energy"), model.disc.ops
    columns = {"vx", "vy", "p", "J", "omega", "T"}
    rows = energy.linearize(state.copy(), StepContext()).rows(columns)
    F = state.volume_flux
    rho_f = np.divide(state.flux, F, out=np.ones_like(F), where=F != 0)
    rng = np.random.default_rng(3)
    d = rng.standard_normal(ops.nf) * np.abs(state.flux).max() * (np.abs(state.flux) > 0)
    e = 1e-7
    rhs = []
    for sign in (1, -1):
        trial = state.copy()
        trial.flux = state.flux + sign * e * d
        trial.volume_flux = np.where(F == 0, 0.0, trial.flux / rho_f)
        rhs.append(-energy.linearize(trial, StepContext()).rows(columns).rhs["T"])
    diff = (rhs[0] - rhs[1]) / (2 * e)
    exact = rows.blocks[("T", FLUX)] @ d
    assert np.linalg.norm(exact - diff) / np.linalg.norm(diff) < 1e-7


# -- 4. the compressible physics acts -------------------------------------------------------

def test_thermal_expansion_lowers_the_outlet_density_by_a_t_times_the_outlet_temperature():
    """K = 1e3, delta = 0, rho = exp(p/K) (1 - a_T T), a_T = 20: the outlet density falls
    by the mass-weighted outlet temperature times a_T (the outlet's density is the mass
    over the volume flow, rho of its upwind cells): measured rho_out 1.000125 -> 0.986935,
    ratio 0.986811 against 1 - a_T T_out = 0.986871 (the flow's own change and a_T^2
    terms: 6e-5)."""
    model0, state0, _ = solved("paper-thermal", compressible=True, K=1e3, delta=0.0)
    model, state, _ = solved("paper-thermal", compressible=True, K=1e3, delta=0.0,
                             density=EXPANDING, user_parameters={"a_T": 20.0})
    rho0 = model0.flow.compressible.diagnostics(state0)["outlet_density"]
    rho = model.flow.compressible.diagnostics(state)["outlet_density"]
    T_out = model.balance("energy").diagnostics(state)["outlet_mean_T"]
    assert rho < 0.99 * rho0
    assert rho / rho0 == pytest.approx(1 - 20.0 * T_out, abs=3e-4)


def test_bulk_viscosity_raises_the_dissipated_power():
    """paper-thermal, K = 2, delta = 0 (upwind face density: see HOT): zeta = 0 -> 0.05
    raises int Phi dV 0.17035 ->
    0.18674 (+9.6 %); the bulk part int zeta (div v)^2 dV is > 0 where div v != 0."""
    powers = []
    for zeta in (0.0, 0.05):
        model, state, _ = solved("paper-thermal", compressible=True, K=2.0, delta=0.0, zeta=zeta,
                                 face_density="upwind")
        powers.append(model.balance("energy").diagnostics(state)["dissipated_power"])
    assert powers[1] > 1.05 * powers[0]


#: the fold of the incompressible channel-thermal at beta = 1, n = 10 (tests/test_energy.py)
FOLD_EC_N10 = 1.16264


def test_a_stiff_heated_channel_keeps_its_fold():
    """channel-thermal (beta = 1) as a stiff medium (K = 1e4, delta = 0): the heating
    continuation brackets the fold where the incompressible channel has it, and below it
    the answer is the incompressible one.  Measured: bracket Ec in [1.16211, 1.16309]
    (holding 1.16264); at Ec = 1.1 max T 0.989704 against the incompressible 0.989704
    (3.3e-9 apart)."""
    from fipymodel.solvers.thermal_fold import NoSteadyStateError
    stiff = dict(compressible=True, K=1e4, delta=0.0, beta=1.0)
    with pytest.raises(NoSteadyStateError) as caught:
        fm.solve(fm.scene("channel-thermal", n=10, Ec=1.5, **stiff), progress=False)
    low, high = caught.value.fold_bracket
    assert low < FOLD_EC_N10 < high
    ds = fm.solve(fm.scene("channel-thermal", n=10, Ec=1.1, **stiff), progress=False)
    ref = fm.solve(fm.scene("channel-thermal", n=10, Ec=1.1, beta=1.0), progress=False)
    assert ds.attrs["max_T"] == pytest.approx(ref.attrs["max_T"], rel=1e-5)
    assert ref.attrs["max_T"] > 0.5
