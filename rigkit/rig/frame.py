"""The rig frame's per-vertex passes, compiled (:func:`rigkit.jit.kernel`).

A frame blends the skin of the joints that moved, adds each chain deformer's share of its
region and writes the moved rows (positions, renormalized normals) into the output arrays.
In numpy each of these is several gathers and scatters of (A, 3) temporaries; here each is
one pass over the rows it touches.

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
    p: np.ndarray,
    n: np.ndarray,
    active: np.ndarray,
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
    p, n : (A, 3) ndarray
        Receive the blended positions and normals (``w_sum`` × rest on the other rows).
    active : (A,) bool ndarray
        Receives which rows were blended.

    Returns
    -------
    None

    Examples
    --------
    >>> d = np.tile(np.eye(4), (2, 1, 1)); d[1, :3, 3] = [1.0, 0.0, 0.0]
    >>> w, idx = np.array([[0.5, 0.5]]), np.array([[0, 1]])
    >>> p, n, a = np.empty((1, 3)), np.empty((1, 3)), np.empty(1, dtype=bool)
    >>> blend(w, idx, w.sum(1, keepdims=True), np.zeros((1, 3)), np.ones((1, 3)), d,
    ...       np.array([False, True]), p, n, a)
    >>> p.tolist(), n.tolist(), a.tolist()
    ([[0.5, 0.0, 0.0]], [[1.0, 1.0, 1.0]], [True])
    """
    m = np.empty((3, 4))
    for a in range(w.shape[0]):
        hit = False
        for k in range(w.shape[1]):
            if w[a, k] > 0.0 and changed[idx[a, k]]:
                hit = True
        active[a] = hit
        s = w_sum[a, 0]
        if not hit:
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
