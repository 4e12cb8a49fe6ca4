"""Array kernels of the motor algebra on raw component arrays.

A motor is stored as 8 float64 components in the order
``(1, e12, e31, e23, e1∞, e2∞, e3∞, e123∞)`` (:class:`rigkit.algebra.Motor`). The even subalgebra
of G(4,1) spanned by these is isomorphic to the dual quaternions through

    r = (w, x, y, z) = (c[0], -c[3], -c[2], -c[1])     (rotation quaternion)
    d = (w, x, y, z) = (c[7],  c[4],  c[5],  c[6])     (dual part)

with ε = e123∞ (it squares to zero and commutes with every rotor). The geometric
product is therefore the dual-quaternion product, which these kernels use. Under the
CGA conventions a translation by t has dual part ``d = -½ t r`` (the textbook dual
quaternion has ``+½ t r``).

The kernels work on slabs of rows small enough to stay in cache: numpy element-wise
operations on a million rows are memory-bound, on 16k rows they are not.
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from typing import Any

import numpy as np

from rigkit.algebra.rigid import rigid_matrix
from rigkit.jit import kernel

CHUNK = 16384

# Column indices into the component array.
S, E12, E31, E23, E1I, E2I, E3I, E123I = range(8)


def _chunks(n: int) -> Iterator[slice]:
    for start in range(0, n, CHUNK):
        yield slice(start, min(start + CHUNK, n))


def _quats(c: np.ndarray) -> tuple[np.ndarray, ...]:
    """(rw, rx, ry, rz, dw, dx, dy, dz) as contiguous rows of a (8, n) copy."""
    q = np.empty((8, c.shape[0]))
    q[0] = c[:, S]
    q[1] = c[:, E23]
    q[2] = c[:, E31]
    q[3] = c[:, E12]
    np.negative(q[1:4], out=q[1:4])
    q[4] = c[:, E123I]
    q[5] = c[:, E1I]
    q[6] = c[:, E2I]
    q[7] = c[:, E3I]
    return tuple(q)


def _store(
    out: np.ndarray,
    rw: np.ndarray,
    rx: np.ndarray,
    ry: np.ndarray,
    rz: np.ndarray,
    dw: np.ndarray,
    dx: np.ndarray,
    dy: np.ndarray,
    dz: np.ndarray,
) -> None:
    out[:, S] = rw
    out[:, E23] = -rx
    out[:, E31] = -ry
    out[:, E12] = -rz
    out[:, E123I] = dw
    out[:, E1I] = dx
    out[:, E2I] = dy
    out[:, E3I] = dz


def _qmul(
    aw: Any, ax: Any, ay: Any, az: Any, bw: Any, bx: Any, by: Any, bz: Any
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    return (
        aw * bw - ax * bx - ay * by - az * bz,
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by - ax * bz + ay * bw + az * bx,
        aw * bz + ax * by - ay * bx + az * bw,
    )


def product(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Geometric product of motors row by row: apply ``b``, then ``a``.

    Parameters
    ----------
    a, b : (n, 8) ndarray
        Motor components.

    Returns
    -------
    (n, 8) ndarray
        ``a_i b_i``.

    Examples
    --------
    >>> from rigkit.algebra import Motor
    >>> a, b = Motor.random(2, rng=0).as_array()
    >>> np.allclose(product(a[None], b[None])[0], (Motor(a) * Motor(b)).as_array())
    True
    """
    return _product(a, b)


