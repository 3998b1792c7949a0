"""SIMPLE and SIMPLEC for a compressible medium (``solvers/simple_compressible.py``): the
pressure correction of the mass fluxes m' = rho_f* F' + F* (d rho/dp)_f p' reaches the
coupled Newton answer, balances the mass flows, and its density term is what lets a
strongly compressible medium converge."""

import numpy as np
import pytest
import scipy.sparse as sp

import fipymodel as fm
from fipymodel.runner import solve_steady
from fipymodel.solvers.simple_compressible import CompressibleCorrection

#: the scale-free residual tolerance of every solve compared (tighter than the scenes' 1e-8)
TOL = 1e-11
#: fields of two solves converged to TOL differ by their residuals amplified by the inverse
#: Jacobian: measured up to 110 TOL (SIMPLE at 0.8 / 0.2, whose last momentum residual sits
#: near TOL) and 46 TOL (SIMPLEC) on the crushers (n = 20) and the channel (n = 40); a
#: relaxation-dependent face flux would move them by far more
BOUND = 300 * TOL
#: relaxation (velocity, pressure): SIMPLEC corrects the pressure fully; SIMPLE needs
#: 0.8 / 0.2 for K = 5 (at its defaults 0.9 / 0.2 the sweeps drive J out of range)
RELAX = {"simplec": (0.9, 1.0), "simple": (0.8, 0.2)}
FIELDS = ("vx", "vy", "p", "J")


def solved(scene):
    model = fm.Model(scene)
    state, report = solve_steady(model)
    assert report.reason == "converged"
    return model, state, report


def relative_differences(a, b, fields=FIELDS):
    """max |a - b| / max |a| per field, and of the density."""
    out = {k: float(np.abs(b[1][k] - a[1][k]).max() / np.abs(a[1][k]).max()) for k in fields}
    rho_a, rho_b = (m.flow.medium.rho(s) for m, s, _ in (a, b))
    out["rho"] = float(np.abs(rho_b - rho_a).max() / rho_a.max())
    return out


def by_solver(scene):
    """The coupled, SIMPLEC and SIMPLE solves of ``scene`` to TOL."""
    scene = scene.replace(tolerance=TOL)
    out = {"coupled": solved(scene)}
    for solver, (ru, rp) in RELAX.items():
        out[solver] = solved(scene.replace(solver=solver, relax_velocity=ru,
                                           relax_pressure=rp, max_iterations=5000))
    return out


@pytest.fixture(scope="module", params=["paper-compressible", "strong"])
def crusher(request):
    """paper-compressible (K = 100, delta = 0.2) and a strongly compressible crusher
    (K = 5, delta = 0.3: compaction 1.26) at n = 20."""
    extra = {} if request.param == "paper-compressible" else {"K": 5.0, "delta": 0.3}
    return request.param, by_solver(fm.scene("paper-compressible", n=20, **extra))


@pytest.fixture(scope="module")
def channel():
    """channel-compressible (K = 0.5: rho e^2 = 7.4 at the inlet, 1 at the outlet) at n = 40
    (four cells across the half-width)."""
    return by_solver(fm.scene("channel-compressible", n=40))


def test_simplec_and_simple_reach_the_coupled_answer(crusher):
    """Measured (max difference over the field's max, worst field): paper-compressible
    SIMPLEC 4.6e-10 (162 sweeps), SIMPLE 1.1e-9 (160); K = 5, delta = 0.3 SIMPLEC 2.5e-10
    (158), SIMPLE 4.5e-10 (156); the density within 8.5e-11."""
    name, runs = crusher
    for solver in RELAX:
        diff = relative_differences(runs["coupled"], runs[solver])
        print(name, solver, runs[solver][2].iterations, diff)
        assert max(diff.values()) < BOUND, (solver, diff)
    if name == "strong":                  # compacted: the comparison is not the incompressible one
        assert runs["coupled"][0].flow.diagnostics(runs["coupled"][1])["compaction"] > 1.2


def mass_imbalance(model, state):
    """``(|inflow - outflow| / inflow, its bound)``: inflow - outflow is the sum of the
    continuity residuals r_c = S m over the N cells, below sqrt(N) |r_c| < sqrt(N) TOL |s_c|
    (s_c = |S| |m|, the scale of the scale-free continuity residual |r_c| / |s_c| < TOL)."""
    d = model.flow.diagnostics(state)
    ops = model.flow.disc.ops
    scale = np.linalg.norm(abs(ops.S) @ np.abs(state.flux))
    bound = np.sqrt(ops.nc) * TOL * scale / d["mass_inflow_rate"]
    return abs(d["mass_inflow_rate"] - d["mass_outflow_rate"]) / d["mass_inflow_rate"], bound


