"""What a solve did, as one typed report (no dict of string keys between modules).

Every solver returns a :class:`SolveReport`; the transient returns a
:class:`TransientReport` (one :class:`SolveReport`-like record per snapshot);
``fipymodel.output.dataset`` turns (model, state, report) into the Dataset.
The ``reason`` is always the monitor's (``convergence.py``), never written by hand.
"""

from __future__ import annotations

from dataclasses import dataclass, field

__all__ = ["attempts_from_text", "CoarseLevel", "ContinuationReport", "Counters", "LinearStats", "LinearWork",
           "SolveReport", "Timings", "TransientReport", "SnapshotRecord"]


def _add_fields(into, other, names):
    """``into`` with each field in ``names`` increased by ``other``'s."""
    for name in names:
        setattr(into, name, getattr(into, name) + getattr(other, name))
    return into


@dataclass
class Timings:
    """Wall time by phase (s): assembly of the flow rows and the Jacobian, linear
    solves, each other balance by name, coarse levels, continuation."""

    assembly: float = 0.0
    linear: float = 0.0
    balances: dict[str, float] = field(default_factory=dict)
    coarse_levels: float = 0.0
    continuation: float = 0.0
    total: float = 0.0

    def add(self, phase: str, seconds: float) -> None:
        """Add to ``assembly``/``linear`` or to the balance called ``phase``."""
        if phase in ("assembly", "linear"):
            setattr(self, phase, getattr(self, phase) + seconds)
        else:
            self.balances[phase] = self.balances.get(phase, 0.0) + seconds

    @property
    def other(self) -> float:
        return (self.total - self.assembly - self.linear - sum(self.balances.values())
                - self.coarse_levels - self.continuation)


#: the counts of :class:`LinearWork`
LINEAR_COUNTS = ("factorizations", "solves", "krylov_iterations", "factor_time", "solve_time")


@dataclass
class LinearWork:
    """What a linear solver counts (``DirectSolver``, ``IterativeSolver``, which name the
    backend they used as ``used_backend``); :meth:`stats` is the report of it."""

    factorizations: int = 0
    solves: int = 0
    krylov_iterations: int = 0
    factor_time: float = 0.0
    solve_time: float = 0.0
    #: the linear strategy's attempts tried, ``"<number> <name>: <outcome>"`` -> count
    #: (``linear_strategy.py``)
    attempts: dict[str, int] = field(default_factory=dict)

    def stats(self) -> "LinearStats":
        return LinearStats(backend=self.used_backend, attempts=dict(sorted(self.attempts.items())),
                           **{name: getattr(self, name) for name in LINEAR_COUNTS})

    def attempts_text(self) -> str:
        """The attempts tallied, in their order: ``"1 kept factorisation: solved x12; ..."``
        (``"none"`` without any)."""
        return "; ".join(f"{key} x{count}" for key, count in sorted(self.attempts.items())) \
            or "none"


def attempts_from_text(text: str) -> dict[str, int]:
    """The tally of :meth:`LinearWork.attempts_text` read back (a result file's)."""
    if text == "none":
        return {}
    out = {}
    for item in text.split("; "):
        key, _, count = item.rpartition(" x")
        out[key] = int(count)
    return out


@dataclass
class LinearStats(LinearWork):
    """Work of the sparse direct solver (and the Krylov iterations it preconditioned), or
    of the iterative path (``backend="iterative"``: ``factorizations`` counts its
    preconditioner setups, ``factor_time`` their time)."""

    backend: str = "none"

    @property
    def used_backend(self) -> str:
        return self.backend

    def __iadd__(self, other: "LinearStats") -> "LinearStats":
        self.backend = other.backend if self.backend == "none" else self.backend
        merged = dict(self.attempts)
        for key, count in other.attempts.items():
            merged[key] = merged.get(key, 0) + count
        self.attempts = dict(sorted(merged.items()))
        return _add_fields(self, other, LINEAR_COUNTS)


