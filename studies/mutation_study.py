"""Mutation study: do the tests bite?  Plant one plausible bug at a time, run the tests.

Command (from the repository root, in the project's venv)::

    python studies/mutation_study.py --list          # the mutants, and whether each
                                                     # original text occurs exactly once
    python studies/mutation_study.py --quick         # the first 5 mutants
    python studies/mutation_study.py --only rc-double,transient-half
    python studies/mutation_study.py                 # every mutant (see the timing below)

What it does: :data:`MUTANTS` is a curated list of single plausible bugs, one
dict each: ``id``, ``file`` (under the repository), ``original`` (a text that
must occur exactly once in that file: checked before anything runs, and
reported by ``--list``), ``replacement``, ``breaks`` (what the bug gets wrong)
and ``tests`` (the test files to run against it).  The script copies the
repository to a temporary folder with :func:`shutil.copytree` (leaving out
``.git``, ``.venv``, ``studies/output`` and caches: no ``git worktree``, the
git repository is shared), then for each mutant restores the pristine file,
writes the mutated one, and runs

    python -m pytest -x -q -p no:cacheprovider <its test files>

in the copy with ``PYTHONPATH=<copy>``.  The venv has the original work tree
installed editable, so before the first mutant a one-line import check
(``import fipymodel; print(fipymodel.__file__)``) must name the copy's
package, or the study stops.  The consistency files (:data:`CONSISTENCY`: the stored
regression set) run only when the other test files let the mutant survive.  A mutant
is ``killed`` when pytest fails on a check of physics or accuracy (the first failing
test id is reported), ``killed (consistency only)`` when only the consistency files
fail, ``survived`` when every test passes, and
``error`` when pytest could not run (collection error, timeout).  The
markdown table goes to ``studies/output/mutation.md`` and to stdout.

Test files marked ``slow`` tests are skipped (pytest without ``--runslow``), so
a mutant caught only by a slow test survives here: that is the point.

Timing: on the shared 2-core machine (another engineer's test run alongside)
the ``--quick`` run took 1663 s (28 min: 34 to 672 s a mutant; a mutant runs its
test files until the first failure, a survivor runs all of them), so the full
list of 58 takes some 4 to 6 hours: run it in the background with its output to
a log (``nohup python studies/mutation_study.py > mutation.log 2>&1 &``) and
poll the log.  The header of ``studies/output/mutation.md`` names the run.

Equivalent mutants (no test can kill them) are kept out of the list; the ones
found are named in comments beside the geometry mutants.  ``J-growth-sign`` is
equivalent on scenes of the default compression-only law (its d chi/dJ <= 0, so
the growth part is 0); a law with d chi/dJ > 0 kills it (measured:
test_grinding's wrong-sign user law, 293 s).  ``--only
continuity-jacobian-half,J-growth-sign,fold-at-first-narrow-bracket`` (540 s):
all three killed, the first and last by tests/test_checks_that_bite.py.
"""

from __future__ import annotations

import argparse
import os
import re
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
OUTPUT = ROOT / "studies" / "output" / "mutation.md"
#: per mutant, seconds before its pytest run counts as an error
TIMEOUT = 1200

BITE = "tests/test_checks_that_bite.py"
FLOW = ["tests/test_flow.py", "tests/test_mms.py", BITE]
GRIND = ["tests/test_grinding.py", BITE]
SPIN = ["tests/test_spin.py", "tests/test_spin_mms.py", "tests/test_spin_energy_mms.py",
        "tests/test_regression.py"]
ENERGY = ["tests/test_energy.py", "tests/test_energy_mms.py", "tests/test_spin_energy_mms.py",
          "tests/test_regression.py"]
SHAPES = ["tests/test_shapes.py", BITE]
DERIVED = ["tests/test_derived.py", "tests/test_energy.py"]


def _m(id, file, original, replacement, breaks, tests):
    return {"id": id, "file": file, "original": original, "replacement": replacement,
            "breaks": breaks, "tests": list(tests)}


