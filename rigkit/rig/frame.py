"""The rig frame's per-vertex passes, compiled (:func:`rigkit.jit.kernel`).

A frame blends the skin of the joints that moved, adds each chain deformer's share of its
region and writes the moved rows (positions, renormalized normals) into the output arrays.
In numpy each of these is several gathers and scatters of (A, 3) temporaries; here each is
one pass over the rows it touches. A chain's fit samples (:func:`fit_samples`) are built
here too: a few frames per chain, where numpy's and scipy's per-call costs dominated.

Examples
--------
>>> import numpy as np
>>> p = np.zeros((3, 3))
>>> add_rows(p, np.array([0, 2]), np.array([0.5, 1.0]), np.ones((2, 3)))
>>> p[:, 0].tolist()
[0.5, 0.0, 1.0]
"""

from __future__ import annotations

import math

import numpy as np

from rigkit.algebra.kernels import from_rigid_matrices
from rigkit.jit import kernel


@kernel
def blend(
    w: np.ndarray,
    idx: np.ndarray,
    w_sum: np.ndarray,
    rest: np.ndarray,
    rest_normals: np.ndarray,
    deltas: np.ndarray,
    changed: np.ndarray,
    needed: np.ndarray,
    p: np.ndarray,
    n: np.ndarray,
    active: np.ndarray,
    joint_start: np.ndarray,
    joint_rows: np.ndarray,
) -> None:
    """Σ_j ω_j D_j p and Σ_j ω_j R_j n per row, for the rows weighted on a changed joint.

    Parameters
    ----------
    w, idx : (A, k) ndarray
        Each row's skin weights and joint indices.
    w_sum : (A, 1) ndarray
        Each row's weight total (the share of the skin in the vertex).
    rest, rest_normals : (A, 3) ndarray
        Rest positions and normals.
    deltas : (J, 4, 4) ndarray
        Joint motions from rest.
    changed : (J,) bool ndarray
        The joints that left their rest this frame.
    needed : (A,) bool ndarray
        Rows the caller reads even when no changed joint moves them (a moving chain's region).
    p, n : (A, 3) ndarray
        Receive the blended positions and normals (``w_sum`` × rest on the needed rows no
        changed joint moves; the rows neither blended nor needed are left unset: a rig's
        affected set is most of the mesh, and a frame moves a few limbs of it).
    active : (A,) bool ndarray
        All False on entry; receives which rows were blended.
    joint_start, joint_rows : (J + 1,) and (N,) int ndarray
        The rows weighted on each joint (:func:`joint_rows`): joint j's are
        ``joint_rows[joint_start[j]:joint_start[j + 1]]``. A frame moves a few limbs of a
        mesh whose affected set is most of it, so the rows to blend are gathered from the
        changed joints' lists rather than found by testing every row's weights.

    Returns
    -------
    None

    Examples
    --------
    >>> d = np.tile(np.eye(4), (2, 1, 1)); d[1, :3, 3] = [1.0, 0.0, 0.0]
    >>> w, idx = np.array([[0.5, 0.5]]), np.array([[0, 1]])
    >>> p, n, a = np.empty((1, 3)), np.empty((1, 3)), np.zeros(1, dtype=bool)
    >>> blend(w, idx, w.sum(1, keepdims=True), np.zeros((1, 3)), np.ones((1, 3)), d,
    ...       np.array([False, True]), np.zeros(1, dtype=bool), p, n, a, *joint_rows(w, idx, 2))
    >>> p.tolist(), n.tolist(), a.tolist()
    ([[0.5, 0.0, 0.0]], [[1.0, 1.0, 1.0]], [True])
    """
    for j in range(changed.shape[0]):
        if changed[j]:
            for t in range(joint_start[j], joint_start[j + 1]):
                active[joint_rows[t]] = True
    m = np.empty((3, 4))
    for a in range(w.shape[0]):
        s = w_sum[a, 0]
        if not active[a]:
            if not needed[a]:
                continue
            for c in range(3):
                p[a, c] = s * rest[a, c]
                n[a, c] = s * rest_normals[a, c]
            continue
        m[:] = 0.0
        for k in range(w.shape[1]):
            wk, j = w[a, k], idx[a, k]
            for r in range(3):
                for c in range(4):
                    m[r, c] += wk * deltas[j, r, c]
        x, y, z = rest[a, 0], rest[a, 1], rest[a, 2]
        u, v, t = rest_normals[a, 0], rest_normals[a, 1], rest_normals[a, 2]
        for r in range(3):
            p[a, r] = m[r, 0] * x + m[r, 1] * y + m[r, 2] * z + m[r, 3]
            n[a, r] = m[r, 0] * u + m[r, 1] * v + m[r, 2] * t


