"""The deformers' inner loop: blend per-vertex bivectors and apply their exponentials.

This is rigkit's one implementation of exp(B)·p (`rigkit.algebra.motor.exp_apply` calls it).
Building each motor's eight components (`Motor.exp`) and then applying the sandwich
(`Motor.apply`) gives the same points; a deformer only needs the moved point, and the
composition collapses. With a = (b23, b31, b12) (minus half the rotation vector),
v = (b1∞, b2∞, b3∞), θ = |a|:

    p' = p − c_s U + g (a × U) − F (a·U) a,      U = 2v + a × 2p,
    c_s = cos θ sinc θ,  g = sinc² θ,  F = (1 − c_s) / θ².

This is Rodrigues' formula for the rotation by 2θ plus the screw's translation t = −2 c_s v
+ 2g (a × v) − 2F (a·v) a (from the dual-quaternion exponential of
`rigkit.algebra.kernels.exp`), regrouped so that one cross product with the rest point
carries both (a·U = a·2v). A pure translation (a = 0) gives p' = p − 2v exactly. The
quotient F cancels for small θ, but its absolute error (~eps/θ²) is multiplied by (a·U) a =
O(θ²|U|): the result keeps an error of order eps·|U| for every θ, so no series branch is
needed.

The trigonometric part is computed two ways, whichever is faster for the dtype (both are
tested): float32 calls `np.sin` and `np.cos` (SIMD); float64 calls `np.tan` once on θ/2
(several times faster than sin and cos in float64) and uses the half-angle identities
cos θ = (1 − t²)/(1 + t²), sinc θ = (t/(θ/2))/(1 + t²), t = tan(θ/2).

Layout: arrays are component-major and processed in slabs that stay in cache, with
preallocated scratch and every operation over whole (3, n) blocks: 27 numpy calls per slab
(the blend product included), writing about 54 values per vertex. A slab's bivectors are
held as the eight rows ``(a_x, a_y, a_z, a_x, a_y, 2v_x, 2v_y, 2v_z)`` (`SLAB_ROWS`): the
periodic rows make a's cyclic shifts plain views (rows 1:4 are (a_y, a_z, a_x), rows 2:5
(a_z, a_x, a_y)), so a cross product is two multiplications and a subtraction. A deformer
that blends by a matrix product writes this layout directly (`slab_logs` folds it into the
motors' logs); `screw_apply` converts arbitrary bivectors. The working precision is the
dtype of the points (float64, or float32 for display-rate skinning).
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
from numpy.typing import ArrayLike, DTypeLike

from rigkit.algebra import kernels as K
from rigkit.jit import kernel

# Slab length, measured: 8192 beat 4096, 6144 and 16384 in both dtypes (the working set,
# about 25 rows of CHUNK values, stays in L2; at 16384 the float64 blend product slowed 10×).
CHUNK = 8192

SLAB_ROWS = 8
"""Rows of a slab of bivectors in the kernel's layout (see the module docstring)."""

# bivector components (e12, e31, e23, e1∞, e2∞, e3∞) → the slab rows
_ROW_OF = np.array([2, 1, 0, 2, 1, 3, 4, 5])
_ROW_SCALE = np.array([1.0, 1.0, 1.0, 1.0, 1.0, 2.0, 2.0, 2.0])

_TINY2 = 1e-36  # added to θ²: θ ≥ 1e-18 > 0, so sinc θ = 1 exactly at θ = 0, without a mask


def slab_logs(logs: ArrayLike, dtype: DTypeLike = np.float64) -> np.ndarray:
    """The matrix that maps per-motor blend weights to the kernel's slab rows.

    ``slab_logs(L) @ W_slab`` (``W_slab`` (K, n)) equals the blended bivectors of the slab
    in the layout of the module docstring.

    Parameters
    ----------
    logs : (K, 6) array_like
        Bivectors (e12, e31, e23, e1∞, e2∞, e3∞) of the K motors.
    dtype : numpy dtype, optional
        Working precision (float64 or float32).

    Returns
    -------
    (8, K) ndarray
        Contiguous, of ``dtype``.

    Examples
    --------
    >>> slab_logs(np.array([[1.0, 2, 3, 4, 5, 6]]))[:, 0].tolist()
    [3.0, 2.0, 1.0, 3.0, 2.0, 8.0, 10.0, 12.0]
    """
    L = np.asarray(logs, dtype=np.float64)
    return np.ascontiguousarray(L[:, _ROW_OF].T * _ROW_SCALE[:, None], dtype=dtype)


