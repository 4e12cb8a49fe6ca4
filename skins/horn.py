"""Optimal rotors of many covariance matrices at once: Horn's quaternion method, batched.

Given a weighted covariance S = Σ_j w_j a_j b_jᵀ (rest vectors a_j, deformed vectors b_j),
the rotation R maximizing Σ_j w_j (R a_j)·b_j = tr(R S) is the unit quaternion q maximizing
qᵀ P q, with Horn's traceless symmetric 4×4 matrix (Horn 1987, "Closed-form solution of
absolute orientation using unit quaternions"; the paper's §VII, eq. for P)::

    P = [[Sa,        S12 − S21, S20 − S02, S01 − S10],
         [S12 − S21, Sb,        S01 + S10, S20 + S02],
         [S20 − S02, S01 + S10, Sc,        S12 + S21],
         [S01 − S10, S20 + S02, S12 + S21, Sd       ]],
    Sa = S00 + S11 + S22, Sb = S00 − S11 − S22, Sc = −S00 + S11 − S22, Sd = −S00 − S11 + S22,

so q is the eigenvector of P's largest eigenvalue λ = tr(R S). As a rotor
(docs/architecture.md, Motors), q = (q0, qx, qy, qz) is R = q0 − qx e23 − qy e31 − qz e12.

The weights may have any sign (cotangent weights do): P is symmetric for every S.

Batched closed form, no loop over matrices (Theobald 2005, "Rapid calculation of RMSDs
using a quaternion-based characteristic polynomial", uses the same two steps):

1. λ is the largest root of P's characteristic polynomial λ⁴ + c2 λ² + c1 λ + c0
   (c2 = −2‖S‖², c1 = −8 det S, c0 = det P). All roots are real and λ ≤ σ1 + σ2 + σ3,
   the nuclear norm, which is at most the sum of S's column norms (and of its row norms),
   so Newton's method started there decreases monotonically to λ — in a few steps for
   the nearly rigid one-rings of ARAP, whose covariances are close to rotated diagonals.
2. q spans the null space of P − λI: any column of its adjugate, taken as the one with
   the largest diagonal entry.

Where the eigenvalue is (nearly) double — S of rank ≤ 1, e.g. a one-ring collapsed onto a
line — the rotation is not unique and the adjugate vanishes; those few matrices fall back to
:func:`numpy.linalg.eigh`, which returns one of the optimal rotors. S = 0 gives the identity.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike

from rigkit import lazy
from rigkit.errors import InputError

if TYPE_CHECKING:
    from scipy.spatial.transform import Rotation
else:  # imported at first use: a start-up from the cache calls none of it (rigkit.lazy)
    Rotation = lazy.attribute("scipy.spatial.transform", "Rotation")

__all__ = ["horn_matrix", "optimal_quaternions", "optimal_rotations", "quaternions_from_components"]

_NEWTON_MAX = 100
_NEWTON_DENSE = 4
_BLOCK = 16384
# the adjugate's best diagonal entry, relative to ‖S‖³, below which the eigenvalue counts as
# double and the eigenvector is taken from eigh instead
_DEGENERATE = 1e-6


def _as_covariances(S: ArrayLike) -> np.ndarray:
    s = np.asarray(S, dtype=np.float64)
    if s.ndim < 2 or s.shape[-2:] != (3, 3):
        raise InputError(f"covariance matrices must have shape (..., 3, 3), got {s.shape}")
    if not np.isfinite(s).all():
        raise InputError("covariance matrices hold non-finite values")
    return s


def _horn_entries(s: np.ndarray) -> tuple[np.ndarray, ...]:
    """The 10 distinct entries of P from S (N, 3, 3), each (N,)."""
    s00, s01, s02 = s[:, 0, 0], s[:, 0, 1], s[:, 0, 2]
    s10, s11, s12 = s[:, 1, 0], s[:, 1, 1], s[:, 1, 2]
    s20, s21, s22 = s[:, 2, 0], s[:, 2, 1], s[:, 2, 2]
    return (
        s00 + s11 + s22,
        s00 - s11 - s22,
        -s00 + s11 - s22,
        -s00 - s11 + s22,
        s12 - s21,
        s20 - s02,
        s01 - s10,
        s01 + s10,
        s20 + s02,
        s12 + s21,
    )


def horn_matrix(S: ArrayLike) -> np.ndarray:
    """Horn's symmetric 4×4 matrix P of covariances S, for quaternions q = (q0, qx, qy, qz).

    The largest eigenvector of P is the rotation maximizing tr(R S) (Horn 1987).

    Parameters
    ----------
    S : array_like
        (…, 3, 3) covariances.

    Returns
    -------
    numpy.ndarray
        (…, 4, 4), symmetric and traceless.

    Examples
    --------
    >>> horn_matrix(np.eye(3)).tolist()
    [[3.0, 0.0, 0.0, 0.0], [0.0, -1.0, 0.0, 0.0], [0.0, 0.0, -1.0, 0.0], [0.0, 0.0, 0.0, -1.0]]
    """
    s = _as_covariances(S)
    lead = s.shape[:-2]
    p00, p11, p22, p33, p01, p02, p03, p12, p13, p23 = _horn_entries(s.reshape(-1, 3, 3))
    P = np.stack([p00, p01, p02, p03, p01, p11, p12, p13, p02, p12, p22, p23, p03, p13, p23, p33], axis=-1)
    return P.reshape((*lead, 4, 4))


def _newton_step(x: np.ndarray, c2: np.ndarray, c1: np.ndarray, c0: np.ndarray) -> np.ndarray:
    x2 = x * x
    f = (x2 + c2) * x2 + c1 * x + c0
    df = (4.0 * x2 + 2.0 * c2) * x + c1
    # Above the largest root f ≥ 0 and f' > 0. Once either is within its rounding noise the
    # root is reached: near a double root (S of rank ≤ 1) f' vanishes too, and a step of
    # noise / noise would throw λ far below the root.
    noise_f = 64.0 * np.finfo(float).eps * (x2 * x2 + np.abs(c2) * x2 + np.abs(c1 * x) + np.abs(c0))
    noise_df = 64.0 * np.finfo(float).eps * (4.0 * x2 * np.abs(x) + 2.0 * np.abs(c2 * x) + np.abs(c1))
    ok = (f > noise_f) & (df > noise_df)
    return np.where(ok, f / np.where(ok, df, 1.0), 0.0)


def _largest_root(c2: np.ndarray, c1: np.ndarray, c0: np.ndarray, lam: np.ndarray) -> np.ndarray:
    """Newton from above on λ⁴ + c2 λ² + c1 λ + c0 for every entry, in place on ``lam``."""
    tol = 4.0 * np.finfo(float).eps * lam
    # the first steps are taken by nearly every entry: no bookkeeping for them (a converged
    # entry's step is zero, so extra steps are harmless)
    for _ in range(_NEWTON_DENSE):
        lam -= _newton_step(lam, c2, c1, c0)
    active = np.arange(len(lam))
    for _ in range(_NEWTON_MAX):
        step = _newton_step(lam[active], c2[active], c1[active], c0[active])
        lam[active] -= step
        keep = step > tol[active]
        if not keep.any():
            break
        active = active[keep]
    return lam


def _minors(
    a00: np.ndarray,
    a11: np.ndarray,
    a22: np.ndarray,
    a33: np.ndarray,
    a01: np.ndarray,
    a02: np.ndarray,
    a03: np.ndarray,
    a12: np.ndarray,
    a13: np.ndarray,
    a23: np.ndarray,
) -> tuple[tuple[np.ndarray, ...], tuple[np.ndarray, ...]]:
    """The 2×2 minors of rows (0, 1) and of rows (2, 3) of a symmetric 4×4 matrix."""
    upper = (
        a00 * a11 - a01 * a01,
        a00 * a12 - a01 * a02,
        a00 * a13 - a01 * a03,
        a01 * a12 - a11 * a02,
        a01 * a13 - a11 * a03,
        a02 * a13 - a12 * a03,
    )
    lower = (
        a02 * a13 - a03 * a12,
        a02 * a23 - a03 * a22,
        a02 * a33 - a03 * a23,
        a12 * a23 - a13 * a22,
        a12 * a33 - a13 * a23,
        a22 * a33 - a23 * a23,
    )
    return upper, lower


def _adjugate_upper(
    a00: np.ndarray,
    a11: np.ndarray,
    a22: np.ndarray,
    a33: np.ndarray,
    a01: np.ndarray,
    a02: np.ndarray,
    a03: np.ndarray,
    a12: np.ndarray,
    a13: np.ndarray,
    a23: np.ndarray,
) -> dict[tuple[int, int], np.ndarray]:
    """Upper triangle of the adjugate of a symmetric 4×4 matrix, via its 2×2 minors."""
    (s0, s1, s2, s3, s4, s5), (_c0, c1, c2, c3, c4, c5) = _minors(a00, a11, a22, a33, a01, a02, a03, a12, a13, a23)
    return {
        (0, 0): a11 * c5 - a12 * c4 + a13 * c3,
        (0, 1): -a01 * c5 + a02 * c4 - a03 * c3,
        (0, 2): a13 * s5 - a23 * s4 + a33 * s3,
        (0, 3): -a12 * s5 + a22 * s4 - a23 * s3,
        (1, 1): a00 * c5 - a02 * c2 + a03 * c1,
        (1, 2): -a03 * s5 + a23 * s2 - a33 * s1,
        (1, 3): a02 * s5 - a22 * s2 + a23 * s1,
        (2, 2): a03 * s4 - a13 * s2 + a33 * s0,
        (2, 3): -a02 * s4 + a12 * s2 - a23 * s0,
        (3, 3): a02 * s3 - a12 * s1 + a22 * s0,
    }


def _det_sym4(
    a00: np.ndarray,
    a11: np.ndarray,
    a22: np.ndarray,
    a33: np.ndarray,
    a01: np.ndarray,
    a02: np.ndarray,
    a03: np.ndarray,
    a12: np.ndarray,
    a13: np.ndarray,
    a23: np.ndarray,
) -> np.ndarray:
    """Determinant of a symmetric 4×4 matrix (Laplace expansion in 2×2 minors)."""
    (s0, s1, s2, s3, s4, s5), (c0, c1, c2, c3, c4, c5) = _minors(a00, a11, a22, a33, a01, a02, a03, a12, a13, a23)
    return s0 * c5 - s1 * c4 + s2 * c3 + s3 * c2 - s4 * c1 + s5 * c0


def optimal_quaternions(S: ArrayLike) -> np.ndarray:
    """Unit quaternions of the rotations maximizing tr(R S).

    S = Σ w a bᵀ (rest a, deformed b) is the covariance of an ARAP one-ring; the result
    does not depend on the scale of S (scaled exactly, by a power of two).

    Parameters
    ----------
    S : array_like
        (…, 3, 3) finite covariances.

    Returns
    -------
    numpy.ndarray
        (…, 4) scalar-last (x, y, z, w) with w ≥ 0; the identity for S = 0.

    Examples
    --------
    >>> (optimal_quaternions(np.eye(3)) + 0.0).tolist()
    [0.0, 0.0, 0.0, 1.0]
    """
    s = _as_covariances(S)
    lead = s.shape[:-2]
    comps = np.ascontiguousarray(s.reshape(-1, 9).T)
    return quaternions_from_components(*comps).reshape((*lead, 4))


def quaternions_from_components(
    s00: np.ndarray,
    s01: np.ndarray,
    s02: np.ndarray,
    s10: np.ndarray,
    s11: np.ndarray,
    s12: np.ndarray,
    s20: np.ndarray,
    s21: np.ndarray,
    s22: np.ndarray,
) -> np.ndarray:
    """:func:`optimal_quaternions` of covariances given as their nine entries.

    The form the ARAP local step calls: it gets the entries as columns of one sparse product
    and this avoids assembling (N, 3, 3) arrays.

    Parameters
    ----------
    s00, s01, s02, s10, s11, s12, s20, s21, s22 : numpy.ndarray
        (N,) each: entry S_ab of every covariance.

    Returns
    -------
    numpy.ndarray
        (N, 4) scalar-last unit quaternions, w ≥ 0.

    Examples
    --------
    >>> one, zero = np.ones(1), np.zeros(1)
    >>> (quaternions_from_components(one, zero, zero, zero, one, zero, zero, zero, one) + 0.0).tolist()
    [[0.0, 0.0, 0.0, 1.0]]
    """
    out = np.empty((len(s00), 4))
    # blocks small enough that every temporary stays in cache (one Python step per block)
    for lo in range(0, len(s00), _BLOCK):
        sl = slice(lo, lo + _BLOCK)
        out[sl] = _quaternions_block(s00[sl], s01[sl], s02[sl], s10[sl], s11[sl], s12[sl], s20[sl], s21[sl], s22[sl])
    return out


def _quaternions_block(
    s00: np.ndarray,
    s01: np.ndarray,
    s02: np.ndarray,
    s10: np.ndarray,
    s11: np.ndarray,
    s12: np.ndarray,
    s20: np.ndarray,
    s21: np.ndarray,
    s22: np.ndarray,
) -> np.ndarray:
    n = len(s00)
    # the rotor does not depend on the scale of S; bring every S to max |S_ab| in [1/2, 1) so
    # that the quartic's terms neither underflow nor overflow. The scale is a power of two,
    # so the scaling is exact (also from the subnormal range, where entries like 5e-324 carry
    # a single bit): S and 2^k S get bit-identical rotors.
    big = np.max(np.abs([s00, s01, s02, s10, s11, s12, s20, s21, s22]), axis=0)
    shift = -np.frexp(big)[1]  # frexp(0) gives exponent 0: a zero S stays zero
    s00, s01, s02, s10, s11, s12, s20, s21, s22 = (
        np.ldexp(x, shift) for x in (s00, s01, s02, s10, s11, s12, s20, s21, s22)
    )
    p00, p11, p22, p33 = s00 + s11 + s22, s00 - s11 - s22, s11 - s00 - s22, s22 - s00 - s11
    p01, p02, p03 = s12 - s21, s20 - s02, s01 - s10
    p12, p13, p23 = s01 + s10, s20 + s02, s12 + s21
    col = (
        np.sqrt(s00 * s00 + s10 * s10 + s20 * s20)
        + np.sqrt(s01 * s01 + s11 * s11 + s21 * s21)
        + np.sqrt(s02 * s02 + s12 * s12 + s22 * s22)
    )
    row = (
        np.sqrt(s00 * s00 + s01 * s01 + s02 * s02)
        + np.sqrt(s10 * s10 + s11 * s11 + s12 * s12)
        + np.sqrt(s20 * s20 + s21 * s21 + s22 * s22)
    )
    norm2 = s00 * s00 + s01 * s01 + s02 * s02 + s10 * s10 + s11 * s11 + s12 * s12 + s20 * s20 + s21 * s21 + s22 * s22
    det_s = s00 * (s11 * s22 - s12 * s21) - s01 * (s10 * s22 - s12 * s20) + s02 * (s10 * s21 - s11 * s20)
    # λ ≤ ‖S‖_* (nuclear norm) ≤ Σ column (or row) norms: tr √(SᵀS) ≤ Σ_i √((SᵀS)_ii)
    lam = _largest_root(
        -2.0 * norm2, -8.0 * det_s, _det_sym4(p00, p11, p22, p33, p01, p02, p03, p12, p13, p23), np.minimum(col, row)
    )
    adj = _adjugate_upper(p00 - lam, p11 - lam, p22 - lam, p33 - lam, p01, p02, p03, p12, p13, p23)
    diag = np.stack([adj[0, 0], adj[1, 1], adj[2, 2], adj[3, 3]])  # ∝ q_k², all of one sign
    best = np.argmax(np.abs(diag), axis=0)
    q = np.empty((n, 4))
    for i in range(4):  # column `best` of the adjugate
        q[:, i] = np.choose(best, [adj[min(i, k), max(i, k)] for k in range(4)])
    scale = np.sqrt(norm2)
    good = np.abs(np.take_along_axis(diag, best[None], axis=0)[0]) > _DEGENERATE * scale**3
    q /= np.where(good, np.sqrt(np.einsum("ni,ni->n", q, q)), 1.0)[:, None]
    bad = np.flatnonzero(~good)
    if len(bad):
        q[bad] = (1.0, 0.0, 0.0, 0.0)
        nonzero = bad[scale[bad] > 0]
        if len(nonzero):
            s = np.stack([s00, s01, s02, s10, s11, s12, s20, s21, s22], axis=1)[nonzero]
            _, vec = np.linalg.eigh(horn_matrix(s.reshape(-1, 3, 3)))
            q[nonzero] = vec[:, :, -1]
    q *= np.where(q[:, :1] < 0, -1.0, 1.0)
    return q[:, [1, 2, 3, 0]]


def optimal_rotations(S: ArrayLike) -> np.ndarray:
    """Rotation matrices maximizing tr(R S), from :func:`optimal_quaternions`.

    Parameters
    ----------
    S : array_like
        (…, 3, 3) finite covariances.

    Returns
    -------
    numpy.ndarray
        (…, 3, 3) rotation matrices.

    Examples
    --------
    >>> R = np.array([[0.0, -1, 0], [1, 0, 0], [0, 0, 1]])  # a quarter turn about z
    >>> np.allclose(optimal_rotations(R.T), R)
    True
    """
    s = _as_covariances(S)
    q = optimal_quaternions(s).reshape(-1, 4)
    return Rotation.from_quat(q).as_matrix().reshape(s.shape)