@kernel
def _product(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    # dual-quaternion product per row; a row count of 1 broadcasts against the other
    n = max(a.shape[0], b.shape[0])
    out = np.empty((n, 8))
    for i in range(n):
        ia = i if a.shape[0] > 1 else 0
        ib = i if b.shape[0] > 1 else 0
        aw, ax, ay, az = a[ia, S], -a[ia, E23], -a[ia, E31], -a[ia, E12]
        bw, bx, by, bz = b[ib, S], -b[ib, E23], -b[ib, E31], -b[ib, E12]
        pw, px, py, pz = a[ia, E123I], a[ia, E1I], a[ia, E2I], a[ia, E3I]
        qw, qx, qy, qz = b[ib, E123I], b[ib, E1I], b[ib, E2I], b[ib, E3I]
        # r = ra rb; d = ra db + da rb (the same sums as _qmul)
        out[i, S] = aw * bw - ax * bx - ay * by - az * bz
        out[i, E23] = -(aw * bx + ax * bw + ay * bz - az * by)
        out[i, E31] = -(aw * by - ax * bz + ay * bw + az * bx)
        out[i, E12] = -(aw * bz + ax * by - ay * bx + az * bw)
        out[i, E123I] = (aw * qw - ax * qx - ay * qy - az * qz) + (pw * bw - px * bx - py * by - pz * bz)
        out[i, E1I] = (aw * qx + ax * qw + ay * qz - az * qy) + (pw * bx + px * bw + py * bz - pz * by)
        out[i, E2I] = (aw * qy - ax * qz + ay * qw + az * qx) + (pw * by - px * bz + py * bw + pz * bx)
        out[i, E3I] = (aw * qz + ax * qy - ay * qx + az * qw) + (pw * bz + px * by - py * bx + pz * bw)
    return out


def reverse(c: np.ndarray) -> np.ndarray:
    """The reverse M̃ (the inverse of a unit motor): the bivector parts change sign.

    Parameters
    ----------
    c : (..., 8) ndarray
        Motor components.

    Returns
    -------
    (..., 8) ndarray
        A new array.

    Examples
    --------
    >>> reverse(np.arange(8.0)).tolist()
    [0.0, -1.0, -2.0, -3.0, -4.0, -5.0, -6.0, 7.0]
    """
    out = c.copy()
    out[..., 1:7] *= -1.0
    return out


def normalize(c: np.ndarray) -> np.ndarray:
    """Project onto M M̃ = 1: unit rotation quaternion, dual part orthogonal to it.

    Parameters
    ----------
    c : (n, 8) ndarray
        Components near a motor (a non-zero rotation part).

    Returns
    -------
    (n, 8) ndarray
        The projected motors.

    Examples
    --------
    >>> normalize(np.array([[2.0, 0, 0, 0, 0, 0, 0, 0]])).tolist()
    [[1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]]
    """
    q = np.stack(_quats(c))
    r, d = q[:4], q[4:]
    norm = np.sqrt(np.einsum("ij,ij->j", r, r))
    r = r / norm
    d = d / norm
    d = d - np.einsum("ij,ij->j", r, d) * r
    out = np.empty_like(c)
    _store(out, *r, *d)
    return out


# |ω| from which `exp` switches to the unit-axis form (`_exp_huge`): below it neither θ² nor
# the products of ω with c2 ≈ 1/θ² leave the float64 range
_HUGE_THETA = 1e150


def _exp_huge(b: np.ndarray) -> np.ndarray:
    """`exp` of bivectors (m, 6) with |ω| ≥ 1e150, through the unit axis n = ω/|ω|.

    With it,

        r = (cos θ, sin θ · n),  d = (−sin θ (n·v), sinc θ · v + (n·v)(cos θ − sinc θ) n).

    The angle is then far beyond float64 resolution (one ulp of θ is many turns); what
    matters is a unit motor, so θ is clipped to the largest float when |ω| overflows.
    """
    w = -b[:, 2::-1]
    v = b[:, 3:]
    peak = np.abs(w).max(axis=1, keepdims=True)
    u = w / peak
    size = np.sqrt(np.einsum("ij,ij->i", u, u))
    n = u / size[:, None]
    with np.errstate(over="ignore"):
        theta = np.minimum(peak[:, 0] * size, np.finfo(np.float64).max)
    sin, cos = np.sin(theta), np.cos(theta)
    nv = np.einsum("ij,ij->i", n, v)
    d = (sin / theta)[:, None] * v + (nv * (cos - sin / theta))[:, None] * n
    out = np.empty((len(b), 8))
    r = sin[:, None] * n
    _store(out, cos, r[:, 0], r[:, 1], r[:, 2], -sin * nv, d[:, 0], d[:, 1], d[:, 2])
    return out


def exp(bivectors: np.ndarray) -> np.ndarray:
    """Motor exponential of bivectors (n, 6) in the order (e12, e31, e23, e1∞, e2∞, e3∞).

    With ω = (−b23, −b31, −b12) (half the rotation vector) and v = (b1∞, b2∞, b3∞), the
    dual-quaternion exponential of ω + ε v is, for θ = |ω|,

        r = (cos θ, sinc θ · ω)
        d = (−sinc θ · (ω·v), sinc θ · v + (ω·v) · (cos θ − sinc θ)/θ² · ω)

    which is the screw motion by angle 2θ about the axis ω/θ (Dorst & Valkenburg 2011).

    Parameters
    ----------
    bivectors : (n, 6) ndarray
        Bivector components.

    Returns
    -------
    (n, 8) ndarray
        Unit motors.

    Examples
    --------
    >>> exp(np.array([[0.0, 0, 0, -0.5, 0, 0]])).tolist()
    [[1.0, 0.0, 0.0, 0.0, -0.5, 0.0, 0.0, -0.0]]
    """
    out, huge = _exp(bivectors)
    if huge:
        b = bivectors
        with np.errstate(over="ignore", invalid="ignore"):  # the rows that overflow are the huge ones
            theta = np.sqrt(b[:, 0] ** 2 + b[:, 1] ** 2 + b[:, 2] ** 2)
        rows = ~(theta < _HUGE_THETA)
        out[rows] = _exp_huge(b[rows])
    return out


@kernel
def _sinc1(x: float) -> float:
    # sin x / x directly: np.sinc(x / π) rounds x / π first, an absolute error of ~eps·x in the
    # angle (5e-5 rad at x = 5e11, enough to denormalize the rotor)
    return 1.0 if x == 0.0 else math.sin(x) / x


@kernel
def _c2(x: float) -> float:
    # (cos x − sin x / x) / x², the Taylor polynomial where the difference cancels
    x2 = x * x
    if x < 0.02:
        return -1.0 / 3.0 + x2 * (1.0 / 30.0 - x2 * (1.0 / 840.0))
    return (math.cos(x) - _sinc1(x)) / x2


@kernel
def _exp(b: np.ndarray) -> tuple[np.ndarray, bool]:
    # the formulas of `exp` row by row; rows with |ω| ≥ 1e150 (or NaN) are flagged for
    # _exp_huge, as their products overflow here
    n = b.shape[0]
    out = np.empty((n, 8))
    huge = False
    for i in range(n):
        wx, wy, wz = -b[i, 2], -b[i, 1], -b[i, 0]
        vx, vy, vz = b[i, 3], b[i, 4], b[i, 5]
        theta = math.sqrt(wx * wx + wy * wy + wz * wz)
        if not theta < _HUGE_THETA:
            huge = True
        sc = _sinc1(theta)
        c2 = _c2(theta)
        # sinc θ (ω·v) and c2 (ω·v) as dot products of v with the bounded sinc θ ω and c2 ω:
        # ω·v itself overflows for |ω||v| ≳ 1e308
        rx, ry, rz = sc * wx, sc * wy, sc * wz
        pc2 = (c2 * wx) * vx + (c2 * wy) * vy + (c2 * wz) * vz
        out[i, S] = math.cos(theta)
        out[i, E23] = -rx
        out[i, E31] = -ry
        out[i, E12] = -rz
        out[i, E123I] = -(rx * vx + ry * vy + rz * vz)
        out[i, E1I] = sc * vx + pc2 * wx
        out[i, E2I] = sc * vy + pc2 * wy
        out[i, E3I] = sc * vz + pc2 * wz
    return out, huge


def log(c: np.ndarray) -> np.ndarray:
    """Motor logarithm, the inverse of :func:`exp`.

    Each motor is first taken to the hemisphere of non-negative scalar part (M and −M
    are the same motion), so the half-angle θ = atan2(|r_xyz|, r_w) lies in [0, π/2]
    and sinc θ ≥ 2/π: no division is ill-conditioned. A rotation of exactly π has two
    logarithms (±); the one returned is the one whose rotor has the given sign.

    Parameters
    ----------
    c : (n, 8) ndarray
        Unit motors.

    Returns
    -------
    (n, 6) ndarray
        Bivectors (e12, e31, e23, e1∞, e2∞, e3∞).

    Examples
    --------
    >>> b = np.random.default_rng(0).uniform(-1, 1, size=(5, 6))
    >>> np.allclose(log(exp(b)), b)
    True
    """
    return _log(c)


@kernel
def _log(c: np.ndarray) -> np.ndarray:
    # the formulas of `log`, row by row
    n = c.shape[0]
    out = np.empty((n, 6))
    for i in range(n):
        sign = -1.0 if c[i, S] < 0.0 else 1.0
        rw, rx, ry, rz = sign * c[i, S], -sign * c[i, E23], -sign * c[i, E31], -sign * c[i, E12]
        dw, dx, dy, dz = sign * c[i, E123I], sign * c[i, E1I], sign * c[i, E2I], sign * c[i, E3I]
        s = math.sqrt(rx * rx + ry * ry + rz * rz)
        theta = math.atan2(s, rw)
        inv_sc = 1.0 / _sinc1(theta)
        wx, wy, wz = rx * inv_sc, ry * inv_sc, rz * inv_sc
        pc2 = (-dw * inv_sc) * _c2(theta)
        out[i, 0] = -wz
        out[i, 1] = -wy
        out[i, 2] = -wx
        out[i, 3] = (dx - pc2 * wx) * inv_sc
        out[i, 4] = (dy - pc2 * wy) * inv_sc
        out[i, 5] = (dz - pc2 * wz) * inv_sc
    return out


def _translation(
    rw: np.ndarray,
    rx: np.ndarray,
    ry: np.ndarray,
    rz: np.ndarray,
    dw: np.ndarray,
    dx: np.ndarray,
    dy: np.ndarray,
    dz: np.ndarray,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    # t = −2 (d r̄)_xyz = −2 (rw·dv − dw·rv + rv × dv)
    return (
        -2.0 * (rw * dx - dw * rx + ry * dz - rz * dy),
        -2.0 * (rw * dy - dw * ry + rz * dx - rx * dz),
        -2.0 * (rw * dz - dw * rz + rx * dy - ry * dx),
    )


def translation(c: np.ndarray) -> np.ndarray:
    """Translation parts of motors: the images of the origin.

    Parameters
    ----------
    c : (n, 8) ndarray
        Unit motors.

    Returns
    -------
    (n, 3) ndarray
        Translations.

    Examples
    --------
    >>> translation(exp(np.array([[0.0, 0, 0, 1.0, 2.0, 3.0]]))).tolist()
    [[-2.0, -4.0, -6.0]]
    """
    n = c.shape[0]
    out = np.empty((n, 3))
    for sl in _chunks(n):
        tx, ty, tz = _translation(*_quats(c[sl]))
        out[sl, 0], out[sl, 1], out[sl, 2] = tx, ty, tz
    return out


def apply(c: np.ndarray, points: np.ndarray, *, rotate_only: bool = False) -> np.ndarray:
    """Sandwich M X M̃ on Euclidean points, row by row.

    Parameters
    ----------
    c : (n, 8) ndarray
        Unit motors.
    points : (n, 3) ndarray
        Points (or directions with ``rotate_only``).
    rotate_only : bool, optional
        Apply the rotation parts only (for normals and directions).

    Returns
    -------
    (n, 3) ndarray
        The moved points.

    Examples
    --------
    >>> m = exp(np.array([[0.0, 0, 0, -0.5, 0, 0]]))
    >>> apply(m, np.zeros((1, 3))).tolist(), apply(m, np.ones((1, 3)), rotate_only=True).tolist()
    ([[1.0, 0.0, 0.0]], [[1.0, 1.0, 1.0]])
    """
    return _apply(c, points, rotate_only)


@kernel
def _apply(c: np.ndarray, points: np.ndarray, rotate_only: bool) -> np.ndarray:
    # one pass over the rows, in registers (v' = v + 2 w (u × v) + 2 u × (u × v) for the rotor
    # u = (rx, ry, rz), then the translation of _translation); a row
    # count of 1 (one motor, or one point) broadcasts against the other
    n = max(c.shape[0], points.shape[0])
    out = np.empty((n, 3))
    one = c.shape[0] == 1
    rw, rx, ry, rz = c[0, S], -c[0, E23], -c[0, E31], -c[0, E12]
    dw, dx, dy, dz = c[0, E123I], c[0, E1I], c[0, E2I], c[0, E3I]
    for i in range(n):
        if not one:
            rw, rx, ry, rz = c[i, S], -c[i, E23], -c[i, E31], -c[i, E12]
            dw, dx, dy, dz = c[i, E123I], c[i, E1I], c[i, E2I], c[i, E3I]
        j = i if points.shape[0] > 1 else 0
        px, py, pz = points[j, 0], points[j, 1], points[j, 2]
        cx = ry * pz - rz * py
        cy = rz * px - rx * pz
        cz = rx * py - ry * px
        ex = ry * cz - rz * cy
        ey = rz * cx - rx * cz
        ez = rx * cy - ry * cx
        x = px + 2.0 * (rw * cx + ex)
        y = py + 2.0 * (rw * cy + ey)
        z = pz + 2.0 * (rw * cz + ez)
        if not rotate_only:
            x += -2.0 * (rw * dx - dw * rx + ry * dz - rz * dy)
            y += -2.0 * (rw * dy - dw * ry + rz * dx - rx * dz)
            z += -2.0 * (rw * dz - dw * rz + rx * dy - ry * dx)
        out[i, 0], out[i, 1], out[i, 2] = x, y, z
    return out


def to_matrix(c: np.ndarray) -> np.ndarray:
    """Homogeneous rigid 4×4 matrices of motors (assembled by :func:`rigkit.algebra.rigid_matrix`).

    Parameters
    ----------
    c : (n, 8) ndarray
        Unit motors.

    Returns
    -------
    (n, 4, 4) ndarray
        ``[[R, t], [0, 0, 0, 1]]``.

    Examples
    --------
    >>> (to_matrix(exp(np.array([[0.0, 0, 0, -0.5, 0, 0]])))[0, :3, 3] + 0.0).tolist()
    [1.0, 0.0, 0.0]
    """
    return rigid_matrix(rotation_matrix(c), translation(c))


def rotation_matrix(c: np.ndarray) -> np.ndarray:
    """Rotation matrices of motors.

    Parameters
    ----------
    c : (n, 8) ndarray
        Unit motors.

    Returns
    -------
    (n, 3, 3) ndarray
        Column-vector rotation matrices.

    Examples
    --------
    >>> from scipy.spatial.transform import Rotation
    >>> q = Rotation.random(3, rng=0).as_quat()
    >>> np.allclose(rotation_matrix(from_quaternion_translation(q, np.zeros((3, 3)))),
    ...             Rotation.from_quat(q).as_matrix())
    True
    """
    # written out rather than through scipy's Rotation (1.6× slower here): the spline
    # deformer converts its key motors every frame
    rw, rx, ry, rz = _quats(c)[:4]
    m = np.empty((c.shape[0], 3, 3))
    xx, yy, zz = rx * rx, ry * ry, rz * rz
    xy, xz, yz = rx * ry, rx * rz, ry * rz
    wx, wy, wz = rw * rx, rw * ry, rw * rz
    m[:, 0, 0] = 1 - 2 * (yy + zz)
    m[:, 0, 1] = 2 * (xy - wz)
    m[:, 0, 2] = 2 * (xz + wy)
    m[:, 1, 0] = 2 * (xy + wz)
    m[:, 1, 1] = 1 - 2 * (xx + zz)
    m[:, 1, 2] = 2 * (yz - wx)
    m[:, 2, 0] = 2 * (xz - wy)
    m[:, 2, 1] = 2 * (yz + wx)
    m[:, 2, 2] = 1 - 2 * (xx + yy)
    return m


def from_quaternion_translation(q_xyzw: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Motors from unit rotation quaternions and translations (rotate, then translate).

    Parameters
    ----------
    q_xyzw : (n, 4) ndarray
        Unit quaternions in (x, y, z, w) order.
    t : (n, 3) ndarray
        Translations.

    Returns
    -------
    (n, 8) ndarray
        Motor components.

    Examples
    --------
    >>> m = from_quaternion_translation(np.array([[0.0, 0, 0, 1]]), np.array([[1.0, 2, 3]]))
    >>> translation(m).tolist()
    [[1.0, 2.0, 3.0]]
    """
    rx, ry, rz, rw = q_xyzw[:, 0], q_xyzw[:, 1], q_xyzw[:, 2], q_xyzw[:, 3]
    tx, ty, tz = t[:, 0], t[:, 1], t[:, 2]
    # d = −½ (0, t) r
    dw, dx, dy, dz = _qmul(np.zeros_like(tx), tx, ty, tz, rw, rx, ry, rz)
    out = np.empty((q_xyzw.shape[0], 8))
    _store(out, rw, rx, ry, rz, -0.5 * dw, -0.5 * dx, -0.5 * dy, -0.5 * dz)
    return out


def quaternion(c: np.ndarray) -> np.ndarray:
    """Rotation quaternions of motors, in (x, y, z, w) order (sign as stored).

    Parameters
    ----------
    c : (n, 8) ndarray
        Motor components.

    Returns
    -------
    (n, 4) ndarray
        Rotation parts.

    Examples
    --------
    >>> quaternion(np.array([[1.0, 0, 0, 0, 0, 0, 0, 0]])).tolist()
    [[-0.0, -0.0, -0.0, 1.0]]
    """
    return np.stack([-c[:, E23], -c[:, E31], -c[:, E12], c[:, S]], axis=-1)


def dual_part(c: np.ndarray) -> np.ndarray:
    """Dual quaternion parts of motors, (w, x, y, z), under the CGA sign convention (d = −½ t r).

    Parameters
    ----------
    c : (n, 8) ndarray
        Motor components.

    Returns
    -------
    (n, 4) ndarray
        Components (e123∞, e1∞, e2∞, e3∞).

    Examples
    --------
    >>> dual_part(np.arange(8.0)[None]).tolist()
    [[7.0, 4.0, 5.0, 6.0]]
    """
    return np.stack([c[:, E123I], c[:, E1I], c[:, E2I], c[:, E3I]], axis=-1)


@kernel
def from_rigid_matrices(m: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Motors of rigid 4×4 matrices, with the checks :meth:`Motor.from_matrix` makes.

    The rotation's quaternion is scipy's (``Rotation.from_matrix``: Shepperd's choice of
    the largest of the diagonal and the trace, then normalized); its translation the last
    column. A matrix whose 3×3 block is not orthogonal to scipy's tolerance (``R Rᵀ`` within
    1e-12 of I off the diagonal, 1e-12 + 1e-5 on it) is flagged: scipy first takes the
    nearest rotation (by an SVD), which the caller does for those.

    Parameters
    ----------
    m : (n, 4, 4) ndarray
        Matrices.

    Returns
    -------
    motors : (n, 8) ndarray
        The motors (meaningful for the orthogonal rows).
    err : (n,) ndarray
        ``max |RᵀR − I|``.
    det : (n,) ndarray
        ``det R``.
    bottom : (n,) ndarray
        ``max |last row − (0, 0, 0, 1)|``.
    orthogonal : (n,) bool ndarray
        The rows converted here.

    Examples
    --------
    >>> m = np.eye(4)[None].copy(); m[0, :3, 3] = [1.0, 2.0, 3.0]
    >>> c, err, det, bottom, ok = from_rigid_matrices(m)
    >>> translation(c).tolist(), float(det[0]), bool(ok[0])
    ([[1.0, 2.0, 3.0]], 1.0, True)
    """
    n = m.shape[0]
    out = np.empty((n, 8))
    err, det, bottom = np.empty(n), np.empty(n), np.empty(n)
    ok = np.empty(n, dtype=np.bool_)
    q = np.empty(4)
    for a in range(n):
        e, o = 0.0, True
        for i in range(3):
            for j in range(3):
                g = m[a, 0, i] * m[a, 0, j] + m[a, 1, i] * m[a, 1, j] + m[a, 2, i] * m[a, 2, j]
                h = m[a, i, 0] * m[a, j, 0] + m[a, i, 1] * m[a, j, 1] + m[a, i, 2] * m[a, j, 2]
                eye = 1.0 if i == j else 0.0
                e = max(e, abs(g - eye))
                if not abs(h - eye) <= 1e-12 + 1e-5 * eye:
                    o = False
        err[a] = e
        ok[a] = o
        det[a] = (
            m[a, 0, 0] * (m[a, 1, 1] * m[a, 2, 2] - m[a, 1, 2] * m[a, 2, 1])
            - m[a, 0, 1] * (m[a, 1, 0] * m[a, 2, 2] - m[a, 1, 2] * m[a, 2, 0])
            + m[a, 0, 2] * (m[a, 1, 0] * m[a, 2, 1] - m[a, 1, 1] * m[a, 2, 0])
        )
        bottom[a] = max(abs(m[a, 3, 0]), abs(m[a, 3, 1]), abs(m[a, 3, 2]), abs(m[a, 3, 3] - 1.0))
        tr = m[a, 0, 0] + m[a, 1, 1] + m[a, 2, 2]
        choice, best = 0, m[a, 0, 0]
        for i in range(1, 3):
            if m[a, i, i] > best:
                choice, best = i, m[a, i, i]
        if tr > best:
            choice = 3
        if choice == 3:
            q[0], q[1], q[2], q[3] = m[a, 2, 1] - m[a, 1, 2], m[a, 0, 2] - m[a, 2, 0], m[a, 1, 0] - m[a, 0, 1], 1.0 + tr
        else:
            i = choice
            j = (i + 1) % 3
            k = (j + 1) % 3
            q[i] = 1.0 - tr + 2.0 * m[a, i, i]
            q[j] = m[a, j, i] + m[a, i, j]
            q[k] = m[a, k, i] + m[a, i, k]
            q[3] = m[a, k, j] - m[a, j, k]
        norm = math.sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3])
        rx, ry, rz, rw = q[0] / norm, q[1] / norm, q[2] / norm, q[3] / norm
        tx, ty, tz = m[a, 0, 3], m[a, 1, 3], m[a, 2, 3]
        # d = −½ (0, t) r (from_quaternion_translation)
        out[a, S], out[a, E23], out[a, E31], out[a, E12] = rw, -rx, -ry, -rz
        out[a, E123I] = -0.5 * (-tx * rx - ty * ry - tz * rz)
        out[a, E1I] = -0.5 * (tx * rw + ty * rz - tz * ry)
        out[a, E2I] = -0.5 * (-tx * rz + ty * rw + tz * rx)
        out[a, E3I] = -0.5 * (tx * ry - ty * rx + tz * rw)
    return out, err, det, bottom, ok
