"""FiPy's diffusion and upwind convection terms as linear maps of their coefficients.

For a cell variable ``phi`` with fixed constraints (face values on some faces,
a zero normal gradient on others), FiPy discretises

    DiffusionTerm(coeff=Gamma_f):
        A = A0 + sum_f Gamma_f A_f,                             b = b0 + sum_f Gamma_f b_f
    UpwindConvectionTerm(coeff=n_f F_f / |f|):
        A = A0 + sum_f [max(F_f, 0) A+_f + min(F_f, 0) A-_f],   b likewise with b+_f, b-_f

(``term_matrix``'s convention: the term's value is ``A @ phi - b``; ``F_f`` the
face flux, ``n_f`` the unit normal, ``|f|`` FiPy's face area
``mesh.scaledFaceAreas``).  The maps here assume exactly this: the matrix and
right-hand side are affine in the face coefficient (diffusion) or in the two
halves ``max(F, 0)`` and ``min(F, 0)`` of the flux (upwind convection: the
upwind direction flips with the sign of F), for the variable and the
constraints it carries when the map is built, and a face's coefficient reaches
only the rows of the face's own cells.  FiPy's boundary constraints enter
through ``b`` (and the diagonal) with exactly that linearity.

The weights ``A_f``, ``b_f`` are read from FiPy itself, so FiPy stays the
definition of every term: the faces are coloured so that no two faces of one
colour touch the same cell (greedy colouring of the face-cell incidence, four
colours on a full Cartesian grid), and the term is discretised once with the
coefficient zero (``A0``, ``b0``) and once per colour with the coefficient the
indicator of that colour (for convection: a flux of +1 and of -1 on those
faces, separately); each nonzero ``(i, j)`` and each right-hand side entry
``i`` of a colour's probe belongs to the one face of that colour next to the
row's cell ``i`` (Curtis, Powell and Reid's compressed differencing).  The
weights are stored as sparse matrices ``W_A`` (entries of a fixed CSR pattern
x faces) and ``W_b`` (cells x faces), so an assembly is the sparse product
``data = A0 + W_A @ coeff`` (convection ``W+ @ max(F, 0) + W- @ min(F, 0)``)
instead of a new FiPy discretisation.  After building, the map is checked
against a fresh FiPy term at a random coefficient (for convection, of both
signs and with zero faces) to ``CHECK_RTOL`` of the largest entry; a term that
is not linear as assumed raises :class:`TermMapError`.

The probes reuse one FiPy term per sign of the coefficient, which is safe
because within a sign FiPy's upwind stencil does not change (a zero flux
multiplies every stencil weight it touches); a reused term whose coefficient
changes sign keeps its old upwind stencil (FIPY_NOTES.md, FiPy issue #1223),
which is why the code built a fresh convection term at every assembly.  The
maps make that moot: the coefficient enters only through the sparse product.
Should the check after reusing terms fail, the map is probed again with a
fresh FiPy term per probe before :class:`TermMapError` is raised.

The assembled matrix drops explicit zeros, as FiPy's own does (same sparsity
pattern, so a direct solver orders it the same way).  A map belongs to its
variable's constraints at construction: change the constraint masks or values
and build a new map.

Usage::

    viscous = DiffusionMap(vx)                  # once per variable
    convection = UpwindConvectionMap(vx)
    A, b = assemble((convection, flux), (viscous, -eta_face))   # per assembly
"""

from __future__ import annotations

import weakref

import numpy as np
import scipy.sparse as sp
import fipy

from fipymodel.fv.operators import term_matrix

__all__ = ["CHECK_RTOL", "DiffusionMap", "TermMap", "TermMapError", "UpwindConvectionMap",
           "assemble", "colour_faces"]

#: the attribution check's tolerance, relative to the largest matrix (or rhs) entry
CHECK_RTOL = 1e-12


class TermMapError(ValueError):
    """FiPy's term is not the linear map of its coefficient these maps assume."""


