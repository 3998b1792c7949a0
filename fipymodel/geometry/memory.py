"""Peak memory of a solve, estimated from the cell count before anything is allocated.

The sparse LU factors of the Newton Jacobian dominate; on a 2-D grid their
fill grows like N log N (N cells).  Fitted to peaks measured with
``/usr/bin/time -v fipymodel run paper --n N`` (SuperLU with the nested-dissection
ordering, the default install, 2026-12-15: 0.246, 0.411, 1.138 GB at n = 50, 100,
200, each within 1 %)::

    peak bytes ~ BASE + PER_CELL_LOG * N log2 N,   BASE = 0.204 GB, PER_CELL_LOG = 1.71 kB

and 0.57 of the factor part with the compact Jacobian that ``jacobian="auto"``
takes above 300,000 flow unknowns on the direct path (n = 400,
``--set linear_solver=superlu``: 2.62 GB measured; n = 800: 11.0 GB estimated).
The full Jacobian's Newton step now factorises the compact Jacobian as GMRES's
preconditioner and the full one only when that GMRES fails; the estimate keeps
that fallback's peak (an upper bound, not a budget): without it the peaks are
0.250, 0.409, 0.808 GB at n = 50, 100, 200 (b0cf4e5).
Scenes without J need less.  The estimate refuses grids that cannot fit
(n = 4000: about 500 GB) before an out-of-memory kill could end the run
without a word; it is not a budget.

The iterative path (``solvers/iterative.py``: GMRES, AMG, no factorisation of
the flow block) grows linearly, ``ITERATIVE_BASE + PER_CELL_ITERATIVE * N``
(full Jacobian; fitted to the peaks of ``paper`` with
``linear_solver="iterative"``: 0.219 and 0.294 GB at n = 50 and 100; about
6.6 GB at n = 800; measured 5.45 GiB); ``linear_solver="auto"`` takes it
above ``COMPACT_ABOVE_CELLS`` (where the direct path needs the compact
Jacobian and is slower: paper n = 400, 69.9 s and 1.5 GiB against 102.5 s
and 2.4 GiB; at n = 200 the direct path is faster, 13.0 s against 13.8 s)
and where the direct estimate exceeds ``AUTO_ITERATIVE_FRACTION`` of the
memory (the solvers' path policy, ``solvers/linear_strategy.iterative_path``,
reads these estimates).
"""

from __future__ import annotations

import functools
import importlib.util
import math
import os

from fipymodel.parameter import ParameterError

__all__ = ["estimate_peak_bytes", "estimate_iterative_peak_bytes", "available_bytes",
           "check_memory", "large_grid_iterative", "pyamg_available", "InsufficientMemoryError"]

#: interpreter, FiPy and numpy before the first grid (bytes)
BASE = 0.204e9
#: bytes per N log2 N with the full / compact Jacobian (fits of the measured peaks)
PER_CELL_LOG_FULL = 1.71e3
PER_CELL_LOG_COMPACT = 0.57 * PER_CELL_LOG_FULL
#: bytes per cell of the full rectangle: FiPy's Grid2D and the mask, before the medium is cut out
#: (measured: Grid2D(1000 x 1000) with its id arrays, 140 MB)
PER_RECTANGLE_CELL = 200.0
#: cells above which ``jacobian="auto"`` is compact (3 flow unknowns per cell, solve.AUTO_COMPACT_SIZE)
COMPACT_ABOVE_CELLS = 100_000
#: the iterative path's base (pyamg imported too: 188 MB measured) and bytes per cell (a
#: fit: the Jacobian and its assembly ~5 kB, the GMRES basis of 61 vectors 2 kB, the rest
#: AMG hierarchies, the transported block's LU and the allocator's fragments)
ITERATIVE_BASE, PER_CELL_ITERATIVE = 0.19e9, 11.0e3
#: share of the machine's memory above which ``auto`` leaves the direct path: its
#: estimate is fitted within 1 % at n <= 200 and at the compact n = 400, but larger
#: grids are beyond the fits, and other processes share the machine
AUTO_ITERATIVE_FRACTION = 0.8


