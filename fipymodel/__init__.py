"""fipymodel: grinding of a granular medium in a funnel-shaped crusher, on FiPy.

Incompressible flow with a microinertia-dependent viscosity, coupled to a
transport equation for the microinertia J with a pressure-driven sink
(Fomicheva et al., Continuum Mech. Thermodyn. 33, 2021).

    >>> import fipymodel as fm
    >>> ds = fm.solve(fm.scene("channel", n=20))
    >>> bool(ds.attrs["converged"])
    True
"""

from fipymodel.version import __version__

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

__all__ = ["FLUX", "Balance", "Funnel", "GeometryError", "InexactGridWarning", "Linearization",
           "Model", "PARAMETERS", "Parameter", "ParameterError", "Rows", "SCENES", "Scene",
           "ScalarTransportBalance", "SolveReport", "SourceRates", "balance", "open_result", "outlet", "wall", "SolverDivergedError", "SolverNotConvergedError", "SolverStagnatedError",
           "State", "StepContext", "Tolerances", "TransientReport", "Unknown", "build_grid", "dimensional_scene",
           "plotting", "scale_free_norm", "scene", "scene_from_attrs", "scene_from_toml",
           "scene_to_toml", "solve", "solve_steady", "select_case", "state_dataset", "sweep", "term_matrix", "to_si", "to_vtk",
           "__version__"]
