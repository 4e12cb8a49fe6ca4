"""Discrete Laplace–Beltrami operators of triangle meshes.

``L = W − diag(W·1)`` with a symmetric edge-weight matrix ``W`` (zero diagonal). ``L`` is
symmetric, its rows sum to zero and, for non-negative weights (and for cotangent weights,
which are the linear finite-element stiffness matrix), it is negative semi-definite: the
sign convention of libigl's ``igl.cotmatrix``.

Weights (``kind``):

- ``"mean_value"`` (the paper's default, DESIGN.md §2): Floater's mean-value weights
  (Floater 2003, "Mean value coordinates")
  w_ij = (tan(δ_ij/2) + tan(γ_ij/2)) / |p_i − p_j|, δ and γ the angles at p_i of the two
  triangles on edge ij, made symmetric as (w_ij + w_ji)/2. Always positive, so a
  Dirichlet solution obeys the maximum principle. A per-row normalization would not
  change the harmonic solution; the symmetrization does, and rigkit uses it everywhere.
- ``"cotangent"``: w_ij = ½ (cot α_ij + cot β_ij), α, β the angles opposite edge ij
  (Pinkall & Polthier 1993; equal to ``igl.cotmatrix``). Negative on obtuse triangles.
- ``"uniform"``: w_ij = 1 for every edge (graph Laplacian).

Real meshes: on an open boundary an edge has one triangle and gets that triangle's term
only; on a non-manifold edge the terms of all its triangles add up; duplicated faces add
twice (as in libigl). **Degenerate triangles** (a repeated vertex index, or twice the area
≤ :data:`rigkit.mesh.DEGENERATE_RTOL` × longest edge², see
:func:`rigkit.mesh.degenerate_faces`) contribute nothing — their angles are undefined and
would produce inf/NaN — so no NaN or inf ever reaches ``W``. A vertex all of whose faces are
degenerate therefore has an empty row, like a vertex in no face.
"""

from __future__ import annotations

from typing import Any, Literal

import numpy as np
import scipy.sparse as sp

from .errors import MeshError
from .mesh import DEGENERATE_RTOL, as_mesh

__all__ = ["laplacian", "edge_weights", "KINDS", "Kind"]

Kind = Literal["mean_value", "cotangent", "uniform"]
KINDS: tuple[str, ...] = ("mean_value", "cotangent", "uniform")


def _corner_terms(v: np.ndarray, f: np.ndarray, kind: str):
    """Per-triangle directed weight terms (rows, cols, values) for the kept faces."""
    p0, p1, p2 = v[f[:, 0]], v[f[:, 1]], v[f[:, 2]]
    # edge c is opposite corner c, from corner c+1 to corner c+2
    e0, e1, e2 = p2 - p1, p0 - p2, p1 - p0
    cr = np.cross(e1, e2)  # ±2·area normal
    dbl_area = np.sqrt(np.einsum("fi,fi->f", cr, cr))
    len2 = np.stack([np.einsum("fi,fi->f", e, e) for e in (e0, e1, e2)], axis=1)
    keep = dbl_area > DEGENERATE_RTOL * len2.max(axis=1)
    keep &= (f[:, 0] != f[:, 1]) & (f[:, 1] != f[:, 2]) & (f[:, 2] != f[:, 0])
    if not keep.all():
        f, dbl_area, len2 = f[keep], dbl_area[keep], len2[keep]
    c1, c2 = [1, 2, 0], [2, 0, 1]
    l1, l2 = len2[:, c1], len2[:, c2]  # squared lengths of the edges opposite c+1, c+2
    if kind == "cotangent":
        # ½ cot of the angle at corner c weights the opposite edge (c+1, c+2);
        # cot = (l_b² + l_c² − l_a²) / (2 · 2A), the law of cosines over twice the area
        val = (l1 + l2 - len2) / (4.0 * dbl_area[:, None])
        return f[:, c1], f[:, c2], val
    if kind == "mean_value":
        # corner c with edges a = p_{c+1} − p_c, b = p_{c+2} − p_c (the edges opposite
        # corners c+2 and c+1): tan(α/2) = |a×b| / (|a||b| + a·b)
        la, lb = np.sqrt(l2), np.sqrt(l1)
        t = dbl_area[:, None] / (la * lb + 0.5 * (l1 + l2 - len2))
        # directed terms w_{c,c+1} = t/|a|, w_{c,c+2} = t/|b|, halved: W = (w + wᵀ)/2
        rows = np.concatenate([f, f], axis=1)
        cols = np.concatenate([f[:, c1], f[:, c2]], axis=1)
        val = 0.5 * np.concatenate([t / la, t / lb], axis=1)
        return rows, cols, val
    if kind == "uniform":
        return f[:, c1], f[:, c2], np.ones(f.shape)
    raise MeshError(f"unknown weights kind {kind!r}; expected one of {KINDS}")


def edge_weights(vertices: Any, faces: Any = None, kind: Kind = "mean_value") -> sp.csr_matrix:
    """Symmetric (V, V) edge-weight matrix ``W`` (zero diagonal) of the chosen ``kind``.

    ``edge_weights(V, F, kind)`` or ``edge_weights(trimesh_mesh, kind=kind)``. See the
    module docstring for the formulas and for how degenerate triangles are treated.
    """
    if isinstance(faces, str):  # edge_weights(mesh, "cotangent")
        faces, kind = None, faces
    v, f = as_mesh(vertices, faces)
    n = len(v)
    rows, cols, val = _corner_terms(v, f, kind)
    half = sp.csr_matrix((val.reshape(-1), (rows.reshape(-1), cols.reshape(-1))), shape=(n, n))
    w = (half + half.T).tocsr()  # exactly symmetric: a + b == b + a in floating point
    if kind == "uniform":
        w.data[:] = 1.0
    w.sort_indices()
    return w


def laplacian(vertices: Any, faces: Any = None, kind: Kind = "mean_value") -> sp.csr_matrix:
    """Discrete Laplace–Beltrami matrix ``L = W − diag(W·1)`` (V, V), CSR, symmetric.

    Negative semi-definite, rows summing to zero; for ``kind="cotangent"`` equal to
    ``igl.cotmatrix(V, F)``. ``laplacian(V, F, kind)`` or ``laplacian(mesh, kind=kind)``.
    """
    if isinstance(faces, str):
        faces, kind = None, faces
    w = edge_weights(vertices, faces, kind)
    lap = w - sp.diags(np.asarray(w.sum(axis=1)).ravel(), format="csr")
    lap = sp.csr_matrix(lap)
    lap.sort_indices()
    return lap
