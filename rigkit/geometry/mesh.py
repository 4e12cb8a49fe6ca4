"""Triangle-mesh input and the clean-up real character meshes need.

Everything here takes ``(vertices, faces)`` arrays or a ``trimesh.Trimesh`` and works on
plain arrays: ``vertices`` (V, 3) float64 and ``faces`` (F, 3) int64. Nothing is modified
in place; clean-up functions return masks or index maps so that results computed on a
cleaned mesh can be carried back to the caller's vertices.

- :func:`as_mesh` — validate and coerce the input (one place for the checks).
- :func:`weld` — merge vertices that share a position (UV seams split real characters
  into pieces) and keep the map back to the original vertices.
- :func:`connected_components`, :func:`unreferenced_vertices`, :func:`degenerate_faces`
  (:func:`face_geometry`: the per-triangle quantities it and the Laplacians share).
- :func:`vertex_normals` — area-weighted vertex normals, batched over frames.
"""

from __future__ import annotations

from typing import Any, NamedTuple

import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import connected_components as _cc

from rigkit.errors import MeshError
from scipy.spatial import cKDTree

__all__ = [
    "as_mesh", "weld", "Welded", "connected_components", "unreferenced_vertices",
    "degenerate_faces", "face_geometry", "face_normals", "vertex_normals", "vertex_face_incidence",
    "DEGENERATE_RTOL",
]

#: A triangle is degenerate when its area is at most this times its longest edge squared
#: (or it repeats a vertex index). About the sliver ratio below which a triangle's angles
#: are no longer meaningful in float64.
DEGENERATE_RTOL = 1e-12


def as_mesh(vertices: Any, faces: Any = None) -> tuple[np.ndarray, np.ndarray]:
    """Return ``(vertices (V,3) float64, faces (F,3) int64)`` from arrays or a Trimesh.

    ``as_mesh(trimesh_mesh)`` or ``as_mesh(V, F)``. Raises :class:`MeshError` for a wrong
    shape, non-finite coordinates, non-integer faces or an out-of-range face index.
    The returned arrays are C-contiguous copies only when a conversion was needed.
    """
    if faces is None:
        if hasattr(vertices, "vertices") and hasattr(vertices, "faces"):
            vertices, faces = vertices.vertices, vertices.faces
        else:
            raise MeshError("faces missing: pass (vertices, faces) or a trimesh.Trimesh")
    try:
        v = np.ascontiguousarray(vertices, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise MeshError(f"vertices are not numeric: {exc}") from None
    if v.ndim != 2 or v.shape[1] != 3:
        raise MeshError(f"vertices must have shape (V, 3), got {v.shape}")
    if not np.isfinite(v).all():
        bad = int(np.flatnonzero(~np.isfinite(v).all(axis=1))[0])
        raise MeshError(f"vertex {bad} has a non-finite coordinate: {v[bad].tolist()}")
    f = np.asarray(faces)
    if f.size == 0:
        f = f.reshape(0, 3)
    if f.ndim != 2 or f.shape[1] != 3:
        raise MeshError(f"faces must have shape (F, 3) (triangles), got {f.shape}")
    if f.dtype.kind not in "iu":
        if f.dtype.kind == "f" and np.array_equal(f, np.round(f)):
            f = f.astype(np.int64)
        else:
            raise MeshError(f"faces must hold integer vertex indices, got dtype {f.dtype}")
    f = np.ascontiguousarray(f, dtype=np.int64)
    if f.size and (f.min() < 0 or f.max() >= len(v)):
        bad = int(np.flatnonzero(((f < 0) | (f >= len(v))).any(axis=1))[0])
        raise MeshError(f"face {bad} = {f[bad].tolist()} indexes outside the {len(v)} vertices")
    return v, f


class Welded(NamedTuple):
    """Result of :func:`weld`.

    ``vertices[index[i]]`` is where original vertex ``i`` went, so a per-vertex array ``x``
    computed on the welded mesh maps back as ``x[index]``. ``first[k]`` is one original
    vertex merged into welded vertex ``k``.
    """

    vertices: np.ndarray
    faces: np.ndarray
    index: np.ndarray
    first: np.ndarray


def weld(vertices: Any, faces: Any = None, *, tol: float = 0.0) -> Welded:
    """Merge vertices closer than ``tol`` (exactly equal positions when ``tol == 0``).

    Faces are re-indexed; faces that collapse are kept (find them with
    :func:`degenerate_faces`), so face order and count never change. With ``tol > 0``
    merging is transitive (chains of close vertices merge into one).
    """
    v, f = as_mesh(vertices, faces)
    if tol < 0 or not np.isfinite(tol):
        raise MeshError(f"weld tolerance must be finite and >= 0, got {tol}")
    if tol == 0:
        _, first, index = np.unique(v, axis=0, return_index=True, return_inverse=True)
        index = index.reshape(-1)
    else:

        pairs = cKDTree(v).query_pairs(tol, output_type="ndarray")
        graph = sp.coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])),
                              shape=(len(v), len(v)))
        _, labels = _cc(graph, directed=False)
        # relabel in order of first appearance so welding is stable
        _, first, index = np.unique(labels, return_index=True, return_inverse=True)
    # order welded vertices by their first original occurrence (keeps meshes recognisable)
    order = np.argsort(first, kind="stable")
    rank = np.empty_like(order)
    rank[order] = np.arange(len(order))
    index = rank[index]
    first = first[order]
    return Welded(v[first], index[f], index, first)


