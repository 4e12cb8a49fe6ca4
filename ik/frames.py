"""Rotations and joint frames for FABRIK chains.

FABRIK (Aristidou & Lasenby 2011) moves joint *positions*; riggers also need joint
*orientations*. A joint's orientation is carried from its rest frame to the posed bone
by the minimal rotation (parallel transport along the chain): bone i's rotation is the
smallest rotation taking its rest direction, as carried by the parent's rotation, onto
its posed direction, then composed with the parent's rotation. Twist is therefore never
invented by the solver — it only appears where a joint's twist angle says so — and it
cannot flip between frames, because the minimal rotation is continuous in the bone
direction everywhere except at an exact reversal (where a deterministic axis is used).

Every function here works on arrays with any leading batch shape (``(..., 3)``
vectors, ``(..., 3, 3)`` rotation matrices).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike

from rigkit import lazy
from rigkit.errors import IKError

if TYPE_CHECKING:
    from scipy.spatial.transform import Rotation
else:  # imported at first use: a start-up from the cache calls none of it (rigkit.lazy)
    Rotation = lazy.attribute("scipy.spatial.transform", "Rotation")

#: 1 + cos(angle) below which two directions count as opposite (angle within ~4e-5 rad of pi).
_OPPOSITE = 1e-9


def unit(v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Unit vectors and norms over the last axis; zero vectors stay zero.

    Parameters
    ----------
    v : (..., 3) ndarray
        Vectors.

    Returns
    -------
    u : (..., 3) ndarray
        ``v / |v|`` (zero where ``|v| = 0``: the caller decides what that means).
    norm : (...,) ndarray
        ``|v|``.

    Examples
    --------
    >>> u, n = unit(np.array([[3.0, 4.0, 0.0], [0.0, 0.0, 0.0]]))
    >>> u.tolist(), n.tolist()
    ([[0.6, 0.8, 0.0], [0.0, 0.0, 0.0]], [5.0, 0.0])
    """
    n = np.sqrt(np.einsum("...i,...i->...", v, v))
    safe = np.where(n > 0.0, n, 1.0)
    return v / safe[..., None], n


def cross(a: ArrayLike, b: ArrayLike) -> np.ndarray:
    """Cross product over the last axis (``np.cross`` costs several times more on small arrays).

    Parameters
    ----------
    a, b : (..., 3) array_like
        Vectors; shapes broadcast.

    Returns
    -------
    (..., 3) ndarray
        ``a × b``.

    Examples
    --------
    >>> cross([1.0, 0.0, 0.0], [0.0, 1.0, 0.0]).tolist()
    [0.0, 0.0, 1.0]
    """
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    out = np.empty(np.broadcast_shapes(a.shape, b.shape))
    out[..., 0] = a[..., 1] * b[..., 2] - a[..., 2] * b[..., 1]
    out[..., 1] = a[..., 2] * b[..., 0] - a[..., 0] * b[..., 2]
    out[..., 2] = a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]
    return out


def skew(v: ArrayLike) -> np.ndarray:
    """Cross-product matrices ``[v]x``, with ``[v]x @ w == v × w``.

    Parameters
    ----------
    v : (..., 3) array_like
        Vectors.

    Returns
    -------
    (..., 3, 3) ndarray
        Skew-symmetric matrices.

    Examples
    --------
    >>> (skew([1.0, 0.0, 0.0]) @ [0.0, 1.0, 0.0]).tolist()
    [0.0, 0.0, 1.0]
    """
    v = np.asarray(v, dtype=float)
    k = np.zeros((*v.shape[:-1], 3, 3))
    x, y, z = v[..., 0], v[..., 1], v[..., 2]
    k[..., 0, 1], k[..., 0, 2] = -z, y
    k[..., 1, 0], k[..., 1, 2] = z, -x
    k[..., 2, 0], k[..., 2, 1] = -y, x
    return k


def axis_angle(axis: ArrayLike, angle: ArrayLike) -> np.ndarray:
    """Right-handed rotations by ``angle`` about unit ``axis``: Rodrigues' formula.

    R = I + sin θ K + (1 − cos θ) K², K = [n]× (:func:`skew`): the matrix scipy's
    ``Rotation.from_rotvec(θ n)`` gives, without its quaternion round trip (a few rotations
    per chain per frame, where those conversions dominated).

    Parameters
    ----------
    axis : (..., 3) array_like
        Unit axes.
    angle : (...,) array_like or float
        Angles in radians; broadcast against the axes' leading shape.

    Returns
    -------
    (..., 3, 3) ndarray
        Rotation matrices.

    Examples
    --------
    >>> np.round(axis_angle([0.0, 0.0, 1.0], np.pi / 2) @ [1.0, 0.0, 0.0], 12).tolist()
    [0.0, 1.0, 0.0]
    """
    k = skew(axis)
    theta = np.asarray(angle, dtype=float)[..., None, None]
    return np.eye(3) + np.sin(theta) * k + (1.0 - np.cos(theta)) * (k @ k)


