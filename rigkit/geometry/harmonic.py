"""Harmonic fields on triangle meshes: the weights that drive the deformers.

A harmonic field x solves the discrete Laplace equation ``(L x)_i = 0`` on every free
vertex i, with Dirichlet values on constrained vertex sets (paper §VIII; docs/architecture.md).
Split the vertices into free ``f`` and constrained ``c``; then

    (−L_ff) x_f = L_fc x_c,

and ``−L_ff`` is symmetric positive definite when every connected component holds a
constrained vertex (mean-value and uniform weights are positive; cotangent weights give
the linear finite-element stiffness matrix). It is factorized once per (mesh, constrained
set) by :class:`rigkit.geometry.linsolve.SPDSolver`; changing only the values re-uses the factor.

- :class:`HarmonicSolver` — the reusable solver (interactive editing).
- :func:`harmonic_weights` — one coordinate per handle: 1 on handle k, 0 on the others;
  columns are harmonic, rows sum to one (generalized barycentric / harmonic skinning).
- :func:`harmonic_field` — the scalar λ of spline-path deformation: 0 on a fixed set,
  1 on a handle set.

With ``weighting="cotangent"`` (or libigl's name ``"cotan"``) the result equals libigl's
``igl.harmonic(V, F, b, bc, 1)``.
With the default mean-value weights every value of a field with boundary values in [0, 1]
lies in [0, 1] (discrete maximum principle).

Real characters are split: glTF stores one vertex per (position, normal, UV) and one set
per primitive, so a surface falls apart at its UV and normal seams (CesiumMan.glb into 138
pieces, Fox.glb into 576, one per triangle). A field solved on the pieces would be
unconstrained on most of them and differ between the copies of a seam vertex. So the
solve always runs on the surface with coincident vertices merged (``weld=True``, the
default; the distance is ``weld_tol``, by default :data:`rigkit.geometry.mesh.WELD_RTOL` ×
the bounding-box diagonal) and the result is copied back to every copy: copies of a
vertex get bit-identical values. Only vertices that can be on a seam are compared (those
on an open boundary of their piece, or in no face), so on a closed mesh welding costs two
counts per vertex. ``weld=False`` solves on the mesh exactly as given.

Dirty meshes: degenerate triangles carry no weight (:mod:`rigkit.geometry.laplacian`); vertices in
no face, and any connected component without a constrained vertex, have no equation that
fixes them — a :class:`~rigkit.errors.MeshError` says how many there are and which argument
to pass, unless ``unconstrained=value`` is given: those vertices then get that value
(``np.nan`` to find and fill them yourself, or any number, or one per column).
"""

from __future__ import annotations

import threading
from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

import numpy as np

from rigkit import lazy
from rigkit.errors import MeshError, SolverError
from rigkit.geometry.laplacian import Kind, lower_edge_weights, symmetric_from_lower, weighted_degrees, weighting_kind
from rigkit.geometry.linsolve import Backend, Solves, SPDSolver
from rigkit.geometry.mesh import as_mesh, weld_tolerance
from rigkit.geometry.mesh import weld as weld_mesh
from rigkit.jit import kernel

if TYPE_CHECKING:
    import scipy.sparse as sp
    from scipy.sparse.csgraph import connected_components
else:  # imported at first use: a start-up from the cache calls none of it (rigkit.lazy)
    sp = lazy.module("scipy.sparse")
    connected_components = lazy.attribute("scipy.sparse.csgraph", "connected_components")

__all__ = ["HarmonicSolver", "harmonic_field", "harmonic_weights"]