def unreferenced_vertices(faces: Any, n_vertices: int) -> np.ndarray:
    """Boolean mask (V,) of vertices used by no face."""
    f = np.asarray(faces, dtype=np.int64).reshape(-1)
    return np.bincount(f, minlength=n_vertices) == 0


def face_geometry(vertices: np.ndarray, faces: np.ndarray, *, rtol: float = DEGENERATE_RTOL):
    """Edge vectors, squared edge lengths, twice the areas and the degenerate mask of triangles.

    Returns ``(edges (3, 3, F), len2 (3, F), dbl_area (F,), degenerate (F,))``, coordinate-major
    so that every component is one contiguous array: ``edges[k, c]`` is coordinate k of
    edge c, the edge opposite corner c, from corner c+1 to corner c+2 (indices mod 3);
    ``len2[c]`` is its squared length; ``dbl_area`` = |e1 × e2|. ``degenerate`` is
    :func:`degenerate_faces`. ``vertices`` (V, 3) float64 and ``faces`` (F, 3) int64 as
    returned by :func:`as_mesh` (not re-validated).
    """
    ft = faces.T
    p = np.take(np.ascontiguousarray(vertices.T), ft, axis=1)   # (3 coords, 3 corners, F)
    e = np.empty_like(p)
    for c in range(3):
        np.subtract(p[:, (c + 2) % 3], p[:, (c + 1) % 3], out=e[:, c])
    len2 = e[0] * e[0]
    len2 += e[1] * e[1]
    len2 += e[2] * e[2]
    (x1, y1, z1), (x2, y2, z2) = e[:, 1], e[:, 2]
    cx, cy, cz = y1 * z2 - z1 * y2, z1 * x2 - x1 * z2, x1 * y2 - y1 * x2
    dbl_area = np.sqrt(cx * cx + cy * cy + cz * cz)
    # a repeated vertex index needs no test of its own: it makes one edge zero, or the two
    # edges in the cross product opposite, so the area is exactly 0 and at most rtol·longest²
    degenerate = dbl_area <= rtol * np.maximum(np.maximum(len2[0], len2[1]), len2[2])
    return e, len2, dbl_area, degenerate


def degenerate_faces(vertices: Any, faces: Any = None, *, rtol: float = DEGENERATE_RTOL) -> np.ndarray:
    """Boolean mask (F,) of zero-area triangles.

    A face is degenerate when it repeats a vertex index or when twice its area is at most
    ``rtol`` times its longest edge squared (collinear or coincident corners).
    """
    v, f = as_mesh(vertices, faces)
    return face_geometry(v, f, rtol=rtol)[3]


