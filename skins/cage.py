"""Cage harmonic coordinates (Joshi et al. 2007) with a motor on every cage vertex (paper §VI).

A closed triangle cage with C vertices encloses the mesh. Coordinate j is the function λ_j
that is harmonic inside the cage and on the cage equals the piecewise-linear hat function of
cage vertex j. The C functions are non-negative, sum to one and reproduce linear functions
(Σ_j λ_j(x) c_j = x) in the continuum; the discretization below keeps the first two exactly
(discrete maximum principle) and the third to O(h). A mesh vertex then moves by
exp(Σ_j λ_ij log D_j) (`WeightedDeformer`), so rotating cage motors bends the mesh without
moving any cage vertex; `CageDeformer.pose_classic` is positional harmonic-coordinate
deformation for comparison.

Discretization (Joshi et al. §3, on a regular grid):

1. A grid of cubic cells of side h = (largest cage extent) / ``resolution`` covers the cage
   with two cells to spare on each side.
2. Inside/outside of every grid node by ray parity along +z: each cage triangle is
   rasterized onto the node columns it covers and the crossing heights are counted. The
   rays are offset by ~1e-6 h in x and y so they miss cage vertices and edges; only a node
   that close to the cage can be misclassified, and it is harmless as either kind below.
3. Boundary (Dirichlet) nodes: the outside nodes within √3·h of the cage surface. Each gets
   the hat functions at its closest cage point (barycentric weights on that triangle's
   corners). Every inside node is an unknown, so the discrete boundary lies outside the
   cage by less than a cell: an inside node's outside neighbours are within h of the
   surface, and the outside corners of any cell holding an inside point within √3·h, so
   all of them have values. (Also fixing the inside nodes near the surface, as a band of
   boundary cells would, makes the linear-precision error about four times larger; measured on a sphere cage the
   maximum error of Σ_j λ_j c_j − x is about h/2, the mean about h/5.)
4. Interior nodes (all inside nodes): the 7-point Laplace equation, one sparse SPD solve
   (`rigkit.geometry.linsolve.SPDSolver`, factored once) for C right-hand sides in blocks.
5. Mesh vertices sample the node values trilinearly.

Cost: the grid has about resolution³·(volume fraction) unknowns; the factorization dominates
(see `benchmarks/bench_skins.py`). Precomputation time and memory are the user's trade-off
through ``resolution``.
"""

from __future__ import annotations

import time
from collections.abc import Iterator
from typing import TYPE_CHECKING, Any, NamedTuple

import numpy as np
from numpy.typing import ArrayLike, DTypeLike

from rigkit import lazy
from rigkit.errors import InputError, MeshError
from rigkit.geometry.linsolve import SPDSolver
from skins.weighted import MotorLike, WeightedDeformer

if TYPE_CHECKING:
    import scipy.sparse as sp
else:  # imported at first use: a start-up from the cache calls none of it (rigkit.lazy)
    sp = lazy.module("scipy.sparse")

__all__ = ["CageDeformer", "CageGrid", "cage_harmonic_coordinates", "grid_inside"]

_PAD = 2  # spare grid cells around the cage
_BLOCK = 64  # right-hand sides per solve: bounds memory at N × 64 doubles


class CageGrid(NamedTuple):
    """What the precomputation built (for reports and benchmarks).

    What the precomputation built (for reports and benchmarks): the grid's ``shape`` and
    ``spacing``, how many interior and boundary-band nodes it solved for, and the
    ``seconds`` each stage took.

    Examples
    --------
    >>> import trimesh
    >>> box = trimesh.creation.box()
    >>> _, grid = cage_harmonic_coordinates(box.vertices, box.faces, np.zeros((1, 3)), 8, return_grid=True)
    >>> grid.shape, grid.n_interior > 0
    ((13, 13, 13), True)
    """

    shape: tuple[int, int, int]
    spacing: float
    n_interior: int
    n_boundary: int
    seconds: dict[str, float]