def _vertex_sets(sets: Any, n: int, what: str = "handle") -> list[np.ndarray]:
    """Coerce a sequence of index arrays / boolean masks to sorted unique index arrays."""
    if (isinstance(sets, np.ndarray) and sets.ndim == 1) or np.isscalar(sets):
        raise MeshError(
            f"{what}s must be a sequence of vertex-index arrays or boolean masks "
            f"(one per {what}), got a single {np.asarray(sets).ndim}-D array"
        )
    out = []
    for k, s in enumerate(sets):
        a = np.asarray(s)
        if a.ndim != 1:
            raise MeshError(f"{what} {k} must be a 1-D index array or boolean mask, got shape {a.shape}")
        if a.dtype == bool:
            if len(a) != n:
                raise MeshError(f"{what} {k} is a boolean mask of length {len(a)}, the mesh has {n} vertices")
            idx = np.flatnonzero(a)
        elif a.size == 0:
            idx = np.zeros(0, dtype=np.int64)
        elif a.dtype.kind in "iu":
            idx = np.unique(a.astype(np.int64))
            if idx[0] < 0 or idx[-1] >= n:
                bad = idx[0] if idx[0] < 0 else idx[-1]
                raise MeshError(f"{what} {k} holds vertex index {bad}, outside 0..{n - 1}")
        else:
            raise MeshError(f"{what} {k} must hold integer vertex indices or booleans, got dtype {a.dtype}")
        if idx.size == 0:
            raise MeshError(f"{what} {k} is empty")
        out.append(idx)
    if not out:
        raise MeshError(f"at least one {what} set is needed, got none")
    return out


def _check_disjoint(sets: list[np.ndarray], n: int, what: str, note: str = "") -> np.ndarray:
    """Label (n,) of the set each vertex belongs to (−1: free); error on overlap."""
    label = np.full(n, -1, dtype=np.int64)
    for k, idx in enumerate(sets):
        taken = label[idx] >= 0
        if taken.any():
            j = int(label[idx[taken][0]])
            raise MeshError(
                f"{what}s {j} and {k} overlap in {int(taken.sum())} vertices (e.g. vertex {int(idx[taken][0])}){note}"
            )
        label[idx] = k
    return label


def _blocks(
    lower: sp.csr_matrix, degree: np.ndarray, free: np.ndarray, c: np.ndarray
) -> tuple[sp.csr_matrix, sp.csr_matrix]:
    """Lower triangle of ``−L_ff`` and ``L_fc`` (= ``W_fc``), both CSR, by renumbering.

    ``lower`` is W's strict lower triangle (sorted rows), ``degree`` its row sums of W.
    Free-free entries keep their order under the increasing renumbering of the free
    vertices, so each row of ``−L_ff`` is its entries ``−w`` followed by the diagonal
    (the degree): placed, never sorted, no sliced copies of the full matrix.
    """
    m, n_f = lower.shape[0], len(free)
    idx = np.int32 if max(m, lower.nnz + n_f) < 2**31 else np.int64
    rows = np.repeat(np.arange(m, dtype=idx), np.diff(lower.indptr))
    new = np.full(m, -1, dtype=idx)
    new[free] = np.arange(n_f, dtype=idx)
    r, k = np.take(new, rows), np.take(new, lower.indices)
    r_free, k_free = r >= 0, k >= 0
    ff = np.flatnonzero(r_free & k_free)
    r_ff = np.take(r, ff)
    indptr = np.zeros(n_f + 1, dtype=idx)
    np.cumsum(np.bincount(r_ff, minlength=n_f) + 1, out=indptr[1:])
    indices = np.empty(indptr[-1], dtype=idx)
    data = np.empty(indptr[-1])
    pos = np.arange(len(ff), dtype=idx) + r_ff  # r_ff diagonals come before entry ff
    indices[pos] = np.take(k, ff)
    data[pos] = -np.take(lower.data, ff)
    diag = indptr[1:] - 1
    indices[diag] = np.arange(n_f, dtype=idx)
    data[diag] = degree[free]
    a_lower = sp.csr_matrix((data, indices, indptr), shape=(n_f, n_f))
    a_lower.has_sorted_indices = True

    # a free vertex's non-free neighbours are constrained (lost ones share no edge with it)
    new_c = np.full(m, -1, dtype=idx)
    new_c[c] = np.arange(len(c), dtype=idx)
    fc = np.flatnonzero(r_free & ~k_free)  # free row, constrained column
    cf = np.flatnonzero(k_free & ~r_free)  # constrained row, free column
    l_fc = sp.csr_matrix(
        (
            np.concatenate([lower.data[fc], lower.data[cf]]),
            (np.concatenate([r[fc], k[cf]]), np.concatenate([new_c[lower.indices[fc]], new_c[rows[cf]]])),
        ),
        shape=(n_f, len(c)),
    )
    return a_lower, l_fc


