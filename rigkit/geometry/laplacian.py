"""Discrete Laplace–Beltrami operators of triangle meshes.

``L = W − diag(W·1)`` with a symmetric edge-weight matrix ``W`` (zero diagonal). ``L`` is
symmetric, its rows sum to zero and, for non-negative weights (and for cotangent weights,
which are the linear finite-element stiffness matrix), it is negative semi-definite: the
sign convention of libigl's ``igl.cotmatrix``.

Weights (``kind``):

- ``"mean_value"`` (the paper's default; docs/architecture.md): Floater's mean-value weights
  (Floater 2003, "Mean value coordinates")
  w_ij = (tan(δ_ij/2) + tan(γ_ij/2)) / |p_i − p_j|, δ and γ the angles at p_i of the two
  triangles on edge ij, made symmetric as (w_ij + w_ji)/2. Always positive, so a
  Dirichlet solution obeys the maximum principle. A per-row normalization would not
  change the harmonic solution; the symmetrization does, and rigkit uses it everywhere.
- ``"cotangent"`` (or ``"cotan"``, libigl's name): w_ij = ½ (cot α_ij + cot β_ij), α, β the
  angles opposite edge ij (Pinkall & Polthier 1993; equal to ``igl.cotmatrix``). Negative
  on obtuse triangles.
- ``"uniform"``: w_ij = 1 for every edge (graph Laplacian).

Real meshes: on an open boundary an edge has one triangle and gets that triangle's term
only; on a non-manifold edge the terms of all its triangles add up; duplicated faces add
twice (as in libigl). **Degenerate triangles** (a repeated vertex index, or twice the area
≤ :data:`rigkit.geometry.mesh.DEGENERATE_RTOL` × longest edge², see
:func:`rigkit.geometry.mesh.degenerate_faces`) contribute nothing — their angles are undefined and
would produce inf/NaN — so no NaN or inf ever reaches ``W``. A vertex all of whose faces are
degenerate therefore has an empty row, like a vertex in no face. A kept sliver may still
have an angle within ~1e-9 of 180°; tan(α/2) is evaluated in a form free of cancellation
there, so its (large, finite) mean-value weight is accurate.

Assembly: one vectorized pass over the triangles gives each triangle's term on each of its
edges; the terms are summed once per edge into the strict lower triangle of ``W`` (exactly
symmetric by construction), and ``W`` / ``L`` are placed from it into sorted CSR without
a second sort. The harmonic solver uses the triangle directly (:mod:`rigkit.geometry.harmonic`)
through :func:`lower_edge_weights`, :func:`weighted_degrees` and :func:`symmetric_from_lower`.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any, Literal

import numpy as np

from rigkit import lazy
from rigkit.errors import MeshError
from rigkit.geometry.mesh import as_mesh, face_geometry

if TYPE_CHECKING:
    import scipy.sparse as sp
else:  # imported at first use: a start-up from the cache calls none of it (rigkit.lazy)
    sp = lazy.module("scipy.sparse")

__all__ = [
    "ALIASES",
    "KINDS",
    "Kind",
    "edge_weights",
    "laplacian",
    "lower_edge_weights",
    "symmetric_from_lower",
    "weighted_degrees",
    "weighting_kind",
]

Kind = Literal["mean_value", "cotangent", "cotan", "uniform"]
#: The weightings, by their canonical names.
KINDS: tuple[str, ...] = ("mean_value", "cotangent", "uniform")
#: Other accepted names: libigl (and most of the literature) says "cotan".
ALIASES: dict[str, str] = {"cotan": "cotangent"}


def weighting_kind(kind: str) -> str:
    """The canonical name of a weighting (``"cotan"`` → ``"cotangent"``).

    Parameters
    ----------
    kind : str
        One of :data:`KINDS` or :data:`ALIASES`.

    Returns
    -------
    str
        An entry of :data:`KINDS`.

    Raises
    ------
    MeshError
        For any other value; the message lists the accepted names.

    Examples
    --------
    >>> weighting_kind("cotan"), weighting_kind("mean_value")
    ('cotangent', 'mean_value')
    """
    if isinstance(kind, str):
        if kind in KINDS:
            return kind
        if kind in ALIASES:
            return ALIASES[kind]
    raise MeshError(f"unknown weighting {kind!r}; expected one of {KINDS + tuple(ALIASES)}")


_NEXT, _PREV = [1, 2, 0], [2, 0, 1]


def _face_edge_terms(v: np.ndarray, f: np.ndarray, kind: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Each kept triangle's weight on each of its edges: (hi, lo, value), (3, F_kept) each.

    Edge c joins corners c+1 and c+2; ``hi > lo`` are its vertex indices, so summing the
    values per (hi, lo) gives the strict lower triangle of ``W``.
    """
    kind = weighting_kind(kind)
    _, len2, dbl_area, degenerate = face_geometry(v, f)
    # contiguous rows per corner, in the index type the sparse matrices will use
    ft = f.T.astype(np.int32 if len(v) < 2**31 else np.int64)
    if degenerate.any():
        keep = ~degenerate
        ft, len2, dbl_area = ft[:, keep], len2[:, keep], dbl_area[keep]
    a, b = ft[_NEXT], ft[_PREV]
    lo, hi = np.minimum(a, b), np.maximum(a, b)
    if kind == "uniform":
        return hi, lo, np.ones(lo.shape)
    # law of cosines: d[c] = |a|² + |b|² − |a − b|² = 2 a·b for the edges a, b leaving corner c
    d = np.empty_like(len2)
    for c in range(3):
        np.add(len2[_NEXT[c]], len2[_PREV[c]], out=d[c])
    d -= len2
    if kind == "cotangent":
        # ½ cot of the angle at corner c weights the opposite edge: a·b / (2 |a × b|)
        return hi, lo, d / (4.0 * dbl_area)
    # mean value: tan(α/2) = |a×b| / (|a||b| + a·b) = (|a||b| − a·b) / |a×b|; each form is
    # free of cancellation on its side of 90° (the first divides by ~0 near 180°, where a
    # kept sliver can still have an angle), so acute corners use the first, obtuse the second
    ab = np.sqrt(len2[_NEXT] * len2[_PREV])
    half_d = 0.5 * d
    acute = d >= 0
    tan_half = np.where(acute, dbl_area, ab - half_d) / np.where(acute, ab + half_d, dbl_area)
    # corner c+1 and corner c+2 both weight edge c by tan/|edge|; W = (w + wᵀ)/2 halves them
    return hi, lo, 0.5 * (tan_half[_NEXT] + tan_half[_PREV]) / np.sqrt(len2)