def slab_points(points_t: np.ndarray) -> np.ndarray:
    """The rest points as the kernel's cross products read them: 2·(x, y, z, x, y).

    Computed once per mesh (a deformer keeps it with its rest points).

    Parameters
    ----------
    points_t : (3, V) ndarray
        Component-major points.

    Returns
    -------
    (5, V) ndarray
        Of the points' dtype.

    Examples
    --------
    >>> slab_points(np.array([[1.0], [2.0], [3.0]]))[:, 0].tolist()
    [2.0, 4.0, 6.0, 2.0, 4.0]
    """
    p = np.asarray(points_t)
    out = np.empty((5, p.shape[1]), dtype=p.dtype)
    np.multiply(p, 2, out=out[:3])
    out[3:] = out[:2]
    return out


def screw_apply(
    blend: Callable[[slice], np.ndarray],
    points_t: np.ndarray,
    out: np.ndarray | None = None,
    *,
    rotate_only: bool = False,
) -> np.ndarray:
    """exp(B_i) applied to point i for all i: the fused kernel on arbitrary bivectors.

    Parameters
    ----------
    blend : callable
        ``blend(sl)`` returns the bivectors of the vertices in slice ``sl`` as a (6, n) array
        in the points' dtype (computed per slab, so the blend stays in cache too).
    points_t : (3, V) ndarray
        Component-major points; their dtype is the working precision.
    out : (V, 3) ndarray, optional
        Where to write the result.
    rotate_only : bool, optional
        Ignore the translational components (for normals).

    Returns
    -------
    (V, 3) ndarray
        The moved points.

    Examples
    --------
    >>> from rigkit.algebra import Motor
    >>> b = np.random.default_rng(0).normal(size=(6, 4))
    >>> p = np.ones((3, 4))
    >>> np.allclose(screw_apply(lambda sl: b[:, sl], p), Motor.exp(b.T).apply(p.T))
    True
    """

    def fill(sl: slice, dst: np.ndarray) -> np.ndarray:
        b = blend(sl)
        dst[:3] = b[2::-1]  # (b23, b31, b12)
        dst[3:5] = dst[:2]
        np.multiply(b[3:], 2, out=dst[5:])
        return dst

    return screw_apply_slabs(fill, points_t, None, out, rotate_only=rotate_only)


