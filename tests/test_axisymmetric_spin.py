"""The spin balance on axisymmetric sections (docs/model.md sections 9 and 13).

1. Eringen's micropolar pipe (fipymodel.verification.exact_micropolar_pipe): scene
   channel-micropolar with geometry = "axisymmetric" (radius L = 0.5, eta0 = kappa = 1,
   gamma = 1/24: N R = 3, omega = 0 on the wall, zero-gradient inlet).  Measured (max
   errors relative to max |exact|, L2 relative at the cell centres):

       n    vz max     vz L2      omega max  omega L2   outflow rate
       10   6.559e-3   7.445e-3   8.493e-2   6.742e-2   +2.950 %
       20   1.621e-3   1.805e-3   2.701e-2   1.795e-2   +0.728 %
       40   4.049e-4   4.474e-4   7.610e-3   4.566e-3   +0.181 %
       80   1.013e-4   1.116e-4   2.017e-3   1.147e-3   +0.045 %   (measured once)

   Orders from pair to pair: vz 2.02, 2.00, 2.00 (max), outflow 2.02, 2.01, 2.00, omega
   L2 1.91, 1.97, 1.99, omega max 1.65, 1.83, 1.92 (least squares over n = 10-40: 2.01,
   2.01, 1.94, 1.74).  omega's largest error sits in the wall column at every n (scaled by
   n^2 it is 10.8 at n = 20, 12.2 at 40: second order approached from below, the spin
   layer 1/N = 0.17 being 1.7, 3.3, 6.7 cells wide), as in the plane channel
   (tests/test_spin.py; there omega max 8.19e-2, 2.78e-2, 8.03e-3, 2.15e-3 at n = 10-80,
   orders 1.56, 1.79, 1.90, also in the wall column).  vz's error is nearly an offset of
   the profile, largest on the axis.  v_r is below 3e-17 and omega independent of z to
   6e-17: fully developed.  With half-vorticity walls (omega = curl(v)/2 on the wall) the
   exact solution is Hagen-Poiseuille with eta + kappa/2 and omega = S r / (4 (eta +
   kappa/2)) = curl(v)/2: max errors vz 1.456e-2, 3.691e-3, 9.270e-4, omega 1.620e-2,
   3.754e-3, 9.163e-4 at n = 10, 20, 40 (orders 1.98, 1.99 and 2.11, 2.03), outflow
   +4.21, +1.06, +0.26 % (not round-off as in the plane channel: the discrete
   cylindrical v_z of a parabola is second order, as in the plain pipe, and omega
   follows its curl).

2. A manufactured solution on the funnel's half section
   (fipymodel.verification.manufactured_axisymmetric_spin): closed box, eta = J
   prescribed (transpose term, hoop factor 2), kappa = 1, gamma = 0.1, s = 0, exact
   velocity and omega on every exterior face.  Measured (relative L2 at the cell centres):

       n    velocity   omega      pressure (mean-free)
       10   1.290e-2   1.115e-2   1.149
       20   3.330e-3   2.678e-3   3.050e-1
       40   8.420e-4   6.630e-4   8.313e-2
       80   2.113e-4   1.653e-4   2.365e-2   (measured once)

   orders 1.95, 1.98, 1.99 (velocity), 2.06, 2.01, 2.00 (omega), 1.91, 1.88, 1.81
   (pressure).  Wrong models are caught, at n = 40 against 8.42e-4, 6.63e-4, 8.31e-2:

       without gamma omega / r^2 in the spin rows: omega 0.619 (930x), velocity 6.16e-3
           (7.3x), not converging (omega 0.569, 0.608, 0.619 at n = 10, 20, 40)
       without kappa v_r / r^2 in the hoop diagonal: velocity 8.66e-3 (10x), omega
           1.25e-2 (19x), pressure 4.50 (54x)
       rot omega's radial part as d omega/dr, not (1/r) d(r omega)/dr: pressure 1.33
           (16x; 0.85, 1.18, 1.33 at n = 10-40), velocity 1.37e-3 (1.6x, order 1.46 over
           20 -> 40), omega 1.66e-3 (2.5x, order 1.07)
       the couple derived without gamma omega / r^2 (right model, wrong forcing): omega
           0.199 (300x), velocity 2.90e-3 (3.4x)
"""

import numpy as np
import pytest

import fipymodel as fm
from conftest import observed_order
from fipymodel.verification.exact_micropolar_pipe import (micropolar_pipe,
                                                          micropolar_pipe_flow_rate,
                                                          micropolar_pipe_residuals,
                                                          spin_number)
from fipymodel.verification.manufactured_axisymmetric_spin import axisymmetric_spin_errors

NS = (10, 20, 40)


# -- the exact pipe solution ----------------------------------------------------------------

def test_the_exact_pipe_solves_its_equations():
    """sympy: both ODEs, the wall and axis conditions and the flow-rate formula (measured:
    momentum 1.9e-31, spin 1.6e-32 at 30 digits, the wall and the axis exactly 0, the flow
    rate's closed form against sympy's integral 2.6e-16)."""
    res = micropolar_pipe_residuals()
    assert res["momentum"] < 1e-25 and res["spin"] < 1e-25
    assert res["wall"] == 0.0 and res["axis_omega"] == 0.0
    assert res["flow_rate"] < 1e-13