FD = "fipymodel/balances/flow_discretization.py"
FB = "fipymodel/balances/flow.py"
MI = "fipymodel/balances/microinertia.py"
ST = "fipymodel/balances/scalar_transport.py"
SP = "fipymodel/balances/spin.py"
EN = "fipymodel/balances/energy.py"
OPS = "fipymodel/fv/operators.py"

#: the mutants; the first five are ``--quick``
MUTANTS = [
    # -- the five the audit named as (near-)survivors --------------------------------
    _m("rc-double", FD, "s = D_face * self.ops.areas", "s = 2 * D_face * self.ops.areas",
       "Rhie-Chow coefficient doubled (pressure smoothing twice as strong)", FLOW),
    _m("transient-half", FD, "vdt = ops.volumes / dt", "vdt = ops.volumes / (2 * dt)",
       "momentum transient term halved, V/(2 dt)", ["tests/test_transient.py", BITE]),
    _m("compression-only-tension", "fipymodel/laws/production.py",
       '"compression-only": "-alpha*Max(p, 0)*(J - 1)"', '"compression-only": "-alpha*p*(J - 1)"',
       "default grinding law grinds under tension too (Max(p, 0) -> p)", GRIND),
    _m("continuity-jacobian-half", FB, '("p", FLUX): ops.S / h}', '("p", FLUX): ops.S / (2 * h)}',
       "continuity rows' flux block of the Newton Jacobian halved", FLOW),
    _m("transpose-never-assembled", FB,
       "self.disc.residuals(state, mom, eta_face, self.transpose_term)",
       "self.disc.residuals(state, mom, eta_face, False)",
       "div(eta grad v^T) left out of the momentum residual (kept in the Jacobian)",
       ["tests/test_mms.py", BITE, "tests/test_spin_energy_mms.py", "tests/test_derived.py",
        "tests/test_regression.py"]),
    _m("transpose-model-never", "fipymodel/model.py",
       "transpose_term = varies or medium is not None",
       "transpose_term = False",
       "the model never asks for div(eta grad v^T), even when eta varies",
       ["tests/test_spin_energy_mms.py", "tests/test_power_balance.py"]),
    # -- flow --------------------------------------------------------------------------
    _m("gravity-sign", FD, "(self.body_force[1] - self.g *", "(self.body_force[1] + self.g *",
       "gravity acts upwards", FLOW),
    _m("pressure-gradient-sign", FD, 'rx = Ax @ state["vx"] - mom.bx + Gx(state["p"])',
       'rx = Ax @ state["vx"] - mom.bx - Gx(state["p"])',
       "x-momentum pushed up the pressure gradient", FLOW),
    _m("rc-D-on-walls", FD, "return self.ops.interpolate_cell_field(d_cell) * self.not_wall",
       "return self.ops.interpolate_cell_field(d_cell)",
       "Rhie-Chow pressure correction leaks through walls (D_f != 0 there)", FLOW),
    _m("rc-D-squared", FD, "d_cell = self.ops.volumes / a_p", "d_cell = self.ops.volumes / a_p ** 2",
       "Rhie-Chow D = V / a_P^2 (wrong dimensions)", FLOW),
    _m("transpose-wrong-normal", FD,
       "W = ops.S @ sp.diags(eta_face * ops.areas * ops.normals[j])",
       "W = ops.S @ sp.diags(eta_face * ops.areas * ops.normals[i])",
       "transpose stress term with n_i instead of n_j", ["tests/test_mms.py", BITE]),
    _m("eta-face-upwind", FB, "return self.disc.ops.interpolate_cell_field(eta)",
       "return eta[self.disc.ops.id0]",
       "face viscosity from the first cell, not the average (first order)",
       ["tests/test_mms.py", "tests/test_regression.py"]),
    _m("viscous-jacobian-half", FB,
       "dx, dy = (-(ops.S @ sp.diags(ops.areas * s) @ interp @ deta) for s in stress)",
       "dx, dy = (-0.5 * (ops.S @ sp.diags(ops.areas * s) @ interp @ deta) for s in stress)",
       "d(momentum)/dJ through eta halved in the Jacobian", ["tests/test_grinding.py",
                                                             "tests/test_inexact_newton.py", BITE]),
    _m("convection-jacobian-missing", FB, "        if disc.inertia:\n",
       "        if False:\n", "the convection flux blocks dropped from the Newton Jacobian",
       ["tests/test_flow.py", "tests/test_grinding.py", BITE]),
    # -- face operators and boundary conditions -------------------------------------
    _m("wall-p-extrapolation", OPS,
       "np.concatenate([0.5 * np.ones(ok.sum()), -0.5 * np.ones(ok.sum())])",
       "np.concatenate([1.0 * np.ones(ok.sum()), -1.0 * np.ones(ok.sum())])",
       "wall pressure extrapolated as 2 p_P - p_Q (second difference, not linear)",
       ["tests/test_flow.py", "tests/test_derived.py", "tests/test_power_balance.py"]),
    _m("wall-gradient-half-distance", OPS, "inv = np.where(on, 1.0 / self.dist, 0.0)",
       "inv = np.where(on, 2.0 / self.dist, 0.0)",
       "one-sided wall (and open) gradients over half the centre-face distance", FLOW),
    _m("open-pressure-dropped", OPS, "return Affine(M.tocsr(), np.where(self.open, open_value, 0.0))",
       "return Affine(M.tocsr(), np.zeros(self.nf))",
       "the inlet pressure p0 never reaches the pressure face values",
       ["tests/test_flow.py", BITE]),
    _m("upwind-is-downwind", OPS, "up = np.where(flux >= 0, phi[self.id0], phi[id1])",
       "up = np.where(flux < 0, phi[self.id0], phi[id1])",
       "upwind face values of the Jacobians taken downstream", GRIND),
    _m("gauss-gradient-area", OPS,
       "W = sp.diags(1.0 / self.volumes) @ self.S @ sp.diags(self.areas * self.normals[axis])",
       "W = sp.diags(1.0 / self.volumes) @ self.S @ sp.diags(self.normals[axis])",
       "Gauss cell gradient without the face areas", ["tests/test_fvops.py", "tests/test_flow.py"]),
    # -- microinertia ------------------------------------------------------------------
    _m("J-inlet-value", MI, "var.constrain(self.J0, where=", "var.constrain(1.0, where=",
       "J = 1 instead of J0 on the inlet", GRIND),
    _m("J-growth-sign", ST, "dR_dc = (A - sp.diags(ops.volumes * growth)) if growth.any() else A",
       "dR_dc = (A + sp.diags(ops.volumes * growth)) if growth.any() else A",
       "Jacobian's increasing part of the source slope with the wrong sign", GRIND),
    _m("J-dchi-dp-sign", MI, 'return SourceRates(s, c, growth, {"p": self.law.dchi_dp(J, p)})',
       'return SourceRates(s, c, growth, {"p": -self.law.dchi_dp(J, p)})',
       "d R_J / d p with the wrong sign in the Jacobian", GRIND),
    _m("J-flux-jacobian-half", ST, "(flux_rows @ ops.S @ sp.diags(upwind)).tocsr()",
       "(flux_rows @ ops.S @ sp.diags(upwind / 2)).tocsr()",
       "transported rows' flux block of the Jacobian halved", GRIND),
    _m("J-transient-half", ST, "A = A + sp.diags(ops.volumes / ctx.dt)",
       "A = A + sp.diags(ops.volumes / (2 * ctx.dt))", "dc/dt halved (J and declared fields)",
       ["tests/test_transient.py", "tests/test_declared_fields.py"]),
    # -- laws ------------------------------------------------------------------------------
    _m("literal-sign", "fipymodel/laws/production.py", '"literal": "-alpha*p*(J - 1)"',
       '"literal": "alpha*p*(J - 1)"', "literal law grinds under tension, not compression",
       GRIND),
    _m("law-split-constant", "fipymodel/laws/production.py",
       "return s, chi + s * J, np.maximum(slope, 0.0)",
       "return s, chi - s * J, np.maximum(slope, 0.0)",
       "linearisation chi ~ -s J + c with c = chi - s J (wrong fixed point)", GRIND),
    _m("viscosity-no-J-star", "fipymodel/laws/viscosity.py",
       '"exponential": "eta0 + (eta_star - eta0)*exp(-lam*(J - 1))"',
       '"exponential": "eta0 + (eta_star - eta0)*exp(-lam*J)"',
       "exponential viscosity law without J* = 1", ["tests/test_viscosity.py",
                                                    "tests/test_regression.py"]),
    _m("viscosity-callable-derivative", "fipymodel/laws/viscosity.py",
       "return (self(J + eps) - self(J - eps)) / (2 * eps)",
       "return (self(J + eps) - self(J - eps)) / eps",
       "a callable law's d eta / dJ doubled", ["tests/test_viscosity.py",
                                               "tests/test_grinding.py"]),
    _m("viscosity-temperature-sign", "fipymodel/laws/viscosity.py",
       'return f"({text})*exp(-beta*T)"', 'return f"({text})*exp(beta*T)"',
       "warming stiffens the medium (exp(+beta T))", ENERGY),
    # -- spin --------------------------------------------------------------------------------
    _m("spin-curl-source-half", SP,
       "return 2 * self.kappa * self.disc.ops.volumes * self.disc.half_vorticity(state)",
       "return self.kappa * self.disc.ops.volumes * self.disc.half_vorticity(state)",
       "spin source kappa curl(v)/2 instead of kappa curl v", SPIN),
    _m("spin-sink-half", SP, "fipy.ImplicitSourceTerm(coeff=2 * self.kappa)",
       "fipy.ImplicitSourceTerm(coeff=self.kappa)", "spin relaxation -kappa omega, not -2 kappa omega",
       SPIN),
    _m("spin-rot-sign", SP, "return self.kappa * gy, -self.kappa * gx",
       "return -self.kappa * gy, self.kappa * gx", "momentum's kappa rot omega with the wrong sign",
       SPIN),
    _m("spin-half-vorticity-wall-sign", SP,
       "Wx = (sp.diags(-0.5 * on * ops.normals[1]) @ gx.M).tocsr()",
       "Wx = (sp.diags(0.5 * on * ops.normals[1]) @ gx.M).tocsr()",
       "half-vorticity wall value with the wrong sign of d vx/dn", SPIN),
    _m("spin-jacobian-curl-sign", SP, "d_vx, d_vy = -k * self.v_dvx_dy, k * self.v_dvy_dx",
       "d_vx, d_vy = k * self.v_dvx_dy, k * self.v_dvy_dx",
       "d(spin)/d vx with the wrong sign in the Jacobian",
       SPIN),
    _m("spin-vortex-viscosity-half", FB,
       "return eta_face if self.spin is None else eta_face + self.spin.kappa",
       "return eta_face if self.spin is None else eta_face + 0.5 * self.spin.kappa",
       "momentum's kappa lap v halved", SPIN),
    # -- energy ------------------------------------------------------------------------------
    _m("energy-conduction-Pe", EN, "fipy.DiffusionTerm(coeff=1.0 / self.Pe)",
       "fipy.DiffusionTerm(coeff=self.Pe)", "conduction Pe lap T instead of lap T / Pe", ENERGY),
    _m("energy-transient-old-half", ST, "b = b + ops.volumes / ctx.dt * old",
       "b = b + ops.volumes / (2 * ctx.dt) * old",
       "the old-time term of T's (and every transported scalar's) transient halved",
       ENERGY + ["tests/test_transient.py"]),
    _m("dissipation-factor", "fipymodel/balances/dissipation.py",
       'phi = (2 * eta + self.kappa) * parts["strain"]', 'phi = (eta + self.kappa) * parts["strain"]',
       "Phi = eta D:D instead of 2 eta D:D", ENERGY + ["tests/test_power_balance.py"]),
    _m("dissipation-shear", "fipymodel/balances/dissipation.py",
       "strain = ux ** 2 + wy ** 2 + 0.5 * (uy + wx) ** 2",
       "strain = ux ** 2 + wy ** 2 + (uy + wx) ** 2", "D:D with the shear counted twice",
       ENERGY + ["tests/test_power_balance.py"]),
    _m("energy-eta-jacobian-sign", EN, 'out[name] = self.Ec * d["eta"] * deta',
       'out[name] = -self.Ec * d["eta"] * deta', "d(energy)/dT through eta(T) with the wrong sign",
       [BITE] + ENERGY),
    _m("energy-outlet-mean-unweighted", EN, "mean = float(np.sum(F * T_out) / np.sum(F))",
       "mean = float(np.mean(T_out))", "outlet mean T not flux-weighted", ENERGY),
    _m("energy-power-no-volume", EN, '"dissipated_power": float(np.sum(phi * ops.volumes))',
       '"dissipated_power": float(np.sum(phi))', "int Phi dV without dV", ENERGY),
    # -- geometry ----------------------------------------------------------------------------
    _m("polygon-half-open-wrong-end", "fipymodel/geometry/polygon.py",
       "crossings += (spans & (y < yh) & (x < at)).astype(int)",
       "crossings += (spans & (y <= yh) & (x < at)).astype(int)",
       "a polygon's crossing rule closed at both ends in y (a vertex counted twice); "
       "(y > yl) instead would be an equivalent mutant: parity is the same", SHAPES),
    # equivalent mutants, measured and left out: x < at -> x <= at (a point at x = at
    # is within tol, "near", and excluded either way: it survives); the crossing from
    # the upper end, xh + (y - yh) (...) (the same masks as the funnel for every
    # n = 10 .. 400: a rounding difference never crosses the tol = 1e-9 band)
    _m("polygon-edge-tolerance-dropped", "fipymodel/geometry/polygon.py",
       "near |= spans & (np.abs(x - at) <= tol)", "near |= spans & (np.abs(x - at) <= 0.0)",
       "centres on a slanted edge no longer excluded on both sides alike (only exact hits)",
       SHAPES),
    _m("funnel-edge-tolerance", "fipymodel/geometry/shapes.py",
       "return (np.abs(x) < self.half_width(y) - tol) & (y > 0) & (y < self.H)",
       "return (np.abs(x) <= self.half_width(y)) & (y > 0) & (y < self.H)",
       "funnel mask keeps cell centres on the slanted wall", SHAPES),
    _m("wall-angle-degrees", "fipymodel/geometry/shapes.py",
       "H2 = (L - L0) * math.tan(math.radians(wall_angle))", "H2 = (L - L0) * math.tan(wall_angle)",
       "wall angle taken in radians", ["tests/test_shapes.py"]),
    _m("scaling-ratio-inverted", "fipymodel/geometry/shapes.py",
       "product, ratio = alpha * g, H / H1", "product, ratio = alpha * g, H1 / H",
       "scaling check alpha g = H1 / H", ["tests/test_shapes.py"]),
    # -- derived quantities -----------------------------------------------------------------
    _m("outlet-mean-unweighted", "fipymodel/output/derived.py",
       '((F * c).sum("outlet_face", skipna=False) / rate,', '(c.mean("outlet_face"),',
       "fm.outlet's mean J not flux-weighted", ["tests/test_derived.py"]),
    _m("wall-force-sign", "fipymodel/output/derived.py", "on_wall = -t.total[:, walls]",
       "on_wall = t.total[:, walls]", "force of the walls on the medium reported as the "
       "medium's on the walls", ["tests/test_derived.py", "tests/test_power_balance.py"]),
    _m("traction-transpose-index", "fipymodel/balances/traction.py",
       "(grad[i][j] + (grad[j][i] if symmetric else 0.0))",
       "(grad[i][j] + (grad[i][j] if symmetric else 0.0))",
       "traction's eta grad v^T n uses grad v again", ["tests/test_derived.py",
                                                       "tests/test_power_balance.py"]),
    _m("traction-pressure-sign", "fipymodel/balances/traction.py",
       "return -self.pressure * self.normals + self.viscous + self.spin",
       "return self.pressure * self.normals + self.viscous + self.spin",
       "traction with +p n", ["tests/test_derived.py"]),
    _m("measures-bottom-row-wall", "fipymodel/output/measures.py", "    below[0, :] = False\n",
       "", "the outlet row's cells counted as wall cells", ["tests/test_statements.py",
                                                            "tests/test_paper_statements.py"]),
    _m("measures-centreline-even", "fipymodel/output/measures.py",
       "return v[:, nx // 2] if nx % 2 else 0.5 * (v[:, nx // 2 - 1] + v[:, nx // 2])",
       "return v[:, nx // 2]", "centre line of an even grid taken right of the axis",
       ["tests/test_statements.py", "tests/test_paper_statements.py"]),
    # -- stop rules --------------------------------------------------------------------------
    _m("monitor-any-converged", "fipymodel/solvers/convergence.py",
       "converged = all(residuals[k] <= tol", "converged = any(residuals[k] <= tol",
       "converged when one residual is below its tolerance", ["tests/test_convergence.py", BITE]),
    _m("newton-projection-veto-dropped", "fipymodel/solvers/newton.py",
       "if not projected or not veto_projected or system.settled_where_projected(",
       "if True or system.settled_where_projected(",
       "a state reached only by projecting J counts as converged", ["tests/test_grinding.py"]),
    _m("projected-cells-judged-loosely", "fipymodel/solvers/newton_system.py",
       "<= tolerances[equation] * terms[cells]", "<= 1e3 * tolerances[equation] * terms[cells]",
       "projected cells off their equations by 1e3 tolerances count as settled",
       ["tests/test_grinding.py", "tests/test_stability.py"]),
    _m("line-search-accepts-growth", "fipymodel/solvers/newton.py",
       "if max(result[1].residuals.values()) <= merit or first:",
       "if max(result[1].residuals.values()) >= merit or first:",
       "line search keeps a step that makes the residual grow", ["tests/test_grinding.py",
                                                                 "tests/test_convergence.py"]),
    _m("stagnation-inverted", "fipymodel/solvers/convergence.py",
       "if min(worst[1:]) > 0.5 * worst[0]:", "if min(worst[1:]) < 0.5 * worst[0]:",
       "stagnation declared while the residual is still halving", ["tests/test_convergence.py",
                                                                   "tests/test_transient.py"]),
    _m("fold-at-first-narrow-bracket", "fipymodel/solvers/thermal_fold.py",
       "            if _at_fold(path):\n", "            if True:\n",
       "thermal fold declared at the first narrow Ec bracket", [BITE] + ENERGY),
    _m("step-growth-uncapped", "fipymodel/solvers/timestep.py",
       "self.dt = min(self.dt * self.growth, self.dt_max)", "self.dt = self.dt * self.growth",
       "adaptive dt grows past dt_max", ["tests/test_transient.py"]),
]


