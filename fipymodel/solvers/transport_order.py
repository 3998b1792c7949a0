"""The order of a transport block's cells along the flow: each cell after those upwind of it.

An upwind transport equation without diffusion (the J balance:
``dJ/dt + div(F J) = -chi``) couples each cell to the cells upwind of it only.
Numbered so that every cell comes after those, its matrix is lower triangular
and its LU has no fill.  The strongly connected components of the matrix's
graph (scipy's ``connected_components``, Pearce's algorithm) come labelled in
that order: a cell with no upwind neighbour (the inlet row) is a component of
its own and gets the lowest label, and a recirculating flow's loops are
components of many cells, numbered together as blocks on the diagonal.
Diffusion couples every cell to its neighbours both ways: one component of all
the cells, and no order along the flow (the caller then takes its
nested-dissection order).

paper-startup n = 200, the J block at t = 10 (36,340 cells, every component a
single cell): LU 0.019 s, 0.14 M entries in L + U and a solve in 1.0 ms, against
0.114 s, 0.87 M and 4.5 ms in the nested-dissection order.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import connected_components

__all__ = ["LARGEST_LOOP", "transport_order"]

#: the share of the cells a strongly connected component may hold for the order along
#: the flow to be taken (a larger one: a loop the LU would fill like a banded matrix)
LARGEST_LOOP = 0.01


def transport_order(A: sp.spmatrix) -> np.ndarray | None:
    """The cells of the square block ``A`` along the flow (by strongly connected
    component, each after those it depends on), or None when a component holds more
    than ``LARGEST_LOOP`` of the cells (diffusion, or a large recirculation)."""
    count, labels = connected_components(sp.csr_matrix(A), directed=True, connection="strong")
    if np.bincount(labels).max() > max(1.0, LARGEST_LOOP * A.shape[0]):
        return None
    return np.argsort(labels, kind="stable")
