"""The parameters of the built-in balances: flow, microinertia, spin and energy.

Each balance class holds its table as ``parameters`` (``FlowBalance.parameters
is FLOW_PARAMETERS``).
"""

from __future__ import annotations

from fipymodel.laws.production import PRODUCTION_LAWS
from fipymodel.laws.viscosity import VISCOSITY_LAWS
from fipymodel.parameter import TEXTS, Parameter, choice, number, switch, used_by

__all__ = ["COMPRESSIBLE_PARAMETERS", "DEFAULT_DENSITY", "ENERGY_PARAMETERS", "FLOW_PARAMETERS", "MICROINERTIA_PARAMETERS", "PE_MIN", "SCHEME",
           "SCHEMES", "SPIN_PARAMETERS", "SPIN_WALLS"]

#: the flow balance (docs/model.md sections 2 and 4) and its viscosity law eta(J) (section 5)
FLOW_PARAMETERS = used_by(
    "flow",
    number("g", float, 0.907, 0.0, 1e3, "gravity, acting in -y"),
    number("p0", float, 0.0, 0.0, 1e3, "pressure on the inlet (outlet: 0)"),
    switch("inertia", True, "include (v . grad) v (false: Stokes)"),
    choice("domain", ("crusher", "cavity"), "crusher",
           "crusher: inlet p0 on top, outlet p = 0 at the bottom; cavity: closed box, "
           "lid moving +x"),
    choice("viscosity", tuple(VISCOSITY_LAWS), "exponential",
           "viscosity law eta(J): a built-in name or an expression in J and the parameters",
           callable_ok=True, expression_ok=True),
    number("eta0", float, 0.01, 0.0, 1e6, "minimum viscosity (coarse grains)", low_open=True),
    number("eta_star", float, 0.1, 0.0, 1e9,
           "maximum viscosity (ground, J = 1); not in the paper: chosen by the calibration "
           "study studies/calibrate_viscosity.py", low_open=True),
    number("lam", float, 0.125, 0.0, 1e2,
           "lambda of the viscosity law: decay rate (exponential) or J-width "
           "(exponential-width)"),
    Parameter("inlet_velocity", TEXTS, None, optional=True,
              doc="[vx, vy] prescribed on the inlet (expressions in x, y and the parameters) "
                  "instead of its pressure p0: a feeder"),
    Parameter("outlet_velocity", TEXTS, None, optional=True,
              doc="[vx, vy] prescribed on the outlet instead of its pressure p = 0 (both cuts "
                  "prescribed: the pressure is fixed by its zero mean)"),
    number("feed_rate", float, None, 0.0, 1e6,
           "volume flow into the inlet (per length of depth, or the full turn of an "
           "axisymmetric section), instead of inlet_velocity", low_open=True, optional=True),
    choice("feed_profile", ("uniform", "parabolic"), "uniform",
           "the inlet's velocity profile for feed_rate: uniform, or parabolic in x (zero at "
           "the inlet's edge, the largest on the axis)"))

#: convection schemes of the J equation (``scheme``)
SCHEMES = ("upwind", "tvd")
#: the scheme parameter, which the balance checks its ``scheme`` with
SCHEME = choice("scheme", SCHEMES, "upwind", "convection scheme of the J equation",
                used_by="microinertia")
#: the microinertia balance, the J equation (docs/model.md section 2)
MICROINERTIA_PARAMETERS = used_by(
    "microinertia",
    choice("grinding", tuple(PRODUCTION_LAWS) + ("none",), "compression-only",
           "production law chi of J ('none': no J equation): a built-in name or an "
           "expression in J, p and the parameters", callable_ok=True, expression_ok=True),
    number("alpha", float, 1.575, 0.0, 1e8, "grinding rate in chi = -alpha p (J - 1)"),
    number("J0", float, 20.0, 1.0, 1e8, "microinertia of the inflowing grains (J* = 1)"),
    SCHEME)

#: wall conditions of omega (``spin_walls``)
SPIN_WALLS = ("zero", "half-vorticity")
#: the spin balance (micropolar medium)
SPIN_PARAMETERS = used_by(
    "spin",
    number("kappa", float, 0.0, 0.0, 1e6,
           "vortex viscosity (0: no micro-rotation coupling, spin balance left out)"),
    number("gamma", float, 0.0, 0.0, 1e6,
           "spin-gradient viscosity (required > 0 when kappa > 0)"),
    number("s", float, 0.0, 0.0, 1e6,
           "spin inertia factor J*/H^2 (squared radius of gyration over H^2)"),
    choice("spin_walls", SPIN_WALLS, "zero",
           "omega on the walls: zero (strict adherence) or half-vorticity (curl(v)/2)"),
    choice("spin_inlet", ("zero", "zero-gradient"), "zero",
           "omega on the inlet: zero (fresh grains without spin) or zero-gradient "
           "(fully developed inflow)"))

#: the least Peclet number: below it conduction 1/Pe swamps every other term (1e-308 overflowed)
PE_MIN = 1e-6
#: the energy balance
ENERGY_PARAMETERS = used_by(
    "energy",
    switch("energy", False, "solve the energy balance (temperature rise T)"),
    number("Pe", float, 100.0, PE_MIN, 1e9, "Peclet number (convection over conduction; "
           "the conduction coefficient 1/Pe must stay finite)"),
    number("Ec", float, 1.0, 0.0, 1e9, "Eckert number (dissipation heating)"),
    number("beta", float, 0.0, 0.0, 1e3,
           "thermal thinning of the viscosity, eta(J, T) = eta(J) exp(-beta T) (0: one-way)"),
    choice("thermal_inlet", ("fixed", "zero-gradient"), "fixed",
           "T on the inlet: fixed (T = 0, the inflow temperature) or zero-gradient "
           "(fully developed inflow)"),
    choice("thermal_walls", ("isothermal", "adiabatic"), "isothermal",
           "T on the walls: isothermal (T = 0) or adiabatic (no heat flux)"),
    choice("thermal_scheme", ("upwind", "tvd"), "upwind", "convection scheme of T"))

#: the default density law of a compressible medium (docs/model.md section 15)
DEFAULT_DENSITY = "exp(p/K)*(1+delta*(J0-J)/(J0-1))"
#: a compressible medium: its density law and the bulk viscosity
COMPRESSIBLE_PARAMETERS = used_by(
    "compressible",
    switch("compressible", False, "a compressible medium: the density from the law "
           "`density`, the mass balance d rho/dt + div(rho v) = 0"),
    choice("density", (DEFAULT_DENSITY,), DEFAULT_DENSITY,
           "the bulk density rho(p, J) relative to the feed's: the default law or an "
           "expression in p, J and the parameters", expression_ok=True),
    number("K", float, 10.0, 0.0, 1e12, "compaction modulus of the default density law "
           "(K -> inf: no compaction under pressure)", low_open=True),
    number("delta", float, 0.1, 0.0, 10.0, "packing gain of the default density law: the "
           "relative rise of rho when the grains are ground from J0 to 1"),
    number("zeta", float, 0.0, 0.0, 1e6, "bulk viscosity (zeta - 2 eta / 3) div v"),
    choice("face_density", ("central", "upwind"), "central",
           "the density on the faces of the mass fluxes: central (the mean of the two cells, "
           "second order) or upwind (the upwind cell's, first order)"))

