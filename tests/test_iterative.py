"""The iterative linear path: GMRES with the AMG block preconditioner gives the direct path's answer.

Both paths stop at the same scale-free residual tolerance, so their answers
differ by what the tolerance allows: a residual below ``tol`` puts a field
within ``kappa tol`` of the exact discrete solution, ``kappa`` the
Jacobian's error-to-residual amplification (paper scene, measured: 3-47 at
n = 30-50), so two answers lie within ``2 kappa tol``; the tests allow
``FIELD_BOUND = 100 tol``.
"""

import numpy as np
import pytest
import scipy.sparse as sp

import fipymodel as fm
import fipymodel.model as model_module
import fipymodel.solvers.steady as steady
from fipymodel.balances.base import StepContext
from fipymodel.geometry import memory
from fipymodel.output.summary import summary
from fipymodel.solvers.iterative import BlockPreconditioner, IterativeSolver
from fipymodel.solvers.linear_strategy import (DirectStrategy, IterativeStrategy, iterative_path,
                                               make_strategy)
from fipymodel.solvers.convergence import Tolerances
from fipymodel.solvers.krylov import gmres
from fipymodel.solvers.linear import DirectSolver
from fipymodel.solvers.newton import solve_newton
from fipymodel.solvers.newton_system import assemble
from fipymodel.solvers.report import Timings

pytest.importorskip("pyamg")

TOL = 1e-8
#: 2 kappa TOL with kappa <= 50 (module docstring)
FIELD_BOUND = 100 * TOL
#: paper n = 800 (n = 400 has 145,480 cells)
CELLS_800 = 4 * 145_480


def _difference(a, b, names) -> dict[str, float]:
    """max |a - b| / max |a| per field."""
    return {n: float(np.nanmax(np.abs(a[n].values - b[n].values)) / np.nanmax(np.abs(a[n].values)))
            for n in names}


# -- GMRES --------------------------------------------------------------------------------

def _poisson(m: int) -> sp.csr_matrix:
    T = sp.diags([-1.0, 2.0, -1.0], [-1, 0, 1], shape=(m, m))
    return sp.csr_matrix(sp.kronsum(T, T) + 0.1 * sp.eye(m * m, k=1))


def test_gmres_reaches_the_true_residual_it_reports():
    A = _poisson(30)
    b = np.random.default_rng(1).standard_normal(A.shape[0])
    d = 1.0 / A.diagonal()
    for rtol in (1e-3, 1e-10):
        r = gmres(lambda v: A @ v, lambda v: d * v, b, rtol=rtol, restart=20, maxiter=2000)
        assert r.reason == "converged" and r.iterations > 20          # restarted at least once
        true = np.linalg.norm(b - A @ r.x) / np.linalg.norm(b)
        assert true <= rtol and true == pytest.approx(r.residual, rel=1e-12)


