"""Twist along a chain: the joint frames turned about the chain's tangent (issue #20).

The bones' rotations come from parallel transport (:mod:`ik.frames`), so on its own a chain
only bends. A chain's ``twist`` turns each frame the fit samples about its own tangent
(local +Y, the bone's direction root → tip) by

    angle(u) = start + (end − start)·u + roll·u

for the sample's spline parameter u (the bones' arc-length fraction), right-handed about
the tangent. ``start`` and ``end`` are the rig file's degrees. ``roll`` is the twist
target's (``target = "tip"``): the part, about the chain's last tangent, of the turn from
the tip joint's parallel-transported orientation to its given one (``orientation =
"track"`` or ``"hold"``, or a ``(point, Rotation)`` target), spread along the chain so the
limb meets its tip. A roll is defined up to whole turns; :func:`tip_roll` takes the one
nearest the previous frame's, so a tip rolled through 350° and on to 370° keeps turning
instead of snapping back to 10°. Along the chain the samples' logs are unwrapped by the fit
(:func:`skins.fit.unwrap_logs`), which stays on one branch as long as neighbouring samples
differ by less than a half turn.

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

import numpy as np
from scipy.spatial.transform import Rotation

from ik.frames import axis_angle
from rigkit.errors import RigError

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


def joint_parameters(sample_u: np.ndarray, points: int) -> np.ndarray:
    """The parameter whose twist each IK point's rotation takes.

    A bone is rigid, so it takes the twist at its midpoint (the fit's bone samples, the odd
    entries of ``sample_u``); the tip joint and an end site past it take the tip's (u = 1),
    the twist the path ends with.

    Parameters
    ----------
    sample_u : numpy.ndarray
        (2m + 1,) the fit's sample parameters (:func:`rigkit.rig.binding.sample_parameters`).
    points : int
        The chain's IK points, m + 1 (or m + 2 with an end site).

    Returns
    -------
    numpy.ndarray
        (points,) parameters.

    Examples
    --------
    >>> joint_parameters(np.array([0.0, 0.25, 0.5, 0.75, 1.0]), 3).tolist()
    [0.25, 0.75, 1.0]
    """
    mids = np.asarray(sample_u, dtype=np.float64)[1::2]
    return np.concatenate([mids, np.ones(points - len(mids))])


def twist_rotations(rotations: np.ndarray, rest_frames: np.ndarray, angles: np.ndarray, bones: int) -> np.ndarray:
    """IK rotations from rest (n+1, 3, 3), each turned about its posed bone by ``angles``.

    Point i < ``bones`` turns about its own bone, the direction ``R_i F_i e_y`` (``F_i`` its
    rest frame, +Y along its bone); the tip joint and an end site past it turn about the last
    bone of the path, as the path's end does, so the tip's own vertices and the path meet.

    Parameters
    ----------
    rotations : numpy.ndarray
        (n+1, 3, 3) rotations from rest.
    rest_frames : numpy.ndarray
        (n+1, 3, 3) the points' rest frames.
    angles : numpy.ndarray
        (n+1,) radians, right-handed about the bones.
    bones : int
        m, the bones of the path (the joints root … tip).

    Returns
    -------
    numpy.ndarray
        (n+1, 3, 3) the twisted rotations from rest.

    Examples
    --------
    >>> r = twist_rotations(np.eye(3)[None].repeat(2, 0), np.eye(3)[None].repeat(2, 0), np.array([np.pi, 0.0]), 1)
    >>> np.round(r[0], 12).tolist()   # a half turn about +Y
    [[-1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, -1.0]]
    """
    axes = np.einsum("nij,nj->ni", rotations @ rest_frames, np.broadcast_to([0.0, 1.0, 0.0], (len(rotations), 3)))
    axes[bones:] = axes[bones - 1]
    return axis_angle(axes, angles) @ rotations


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
    >>> z = np.array([0.0, 0.0, 1.0])
    >>> round(tangent_roll(axis_angle(z, 2.0), z), 12)
    2.0
    >>> round(tangent_roll(axis_angle(np.array([1.0, 0.0, 0.0]), 0.5), z), 12)   # a swing: no twist
    0.0
    """
    x, y, z, w = Rotation.from_matrix(turn).as_quat()
    along = x * tangent[0] + y * tangent[1] + z * tangent[2]
    if math.hypot(along, w) < _UNDEFINED:
        return None
    angle = 2.0 * math.atan2(along, w)
    return float(math.remainder(angle, 2.0 * math.pi))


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
    >>> round(np.degrees(unwrap_angle(np.radians(10.0), np.radians(350.0))), 9)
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
    >>> z = np.array([0.0, 0.0, 1.0])
    >>> round(np.degrees(tip_roll(axis_angle(z, np.radians(10.0)), np.eye(3), z, np.radians(350.0))), 9)
    370.0
    """
    raw = tangent_roll(tip @ follow.T, tangent)
    if raw is None:
        return 0.0 if previous is None else previous
    return raw if previous is None else unwrap_angle(raw, previous)


__all__ = [
    "ROLL_ZERO",
    "TARGETS",
    "TwistSpec",
    "joint_parameters",
    "tangent_roll",
    "tip_roll",
    "turn_about",
    "twist_angles",
    "twist_rotations",
    "unwrap_angle",
]