def lower_edge_weights(vertices: Any, faces: Any = None, kind: Kind = "mean_value") -> sp.csr_matrix:
    """Strict lower triangle of the edge-weight matrix ``W`` (CSR, sorted, no stored zeros).

    One value per edge, so ``W`` built from it is exactly symmetric; the solvers use it
    directly (CHOLMOD reads a lower triangle), and :func:`symmetric_from_lower` makes
    ``W`` or ``L`` from it.

    Parameters
    ----------
    vertices, faces : array_like or trimesh.Trimesh
        The mesh (see :func:`rigkit.geometry.mesh.as_mesh`).
    kind : str, optional
        The weighting (module docstring; ``"cotan"`` is ``"cotangent"``).

    Returns
    -------
    scipy.sparse.csr_matrix
        (V, V), entries only below the diagonal.

    Examples
    --------
    >>> t = lower_edge_weights([[0, 0, 0], [1, 0, 0], [0, 1, 0]], [[0, 1, 2]], "uniform")
    >>> t.toarray().tolist()
    [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [1.0, 1.0, 0.0]]
    """
    if isinstance(faces, str):  # lower_edge_weights(mesh, "cotangent")
        faces, kind = None, faces
    v, f = as_mesh(vertices, faces)
    name = weighting_kind(kind)
    n = len(v)
    rows, cols, val = _face_edge_terms(v, f, name)
    lower = sp.csr_matrix((val.reshape(-1), (rows.reshape(-1), cols.reshape(-1))), shape=(n, n))
    lower.sum_duplicates()  # canonical: sorted columns, one entry per edge
    if name == "uniform":
        lower.data[:] = 1.0
    elif not lower.data.all():  # exact zeros (e.g. right angles on both sides): no edge
        lower.eliminate_zeros()
    return lower


