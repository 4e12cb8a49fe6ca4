"""Joint limits for FABRIK chains: elliptical ball-and-socket cones, hinges, twist limits.

A constraint sits on joint i and limits bone i (joint i → joint i+1) relative to the
joint's *reference frame*: joint i's rest frame carried by the parent bone's posed
rotation (for joint 0, the chain's fixed base). In that frame the bone's rest direction
is the local axis ``u0``; the solver expresses each proposed bone direction ``u`` in it
and projects it onto the allowed set (Aristidou & Lasenby 2011, §4). The forward pass
projects each bone onto its joint's limits, and it runs last, so the returned pose always
satisfies them; the backward pass honours them in reverse (it turns the parent bone so
that the child lies within the limits), which keeps FABRIK from settling in poses that
the forward projection alone cannot leave.

- :class:`BallSocket`: the swing from ``u0`` to ``u`` — angle θ about an axis in the
  plane perpendicular to ``u0``, with direction φ measured from the reference axis
  ``e_a`` toward ``e_b = u0 × e_a`` — must lie in the ellipse
  ``(θ cos φ / α)² + (θ sin φ / β)² ≤ 1`` of the two half-angles (α, β): an elliptical
  cone, a circular one when α = β. Outside points are projected radially in the
  (θ cos φ, θ sin φ) plane. An optional twist range limits the joint's rotation about
  its own bone.
- :class:`Hinge`: the bone turns about one local axis ``h`` (made perpendicular to
  ``u0``) by an angle in ``limits``; the parent's twist freedom is used to turn the
  hinge plane toward the target (an elbow swings its plane by twisting the upper arm).
- :class:`TwistLimit`: free swing, limited twist.

All angles are radians. ``project`` works on one local direction (a 3-tuple): the
solver calls it once per joint per pass (see :mod:`ik.vec3`).
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np

from ik import vec3 as v3
from ik.frames import perpendicular_axis
from ik.vec3 import clamp_angle
from rigkit.errors import IKError


def _range(limits: Iterable[float], name: str) -> tuple[float, float]:
    try:
        lo, hi = (float(x) for x in limits)
    except (TypeError, ValueError):
        raise IKError(f"{name}: expected a (low, high) pair of angles, got {limits!r}") from None
    if not (np.isfinite(lo) and np.isfinite(hi) and -np.pi <= lo <= hi <= np.pi):
        raise IKError(f"{name}: need -pi <= low <= high <= pi, got ({lo}, {hi})")
    return lo, hi


class Constraint:
    """Base of the joint limits; on its own, a free joint.

    A constraint works in its joint's reference frame, where the bone's rest direction is
    ``u0`` and ``ref`` is an axis perpendicular to it (:meth:`reference`) that measures swing
    directions and turns half-turn fallbacks. ``twist_limits`` is ``None`` (free) or a
    ``(lo, hi)`` range in radians.

    Examples
    --------
    >>> c = Constraint()
    >>> c.project((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (1.0, 0.0, 0.0))
    (1.0, 0.0, 0.0)
    """

    twist_limits: tuple[float, float] | None = None
    #: whether the parent may twist to turn this joint's allowed set toward the target
    uses_parent_twist = False

    def reference(self, u0: np.ndarray) -> np.ndarray:
        """The local axis perpendicular to the bone's rest axis that measures swing directions.

        Parameters
        ----------
        u0 : (3,) ndarray
            The bone's rest direction in the joint's rest frame (unit).

        Returns
        -------
        (3,) ndarray
            A unit vector perpendicular to ``u0``.

        Examples
        --------
        >>> Constraint().reference(np.array([0.0, 1.0, 0.0])).tolist()
        [1.0, 0.0, 0.0]
        """
        return perpendicular_axis(u0)

    def project(self, u: tuple, u0: tuple, ref: tuple) -> tuple:
        """Map a local unit direction onto the allowed set (here: every direction).

        Parameters
        ----------
        u : tuple of 3 floats
            Proposed bone direction in the joint's reference frame (unit).
        u0 : tuple of 3 floats
            The bone's rest direction in that frame.
        ref : tuple of 3 floats
            :meth:`reference` of ``u0``.

        Returns
        -------
        tuple of 3 floats
            The nearest allowed unit direction.

        Examples
        --------
        >>> Constraint().project((0.0, 0.0, 1.0), (0.0, 1.0, 0.0), (1.0, 0.0, 0.0))
        (0.0, 0.0, 1.0)
        """
        return u


@dataclass(frozen=True)
class BallSocket(Constraint):
    """Elliptical swing cone with an optional twist range.

    The swing from ``u0`` to ``u`` — angle θ about an axis perpendicular to ``u0``, in the
    direction φ from ``e_a`` toward ``e_b = u0 × e_a`` — must lie in the ellipse
    ``(θ cos φ / α)² + (θ sin φ / β)² ≤ 1``; outside directions are projected radially.

    Parameters
    ----------
    half_angles : (float, float), optional
        Half-angles (α, β) toward ±e_a and ±e_b, radians in (0, π]; None leaves the swing free.
    twist : (float, float), optional
        Range of the joint's twist about its bone, measured from the minimal rotation. The
        solver never twists a joint on its own; twist appears where a :class:`Hinge` child
        turns its plane by twisting this joint, and the range bounds how far it may.
    axis_reference : (float, float, float), optional
        ``e_a`` in local coordinates; default the local axis least aligned with the bone, made
        perpendicular (local +X for the default frames).

    Examples
    --------
    >>> cone = BallSocket((0.5, 0.5))
    >>> u = cone.project((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (1.0, 0.0, 0.0))
    >>> round(float(np.arccos(u[1])), 12)  # swing clamped to the cone's 0.5 rad
    0.5
    """

    half_angles: tuple[float, float] | None = None
    twist: tuple[float, float] | None = None
    axis_reference: tuple[float, float, float] | None = None

    def __post_init__(self) -> None:
        if self.half_angles is not None:
            try:
                a, b = (float(x) for x in self.half_angles)
            except (TypeError, ValueError):
                raise IKError(f"BallSocket.half_angles: expected two angles, got {self.half_angles!r}") from None
            if not (0.0 < a <= np.pi and 0.0 < b <= np.pi):
                raise IKError(f"BallSocket.half_angles must lie in (0, pi], got ({a}, {b})")
            object.__setattr__(self, "half_angles", (a, b))
        if self.twist is not None:
            object.__setattr__(self, "twist", _range(self.twist, "BallSocket.twist"))
        if self.axis_reference is not None:
            ref = np.asarray(self.axis_reference, dtype=float)
            if ref.shape != (3,) or not np.all(np.isfinite(ref)):
                raise IKError(f"BallSocket.axis_reference: expected a finite 3-vector, got {self.axis_reference!r}")
            object.__setattr__(self, "axis_reference", tuple(ref))

    @property
    def twist_limits(self) -> tuple[float, float] | None:  # type: ignore[override]
        """The twist range, or None when the twist is free.

        Returns
        -------
        (float, float) or None
            ``twist``.

        Examples
        --------
        >>> BallSocket(twist=(-1.0, 1.0)).twist_limits
        (-1.0, 1.0)
        """
        return self.twist

    def reference(self, u0: np.ndarray) -> np.ndarray:
        """``e_a``: ``axis_reference`` (or the least aligned local axis) made perpendicular to ``u0``.

        Parameters
        ----------
        u0 : (3,) ndarray
            The bone's rest direction in the joint's rest frame (unit).

        Returns
        -------
        (3,) ndarray
            Unit vector perpendicular to ``u0``.

        Examples
        --------
        >>> BallSocket(axis_reference=(0.0, 0.0, 1.0)).reference(np.array([0.0, 1.0, 0.0])).tolist()
        [0.0, 0.0, 1.0]
        """
        return perpendicular_axis(u0, None if self.axis_reference is None else np.array(self.axis_reference))

    def swing(self, u: tuple, u0: tuple, ref: tuple) -> tuple[float, float, tuple, float]:
        """Swing-plane coordinates of a local direction.

        Parameters
        ----------
        u, u0, ref : tuple of 3 floats
            Direction, rest direction and reference axis (as for :meth:`Constraint.project`).

        Returns
        -------
        x, y : float
            ``(θ cos φ, θ sin φ)``.
        w : tuple of 3 floats
            The unit deviation direction (perpendicular to ``u0``).
        theta : float
            The swing angle θ.

        Examples
        --------
        >>> x, y, w, theta = BallSocket().swing((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (1.0, 0.0, 0.0))
        >>> round(x, 12), round(y, 12), round(theta, 12)
        (1.570796326795, 0.0, 1.570796326795)
        """
        c = v3.dot(u, u0)
        w, s = v3.unit(v3.axpy(-c, u0, u))
        if s <= 1e-15:  # exactly along ±u0: measure toward e_a
            w = ref
        theta = math.atan2(s, c)
        return theta * v3.dot(w, ref), theta * v3.dot(w, v3.cross(u0, ref)), w, theta

    def project(self, u: tuple, u0: tuple, ref: tuple) -> tuple:
        """The nearest direction inside the cone (radially in the swing plane).

        Parameters
        ----------
        u, u0, ref : tuple of 3 floats
            As for :meth:`Constraint.project`.

        Returns
        -------
        tuple of 3 floats
            ``u`` itself when inside the cone.

        Examples
        --------
        >>> BallSocket((1.0, 1.0)).project((0.0, 1.0, 0.0), (0.0, 1.0, 0.0), (1.0, 0.0, 0.0))
        (0.0, 1.0, 0.0)
        """
        if self.half_angles is None:
            return u
        a, b = self.half_angles
        x, y, w, theta = self.swing(u, u0, ref)
        k = math.sqrt((x / a) ** 2 + (y / b) ** 2)
        if k <= 1.0:
            return u
        t = theta / k
        return v3.axpy(math.sin(t), w, tuple(math.cos(t) * c for c in u0))


class TwistLimit(BallSocket):
    """Free swing, twist about the bone limited to ``[lo, hi]``.

    Parameters
    ----------
    lo, hi : float
        Twist range, radians in [−π, π].

    Examples
    --------
    >>> TwistLimit(-0.5, 0.5).twist_limits
    (-0.5, 0.5)
    """

    def __init__(self, lo: float, hi: float) -> None:
        super().__init__(half_angles=None, twist=(lo, hi))


@dataclass(frozen=True)
class Hinge(Constraint):
    """One rotation axis and an angle range.

    Parameters
    ----------
    axis : (float, float, float), optional
        The hinge axis in the joint's rest-frame coordinates (made perpendicular to the bone's
        rest axis).
    limits : (float, float), optional
        Angle range in [−π, π]; angle 0 is the rest direction, positive angles turn
        right-handed about the axis.

    Examples
    --------
    >>> knee = Hinge(axis=(1.0, 0.0, 0.0), limits=(0.0, 2.0))
    >>> u = knee.project((0.0, 0.0, -1.0), (0.0, 1.0, 0.0), knee.reference(np.array([0.0, 1.0, 0.0])))
    >>> np.round(u, 12).tolist()  # bending backward is clamped to angle 0: the rest direction
    [0.0, 1.0, 0.0]
    """

    axis: tuple[float, float, float] = (1.0, 0.0, 0.0)
    limits: tuple[float, float] = (-np.pi, np.pi)

    uses_parent_twist = True
    twist_limits = (0.0, 0.0)

    def __post_init__(self) -> None:
        h = np.asarray(self.axis, dtype=float)
        if h.shape != (3,) or not np.all(np.isfinite(h)) or np.linalg.norm(h) == 0.0:
            raise IKError(f"Hinge.axis: expected a finite non-zero 3-vector, got {self.axis!r}")
        object.__setattr__(self, "axis", tuple(h / np.linalg.norm(h)))
        object.__setattr__(self, "limits", _range(self.limits, "Hinge.limits"))

    def reference(self, u0: np.ndarray) -> np.ndarray:
        """The hinge axis made perpendicular to ``u0`` (an error when parallel to it).

        Parameters
        ----------
        u0 : (3,) ndarray
            The bone's rest direction in the joint's rest frame (unit).

        Returns
        -------
        (3,) ndarray
            Unit hinge axis.

        Examples
        --------
        >>> Hinge(axis=(1.0, 1.0, 0.0)).reference(np.array([0.0, 1.0, 0.0])).tolist()
        [1.0, 0.0, 0.0]
        """
        try:
            return perpendicular_axis(u0, np.array(self.axis))
        except IKError:
            raise IKError(f"Hinge.axis {self.axis} is parallel to the bone's rest axis {u0.tolist()}") from None

    def angle(self, u: tuple, u0: tuple, ref: tuple) -> float:
        """Hinge angle of a local direction (of its projection onto the hinge plane).

        Parameters
        ----------
        u, u0, ref : tuple of 3 floats
            Direction, rest direction and hinge axis (:meth:`reference`).

        Returns
        -------
        float
            Radians in [−π, π].

        Examples
        --------
        >>> round(Hinge().angle((0.0, 0.0, 1.0), (0.0, 1.0, 0.0), (1.0, 0.0, 0.0)), 12)
        1.570796326795
        """
        return math.atan2(v3.dot(u, v3.cross(ref, u0)), v3.dot(u, u0))

    def project(self, u: tuple, u0: tuple, ref: tuple) -> tuple:
        """The direction in the hinge plane at the clamped hinge angle.

        Parameters
        ----------
        u, u0, ref : tuple of 3 floats
            As for :meth:`angle`.

        Returns
        -------
        tuple of 3 floats
            A unit direction in the plane perpendicular to the axis.

        Examples
        --------
        >>> np.round(Hinge().project((1.0, 1.0, 0.0), (0.0, 1.0, 0.0), (1.0, 0.0, 0.0)), 12).tolist()
        [0.0, 1.0, 0.0]
        """
        theta = clamp_angle(self.angle(u, u0, ref), self.limits)
        return v3.axpy(math.sin(theta), v3.cross(ref, u0), tuple(math.cos(theta) * c for c in u0))