def test_the_numpy_formulas_solve_the_equations():
    """The scipy implementation itself, by central differences (h = 1e-4: residuals of
    order h^2) and quadrature; kappa -> 0 gives Hagen-Poiseuille."""
    from scipy.integrate import quad
    S, eta, kappa, gamma, R = 0.907, 1.3, 0.7, 0.02, 0.5
    args = dict(S=S, eta=eta, kappa=kappa, gamma=gamma, R=R)
    r, d = np.linspace(0.05, 0.45, 9), 1e-4
    (v0, w0), (vp, wp), (vm, wm) = (micropolar_pipe(r + s, **args) for s in (0, d, -d))
    v1, v2 = (vp - vm) / (2 * d), (vp - 2 * v0 + vm) / d ** 2
    w1, w2 = (wp - wm) / (2 * d), (wp - 2 * w0 + wm) / d ** 2
    momentum = (eta + kappa) * (v2 + v1 / r) - kappa * (w1 + w0 / r) - S
    spin = gamma * (w2 + w1 / r - w0 / r ** 2) + kappa * (v1 - 2 * w0)
    assert np.abs(momentum).max() < 1e-5 * S and np.abs(spin).max() < 1e-5 * S
    assert np.abs(micropolar_pipe(R, **args)).max() < 1e-15
    assert micropolar_pipe(0.0, **args)[1] == 0.0
    Q = -2 * np.pi * quad(lambda s: micropolar_pipe(s, **args)[0] * s, 0, R)[0]
    assert micropolar_pipe_flow_rate(**args) == pytest.approx(Q, rel=1e-12)
    weak = dict(args, kappa=1e-9)
    hagen = -S * (R ** 2 - r ** 2) / (4 * eta)
    assert np.abs(micropolar_pipe(r, **weak)[0] - hagen).max() < 1e-8 * np.abs(hagen).max()
    assert micropolar_pipe_flow_rate(**weak) == pytest.approx(np.pi * S * R ** 4 / (8 * eta),
                                                              rel=1e-8)


def pipe_errors(n):
    """The axisymmetric channel-micropolar scene against the exact pipe."""
    sc = fm.scene("pipe-micropolar", n=n)
    ds = fm.solve(sc, progress=False)
    assert ds.attrs["converged"] == 1
    S = sc.g + sc.p0 / sc.H
    r, _ = np.meshgrid(ds.x, ds.y)
    exact = micropolar_pipe(r, S=S, eta=sc.eta0, kappa=sc.kappa, gamma=sc.gamma, R=sc.L)
    out = {"N R": spin_number(eta=sc.eta0, kappa=sc.kappa, gamma=sc.gamma) * sc.L}
    for name, e in zip(("vy", "omega"), exact):
        diff = ds[name].values - e
        out[name + "_max"] = float(np.nanmax(np.abs(diff)) / np.nanmax(np.abs(e)))
        out[name + "_L2"] = float(np.sqrt(np.nansum(diff ** 2) / np.nansum(e ** 2)))
        out[name + "_worst_column"] = int(np.unravel_index(np.nanargmax(np.abs(diff)),
                                                           diff.shape)[1])
    Q = micropolar_pipe_flow_rate(S=S, eta=sc.eta0, kappa=sc.kappa, gamma=sc.gamma, R=sc.L)
    out["outflow"] = float(fm.outlet(ds)["outflow_rate"]) / Q - 1
    out["vx"] = float(np.nanmax(np.abs(ds["vx"].values)))
    omega = ds["omega"].values
    out["omega_along_z"] = float(np.nanmax(np.abs(omega - omega[0])) / np.nanmax(np.abs(omega)))
    out["columns"] = ds.sizes["x"]
    return out


@pytest.fixture(scope="module")
def pipe():
    return [pipe_errors(n) for n in NS]


def test_the_micropolar_pipe_is_second_order(pipe):
    """Bounds: orders 0.1 below the measured fits (vz 2.01, 2.01; outflow 2.01; omega L2
    1.94), the n = 40 errors 25 % above the measured ones."""
    assert pipe[0]["N R"] == pytest.approx(3.0)
    errors = {k: [e[k] for e in pipe] for k in pipe[0]}
    assert observed_order(NS, errors["vy_max"]) >= 1.9
    assert observed_order(NS, errors["vy_L2"]) >= 1.9
    assert observed_order(NS, errors["omega_L2"]) >= 1.85
    assert observed_order(NS, np.abs(errors["outflow"])) >= 1.9
    bounds = {"vy_max": 5.1e-4, "vy_L2": 5.6e-4, "omega_max": 9.5e-3, "omega_L2": 5.7e-3}
    for key, bound in bounds.items():
        assert errors[key][-1] < bound, key
    assert 0 < errors["outflow"][-1] < 2.3e-3
    for e in pipe:                                # fully developed, no radial flow
        assert e["vx"] < 1e-14 and e["omega_along_z"] < 1e-12