def colour_faces(face_cells: np.ndarray, ncells: int) -> np.ndarray:
    """Greedy colours of the faces such that no two faces of one colour share a cell.

    ``face_cells`` is (2, nfaces) with the second cell -1 on exterior faces;
    returns the colour (0, 1, ...) of each face, in face order the lowest
    colour not yet used at either of its cells.
    """
    id0 = face_cells[0].tolist()
    id1 = face_cells[1].tolist()
    used = [0] * ncells                       # bit c set: a face of colour c touches the cell
    colours = [0] * len(id0)
    for f, (a, b) in enumerate(zip(id0, id1)):
        taken = used[a] | (used[b] if b >= 0 else 0)
        c = (~taken & (taken + 1)).bit_length() - 1     # lowest clear bit
        colours[f] = c
        used[a] |= 1 << c
        if b >= 0:
            used[b] |= 1 << c
    return np.asarray(colours, dtype=np.intp)


class _Layout:
    """What every map of one mesh shares: its CSR pattern and its face colouring."""

    def __init__(self, mesh):
        self.nc = nc = int(mesh.numberOfCells)
        ids = np.asarray(mesh.faceCellIDs.filled(-1))
        exterior = np.asarray(mesh.exteriorFaces, dtype=bool)
        id0 = ids[0]
        id1 = np.where(exterior, -1, ids[1])
        self.nf = nf = id0.size
        self.normals = np.asarray(mesh.faceNormals, dtype=float)
        self.areas = np.asarray(mesh.scaledFaceAreas, dtype=float)
        # the pattern: the diagonal and both off-diagonals of every interior face
        inner = id1 >= 0
        rows = np.concatenate([np.arange(nc), id0[inner], id1[inner]])
        cols = np.concatenate([np.arange(nc), id1[inner], id0[inner]])
        P = sp.csr_matrix((np.ones(rows.size), (rows, cols)), shape=(nc, nc))
        P.sum_duplicates()
        P.sort_indices()
        self.indptr, self.indices, self.shape = P.indptr, P.indices, (nc, nc)
        #: the row of each pattern entry, and its key row * nc + column (sorted)
        self.rows = np.repeat(np.arange(nc), np.diff(P.indptr))
        #: sums the pattern's entries by row (cells x entries)
        entries = np.arange(self.rows.size)
        self.row_sum = sp.csr_matrix((np.ones(entries.size), (self.rows, entries)),
                                     shape=(nc, entries.size))
        self.keys = self.rows.astype(np.int64) * nc + self.indices
        self.colours = colours = colour_faces(np.stack([id0, id1]), nc)
        self.ncolours = int(colours.max()) + 1 if nf else 0
        #: owner[c, i]: the face of colour c next to cell i (-1: none)
        self.owner = np.full((self.ncolours, nc), -1, dtype=np.intp)
        faces = np.arange(nf)
        self.owner[colours, id0] = faces
        self.owner[colours[inner], id1[inner]] = faces[inner]


_LAYOUTS: "weakref.WeakKeyDictionary" = weakref.WeakKeyDictionary()


def _layout(mesh) -> _Layout:
    """The mesh's layout, computed once per mesh."""
    try:
        return _LAYOUTS[mesh]
    except KeyError:
        layout = _LAYOUTS[mesh] = _Layout(mesh)
        return layout
    except TypeError:                         # a mesh that cannot be weakly referenced
        return _Layout(mesh)


