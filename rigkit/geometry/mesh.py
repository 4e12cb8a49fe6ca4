"""Triangle-mesh input and the clean-up real character meshes need.

Everything here takes ``(vertices, faces)`` arrays or a ``trimesh.Trimesh`` and works on
plain arrays: ``vertices`` (V, 3) float64 and ``faces`` (F, 3) int64. Nothing is modified
in place; clean-up functions return masks or index maps so that results computed on a
cleaned mesh can be carried back to the caller's vertices.

- :func:`load_mesh` — read an OBJ / PLY / STL / OFF file (through trimesh, vertex order kept).
- :func:`as_mesh` — validate and coerce the input (one place for the checks).
- :func:`weld` — merge vertices that share a position (UV seams split real characters
  into pieces) and keep the map back to the original vertices; :func:`weld_tolerance` is
  the default distance for that, relative to the bounding-box diagonal.
- :func:`connected_components`, :func:`unreferenced_vertices`, :func:`degenerate_faces`
  (:func:`face_geometry`: the per-triangle quantities it and the Laplacians share).
- :func:`vertex_normals` — area-weighted vertex normals, batched over frames.
"""

from __future__ import annotations

import os
from typing import TYPE_CHECKING, Any, NamedTuple

import numpy as np

from rigkit import lazy
from rigkit.errors import MeshError

if TYPE_CHECKING:
    import scipy.sparse as sp
    from scipy.sparse.csgraph import connected_components as _cc
else:  # imported at first use: a start-up from the cache calls none of it (rigkit.lazy)
    sp = lazy.module("scipy.sparse")
    _cc = lazy.attribute("scipy.sparse.csgraph", "connected_components")

__all__ = [
    "DEGENERATE_RTOL",
    "MESH_FORMATS",
    "WELD_RTOL",
    "Welded",
    "as_mesh",
    "connected_components",
    "degenerate_faces",
    "face_geometry",
    "face_normals",
    "load_mesh",
    "unreferenced_vertices",
    "vertex_face_incidence",
    "vertex_normals",
    "weld",
    "weld_tolerance",
]

#: A triangle is degenerate when its area is at most this times its longest edge squared
#: (or it repeats a vertex index). About the sliver ratio below which a triangle's angles
#: are no longer meaningful in float64.
DEGENERATE_RTOL = 1e-12

#: Default weld distance as a fraction of the bounding-box diagonal: far above the rounding
#: of float32 positions (glTF's storage, ~6e-8 relative) and far below any edge of a mesh
#: that fits in memory, so seam copies merge and distinct vertices never do.
WELD_RTOL = 1e-6

#: File types :func:`load_mesh` reads (by extension, lower case, without the dot).
MESH_FORMATS: tuple[str, ...] = ("obj", "ply", "stl", "off")


def load_mesh(path: str | os.PathLike[str]) -> tuple[np.ndarray, np.ndarray]:
    r"""Read a triangle mesh from an OBJ, PLY, STL or OFF file.

    trimesh parses the file with ``process=False``: no merging, no reordering, so vertex
    ``i`` of the result is vertex ``i`` of the file (for OBJ, of trimesh's reading of it,
    which keeps the file's order when it has no per-corner texture or normal indices).
    Quads and polygons are triangulated by trimesh. A file holding several meshes is
    concatenated in the order trimesh lists them.

    Parameters
    ----------
    path : str or os.PathLike
        The file; its extension picks the reader (see :data:`MESH_FORMATS`).

    Returns
    -------
    vertices : numpy.ndarray
        (V, 3) float64 positions.
    faces : numpy.ndarray
        (F, 3) int64 vertex indices.

    Raises
    ------
    MeshError
        If the file is missing, of another type, unreadable, or holds no triangles; the
        message names the file.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> path = pathlib.Path(tempfile.mkdtemp()) / "tri.obj"
    >>> _ = path.write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n")
    >>> v, f = load_mesh(path)
    >>> v.shape, f.tolist()
    ((3, 3), [[0, 1, 2]])
    """
    import trimesh  # a runtime dependency, but heavy to import: only when a file is read

    name = os.fspath(path)
    ext = os.path.splitext(name)[1].lower().lstrip(".")
    if ext not in MESH_FORMATS:
        raise MeshError(f"{name}: unsupported mesh file type {ext!r}; expected one of {MESH_FORMATS}")
    if not os.path.isfile(name):
        raise MeshError(f"{name}: no such file")
    try:
        loaded = trimesh.load(name, file_type=ext, process=False, maintain_order=True, force="mesh")
    except Exception as exc:  # trimesh raises many types for malformed files
        raise MeshError(f"{name}: cannot read the {ext.upper()} file: {exc}") from None
    faces = getattr(loaded, "faces", None)
    if faces is None or len(faces) == 0:
        raise MeshError(f"{name}: the file holds no triangles")
    try:
        return as_mesh(getattr(loaded, "vertices", None), faces)
    except MeshError as exc:
        raise MeshError(f"{name}: {exc}") from None