def test_the_mass_flow_in_is_the_mass_flow_out(crusher, channel):
    """The corrected mass fluxes balance to the continuity tolerance: measured relative
    imbalances 6e-13 to 5.7e-11 on the crushers (bound 5.2e-10), 1.3e-11 (SIMPLEC) and
    2.3e-10 (SIMPLE) on the channel (bound 8.7e-10: many cells along a thin flow)."""
    for runs in (crusher[1], channel):
        for solver in RELAX:
            model, state, _ = runs[solver]
            imbalance, bound = mass_imbalance(model, state)
            print(solver, "mass imbalance", imbalance, "bound", bound)
            assert imbalance < bound, (solver, imbalance, bound)
            # the state's mass fluxes are rho_f F_f of its volume fluxes
            F = state.volume_flux
            np.testing.assert_allclose(state.flux, model.flow.medium.face_rho(state, F) * F,
                                       rtol=0, atol=1e-14 * np.abs(state.flux).max())


def test_the_slender_channel_gives_the_coupled_answer(channel):
    """The strongly compressible channel (rho from 7.4 to 1 along it): measured SIMPLEC
    2.3e-10 and SIMPLE 3.6e-10 from the coupled fields (161 sweeps each)."""
    for solver in RELAX:
        diff = relative_differences(channel["coupled"], channel[solver], ("vx", "vy", "p"))
        print("channel", solver, channel[solver][2].iterations, diff)
        assert max(diff.values()) < BOUND, (solver, diff)


def test_the_pressure_correction_needs_the_density_term(monkeypatch):
    """Without F* (d rho/dp)_f p' the correction sees only the volume fluxes' response:
    on the channel (K = 0.5, n = 40, tolerance 1e-8) SIMPLEC then stops diverged-law
    (rho -> 0) at sweep 5, where with it it converges in 110 sweeps.  The term is a correction of order
    eta |v| / (K h) against the correction's diffusion: on the crushers (eta ~ 0.05) it
    changes SIMPLEC's sweeps by 1 % (K = 5: 139 and 140), on the channel (eta = 1) it
    decides convergence (measured: K = 1, 1.5 diverge without it, K = 2, 5 converge alike)."""
    scene = fm.scene("channel-compressible", n=40, tolerance=1e-8, solver="simplec",
                     max_iterations=2000)
    _, _, right = solved(scene)
    zero = lambda self, state, flux: sp.csr_matrix((self.disc.nc, self.disc.nc))
    monkeypatch.setattr(CompressibleCorrection, "density_term", zero)
    with pytest.raises(fm.SolverDivergedError) as err:
        solved(scene)
    print("sweeps with the term", right.iterations, "without: stopped at", err.value.iteration)
    assert right.iterations < 300
    assert err.value.reason == "diverged-law" and "density law" in str(err.value)
    assert err.value.iteration * 5 < right.iterations


def test_a_density_out_of_range_stops_simple_by_name():
    with pytest.raises(fm.SolverDivergedError) as err:
        fm.solve(fm.scene("paper", n=10, compressible=True, density="p - 1", solver="simplec"),
                 progress=False)
    assert err.value.reason == "diverged-law" and err.value.iteration == 0
    assert "density law 'p - 1' gave rho = -1 at cell 0 (p = 0)" in str(err.value)


@pytest.mark.slow
@pytest.mark.filterwarnings("ignore:the micropolar length")     # spin layers unresolved at n = 10
@pytest.mark.parametrize("name, extra", [
    ("cone-crusher", {"K": 5.0, "delta": 0.3}),
    ("paper-thermal", {"K": 100.0, "delta": 0.2,
                       "density": "exp(p/K)*(1+delta*(J0-J)/(J0-1))*(1-20*T)"}),
    ("paper-micropolar", {"K": 5.0, "delta": 0.3}),
])
def test_simplec_reaches_the_coupled_answer_with_the_other_balances(name, extra):
    """Axisymmetric, energy (a density law in T: thermal expansion) and spin at n = 10:
    measured 8.1e-11, 2.9e-11 and 1.3e-10 (197, 186, 167 sweeps; 30 s in all)."""
    scene = fm.scene(name, n=10, compressible=True, **extra, tolerance=TOL)
    coupled = solved(scene)
    simplec = solved(scene.replace(solver="simplec", max_iterations=5000))
    fields = tuple(k for k in coupled[1].fields)
    diff = relative_differences(coupled, simplec, fields)
    print(name, simplec[2].iterations, diff)
    assert max(diff.values()) < BOUND, diff
