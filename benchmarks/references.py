"""Compiled skinning references the benchmarks time rigkit against.

What a game engine's CPU skinning does per frame, compiled with the same numba options as
rigkit's own kernels (:func:`rigkit.jit.kernel`: cached, no fastmath, serial), so a ratio
against them measures the algorithm, not the interpreter:

- :func:`lbs` — linear blend skinning: each vertex gathers its k joint 3×4 matrices
  (k = 4 or 8 influences, the loop bound fixed per call), blends them by its weights and
  applies the blend to its rest position;
- :func:`dqs` — dual-quaternion skinning (Kavan et al. 2007): each vertex blends its k unit
  dual quaternions (sign-aligned with the first, the antipodality fix), normalizes by the
  real part's length and applies the rigid motion.

Precision follows the arrays given (float64 or float32; the benchmark rows say which). The
kernels write into a caller-owned output, as an engine writes its vertex buffer. Helpers
turn rigkit motors into the joint matrices and dual quaternions, and dense weights into
the k largest per vertex (:func:`skins.weighted.truncate_weights`).

Examples
--------
>>> import numpy as np
>>> from rigkit.algebra import Motor
>>> m = Motor.from_rotvec([[0.0, 0, 0.3], [0.2, 0, 0]], [[0, 0, 0], [1.0, 0, 0]])
>>> p = np.random.default_rng(0).normal(size=(5, 3))
>>> idx, w = np.zeros((5, 4), np.int32), np.zeros((5, 4))
>>> w[:, 0] = 1.0                                   # every vertex follows joint 0
>>> bool(np.allclose(lbs(p, idx, w, joint_matrices(m)), m[0].apply(p)))
True
>>> bool(np.allclose(dqs(p, idx, w, dual_quaternions(m)), m[0].apply(p)))
True
"""

from __future__ import annotations

import numpy as np

from rigkit.algebra import Motor
from rigkit.jit import kernel

__all__ = ["dqs", "dual_quaternions", "influences", "joint_matrices", "lbs", "lbs_with_normals"]


def joint_matrices(motors: Motor, dtype=np.float64) -> np.ndarray:
    """(J, 3, 4) rigid matrices of J motors (the skinning matrices, rest folded in)."""
    return np.ascontiguousarray(motors.as_matrix()[..., :3, :], dtype=dtype)


def dual_quaternions(motors: Motor, dtype=np.float64) -> np.ndarray:
    """(J, 8) unit dual quaternions (w, x, y, z | w, x, y, z) of J motors: q_r, q_d = ½ t q_r."""
    from scipy.spatial.transform import Rotation

    m = motors.as_matrix()
    q = Rotation.from_matrix(m[..., :3, :3]).as_quat()  # (x, y, z, w)
    qr = np.concatenate([q[:, 3:], q[:, :3]], axis=1)
    t = m[:, :3, 3]
    w, v = qr[:, 0], qr[:, 1:]
    qd = 0.5 * np.concatenate([(-(t * v).sum(axis=1))[:, None], w[:, None] * t + np.cross(t, v)], axis=1)
    return np.ascontiguousarray(np.concatenate([qr, qd], axis=1), dtype=dtype)


def influences(weights: np.ndarray, k: int, dtype=np.float64) -> tuple[np.ndarray, np.ndarray]:
    """The k largest weights per vertex, renormalized: joints (V, k) int32, weights (V, k)."""
    from skins.weighted import truncate_weights

    idx, val = truncate_weights(np.asarray(weights, np.float64), k)
    return np.ascontiguousarray(idx, dtype=np.int32), np.ascontiguousarray(val, dtype=dtype)


@kernel
def _blend(joints, weights, mats, i, k):
    # vertex i's blended 3×4 matrix as twelve scalars (registers, no per-vertex allocation),
    # started from the first influence so the sums keep the arrays' dtype
    w, m = weights[i, 0], mats[joints[i, 0]]
    a0, a1, a2, a3 = w * m[0, 0], w * m[0, 1], w * m[0, 2], w * m[0, 3]
    a4, a5, a6, a7 = w * m[1, 0], w * m[1, 1], w * m[1, 2], w * m[1, 3]
    a8, a9, a10, a11 = w * m[2, 0], w * m[2, 1], w * m[2, 2], w * m[2, 3]
    for c in range(1, k):
        j, w = joints[i, c], weights[i, c]
        m = mats[j]
        a0 += w * m[0, 0]
        a1 += w * m[0, 1]
        a2 += w * m[0, 2]
        a3 += w * m[0, 3]
        a4 += w * m[1, 0]
        a5 += w * m[1, 1]
        a6 += w * m[1, 2]
        a7 += w * m[1, 3]
        a8 += w * m[2, 0]
        a9 += w * m[2, 1]
        a10 += w * m[2, 2]
        a11 += w * m[2, 3]
    return a0, a1, a2, a3, a4, a5, a6, a7, a8, a9, a10, a11


@kernel
def _lbs_row(points, joints, weights, mats, out, i, k):
    a0, a1, a2, a3, a4, a5, a6, a7, a8, a9, a10, a11 = _blend(joints, weights, mats, i, k)
    x, y, z = points[i, 0], points[i, 1], points[i, 2]
    out[i, 0] = a0 * x + a1 * y + a2 * z + a3
    out[i, 1] = a4 * x + a5 * y + a6 * z + a7
    out[i, 2] = a8 * x + a9 * y + a10 * z + a11


@kernel
def _lbs4(points, joints, weights, mats, out):
    for i in range(points.shape[0]):
        _lbs_row(points, joints, weights, mats, out, i, 4)  # constant k: the loop unrolls