# -- the copy ------------------------------------------------------------------------------
IGNORED = shutil.ignore_patterns(".git", ".venv", "__pycache__", "*.pyc", ".pytest_cache",
                                 "*.egg-info")


def copy_repository(dest: Path) -> Path:
    """/work/main (this repository) copied to ``dest/repo`` without .git, .venv, studies/output."""
    target = dest / "repo"

    def ignore(folder, names):
        skip = set(IGNORED(folder, names))
        if Path(folder).resolve() == (ROOT / "studies").resolve():
            skip.add("output")
        return skip
    shutil.copytree(ROOT, target, ignore=ignore, symlinks=True)
    return target


def environment(copy: Path) -> dict:
    env = dict(os.environ)
    env["PYTHONPATH"] = str(copy) + os.pathsep + env.get("PYTHONPATH", "")
    env["PYTHONDONTWRITEBYTECODE"] = "1"
    env.setdefault("MPLBACKEND", "Agg")
    return env


def check_import(copy: Path) -> str:
    """The file of the imported fipymodel, which must be the copy's."""
    out = subprocess.run([sys.executable, "-c", "import fipymodel; print(fipymodel.__file__)"],
                         cwd=copy, env=environment(copy), capture_output=True, text=True)
    where = out.stdout.strip()
    if not where or not Path(where).resolve().is_relative_to(copy.resolve()):
        raise SystemExit(f"the copy's fipymodel is not the one imported: got {where!r} "
                         f"({out.stderr.strip()[-300:]})")
    return where