def joint_rows(w: np.ndarray, idx: np.ndarray, n_joints: int) -> tuple[np.ndarray, np.ndarray]:
    """Each joint's rows (those with a positive weight on it), for :func:`blend`: (starts, rows).

    Parameters
    ----------
    w, idx : (A, k) ndarray
        Each row's skin weights and joint indices.
    n_joints : int
        J, the number of joints.

    Returns
    -------
    starts : (J + 1,) int64 ndarray
        Joint j's rows are ``rows[starts[j]:starts[j + 1]]``.
    rows : (N,) int64 ndarray
        The rows, ascending within each joint.

    Examples
    --------
    >>> starts, rows = joint_rows(np.array([[1.0, 0.0], [0.5, 0.5]]), np.array([[0, 1], [1, 0]]), 3)
    >>> starts.tolist(), rows.tolist()
    ([0, 2, 3, 3], [0, 1, 1])
    """
    a, k = np.nonzero(w > 0.0)
    j = idx[a, k].astype(np.int64)
    # the (joint, row) pairs as one sorted key each, joint-major: a row weighted twice on one
    # joint counts once (a 1-D unique, several times faster than unique(axis=0) on pairs)
    n_rows = np.int64(max(len(w), 1))
    keys = np.unique(j * n_rows + a)
    starts = np.searchsorted(keys, np.arange(n_joints + 1, dtype=np.int64) * n_rows).astype(np.int64)
    return starts, np.ascontiguousarray(keys % n_rows, dtype=np.int64)


@kernel
def add_rows(p: np.ndarray, rows: np.ndarray, share: np.ndarray, values: np.ndarray) -> None:
    """``p[rows[i]] += share[i] * values[i]`` in place.

    Parameters
    ----------
    p : (A, 3) ndarray
        Accumulator.
    rows : (R,) int ndarray
        Rows of ``p``.
    share : (R,) ndarray
        Weights.
    values : (R, 3) ndarray
        What is added.

    Returns
    -------
    None

    Examples
    --------
    >>> p = np.zeros((2, 3)); add_rows(p, np.array([1]), np.array([2.0]), np.ones((1, 3))); p[1].tolist()
    [2.0, 2.0, 2.0]
    """
    for i in range(rows.shape[0]):
        r, s = rows[i], share[i]
        for c in range(3):
            p[r, c] += s * values[i, c]


@kernel
def add_rest_rows(
    p: np.ndarray,
    n: np.ndarray,
    rows: np.ndarray,
    share: np.ndarray,
    rest: np.ndarray,
    rest_normals: np.ndarray,
    touched: np.ndarray,
) -> None:
    """A chain at rest adds its share of the rest position and normal, on the touched rows.

    Parameters
    ----------
    p, n : (A, 3) ndarray
        Accumulators.
    rows : (R,) int ndarray
        The chain's rows.
    share : (R,) ndarray
        Its share of each.
    rest, rest_normals : (A, 3) ndarray
        Rest values, indexed by row.
    touched : (A,) bool ndarray
        The rows something moved (the others keep the exact rest values).

    Returns
    -------
    None

    Examples
    --------
    >>> p, n = np.zeros((2, 3)), np.zeros((2, 3))
    >>> add_rest_rows(p, n, np.array([0, 1]), np.ones(2), np.ones((2, 3)), np.ones((2, 3)), np.array([True, False]))
    >>> p[:, 0].tolist()
    [1.0, 0.0]
    """
    for i in range(rows.shape[0]):
        r, s = rows[i], share[i]
        if touched[r]:
            for c in range(3):
                p[r, c] += s * rest[r, c]
                n[r, c] += s * rest_normals[r, c]


@kernel
def write_rows(
    positions: np.ndarray,
    normals: np.ndarray,
    vertices: np.ndarray,
    p: np.ndarray,
    n: np.ndarray,
    touched: np.ndarray,
    rest_normals: np.ndarray,
) -> None:
    """Write the touched rows into the outputs, normals renormalized.

    A normal that sums to zero (opposite contributions) keeps its rest value.

    Parameters
    ----------
    positions, normals : (V, 3) ndarray
        The frame's outputs, updated in place.
    vertices : (A,) int ndarray
        Each row's vertex.
    p, n : (A, 3) ndarray
        The rows' positions and (unnormalized) normals.
    touched : (A,) bool ndarray
        The rows to write.
    rest_normals : (A, 3) ndarray
        The fallback normals.

    Returns
    -------
    None

    Examples
    --------
    >>> pos, nrm = np.zeros((2, 3)), np.zeros((2, 3))
    >>> write_rows(pos, nrm, np.array([1]), np.ones((1, 3)), np.array([[0.0, 0.0, 2.0]]),
    ...            np.array([True]), np.ones((1, 3)))
    >>> pos[1].tolist(), nrm[1].tolist()
    ([1.0, 1.0, 1.0], [0.0, 0.0, 1.0])
    """
    for r in range(vertices.shape[0]):
        if not touched[r]:
            continue
        v = vertices[r]
        length = math.sqrt(n[r, 0] * n[r, 0] + n[r, 1] * n[r, 1] + n[r, 2] * n[r, 2])
        for c in range(3):
            positions[v, c] = p[r, c]
            normals[v, c] = n[r, c] / length if length > 1e-300 else rest_normals[r, c]


