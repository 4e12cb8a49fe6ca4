"""Linear blend skinning as glTF defines it, and tidying of per-vertex influences.

glTF skinning (spec §3.7.3): a vertex is moved by Σ_k w_k · J[j_k] with the joint
matrix J[j] = world(joint j) · inverseBind[j]; normals by the same matrices'
linear part (renormalized).
"""

from __future__ import annotations

import numpy as np

from rigkit.algebra.matrix3 import inverse3_into
from rigkit.errors import InputError
from rigkit.jit import kernel


def compact_influences(joints: np.ndarray, weights: np.ndarray, k: int | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Merge repeated joints per vertex, sort by weight (largest first), keep the ``k`` largest.

    Parameters
    ----------
    joints : (V, n) int array_like
        Joint index per influence slot.
    weights : (V, n) float array_like
        Non-negative weight per slot.
    k : int, optional
        Slots to keep (default ``n``).

    Returns
    -------
    joints, weights : (V, k) int64 and float64 ndarrays
        Each joint at most once per row among non-zero weights; unused slots hold joint 0
        and weight 0. Rows are renormalized to sum to one when they had any weight.

    Examples
    --------
    >>> j, w = compact_influences([[3, 1, 3]], [[0.25, 0.5, 0.25]], k=2)
    >>> j.tolist(), w.tolist()
    ([[1, 3]], [[0.5, 0.5]])
    """
    j = np.asarray(joints, dtype=np.int64)
    w = np.asarray(weights, dtype=np.float64)
    V, n = j.shape
    k = n if k is None else k
    if n == 0:
        return np.zeros((V, k), np.int64), np.zeros((V, k))
    order = np.argsort(j, axis=1, kind="stable")
    j = np.take_along_axis(j, order, 1)
    w = np.take_along_axis(w, order, 1).copy()
    # Fold runs of equal joints onto their first slot (a cumulative sum within each run).
    if n > 1:
        same = np.zeros_like(j, dtype=bool)
        same[:, 1:] = j[:, 1:] == j[:, :-1]
        if same.any():
            for c in range(n - 1, 0, -1):
                m = same[:, c]
                w[m, c - 1] += w[m, c]
                w[m, c] = 0.0
    order = np.argsort(-w, axis=1, kind="stable")[:, :k]
    j = np.take_along_axis(j, order, 1)
    w = np.take_along_axis(w, order, 1)
    if k > n:
        j = np.concatenate([j, np.zeros((V, k - n), np.int64)], axis=1)
        w = np.concatenate([w, np.zeros((V, k - n))], axis=1)
    s = w.sum(axis=1, keepdims=True)
    w = np.divide(w, s, out=np.zeros_like(w), where=s > 0)
    j = np.where(w > 0, j, 0)
    return j, w


def blend_matrices(matrices: np.ndarray, joints: np.ndarray, weights: np.ndarray) -> np.ndarray:
    """Per-vertex blended joint matrices Σ_k w_k · M[j_k][:3, :].

    Parameters
    ----------
    matrices : (J, 4, 4) ndarray
        Joint matrices (world · inverse bind).
    joints : (V, k) int ndarray
    weights : (V, k) float ndarray

    Returns
    -------
    (V, 3, 4) float64 ndarray

    Examples
    --------
    >>> m = np.stack([np.eye(4), np.eye(4)])
    >>> m[1, :3, 3] = 2.0
    >>> blend_matrices(m, np.array([[0, 1]]), np.array([[0.5, 0.5]]))[0, :, 3].tolist()
    [1.0, 1.0, 1.0]
    """
    m = np.ascontiguousarray(np.asarray(matrices, dtype=np.float64)[:, :3, :])
    j = np.ascontiguousarray(joints, dtype=np.int64)
    w = np.ascontiguousarray(weights, dtype=np.float64)
    return _blend(m, j, w)


@kernel
def _blend_row(m: np.ndarray, joints: np.ndarray, weights: np.ndarray, v: int, out: np.ndarray) -> None:
    # Influences in slot order (the order numpy summed them in before).
    out[:] = 0.0
    for c in range(joints.shape[1]):
        w = weights[v, c]
        if w == 0.0:
            continue
        mj = m[joints[v, c]]
        for r in range(3):
            for q in range(4):
                out[r, q] += w * mj[r, q]


@kernel
def _blend(m: np.ndarray, joints: np.ndarray, weights: np.ndarray) -> np.ndarray:
    V = joints.shape[0]
    out = np.zeros((V, 3, 4))
    for v in range(V):
        _blend_row(m, joints, weights, v, out[v])
    return out


def skin_corrections(
    matrices: np.ndarray,
    joints: np.ndarray,
    weights: np.ndarray,
    base: np.ndarray,
    base_normals: np.ndarray | None,
    positions: np.ndarray,
    normals: np.ndarray | None,
    floor: float,
    scratch: tuple[np.ndarray, np.ndarray] | None = None,
    tangents: tuple[np.ndarray, np.ndarray, np.ndarray, float] | None = None,
) -> tuple[np.ndarray, np.ndarray, float, float, int]:
    """Where glTF skinning of ``base`` misses ``positions`` by more than ``floor``, and the corrections.

    At every vertex the blended joint matrix B = Σ_k w_k · M[j_k] shows B·base; where that
    is more than ``floor`` from the exact position, the correction a morph target applies
    before skinning is B⁻¹(exact − shown) (linear part), and with normals the target's
    normal delta is unit(B⁻¹ n) − base normal, with tangents its tangent delta likewise.
    One compiled pass over the vertices.

    Parameters
    ----------
    matrices, joints, weights : ndarray
        The skin: (J, 4, 4) joint matrices (world · inverse bind) and each vertex's (V, k)
        joint indices and weights.
    base, positions : (V, 3) ndarrays
        Bind-space positions and the exact frame.
    base_normals, normals : (V, 3) ndarrays or None
        Bind-space and exact normals (both or neither).
    floor : float
        Distances up to this stay uncorrected.
    scratch : tuple of ndarray, optional
        Space for every vertex, reused across calls: (V,) int64 and (V, 9), (V, 6) or (V, 3) float64
        (see :func:`corrections_scratch`); the results are copies of what is used.
    tangents : tuple, optional
        With normals only (a viewer ignores tangents without them): the bind-space tangents
        (V, 3), the exact frame's (V, 3), which vertices have one (V,) bool (a zero tangent
        in the file keeps none) and a cosine: a vertex whose skinned tangent B·t makes a
        larger angle with the frame's than that cosine's is corrected whatever its
        distance, and every corrected vertex gets the tangent delta unit(B⁻¹ t) − t_bind.

    Returns
    -------
    rows : (R,) int64 ndarray
        The corrected vertices.
    deltas : (R, 3), (R, 6) or (R, 9) ndarray
        Position (normal, tangent) corrections in bind space.
    largest : float
        The largest Frobenius norm of the rows' blended linear skin matrices.
    far : float
        The largest distance at an uncorrected vertex.
    singular : int
        A corrected vertex whose blended matrix is singular (no bind space), or -1.

    Examples
    --------
    >>> m = np.eye(4)[None].copy()
    >>> m[0, :3, :3] *= 2.0  # a joint scaling by 2
    >>> rows, d, largest, far, bad = skin_corrections(m, np.zeros((2, 1), int), np.ones((2, 1)),
    ...     np.eye(3)[:2], None, np.array([[2.0, 0, 0], [0, 3.0, 0]]), None, 1e-9)
    >>> rows.tolist(), d.tolist(), round(largest**2, 9), far, bad
    ([1], [[0.0, 0.5, 0.0]], 12.0, 0.0, -1)
    """
    m = np.ascontiguousarray(np.asarray(matrices, dtype=np.float64)[:, :3, :])
    with_n = base_normals is not None and normals is not None
    none = np.zeros((0, 3))
    bn = np.ascontiguousarray(base_normals, dtype=np.float64) if with_n else none
    nf = np.ascontiguousarray(normals, dtype=np.float64) if with_n else none
    if tangents is not None and not with_n:
        raise InputError("skin_corrections: tangents are corrected with normals only")
    with_t = tangents is not None
    bt, ft, has_t, cos_floor = (none, none, np.zeros(0, np.bool_), 1.0) if tangents is None else tangents
    rows, d = corrections_scratch(len(base), with_n, with_t) if scratch is None else scratch
    if d.shape[1] != 3 + 3 * with_n + 3 * with_t:
        raise InputError(f"skin_corrections: scratch of {d.shape[1]} columns for {3 + 3 * with_n + 3 * with_t}")
    R, largest, far, bad = _skin_corrections(
        m,
        np.ascontiguousarray(joints, dtype=np.int64),
        np.ascontiguousarray(weights, dtype=np.float64),
        np.ascontiguousarray(base, dtype=np.float64),
        bn,
        np.ascontiguousarray(positions, dtype=np.float64),
        nf,
        float(floor),
        np.ascontiguousarray(bt, dtype=np.float64),
        np.ascontiguousarray(ft, dtype=np.float64),
        np.ascontiguousarray(has_t, dtype=np.bool_),
        float(cos_floor),
        rows,
        d,
    )
    # copies: a view would keep the whole scratch alive with every frame's result
    return rows[:R].copy(), d[:R].copy(), float(largest), float(far), int(bad)


def corrections_scratch(n_vertices: int, normals: bool, tangents: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """Working space of :func:`skin_corrections` for ``n_vertices`` vertices (with normals, tangents or not).

    Examples
    --------
    >>> [a.shape for a in corrections_scratch(5, True)]
    [(5,), (5, 6)]
    >>> corrections_scratch(5, True, tangents=True)[1].shape
    (5, 9)
    """
    return np.empty(n_vertices, np.int64), np.empty((n_vertices, 3 + 3 * normals + 3 * (normals and tangents)))


def skinned_distance(
    matrices: np.ndarray,
    joints: np.ndarray,
    weights: np.ndarray,
    rows: np.ndarray,
    shown: np.ndarray,
    at: np.ndarray,
    exact: np.ndarray,
) -> float:
    """The largest world-space length of bind-space differences at vertices ``rows``: max |B (shown[at] − exact)|.

    B is each row's blended linear skin matrix Σ_k w_k · M[j_k][:3, :3], recomputed (one
    compiled pass) rather than kept for every frame and vertex; ``shown`` (N, 3) is read at
    ``at`` (R,), ``exact`` (R, ≥3) in its first three columns.

    Examples
    --------
    >>> m = np.eye(4)[None] * [2.0, 2.0, 2.0, 1.0]
    >>> one = (np.zeros((3, 1), int), np.ones((3, 1)))
    >>> skinned_distance(m, *one, np.array([2]), np.array([[0.0, 0.0, 1.5]]), np.array([0]), np.zeros((1, 3)))
    3.0
    """
    return float(
        _skinned_distance(
            np.ascontiguousarray(np.asarray(matrices, dtype=np.float64)[:, :3, :]),
            np.ascontiguousarray(joints, dtype=np.int64),
            np.ascontiguousarray(weights, dtype=np.float64),
            np.ascontiguousarray(rows, dtype=np.int64),
            np.ascontiguousarray(shown, dtype=np.float64),
            np.ascontiguousarray(at, dtype=np.int64),
            np.asarray(exact, dtype=np.float64),
        )
    )


@kernel
def _skinned_distance(
    m: np.ndarray, j: np.ndarray, w: np.ndarray, rows: np.ndarray, p: np.ndarray, at: np.ndarray, ex: np.ndarray
) -> float:
    b = np.empty((3, 4))
    gap = np.empty(3)
    worst = 0.0
    for r in range(rows.shape[0]):
        _blend_row(m, j, w, rows[r], b)
        for i in range(3):
            gap[i] = p[at[r], i] - ex[r, i]
        s = 0.0
        for i in range(3):
            x = b[i, 0] * gap[0] + b[i, 1] * gap[1] + b[i, 2] * gap[2]
            s += x * x
        worst = max(worst, s)
    return np.sqrt(worst)


@kernel
def _skin_corrections(
    m: np.ndarray,
    joints: np.ndarray,
    weights: np.ndarray,
    base: np.ndarray,
    bn: np.ndarray,
    pos: np.ndarray,
    nrm: np.ndarray,
    floor: float,
    bt: np.ndarray,
    ft: np.ndarray,
    has_t: np.ndarray,
    cos_floor: float,
    rows: np.ndarray,
    d: np.ndarray,
) -> tuple[int, float, float, int]:
    V = joints.shape[0]
    has_n = bn.shape[0] == V and V > 0
    with_t = has_n and bt.shape[0] == V
    b = np.empty((3, 4))
    inv = np.empty((3, 3))
    miss = np.empty(3)
    R = 0
    far = 0.0
    largest = 0.0
    for v in range(V):
        _blend_row(m, joints, weights, v, b)
        dist2 = 0.0
        for r in range(3):
            miss[r] = pos[v, r] - (b[r, 0] * base[v, 0] + b[r, 1] * base[v, 1] + b[r, 2] * base[v, 2] + b[r, 3])
            dist2 += miss[r] * miss[r]
        dist = np.sqrt(dist2)
        if not dist > floor:
            # a vertex whose skinned tangent is off the frame's gets a corrective all the same
            turned = False
            if with_t and has_t[v]:
                s0 = b[0, 0] * bt[v, 0] + b[0, 1] * bt[v, 1] + b[0, 2] * bt[v, 2]
                s1 = b[1, 0] * bt[v, 0] + b[1, 1] * bt[v, 1] + b[1, 2] * bt[v, 2]
                s2 = b[2, 0] * bt[v, 0] + b[2, 1] * bt[v, 1] + b[2, 2] * bt[v, 2]
                length = max(np.sqrt(s0 * s0 + s1 * s1 + s2 * s2), 1e-300)
                turned = (s0 * ft[v, 0] + s1 * ft[v, 1] + s2 * ft[v, 2]) / length < cos_floor
            if not turned:
                far = max(far, dist)
                continue
        if abs(inverse3_into(b, inv)) < 1e-300:
            return R, np.sqrt(largest), far, v
        frob = 0.0
        for r in range(3):
            d[R, r] = inv[r, 0] * miss[0] + inv[r, 1] * miss[1] + inv[r, 2] * miss[2]
            for q in range(3):
                frob += b[r, q] * b[r, q]
        largest = max(largest, frob)
        if has_n:
            t0 = inv[0, 0] * nrm[v, 0] + inv[0, 1] * nrm[v, 1] + inv[0, 2] * nrm[v, 2]
            t1 = inv[1, 0] * nrm[v, 0] + inv[1, 1] * nrm[v, 1] + inv[1, 2] * nrm[v, 2]
            t2 = inv[2, 0] * nrm[v, 0] + inv[2, 1] * nrm[v, 1] + inv[2, 2] * nrm[v, 2]
            s = max(np.sqrt(t0 * t0 + t1 * t1 + t2 * t2), 1e-300)
            d[R, 3] = t0 / s - bn[v, 0]
            d[R, 4] = t1 / s - bn[v, 1]
            d[R, 5] = t2 / s - bn[v, 2]
        if with_t:  # unit(B⁻¹ t) − the bind tangent; a vertex the file gives no tangent keeps none
            t0 = inv[0, 0] * ft[v, 0] + inv[0, 1] * ft[v, 1] + inv[0, 2] * ft[v, 2]
            t1 = inv[1, 0] * ft[v, 0] + inv[1, 1] * ft[v, 1] + inv[1, 2] * ft[v, 2]
            t2 = inv[2, 0] * ft[v, 0] + inv[2, 1] * ft[v, 1] + inv[2, 2] * ft[v, 2]
            s = np.sqrt(t0 * t0 + t1 * t1 + t2 * t2)
            if has_t[v] and s > 0.0:
                d[R, 6] = t0 / s - bt[v, 0]
                d[R, 7] = t1 / s - bt[v, 1]
                d[R, 8] = t2 / s - bt[v, 2]
            else:
                d[R, 6] = d[R, 7] = d[R, 8] = 0.0
        rows[R] = v
        R += 1
    return R, np.sqrt(largest), far, -1


def skin_points(
    matrices: np.ndarray, joints: np.ndarray, weights: np.ndarray, points: np.ndarray, normals: np.ndarray | None = None
) -> np.ndarray | tuple[np.ndarray, np.ndarray]:
    """Linear blend skinning of points (and normals) by (J, 4, 4) joint matrices.

    Parameters
    ----------
    matrices : (J, 4, 4) ndarray
        Joint matrices (world · inverse bind).
    joints, weights : (V, k) ndarrays
        Influences per vertex.
    points : (V, 3) ndarray
    normals : (V, 3) ndarray, optional
        Moved by the blended linear part and renormalized (kept where that is zero).

    Returns
    -------
    (V, 3) ndarray, or a (points, normals) pair when ``normals`` is given

    Examples
    --------
    >>> m = np.eye(4)[None].copy()
    >>> m[0, :3, 3] = (0.0, 0.0, 1.0)
    >>> skin_points(m, np.zeros((1, 1), int), np.ones((1, 1)), np.zeros((1, 3))).tolist()
    [[0.0, 0.0, 1.0]]
    """
    b = blend_matrices(matrices, joints, weights)
    p = np.einsum("vij,vj->vi", b[:, :, :3], points) + b[:, :, 3]
    if normals is None:
        return p
    n = np.einsum("vij,vj->vi", b[:, :, :3], normals)
    norm = np.linalg.norm(n, axis=1, keepdims=True)
    n = np.divide(n, norm, out=np.asarray(normals, dtype=np.float64).copy(), where=norm > 1e-300)
    return p, n