def connected_components(faces: Any, n_vertices: int) -> tuple[int, np.ndarray]:
    """Vertex connected components through face edges: ``(count, labels (V,))``.

    A vertex in no face is a component of its own.
    """
    f = np.asarray(faces, dtype=np.int64).reshape(-1, 3)
    ft = f.T.astype(np.int32 if n_vertices < 2**31 else np.int64)
    # two edges per face (0–1, 1–2) already join its three corners
    i, j = ft[:2].reshape(-1), ft[1:].reshape(-1)
    graph = sp.csr_matrix((np.ones(len(i), dtype=np.int8), (i, j)), shape=(n_vertices, n_vertices))
    count, labels = _cc(graph, directed=False)
    return int(count), labels


def vertex_face_incidence(faces: Any, n_vertices: int) -> sp.csr_matrix:
    """Sparse (V, F) matrix with a 1 where a vertex is a corner of a face.

    ``incidence @ per_face`` sums per-face values onto their vertices; build it once and
    pass it to :func:`vertex_normals` when the same faces are used every frame.
    """
    f = np.asarray(faces, dtype=np.int64).reshape(-1, 3)
    n_f = len(f)
    cols = np.repeat(np.arange(n_f), 3)
    return sp.csr_matrix((np.ones(3 * n_f), (f.reshape(-1), cols)), shape=(n_vertices, n_f))


def face_normals(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Unnormalized face normals (…, F, 3): length is twice the triangle's area.

    ``vertices`` may carry leading frame axes (…, V, 3).
    """
    v = np.asarray(vertices, dtype=np.float64)
    f = np.asarray(faces, dtype=np.int64)
    a = v[..., f[:, 0], :]
    return np.cross(v[..., f[:, 1], :] - a, v[..., f[:, 2], :] - a)


def vertex_normals(vertices: Any, faces: Any, *, incidence: sp.spmatrix | None = None) -> np.ndarray:
    """Area-weighted unit vertex normals (…, V, 3).

    n_i = normalize(Σ_{f ∋ i} (p1 − p0) × (p2 − p0)): each face counts with twice its area,
    so slivers and degenerate faces barely matter. ``vertices`` may be (V, 3) or batched
    (…, V, 3) over frames. Vertices whose summed normal vanishes (in no face, or only in
    degenerate faces) get the zero vector, never NaN. ``incidence`` is an optional
    precomputed :func:`vertex_face_incidence` (one sparse product per frame instead of
    three weighted ``bincount`` passes; slightly faster when reused).
    """
    v = np.asarray(vertices, dtype=np.float64)
    f = np.asarray(faces, dtype=np.int64)
    if v.ndim < 2 or v.shape[-1] != 3:
        raise MeshError(f"vertices must have shape (..., V, 3), got {v.shape}")
    if f.ndim != 2 or f.shape[1] != 3:
        raise MeshError(f"faces must have shape (F, 3), got {f.shape}")
    if v.ndim > 2:
        # frame by frame: the one-frame kernel keeps its temporaries in cache, which
        # measured faster than one stacked product over all frames
        flat = v.reshape(-1, *v.shape[-2:])
        out = np.empty_like(flat)
        for k, frame in enumerate(flat):
            out[k] = _vertex_normals_one(frame, f, incidence)
        return out.reshape(v.shape)
    return _vertex_normals_one(v, f, incidence)


def _vertex_normals_one(v: np.ndarray, f: np.ndarray, incidence) -> np.ndarray:
    n_v = len(v)
    p0 = v[f[:, 0]]
    u = v[f[:, 1]] - p0
    w = v[f[:, 2]] - p0
    fn = np.empty_like(u)
    fn[:, 0] = u[:, 1] * w[:, 2] - u[:, 2] * w[:, 1]
    fn[:, 1] = u[:, 2] * w[:, 0] - u[:, 0] * w[:, 2]
    fn[:, 2] = u[:, 0] * w[:, 1] - u[:, 1] * w[:, 0]
    if incidence is not None:
        acc = np.asarray(incidence @ fn)
    else:
        idx = f.T.reshape(-1)
        acc = np.empty((n_v, 3))
        for k in range(3):
            acc[:, k] = np.bincount(idx, weights=np.tile(fn[:, k], 3), minlength=n_v)
    norm = np.sqrt(np.einsum("ij,ij->i", acc, acc))[:, None]
    scale = np.divide(1.0, norm, out=np.zeros_like(norm), where=norm > 0)
    return acc * scale