def as_mesh(vertices: Any, faces: Any = None) -> tuple[np.ndarray, np.ndarray]:
    """Validated ``(vertices, faces)`` arrays from arrays or a ``trimesh.Trimesh``.

    The returned arrays are C-contiguous copies only when a conversion was needed.

    Parameters
    ----------
    vertices : array_like or trimesh.Trimesh
        (V, 3) positions, or a mesh object with ``vertices`` and ``faces`` (then ``faces``
        is None).
    faces : array_like, optional
        (F, 3) integer vertex indices (integral floats are accepted).

    Returns
    -------
    vertices : numpy.ndarray
        (V, 3) float64.
    faces : numpy.ndarray
        (F, 3) int64.

    Raises
    ------
    MeshError
        For a wrong shape, a non-finite coordinate, non-integer faces or an out-of-range
        face index.

    Examples
    --------
    >>> v, f = as_mesh([[0, 0, 0], [1, 0, 0], [0, 1, 0]], [[0, 1, 2]])
    >>> v.dtype, f.dtype
    (dtype('float64'), dtype('int64'))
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
    computed on the welded mesh maps back as ``x[index]``. ``first[k]`` is the first
    original vertex merged into welded vertex ``k``.

    Examples
    --------
    >>> w = weld([[0, 0, 0], [1, 0, 0], [0, 0, 0]], [[0, 1, 2]])
    >>> w.index.tolist(), w.first.tolist()
    ([0, 1, 0], [0, 1])
    """

    vertices: np.ndarray
    faces: np.ndarray
    index: np.ndarray  # type: ignore[assignment]  # shadows tuple.index, as named since the first release
    first: np.ndarray


def weld_tolerance(vertices: Any, rtol: float = WELD_RTOL) -> float:
    """The weld distance ``rtol`` × the bounding-box diagonal of ``vertices``.

    Parameters
    ----------
    vertices : array_like
        (V, 3) positions.
    rtol : float, optional
        Fraction of the diagonal (default :data:`WELD_RTOL`).

    Returns
    -------
    float
        The distance (0 for an empty or single-point mesh).

    Examples
    --------
    >>> weld_tolerance([[0.0, 0, 0], [3, 4, 0]], rtol=0.1)
    0.5
    """
    v = np.asarray(vertices, dtype=np.float64).reshape(-1, 3)
    if not np.isfinite(rtol) or rtol < 0:
        raise MeshError(f"weld rtol must be finite and >= 0, got {rtol}")
    if len(v) == 0:
        return 0.0
    return float(rtol * np.linalg.norm(v.max(axis=0) - v.min(axis=0)))


