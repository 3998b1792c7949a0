"""Grid sequencing's bilinear interpolation (solvers/sequencing.bilinear): exact on a
bilinear function, inside the nodes and beyond them (linear extrapolation), and the
same as SciPy's RegularGridInterpolator with linear extrapolation to round-off."""

import numpy as np
from scipy.interpolate import RegularGridInterpolator

from fipymodel.solvers.sequencing import bilinear


def grid_and_points(rng):
    x = np.linspace(-0.5, 0.5, 11) + 0.05          # cell centres, as a grid's
    y = np.linspace(0.0, 1.0, 7)
    px = rng.uniform(x[0] - 0.1, x[-1] + 0.1, 500)   # some beyond the nodes
    py = rng.uniform(y[0] - 0.2, y[-1] + 0.2, 500)
    return x, y, px, py


def test_exact_on_a_bilinear_function_inside_and_beyond_the_nodes():
    """f = a + b x + c y + d x y is reproduced exactly (nodes, interior, extrapolated):
    a wrong weight or a neighbour off by one would miss it by O(h)."""
    rng = np.random.default_rng(0)
    x, y, px, py = grid_and_points(rng)
    f = lambda X, Y: 0.3 - 1.7 * X + 2.1 * Y + 4.3 * X * Y
    X, Y = np.meshgrid(x, y)
    got = bilinear(x, y, f(X, Y), px, py)
    assert ((px < x[0]) | (px > x[-1]) | (py < y[0]) | (py > y[-1])).sum() > 50
    assert np.abs(got - f(px, py)).max() <= 1e-13


def test_agrees_with_scipys_linear_interpolator_on_rough_data():
    rng = np.random.default_rng(1)
    x, y, px, py = grid_and_points(rng)
    values = rng.standard_normal((len(y), len(x)))
    scipy_form = RegularGridInterpolator((y, x), values, bounds_error=False, fill_value=None)
    got = bilinear(x, y, values, px, py)
    assert np.abs(got - scipy_form(np.column_stack([py, px]))).max() <= 1e-13
