"""What a balance law declares, and the state its unknowns live in.

A balance is one module.  It declares its unknown fields (:class:`Unknown`:
name, long name, units, bounds), its parameters, the FiPy terms it assembles,
its boundary conditions in words and what it leaves out of a scene, and on a
state it gives

* its scale-free residuals (:func:`scale_free_norm`, one per equation), and
* its linearisation (:class:`Linearization`): the Newton right-hand side of
  each row group and the Jacobian blocks keyed by ``(row group, unknown)``.

Row groups are named by the unknown they are solved for (the x-momentum rows
are ``"vx"``, continuity ``"p"``).  A balance transported by the flow gives
its derivative with respect to the face fluxes under the key
``(row, FLUX)``; the driver chains it with the flux's own Jacobian, so no
balance needs to know how the fluxes are made.

The solvers (``fipymodel.solvers``) work on any list of balances: the first
one owns the face fluxes (the flow), the others are joined to it.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Collection
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from fipymodel.parameter import Parameter, ParameterError

__all__ = ["Balance", "FLUX", "Linearization", "Rows", "State", "StepContext", "Unknown",
           "scale_free_norm"]

#: the key of a Jacobian block with respect to the face fluxes
FLUX = "flux"


def scale_free_norm(residual: np.ndarray, scale: np.ndarray) -> float:
    """``|r| / |s|``: the residual relative to the sum of the absolute values of
    its terms, 1 for noise and 0 at the exact discrete solution, whatever the units."""
    return float(np.linalg.norm(residual) / max(np.linalg.norm(scale), 1e-300))


@dataclass(frozen=True)
class Unknown:
    """One unknown cell field of a balance."""

    name: str
    long_name: str
    units: str = "1"
    #: interval the discrete field keeps (iterates are projected onto it)
    bounds: tuple[float, float] = (-math.inf, math.inf)
    #: distance beyond a bound that counts as outside (rounding is not)
    margin: float = 0.0
    #: the range the laws assume (named when a trial step leaves it), and its name
    expected: tuple[float, float] = (-math.inf, math.inf)
    expected_label: str = ""

    @property
    def bounded(self) -> bool:
        return bool(np.isfinite(self.bounds).any())

    def project(self, values: np.ndarray) -> tuple[np.ndarray, int]:
        """``values`` clipped to the bounds and the number of cells moved by
        more than ``margin``."""
        clipped, moved = self.projection(values)
        return clipped, int(np.count_nonzero(moved))

    def projection(self, values: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``values`` clipped to the bounds and the cells moved by more than ``margin``."""
        if not self.bounded:
            return values, np.zeros(np.shape(values), dtype=bool)
        clipped = np.clip(values, *self.bounds)
        return clipped, np.abs(clipped - values) > self.margin


class State:
    """The cell fields of one iterate by name, and its face fluxes."""

    def __init__(self, fields: dict[str, np.ndarray], flux: np.ndarray):
        self.fields = dict(fields)
        self.flux = flux
        #: a compressible medium's volume fluxes F (``flux`` holds its mass fluxes)
        self.volume_flux = None
        #: the cells of each bounded field that the last correction projected onto
        #: a bound (``solvers/newton.py``: ``apply_correction``)
        self.projected: dict[str, np.ndarray] = {}

    def __getitem__(self, name: str) -> np.ndarray:
        return self.fields[name]

    def __setitem__(self, name: str, values: np.ndarray) -> None:
        self.fields[name] = values

    def __contains__(self, name: str) -> bool:
        return name in self.fields

    def get(self, name: str, default=None):
        return self.fields.get(name, default)

    def copy(self) -> "State":
        out = State({k: v.copy() for k, v in self.fields.items()}, self.flux.copy())
        out.volume_flux = None if self.volume_flux is None else self.volume_flux.copy()
        out.projected = {k: v.copy() for k, v in self.projected.items()}
        return out

    def __repr__(self):
        return f"State({', '.join(self.fields)})"


@dataclass(frozen=True)
class StepContext:
    """What an equation is evaluated with besides the state: the time step
    ``dt`` and the state at the start of the step (None: steady)."""

    dt: float | None = None
    old: State | None = None

    @property
    def transient(self) -> bool:
        return self.dt is not None


@dataclass
class Rows:
    """A balance's rows of the Newton system: ``rhs`` (minus the residual of each
    row group, scaled like its rows) and the Jacobian ``blocks`` keyed by
    ``(row group, unknown or FLUX)``; the flux owner also gives the Jacobian
    of the face fluxes with respect to its unknowns (``flux_jacobian``) and
    may give a sparser stand-in for some of its parts (``preconditioner_flux``):
    the factorised preconditioner is built with those, GMRES solves with the
    exact ones."""

    rhs: dict[str, np.ndarray]
    blocks: dict[tuple[str, str], sp.spmatrix]
    flux_jacobian: dict[str, sp.spmatrix] | None = None
    preconditioner_flux: dict[str, sp.spmatrix] | None = None