def weld(vertices: Any, faces: Any = None, *, tol: float = 0.0, among: Any = None) -> Welded:
    """Merge vertices closer than ``tol`` (exactly equal positions when ``tol == 0``).

    Faces are re-indexed; faces that collapse are kept (find them with
    :func:`degenerate_faces`), so face order and count never change. With ``tol > 0``
    merging is transitive (chains of close vertices merge into one). Welded vertices are
    numbered in the order of their first original vertex, so a mesh with nothing to merge
    comes back unchanged with ``index`` the identity.

    Parameters
    ----------
    vertices, faces : array_like or trimesh.Trimesh
        The mesh, as for :func:`as_mesh`.
    tol : float, optional
        Largest distance of two vertices that merge (absolute; see :func:`weld_tolerance`
        for one relative to the mesh size).
    among : array_like, optional
        Only these vertices (indices or a boolean mask) may merge, with each other; the
        rest are kept as they are. The harmonic solver passes the vertices that can lie
        on a seam (on an open boundary, or in no face), which is much cheaper on big
        meshes and gives the same result whenever every copy lies among them.

    Returns
    -------
    Welded
        ``vertices`` (W, 3) (each the position of its first original vertex), ``faces``
        (F, 3) re-indexed, ``index`` (V,) welded vertex of each original vertex, ``first``
        (W,) first original vertex of each welded vertex.

    Examples
    --------
    Two triangles that share an edge only by position weld into one piece:

    >>> v = [[0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0]]
    >>> w = weld(v, [[0, 1, 2], [3, 5, 4]])
    >>> len(w.vertices), w.faces.tolist(), w.index.tolist()
    (4, [[0, 1, 2], [1, 3, 2]], [0, 1, 2, 1, 2, 3])
    """
    # trimesh's merge_vertices does a similar job but rounds positions to decimal digits:
    # two copies on either side of a rounding boundary stay apart, and it gives no
    # distance-based merging or 'among'; a k-d tree gives both exactly.
    v, f = as_mesh(vertices, faces)
    if tol < 0 or not np.isfinite(tol):
        raise MeshError(f"weld tolerance must be finite and >= 0, got {tol}")
    n = len(v)
    if among is None:
        sub = np.arange(n)
    else:
        a = np.asarray(among)
        sub = np.flatnonzero(a) if a.dtype == bool else np.unique(a.astype(np.int64).reshape(-1))
        if a.dtype == bool and a.shape != (n,):
            raise MeshError(f"weld: 'among' mask has shape {a.shape}, the mesh has {n} vertices")
        if sub.size and (sub[0] < 0 or sub[-1] >= n):
            raise MeshError(f"weld: 'among' holds vertex indices outside 0..{n - 1}")
    # rep[i]: the lowest original vertex of i's group (i itself when nothing merges into it)
    rep = np.arange(n)
    if len(sub) > 1:
        if tol == 0:
            _, labels = np.unique(v[sub], axis=0, return_inverse=True)
            labels = labels.reshape(-1)
        else:
            from scipy.spatial import cKDTree  # here: scipy.spatial costs more than the rest of start-up

            pairs = cKDTree(v[sub]).query_pairs(tol, output_type="ndarray")
            graph = sp.coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])), shape=(len(sub), len(sub)))
            labels = _cc(graph, directed=False)[1]
        low = np.full(int(labels.max()) + 1, n)
        np.minimum.at(low, labels, sub)  # sub is sorted, so this is each group's first vertex
        rep[sub] = low[labels]
    first, index = np.unique(rep, return_inverse=True)
    index = index.reshape(-1)
    return Welded(v[first], index[f], index, first)


def unreferenced_vertices(faces: Any, n_vertices: int) -> np.ndarray:
    """Boolean mask of the vertices used by no face.

    Parameters
    ----------
    faces : array_like
        (F, 3) vertex indices.
    n_vertices : int
        V, the number of vertices.

    Returns
    -------
    numpy.ndarray
        (V,) bool.

    Examples
    --------
    >>> unreferenced_vertices([[0, 1, 3]], 4).tolist()
    [False, False, True, False]
    """
    f = np.asarray(faces, dtype=np.int64).reshape(-1)
    return np.bincount(f, minlength=n_vertices) == 0


