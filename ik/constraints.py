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

All angles are radians. The solver's compiled passes (:mod:`ik.fabrik`) take the limits
encoded as arrays (:func:`encode`); ``project`` on one local direction (a 3-tuple) runs the
same compiled projection.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass

import numpy as np

from ik import fabrik
from ik.frames import perpendicular_axis
from rigkit.errors import IKError


def _vec(v: Iterable[float]) -> tuple[float, float, float]:
    x, y, z = (float(c) for c in v)
    return x, y, z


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

    def code(self) -> tuple[int, float, float]:
        """The direction limit as the compiled passes take it: ``(kind, p0, p1)``.

        Returns
        -------
        (int, float, float)
            :data:`ik.fabrik.FREE` here (see :func:`ik.fabrik.project`).

        Examples
        --------
        >>> Constraint().code()
        (0, 0.0, 0.0)
        """
        return fabrik.FREE, 0.0, 0.0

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
        kind, p0, p1 = self.code()
        return fabrik.project(kind, p0, p1, _vec(u), _vec(u0), _vec(ref))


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
        return fabrik.swing(_vec(u), _vec(u0), _vec(ref))

    def code(self) -> tuple[int, float, float]:
        """``(CONE, α, β)``, or FREE when the swing is free (see :meth:`Constraint.code`).

        Returns
        -------
        (int, float, float)
            The encoded swing limit.

        Examples
        --------
        >>> BallSocket((0.5, 0.25)).code()
        (1, 0.5, 0.25)
        """
        if self.half_angles is None:
            return fabrik.FREE, 0.0, 0.0
        return fabrik.CONE, self.half_angles[0], self.half_angles[1]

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
        return super().project(u, u0, ref)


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
        return fabrik.hinge_angle(_vec(u), _vec(u0), _vec(ref))

    def code(self) -> tuple[int, float, float]:
        """``(HINGE, low, high)`` (see :meth:`Constraint.code`).

        Returns
        -------
        (int, float, float)
            The encoded hinge.

        Examples
        --------
        >>> Hinge(limits=(0.0, 2.0)).code()
        (2, 0.0, 2.0)
        """
        return fabrik.HINGE, self.limits[0], self.limits[1]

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
        return super().project(u, u0, ref)


def encode(constraints: Sequence[Constraint]) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """A chain's joint limits as the arrays the compiled passes take (:mod:`ik.fabrik`).

    Parameters
    ----------
    constraints : sequence of Constraint
        One per bone (a free joint is a plain :class:`Constraint` or an unlimited
        :class:`BallSocket`).

    Returns
    -------
    kind : (n,) int64 ndarray
        :data:`ik.fabrik.FREE`, :data:`~ik.fabrik.CONE` or :data:`~ik.fabrik.HINGE`.
    params : (n, 2) ndarray
        The cone's half-angles or the hinge's angle range.
    twist : (n, 3) ndarray
        ``(1, low, high)`` for a twist range, zeros for a free twist.
    align : (n,) bool ndarray
        Whether joint i's parent twists to turn joint i's hinge plane toward the target
        (a hinge whose parent's twist is not locked).

    Examples
    --------
    >>> kind, params, twist, align = encode([BallSocket((0.5, 0.5), twist=(-1.0, 1.0)), Hinge()])
    >>> kind.tolist(), twist[0].tolist(), align.tolist()
    ([1, 2], [1.0, -1.0, 1.0], [False, True])
    """
    n = len(constraints)
    kind = np.zeros(n, dtype=np.int64)
    params = np.zeros((n, 2))
    twist = np.zeros((n, 3))
    align = np.zeros(n, dtype=bool)
    for i, c in enumerate(constraints):
        kind[i], params[i, 0], params[i, 1] = c.code()
        if c.twist_limits is not None:
            twist[i] = (1.0, *c.twist_limits)
        align[i] = c.uses_parent_twist and i > 0 and constraints[i - 1].twist_limits != (0.0, 0.0)
    return kind, params, twist, align