def minimal_rotation(a: np.ndarray, b: np.ndarray, fallback: np.ndarray) -> np.ndarray:
    """The smallest rotation taking unit ``a`` onto unit ``b``.

    ``R = I + [v]x + [v]x² / (1 + c)`` with ``v = a × b``, ``c = a·b`` — exactly the
    identity when ``a == b``. When ``b`` is (nearly) ``−a`` the minimal rotation is not
    unique; the half-turn about the unit ``fallback`` axis (perpendicular to ``a``) is used.

    Parameters
    ----------
    a, b : (..., 3) ndarray
        Unit vectors.
    fallback : (..., 3) ndarray
        Unit axes for the reversals.

    Returns
    -------
    (..., 3, 3) ndarray
        Rotation matrices with ``R @ a == b``.

    Examples
    --------
    >>> a, b = np.array([1.0, 0.0, 0.0]), np.array([0.0, 1.0, 0.0])
    >>> (minimal_rotation(a, b, np.array([0.0, 0.0, 1.0])) @ a).tolist()
    [0.0, 1.0, 0.0]
    """
    c = np.einsum("...i,...i->...", a, b)
    k = skew(cross(a, b))
    opposite = 1.0 + c < _OPPOSITE
    denom = np.where(opposite, 1.0, 1.0 + c)[..., None, None]
    r = np.eye(3) + k + (k @ k) / denom
    if np.any(opposite):
        f = np.asarray(fallback, dtype=float)
        half_turn = 2.0 * f[..., :, None] * f[..., None, :] - np.eye(3)
        r = np.where(opposite[..., None, None], half_turn, r)
    return r


def perpendicular_axis(u: ArrayLike, reference: ArrayLike | None = None) -> np.ndarray:
    """Unit vectors perpendicular to unit ``u``.

    Parameters
    ----------
    u : (..., 3) array_like
        Unit vectors.
    reference : (..., 3) array_like, optional
        Made perpendicular to ``u`` if given (parallel to ``u`` is an :class:`rigkit.IKError`);
        default the coordinate axis least aligned with ``u`` (lowest index on ties).

    Returns
    -------
    (..., 3) ndarray
        Unit vectors.

    Examples
    --------
    >>> perpendicular_axis([0.0, 1.0, 0.0]).tolist()
    [1.0, 0.0, 0.0]
    """
    u = np.asarray(u, dtype=float)
    if reference is None:
        reference = np.eye(3)[np.argmin(np.abs(u), axis=-1)]
    r = np.asarray(reference, dtype=float)
    w, n = unit(r - np.einsum("...i,...i->...", r, u)[..., None] * u)
    if np.any(n < 1e-9):
        raise IKError(f"reference axis {r.tolist()} is parallel to the bone axis {u.tolist()}")
    return w


def as_rotation_matrices(frames: ArrayLike | Rotation, count: int, name: str = "frames") -> np.ndarray:
    """Validate rest frames given as rotation matrices or a scipy ``Rotation``.

    Parameters
    ----------
    frames : (count, 3, 3) array_like or scipy.spatial.transform.Rotation
        The frames.
    count : int
        How many are expected.
    name : str, optional
        The argument's name in error messages.

    Returns
    -------
    (count, 3, 3) ndarray
        The matrices (orthonormal within 1e-6, det +1; else :class:`rigkit.IKError`).

    Examples
    --------
    >>> as_rotation_matrices(np.eye(3)[None], 1).shape
    (1, 3, 3)
    """
    if hasattr(frames, "as_matrix"):
        frames = frames.as_matrix()
    try:
        m = np.array(frames, dtype=float)
    except (TypeError, ValueError) as exc:
        raise IKError(f"{name}: not an array of rotation matrices ({exc})") from None
    if m.shape != (count, 3, 3):
        raise IKError(f"{name}: expected shape ({count}, 3, 3), got {m.shape}")
    if not np.all(np.isfinite(m)):
        raise IKError(f"{name}: contains NaN or inf")
    ortho = np.abs(np.swapaxes(m, -1, -2) @ m - np.eye(3)).max(axis=(-1, -2))
    det = np.linalg.det(m)
    bad = np.flatnonzero((ortho > 1e-6) | (det < 0.0))
    if bad.size:
        raise IKError(f"{name}[{bad[0]}] is not a rotation matrix (orthonormal, det +1)")
    return m


def rest_frames(positions: np.ndarray) -> np.ndarray:
    """Deterministic rest frames for a chain of rest joint positions.

    Joint i's local +Y points along bone i (the glTF/Blender bone convention). Joint 0's
    local +X is the world axis least aligned with bone 0 (lowest index on ties), made
    perpendicular — so a bone along world +Y gets the identity frame; each following frame
    is the previous one carried by the minimal rotation between the bone directions (so the
    rest frames have no twist relative to each other). The end effector shares the last
    bone's frame.

    Parameters
    ----------
    positions : (n+1, 3) ndarray
        Rest joint positions.

    Returns
    -------
    (n+1, 3, 3) ndarray
        Rotation matrices (columns: local axes in world coordinates).

    Examples
    --------
    >>> f = rest_frames(np.array([[0.0, 0, 0], [0, 1, 0], [1, 1, 0]]))
    >>> np.round(f[1] @ [0.0, 1.0, 0.0], 12).tolist()  # local +Y along bone 1
    [1.0, 0.0, 0.0]
    """
    d, _ = unit(np.diff(positions, axis=0))
    n = len(d)
    frames = np.empty((n + 1, 3, 3))
    y = d[0]
    x = perpendicular_axis(y)
    frames[0] = np.stack([x, y, cross(x, y)], axis=1)
    # all the bend rotations at once; a reversal's half-turn axis depends on the frame
    # before it, so those few are redone in the sequential product
    bends = minimal_rotation(d[:-1], d[1:], np.zeros((n - 1, 3)))
    reversed_ = 1.0 + np.einsum("ij,ij->i", d[:-1], d[1:]) < _OPPOSITE
    for i in range(1, n):
        bend = bends[i - 1]
        if reversed_[i - 1]:
            bend = minimal_rotation(d[i - 1], d[i], frames[i - 1][:, 0])
        frames[i] = bend @ frames[i - 1]
    frames[n] = frames[n - 1]
    return frames