# -- the mutants ------------------------------------------------------------------------------
def occurrences(mutant: dict, root: Path = ROOT) -> int:
    return (root / mutant["file"]).read_text().count(mutant["original"])


def check_unique(mutants) -> list[str]:
    """Problems: an original text absent or not unique, a missing test file, a repeated id."""
    problems, seen = [], set()
    for m in mutants:
        if m["id"] in seen:
            problems.append(f"{m['id']}: id repeated")
        seen.add(m["id"])
        k = occurrences(m)
        if k != 1:
            problems.append(f"{m['id']}: original text occurs {k} times in {m['file']}")
        for t in m["tests"]:
            if not (ROOT / t).exists():
                problems.append(f"{m['id']}: test file {t} does not exist")
    return problems


FAILED = re.compile(r"^(?:FAILED|ERROR) (\S+)", re.M)


#: test files that compare with stored answers or hold the code to itself: a mutant they
#: alone kill is reported as "killed (consistency only)", not as killed by a check of
#: physics or accuracy; they run only after the others let the mutant survive
CONSISTENCY = ("tests/test_regression.py",)


def _pytest(copy: Path, tests: list[str]) -> tuple[int | None, str]:
    """pytest on ``tests`` in the copy, in a process group of its own: a timeout, an
    interrupt or a killed study ends the pytest-xdist workers too (they would go on
    solving, orphaned, for as long as the mutant lets them)."""
    cmd = [sys.executable, "-m", "pytest", "-x", "-q", "-p", "no:cacheprovider", "-rfE", *tests]
    proc = subprocess.Popen(cmd, cwd=copy, env=environment(copy), stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True, start_new_session=True)
    try:
        out, _ = proc.communicate(timeout=TIMEOUT)
        return proc.returncode, out
    except subprocess.TimeoutExpired:
        return None, f"timeout after {TIMEOUT} s"
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()