def test_gmres_combines_the_kept_preconditioned_vectors():
    """With ``keep`` each iteration applies the preconditioner once and a cycle's update
    is the combination of the kept vectors; without, each cycle applies it once more.
    Both reach the same answer (P is linear; measured: equal to the last bit here)."""
    A = _poisson(30)
    b = np.random.default_rng(5).standard_normal(A.shape[0])
    d = 1.0 / A.diagonal()
    results, calls = {}, {}
    for keep in (True, False):
        count = [0]

        def precondition(v):
            count[0] += 1
            return d * v
        results[keep] = gmres(lambda v: A @ v, precondition, b, rtol=1e-10, restart=20,
                              maxiter=2000, keep=keep)
        calls[keep] = count[0]
    kept, plain = results[True], results[False]
    assert kept.reason == plain.reason == "converged" and kept.iterations == plain.iterations
    cycles = -(-kept.iterations // 20)
    assert calls[True] == kept.iterations and calls[False] == kept.iterations + cycles
    assert np.abs(kept.x - plain.x).max() <= 1e-8 * np.abs(plain.x).max()


def test_gmres_names_why_it_stopped():
    A = _poisson(30)
    b = np.ones(A.shape[0])
    short = gmres(lambda v: A @ v, lambda v: v, b, rtol=1e-10, restart=5, maxiter=5)
    assert short.reason == "max-iterations" and short.iterations == 5 and short.residual > 1e-10

    def blind(v):                     # never corrects unknown 0: its residual stays
        v = v.copy()
        v[0] = 0.0
        return v
    stuck = gmres(lambda v: v, blind, b, rtol=1e-10, restart=5, maxiter=100)
    assert stuck.reason == "stagnated" and stuck.iterations < 10
    assert stuck.residual == pytest.approx(1 / 30)                    # |b_0| / |b|, untouched
    with np.errstate(all="ignore"):
        bad = gmres(lambda v: v * np.inf, lambda v: v, b, rtol=1e-10)
    assert bad.reason == "diverged-nan"


# -- one Newton system ----------------------------------------------------------------------

@pytest.fixture(scope="module")
def flowing():
    """paper n = 20 solved to residuals 1e-3: a flowing state (the flow feels J: B != 0)."""
    model = fm.Model(fm.scene("paper", n=20))
    state, _ = solve_newton(model, tolerances=Tolerances.uniform(1e-3, 50),
                            linear_backend="superlu")
    return model, state


def test_a_correction_solves_the_whole_newton_system_to_its_tolerance(flowing):
    """The Krylov correction's residual in the whole Jacobian is within 1e-10 of the
    direct path's (GMRES with the factorised K, to 1e-10)."""
    model, state = flowing
    system = assemble(model, state, StepContext())
    names = [u.name for u in model.unknowns]
    direct = system.correction(DirectSolver(), Timings(), rtol=1e-10)
    krylov = system.correction(IterativeSolver(), Timings(), rtol=1e-10)
    assert not system.gmres_fallback
    M = system.matrix()
    x_d, x_k = (np.concatenate([c[n] for n in names]) for c in (direct, krylov))
    assert np.linalg.norm(M @ (x_k - x_d)) <= 2e-10 * np.linalg.norm(M @ x_d)


def test_the_schur_mass_term_keeps_gmres_iterations_nearly_independent_of_h():
    """The first Newton system of paper (at rest) to 1e-10: 28 and 33 GMRES iterations at
    n = 20 and 40; with SIMPLE's Schur complement alone (no diag(W)) 39 and 67."""
    counts = []
    for n in (20, 40):
        model = fm.Model(fm.scene("paper", n=n))
        system = assemble(model, model.initial_state(), StepContext())
        solver = IterativeSolver()
        system.correction(solver, Timings(), rtol=1e-10)
        counts.append(solver.krylov_iterations)
    assert counts[1] < 45 and counts[1] < 1.35 * counts[0]


# -- answers equal to the direct path's -----------------------------------------------------

@pytest.mark.parametrize("name, fields", [("paper", ("vx", "vy", "p", "J", "eta")),
                                          ("funnel-newtonian", ("vx", "vy", "p"))])
def test_iterative_answer_equals_the_direct_one(name, fields):
    """Measured at n = 30: paper 3.2e-8 (vx), funnel-newtonian (Stokes, one Newton step)
    6.6e-11."""
    direct = fm.solve(fm.scene(name, n=30, linear_solver="superlu", tolerance=TOL))
    krylov = fm.solve(fm.scene(name, n=30, linear_solver="iterative", tolerance=TOL))
    assert direct.attrs["converged"] and krylov.attrs["converged"]
    assert krylov.attrs["linear_backend"] == "iterative"
    assert direct.attrs["linear_backend"] == "superlu"
    assert krylov.attrs["linear_krylov_iterations"] > 0
    assert max(_difference(direct, krylov, fields).values()) < FIELD_BOUND


def test_a_transient_on_the_iterative_path_equals_the_direct_one():
    """paper-startup at n = 20 to t = 1.05 (four snapshots, 13 steps on both paths):
    each snapshot within FIELD_BOUND of the direct path's (measured: 2.0e-7, p at
    t = 0.105; paper-startup n = 100 to t = 120: 6e-6, p at t = 0.00105, 2e-10 at
    t = 105, in the transient module's docstring)."""
    steps = dict(n=20, snapshots=(0.00105, 0.0525, 0.105, 1.05), t_end=1.05, tolerance=TOL)
    direct = fm.solve(fm.scene("paper-startup", linear_solver="superlu", **steps))
    krylov = fm.solve(fm.scene("paper-startup", linear_solver="iterative", **steps))
    assert krylov.attrs["linear_backend"] == "iterative"
    assert direct.attrs["linear_backend"] == "superlu"
    assert direct.attrs["reason"] == krylov.attrs["reason"] == "converged"
    assert krylov.attrs["steps"] == direct.attrs["steps"]
    assert krylov.attrs["linear_krylov_iterations"] > 0
    for k in range(direct.sizes["time"]):
        pair = direct.isel(time=k), krylov.isel(time=k)
        assert max(_difference(*pair, ("vx", "vy", "p", "J")).values()) < FIELD_BOUND, k


def test_auto_takes_the_iterative_path_for_a_large_transient(monkeypatch):
    """A transient follows the steady rule: iterative where the direct path does not fit
    (here: a threshold of 1e-9 of the memory), direct for a closed domain."""
    monkeypatch.setattr(memory, "AUTO_ITERATIVE_FRACTION", 1e-9)
    ds = fm.solve(fm.scene("paper-startup", n=20, snapshots=(0.00105,), t_end=0.00105))
    assert ds.attrs["linear_solver"] == "auto" and ds.attrs["linear_backend"] == "iterative"
    assert ds.attrs["reason"] == "converged"
    cavity = fm.solve(fm.scene("cavity", n=10, transient=True, t_end=0.002, snapshots=()))
    assert cavity.attrs["linear_backend"] == "superlu"


@pytest.mark.slow
def test_iterative_answer_equals_the_direct_one_at_n_100():
    """Measured: 1.1e-7 (p), 11 tolerances; 4 Newton iterations on both paths."""
    direct = fm.solve(fm.scene("paper", n=100, linear_solver="superlu", tolerance=TOL))
    krylov = fm.solve(fm.scene("paper", n=100, linear_solver="iterative", tolerance=TOL))
    assert max(_difference(direct, krylov, ("vx", "vy", "p", "J")).values()) < FIELD_BOUND


def test_a_coupled_gmres_failure_falls_back_to_a_flow_step_and_says_so(monkeypatch, flowing):
    """A preconditioner blind to J stagnates the coupled GMRES: each correction then
    holds the flow only and J follows by a segregated solve (counted), to the same answer
    (measured: 6 of 6 corrections, 3.2e-7 from the direct path's)."""
    model, start = flowing
    reference, _ = solve_newton(model, start.copy(), linear_backend="superlu")
    monkeypatch.setattr(BlockPreconditioner, "__call__",
                        lambda self, r: np.concatenate([self.flow(r[:3 * self.nc]),
                                                        np.zeros(r.size - 3 * self.nc)]))
    system = assemble(model, start.copy(), StepContext())
    assert set(system.correction(IterativeSolver(), Timings())) == {"vx", "vy", "p"}
    assert system.gmres_fallback
    state, report = solve_newton(model, start.copy(), solver=IterativeSolver())
    assert report.reason == "converged"
    assert report.counters.gmres_fallbacks == report.iterations > 0
    for name in ("vx", "vy", "p", "J"):
        scale = np.abs(reference[name]).max()
        assert np.abs(state[name] - reference[name]).max() < FIELD_BOUND * scale


@pytest.mark.parametrize("name", ["funnel-newtonian", "paper"])
def test_gmres_that_stops_short_ends_the_solve_with_its_reason(name):
    model = fm.Model(fm.scene(name, n=20))
    with pytest.raises(fm.SolverDivergedError, match=r"GMRES stopped \(max-iterations\) after "
                                                     r"2 iterations") as err:
        solve_newton(model, solver=IterativeSolver(max_iterations=2))
    assert err.value.reason == "diverged-linear-solve"
    assert "linear_solver='superlu'" in str(err.value)


# -- choice and refusals ---------------------------------------------------------------------

def test_auto_takes_the_iterative_path_where_the_direct_one_does_not_fit(monkeypatch):
    assert isinstance(make_strategy("auto", cells=2000, closed=False), DirectStrategy)
    assert isinstance(make_strategy("iterative", cells=2000, closed=False), IterativeStrategy)
    # on an 8 GB machine paper n = 800 (11 GB direct) takes the iterative path and fits
    monkeypatch.setattr(memory, "available_bytes", lambda: 8e9)
    assert iterative_path(CELLS_800, "auto") and not iterative_path(CELLS_800, "superlu")
    memory.check_memory(CELLS_800, 800, linear_solver="auto")
    with pytest.raises(memory.InsufficientMemoryError, match="needs an estimated 11"):
        memory.check_memory(CELLS_800, 800, linear_solver="superlu")
    # a small threshold: paper n = 20 solved by auto on the iterative path, said so
    monkeypatch.setattr(memory, "AUTO_ITERATIVE_FRACTION", 1e-9)
    assert isinstance(make_strategy("auto", cells=2000, closed=False), IterativeStrategy)
    assert isinstance(make_strategy("auto", cells=2000, closed=True), DirectStrategy)
    ds = fm.solve(fm.scene("paper", n=20, grid_sequencing=False))
    assert ds.attrs["linear_solver"] == "auto" and ds.attrs["linear_backend"] == "iterative"
    assert ds.attrs["converged"]
    assert "linear iterative (" in summary(ds)                   # what fipymodel run prints


def test_auto_takes_the_iterative_path_where_the_direct_one_needs_the_compact_jacobian(
        monkeypatch):
    """Above 100,000 cells (paper n = 400: 145,480) auto is iterative: there it was 69.9 s
    and 1.5 GiB against the compact-Jacobian direct path's 102.5 s and 2.4 GiB; at n = 200
    (36,340 cells) direct: 13.0 s against 13.8 s.  Without pyamg, direct."""
    assert iterative_path(145_480, "auto") and not iterative_path(36_340, "auto")
    assert not iterative_path(145_480, "superlu")
    monkeypatch.setattr(memory, "pyamg_available", lambda: False)
    assert not iterative_path(145_480, "auto")


def test_coarse_levels_take_autos_choice_when_iterative_is_named(monkeypatch):
    """A coarse level only makes a first guess: direct where it fits (faster there)."""
    calls = []
    real = steady.solve_newton

    class Fine(Exception):
        """The requested grid's solve was reached (it is not run)."""

    def spy(model, *args, **kwargs):
        calls.append((model.scene.n, kwargs["linear_backend"]))
        if model.scene.n == 50:
            raise Fine
        return real(model, *args, **kwargs)
    monkeypatch.setattr(steady, "solve_newton", spy)
    with pytest.raises(Fine):
        fm.solve(fm.scene("paper", n=50, linear_solver="iterative"))
    assert calls == [(20, "auto"), (50, "iterative")]


def test_the_iterative_path_keeps_the_full_jacobian(monkeypatch):
    """jacobian='auto' saves LU fill with the compact Jacobian, which costs Newton
    iterations (paper n = 100: 15 against 4); the iterative path has no LU."""
    monkeypatch.setattr(model_module, "AUTO_COMPACT_SIZE", 100)
    assert fm.Model(fm.scene("paper", n=20, linear_solver="superlu")).flow.compact_jacobian
    assert not fm.Model(fm.scene("paper", n=20, linear_solver="iterative")).flow.compact_jacobian


def test_iterative_memory_estimate_matches_the_measured_peaks(monkeypatch):
    """Peaks of paper with linear_solver='iterative', no grid sequencing: 0.219 and 0.294 GB
    at n = 50 and 100; the direct path's n = 100 (0.39 GB) is refused by 0.3 GB, not this."""
    for cells, peak in ((2260, 0.219e9), (9070, 0.294e9)):
        assert memory.estimate_iterative_peak_bytes(cells) == pytest.approx(peak, rel=0.03)
    monkeypatch.setattr(memory, "available_bytes", lambda: 0.3e9)
    fm.Model(fm.scene("paper", n=100, linear_solver="iterative"))
    with pytest.raises(memory.InsufficientMemoryError, match=r"0.19 GB \+ 11 kB x N, the "
                                                              r"iterative path"):
        fm.Model(fm.scene("paper", n=150, linear_solver="iterative"))     # 20,430 cells


def test_a_closed_domain_on_the_iterative_path_is_refused():
    with pytest.raises(fm.ParameterError, match="linear_solver='iterative' cannot solve") as err:
        fm.scene("cavity", n=20, linear_solver="iterative")
    assert "(domain='cavity'): a closed domain's mean-pressure" in str(err.value)
    assert "allowed here: 'auto', 'superlu', 'pardiso'" in str(err.value)


def test_solver_level_refusals_name_the_parameter(monkeypatch):
    with pytest.raises(fm.ParameterError, match="linear_solver='iterative' cannot solve a "
                                                "closed domain"):
        make_strategy("iterative", cells=100, closed=True)
    with pytest.raises(ValueError, match="'iterative' is not a direct solver"):
        DirectSolver(backend="iterative")
    monkeypatch.setattr(memory, "pyamg_available", lambda: False)
    with pytest.raises(fm.ParameterError, match="needs pyamg"):
        make_strategy("iterative", cells=100, closed=False)
    monkeypatch.setattr(memory, "AUTO_ITERATIVE_FRACTION", 1e-9)
    assert isinstance(make_strategy("auto", cells=2000, closed=False), DirectStrategy)


def test_benchmark_smoke():
    """studies/benchmark_iterative.py at n = 20: both paths converge, the RESULT line holds
    the iterative path's counts and the field differences (within FIELD_BOUND)."""
    import re
    import subprocess
    import sys
    from pathlib import Path
    script = Path(__file__).parents[1] / "studies" / "benchmark_iterative.py"
    out = subprocess.run([sys.executable, str(script), "--n", "20"], capture_output=True,
                         text=True, timeout=300, check=True).stdout
    result = dict(re.findall(r"(\w+)=(\S+)", next(line for line in out.splitlines()
                                                 if line.startswith("RESULT"))))
    assert result["n"] == "20" and int(result["it_krylov"]) > 0
    assert all(float(result[f"diff_{f}"]) < FIELD_BOUND for f in ("vx", "vy", "p", "J"))
    assert out.count("converged") == 2
