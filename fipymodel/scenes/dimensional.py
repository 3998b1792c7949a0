"""Dimensional inputs: densities, heights and a grain toughness -> the paper's groups.

The scalings of docs/model.md section 2 (paper eq. 2.14), with the hydrostatic
pressure at the bottom of the straight channel ``pc = rho0 G H1``:

    x = X / H,   alpha = alpha0^2 pc H^2 rho0,   g = G / (alpha0^2 pc^2 H),
    eta = Eta / (alpha0 pc H^2 rho0),            p = P / (alpha0^2 pc^2 H^2 rho0)

so that ``alpha g = H / H1`` holds by construction (the paper: 1.575 * 0.907
= 1 / 0.7).  A scene file's ``[dimensional]`` table (or
:func:`dimensional_scene`) gives the inputs in SI units; the scene keeps them
(``Scene.dimensional``), so a result stores both the inputs and the groups.
"""

from __future__ import annotations

import math

from fipymodel.parameter import ParameterError

__all__ = ["DIMENSIONAL_INPUTS", "check_consistent", "nondimensional", "scales"]

#: input -> (unit, meaning); all must be given, all positive
DIMENSIONAL_INPUTS = {
    "rho0": ("kg m-3", "bulk density of the medium"),
    "G": ("m s-2", "gravitational acceleration"),
    "H": ("m", "total height of the crusher"),
    "H1": ("m", "height of the straight channel"),
    "L": ("m", "half-width of the channel"),
    "L0": ("m", "half-width of the outlet"),
    "alpha0": ("Pa-1 s-1", "grinding rate per unit pressure (chi = -alpha0 P (J - 1))"),
    "eta_min": ("Pa s", "viscosity of the coarse medium (becomes eta0)"),
    "eta_max": ("Pa s", "viscosity of the ground medium (becomes eta_star)"),
}


def _checked(inputs: dict) -> dict[str, float]:
    unknown = sorted(set(inputs) - set(DIMENSIONAL_INPUTS))
    if unknown:
        raise ParameterError(f"unknown dimensional input {unknown[0]!r}; allowed: "
                             f"{', '.join(DIMENSIONAL_INPUTS)}")
    missing = [k for k in DIMENSIONAL_INPUTS if k not in inputs]
    if missing:
        raise ParameterError(f"dimensional inputs need {', '.join(missing)} as well "
                             f"({'; '.join(f'{k} in {DIMENSIONAL_INPUTS[k][0]}' for k in missing)})")
    out = {}
    for name, value in inputs.items():
        if isinstance(value, bool) or not isinstance(value, (int, float)) \
                or not math.isfinite(value) or value <= 0:
            unit = DIMENSIONAL_INPUTS[name][0]
            raise ParameterError(f"dimensional input {name}={value!r} must be a positive number "
                                 f"(in {unit})")
        out[name] = float(value)
    if not out["L0"] <= out["L"] or not out["H1"] <= out["H"]:
        raise ParameterError(f"dimensional inputs need L0 <= L and H1 <= H (got L0={out['L0']}, "
                             f"L={out['L']}, H1={out['H1']}, H={out['H']})")
    return out


def scales(inputs: dict) -> dict[str, float]:
    """The reference scales (SI): pressure pc, time, velocity, length, viscosity."""
    d = _checked(inputs)
    pc = d["rho0"] * d["G"] * d["H1"]
    rate = d["alpha0"] * pc
    return {"pressure_Pa": d["alpha0"] ** 2 * pc ** 2 * d["H"] ** 2 * d["rho0"],
            "hydrostatic_pressure_Pa": pc, "time_s": 1.0 / rate, "length_m": d["H"],
            "velocity_m_s": rate * d["H"], "viscosity_Pa_s": rate * d["H"] ** 2 * d["rho0"]}


#: how each group is formed, for messages that name the inputs to change
GROUPS = {"alpha": "alpha0^2 pc H^2 rho0", "g": "G / (alpha0^2 pc^2 H)",
          "eta0": "eta_min / (alpha0 pc H^2 rho0)", "eta_star": "eta_max / (alpha0 pc H^2 rho0)",
          "L": "L / H", "L0": "L0 / H", "H1": "H1 / H"}


def nondimensional(inputs: dict) -> dict[str, float]:
    """The scene parameters (H = 1, L, L0, H1, g, alpha, eta0, eta_star) of ``inputs``,
    each checked against its parameter's range (ParameterError naming the inputs)."""
    d = _checked(inputs)
    try:
        pc = d["rho0"] * d["G"] * d["H1"]
        H = d["H"]
        eta_scale = d["alpha0"] * pc * H ** 2 * d["rho0"]
        out = {"H": 1.0, "L": d["L"] / H, "L0": d["L0"] / H, "H1": d["H1"] / H,
               "alpha": d["alpha0"] ** 2 * pc * H ** 2 * d["rho0"],
               "g": d["G"] / (d["alpha0"] ** 2 * pc ** 2 * H),
               "eta0": d["eta_min"] / eta_scale, "eta_star": d["eta_max"] / eta_scale}
    except (OverflowError, ZeroDivisionError) as exc:
        raise ParameterError(f"the dimensional inputs ({_listed(d)}) give groups beyond the "
                             f"range of floating point ({exc}): check their units") from None
    from fipymodel.scenes.parameters import validate
    for name, value in out.items():
        try:
            validate(name, value)
        except ParameterError as exc:
            raise ParameterError(f"the dimensional inputs give {name} = {GROUPS.get(name, name)}"
                                 f" = {value:.6g}, outside its range ({exc}); change the "
                                 f"[dimensional] inputs ({_listed(d)})") from None
    return out       # alpha g = H / H1 but for rounding (tests/test_dimensional.py)


def _listed(d: dict) -> str:
    return ", ".join(f"{k}={v:g} {DIMENSIONAL_INPUTS[k][0]}" for k, v in d.items())


def check_consistent(inputs: dict, values: dict) -> None:
    """Refuse scene values that differ from what the dimensional ``inputs`` give."""
    for name, value in nondimensional(inputs).items():
        if not math.isclose(values[name], value, rel_tol=1e-12, abs_tol=1e-300):
            raise ParameterError(
                f"{name}={values[name]!r} differs from {value!r}, the value the dimensional "
                f"inputs give (docs/model.md section 2 scalings); change the [dimensional] inputs, "
                f"or drop them to set {name} directly")