@kernel
def fit_samples(rotations: np.ndarray, positions: np.ndarray, rest_frames: np.ndarray, bones: int) -> np.ndarray:
    """The key-motor fit's sample frames of a solved chain, as motors (2m + 1, 8).

    Along the joints (see :meth:`rigkit.rig.binding.PoseFit.fit`): the root's rest frame at
    the root; bone i's posed frame R_i F_i at its midpoint and, at each inner joint, the
    rotation halfway between the two bones' frames (along the shortest arc), placed on the
    joint; the last bone's frame at the tip. The motors are those of
    :func:`rigkit.algebra.kernels.from_rigid_matrices` (the frames are products of rotations,
    orthogonal to rounding, so no nearest-rotation step is needed).

    Parameters
    ----------
    rotations : (n+1, 3, 3) ndarray
        The IK result's rotations from rest.
    positions : (n+1, 3) ndarray
        Its points.
    rest_frames : (n+1, 3, 3) ndarray
        The rest frames of the points.
    bones : int
        m, the bones the fit runs along.

    Returns
    -------
    (2m + 1, 8) ndarray
        Motor components.

    Examples
    --------
    >>> still = np.repeat(np.eye(3)[None], 3, axis=0)
    >>> points = np.array([[0.0, 0, 0], [0, 1, 0], [0, 2, 0]])
    >>> m = fit_samples(still, points, still, 2)
    >>> m.shape, m[:, 0].tolist()
    ((5, 8), [1.0, 1.0, 1.0, 1.0, 1.0])
    """
    m = bones
    frames = np.empty((m, 3, 3))
    for i in range(m):
        for r in range(3):
            for c in range(3):
                frames[i, r, c] = (
                    rotations[i, r, 0] * rest_frames[i, 0, c]
                    + rotations[i, r, 1] * rest_frames[i, 1, c]
                    + rotations[i, r, 2] * rest_frames[i, 2, c]
                )
    mats = np.zeros((2 * m + 1, 4, 4))
    mats[:, 3, 3] = 1.0
    mats[0, :3, :3] = rest_frames[0]
    mats[0, :3, 3] = positions[0]
    for i in range(m):
        mats[2 * i + 1, :3, :3] = frames[i]
        for c in range(3):
            mats[2 * i + 1, c, 3] = 0.5 * (positions[i, c] + positions[i + 1, c])
    mats[2 * m, :3, :3] = frames[m - 1]
    mats[2 * m, :3, 3] = positions[m]
    if m > 1:
        rel = np.zeros((m - 1, 4, 4))
        for i in range(m - 1):
            for r in range(3):
                for c in range(3):
                    rel[i, r, c] = (
                        frames[i, 0, r] * frames[i + 1, 0, c]
                        + frames[i, 1, r] * frames[i + 1, 1, c]
                        + frames[i, 2, r] * frames[i + 1, 2, c]
                    )
            rel[i, 3, 3] = 1.0
        q = from_rigid_matrices(rel)[0]
        for i in range(m - 1):
            # the half turn of the rotor (w, x, y, z), w >= 0 (the shortest arc): (1 + w, x, y, z) normalized
            sign = -1.0 if q[i, 0] < 0.0 else 1.0
            w, x, y, z = 1.0 + sign * q[i, 0], -sign * q[i, 3], -sign * q[i, 2], -sign * q[i, 1]
            norm = math.sqrt(w * w + x * x + y * y + z * z)
            w, x, y, z = w / norm, x / norm, y / norm, z / norm
            h = np.empty((3, 3))
            h[0, 0], h[0, 1], h[0, 2] = 1.0 - 2.0 * (y * y + z * z), 2.0 * (x * y - w * z), 2.0 * (x * z + w * y)
            h[1, 0], h[1, 1], h[1, 2] = 2.0 * (x * y + w * z), 1.0 - 2.0 * (x * x + z * z), 2.0 * (y * z - w * x)
            h[2, 0], h[2, 1], h[2, 2] = 2.0 * (x * z - w * y), 2.0 * (y * z + w * x), 1.0 - 2.0 * (x * x + y * y)
            s = 2 * i + 2
            for r in range(3):
                for c in range(3):
                    mats[s, r, c] = frames[i, r, 0] * h[0, c] + frames[i, r, 1] * h[1, c] + frames[i, r, 2] * h[2, c]
                mats[s, r, 3] = positions[i + 1, r]
    return from_rigid_matrices(mats)[0]