@kernel
def _lbs4_pn(points, normals, joints, weights, mats, out_p, out_n):
    # one blend per vertex serves its position and its normal (what an engine's skinning pass
    # does); the normal is renormalized, as rigkit's frame renormalizes its normals
    for i in range(points.shape[0]):
        a0, a1, a2, a3, a4, a5, a6, a7, a8, a9, a10, a11 = _blend(joints, weights, mats, i, 4)
        x, y, z = points[i, 0], points[i, 1], points[i, 2]
        out_p[i, 0] = a0 * x + a1 * y + a2 * z + a3
        out_p[i, 1] = a4 * x + a5 * y + a6 * z + a7
        out_p[i, 2] = a8 * x + a9 * y + a10 * z + a11
        x, y, z = normals[i, 0], normals[i, 1], normals[i, 2]
        nx, ny, nz = a0 * x + a1 * y + a2 * z, a4 * x + a5 * y + a6 * z, a8 * x + a9 * y + a10 * z
        r = np.sqrt(nx * nx + ny * ny + nz * nz)
        if r > 0.0:
            r = 1.0 / r
        out_n[i, 0], out_n[i, 1], out_n[i, 2] = nx * r, ny * r, nz * r


@kernel
def _lbs8(points, joints, weights, mats, out):
    for i in range(points.shape[0]):
        _lbs_row(points, joints, weights, mats, out, i, 8)


@kernel
def _dqs(points, joints, weights, dq, out):
    k = joints.shape[1]
    for i in range(points.shape[0]):
        j0 = joints[i, 0]
        q, w = dq[j0], weights[i, 0]
        b0, b1, b2, b3, b4, b5, b6, b7 = w * q[0], w * q[1], w * q[2], w * q[3], w * q[4], w * q[5], w * q[6], w * q[7]
        for c in range(1, k):
            j, w = joints[i, c], weights[i, c]
            # antipodality: q and −q are the same rotation; blend on the first one's side
            dot = dq[j, 0] * dq[j0, 0] + dq[j, 1] * dq[j0, 1] + dq[j, 2] * dq[j0, 2] + dq[j, 3] * dq[j0, 3]
            if dot < 0:
                w = -w
            q = dq[j]
            b0 += w * q[0]
            b1 += w * q[1]
            b2 += w * q[2]
            b3 += w * q[3]
            b4 += w * q[4]
            b5 += w * q[5]
            b6 += w * q[6]
            b7 += w * q[7]
        n = 1.0 / np.sqrt(b0 * b0 + b1 * b1 + b2 * b2 + b3 * b3)
        w0, x0, y0, z0 = b0 * n, b1 * n, b2 * n, b3 * n
        we, xe, ye, ze = b4 * n, b5 * n, b6 * n, b7 * n
        px, py, pz = points[i, 0], points[i, 1], points[i, 2]
        # p' = p + 2 v × (v × p + w p) + 2 (w t_e − w_e v + v × v_e), v = (x0, y0, z0)
        cx = y0 * pz - z0 * py + w0 * px
        cy = z0 * px - x0 * pz + w0 * py
        cz = x0 * py - y0 * px + w0 * pz
        tx = w0 * xe - we * x0 + y0 * ze - z0 * ye
        ty = w0 * ye - we * y0 + z0 * xe - x0 * ze
        tz = w0 * ze - we * z0 + x0 * ye - y0 * xe
        out[i, 0] = px + 2.0 * (y0 * cz - z0 * cy + tx)
        out[i, 1] = py + 2.0 * (z0 * cx - x0 * cz + ty)
        out[i, 2] = pz + 2.0 * (x0 * cy - y0 * cx + tz)


def lbs(
    points: np.ndarray,
    joints: np.ndarray,
    weights: np.ndarray,
    matrices: np.ndarray,
    out: np.ndarray | None = None,
) -> np.ndarray:
    """Linear blend skinning with 4 or 8 influences per vertex (compiled).

    ``points`` (V, 3), ``joints`` (V, k) int32, ``weights`` (V, k), ``matrices`` (J, 3, 4),
    all of one float dtype; writes and returns ``out`` (V, 3).
    """
    if out is None:
        out = np.empty_like(points)
    k = joints.shape[1]
    if k == 4:
        _lbs4(points, joints, weights, matrices, out)
    elif k == 8:
        _lbs8(points, joints, weights, matrices, out)
    else:
        raise ValueError(f"lbs: 4 or 8 influences per vertex, got {k}")
    return out


def lbs_with_normals(
    points: np.ndarray,
    normals: np.ndarray,
    joints: np.ndarray,
    weights: np.ndarray,
    matrices: np.ndarray,
    out: tuple[np.ndarray, np.ndarray],
) -> tuple[np.ndarray, np.ndarray]:
    """4-influence LBS of positions and unit normals in one pass (one blended matrix per vertex).

    ``points``, ``normals`` (V, 3), ``joints`` (V, 4) int32, ``weights`` (V, 4),
    ``matrices`` (J, 3, 4); writes ``out`` = (positions, normals) and returns it.
    """
    _lbs4_pn(points, normals, joints, weights, matrices, out[0], out[1])
    return out


def dqs(
    points: np.ndarray,
    joints: np.ndarray,
    weights: np.ndarray,
    dual_quats: np.ndarray,
    out: np.ndarray | None = None,
) -> np.ndarray:
    """Dual-quaternion skinning with k influences per vertex (compiled).

    ``points`` (V, 3), ``joints`` (V, k) int32, ``weights`` (V, k), ``dual_quats`` (J, 8)
    from :func:`dual_quaternions`; writes and returns ``out`` (V, 3).
    """
    if out is None:
        out = np.empty_like(points)
    _dqs(points, joints, weights, dual_quats, out)
    return out
