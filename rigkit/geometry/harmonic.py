"""Harmonic fields on triangle meshes: the weights that drive the deformers.

A harmonic field x solves the discrete Laplace equation ``(L x)_i = 0`` on every free
vertex i, with Dirichlet values on constrained vertex sets (paper §VIII; DESIGN.md §2).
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

With ``weighting="cotangent"`` the result equals libigl's ``igl.harmonic(V, F, b, bc, 1)``.
With the default mean-value weights every value of a field with boundary values in [0, 1]
lies in [0, 1] (discrete maximum principle).

Dirty meshes: degenerate triangles carry no weight (:mod:`rigkit.geometry.laplacian`); vertices in
no face, and any connected component without a constrained vertex, have no equation that
fixes them — an error says how many there are, unless ``unconstrained=value`` assigns them
a value. UV seams split a character into pieces that share positions: ``weld=True``
solves on the mesh welded by position and maps the result back to every copy.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import connected_components

from rigkit.errors import MeshError
from rigkit.geometry.laplacian import KINDS, Kind, _degrees, _lower_weights, _symmetric
from rigkit.geometry.linsolve import Backend, SPDSolver
from rigkit.geometry.mesh import as_mesh, weld as _weld

__all__ = ["HarmonicSolver", "harmonic_weights", "harmonic_field"]


def _vertex_sets(sets: Any, n: int, what: str = "handle") -> list[np.ndarray]:
    """Coerce a sequence of index arrays / boolean masks to sorted unique index arrays."""
    if isinstance(sets, np.ndarray) and sets.ndim == 1 or np.isscalar(sets):
        raise MeshError(f"{what}s must be a sequence of vertex-index arrays or boolean masks "
                        f"(one per {what}), got a single {np.asarray(sets).ndim}-D array")
    out = []
    for k, s in enumerate(sets):
        a = np.asarray(s)
        if a.ndim != 1:
            raise MeshError(f"{what} {k} must be a 1-D index array or boolean mask, "
                            f"got shape {a.shape}")
        if a.dtype == bool:
            if len(a) != n:
                raise MeshError(f"{what} {k} is a boolean mask of length {len(a)}, "
                                f"the mesh has {n} vertices")
            idx = np.flatnonzero(a)
        elif a.size == 0:
            idx = np.zeros(0, dtype=np.int64)
        elif a.dtype.kind in "iu":
            idx = np.unique(a.astype(np.int64))
            if idx[0] < 0 or idx[-1] >= n:
                bad = idx[0] if idx[0] < 0 else idx[-1]
                raise MeshError(f"{what} {k} holds vertex index {bad}, outside 0..{n - 1}")
        else:
            raise MeshError(f"{what} {k} must hold integer vertex indices or booleans, "
                            f"got dtype {a.dtype}")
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
            raise MeshError(f"{what}s {j} and {k} overlap in {int(taken.sum())} vertices "
                            f"(e.g. vertex {int(idx[taken][0])}){note}")
        label[idx] = k
    return label


def _blocks(lower: sp.csr_matrix, degree: np.ndarray, free: np.ndarray, c: np.ndarray):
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
    pos = np.arange(len(ff), dtype=idx) + r_ff   # r_ff diagonals come before entry ff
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
    fc = np.flatnonzero(r_free & ~k_free)             # free row, constrained column
    cf = np.flatnonzero(k_free & ~r_free)             # constrained row, free column
    l_fc = sp.csr_matrix(
        (np.concatenate([lower.data[fc], lower.data[cf]]),
         (np.concatenate([r[fc], k[cf]]),
          np.concatenate([new_c[lower.indices[fc]], new_c[rows[cf]]]))), shape=(n_f, len(c)))
    return a_lower, l_fc


class HarmonicSolver:
    """Dirichlet problem for the mesh Laplacian, factorized once, re-solved for new values.

    ``HarmonicSolver(vertices, faces, constrained_sets, weighting=...)``; ``vertices`` may be
    a ``trimesh.Trimesh`` with ``faces=None``. ``constrained_sets`` is a sequence of vertex
    index arrays or boolean masks, pairwise disjoint. Then

    - :meth:`solve` ``(values)`` — one value per set, (n_sets,) or (n_sets, k) →
      field (V,) or (V, k);
    - :meth:`solve_vertex_values` ``(values)`` — one value per constrained vertex, in the
      order of :attr:`constrained_vertices`.

    Options: ``weighting`` in ``("mean_value", "cotangent", "uniform")``;
    ``weld=True`` (with ``weld_tol``) solves on the mesh welded by position and copies
    the result to every duplicate; ``unconstrained`` is ``"error"`` (default: a
    :class:`MeshError` counts the vertices no constraint reaches) or a value (scalar, or
    one per column) given to those vertices; ``backend`` picks the sparse solver.

    Attributes: ``n_vertices``, ``sets`` (index arrays, caller's vertex numbering),
    ``constrained_vertices``, ``unconstrained_vertices`` (given the fill value),
    ``laplacian`` (on the solved — possibly welded — mesh; built on first access, the
    solve itself needs only W's lower triangle), ``backend``.
    """

    def __init__(self, vertices: Any, faces: Any, constrained_sets: Sequence[Any], *,
                 weighting: Kind = "mean_value", weld: bool = False, weld_tol: float = 0.0,
                 unconstrained: str | float | Any = "error", backend: Backend | None = None):
        if weighting not in KINDS:
            raise MeshError(f"unknown weighting {weighting!r}; expected one of {KINDS}")
        v, f = as_mesh(vertices, faces)
        n = len(v)
        self.n_vertices = n
        self.weighting = weighting
        self.sets = _vertex_sets(constrained_sets, n, "constrained set")
        label = _check_disjoint(self.sets, n, "constrained set")
        if weld:
            w = _weld(v, f, tol=weld_tol)
            self._index = w.index
            v, f = w.vertices, w.faces
            work_sets = [np.unique(w.index[s]) for s in self.sets]
            label = _check_disjoint(work_sets, len(v), "constrained set",
                                    " after welding vertices that share a position")
        else:
            self._index = None
        m = len(v)
        # W's strict lower triangle is all the solve needs: −L_ff is degree − W_ff and
        # CHOLMOD reads a lower triangle; the full Laplacian is built only if asked for
        lower = _lower_weights(v, f, weighting)
        degree = _degrees(lower)
        self._lower, self._degree, self._laplacian = lower, degree, None

        # Components of the weight graph (degenerate faces excluded, as in L)
        _, comp = connected_components(lower, directed=False)
        constrained = label >= 0
        reached = np.zeros(comp.max() + 1 if m else 0, dtype=bool)
        reached[comp[constrained]] = True
        lost = ~reached[comp]
        if lost.any():
            if isinstance(unconstrained, str) or unconstrained is None:
                if unconstrained != "error":
                    raise MeshError(f"unconstrained must be 'error' or a value, got {unconstrained!r}")
                isolated = lost & (np.diff(lower.indptr) == 0) & (
                    np.bincount(lower.indices, minlength=m) == 0)
                n_comp = len(np.unique(comp[lost]))
                if self._index is not None:  # count the caller's vertices, not welded ones
                    lost, isolated = lost[self._index], isolated[self._index]
                lost_orig, isolated = int(lost.sum()), int(isolated.sum())
                hint = "" if weld else "; if UV seams split the mesh, try weld=True"
                raise MeshError(
                    f"{lost_orig} of {n} vertices are unconstrained: {n_comp} connected "
                    f"component(s) touch no constrained set ({isolated} vertices in no "
                    f"non-degenerate face){hint}; or pass unconstrained=<value> to give them a value")
            try:
                self._fill = np.asarray(unconstrained, dtype=np.float64)
            except (TypeError, ValueError):
                raise MeshError(f"unconstrained must be 'error' or a number (or one per "
                                f"column), got {unconstrained!r}") from None
            if not np.isfinite(self._fill).all():
                raise MeshError(f"unconstrained value must be finite, got {unconstrained!r}")
        else:
            self._fill = None
        self._lost = np.flatnonzero(lost)
        self._free = np.flatnonzero(~constrained & ~lost)
        self._c = np.flatnonzero(constrained)
        self._c_label = label[self._c]
        a_lower, self._l_fc = _blocks(lower, degree, self._free, self._c)
        self._solver = SPDSolver(a_lower, backend=backend, lower=True)
        self.backend = self._solver.backend
        self._m = m

    @property
    def laplacian(self) -> sp.csr_matrix:
        """The Laplacian ``L`` (CSR) of the solved — possibly welded — mesh (built on first use)."""
        if self._laplacian is None:
            self._laplacian = _symmetric(self._lower, -self._degree)
        return self._laplacian

    @property
    def constrained_vertices(self) -> np.ndarray:
        """Constrained vertices (of the solved mesh), ordered as :meth:`solve_vertex_values` expects.

        Without welding these are the caller's vertex indices.
        """
        return self._c

    @property
    def unconstrained_vertices(self) -> np.ndarray:
        """Caller's vertices that no constraint reaches (they get the ``unconstrained`` value)."""
        if self._index is None:
            return self._lost
        return np.flatnonzero(np.isin(self._index, self._lost))

    def solve(self, values: Any) -> np.ndarray:
        """Field for one value per constrained set: (n_sets,) → (V,), (n_sets, k) → (V, k)."""
        val = np.asarray(values, dtype=np.float64)
        if val.ndim not in (1, 2) or val.shape[0] != len(self.sets):
            raise MeshError(f"values must have shape ({len(self.sets)},) or ({len(self.sets)}, k) "
                            f"(one row per constrained set), got {val.shape}")
        return self.solve_vertex_values(val[self._c_label])

    def solve_vertex_values(self, values: Any) -> np.ndarray:
        """Field for one value per constrained vertex (order of :attr:`constrained_vertices`)."""
        xc = np.asarray(values, dtype=np.float64)
        if xc.ndim not in (1, 2) or xc.shape[0] != len(self._c):
            raise MeshError(f"values must have shape ({len(self._c)},) or ({len(self._c)}, k), "
                            f"got {xc.shape}")
        if not np.isfinite(xc).all():
            raise MeshError("boundary values must be finite")
        x = np.empty((self._m,) + xc.shape[1:])
        x[self._c] = xc
        x[self._free] = self._solver.solve(self._l_fc @ xc)
        if len(self._lost):
            try:
                x[self._lost] = np.broadcast_to(self._fill, xc.shape[1:])
            except ValueError:
                raise MeshError(f"unconstrained value of shape {self._fill.shape} does not match "
                                f"{xc.shape[1:] or 'a scalar field'}") from None
        return x if self._index is None else x[self._index]

    def __repr__(self) -> str:
        return (f"HarmonicSolver(n_vertices={self.n_vertices}, n_sets={len(self.sets)}, "
                f"weighting={self.weighting!r}, backend={self.backend!r})")


def harmonic_weights(vertices: Any, faces: Any, handles: Sequence[Any], *,
                     weighting: Kind = "mean_value", **options: Any) -> np.ndarray:
    """Harmonic coordinates (V, n): column k is 1 on handle k, 0 on the other handles.

    Every column is harmonic on the free vertices and, since the constant is harmonic,
    rows sum to one (to rounding). ``handles`` is a sequence of index arrays or boolean
    masks. ``options`` go to :class:`HarmonicSolver` (``weld``, ``weld_tol``,
    ``unconstrained``, ``backend``). Equals ``igl.harmonic(V, F, b, bc, 1)`` for
    ``weighting="cotangent"``.
    """
    solver = HarmonicSolver(vertices, faces, handles, weighting=weighting, **options)
    return solver.solve(np.eye(len(solver.sets)))


def harmonic_field(vertices: Any, faces: Any, zero_set: Any, one_set: Any, *,
                   weighting: Kind = "mean_value", **options: Any) -> np.ndarray:
    """Scalar harmonic field (V,): 0 on ``zero_set``, 1 on ``one_set`` (spline-path λ).

    Same options as :func:`harmonic_weights`.
    """
    solver = HarmonicSolver(vertices, faces, [zero_set, one_set], weighting=weighting, **options)
    return solver.solve(np.array([0.0, 1.0]))