def _verdict(code: int | None, log: str) -> tuple[str, str]:
    failed = FAILED.search(log or "")
    if code == 0:
        return "survived", ""
    if code == 1 or (code == 2 and failed):
        # pytest-xdist ends a -x run that a failure stopped with "Interrupted" (exit 2)
        return "killed", failed.group(1) if failed else "(see log)"
    return "error", (failed.group(1) if failed
                     else (log.strip().splitlines() or ["?"])[-1][:120])


def run_mutant(copy: Path, mutant: dict, pristine: dict) -> dict:
    """The mutant against its checks of physics and accuracy, then (if it survived them)
    against the consistency files (:data:`CONSISTENCY`)."""
    path = copy / mutant["file"]
    text = pristine[mutant["file"]]
    path.write_text(text.replace(mutant["original"], mutant["replacement"], 1))
    t0 = time.perf_counter()
    physics = [f for f in mutant["tests"] if f not in CONSISTENCY]
    consistency = [f for f in mutant["tests"] if f in CONSISTENCY]
    try:
        code, log = _pytest(copy, physics) if physics else (0, "")
        verdict, by = _verdict(code, log)
        if verdict == "survived" and consistency:
            code, log = _pytest(copy, consistency)
            verdict, by = _verdict(code, log)
            if verdict == "killed":
                verdict = "killed (consistency only)"
    finally:
        path.write_text(text)
    return {"id": mutant["id"], "verdict": verdict, "by": by,
            "seconds": time.perf_counter() - t0,
            "log_tail": "\n".join((log or "").strip().splitlines()[-15:])}