class TermMap:
    """An affine map from face coefficients to a FiPy term's (matrix, rhs).

    Subclasses say which FiPy term (:meth:`fipy_term`) and how a coefficient
    splits into the parts the term is linear in (:meth:`parts`).  All maps of
    one mesh share one CSR pattern (each cell and its neighbours across
    interior faces), so maps of one variable add up with :func:`assemble`.

    Attributes
    ----------
    var : the FiPy cell variable (with its constraints) the map belongs to.
    ncolours : colours of the face colouring (probes per part).
    reused_terms : whether the probes reused FiPy terms (False: the fresh-term fallback).
    check_error : the construction check's relative difference from FiPy.
    """

    #: the term's name in messages
    kind = "term"
    #: the signs of the probe coefficients, one per part the term is linear in
    signs: tuple[float, ...] = (1.0,)

    def __init__(self, var, *, seed: int = 0):
        self.var = var
        self.mesh = mesh = var.mesh
        layout = _layout(mesh)
        self.nc, self.nf = layout.nc, layout.nf
        self.normals, self.areas = layout.normals, layout.areas
        self.indptr, self.indices, self.shape = layout.indptr, layout.indices, layout.shape
        self._rows, self._keys = layout.rows, layout.keys
        self._row_sum = layout.row_sum
        self.ncolours = layout.ncolours
        self._colours, self._owner = layout.colours, layout.owner
        self._seed = seed
        try:
            self.reused_terms = True
            self._build(reuse=True)
            self.check_error = self._check()
        except TermMapError:                # probe again, a fresh FiPy term per probe
            self.reused_terms = False
            self._build(reuse=False)
            self.check_error = self._check()

    # -- what a subclass defines -------------------------------------------------------
    def fipy_term(self, coeff: np.ndarray):
        """A fresh FiPy term with the face coefficient ``coeff``."""
        raise NotImplementedError

    def term_factory(self):
        """``(term, set_coefficient)``: one FiPy term and the setter of its coefficient."""
        raise NotImplementedError

    def parts(self, coeff: np.ndarray) -> list[np.ndarray]:
        """The coefficient (per face, or one number) split into the parts the term is
        linear in (one per sign)."""
        return [self.per_face(coeff)]

    def per_face(self, coeff) -> np.ndarray:
        """``coeff`` as an array of one value per face."""
        return np.broadcast_to(np.asarray(coeff, dtype=float), (self.nf,))

    def random_coefficient(self, rng: np.random.Generator) -> np.ndarray:
        """The construction check's coefficient."""
        return rng.uniform(0.5, 1.5, self.nf)

    def primer(self, sign: float) -> np.ndarray | None:
        """A coefficient to evaluate a reused term at before the probes of ``sign``
        (None: the probes need none)."""
        return None

    # -- probing ---------------------------------------------------------------------------
    def on_pattern(self, A: sp.csr_matrix) -> np.ndarray:
        """The entries of a FiPy matrix of this mesh on the shared pattern (``indices``)."""
        coo = A.tocoo()
        keys = coo.row.astype(np.int64) * self.nc + coo.col
        pos = np.searchsorted(self._keys, keys)
        pos = np.minimum(pos, self._keys.size - 1)
        if not np.array_equal(self._keys[pos], keys):
            raise TermMapError(f"FiPy's {self.kind} for {self.var.name!r} couples cells that "
                               "share no face: not a face term these maps can hold")
        data = np.zeros(self._keys.size)
        np.add.at(data, pos, coo.data)
        return data

    def _build(self, reuse: bool) -> None:
        nf, nc = self.nf, self.nc
        probes = [np.zeros(nf)]
        labels = [None]                                    # (part, colour, sign)
        for p, sign in enumerate(self.signs):
            for c in range(self.ncolours):
                probes.append(np.where(self._colours == c, sign, 0.0))
                labels.append((p, c, sign))
        results = self._probe(probes, labels, reuse)
        A0, b0 = results[0]
        self.A0, self.b0 = A0, b0
        wa = [([], [], []) for _ in self.signs]            # (entry, face, weight)
        wb = [([], [], []) for _ in self.signs]            # (cell, face, weight)
        for (data, rhs), label in zip(results[1:], labels[1:]):
            p, c, sign = label
            for target, values, rows in ((wa[p], data - A0, self._rows),
                                         (wb[p], rhs - b0, np.arange(nc))):
                nz = np.flatnonzero(values)
                faces = self._owner[c, rows[nz]]
                if np.any(faces < 0):
                    raise TermMapError(
                        f"FiPy's {self.kind} for {self.var.name!r}: a probe of faces of one "
                        "colour changed a row of a cell none of them touches: not a face term")
                target[0].append(nz)
                target[1].append(faces)
                target[2].append(values[nz] / sign)
        self.W_A = [self._sparse(w, self._keys.size) for w in wa]
        self.W_b = [self._sparse(w, nc) for w in wb]

    def _sparse(self, w, nrows: int) -> sp.csr_matrix:
        rows, cols, vals = (np.concatenate(x) if x else np.zeros(0) for x in w)
        return sp.csr_matrix((vals, (rows.astype(np.intp), cols.astype(np.intp))),
                             shape=(nrows, self.nf))

    def _probe(self, probes, labels, reuse: bool):
        """FiPy's (pattern data, rhs) at each probe coefficient."""
        out = []
        if not reuse:
            for coeff in probes:
                A, b = term_matrix(self.fipy_term(coeff), self.var)
                out.append((self.on_pattern(A), b))
            return out
        terms = {}
        for coeff, label in zip(probes, labels):
            key = 0 if label is None else label[0]
            if key not in terms:
                terms[key] = self.term_factory()
                primer = self.primer(self.signs[key])
                if primer is not None:
                    terms[key][1](primer)
                    term_matrix(terms[key][0], self.var)
            term, set_coefficient = terms[key]
            set_coefficient(coeff)
            A, b = term_matrix(term, self.var)
            out.append((self.on_pattern(A), b))
        return out

    def _check(self) -> float:
        """Relative difference of the map from a fresh FiPy term at a random coefficient."""
        rng = np.random.default_rng(self._seed)
        coeff = self.random_coefficient(rng)
        A, b = term_matrix(self.fipy_term(coeff), self.var)
        data, rhs = self.on_pattern(A), b
        mine, mine_b = self.matrix_data(coeff), self.rhs(coeff)
        err_A = np.max(np.abs(mine - data), initial=0.0) / max(
            np.max(np.abs(data), initial=0.0), np.max(np.abs(mine), initial=0.0), 1e-300)
        err_b = np.max(np.abs(mine_b - rhs), initial=0.0) / max(
            np.max(np.abs(rhs), initial=0.0), np.max(np.abs(mine_b), initial=0.0), 1e-300)
        self._last_check = (err_A, err_b)
        err = max(err_A, err_b)
        if not err <= CHECK_RTOL:                 # NaN fails too
            raise TermMapError(self._check_message())
        return err

    def _check_message(self) -> str:
        err_A, err_b = self._last_check
        return (f"FiPy's {self.kind} for {self.var.name!r} is not linear in its coefficient "
                f"as fipymodel.fv.term_maps assumes: at a random coefficient the map differs "
                f"from FiPy by {err_A:.2e} (matrix) and {err_b:.2e} (rhs) of the largest "
                f"entry (allowed {CHECK_RTOL:g}); assemble this term with term_matrix")

    # -- assembly ------------------------------------------------------------------------
    def matrix_data(self, coeff: np.ndarray) -> np.ndarray:
        """The matrix entries on the shared CSR pattern (``indptr``, ``indices``)."""
        data = self.A0.copy()
        for W, part in zip(self.W_A, self.parts(coeff)):
            data += W @ part
        return data

    def rhs(self, coeff: np.ndarray) -> np.ndarray:
        """The right-hand side ``b``."""
        b = self.b0.copy()
        for W, part in zip(self.W_b, self.parts(coeff)):
            b += W @ part
        return b

    def matrix(self, coeff: np.ndarray) -> sp.csr_matrix:
        """The matrix ``A`` (CSR, explicit zeros dropped as in FiPy's)."""
        return self.csr(self.matrix_data(coeff))

    def system(self, coeff: np.ndarray) -> tuple[sp.csr_matrix, np.ndarray]:
        """``(A, b)`` as ``term_matrix(term, var)`` returns them."""
        return self.matrix(coeff), self.rhs(coeff)

    def coefficient_rows(self, phi: np.ndarray) -> sp.csr_matrix:
        """d(A(k) phi - b(k))/dk (cells x faces) of a map with one part, linear in its
        face coefficient k: the chain-rule block of a coefficient that depends on the
        unknowns (a diffusivity of the field itself)."""
        if len(self.signs) != 1:
            raise ValueError(f"coefficient_rows: the {self.kind} is not linear in one "
                             "coefficient")
        phi = np.asarray(phi, dtype=float)
        return (self._row_sum @ sp.diags(phi[self.indices]) @ self.W_A[0] - self.W_b[0]).tocsr()

    def csr(self, data: np.ndarray) -> sp.csr_matrix:
        """A CSR matrix of entries ``data`` on the pattern, explicit zeros dropped."""
        A = sp.csr_matrix((data, self.indices.copy(), self.indptr.copy()), shape=self.shape)
        A.eliminate_zeros()
        return A