def symmetric_from_lower(lower: sp.csr_matrix, diagonal: np.ndarray | None = None) -> sp.csr_matrix:
    """``T + Tᵀ`` (+ ``diag(diagonal)``, zeros left out) for a strict lower triangle ``T``.

    Canonical CSR in one pass: row i is row i of ``T`` (columns < i), the diagonal, then
    row i of ``Tᵀ`` (columns > i); both parts are already sorted, so they are placed.

    Parameters
    ----------
    lower : scipy.sparse.csr_matrix
        (V, V) strict lower triangle with sorted rows, e.g. :func:`lower_edge_weights`.
    diagonal : numpy.ndarray, optional
        (V,) values for the diagonal.

    Returns
    -------
    scipy.sparse.csr_matrix
        (V, V) symmetric, canonical.

    Examples
    --------
    >>> import scipy.sparse as sp
    >>> t = sp.csr_matrix([[0.0, 0], [2, 0]])
    >>> symmetric_from_lower(t, np.array([-2.0, -2.0])).toarray().tolist()
    [[-2.0, 2.0], [2.0, -2.0]]
    """
    n = lower.shape[0]
    upper = lower.tocsc()  # its CSC arrays are the CSR arrays of Tᵀ
    n_up, n_lo = np.diff(upper.indptr), np.diff(lower.indptr)
    has_diag = np.zeros(n, dtype=np.int64) if diagonal is None else (diagonal != 0).astype(np.int64)
    indptr = np.zeros(n + 1, dtype=np.int64)
    np.cumsum(n_lo + has_diag + n_up, out=indptr[1:])
    nnz = int(indptr[-1])
    idx_dtype = np.int32 if max(nnz, n) < 2**31 else np.int64
    indices = np.empty(nnz, dtype=idx_dtype)
    data = np.empty(nnz)
    start = indptr[:-1]
    pos = np.repeat(start - lower.indptr[:-1], n_lo) + np.arange(lower.nnz)
    indices[pos], data[pos] = lower.indices, lower.data
    pos = np.repeat(start + n_lo + has_diag - upper.indptr[:-1], n_up) + np.arange(upper.nnz)
    indices[pos], data[pos] = upper.indices, upper.data
    if diagonal is not None:
        rows = np.flatnonzero(has_diag)
        pos = start[rows] + n_lo[rows]
        indices[pos], data[pos] = rows, diagonal[rows]
    out = sp.csr_matrix((data, indices, indptr.astype(idx_dtype, copy=False)), shape=(n, n))
    out.has_sorted_indices = True
    out.has_canonical_format = True
    return out


def weighted_degrees(lower: sp.csr_matrix) -> np.ndarray:
    """Row sums of ``T + Tᵀ`` for a strict lower triangle ``T``: weighted vertex degrees.

    Parameters
    ----------
    lower : scipy.sparse.csr_matrix
        (V, V) strict lower triangle.

    Returns
    -------
    numpy.ndarray
        (V,) float64, ``W · 1``.

    Examples
    --------
    >>> t = lower_edge_weights([[0, 0, 0], [1, 0, 0], [0, 1, 0]], [[0, 1, 2]], "uniform")
    >>> weighted_degrees(t).tolist()
    [2.0, 2.0, 2.0]
    """
    n = lower.shape[0]
    rows = np.repeat(np.arange(n), np.diff(lower.indptr))
    return np.bincount(rows, lower.data, minlength=n) + np.bincount(lower.indices, lower.data, minlength=n)


def edge_weights(vertices: Any, faces: Any = None, kind: Kind = "mean_value") -> sp.csr_matrix:
    """Symmetric edge-weight matrix ``W`` (zero diagonal) of the chosen ``kind``.

    See the module docstring for the formulas and for how degenerate triangles are treated.

    Parameters
    ----------
    vertices, faces : array_like or trimesh.Trimesh
        ``edge_weights(V, F, kind)`` or ``edge_weights(trimesh_mesh, kind=kind)``.
    kind : str, optional
        ``"mean_value"`` (default), ``"cotangent"`` / ``"cotan"`` or ``"uniform"``.

    Returns
    -------
    scipy.sparse.csr_matrix
        (V, V), symmetric.

    Examples
    --------
    >>> w = edge_weights([[0, 0, 0], [1, 0, 0], [0, 1, 0]], [[0, 1, 2]], "cotan")
    >>> np.round(w.toarray(), 12).tolist()
    [[0.0, 0.5, 0.5], [0.5, 0.0, 0.0], [0.5, 0.0, 0.0]]
    """
    return symmetric_from_lower(lower_edge_weights(vertices, faces, kind))


def laplacian(vertices: Any, faces: Any = None, kind: Kind = "mean_value") -> sp.csr_matrix:
    """Discrete Laplace–Beltrami matrix ``L = W − diag(W·1)``.

    Negative semi-definite, rows summing to zero; for ``kind="cotangent"`` (``"cotan"``)
    equal to ``igl.cotmatrix(V, F)``.

    Parameters
    ----------
    vertices, faces : array_like or trimesh.Trimesh
        ``laplacian(V, F, kind)`` or ``laplacian(mesh, kind=kind)``.
    kind : str, optional
        ``"mean_value"`` (default), ``"cotangent"`` / ``"cotan"`` or ``"uniform"``.

    Returns
    -------
    scipy.sparse.csr_matrix
        (V, V), symmetric.

    Examples
    --------
    >>> L = laplacian([[0, 0, 0], [1, 0, 0], [0, 1, 0]], [[0, 1, 2]], "uniform")
    >>> L.toarray().tolist()
    [[-2.0, 1.0, 1.0], [1.0, -2.0, 1.0], [1.0, 1.0, -2.0]]
    """
    lower = lower_edge_weights(vertices, faces, kind)
    return symmetric_from_lower(lower, -weighted_degrees(lower))