@kernel
def _boundary_rhs(
    rows: np.ndarray, indptr: np.ndarray, indices: np.ndarray, data: np.ndarray, xc: np.ndarray, rhs: np.ndarray
) -> None:
    """``rhs[rows[r]] = Σ_p data[p] · xc[indices[p]]`` over row r's entries (CSR of those rows).

    Only the rows of free vertices next to a constrained one are written: the others are
    zero in every re-solve, so the caller's buffer keeps them at zero once and for all.
    """
    k = xc.shape[1]
    for r in range(rows.shape[0]):
        i = rows[r]
        for j in range(k):
            rhs[i, j] = 0.0
        for p in range(indptr[r], indptr[r + 1]):
            w, c = data[p], indices[p]
            for j in range(k):
                rhs[i, j] += w * xc[c, j]


#: the largest finite float64: ``abs(a) <= _FMAX`` is False for inf and NaN alike
_FMAX = float(np.finfo(np.float64).max)


@kernel
def _all_finite(a: np.ndarray) -> bool:
    """Whether every value of the 1-D array ``a`` is finite.

    An integer OR over the comparisons, which the compiler vectorizes (a float reduction
    it may not reorder); twice as fast as ``np.isfinite(a).all()``, which makes a mask.
    """
    bad = 0
    for i in range(a.shape[0]):
        bad |= not (abs(a[i]) <= _FMAX)
    return bad == 0


