import os

# one BLAS thread per test process (set before numpy loads OpenBLAS): the round-off
# of a threaded reduction depends on the thread count, so with it the outcomes
# would depend on the machine's cores (a compressible channel's cold Newton start
# ended in diverged-nan with two threads and wandered to max-iterations with one);
# the default run has a process per core anyway (pytest -n auto)
for _name in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_name, "1")

import matplotlib  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402

matplotlib.use("Agg")
os.environ.setdefault("MPLBACKEND", "Agg")


def pytest_addoption(parser):
    parser.addoption("--runslow", action="store_true", default=False,
                     help="also run the tests marked slow")


def pytest_collection_modifyitems(config, items):
    if config.getoption("--runslow"):
        return
    skip = pytest.mark.skip(reason="slow: run with --runslow")
    for item in items:
        if "slow" in item.keywords:
            item.add_marker(skip)


def observed_order(ns, errors) -> float:
    """Slope of log(error) against log(h) by least squares (h = 1/n)."""
    h = 1.0 / np.asarray(ns, dtype=float)
    return float(np.polyfit(np.log(h), np.log(np.asarray(errors, dtype=float)), 1)[0])


def random_direction(state, system, rng, along=None, e=1e-6):
    """A direction d of the Newton unknowns of ``system`` (random, scaled by each field's
    largest value; zero outside ``along`` when given) and ``shifted(sign)``: the state
    moved by ``sign e d``, for central differences of the residuals.  Returns
    ``(cols, sizes, d, shifted)``."""
    cols, sizes = system.columns()
    d = {c: rng.standard_normal(sizes[c]) * np.abs(state[c]).max()
         * (1.0 if along is None else float(c in along)) for c in cols}

    def shifted(sign):
        out = state.copy()
        for c in cols:
            out[c] = state[c] + sign * e * d[c]
        return out
    return cols, sizes, d, shifted


def rhs_by_name(system) -> dict:
    """The right-hand side -R of a Newton system, by unknown."""
    return system.by_name(system.vector())