class Linearization:
    """A balance at one state: its scale-free residuals by equation name, and
    its Newton :class:`Rows`, built on demand (a rejected trial step never
    builds them) for the unknowns the system holds (``columns``).

    ``cell_residuals``: for a bounded unknown, ``(equation, r, s)`` with each
    cell's residual r_i and the sum s_i of its terms' absolute values (the
    scale-free norm's parts: |r| / |s| is the equation's residual), which
    judge the cells projected onto a bound (``NewtonSystem.settled_where_projected``).
    """

    def __init__(self, residuals: dict[str, float], rows: Callable[[Collection[str]], Rows],
                 cell_residuals: dict[str, tuple[str, np.ndarray, np.ndarray]] | None = None):
        self.residuals = residuals
        self._rows = rows
        self.cell_residuals = cell_residuals or {}

    def rows(self, columns: Collection[str]) -> Rows:
        return self._rows(columns)


def hold_undetermined(A: sp.spmatrix, b: np.ndarray, values: np.ndarray):
    """``(A, b, idle)`` with the rows of cells that have no equation (a zero diagonal:
    nothing flows through them and no source acts, e.g. a medium at rest) replaced by
    ``value = its current value``; ``idle`` marks those cells."""
    diag = A.diagonal()
    idle = diag <= 1e-14 * max(np.abs(diag).max(), 1e-300)
    if not idle.any():
        return A, b, idle
    keep = sp.diags((~idle).astype(float))
    A = (keep @ A + sp.diags(idle.astype(float))).tocsr()
    return A, np.where(idle, values, b), idle


class Balance:
    """Base of every balance law (see the module docstring).

    Subclasses set ``name``, ``unknowns`` and ``parameters`` and implement
    :meth:`initial_fields`, :meth:`residuals`, :meth:`linearize`,
    :meth:`update`, :meth:`terms` and :meth:`boundary_conditions`.  A balance
    made outside the package (``Model(scene, extra_balances=[...])``) is
    handed the flow discretisation with :meth:`bind` before it is used.
    """

    name: str = "balance"
    #: unknowns, in the order of the Newton system
    unknowns: tuple[Unknown, ...] = ()
    #: parameters this balance declares (name, default, range, unit, meaning)
    parameters: tuple[Parameter, ...] = ()
    #: names of its scale-free residuals (one per equation)
    residual_names: tuple[str, ...] = ()
    #: True for the balance that owns the face fluxes (the flow)
    owns_flux: bool = False
    #: False for a balance that a closed domain (no inlet) can hold
    needs_inflow: bool = True

    def bind(self, disc) -> None:
        """Attach the flow discretisation (mesh, face operators, boundaries)."""
        self.disc = disc

    def check_parameters(self, values: dict) -> dict:
        """``values`` checked against :attr:`parameters` (defaults filled in)."""
        declared = {p.name: p for p in self.parameters}
        unknown = sorted(set(values) - set(declared))
        if unknown:
            raise ParameterError(f"balance {self.name!r} has no parameter {unknown[0]!r}; "
                                 f"its parameters: {', '.join(declared) or 'none'}")
        return {name: p.check(values.get(name, p.default)) for name, p in declared.items()}

    def initial_fields(self, kind: str) -> dict[str, np.ndarray]:
        """First values of the unknowns: ``kind`` is ``"filled"`` or ``"empty"``."""
        raise NotImplementedError

    def residuals(self, state: State, ctx: StepContext) -> dict[str, float]:
        """Scale-free residuals at ``state`` by equation name."""
        raise NotImplementedError

    def linearize(self, state: State, ctx: StepContext) -> Linearization:
        """Residuals, Newton right-hand sides and Jacobian blocks at ``state``."""
        raise NotImplementedError

    def segregated_system(self, state: State, ctx: StepContext) -> dict[str, tuple]:
        """``{unknown: (A, b)}``: the linear system of each unknown with the
        other fields held fixed (one segregated solve: SIMPLE, Picard coupling)."""
        raise NotImplementedError

    def terms(self, transient: bool) -> list[str]:
        """The assembled terms, in words (``Model.describe``)."""
        raise NotImplementedError

    def boundary_conditions(self) -> list[str]:
        raise NotImplementedError

    def left_out(self, transient: bool) -> list[str]:
        """Terms of the full balance that this scene does not need, with the reason."""
        return []

    def derived_fields(self, state: State) -> dict[str, tuple]:
        """``{name: (cell values, long name, units)}``: fields a result holds
        besides the unknowns (e.g. the energy balance's dissipation Phi)."""
        return {}

    def steady_obstacle(self) -> str | None:
        """Why this balance can have no steady state in its scene (asked before a
        steady solve), or None."""
        return None

    def rejects(self, state: State) -> str | None:
        """Why a state whose residuals meet the tolerances is not this balance's
        physical answer (a spurious branch), or None."""
        return None

    def diagnostics(self, state: State) -> dict[str, float]:
        """Numbers a result reports as attributes (e.g. the outlet mean temperature)."""
        return {}
