"""The spin balance (MODEL.md section 9) against Eringen's exact channel solution.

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
    (dict(kappa=1.0, gamma=0.1, solver="simplec"), "steady coupled solver"),
])
def test_bad_spin_input_names_the_parameter(changes, words):
    with pytest.raises(fm.ParameterError, match=words):
        fm.scene("channel", n=10, **changes)


def test_paper_micropolar_flows_less_and_spins_antisymmetrically():
    """kappa = eta0 makes the medium look more viscous (MODEL.md section 9): measured at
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