def table(mutants, results, header: str) -> str:
    lines = [header, "", "| id | file | breaks | tests | result | first failing test | s |",
             "|---|---|---|---|---|---|---|"]
    by_id = {m["id"]: m for m in mutants}
    for r in results:
        m = by_id[r["id"]]
        tests = ", ".join(Path(t).name for t in m["tests"])
        lines.append(f"| {r['id']} | {m['file'].removeprefix('fipymodel/')} | {m['breaks']} | "
                     f"{tests} | **{r['verdict']}** | {r['by'] or '-'} | {r['seconds']:.0f} |")
    killed = sum(r["verdict"] == "killed" for r in results)
    consistency = sum(r["verdict"] == "killed (consistency only)" for r in results)
    lines += ["", f"{killed} of {len(results)} killed by a check of physics or accuracy, "
                  f"{consistency} only by a consistency check, "
                  f"{sum(r['verdict'] == 'survived' for r in results)} survived, "
                  f"{sum(r['verdict'] == 'error' for r in results)} errors."]
    return "\n".join(lines) + "\n"


def _terminated(signum, frame):
    """SIGTERM (``kill``) ends the study through its ``finally`` clauses, workers and all."""
    raise SystemExit(f"mutation study stopped by signal {signum}")


def main(argv=None) -> int:
    signal.signal(signal.SIGTERM, _terminated)
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--only", help="comma-separated mutant ids")
    parser.add_argument("--list", action="store_true", help="list the mutants and check them")
    parser.add_argument("--quick", action="store_true", help="only the first 5 mutants")
    parser.add_argument("--out", default=str(OUTPUT), help="the markdown table's file")
    args = parser.parse_args(argv)
    problems = check_unique(MUTANTS)
    if args.list:
        for m in MUTANTS:
            print(f"{m['id']:34s} {m['file']:45s} occurs {occurrences(m)}x  {m['breaks']}")
        print(f"{len(MUTANTS)} mutants; " + ("every original text occurs exactly once in its file"
                                               if not problems else "PROBLEMS:\n  "
                                               + "\n  ".join(problems)))
        return 1 if problems else 0
    if problems:
        print("refusing to run:\n  " + "\n  ".join(problems))
        return 2
    print(f"every original text of the {len(MUTANTS)} mutants occurs exactly once in its file")
    chosen = MUTANTS
    if args.only:
        ids = [s.strip() for s in args.only.split(",") if s.strip()]
        unknown = [i for i in ids if i not in {m["id"] for m in MUTANTS}]
        if unknown:
            print(f"unknown mutant ids: {', '.join(unknown)}")
            return 2
        chosen = [m for m in MUTANTS if m["id"] in ids]
    elif args.quick:
        chosen = MUTANTS[:5]
    t_start = time.perf_counter()
    results = []
    with tempfile.TemporaryDirectory(prefix="fipymodel-mutants-") as tmp:
        copy = copy_repository(Path(tmp))
        print(f"copied the repository to {copy}; fipymodel imported from {check_import(copy)}",
              flush=True)
        pristine = {m["file"]: (copy / m["file"]).read_text() for m in chosen}
        for k, m in enumerate(chosen, 1):
            r = run_mutant(copy, m, pristine)
            results.append(r)
            print(f"[{k}/{len(chosen)}] {m['id']}: {r['verdict']} {r['by']} ({r['seconds']:.0f} s)",
                  flush=True)
            if r["verdict"] == "error":
                print(r["log_tail"], flush=True)
    header = (f"# Mutation study ({len(chosen)} of {len(MUTANTS)} mutants, "
              f"{time.perf_counter() - t_start:.0f} s on {os.cpu_count()} cores, "
              f"{time.strftime('%Y-%m-%d %H:%M')})\n\n`python studies/mutation_study.py"
              + (" --quick" if args.quick else f" --only {args.only}" if args.only else "") + "`")
    text = table(MUTANTS, results, header)
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(text)
    print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