def screw_apply_slabs(
    fill: Callable[[slice, np.ndarray], np.ndarray],
    points_t: np.ndarray,
    points2: np.ndarray | None,
    out: np.ndarray | None = None,
    *,
    rotate_only: bool = False,
) -> np.ndarray:
    """The fused kernel on bivectors already in the slab layout (see the module docstring).

    Parameters
    ----------
    fill : callable
        ``fill(sl, dst)`` returns the slab rows (`SLAB_ROWS`, n) of the vertices in ``sl``,
        written into the scratch ``dst`` (e.g. ``np.matmul(slab_logs(L), W[:, sl], out=dst)``)
        or any array of that shape (a view of precomputed rows); the kernel does not write to it.
    points_t : (3, V) ndarray
        Component-major points in the working dtype.
    points2 : (5, V) ndarray or None
        ``slab_points(points_t)``, or None to compute it per slab (points used once).
    out : (V, 3) ndarray, optional
        Where to write the result.
    rotate_only : bool, optional
        Rows 5:8 (the translation) are not read.

    Returns
    -------
    (V, 3) ndarray
        The moved points.

    Examples
    --------
    >>> from rigkit.algebra import Motor
    >>> logs = np.random.default_rng(1).normal(size=(2, 6))
    >>> w = np.array([[1.0, 0.5], [0.0, 0.5]])  # (K, V) blend weights
    >>> L8 = slab_logs(logs)
    >>> p = np.zeros((3, 2))
    >>> got = screw_apply_slabs(lambda sl, dst: np.matmul(L8, w[:, sl], out=dst), p, slab_points(p))
    >>> np.allclose(got, Motor.exp(w.T @ logs).apply(p.T))
    True
    """
    dt = points_t.dtype
    n_all = points_t.shape[1]
    if out is None:
        out = np.empty((n_all, 3), dtype=dt)
    coefficients = _COEFFICIENTS.get(np.dtype(dt), _coefficients_sincos)
    scratch = None
    p2_buf = None if points2 is not None else np.empty((5, min(CHUNK, n_all)), dt)
    # Rows of huge rotation bivectors overflow: the products a × (a × p) reach θ²|p| (θ² itself
    # overflows at |a| ≈ 1e154 in float64). Their angle is meaningless, but their result must be a
    # rigid motion: they are recomputed at the end of their slab by the motor kernels.
    huge2 = float(np.finfo(dt).max) ** 0.75  # θ² above which they are (|a| ≳ 1e115 in float64)
    with np.errstate(over="ignore", invalid="ignore"):
        for start in range(0, n_all, CHUNK):
            n = min(CHUNK, n_all - start)
            if scratch is None or scratch[0].shape[1] != n:
                scratch = _scratch(n, dt)
            buf, u5, t3, t2, x2, s, c, w, d = scratch
            sl = slice(start, start + n)
            rows = fill(sl, buf)
            a5 = rows[:5]
            a, a_yzx, a_zxy = a5[:3], a5[1:4], a5[2:5]
            u, u_yzx, u_zxy = u5[:3], u5[1:4], u5[2:5]
            if points2 is None:
                assert p2_buf is not None
                p2 = p2_buf[:, :n]
                np.multiply(points_t[:, sl], 2, out=p2[:3])
                p2[3:] = p2[:2]
            else:
                p2 = points2[:, sl]
            np.einsum("ij,ij->j", a, a, out=x2)
            x2 += dt.type(_TINY2)
            g, cs, f = coefficients(x2, s, c, w)
            # U = 2v + a × 2p
            np.multiply(a_yzx, p2[2:5], out=u)
            np.multiply(a_zxy, p2[1:4], out=t2)
            u -= t2
            if not rotate_only:
                u += rows[5:8]
            u5[3:] = u5[:2]
            # g (a × U) − c_s U − F (a·U) a
            np.multiply(a_yzx, u_zxy, out=t3)
            np.multiply(a_zxy, u_yzx, out=t2)
            t3 -= t2
            t3 *= g
            np.multiply(u, cs, out=t2)
            t3 -= t2
            if not rotate_only:
                np.einsum("ij,ij->j", a, rows[5:8], out=d)
                d *= f
                np.multiply(a, d, out=t2)
                t3 -= t2
            np.add(t3, points_t[:, sl], out=out[sl].T)
            if x2.max() > huge2:
                _unfused_rows(rows, points_t[:, sl], x2 > huge2, out[sl], rotate_only)
    return out


def _unfused_rows(
    rows: np.ndarray, points_t: np.ndarray, which: np.ndarray, out: np.ndarray, rotate_only: bool
) -> None:
    """Overwrite ``out[which]`` with exp(B)·p computed in float64 by the motor kernels.

    The fallback for rows of huge rotation bivectors (the motor kernels never form θ²).
    """
    b = np.zeros((int(which.sum()), 6))
    b[:, :3] = rows[2::-1, which].T  # (e12, e31, e23) = (a_z, a_y, a_x)
    if not rotate_only:
        b[:, 3:] = 0.5 * rows[5:8, which].T
    out[which] = K.apply(
        K.exp(b), np.ascontiguousarray(points_t[:, which].T, dtype=np.float64), rotate_only=rotate_only
    )


def _scratch(n: int, dt: np.dtype) -> tuple[np.ndarray, ...]:
    """Per-slab buffers: slab rows, periodic U, two (3, n) temporaries, five (n,) ones."""
    return (
        np.empty((SLAB_ROWS, n), dt),
        np.empty((5, n), dt),
        np.empty((3, n), dt),
        np.empty((3, n), dt),
        *np.empty((5, n), dt),
    )


