"""Twist along a chain: the path's frames turned about the chain's tangent (issue #20).

The bones' rotations come from parallel transport (:mod:`ik.frames`), so on its own a chain
only bends. A chain's ``twist`` turns the spline path's frame at u about its own tangent
(local +Y, the bones' direction root → tip) by

    θ(u) = start + (end − start)·u + roll·u

for the chain parameter u (the bones' arc-length fraction), right-handed about the tangent;
``start`` and ``end`` are the rig file's degrees. ``roll`` is the twist target's
(``target = "tip"``): the part, about the chain's last bone, of the turn from the tip joint's
parallel-transported orientation to its given one (``orientation = "track"`` or ``"hold"``,
or a ``(point, Rotation)`` target), spread along the chain so the limb meets its tip. A roll
is defined up to whole turns; :func:`tip_roll` takes the one nearest the previous frame's, so
a tip rolled through 350° and on to 370° keeps turning instead of snapping back to 10°.

The twist is a channel of its own beside the fitted key logs, θ at the root and the tip
(``ChainPose.twist``): the deformers turn the path's frames by θ(u)
(:class:`skins.spline_path.SplinePathDeformer`'s ``twist``, :func:`skins.fit.path_motions`)
and the chain's joints turn with them (:func:`twist_rotations`). Folded into the fitted
frames it would not survive a whole turn: a motor turned 360° about a line has the
identity's log, and the fit's unwrapping along the chain then jumps. θ is linear in u, so
along the chain there is nothing to unwrap.

A twist of zero everywhere is no twist at all: :func:`twist_angles` returns None and the
rig takes the same code path, with the same bits, as a chain without one.

Examples
--------
>>> spec = TwistSpec(start=0.0, end=180.0)
>>> (twist_angles(spec, np.array([0.0, 0.5, 1.0]), 0.0) / np.pi).tolist()
[0.0, 0.5, 1.0]
>>> twist_angles(TwistSpec(), np.array([0.0, 1.0]), 0.0) is None
True
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from ik.frames import axis_angle
from rigkit import lazy
from rigkit.errors import RigError
from rigkit.jit import kernel

if TYPE_CHECKING:
    from scipy.spatial.transform import Rotation
else:  # imported at first use: a start-up from the cache calls none of it (rigkit.lazy)
    Rotation = lazy.attribute("scipy.spatial.transform", "Rotation")

#: what a chain's twist follows besides its start and end angles
TARGETS = ("none", "tip")
#: a roll (radians) within this of zero is none: a tip at its rest orientation gives exactly the rest pose
ROLL_ZERO = 1e-12
#: |(w, q·t)| of a turn below which its part about the tangent is undefined (a swing of a half turn)
_UNDEFINED = 1e-9


@dataclass(frozen=True)
class TwistSpec:
    """A chain's twist as written in a rig file: ``twist = { start = 0, end = 180 }``.

    ``start`` and ``end`` are degrees at the chain's root (u = 0) and tip (u = 1);
    ``target = "tip"`` adds the roll of the tip joint's given orientation (see the module
    docstring).

    Examples
    --------
    >>> TwistSpec(end=90.0).active, TwistSpec().active, TwistSpec(target="tip").active
    (True, False, True)
    >>> TwistSpec(end=90.0).check("tail.rig.toml: chain 'tail'")
    """

    start: float = 0.0
    end: float = 0.0
    target: str = "none"

    def check(self, where: str) -> None:
        """Raise :class:`RigError` naming ``where`` and the field for an unusable setting.

        Parameters
        ----------
        where : str
            The rig file and chain to name in the message.

        Raises
        ------
        RigError
            If an angle is not finite or the target is unknown.

        Examples
        --------
        >>> try:
        ...     TwistSpec(target="root").check("a.rig.toml: chain 'tail'")
        ... except RigError as e:
        ...     print(e)
        a.rig.toml: chain 'tail': twist.target must be one of 'none', 'tip', got 'root'
        """
        for name in ("start", "end"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
                raise RigError(f"{where}: twist.{name} must be a finite angle in degrees, got {value!r}")
        if self.target not in TARGETS:
            options = ", ".join(repr(t) for t in TARGETS)
            raise RigError(f"{where}: twist.target must be one of {options}, got {self.target!r}")

    @property
    def active(self) -> bool:
        """Whether the twist can turn anything (a start or end angle, or a target).

        Examples
        --------
        >>> TwistSpec(start=0.0, end=0.0).active
        False
        """
        return self.start != 0.0 or self.end != 0.0 or self.target != "none"


def twist_angles(spec: TwistSpec | None, u: np.ndarray, roll: float) -> np.ndarray | None:
    """The twist (radians) at chain parameters ``u``, or None when it is zero everywhere.

    Parameters
    ----------
    spec : TwistSpec or None
        The chain's twist (None: none).
    u : numpy.ndarray
        (N,) chain parameters in [0, 1].
    roll : float
        The twist target's roll (radians; ignored unless ``spec.target == "tip"``).

    Returns
    -------
    numpy.ndarray or None
        (N,) ``radians(start) + (radians(end) − radians(start))·u + roll·u``.

    Examples
    --------
    >>> twist_angles(TwistSpec(target="tip"), np.array([0.0, 0.25, 1.0]), 2.0).tolist()
    [0.0, 0.5, 2.0]
    """
    if spec is None or not spec.active:
        return None
    r = roll if spec.target == "tip" and abs(roll) > ROLL_ZERO else 0.0
    a, b = math.radians(spec.start), math.radians(spec.end)
    if a == 0.0 and b == 0.0 and r == 0.0:
        return None
    u = np.asarray(u, dtype=np.float64)
    return a + (b - a + r) * u


def twist_rotations(
    rotations: np.ndarray, rest_frames: np.ndarray, twist: np.ndarray, sample_u: np.ndarray, bones: int
) -> np.ndarray:
    """IK rotations from rest (n+1, 3, 3), each turned about its posed bone by the chain's twist.

    A bone is rigid, so it takes the twist at its midpoint (the fit's bone samples, the odd
    entries of ``sample_u``) and turns about its own direction ``R_i F_i e_y`` (``F_i`` its
    rest frame, +Y along its bone). The tip joint and an end site past it take the tip's twist
    (u = 1) about the path's last bone, as the path's end does, so the tip's own vertices
    and the path meet.

    Parameters
    ----------
    rotations : numpy.ndarray
        (n+1, 3, 3) rotations from rest.
    rest_frames : numpy.ndarray
        (n+1, 3, 3) the points' rest frames.
    twist : numpy.ndarray
        (2,) radians at the root and the tip, right-handed about the bones.
    sample_u : numpy.ndarray
        (2m + 1,) the fit's sample parameters (:func:`rigkit.rig.binding.sample_parameters`).
    bones : int
        m, the bones of the path (the joints root … tip).

    Returns
    -------
    numpy.ndarray
        (n+1, 3, 3) the twisted rotations from rest.

    Examples
    --------
    >>> eye = np.eye(3)[None].repeat(2, 0)
    >>> r = twist_rotations(eye, eye, np.array([0.0, 2 * np.pi]), np.array([0.0, 0.5, 1.0]), 1)
    >>> (np.round(r[0], 12) + 0.0).tolist()   # a half turn about +Y at the bone's midpoint
    [[-1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, -1.0]]
    """
    r = np.ascontiguousarray(rotations, dtype=np.float64)
    f = np.ascontiguousarray(rest_frames, dtype=np.float64)
    u = np.ascontiguousarray(sample_u, dtype=np.float64)
    out = np.empty_like(r)
    _twist_rotations(r, f, float(twist[0]), float(twist[1]), u, int(bones), out)
    return out


@kernel
def _twist_rotations(
    r: np.ndarray, f: np.ndarray, a: float, b: float, sample_u: np.ndarray, bones: int, out: np.ndarray
) -> None:
    """:func:`twist_rotations` into ``out``: Rodrigues' turn about each point's axis, after R_i.

    Compiled: a handful of 3×3 products per chain per frame, where numpy's per-call cost was a
    tenth of a twisted frame.
    """
    x = y = z = 0.0
    for i in range(r.shape[0]):
        u = 1.0  # the tip and an end site: the tip's twist about the last bone's axis
        if i < bones:  # the posed bone direction R_i F_i e_y, and the twist at its midpoint
            x = r[i, 0, 0] * f[i, 0, 1] + r[i, 0, 1] * f[i, 1, 1] + r[i, 0, 2] * f[i, 2, 1]
            y = r[i, 1, 0] * f[i, 0, 1] + r[i, 1, 1] * f[i, 1, 1] + r[i, 1, 2] * f[i, 2, 1]
            z = r[i, 2, 0] * f[i, 0, 1] + r[i, 2, 1] * f[i, 1, 1] + r[i, 2, 2] * f[i, 2, 1]
            u = sample_u[2 * i + 1]
        theta = a + (b - a) * u
        c, s = np.cos(theta), np.sin(theta)
        k = 1.0 - c
        t00, t01, t02 = c + k * x * x, k * x * y - s * z, k * x * z + s * y
        t10, t11, t12 = k * y * x + s * z, c + k * y * y, k * y * z - s * x
        t20, t21, t22 = k * z * x - s * y, k * z * y + s * x, c + k * z * z
        for col in range(3):
            p, q, w = r[i, 0, col], r[i, 1, col], r[i, 2, col]
            out[i, 0, col] = t00 * p + t01 * q + t02 * w
            out[i, 1, col] = t10 * p + t11 * q + t12 * w
            out[i, 2, col] = t20 * p + t21 * q + t22 * w


def turn_about(rotation: np.ndarray, axis: np.ndarray, angle: float) -> np.ndarray:
    """``rotation`` (3, 3) followed by the right-handed turn by ``angle`` about the unit world ``axis``.

    Parameters
    ----------
    rotation : numpy.ndarray
        (3, 3) a rotation.
    axis : numpy.ndarray
        (3,) a unit axis.
    angle : float
        Radians.

    Returns
    -------
    numpy.ndarray
        (3, 3) the turned rotation.

    Examples
    --------
    >>> np.round(turn_about(np.eye(3), np.array([0.0, 0.0, 1.0]), np.pi / 2) @ [1.0, 0, 0], 12).tolist()
    [0.0, 1.0, 0.0]
    """
    if angle == 0.0:
        return rotation
    return axis_angle(axis, angle) @ rotation


def tangent_roll(turn: np.ndarray, tangent: np.ndarray) -> float | None:
    """The angle in (−π, π] of a rotation's twist about the unit ``tangent``, or None if undefined.

    A rotation splits as a swing (about an axis perpendicular to the tangent) after a twist
    about the tangent; with the unit quaternion (w, q) of the rotation, the twist's angle is
    2 atan2(q·t, w). When w and q·t both vanish the rotation swings the tangent half a turn
    and has no twist to speak of.

    Parameters
    ----------
    turn : numpy.ndarray
        (3, 3) a rotation.
    tangent : numpy.ndarray
        (3,) a unit axis.

    Returns
    -------
    float or None
        The twist angle in radians.

    Examples
    --------
    >>> from ik.frames import axis_angle
    >>> z = np.array([0.0, 0.0, 1.0])
    >>> round(tangent_roll(axis_angle(z, 2.0), z), 12)
    2.0
    >>> round(tangent_roll(axis_angle(np.array([1.0, 0.0, 0.0]), 0.5), z), 12)   # a swing: no twist
    0.0
    """
    m, t = np.asarray(turn, dtype=np.float64).tolist(), np.asarray(tangent, dtype=np.float64).tolist()
    # For the unit quaternion (w, q) of the matrix, 1 + trace = 4w² and its skew part's axial
    # vector is 4w q: the pair (4w², 4w q·t) has the angle of (w, q·t) with w ≥ 0, and costs no
    # conversion (scipy's took a fifth of a twisted frame). Near a half turn w² vanishes and the
    # pair loses its digits: there the quaternion itself is taken.
    b = 1.0 + m[0][0] + m[1][1] + m[2][2]
    if b > 1e-6:
        a = (m[2][1] - m[1][2]) * t[0] + (m[0][2] - m[2][0]) * t[1] + (m[1][0] - m[0][1]) * t[2]
        return 2.0 * math.atan2(a, b)
    x, y, z, w = Rotation.from_matrix(turn).as_quat()
    along = x * t[0] + y * t[1] + z * t[2]
    if math.hypot(along, w) < _UNDEFINED:
        return None
    return float(math.remainder(2.0 * math.atan2(along, w), 2.0 * math.pi))


def unwrap_angle(angle: float, previous: float) -> float:
    """``angle`` plus the whole turns that bring it nearest ``previous``.

    Parameters
    ----------
    angle : float
        Radians, on any branch.
    previous : float
        The angle to stay near (radians).

    Returns
    -------
    float
        ``angle + 2πk`` with ``|result − previous| ≤ π``.

    Examples
    --------
    >>> round(float(np.degrees(unwrap_angle(np.radians(10.0), np.radians(350.0)))), 9)
    370.0
    """
    return angle + 2.0 * math.pi * round((previous - angle) / (2.0 * math.pi))


def tip_roll(tip: np.ndarray, follow: np.ndarray, tangent: np.ndarray, previous: float | None) -> float:
    """The twist target's roll: the turn from ``follow`` to ``tip`` about ``tangent``, unwrapped.

    Parameters
    ----------
    tip : numpy.ndarray
        (3, 3) the tip joint's given world rotation.
    follow : numpy.ndarray
        (3, 3) the world rotation it would have turning with the chain's last bone.
    tangent : numpy.ndarray
        (3,) the last bone's unit direction (world).
    previous : float or None
        The previous frame's roll (None: the first frame, whose roll is in (−π, π]).

    Returns
    -------
    float
        Radians; within π of ``previous``. An undefined twist keeps ``previous`` (0 without one).

    Examples
    --------
    >>> from ik.frames import axis_angle
    >>> z = np.array([0.0, 0.0, 1.0])
    >>> round(float(np.degrees(tip_roll(axis_angle(z, np.radians(10.0)), np.eye(3), z, np.radians(350.0)))), 9)
    370.0
    """
    return unwrap_roll(tangent_roll(tip @ follow.T, tangent), previous)


def unwrap_roll(raw: float | None, previous: float | None) -> float:
    """A roll :func:`tangent_roll` measured (``raw``, None: undefined), unwrapped as :func:`tip_roll` does.

    Parameters
    ----------
    raw : float or None
        The roll in (−π, π], or None where the twist is undefined.
    previous : float or None
        The previous frame's roll (None: the first frame).

    Returns
    -------
    float
        ``raw`` within π of ``previous``; an undefined roll keeps ``previous`` (0 without one).

    Examples
    --------
    >>> unwrap_roll(None, 0.5), unwrap_roll(0.25, None), round(unwrap_roll(0.1, 2 * np.pi), 12)
    (0.5, 0.25, 6.383185307)
    """
    if raw is None:
        return 0.0 if previous is None else previous
    return raw if previous is None else unwrap_angle(raw, previous)


__all__ = [
    "ROLL_ZERO",
    "TARGETS",
    "TwistSpec",
    "tangent_roll",
    "tip_roll",
    "turn_about",
    "twist_angles",
    "twist_rotations",
    "unwrap_angle",
    "unwrap_roll",
]