def _check_cage(vertices: ArrayLike, faces: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
    v = np.asarray(vertices, dtype=np.float64)
    f = np.asarray(faces)
    if v.ndim != 2 or v.shape[1] != 3 or v.shape[0] < 4 or not np.isfinite(v).all():
        raise MeshError(f"cage vertices: expected finite (C >= 4, 3) array, got shape {v.shape}")
    if f.ndim != 2 or f.shape[1] != 3 or not np.issubdtype(f.dtype, np.integer) or f.shape[0] < 4:
        raise MeshError(f"cage faces: expected an integer (F >= 4, 3) array, got {f.dtype} {f.shape}")
    if f.min() < 0 or f.max() >= v.shape[0]:
        raise MeshError(f"cage faces: vertex index out of range 0..{v.shape[0] - 1}")
    unused = np.setdiff1d(np.arange(v.shape[0]), f)
    if unused.size:
        raise MeshError(f"cage vertex {int(unused[0])} is in no face ({unused.size} unused)")
    area2 = np.linalg.norm(np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]]), axis=1)
    bad = np.flatnonzero(area2 <= 1e-12 * np.ptp(v, axis=0).max() ** 2)
    if bad.size:
        raise MeshError(f"cage face {int(bad[0])} is degenerate (zero area)")
    # closed: every directed edge is matched by exactly one reversed edge
    e = np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]]).astype(np.int64)
    n = v.shape[0]
    fwd, rev = e[:, 0] * n + e[:, 1], e[:, 1] * n + e[:, 0]
    _, cf = np.unique(fwd, return_counts=True)
    if (cf > 1).any() or not np.array_equal(np.sort(fwd), np.sort(rev)):
        raise MeshError(
            "cage is not a closed, consistently oriented triangle surface "
            "(every edge must be shared by exactly two faces, in opposite directions)"
        )
    return v, f.astype(np.int64)