@dataclass
class Counters:
    """Events of a Newton solve: line-search halvings, block-GMRES failures
    solved by one direct factorisation of the whole system (small systems) or
    fallen back on (a flow-only step and a segregated update of the other
    balances), coupled steps that would have left a bounded unknown's range and
    took the segregated update instead, trial steps rejected because a law
    overflowed, cells projected onto their bounds."""

    damped_steps: int = 0
    direct_solves: int = 0
    gmres_fallbacks: int = 0
    segregated_steps: int = 0
    nonfinite_trial_steps: int = 0
    projected_cells_last_iteration: int = 0
    projected_cells_total: int = 0

    def __iadd__(self, other: "Counters") -> "Counters":
        # the last iteration's projection is the finest level's own
        return _add_fields(self, other, ("damped_steps", "direct_solves", "gmres_fallbacks",
                                         "segregated_steps", "nonfinite_trial_steps", "projected_cells_total"))


@dataclass
class CoarseLevel:
    """One grid-sequencing level: its n, Newton iterations and wall time (None: it stopped)."""

    n: int
    iterations: int | None
    wall_time: float
    reason: str


@dataclass
class ContinuationReport:
    """The pseudo-transient start: steps, failures, whether it settled, where it ended."""

    steps: int
    failed_steps: int
    nonfinite_steps: int
    settled: bool
    time: float
    last_change: float
    wall_time: float
    cold_start_failure: str = ""


@dataclass
class SolveReport:
    """What one steady solve (or one time step) did."""

    solver: str
    reason: str = "running"
    iterations: int = 0
    #: final scale-free residuals by equation (of the returned fields)
    residuals: dict[str, float] = field(default_factory=dict)
    #: the residuals of every iteration
    history: list[dict[str, float]] = field(default_factory=list)
    timings: Timings = field(default_factory=Timings)
    linear: LinearStats = field(default_factory=LinearStats)
    counters: Counters = field(default_factory=Counters)
    #: effective relaxation factors of a segregated solve (SIMPLEC: pressure 1)
    relaxation: dict[str, float] = field(default_factory=dict)
    coarse_levels: list[CoarseLevel] = field(default_factory=list)
    continuation: ContinuationReport | None = None
    #: a thermal scene reached by continuation in Ec: steps, iterations, wall time
    heating_continuation: dict | None = None
    #: which branch of steady states a thermal scene's answer lies on (``thermal_fold.branch``)
    thermal_branch: str = ""

    @property
    def converged(self) -> bool:
        return self.reason == "converged"

    @property
    def wall_time(self) -> float:
        return self.timings.total

    def absorb_coarse(self, levels: list[tuple[CoarseLevel, "SolveReport | None"]]) -> None:
        """Add the coarse levels' time, counters and linear work to this report."""
        for level, report in levels:
            self.coarse_levels.append(level)
            self.timings.coarse_levels += level.wall_time
            self.timings.total += level.wall_time
            if report is not None:
                self.counters += report.counters


@dataclass
class SnapshotRecord:
    """The steps up to one snapshot: the first failing step's reason sticks."""

    time: float
    reason: str
    worst_residual: float
    steps: int
    newton_iterations: int
    residuals: dict[str, float]
    wall_time: float
    #: the largest local-error estimate (``timestep.local_error``'s norm) of the steps
    #: since the snapshot before (NaN: none had one)
    time_error_estimate: float = float("nan")
    #: steps rejected so far (failed Newton solves, local errors above time_tolerance)
    steps_rejected: int = 0


@dataclass
class TransientReport:
    """A transient run: its snapshots' records and the step statistics."""

    solver: str = "implicit-euler"
    snapshots: list[SnapshotRecord] = field(default_factory=list)
    steps: int = 0
    largest_dt: float = 0.0
    relative_change_last_snapshots: float = float("nan")
    relative_change_times: tuple[float, float] | None = None
    initial_state: str = "empty"
    linear: LinearStats = field(default_factory=LinearStats)
    wall_time: float = 0.0
    #: steps rejected (and retried with a smaller dt)
    rejected_steps: int = 0

    @property
    def reason(self) -> str:
        return self.snapshots[-1].reason if self.snapshots else "running"