def face_geometry(
    vertices: np.ndarray, faces: np.ndarray, *, rtol: float = DEGENERATE_RTOL
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Edge vectors, squared edge lengths, twice the areas and the degenerate mask of triangles.

    The per-triangle quantities :func:`degenerate_faces` and the Laplacians share, in one
    pass, coordinate-major so that every component is one contiguous array.

    Parameters
    ----------
    vertices : numpy.ndarray
        (V, 3) float64, as returned by :func:`as_mesh` (not re-validated).
    faces : numpy.ndarray
        (F, 3) int64, likewise.
    rtol : float, optional
        The degeneracy threshold of :func:`degenerate_faces`.

    Returns
    -------
    edges : numpy.ndarray
        (3, 3, F): ``edges[k, c]`` is coordinate k of edge c, the edge opposite corner c,
        from corner c+1 to corner c+2 (indices mod 3).
    len2 : numpy.ndarray
        (3, F): ``len2[c]`` is the squared length of edge c.
    dbl_area : numpy.ndarray
        (F,) twice the area, |e1 × e2|.
    degenerate : numpy.ndarray
        (F,) bool, :func:`degenerate_faces`.

    Examples
    --------
    >>> v, f = as_mesh([[0, 0, 0], [1, 0, 0], [0, 1, 0]], [[0, 1, 2]])
    >>> e, len2, dbl_area, degenerate = face_geometry(v, f)
    >>> len2[:, 0].tolist(), dbl_area.tolist(), degenerate.tolist()
    ([2.0, 1.0, 1.0], [1.0], [False])
    """
    ft = faces.T
    p = np.take(np.ascontiguousarray(vertices.T), ft, axis=1)  # (3 coords, 3 corners, F)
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
    """Boolean mask of the zero-area triangles.

    A face is degenerate when it repeats a vertex index or when twice its area is at most
    ``rtol`` times its longest edge squared (collinear or coincident corners).

    Parameters
    ----------
    vertices, faces : array_like or trimesh.Trimesh
        The mesh, as for :func:`as_mesh`.
    rtol : float, optional
        The sliver ratio (default :data:`DEGENERATE_RTOL`).

    Returns
    -------
    numpy.ndarray
        (F,) bool.

    Examples
    --------
    >>> v = [[0, 0, 0], [1, 0, 0], [0, 1, 0], [2, 0, 0]]
    >>> degenerate_faces(v, [[0, 1, 2], [0, 1, 3], [0, 0, 2]]).tolist()
    [False, True, True]
    """
    # trimesh's nondegenerate_faces tests edge lengths against an absolute height; this
    # test is scale-free and shares its pass with the Laplacians (and measured 3× faster)
    v, f = as_mesh(vertices, faces)
    return face_geometry(v, f, rtol=rtol)[3]


def connected_components(faces: Any, n_vertices: int) -> tuple[int, np.ndarray]:
    """Connected components of the vertices through the faces' edges.

    A vertex in no face is a component of its own.

    Parameters
    ----------
    faces : array_like
        (F, 3) vertex indices.
    n_vertices : int
        V, the number of vertices.

    Returns
    -------
    count : int
        The number of components.
    labels : numpy.ndarray
        (V,) component of every vertex, 0 .. count − 1.

    Examples
    --------
    >>> count, labels = connected_components([[0, 1, 2], [3, 4, 5]], 7)
    >>> count, labels.tolist()
    (3, [0, 0, 0, 1, 1, 1, 2])
    """
    # trimesh.graph.connected_components does the same through its edge list; one sparse
    # graph of two edges per face measured 8× faster (163,842-vertex icosphere)
    f = np.asarray(faces, dtype=np.int64).reshape(-1, 3)
    ft = f.T.astype(np.int32 if n_vertices < 2**31 else np.int64)
    # two edges per face (0–1, 1–2) already join its three corners
    i, j = ft[:2].reshape(-1), ft[1:].reshape(-1)
    graph = sp.csr_matrix((np.ones(len(i), dtype=np.int8), (i, j)), shape=(n_vertices, n_vertices))
    count, labels = _cc(graph, directed=False)
    return int(count), labels


def vertex_face_incidence(faces: Any, n_vertices: int) -> sp.csr_matrix:
    """Sparse matrix with a 1 where a vertex is a corner of a face.

    ``incidence @ per_face`` sums per-face values onto their vertices; build it once and
    pass it to :func:`vertex_normals` when the same faces are used every frame.

    Parameters
    ----------
    faces : array_like
        (F, 3) vertex indices.
    n_vertices : int
        V, the number of vertices.

    Returns
    -------
    scipy.sparse.csr_matrix
        (V, F).

    Examples
    --------
    >>> vertex_face_incidence([[0, 1, 2], [0, 2, 3]], 4).toarray().tolist()
    [[1.0, 1.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]]
    """
    f = np.asarray(faces, dtype=np.int64).reshape(-1, 3)
    n_f = len(f)
    cols = np.repeat(np.arange(n_f), 3)
    return sp.csr_matrix((np.ones(3 * n_f), (f.reshape(-1), cols)), shape=(n_vertices, n_f))


def face_normals(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Unnormalized face normals, of length twice the triangle's area.

    Parameters
    ----------
    vertices : numpy.ndarray
        (…, V, 3) positions, leading frame axes allowed.
    faces : numpy.ndarray
        (F, 3) vertex indices.

    Returns
    -------
    numpy.ndarray
        (…, F, 3) float64, (p1 − p0) × (p2 − p0) per face.

    Examples
    --------
    >>> face_normals(np.array([[0.0, 0, 0], [2, 0, 0], [0, 1, 0]]), np.array([[0, 1, 2]])).tolist()
    [[0.0, 0.0, 2.0]]
    """
    v = np.asarray(vertices, dtype=np.float64)
    f = np.asarray(faces, dtype=np.int64)
    a = v[..., f[:, 0], :]
    return np.cross(v[..., f[:, 1], :] - a, v[..., f[:, 2], :] - a)


def vertex_normals(vertices: Any, faces: Any, *, incidence: sp.spmatrix | None = None) -> np.ndarray:
    """Area-weighted unit vertex normals.

    n_i = normalize(Σ_{f ∋ i} (p1 − p0) × (p2 − p0)): each face counts with twice its area,
    so slivers and degenerate faces barely matter. Vertices whose summed normal vanishes
    (in no face, or only in degenerate faces) get the zero vector, never NaN.

    trimesh's ``Trimesh.vertex_normals`` does the same job, but it builds a mesh object
    (and caches) per call and has no batch over frames; this runs every frame of a pose,
    so the two plain kernels below are kept.

    Parameters
    ----------
    vertices : array_like
        (V, 3) positions, or (…, V, 3) batched over frames.
    faces : array_like
        (F, 3) vertex indices.
    incidence : scipy.sparse.spmatrix, optional
        A precomputed :func:`vertex_face_incidence` (one sparse product per frame instead
        of three weighted ``bincount`` passes; slightly faster when reused).

    Returns
    -------
    numpy.ndarray
        (…, V, 3) float64 unit normals (or zero vectors).

    Examples
    --------
    >>> v = [[0.0, 0, 0], [1, 0, 0], [0, 1, 0], [5, 5, 5]]
    >>> vertex_normals(v, [[0, 1, 2]]).tolist()
    [[0.0, 0.0, 1.0], [0.0, 0.0, 1.0], [0.0, 0.0, 1.0], [0.0, 0.0, 0.0]]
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


def _vertex_normals_one(v: np.ndarray, f: np.ndarray, incidence: sp.spmatrix | None) -> np.ndarray:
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
