"""fipymodel: grinding of a granular medium in a funnel-shaped crusher, on FiPy.

Incompressible flow with a microinertia-dependent viscosity, coupled to a
transport equation for the microinertia J with a pressure-driven sink
(Fomicheva et al., Continuum Mech. Thermodyn. 33, 2021).

    >>> import fipymodel as fm
    >>> ds = fm.solve(fm.scene("channel", n=20))
    >>> bool(ds.attrs["converged"])
    True
"""

__version__ = "0.1.0"

from .convergence import (SolverDivergedError, SolverNotConvergedError, SolverStagnatedError,
                          Tolerances)
from .geometry import Funnel, GeometryError
from .gridcheck import InexactGridWarning
from .mesh import build_grid
from .model import Model
from .parameters import PARAMETERS, ParameterError
from .results import state_dataset
from .scene import SCENES, Scene, scene
from .scenefile import scene_from_attrs, scene_from_toml, scene_to_toml
from .solve import solve, solve_steady
from .study import sweep

__all__ = ["Funnel", "GeometryError", "InexactGridWarning", "Model", "PARAMETERS", "ParameterError", "SCENES",
           "Scene", "SolverDivergedError", "SolverNotConvergedError", "SolverStagnatedError", "Tolerances",
           "build_grid", "scene", "scene_from_attrs", "scene_from_toml", "scene_to_toml",
           "solve", "solve_steady", "state_dataset", "sweep", "__version__"]