class HarmonicSolver:
    """Dirichlet problem for the mesh Laplacian, factorized once, re-solved for new values.

    Then :meth:`solve` takes one value per constrained set and :meth:`solve_vertex_values`
    one value per constrained vertex (in the order of :attr:`constrained_vertices`); both
    reuse the factorization.

    Parameters
    ----------
    vertices, faces : array_like or trimesh.Trimesh
        The mesh (``faces=None`` with a Trimesh).
    constrained_sets : sequence of array_like
        Vertex index arrays or boolean masks, pairwise disjoint (also after welding).
    weighting : str, optional
        ``"mean_value"`` (default), ``"cotangent"`` (``"cotan"``) or ``"uniform"``.
    weld : bool, optional
        Solve on the surface with coincident vertices merged and copy the result to every
        copy (default True; module docstring).
    weld_tol : float, optional
        Merge distance, absolute; default :data:`~rigkit.geometry.mesh.WELD_RTOL` × the
        bounding-box diagonal.
    unconstrained : "error" or float or array_like, optional
        What the vertices no constrained set reaches get: ``"error"`` (default) raises a
        :class:`MeshError` that counts them; a value (``np.nan``, a number, or one per
        column of the values) is given to them.
    backend : str, optional
        The sparse solver (:class:`~rigkit.geometry.linsolve.SPDSolver`).
    solves : {"many", "one"}, optional
        How many solves the factorization will serve, which ``backend="auto"`` picks for
        (:class:`~rigkit.geometry.linsolve.SPDSolver`); ``"many"`` by default, ``"one"``
        in :func:`harmonic_weights` and :func:`harmonic_field`.

    Attributes
    ----------
    n_vertices : int
        V, the caller's vertex count.
    sets : list of numpy.ndarray
        The constrained sets as sorted index arrays (caller's numbering).
    weighting : str
        The canonical weighting name.
    backend : str
        The backend in use.

    Examples
    --------
    A strip of two triangles, held at 0 on its left edge and 1 on its right edge:

    >>> v = [[0, 0, 0], [1, 0, 0], [2, 0, 0], [0, 1, 0], [1, 1, 0], [2, 1, 0]]
    >>> f = [[0, 1, 4], [0, 4, 3], [1, 2, 4], [2, 5, 4]]
    >>> solver = HarmonicSolver(v, f, [[0, 3], [2, 5]], weighting="uniform")
    >>> solver.solve([0.0, 1.0]).round(12).tolist()
    [0.0, 0.5, 1.0, 0.0, 0.5, 1.0]
    >>> solver.solve([[0.0, 2.0], [1.0, 0.0]]).shape
    (6, 2)
    """

    def __init__(
        self,
        vertices: Any,
        faces: Any,
        constrained_sets: Sequence[Any],
        *,
        weighting: Kind = "mean_value",
        weld: bool = True,
        weld_tol: float | None = None,
        unconstrained: str | float | Any = "error",
        backend: Backend | None = None,
        solves: Solves = "many",
    ) -> None:
        weighting = weighting_kind(weighting)  # type: ignore[assignment]
        v, f = as_mesh(vertices, faces)
        n = len(v)
        self.n_vertices = n
        self.weighting = weighting
        self.sets = _vertex_sets(constrained_sets, n, "constrained set")
        label = _check_disjoint(self.sets, n, "constrained set")
        # W's strict lower triangle is all the solve needs: −L_ff is degree − W_ff and
        # CHOLMOD reads a lower triangle; the full Laplacian is built only if asked for
        lower = lower_edge_weights(v, f, weighting)
        self._index: np.ndarray | None = None
        if weld:
            welded = self._welded(v, f, lower, weld_tol)
            if welded is not None:
                self._index = welded.index
                v, f = welded.vertices, welded.faces
                work_sets = [np.unique(welded.index[s]) for s in self.sets]
                label = _check_disjoint(
                    work_sets,
                    len(v),
                    "constrained set",
                    " after welding vertices that share a position (pass weld=False to keep the copies apart)",
                )
                lower = lower_edge_weights(v, f, weighting)
        m = len(v)
        degree = weighted_degrees(lower)
        self._lower, self._degree, self._laplacian = lower, degree, None

        # Components of the weight graph (degenerate faces excluded, as in L)
        _, comp = connected_components(lower, directed=False)
        constrained = label >= 0
        reached = np.zeros(comp.max() + 1 if m else 0, dtype=bool)
        reached[comp[constrained]] = True
        lost = ~reached[comp]
        self._fill = np.zeros(0)  # set below when some vertices are unconstrained
        if lost.any():
            if isinstance(unconstrained, str) or unconstrained is None:
                if unconstrained != "error":
                    raise MeshError(f"unconstrained must be 'error' or a value, got {unconstrained!r}")
                isolated = lost & (np.diff(lower.indptr) == 0) & (np.bincount(lower.indices, minlength=m) == 0)
                n_comp = len(np.unique(comp[lost]))
                if self._index is not None:  # count the caller's vertices, not welded ones
                    lost, isolated = lost[self._index], isolated[self._index]
                lost_orig, n_isolated = int(lost.sum()), int(isolated.sum())
                hint = "" if weld else "; if UV seams split the mesh, pass weld=True"
                raise MeshError(
                    f"{lost_orig} of {n} vertices are unconstrained: {n_comp} connected "
                    f"component(s) touch no constrained set ({n_isolated} vertices in no "
                    f"non-degenerate face){hint}; pass unconstrained=<value> (e.g. unconstrained=np.nan, "
                    f"then fill them) to give them that value"
                )
            try:
                self._fill = np.asarray(unconstrained, dtype=np.float64)
            except (TypeError, ValueError):
                raise MeshError(
                    f"unconstrained must be 'error' or a number (or one per column), got {unconstrained!r}"
                ) from None
            if np.isinf(self._fill).any():
                raise MeshError(f"unconstrained value must be finite or NaN, got {unconstrained!r}")
        self._lost = np.flatnonzero(lost)
        self._free = np.flatnonzero(~constrained & ~lost)
        self._c = np.flatnonzero(constrained)
        self._c_label = label[self._c]
        a_lower, l_fc = _blocks(lower, degree, self._free, self._c)
        self._solver = SPDSolver(a_lower, backend=backend, lower=True, solves=solves)
        self.backend = self._solver.backend
        self._m = m
        # A re-solve is a product over a few rows, the solve, one finiteness check and one
        # gather: L_fc's rows are kept in the factor's numbering (SPDSolver.order), and
        # the field is read out of [free solution; constrained values; fill value] through
        # one index per caller's vertex (welding's copies included), instead of permuting,
        # scattering and copying. Only the free vertices next to a constrained one have a
        # nonzero right-hand side: their rows of L_fc are all the product computes.
        n_f, n_c = len(self._free), len(self._c)
        order = self._solver.order
        ordered = sp.csr_matrix(l_fc[order])
        self._rhs_rows = np.flatnonzero(np.diff(ordered.indptr)).astype(np.intp)
        ring = ordered[self._rhs_rows]
        self._rhs_ptr, self._rhs_idx = ring.indptr.astype(np.intp), ring.indices.astype(np.intp)
        self._rhs_val = np.ascontiguousarray(ring.data, dtype=np.float64)
        # for the last column count k: (right-hand side, stacked solution) buffers,
        # reused by every re-solve (the returned field is always a new array); the lock
        # keeps two threads from sharing them, since the kernels release the GIL
        self._buffers: tuple[np.ndarray, np.ndarray] | None = None
        self._lock = threading.Lock()
        src = np.empty(m, dtype=np.intp)
        src[self._free[order]] = np.arange(n_f)
        src[self._c] = n_f + np.arange(n_c)
        src[self._lost] = n_f + n_c
        self._src = src if self._index is None else src[self._index]

    @staticmethod
    def _welded(v: np.ndarray, f: np.ndarray, lower: sp.csr_matrix, tol: float | None) -> Any:
        """The welded mesh, or None when no vertex merges.

        A copy of a seam vertex lies on an open boundary of its piece (or in no face), so
        only those are compared: a vertex inside a manifold fan has as many faces as edges,
        one on a boundary has one edge more per boundary it touches. On a closed mesh this
        is two counts per vertex instead of a search over all of them.
        """
        n = len(v)
        n_faces = np.bincount(f.reshape(-1), minlength=n)
        n_edges = np.diff(lower.indptr) + np.bincount(lower.indices, minlength=n)
        candidates = np.flatnonzero((n_faces != n_edges) | (n_faces == 0))
        if len(candidates) < 2:
            return None
        w = weld_mesh(v, f, tol=weld_tolerance(v) if tol is None else tol, among=candidates)
        return w if len(w.vertices) < n else None

    @property
    def laplacian(self) -> sp.csr_matrix:
        """The Laplacian ``L`` (CSR) of the solved — possibly welded — mesh (built on first use).

        Returns
        -------
        scipy.sparse.csr_matrix
            (W, W), W the solved mesh's vertex count.

        Examples
        --------
        >>> v = [[0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0]]
        >>> HarmonicSolver(v, [[0, 1, 2], [3, 5, 4]], [[0], [5]]).laplacian.shape  # welded: 4 vertices
        (4, 4)
        """
        if self._laplacian is None:
            self._laplacian = symmetric_from_lower(self._lower, -self._degree)
        return self._laplacian

    @property
    def constrained_vertices(self) -> np.ndarray:
        """Constrained vertices (of the solved mesh), ordered as :meth:`solve_vertex_values` expects.

        When nothing merged in welding these are the caller's vertex indices.

        Returns
        -------
        numpy.ndarray
            (C,) int64 vertex indices.

        Examples
        --------
        >>> v, f = [[0, 0, 0], [1, 0, 0], [0, 1, 0]], [[0, 1, 2]]
        >>> HarmonicSolver(v, f, [[2], [0]]).constrained_vertices.tolist()
        [0, 2]
        """
        return self._c

    @property
    def unconstrained_vertices(self) -> np.ndarray:
        """Caller's vertices that no constraint reaches (they get the ``unconstrained`` value).

        Returns
        -------
        numpy.ndarray
            Sorted int64 vertex indices.

        Examples
        --------
        >>> v = [[0, 0, 0], [1, 0, 0], [0, 1, 0], [5, 0, 0]]
        >>> s = HarmonicSolver(v, [[0, 1, 2]], [[0], [1]], unconstrained=np.nan)
        >>> s.unconstrained_vertices.tolist(), s.solve([0.0, 1.0]).tolist()[3]
        ([3], nan)
        """
        if self._index is None:
            return self._lost
        return np.flatnonzero(np.isin(self._index, self._lost))

    def solve(self, values: Any) -> np.ndarray:
        """Field for one value per constrained set.

        Parameters
        ----------
        values : array_like
            (n_sets,) or (n_sets, k): the value(s) of each set.

        Returns
        -------
        numpy.ndarray
            (V,) or (V, k) float64 field on the caller's vertices.

        Examples
        --------
        >>> v, f = [[0, 0, 0], [1, 0, 0], [0, 1, 0]], [[0, 1, 2]]
        >>> HarmonicSolver(v, f, [[0], [1]], weighting="uniform").solve([0.0, 1.0]).round(12).tolist()
        [0.0, 1.0, 0.5]
        """
        val = np.asarray(values, dtype=np.float64)
        if val.ndim not in (1, 2) or val.shape[0] != len(self.sets):
            raise MeshError(
                f"values must have shape ({len(self.sets)},) or ({len(self.sets)}, k) "
                f"(one row per constrained set), got {val.shape}"
            )
        return self.solve_vertex_values(val[self._c_label])

    def solve_vertex_values(self, values: Any) -> np.ndarray:
        """Field for one value per constrained vertex.

        Parameters
        ----------
        values : array_like
            (C,) or (C, k), in the order of :attr:`constrained_vertices`.

        Returns
        -------
        numpy.ndarray
            (V,) or (V, k) float64 field on the caller's vertices.

        Examples
        --------
        >>> v, f = [[0, 0, 0], [1, 0, 0], [0, 1, 0]], [[0, 1, 2]]
        >>> s = HarmonicSolver(v, f, [[0, 1]], weighting="uniform")
        >>> s.solve_vertex_values([2.0, 4.0]).round(12).tolist()
        [2.0, 4.0, 3.0]
        """
        xc = np.asarray(values, dtype=np.float64)
        n_f, n_c = len(self._free), len(self._c)
        if xc.ndim not in (1, 2) or xc.shape[0] != n_c:
            raise MeshError(f"values must have shape ({n_c},) or ({n_c}, k), got {xc.shape}")
        cols = np.ascontiguousarray(xc.reshape(n_c, -1))
        k = cols.shape[1]
        fill = np.zeros(k)
        if len(self._lost):
            try:
                fill = np.ascontiguousarray(np.broadcast_to(self._fill, xc.shape[1:]), dtype=np.float64).reshape(k)
            except ValueError:
                raise MeshError(
                    f"unconstrained value of shape {self._fill.shape} does not match {xc.shape[1:] or 'a scalar field'}"
                ) from None
        out = np.empty((len(self._src), k))
        with self._lock:
            if self._buffers is None or self._buffers[0].shape[1] != k:
                self._buffers = (np.zeros((n_f, k)), np.empty((n_f + n_c + 1, k)))
            rhs, stacked = self._buffers
            # the field is read out of [free solution; constrained values; fill value]
            if n_f and k:
                _boundary_rhs(self._rhs_rows, self._rhs_ptr, self._rhs_idx, self._rhs_val, cols, rhs)
                # unchecked: the check below covers the solution and the values in one pass
                self._solver.solve_ordered(rhs, stacked[:n_f], check_finite=False)
            stacked[n_f : n_f + n_c] = cols
            stacked[-1] = fill
            finite = _all_finite(stacked[: n_f + n_c].reshape(-1))  # not the fill: NaN on request
            np.take(stacked, self._src, axis=0, out=out, mode="clip")  # unbuffered; src is in range
        if not finite:
            if not np.isfinite(cols).all():
                raise MeshError("boundary values must be finite")
            raise SolverError(
                f"harmonic solve gave non-finite values for finite boundary values (largest |value| "
                f"{float(np.abs(cols).max()):g}): they overflow float64, or the weights make the system singular"
            )
        return out.reshape(len(self._src), *xc.shape[1:])

    def __repr__(self) -> str:
        return (
            f"HarmonicSolver(n_vertices={self.n_vertices}, n_sets={len(self.sets)}, "
            f"weighting={self.weighting!r}, backend={self.backend!r})"
        )


