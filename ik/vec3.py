"""3-vectors and 3×3 rotations as plain float tuples, for the per-joint work of one chain.

FABRIK's passes are sequential along the chain; on one chain each step touches a few
3-vectors, where a numpy call costs more than the arithmetic. These helpers mirror the
batched numpy functions of :mod:`ik.frames` (same formulas) for that scalar path.
Matrices are row-major tuples of three row tuples.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

#: a 3-vector: any sequence of three floats (the functions return tuples)
Vec = Sequence[float]
#: a 3×3 matrix as three rows
Mat = Sequence[Sequence[float]]

I3 = ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0))


def dot(a: Vec, b: Vec) -> float:
    """Dot product of two 3-vectors.

    Parameters
    ----------
    a, b : sequence of 3 floats
        Vectors.

    Returns
    -------
    float
        ``a·b``.

    Examples
    --------
    >>> dot((1.0, 2.0, 3.0), (4.0, 5.0, 6.0))
    32.0
    """
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def cross(a: Vec, b: Vec) -> tuple:
    """Cross product of two 3-vectors.

    Parameters
    ----------
    a, b : sequence of 3 floats
        Vectors.

    Returns
    -------
    tuple of 3 floats
        ``a × b``.

    Examples
    --------
    >>> cross((1.0, 0.0, 0.0), (0.0, 1.0, 0.0))
    (0.0, 0.0, 1.0)
    """
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


def unit(a: Vec) -> tuple[tuple, float]:
    """Unit vector and norm of a 3-vector; the zero vector stays zero.

    Parameters
    ----------
    a : sequence of 3 floats
        Vector.

    Returns
    -------
    u : tuple of 3 floats
        ``a / |a|`` (zero for the zero vector).
    norm : float
        ``|a|``.

    Examples
    --------
    >>> unit((3.0, 0.0, 4.0))
    ((0.6, 0.0, 0.8), 5.0)
    """
    n = math.sqrt(a[0] * a[0] + a[1] * a[1] + a[2] * a[2])
    if n == 0.0:
        return (0.0, 0.0, 0.0), 0.0
    return (a[0] / n, a[1] / n, a[2] / n), n


def sub(a: Vec, b: Vec) -> tuple:
    """Difference of two 3-vectors.

    Parameters
    ----------
    a, b : sequence of 3 floats
        Vectors.

    Returns
    -------
    tuple of 3 floats
        ``a − b``.

    Examples
    --------
    >>> sub((3.0, 2.0, 1.0), (1.0, 1.0, 1.0))
    (2.0, 1.0, 0.0)
    """
    return (a[0] - b[0], a[1] - b[1], a[2] - b[2])


def axpy(s: float, x: Vec, y: Vec) -> tuple:
    """``y + s x`` for a scalar ``s`` and 3-vectors ``x``, ``y``.

    Parameters
    ----------
    s : float
        Scale.
    x, y : sequence of 3 floats
        Vectors.

    Returns
    -------
    tuple of 3 floats
        ``y + s x``.

    Examples
    --------
    >>> axpy(2.0, (1.0, 0.0, 0.0), (0.0, 1.0, 0.0))
    (2.0, 1.0, 0.0)
    """
    return (y[0] + s * x[0], y[1] + s * x[1], y[2] + s * x[2])


def matvec(m: Mat, v: Vec) -> tuple:
    """Product of a 3×3 matrix (three row tuples) and a 3-vector.

    Parameters
    ----------
    m : 3 rows of 3 floats
        Row-major matrix.
    v : sequence of 3 floats
        Vector.

    Returns
    -------
    tuple of 3 floats
        ``m v``.

    Examples
    --------
    >>> matvec(((0.0, -1.0, 0.0), (1.0, 0.0, 0.0), (0.0, 0.0, 1.0)), (1.0, 0.0, 0.0))
    (0.0, 1.0, 0.0)
    """
    (a, b, c), (d, e, f), (g, h, i) = m
    x, y, z = v
    return (a * x + b * y + c * z, d * x + e * y + f * z, g * x + h * y + i * z)


def tmatvec(m: Mat, v: Vec) -> tuple:
    """Product of a transposed 3×3 matrix and a 3-vector.

    Parameters
    ----------
    m : 3 rows of 3 floats
        Row-major matrix.
    v : sequence of 3 floats
        Vector.

    Returns
    -------
    tuple of 3 floats
        ``mᵀ v``.

    Examples
    --------
    >>> tmatvec(((0.0, -1.0, 0.0), (1.0, 0.0, 0.0), (0.0, 0.0, 1.0)), (0.0, 1.0, 0.0))
    (1.0, 0.0, 0.0)
    """
    return (
        m[0][0] * v[0] + m[1][0] * v[1] + m[2][0] * v[2],
        m[0][1] * v[0] + m[1][1] * v[1] + m[2][1] * v[2],
        m[0][2] * v[0] + m[1][2] * v[1] + m[2][2] * v[2],
    )


def matmul(a: Mat, b: Mat) -> tuple:
    # unrolled: this is the inner loop of the constrained passes
    """Product of two 3×3 matrices given as row tuples.

    Parameters
    ----------
    a, b : 3 rows of 3 floats
        Row-major matrices.

    Returns
    -------
    tuple of 3 row tuples
        ``a b``.

    Examples
    --------
    >>> r = ((0.0, -1.0, 0.0), (1.0, 0.0, 0.0), (0.0, 0.0, 1.0))
    >>> matmul(r, r)[0]
    (-1.0, 0.0, 0.0)
    """
    (b00, b01, b02), (b10, b11, b12), (b20, b21, b22) = b
    return tuple(
        (r0 * b00 + r1 * b10 + r2 * b20, r0 * b01 + r1 * b11 + r2 * b21, r0 * b02 + r1 * b12 + r2 * b22)
        for r0, r1, r2 in a
    )


def minimal_rotation(a: Vec, b: Vec, fallback: Vec) -> tuple:
    """:func:`ik.frames.minimal_rotation` for one pair of unit vectors.

    ``I + [v]x + [v]x²/(1+c)``, exactly the identity when ``a == b``; the half-turn about
    ``fallback`` when ``b ≈ −a``.

    Parameters
    ----------
    a, b : sequence of 3 floats
        Unit vectors.
    fallback : sequence of 3 floats
        Unit axis perpendicular to ``a``, for a reversal.

    Returns
    -------
    tuple of 3 row tuples
        Rotation matrix taking ``a`` onto ``b``.

    Examples
    --------
    >>> matvec(minimal_rotation((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0)), (1.0, 0.0, 0.0))
    (0.0, 1.0, 0.0)
    """
    c = dot(a, b)
    if 1.0 + c < 1e-9:
        f = fallback
        return tuple(tuple(2.0 * f[i] * f[j] - (1.0 if i == j else 0.0) for j in range(3)) for i in range(3))
    v = cross(a, b)
    k = 1.0 / (1.0 + c)
    vv = dot(v, v)
    x, y, z = v
    return (
        (1.0 + k * (x * x - vv), -z + k * x * y, y + k * x * z),
        (z + k * y * x, 1.0 + k * (y * y - vv), -x + k * y * z),
        (-y + k * z * x, x + k * z * y, 1.0 + k * (z * z - vv)),
    )


def axis_angle(axis: Vec, angle: float) -> tuple:
    """Right-handed rotation by ``angle`` about the unit ``axis`` (Rodrigues).

    Parameters
    ----------
    axis : sequence of 3 floats
        Unit axis.
    angle : float
        Radians.

    Returns
    -------
    tuple of 3 row tuples
        Rotation matrix (exactly the identity at angle 0).

    Examples
    --------
    >>> [round(c, 12) + 0.0 for c in matvec(axis_angle((0.0, 0.0, 1.0), math.pi / 2), (1.0, 0.0, 0.0))]
    [0.0, 1.0, 0.0]
    """
    if angle == 0.0:
        return I3
    s, c1 = math.sin(angle), 1.0 - math.cos(angle)
    x, y, z = axis
    return (
        (1.0 - c1 * (y * y + z * z), -s * z + c1 * x * y, s * y + c1 * x * z),
        (s * z + c1 * y * x, 1.0 - c1 * (x * x + z * z), -s * x + c1 * y * z),
        (-s * y + c1 * z * x, s * x + c1 * z * y, 1.0 - c1 * (x * x + y * y)),
    )


def wrap(angle: float) -> float:
    """An angle wrapped to [−π, π).

    Parameters
    ----------
    angle : float
        Radians.

    Returns
    -------
    float
        The equivalent angle in [−π, π).

    Examples
    --------
    >>> round(wrap(3 * math.pi / 2), 12)
    -1.570796326795
    """
    return (angle + math.pi) % (2.0 * math.pi) - math.pi


def clamp_angle(angle: float, limits: tuple[float, float] | None) -> float:
    """:func:`wrap` an angle, then clamp it to the nearer end of ``limits`` (on the circle).

    Parameters
    ----------
    angle : float
        Radians.
    limits : (float, float) or None
        Allowed range within [−π, π]; None leaves the angle free.

    Returns
    -------
    float
        The clamped angle.

    Examples
    --------
    >>> clamp_angle(2.0, (-1.0, 1.0)), clamp_angle(0.5, None)
    (1.0, 0.5)
    """
    angle = wrap(angle)
    if limits is None:
        return angle
    lo, hi = limits
    if lo <= angle <= hi:
        return angle
    return lo if abs(wrap(lo - angle)) <= abs(wrap(angle - hi)) else hi
