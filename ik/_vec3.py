"""3-vectors and 3×3 rotations as plain float tuples, for the per-joint work of one chain.

FABRIK's passes are sequential along the chain; on one chain each step touches a few
3-vectors, where a numpy call costs more than the arithmetic. These helpers mirror the
batched numpy functions of :mod:`ik.frames` (same formulas) for that scalar path.
Matrices are row-major tuples of three row tuples.
"""

from __future__ import annotations

import math

I3 = ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0))


def dot(a, b) -> float:
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def cross(a, b) -> tuple:
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


def unit(a) -> tuple[tuple, float]:
    n = math.sqrt(a[0] * a[0] + a[1] * a[1] + a[2] * a[2])
    if n == 0.0:
        return (0.0, 0.0, 0.0), 0.0
    return (a[0] / n, a[1] / n, a[2] / n), n


def sub(a, b) -> tuple:
    return (a[0] - b[0], a[1] - b[1], a[2] - b[2])


def axpy(s: float, x, y) -> tuple:
    """``y + s x``."""
    return (y[0] + s * x[0], y[1] + s * x[1], y[2] + s * x[2])


def matvec(m, v) -> tuple:
    (a, b, c), (d, e, f), (g, h, i) = m
    x, y, z = v
    return (a * x + b * y + c * z, d * x + e * y + f * z, g * x + h * y + i * z)


def tmatvec(m, v) -> tuple:
    """``mᵀ v``."""
    return (m[0][0] * v[0] + m[1][0] * v[1] + m[2][0] * v[2],
            m[0][1] * v[0] + m[1][1] * v[1] + m[2][1] * v[2],
            m[0][2] * v[0] + m[1][2] * v[1] + m[2][2] * v[2])


def matmul(a, b) -> tuple:
    # unrolled: this is the inner loop of the constrained passes
    (b00, b01, b02), (b10, b11, b12), (b20, b21, b22) = b
    return tuple((r0 * b00 + r1 * b10 + r2 * b20, r0 * b01 + r1 * b11 + r2 * b21, r0 * b02 + r1 * b12 + r2 * b22)
                 for r0, r1, r2 in a)


def minimal_rotation(a, b, fallback) -> tuple:
    """:func:`ik.frames.minimal_rotation` for one pair: ``I + [v]x + [v]x²/(1+c)``, exactly
    the identity when ``a == b``; the half-turn about ``fallback`` when ``b ≈ -a``."""
    c = dot(a, b)
    if 1.0 + c < 1e-9:
        f = fallback
        return tuple(tuple(2.0 * f[i] * f[j] - (1.0 if i == j else 0.0) for j in range(3)) for i in range(3))
    v = cross(a, b)
    k = 1.0 / (1.0 + c)
    vv = dot(v, v)
    x, y, z = v
    return ((1.0 + k * (x * x - vv), -z + k * x * y, y + k * x * z),
            (z + k * y * x, 1.0 + k * (y * y - vv), -x + k * y * z),
            (-y + k * z * x, x + k * z * y, 1.0 + k * (z * z - vv)))


def axis_angle(axis, angle: float) -> tuple:
    """Right-handed rotation by ``angle`` about the unit ``axis`` (Rodrigues)."""
    if angle == 0.0:
        return I3
    s, c1 = math.sin(angle), 1.0 - math.cos(angle)
    x, y, z = axis
    return ((1.0 - c1 * (y * y + z * z), -s * z + c1 * x * y, s * y + c1 * x * z),
            (s * z + c1 * y * x, 1.0 - c1 * (x * x + z * z), -s * x + c1 * y * z),
            (-s * y + c1 * z * x, s * x + c1 * z * y, 1.0 - c1 * (x * x + y * y)))


def wrap(angle: float) -> float:
    """Angle wrapped to [-π, π)."""
    return (angle + math.pi) % (2.0 * math.pi) - math.pi


def clamp_angle(angle: float, limits) -> float:
    """:func:`ik.constraints.clamp_angle` for one angle."""
    angle = wrap(angle)
    if limits is None:
        return angle
    lo, hi = limits
    if lo <= angle <= hi:
        return angle
    return lo if abs(wrap(lo - angle)) <= abs(wrap(angle - hi)) else hi