def harmonic_weights(
    vertices: Any, faces: Any, handles: Sequence[Any], *, weighting: Kind = "mean_value", **options: Any
) -> np.ndarray:
    """Harmonic coordinates: column k is 1 on handle k, 0 on the other handles.

    Every column is harmonic on the free vertices and, since the constant is harmonic,
    rows sum to one (to rounding). Equals ``igl.harmonic(V, F, b, bc, 1)`` for
    ``weighting="cotangent"`` (``"cotan"``). Solved on the welded surface by default, so
    all copies of a seam vertex get the same row.

    Parameters
    ----------
    vertices, faces : array_like or trimesh.Trimesh
        The mesh.
    handles : sequence of array_like
        n vertex index arrays or boolean masks, pairwise disjoint.
    weighting : str, optional
        ``"mean_value"`` (default), ``"cotangent"`` (``"cotan"``) or ``"uniform"``.
    **options
        Passed to :class:`HarmonicSolver`: ``weld``, ``weld_tol``, ``unconstrained``,
        ``backend``, ``solves`` (``"one"`` here by default).

    Returns
    -------
    numpy.ndarray
        (V, n) float64.

    Examples
    --------
    >>> v = [[0, 0, 0], [1, 0, 0], [2, 0, 0], [0, 1, 0], [1, 1, 0], [2, 1, 0]]
    >>> f = [[0, 1, 4], [0, 4, 3], [1, 2, 4], [2, 5, 4]]
    >>> w = harmonic_weights(v, f, [[0, 3], [2, 5]])
    >>> w.shape, np.allclose(w.sum(axis=1), 1.0)
    ((6, 2), True)
    """
    # one solve (all handles' columns at once) on one factorization: the fastest to factor
    solver = HarmonicSolver(vertices, faces, handles, weighting=weighting, **{"solves": "one", **options})
    return solver.solve(np.eye(len(solver.sets)))