def test_omega_max_error_sits_in_the_wall_column(pipe):
    """omega's largest error is in the wall cells, as in the plane channel: its order
    rises towards 2 (measured 1.65, 1.83; fit 1.74), the scaled error n^2 e levels off
    (8.5, 10.8, 12.2 at n = 10, 20, 40)."""
    e = [p["omega_max"] for p in pipe]
    assert all(p["omega_worst_column"] == p["columns"] - 1 for p in pipe)
    assert observed_order(NS, e) >= 1.6
    assert np.log2(e[1] / e[2]) >= 1.75 and np.log2(e[1] / e[2]) > np.log2(e[0] / e[1])
    scaled = [err * n ** 2 for err, n in zip(e, NS)]
    assert scaled[2] / scaled[1] < 1.2


def test_half_vorticity_walls_give_hagen_poiseuille_with_eta_plus_half_kappa():
    """gamma (omega'' + omega'/r - omega/r^2) = 0 for omega = v_z'/2 = S r / (4 eta'),
    eta' = eta + kappa/2, and (eta + kappa) (1/r)(r v_z')' - kappa (1/r)(r omega)' =
    eta' (1/r)(r v_z')' = S.  Bounds: order 1.9 (measured fits 1.99, 2.07), n = 40 errors
    25 % above the measured ones."""
    errors, rates = [], []
    for n in NS:
        sc = fm.scene("pipe-micropolar", n=n,
                      spin_walls="half-vorticity")
        ds = fm.solve(sc, progress=False)
        assert ds.attrs["converged"] == 1
        S, eta = sc.g + sc.p0 / sc.H, sc.eta0 + sc.kappa / 2
        r, _ = np.meshgrid(ds.x, ds.y)
        vz, omega = -S * (sc.L ** 2 - r ** 2) / (4 * eta), S * r / (4 * eta)
        errors.append([float(np.nanmax(np.abs(ds[k].values - e)) / np.abs(e).max())
                       for k, e in (("vy", vz), ("omega", omega))])
        rates.append(float(fm.outlet(ds)["outflow_rate"]) / (np.pi * S * sc.L ** 4 / (8 * eta))
                     - 1)
    errors = np.array(errors)
    assert observed_order(NS, errors[:, 0]) >= 1.9 and observed_order(NS, errors[:, 1]) >= 1.9
    assert errors[-1, 0] < 1.16e-3 and errors[-1, 1] < 1.15e-3
    assert observed_order(NS, rates) >= 1.9 and 0 < rates[-1] < 3.3e-3


# -- the manufactured solution ----------------------------------------------------------------

def converged(errors: dict) -> dict:
    assert errors["reason"] == "converged"
    assert errors["spin"] and errors["axisymmetric"] and errors["closed"]
    assert errors["variable_viscosity"] and errors["hoop_factor"] == 2.0
    assert max(errors["residuals"].values()) < 1e-8
    return errors


@pytest.fixture(scope="module")
def manufactured():
    return [converged(axisymmetric_spin_errors(n)) for n in NS]


def test_manufactured_velocity_and_omega_second_order(manufactured):
    """Bounds: orders 0.15 below the measured fits (velocity 1.97, omega 2.04, pressure
    1.89) and the n = 40 errors 25 % above the measured ones."""
    ev, eo, ep = ([e[k] for e in manufactured] for k in ("velocity", "omega", "pressure"))
    assert observed_order(NS, ev) >= 1.8
    assert observed_order(NS, eo) >= 1.85
    assert observed_order(NS, ep) >= 1.7
    assert ev[-1] < 1.05e-3 and eo[-1] < 8.3e-4 and ep[-1] < 0.104


@pytest.mark.parametrize("options, field, bound, factor", [
    # the spin rows without gamma V omega / r^2: omega measured 0.608, 0.619 (n = 20, 40)
    (dict(mutation="no-omega-over-r2"), "omega", 0.3, 100),
    # the hoop diagonal without kappa V / r^2: pressure measured 4.24, 4.50
    (dict(mutation="no-kappa-hoop"), "pressure", 1.0, 10),
    # rot omega's radial part d omega/dr: pressure measured 1.18, 1.33
    (dict(mutation="rot-gradient"), "pressure", 0.5, 5),
    # the couple m derived without gamma omega / r^2: omega measured 0.203, 0.199
    (dict(spin_hoop_couple=False), "omega", 0.1, 100),
])
def test_a_wrong_axisymmetric_spin_term_is_caught(manufactured, options, field, bound, factor):
    """A wrong model (its matrices changed after assembly; the package untouched) or a
    wrong forcing gives an error that does not converge: above ``bound`` at n = 20 and 40,
    ``factor`` times the right model's at n = 40."""
    wrong = [converged(axisymmetric_spin_errors(n, **options)) for n in NS[1:]]
    assert min(e[field] for e in wrong) > bound
    assert wrong[-1][field] > factor * manufactured[-1][field]
    assert wrong[-1]["velocity"] > 1.4 * manufactured[-1]["velocity"]   # measured 1.6x-10x