def _coefficients_sincos(
    x2: np.ndarray, s: np.ndarray, c: np.ndarray, w: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(g, c_s, F) from θ² (> 0) via sin and cos of θ; ``x2`` is kept, the rest is scratch.

    Returns views into ``s``, ``c``, ``w``: g = sinc²θ, c_s = cos θ sinc θ, F = (1 − c_s)/θ².
    """
    np.sqrt(x2, out=w)
    np.sin(w, out=s)
    np.cos(w, out=c)
    s /= w  # sinc θ
    c *= s  # c_s
    np.subtract(1, c, out=w)
    w /= x2  # F
    s *= s  # g
    return s, c, w


def _coefficients_tan(
    x2: np.ndarray, s: np.ndarray, c: np.ndarray, w: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(g, c_s, F) as `_coefficients_sincos`, from t = tan(θ/2) (one transcendental call)."""
    np.sqrt(x2, out=w)
    w *= 0.5  # h = θ/2
    np.tan(w, out=s)  # t
    np.divide(s, w, out=c)  # t/h
    s *= s  # t²
    np.subtract(1, s, out=w)  # 1 − t²
    s += 1  # 1 + t²
    w /= s  # cos θ
    np.divide(c, s, out=s)  # sinc θ = (t/h)/(1 + t²)
    np.multiply(w, s, out=c)  # c_s
    np.subtract(1, c, out=w)
    w /= x2  # F
    s *= s  # g
    return s, c, w


# measured: np.tan is ~4× faster than np.sin + np.cos in float64; in float32 (SIMD sin/cos)
# the half-angle route's extra passes cost more than it saves
_COEFFICIENTS = {np.dtype(np.float64): _coefficients_tan, np.dtype(np.float32): _coefficients_sincos}


# ---------------------------------------------------------------------------------------------
# Compiled form (rigkit.jit): the per-vertex rigid motion exp(B) as a 3×4 matrix, and the
# deformers' blend-exp-apply loop over it. Serial and without BLAS, so a frame's time does not
# depend on what the other cores run.

# θ² from which rows go through the unit axis: θ ≥ 1e150, where rigkit.algebra.kernels.exp
# switches too (below it no product of the closed form leaves the float64 range)
_HUGE2 = 1e300
# θ² up to which the polynomials hold: θ = π/2, a half turn, the principal branch's largest
_POLY_X2 = (np.pi / 2) ** 2
# Taylor coefficients, highest first: sin h / h = Σ (−1)ⁿ u^n/(2n+1)!, cos h = Σ (−1)ⁿ u^n/(2n)!
_S0, _S1, _S2, _S3, _S4, _S5, _S6, _S7, _S8 = ((-1) ** n / math.factorial(2 * n + 1) for n in range(8, -1, -1))
_C0, _C1, _C2, _C3, _C4, _C5, _C6, _C7, _C8 = ((-1) ** n / math.factorial(2 * n) for n in range(8, -1, -1))
# (1 − sinc θ)/θ² = Σ_{n≥1} (−1)^(n+1) θ^(2n−2)/(2n+1)!, lowest first (remainder < 1e-18 at θ = π/2)
_P1, _P2, _P3, _P4, _P5, _P6, _P7, _P8, _P9, _P10 = ((-1) ** (n + 1) / math.factorial(2 * n + 1) for n in range(1, 11))


@kernel
def exp_rigid(b0: float, b1: float, b2: float, b3: float, b4: float, b5: float) -> tuple[float, ...]:
    """exp(B) for B = (e12, e31, e23, e1∞, e2∞, e3∞) as the rigid motion (R row-major, t): 12 floats.

    With a = (b23, b31, b12), v = (b1∞, b2∞, b3∞), θ = |a| (module docstring):
    R = (1 − 2gθ²) I − 2c_s [a]× + 2g a aᵀ, t = −2c_s v + 2g a × v − 2F (a·v) a, the
    coefficients from t = tan(θ/2) as in the numpy form. At B = 0 this is exactly (I, 0).
    Computed in float64 whatever the caller's dtype.

    Examples
    --------
    >>> from rigkit.algebra import Motor
    >>> b = np.array([0.3, -0.2, 0.5, 1.0, 2.0, -1.0])
    >>> m = np.array(exp_rigid(*b)).reshape(4, 3)
    >>> bool(np.allclose(np.c_[m[:3], m[3]], Motor.exp(b).as_matrix()[:3]))
    True
    """
    ax, ay, az = np.float64(b2), np.float64(b1), np.float64(b0)
    vx, vy, vz = np.float64(b3), np.float64(b4), np.float64(b5)
    xx, yy, zz = ax * ax, ay * ay, az * az
    x2 = xx + yy + zz
    if x2 <= _POLY_X2:
        # θ ≤ π/2 (every principal log, and any convex blend of them): Taylor polynomials of
        # sin h / h and cos h in h² = θ²/4 ≤ 0.62, truncated below 1e-18, then the double
        # angle. No transcendental call (libm's tan costs 20 ns, the whole blend of 8 less) and
        # no division.
        u = 0.25 * x2
        sh = _S8 + u * (_S7 + u * (_S6 + u * (_S5 + u * (_S4 + u * (_S3 + u * (_S2 + u * (_S1 + u * _S0)))))))
        ch = _C8 + u * (_C7 + u * (_C6 + u * (_C5 + u * (_C4 + u * (_C3 + u * (_C2 + u * (_C1 + u * _C0)))))))
        sinc = sh * ch
        cs = (1.0 - 2.0 * (sh * sh) * u) * sinc
        g = sinc * sinc
        # F = (1 − c_s)/θ² = (1 − sinc θ)/θ² + sinc θ (1 − cos θ)/θ², the first a series in
        # θ², the second sinc θ (sin h / h)² / 2: no division, and no eps/θ² error at small θ
        p = _P10
        p = _P9 + x2 * p
        p = _P8 + x2 * p
        p = _P7 + x2 * p
        p = _P6 + x2 * p
        p = _P5 + x2 * p
        p = _P4 + x2 * p
        p = _P3 + x2 * p
        p = _P2 + x2 * p
        p = _P1 + x2 * p
        f = p + 0.5 * sinc * (sh * sh)
    elif x2 <= _HUGE2:
        # tan of the half angle: one transcendental call for cos θ and sinc θ
        q = x2 + _TINY2
        h = 0.5 * np.sqrt(q)
        t = np.tan(h)
        tt = t * t
        d = 1.0 + tt
        sinc = (t / h) / d
        cs = (1.0 - tt) / d * sinc
        g = sinc * sinc
        f = (1.0 - cs) / q
    else:
        # |a| ≥ 1e150 (or not finite): the angle means nothing (one ulp is many turns), the motion must stay
        # rigid; a = θ n with n the unit axis, as rigkit.algebra.kernels does for huge logs
        peak = max(abs(ax), abs(ay), abs(az))
        ux, uy, uz = ax / peak, ay / peak, az / peak
        size = np.sqrt(ux * ux + uy * uy + uz * uz)
        theta = min(peak * size, 1.7976931348623157e308)
        ax, ay, az = ux / size, uy / size, uz / size  # the unit axis, θ folded into the coefficients
        xx, yy, zz = ax * ax, ay * ay, az * az
        s, c = np.sin(theta), np.cos(theta)
        g = s * s  # sinc²θ · θ²
        cs = c * s  # c_s · θ
        vx, vy, vz = vx / theta, vy / theta, vz / theta
        f = (1.0 - cs / theta) * theta  # F θ², over the θ that v is divided by
    g2, c2 = 2.0 * g, 2.0 * cs
    r00 = 1.0 - g2 * (yy + zz)
    r11 = 1.0 - g2 * (xx + zz)
    r22 = 1.0 - g2 * (xx + yy)
    gxy, gxz, gyz = g2 * ax * ay, g2 * ax * az, g2 * ay * az
    r01, r10 = gxy + c2 * az, gxy - c2 * az
    r02, r20 = gxz - c2 * ay, gxz + c2 * ay
    r12, r21 = gyz + c2 * ax, gyz - c2 * ax
    av = ax * vx + ay * vy + az * vz
    f2 = 2.0 * f * av
    tx = g2 * (ay * vz - az * vy) - c2 * vx - f2 * ax
    ty = g2 * (az * vx - ax * vz) - c2 * vy - f2 * ay
    tz = g2 * (ax * vy - ay * vx) - c2 * vz - f2 * az
    return r00, r01, r02, r10, r11, r12, r20, r21, r22, tx, ty, tz


@kernel
def unit_scale(x: float, y: float, z: float) -> float:
    """The factor that makes (x, y, z) unit: 1 when it is unit to rounding already, 0 for zero.

    Keeping a vector whose squared length is within 1e-15 of one as it is (instead of
    dividing by a length that rounds to 1 ± 1 ulp) keeps exact inputs exact: a rest normal
    moved by an exactly identity motion comes back bit for bit.

    Examples
    --------
    >>> unit_scale(3.0, 0.0, 4.0), unit_scale(0.6, 0.8, 0.0), unit_scale(0.0, 0.0, 0.0)
    (0.2, 1.0, 0.0)
    """
    s2 = x * x + y * y + z * z
    if abs(s2 - 1.0) <= 1e-15:
        return 1.0
    return 1.0 / np.sqrt(s2) if s2 > 0.0 else 0.0


@kernel
def blend_exp_apply(
    joints: np.ndarray,
    weights: np.ndarray,
    logs: np.ndarray,
    points: np.ndarray,
    normals: np.ndarray,
    out_points: np.ndarray,
    out_normals: np.ndarray,
) -> None:
    """Per vertex i: B_i = Σ_c w_ic log_(j_ic), then exp(B_i) applied to its point and normal.

    The deformers' per-frame loop, compiled: ``weights`` (V, k) with ``joints`` (V, k) the
    motor of each slot, or ``joints`` of shape (0, k) for dense weights (slot c is motor c);
    ``logs`` (K, 6) bivectors (e12, e31, e23, e1∞, e2∞, e3∞). ``out_points`` receives exp(B_i)
    ``points[i]``, ``out_normals`` the unit rotated ``normals[i]`` (`unit_scale`); an output of
    shape (0, 3) is skipped. Blend and motion in float64, whatever the arrays' dtype.

    Examples
    --------
    >>> from rigkit.algebra import Motor
    >>> logs = np.random.default_rng(1).normal(size=(2, 6))
    >>> w = np.array([[1.0, 0.0], [0.5, 0.5]])  # (V, K) dense weights
    >>> p, none = np.ones((2, 3)), np.empty((0, 3))
    >>> out = np.empty((2, 3))
    >>> blend_exp_apply(np.empty((0, 2), np.int32), w, logs, p, none, out, none)
    >>> bool(np.allclose(out, Motor.exp(w @ logs).apply(p)))
    True
    """
    dense = joints.shape[0] == 0
    k = weights.shape[1]
    do_p, do_n = out_points.shape[0] > 0, out_normals.shape[0] > 0
    for i in range(weights.shape[0]):
        b0 = b1 = b2 = b3 = b4 = b5 = 0.0
        for c in range(k):
            w = np.float64(weights[i, c])
            j = c if dense else joints[i, c]
            b0 += w * logs[j, 0]
            b1 += w * logs[j, 1]
            b2 += w * logs[j, 2]
            b3 += w * logs[j, 3]
            b4 += w * logs[j, 4]
            b5 += w * logs[j, 5]
        r00, r01, r02, r10, r11, r12, r20, r21, r22, tx, ty, tz = exp_rigid(b0, b1, b2, b3, b4, b5)
        if do_p:
            x, y, z = np.float64(points[i, 0]), np.float64(points[i, 1]), np.float64(points[i, 2])
            out_points[i, 0] = r00 * x + r01 * y + r02 * z + tx
            out_points[i, 1] = r10 * x + r11 * y + r12 * z + ty
            out_points[i, 2] = r20 * x + r21 * y + r22 * z + tz
        if do_n:
            x, y, z = np.float64(normals[i, 0]), np.float64(normals[i, 1]), np.float64(normals[i, 2])
            nx = r00 * x + r01 * y + r02 * z
            ny = r10 * x + r11 * y + r12 * z
            nz = r20 * x + r21 * y + r22 * z
            s = unit_scale(nx, ny, nz)
            out_normals[i, 0] = nx * s
            out_normals[i, 1] = ny * s
            out_normals[i, 2] = nz * s