def _closest_on_triangles(p: np.ndarray, a: np.ndarray, b: np.ndarray, c: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Closest points on triangles, row by row.

    Barycentric coordinates (n, 3) of the closest point on triangle (a, b, c) to p, and
    the squared distance (n,); row by row (Ericson, Real-Time Collision Detection, 5.1.5).
    """
    ab, ac, ap = b - a, c - a, p - a
    bp, cp = p - b, p - c

    def dot(x: np.ndarray, y: np.ndarray) -> np.ndarray:
        return np.einsum("ij,ij->i", x, y)

    d1, d2 = dot(ab, ap), dot(ac, ap)
    d3, d4 = dot(ab, bp), dot(ac, bp)
    d5, d6 = dot(ab, cp), dot(ac, cp)
    va, vb, vc = d3 * d6 - d5 * d4, d5 * d2 - d1 * d6, d1 * d4 - d3 * d2
    with np.errstate(divide="ignore", invalid="ignore"):
        den = va + vb + vc
        v_in, w_in = vb / den, vc / den
        v_ab = d1 / (d1 - d3)
        w_ac = d2 / (d2 - d6)
        w_bc = (d4 - d3) / ((d4 - d3) + (d5 - d6))
    bary = np.stack([1 - v_in - w_in, v_in, w_in], axis=1)
    # Voronoi regions, lowest priority first so that the earlier tests of Ericson win
    regions = [
        ((va <= 0) & (d4 - d3 >= 0) & (d5 - d6 >= 0), lambda m: np.stack([0 * w_bc[m], 1 - w_bc[m], w_bc[m]], 1)),
        ((vb <= 0) & (d2 >= 0) & (d6 <= 0), lambda m: np.stack([1 - w_ac[m], 0 * w_ac[m], w_ac[m]], 1)),
        ((d6 >= 0) & (d5 <= d6), lambda m: np.tile([0.0, 0.0, 1.0], (m.sum(), 1))),
        ((vc <= 0) & (d1 >= 0) & (d3 <= 0), lambda m: np.stack([1 - v_ab[m], v_ab[m], 0 * v_ab[m]], 1)),
        ((d3 >= 0) & (d4 <= d3), lambda m: np.tile([0.0, 1.0, 0.0], (m.sum(), 1))),
        ((d1 <= 0) & (d2 <= 0), lambda m: np.tile([1.0, 0.0, 0.0], (m.sum(), 1))),
    ]
    for mask, value in regions:
        if mask.any():
            bary[mask] = value(mask)
    q = bary[:, :1] * a + bary[:, 1:2] * b + bary[:, 2:] * c
    return bary, dot(p - q, p - q)


def _pairs_in_boxes(lo_idx: np.ndarray, hi_idx: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Every lattice point of every integer box.

    For integer boxes [lo, hi] (T, d) inclusive: (box id, integer point (·, d)) of every
    lattice point in every box.
    """
    ext = np.maximum(hi_idx - lo_idx + 1, 0)
    counts = np.prod(ext, axis=1)
    tri = np.repeat(np.arange(len(counts)), counts)
    local = np.arange(counts.sum()) - np.repeat(np.cumsum(counts) - counts, counts)
    pts = np.empty((local.size, ext.shape[1]), dtype=np.int64)
    e = ext[tri]
    for d in range(ext.shape[1] - 1, -1, -1):
        pts[:, d] = local % e[:, d] + lo_idx[tri, d]
        local = local // e[:, d]
    return tri, pts


def _chunked(counts: np.ndarray, budget: int = 2_000_000) -> Iterator[tuple[int, int]]:
    """Split 0..T into ranges whose summed counts stay under budget (at least one each)."""
    start, acc = 0, 0
    for t, c in enumerate(counts):
        if acc and acc + c > budget:
            yield start, t
            start, acc = t, 0
        acc += c
    if start < len(counts):
        yield start, len(counts)


def grid_inside(
    cage_vertices: ArrayLike, cage_faces: ArrayLike, origin: ArrayLike, spacing: float, shape: tuple[int, int, int]
) -> np.ndarray:
    """Inside/outside of the nodes of a grid, for a closed cage.

    Inside/outside of the nodes origin + spacing·(i, j, k) of a grid, for a closed cage,
    by ray parity along +z (see the module docstring).

    Parameters
    ----------
    cage_vertices : array_like
        (C, 3) cage positions.
    cage_faces : array_like
        (F, 3) closed triangle cage.
    origin : array_like
        (3,) position of node (0, 0, 0).
    spacing : float
        Grid spacing.
    shape : tuple of int
        Nodes per axis.

    Returns
    -------
    numpy.ndarray
        Boolean array of ``shape``.

    Examples
    --------
    >>> import trimesh
    >>> box = trimesh.creation.box()  # the cube [-1/2, 1/2]³
    >>> grid_inside(box.vertices, box.faces, [-0.75, 0, 0], 0.5, (4, 1, 1)).ravel().tolist()
    [False, True, True, False]
    """
    v, f = np.asarray(cage_vertices, dtype=np.float64), np.asarray(cage_faces)
    h = float(spacing)
    nx, ny, nz = shape
    off = np.array([1.2345e-6, 2.7183e-6]) * h  # rays miss vertices and edges lying on the grid
    xy = v[:, :2] - np.asarray(origin)[:2] - off
    tri = xy[f]  # (F, 3, 2)
    lo = np.clip(np.ceil(tri.min(axis=1) / h), 0, [nx - 1, ny - 1]).astype(np.int64)
    hi = np.clip(np.floor(tri.max(axis=1) / h), -1, [nx - 1, ny - 1]).astype(np.int64)
    counts = np.zeros(nx * ny * (nz + 1), dtype=np.int64)
    z0 = float(np.asarray(origin)[2])
    ext = np.prod(np.maximum(hi - lo + 1, 0), axis=1)
    for t0, t1 in _chunked(ext):
        t_id, col = _pairs_in_boxes(lo[t0:t1], hi[t0:t1])
        t_id += t0
        q = col * h  # ray position relative to (origin + off)
        a, b, c = tri[t_id, 0], tri[t_id, 1], tri[t_id, 2]

        def edge(u: np.ndarray, w: np.ndarray, q: np.ndarray = q) -> np.ndarray:
            return (w[:, 0] - u[:, 0]) * (q[:, 1] - u[:, 1]) - (w[:, 1] - u[:, 1]) * (q[:, 0] - u[:, 0])

        e0, e1, e2 = edge(b, c), edge(c, a), edge(a, b)
        hit = ((e0 > 0) & (e1 > 0) & (e2 > 0)) | ((e0 < 0) & (e1 < 0) & (e2 < 0))
        if not hit.any():
            continue
        s = (e0 + e1 + e2)[hit]
        zt = v[f[t_id[hit]], 2]  # (n, 3)
        z = (e0[hit] * zt[:, 0] + e1[hit] * zt[:, 1] + e2[hit] * zt[:, 2]) / s
        k0 = np.clip(np.ceil((z - z0) / h), 0, nz).astype(np.int64)
        cl = col[hit]
        np.add.at(counts, (cl[:, 0] * ny + cl[:, 1]) * (nz + 1) + k0, 1)
    below = np.cumsum(counts.reshape(nx * ny, nz + 1)[:, :nz], axis=1)
    return (below % 2 == 1).reshape(nx, ny, nz)


def _boundary_band(
    v: np.ndarray, f: np.ndarray, origin: np.ndarray, h: float, shape: tuple[int, ...], radius: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Nodes within ``radius`` of the cage: flat node ids, closest face, barycentrics."""
    n_nodes = int(np.prod(shape))
    best = np.full(n_nodes, np.inf)
    best_face = np.full(n_nodes, -1, dtype=np.int64)
    best_bary = np.zeros((n_nodes, 3))
    tri = v[f]
    lo = np.clip(np.ceil((tri.min(axis=1) - radius - origin) / h), 0, np.array(shape) - 1).astype(np.int64)
    hi = np.clip(np.floor((tri.max(axis=1) + radius - origin) / h), 0, np.array(shape) - 1).astype(np.int64)
    ext = np.prod(hi - lo + 1, axis=1)
    strides = np.array([shape[1] * shape[2], shape[2], 1])
    for t0, t1 in _chunked(ext):
        t_id, ijk = _pairs_in_boxes(lo[t0:t1], hi[t0:t1])
        t_id += t0
        p = origin + ijk * h
        bary, d2 = _closest_on_triangles(p, tri[t_id, 0], tri[t_id, 1], tri[t_id, 2])
        node = ijk @ strides
        # keep the nearest face per node: sort by (node, distance), take each node's first
        order = np.lexsort((d2, node))
        node, d2, t_id, bary = node[order], d2[order], t_id[order], bary[order]
        first = np.flatnonzero(np.r_[True, node[1:] != node[:-1]])
        node, d2, t_id, bary = node[first], d2[first], t_id[first], bary[first]
        better = d2 < best[node]
        node = node[better]
        best[node], best_face[node], best_bary[node] = d2[better], t_id[better], bary[better]
    band = np.flatnonzero(best <= radius * radius)
    return band, best_face[band], best_bary[band]


def _trilinear(
    points: np.ndarray, origin: np.ndarray, h: float, shape: tuple[int, ...]
) -> tuple[np.ndarray, np.ndarray]:
    """Cell corners (P, 8) flat node ids and trilinear weights (P, 8)."""
    g = (points - origin) / h
    base = np.floor(g).astype(np.int64)
    base = np.clip(base, 0, np.array(shape) - 2)
    t = g - base
    ids, ws = [], []
    for dx in (0, 1):
        for dy in (0, 1):
            for dz in (0, 1):
                idx = base + np.array([dx, dy, dz])
                ids.append((idx[:, 0] * shape[1] + idx[:, 1]) * shape[2] + idx[:, 2])
                ws.append(
                    np.where(dx, t[:, 0], 1 - t[:, 0])
                    * np.where(dy, t[:, 1], 1 - t[:, 1])
                    * np.where(dz, t[:, 2], 1 - t[:, 2])
                )
    return np.stack(ids, axis=1), np.stack(ws, axis=1)


def cage_harmonic_coordinates(
    cage_vertices: ArrayLike,
    cage_faces: ArrayLike,
    points: ArrayLike,
    resolution: int = 32,
    *,
    return_grid: bool = False,
) -> np.ndarray | tuple[np.ndarray, CageGrid]:
    """Harmonic coordinates of ``points`` with respect to a closed triangle cage.

    Parameters
    ----------
    cage_vertices : array_like
        (C, 3) cage positions.
    cage_faces : array_like
        (F, 3) closed triangle cage.
    points : array_like
        (P, 3) points inside the cage (or within about a cell of its surface), otherwise
        :class:`MeshError`.
    resolution : int, optional
        Grid cells along the cage's largest extent (the accuracy/cost trade-off; linear
        precision improves as O(1/resolution)); ≥ 4.
    return_grid : bool, optional
        Also return a :class:`CageGrid` describing the discretization and the time of each
        stage.

    Returns
    -------
    numpy.ndarray or tuple
        (P, C) non-negative coordinates, rows summing to one; with ``return_grid``, also the
        :class:`CageGrid`.

    Examples
    --------
    >>> import trimesh
    >>> box = trimesh.creation.box()
    >>> lam = cage_harmonic_coordinates(box.vertices, box.faces, np.zeros((1, 3)), 8)
    >>> lam.shape, bool(np.isclose(lam.sum(), 1.0)), bool(np.abs(lam @ box.vertices).max() < 0.125)
    ((1, 8), True, True)
    """
    seconds = {}
    t0 = time.perf_counter()
    v, f = _check_cage(cage_vertices, cage_faces)
    p = np.asarray(points, dtype=np.float64)
    if p.ndim != 2 or p.shape[1] != 3 or not np.isfinite(p).all():
        raise MeshError(f"points: expected finite (P, 3) array, got shape {p.shape}")
    if not isinstance(resolution, (int, np.integer)) or resolution < 4:
        raise InputError(f"resolution: expected an integer >= 4, got {resolution!r}")
    C = v.shape[0]
    vmin, vmax = v.min(axis=0), v.max(axis=0)
    h = float(np.max(vmax - vmin)) / int(resolution)
    origin = vmin - _PAD * h
    nx, ny, nz = (int(s) for s in np.ceil((vmax - vmin) / h).astype(int) + 1 + 2 * _PAD)
    shape = (nx, ny, nz)
    n_nodes = int(np.prod(shape))

    inside = grid_inside(v, f, origin, h, shape).ravel()
    seconds["inside"] = time.perf_counter() - t0
    t1 = time.perf_counter()
    band, band_face, band_bary = _boundary_band(v, f, origin, h, shape, np.sqrt(3.0) * h * (1 + 1e-9))
    seconds["boundary"] = time.perf_counter() - t1
    t1 = time.perf_counter()

    # Dirichlet nodes lie outside the cage; inside nodes near the surface stay unknowns
    keep = ~inside[band]
    band, band_face, band_bary = band[keep], band_face[keep], band_bary[keep]
    is_band = np.zeros(n_nodes, dtype=bool)
    is_band[band] = True
    interior = inside.copy()
    strides = (shape[1] * shape[2], shape[2], 1)
    steps = [s for st in strides for s in (st, -st)]
    # An interior node next to a node with no value can only come from a misclassified
    # inside test; drop such nodes until every interior stencil closes.
    while True:
        ids = np.flatnonzero(interior)
        valued = interior | is_band
        open_ = np.zeros(ids.size, dtype=bool)
        for s in steps:
            open_ |= ~valued[ids + s]
        if not open_.any():
            break
        interior[ids[open_]] = False
    n_int = ids.size
    num = np.full(n_nodes, -1, dtype=np.int64)
    num[ids] = np.arange(n_int)
    bnum = np.full(n_nodes, -1, dtype=np.int64)
    bnum[band] = np.arange(band.size)

    # boundary values: hat functions at the closest cage point
    Bv = sp.csr_matrix(
        (band_bary.ravel(), f[band_face].ravel(), np.arange(0, 3 * band.size + 1, 3)), shape=(band.size, C)
    )
    rows_a, cols_a, rows_b, cols_b = [np.arange(n_int)], [np.arange(n_int)], [], []
    for s in steps:
        nb = ids + s
        m = interior[nb]
        rows_a.append(np.flatnonzero(m))
        cols_a.append(num[nb[m]])
        mb = ~m
        rows_b.append(np.flatnonzero(mb))
        cols_b.append(bnum[nb[mb]])
    ra, ca = np.concatenate(rows_a), np.concatenate(cols_a)
    vals = np.concatenate([np.full(n_int, 6.0), -np.ones(ra.size - n_int)])
    A = sp.csr_matrix((vals, (ra, ca)), shape=(n_int, n_int))
    rb, cb = np.concatenate(rows_b), np.concatenate(cols_b)
    Adj_b = sp.csr_matrix((np.ones(rb.size), (rb, cb)), shape=(n_int, band.size))
    seconds["assemble"] = time.perf_counter() - t1
    t1 = time.perf_counter()

    corner, wt = _trilinear(p, origin, h, shape)
    cint, cbnd = num[corner], bnum[corner]
    missing = (cint < 0) & (cbnd < 0) & (wt > 0)
    far = np.any((p < origin) | (p > origin + h * (np.array(shape) - 1)), axis=1)
    outside = np.flatnonzero(missing.any(axis=1) | far)
    if outside.size:
        raise MeshError(
            f"points: vertex {int(outside[0])} is outside the cage "
            f"({outside.size} of {p.shape[0]} vertices); enlarge the cage"
        )
    P = p.shape[0]
    rowsP = np.repeat(np.arange(P), 8)
    m_i = (cint >= 0).ravel()
    S_i = sp.csr_matrix((wt.ravel()[m_i], (rowsP[m_i], cint.ravel()[m_i])), shape=(P, n_int))
    m_b = (cbnd >= 0).ravel()
    S_b = sp.csr_matrix((wt.ravel()[m_b], (rowsP[m_b], cbnd.ravel()[m_b])), shape=(P, band.size))
    out = np.asarray((S_b @ Bv).todense())
    seconds["sample"] = time.perf_counter() - t1
    t1 = time.perf_counter()
    if n_int:
        solver = SPDSolver(A)
        seconds["factor"] = time.perf_counter() - t1
        t1 = time.perf_counter()
        R_all = (Adj_b @ Bv).tocsc()
        for c0 in range(0, C, _BLOCK):
            c1 = min(c0 + _BLOCK, C)
            X = solver.solve(R_all[:, c0:c1].toarray())
            out[:, c0:c1] += S_i @ X
        seconds["solve"] = time.perf_counter() - t1
    # the maximum principle holds exactly; the solve leaves round-off of either sign
    np.maximum(out, 0.0, out=out)
    out /= out.sum(axis=1, keepdims=True)
    seconds["total"] = time.perf_counter() - t0
    if return_grid:
        return out, CageGrid(shape, h, int(n_int), int(band.size), seconds)
    return out


class CageDeformer(WeightedDeformer):
    """Mesh vertices bound to motors on the cage vertices through cage harmonic coordinates.

    `pose` takes one motor per cage vertex (rest motors identity unless given). `grid`
    reports the precomputation.

    Parameters
    ----------
    points : array_like
        (P, 3) the points (mesh vertices) inside the cage.
    cage_vertices, cage_faces : array_like
        The closed cage.
    resolution : int, optional
        As for :func:`cage_harmonic_coordinates`.
    rest_motors, k, rest_normals, faces, dtype
        As for :class:`~skins.weighted.WeightedDeformer`.

    Examples
    --------
    >>> import trimesh
    >>> box = trimesh.creation.box()
    >>> from rigkit.algebra.motor import Motor
    >>> d = CageDeformer(np.zeros((1, 3)), box.vertices, box.faces, resolution=8)
    >>> shift = Motor.from_translation(np.tile([0, 0, 1.0], (8, 1)))
    >>> d.pose(shift).round(12).tolist()
    [[0.0, 0.0, 1.0]]
    """

    def __init__(
        self,
        points: ArrayLike,
        cage_vertices: ArrayLike,
        cage_faces: ArrayLike,
        resolution: int = 32,
        *,
        rest_motors: MotorLike | None = None,
        k: int | None = None,
        rest_normals: ArrayLike | None = None,
        faces: ArrayLike | None = None,
        dtype: DTypeLike = np.float64,
    ) -> None:
        lam, grid = cage_harmonic_coordinates(cage_vertices, cage_faces, points, resolution, return_grid=True)
        self._cage_vertices = np.array(cage_vertices, dtype=np.float64)
        self._cage_faces = np.asarray(cage_faces)
        self._grid = grid
        super().__init__(points, lam, rest_motors, k=k, rest_normals=rest_normals, faces=faces, dtype=dtype)

    @property
    def grid(self) -> CageGrid:
        """The precomputation's :class:`CageGrid`.

        Examples
        --------
        >>> import trimesh
        >>> box = trimesh.creation.box()
        >>> CageDeformer(np.zeros((1, 3)), box.vertices, box.faces, resolution=8).grid.spacing
        0.125
        """
        return self._grid

    @property
    def cage_vertices(self) -> np.ndarray:
        """The rest cage's vertices (C, 3).

        Examples
        --------
        >>> import trimesh
        >>> box = trimesh.creation.box()
        >>> CageDeformer(np.zeros((1, 3)), box.vertices, box.faces, resolution=8).cage_vertices.shape
        (8, 3)
        """
        return self._cage_vertices

    @property
    def cage_faces(self) -> np.ndarray:
        """The cage's triangles (F, 3).

        Examples
        --------
        >>> import trimesh
        >>> box = trimesh.creation.box()
        >>> CageDeformer(np.zeros((1, 3)), box.vertices, box.faces, resolution=8).cage_faces.shape
        (12, 3)
        """
        return self._cage_faces

    @property
    def coordinates(self) -> Any:
        """The harmonic coordinates (P, C) as bound (before any truncation).

        Examples
        --------
        >>> import trimesh
        >>> box = trimesh.creation.box()
        >>> CageDeformer(np.zeros((1, 3)), box.vertices, box.faces, resolution=8).coordinates.shape
        (1, 8)
        """
        return self.full_weights

    def pose_classic(self, cage_points: ArrayLike) -> np.ndarray:
        """Positional harmonic-coordinate deformation for moved cage vertices.

        Displacement form p + Σ_j λ_j (P_j − P⁰_j): the rest pose is exact, where Σ_j λ_j P_j
        would carry the O(h) linear-precision error of the grid.

        Parameters
        ----------
        cage_points : array_like
            (C, 3) moved cage vertices.

        Returns
        -------
        numpy.ndarray
            (P, 3) positions.

        Examples
        --------
        >>> import trimesh
        >>> box = trimesh.creation.box()
        >>> d = CageDeformer(np.zeros((1, 3)), box.vertices, box.faces, resolution=8)
        >>> d.pose_classic(d.cage_vertices + [2.0, 0, 0]).round(12).tolist()
        [[2.0, 0.0, 0.0]]
        """
        P = np.asarray(cage_points, dtype=np.float64)
        if P.shape != self._cage_vertices.shape:
            raise InputError(f"cage_points: expected shape {self._cage_vertices.shape}, got {P.shape}")
        return self.displace(P - self._cage_vertices)