class DiffusionMap(TermMap):
    """``DiffusionTerm(coeff=Gamma_f)`` of ``var``: :meth:`system` of the face coefficient
    ``Gamma_f`` (nfaces,) returns ``term_matrix``'s ``(A, b)``.  For ``-DiffusionTerm``
    pass ``-Gamma_f`` (the map is linear)."""

    kind = "DiffusionTerm"

    def fipy_term(self, coeff):
        return fipy.DiffusionTerm(coeff=fipy.FaceVariable(mesh=self.mesh, value=coeff))

    def term_factory(self):
        c = fipy.FaceVariable(mesh=self.mesh, value=0.0)
        return fipy.DiffusionTerm(coeff=c), c.setValue


class UpwindConvectionMap(TermMap):
    """``UpwindConvectionTerm(coeff=normals * F / areas)`` of ``var``: :meth:`system` of
    the face fluxes ``F`` (nfaces,) returns ``term_matrix``'s ``(A, b)``.  The term is
    linear in ``max(F, 0)`` and in ``min(F, 0)`` separately."""

    kind = "UpwindConvectionTerm"
    signs = (1.0, -1.0)

    def velocity(self, flux: np.ndarray) -> np.ndarray:
        """The face velocity ``normals * F / areas`` of fluxes ``F`` (FiPy's coefficient;
        0 on faces of zero area, such as the axis of a cylindrical mesh)."""
        areas = np.where(self.areas > 0, self.areas, 1.0)
        return self.normals * np.where(self.areas > 0, self.per_face(flux) / areas, 0.0)

    def fipy_term(self, coeff):
        return fipy.UpwindConvectionTerm(
            coeff=fipy.FaceVariable(mesh=self.mesh, rank=1, value=self.velocity(coeff)))

    def term_factory(self):
        v = fipy.FaceVariable(mesh=self.mesh, rank=1, value=0.0)
        return (fipy.UpwindConvectionTerm(coeff=v),
                lambda flux: v.setValue(self.velocity(flux)))

    def primer(self, sign):
        # a reused term keeps the upwind stencil of its first evaluation: let that
        # be the stencil of a flux of this sign on every face (the positive probes
        # start with the zero flux, whose upwind stencil is that of F > 0)
        return np.full(self.nf, sign) if sign < 0 else None

    def parts(self, coeff):
        F = self.per_face(coeff)
        return [np.maximum(F, 0.0), np.minimum(F, 0.0)]

    def random_coefficient(self, rng):
        F = rng.standard_normal(self.nf)
        return np.where(rng.random(self.nf) < 0.1, 0.0, F)


def assemble(*parts) -> tuple[sp.csr_matrix, np.ndarray]:
    """The sum of maps of one variable at their coefficients, ``(A, b)``.

    ``parts`` are ``(map, coefficient)`` pairs of maps built on the same mesh;
    the entries add on their shared pattern, so the sum is one CSR matrix.
    """
    if not parts:
        raise ValueError("assemble needs at least one (map, coefficient) pair")
    first = parts[0][0]
    data, rhs = first.matrix_data(parts[0][1]), first.rhs(parts[0][1])
    for term_map, coeff in parts[1:]:
        if term_map.mesh is not first.mesh:
            raise ValueError("assemble: the maps belong to different meshes")
        data = data + term_map.matrix_data(coeff)
        rhs = rhs + term_map.rhs(coeff)
    return first.csr(data), rhs
