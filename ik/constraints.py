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
solver calls it once per joint per pass (see :mod:`ik._vec3`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from rigkit.errors import IKError

from ik import _vec3 as v3
from ik._vec3 import clamp_angle
from ik.frames import perpendicular_axis


def _range(limits, name: str) -> tuple[float, float]:
    try:
        lo, hi = (float(x) for x in limits)
    except (TypeError, ValueError):
        raise IKError(f"{name}: expected a (low, high) pair of angles, got {limits!r}") from None
    if not (np.isfinite(lo) and np.isfinite(hi) and -np.pi <= lo <= hi <= np.pi):
        raise IKError(f"{name}: need -pi <= low <= high <= pi, got ({lo}, {hi})")
    return lo, hi


class Constraint:
    """Base of the joint limits. ``reference(u0)`` gives the local axis perpendicular to the
    bone's rest axis that measures swing directions (and turns half-turn fallbacks);
    ``project`` maps a local unit direction onto the allowed set; ``twist_limits`` is
    ``None`` (free) or a ``(lo, hi)`` range."""

    twist_limits: tuple[float, float] | None = None
    #: whether the parent may twist to turn this joint's allowed set toward the target
    uses_parent_twist = False

    def reference(self, u0: np.ndarray) -> np.ndarray:
        return perpendicular_axis(u0)

    def project(self, u: tuple, u0: tuple, ref: tuple) -> tuple:
        return u


@dataclass(frozen=True)
class BallSocket(Constraint):
    """Elliptical swing cone: half-angle ``alpha`` toward ±e_a and ``beta`` toward ±e_b,
    where ``e_a`` is ``axis_reference`` (local coordinates; default: the local coordinate
    axis least aligned with the bone, made perpendicular — local +X for the default frames)
    and ``e_b = u0 × e_a``. ``half_angles=None`` leaves the swing free.

    ``twist=(lo, hi)`` limits the joint's twist about its bone, measured from the minimal
    rotation (parallel transport). The solver never twists a joint on its own; twist
    appears where a :class:`Hinge` child turns its plane by twisting this joint, and the
    range bounds how far it may."""

    half_angles: tuple[float, float] | None = None
    twist: tuple[float, float] | None = None
    axis_reference: tuple[float, float, float] | None = None

    def __post_init__(self):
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
    def twist_limits(self):  # type: ignore[override]
        return self.twist

    def reference(self, u0):
        return perpendicular_axis(u0, None if self.axis_reference is None else np.array(self.axis_reference))

    def swing(self, u, u0, ref):
        """Swing-plane coordinates ``(θ cos φ, θ sin φ)`` of the local direction ``u``, the unit
        deviation direction ``w`` (perpendicular to ``u0``) and the swing angle θ."""
        c = v3.dot(u, u0)
        w, s = v3.unit(v3.axpy(-c, u0, u))
        if s <= 1e-15:  # exactly along ±u0: measure toward e_a
            w = ref
        theta = math.atan2(s, c)
        return theta * v3.dot(w, ref), theta * v3.dot(w, v3.cross(u0, ref)), w, theta

    def project(self, u, u0, ref):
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
    """Free swing, twist about the bone limited to ``[lo, hi]``."""

    def __init__(self, lo: float, hi: float):
        super().__init__(half_angles=None, twist=(lo, hi))


@dataclass(frozen=True)
class Hinge(Constraint):
    """One rotation axis ``axis`` (local coordinates of the joint's rest frame; it is made
    perpendicular to the bone's rest axis) and an angle range ``limits``; angle 0 is the
    rest direction, positive angles turn right-handed about the axis."""

    axis: tuple[float, float, float] = (1.0, 0.0, 0.0)
    limits: tuple[float, float] = (-np.pi, np.pi)

    uses_parent_twist = True
    twist_limits = (0.0, 0.0)

    def __post_init__(self):
        h = np.asarray(self.axis, dtype=float)
        if h.shape != (3,) or not np.all(np.isfinite(h)) or np.linalg.norm(h) == 0.0:
            raise IKError(f"Hinge.axis: expected a finite non-zero 3-vector, got {self.axis!r}")
        object.__setattr__(self, "axis", tuple(h / np.linalg.norm(h)))
        object.__setattr__(self, "limits", _range(self.limits, "Hinge.limits"))

    def reference(self, u0):
        try:
            return perpendicular_axis(u0, np.array(self.axis))
        except IKError:
            raise IKError(f"Hinge.axis {self.axis} is parallel to the bone's rest axis {u0.tolist()}") from None

    def angle(self, u, u0, ref) -> float:
        """Hinge angle of the local direction ``u`` (of its projection onto the hinge plane)."""
        return math.atan2(v3.dot(u, v3.cross(ref, u0)), v3.dot(u, u0))

    def project(self, u, u0, ref):
        theta = clamp_angle(self.angle(u, u0, ref), self.limits)
        return v3.axpy(math.sin(theta), v3.cross(ref, u0), tuple(math.cos(theta) * c for c in u0))