def harmonic_field(
    vertices: Any, faces: Any, zero_set: Any, one_set: Any, *, weighting: Kind = "mean_value", **options: Any
) -> np.ndarray:
    """Scalar harmonic field: 0 on ``zero_set``, 1 on ``one_set`` (the spline path's λ).

    Parameters
    ----------
    vertices, faces : array_like or trimesh.Trimesh
        The mesh.
    zero_set, one_set : array_like
        Disjoint vertex index arrays or boolean masks.
    weighting : str, optional
        As for :func:`harmonic_weights`.
    **options
        As for :func:`harmonic_weights`.

    Returns
    -------
    numpy.ndarray
        (V,) float64; in [0, 1] for the mean-value and uniform weightings.

    Examples
    --------
    >>> v = [[0, 0, 0], [1, 0, 0], [2, 0, 0], [0, 1, 0], [1, 1, 0], [2, 1, 0]]
    >>> f = [[0, 1, 4], [0, 4, 3], [1, 2, 4], [2, 5, 4]]
    >>> harmonic_field(v, f, [0, 3], [2, 5], weighting="uniform").round(12).tolist()
    [0.0, 0.5, 1.0, 0.0, 0.5, 1.0]
    """
    solver = HarmonicSolver(vertices, faces, [zero_set, one_set], weighting=weighting, **{"solves": "one", **options})
    return solver.solve(np.array([0.0, 1.0]))
