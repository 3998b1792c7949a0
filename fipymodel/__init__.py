"""fipymodel: grinding of a granular medium in a funnel-shaped crusher, on FiPy.

Incompressible flow with a microinertia-dependent viscosity, coupled to a
transport equation for the microinertia J with a pressure-driven sink
(Fomicheva et al., Continuum Mech. Thermodyn. 33, 2021).

    >>> import fipymodel as fm
    >>> ds = fm.solve(fm.scene("channel", n=20))
    >>> bool(ds.attrs["converged"])
    True

``import fipymodel`` itself loads nothing but the version: the first use of any
name of the package (``fm.solve``, ``fm.scene``, ...) imports the whole API,
with FiPy, SciPy and xarray, at once.  So that a command line (``fipymodel run``)
imports only what its command uses.
"""

import threading as _threading

from fipymodel.version import __version__


def _load_api() -> None:
    """Import every public name (what ``import fipymodel`` did at once before)."""
    from fipymodel.parameter import Parameter, ParameterError
    from fipymodel.balances.base import (FLUX, Balance, Linearization, Rows, State, StepContext,
                                         Unknown, scale_free_norm)
    from fipymodel.balances.scalar_transport import ScalarTransportBalance, SourceRates
    from fipymodel.fv.operators import term_matrix
    from fipymodel.geometry.gridcheck import InexactGridWarning
    from fipymodel.geometry.mesh import build_grid
    from fipymodel.geometry.shapes import Funnel, GeometryError
    from fipymodel.solvers.convergence import (SolverDivergedError, SolverNotConvergedError,
                                               SolverStagnatedError, Tolerances)
    from fipymodel.solvers.report import SolveReport, TransientReport
    from fipymodel.model import Model
    from fipymodel.scenes.parameters import PARAMETERS
    from fipymodel.scenes.scene import SCENES, Scene, dimensional_scene, scene
    from fipymodel.scenes.files import scene_from_attrs, scene_from_toml, scene_to_toml
    from fipymodel.output.dataset import state_dataset
    from fipymodel.output.derived import balance, outlet, wall
    from fipymodel.output.provenance import open_result
    from fipymodel.sweeps.sweep import sweep
    from fipymodel.output import plotting
    from fipymodel.output.selection import select_case
    from fipymodel.output.vtk import to_vtk
    from fipymodel.output.units import to_si
    from fipymodel.runner import solve, solve_steady
    globals().update({name: value for name, value in locals().items()})


#: loaded: the API is imported; loading: this (the holding) thread imports it now
_STATE = {"loaded": False, "loading": False}
_LOCK = _threading.RLock()         # another thread waits; the loading one re-enters


def __getattr__(name: str):
    """The public names (and the submodules the API imports) on first use."""
    if not name.startswith("__"):
        with _LOCK:
            if not _STATE["loaded"] and not _STATE["loading"]:
                _STATE["loading"] = True
                try:
                    _load_api()
                    _STATE["loaded"] = True
                finally:
                    _STATE["loading"] = False
        if name in globals():
            return globals()[name]
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))


__all__ = ["FLUX", "Balance", "Funnel", "GeometryError", "InexactGridWarning", "Linearization",
           "Model", "PARAMETERS", "Parameter", "ParameterError", "Rows", "SCENES", "Scene",
           "ScalarTransportBalance", "SolveReport", "SourceRates", "balance", "open_result", "outlet", "wall", "SolverDivergedError", "SolverNotConvergedError", "SolverStagnatedError",
           "State", "StepContext", "Tolerances", "TransientReport", "Unknown", "build_grid", "dimensional_scene",
           "plotting", "scale_free_norm", "scene", "scene_from_attrs", "scene_from_toml",
           "scene_to_toml", "solve", "solve_steady", "select_case", "state_dataset", "sweep", "term_matrix", "to_si", "to_vtk",
           "__version__"]