class InsufficientMemoryError(ParameterError):
    """The grid needs more memory than this machine has."""


def estimate_peak_bytes(cells: int, rectangle_cells: int = 0) -> float:
    """Estimated peak memory (bytes) of a coupled solve on ``cells`` cells (default Jacobian),
    plus the full rectangle's grid when ``rectangle_cells`` is given."""
    per = PER_CELL_LOG_COMPACT if cells > COMPACT_ABOVE_CELLS else PER_CELL_LOG_FULL
    return BASE + per * cells * math.log2(max(cells, 2)) + PER_RECTANGLE_CELL * rectangle_cells


def estimate_iterative_peak_bytes(cells: int, rectangle_cells: int = 0) -> float:
    """Estimated peak memory (bytes) of a coupled solve by the iterative path."""
    return ITERATIVE_BASE + PER_CELL_ITERATIVE * cells + PER_RECTANGLE_CELL * rectangle_cells


@functools.lru_cache(maxsize=1)
def pyamg_available() -> bool:
    """Whether pyamg (the iterative path's multigrid) is installed."""
    return importlib.util.find_spec("pyamg") is not None


def large_grid_iterative(linear_solver: str) -> bool:
    """Whether a grid too large for the direct path (above ``COMPACT_ABOVE_CELLS`` cells,
    or beyond the memory) is solved on the iterative path: by name, or for ``auto`` with
    pyamg installed (the solvers' policy, ``linear_strategy.iterative_path``)."""
    return linear_solver == "iterative" or (linear_solver == "auto" and pyamg_available())


def available_bytes() -> float:
    """Physical memory of the machine, or the cgroup limit of this process when lower."""
    total = float(os.sysconf("SC_PHYS_PAGES") * os.sysconf("SC_PAGE_SIZE"))
    for path in ("/sys/fs/cgroup/memory.max", "/sys/fs/cgroup/memory/memory.limit_in_bytes"):
        try:
            with open(path) as fh:
                text = fh.read().strip()
        except OSError:
            continue
        if text.isdigit():
            total = min(total, float(text))
    return total


def check_memory(cells: int, n: int, rectangle_cells: int = 0,
                 linear_solver: str = "auto") -> None:
    """Raise InsufficientMemoryError when the estimated peak exceeds the machine's memory.

    ``cells = 0`` checks the full rectangle's grid alone (before the mask is computed);
    ``linear_solver`` (a scene's) says which path's estimate applies: the iterative
    path's by name, and for ``auto`` with pyamg installed (``auto`` leaves the direct
    path wherever that does not fit, and the iterative path needs less on every grid
    that can fail this check)."""
    iterative = large_grid_iterative(linear_solver)

    def estimate(c, r):
        return (estimate_iterative_peak_bytes if iterative else estimate_peak_bytes)(c, r)
    need, have = estimate(cells, rectangle_cells), available_bytes()
    if need <= have:
        return
    largest = n
    while largest > 4 and estimate(cells * (largest / n) ** 2,
                                   rectangle_cells * (largest / n) ** 2) > have:
        largest = int(largest * 0.95)
    what = f"{cells:,} cells" if cells else f"a rectangle of {rectangle_cells:,} cells"
    law = (f"{ITERATIVE_BASE / 1e9:.2g} GB + {PER_CELL_ITERATIVE / 1e3:.3g} kB x N, the "
           "iterative path"
           if iterative else
           f"{BASE / 1e9:.3g} GB + {PER_CELL_LOG_COMPACT / 1e3:.2g}-{PER_CELL_LOG_FULL / 1e3:.3g} "
           "kB x N log2 N")
    raise InsufficientMemoryError(
        f"grid n={n} ({what}) needs an estimated {need / 1e9:.3g} GB to solve "
        f"({law}, fitted to measured peaks; memory.py) but this machine has "
        f"{have / 1e9:.3g} GB; use n <= about {largest} or a larger machine")
