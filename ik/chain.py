"""A FABRIK joint chain: rest pose, rest frames, joint limits, solve, joint motors.

``Chain(positions)`` takes the rest joint positions ``(n+1, 3)`` of ``n`` bones; joint 0 is
the root, joint n the end effector. ``chain.solve(target)`` runs FABRIK (Aristidou &
Lasenby 2011) and returns an :class:`IKResult`; ``result.joint_motors()`` gives one
:class:`rigkit.Motor` per joint, posed frame × inverse rest frame — the Q_i a B-spline
motor fit consumes.

Joint orientations follow the posed bones by parallel transport (see :mod:`ik.frames`):
bone i's world rotation (rest → posed) is ``D_i = R(d_i, τ_i) · S_i · D_{i-1}``, where
``S_i`` is the minimal rotation from the rest direction carried by the parent,
``D_{i-1} d⁰_i``, to the posed direction ``d_i``, and ``τ_i`` is the joint's twist
about its bone (zero unless a hinge child needs its parent twisted). ``D_{-1}`` is the
chain's base (identity for a lone chain) and the end effector shares ``D_{n-1}``.

The solve: FABRIK iterations (backward then forward pass; with joint limits both passes
honour them, see :mod:`ik.constraints`) until the end effector is within tolerance or
stops improving. FABRIK converges linearly and crawls near a fold or full extension, so
once the end effector is close, a closing step (:func:`ik.fabrik.close_last_two`) moves
only the last elbow to land exactly on the target — kept, for a limited chain, only if the
limits let it stand. Degenerate cases: a target beyond reach (or within tolerance of full
reach) gives the straight chain; a straight chain whose target lies on its own line is
tilted first, since FABRIK alone would never leave the line.

Known limits: without joint limits FABRIK can fold a long chain sharply when the target is
near the root, and the minimal rotation at a fold near 180° turns quickly with the bones
(a limit on the cone removes both).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike

from ik import fabrik
from ik.checks import as_points, bone_lengths, count, positive
from ik.constraints import BallSocket, Constraint, Hinge, encode
from ik.frames import (
    as_rotation_matrices,
    axis_angle,
    cross,
    minimal_rotation,
    perpendicular_axis,
    rest_frames,
    unit,
)
from rigkit import lazy
from rigkit.algebra import Motor, rigid_matrix
from rigkit.errors import IKError

if TYPE_CHECKING:
    from scipy.spatial.transform import Rotation
else:  # imported at first use: a start-up from the cache calls none of it (rigkit.lazy)
    Rotation = lazy.attribute("scipy.spatial.transform", "Rotation")

#: an unconstrained joint: free swing and free twist
FREE = BallSocket()

_I3 = np.eye(3)
_I3.setflags(write=False)
_NO_POLE = np.zeros(0)  # the kernels' "no pole"


def _distance(a: np.ndarray, b: np.ndarray) -> float:
    """``|a − b|`` of two (3,) arrays, as ``np.linalg.norm`` computes it (without its dispatch)."""
    d = a - b
    return math.sqrt(d.dot(d))


def _limits_direction(c: Constraint) -> bool:
    """Whether the constraint restricts the bone's direction (not just its twist)."""
    return isinstance(c, Hinge) or getattr(c, "half_angles", None) is not None


@dataclass(frozen=True, eq=False)
class IKResult:
    """A solved pose of a :class:`Chain` (returned by :meth:`Chain.solve`).

    Attributes
    ----------
    chain : Chain
        The chain solved.
    positions : (n+1, 3) ndarray
        Posed joint positions, read-only; every bone keeps its rest length.
    error : float
        Distance from the end effector to the target.
    iterations : int
        FABRIK iterations run.
    reached : bool
        ``error <= tolerance``.
    twist : (n,) ndarray
        Each joint's twist about its bone (radians), read-only.
    base : (3, 3) ndarray or None
        Rotation of joint 0's parent (set by :class:`ik.Tree`), None for the identity.
    scale : float
        The factor every bone length was stretched by (``Chain.solve(..., stretch=...)``);
        1.0 for a rigid chain.

    Examples
    --------
    >>> chain = Chain([[0.0, 0, 0], [0, 1, 0], [0, 2, 0]])
    >>> r = chain.solve([1.0, 1.0, 0.0])
    >>> r.reached, r.positions.shape
    (True, (3, 3))
    """

    chain: Chain
    positions: np.ndarray
    error: float
    iterations: int
    reached: bool
    twist: np.ndarray
    base: np.ndarray | None = None
    scale: float = 1.0
    _cache: dict = field(default_factory=dict, repr=False)

    def rotations(self) -> np.ndarray:
        """World rotations rest → posed of every joint, by parallel transport.

        Returns
        -------
        (n+1, 3, 3) ndarray
            Read-only; entry n (the end effector) equals the last bone's.

        Examples
        --------
        >>> chain = Chain([[0.0, 0, 0], [0, 1, 0], [0, 2, 0]])
        >>> r = chain.solve([0.0, 2.0, 0.0])
        >>> np.allclose(r.rotations(), np.eye(3))
        True
        """
        if "rot" not in self._cache:
            r = self.chain.rotations(self.positions, self.twist, base=self.base)
            r.setflags(write=False)
            self._cache["rot"] = r
        return self._cache["rot"]

    def joint_motors(self) -> Motor:
        """One motor per joint: posed frame × inverse rest frame.

        Returns
        -------
        rigkit.Motor
            Shape (n+1,). Entry i maps rest joint i onto posed joint i and rotates like bone i;
            entry n belongs to the end effector and rotates like the last bone.

        Examples
        --------
        >>> chain = Chain([[0.0, 0, 0], [0, 1, 0], [0, 2, 0]])
        >>> r = chain.solve([1.0, 1.0, 0.0])
        >>> np.allclose(r.joint_motors().apply(chain.positions), r.positions)
        True
        """
        return self.chain.joint_motors(self.positions, self.twist, base=self.base, rotations=self.rotations())

    def joint_frames(self) -> Motor:
        """Posed joint frames as motors: rotation ``D_i F⁰_i``, translation ``p_i``.

        Returns
        -------
        rigkit.Motor
            Shape (n+1,); ``joint_frames()[i].apply([0, 0, 0])`` is joint i.

        Examples
        --------
        >>> chain = Chain([[0.0, 0, 0], [0, 1, 0], [0, 2, 0]])
        >>> r = chain.solve([1.0, 1.0, 0.0])
        >>> np.allclose(r.joint_frames().translation, r.positions)
        True
        """
        return self.chain.frames_as_motors(self.positions, self.rotations())


class Chain:
    """A serial chain of joints for FABRIK.

    Joint 0 is the root, joint n the end effector; joint i's constraint limits bone i (joint
    i → joint i+1).

    Parameters
    ----------
    positions : (n+1, 3) array_like
        Rest joint positions; bone lengths are derived and fixed.
    frames : (n+1, 3, 3) array_like or scipy.spatial.transform.Rotation, optional
        Rest rotation of each joint; default :func:`ik.frames.rest_frames` (local +Y along
        the bone, no relative twist).
    constraints : sequence or mapping, optional
        Per-joint limits: a sequence of length n (``None`` = free) or a mapping
        ``{joint index: constraint}`` of :class:`ik.BallSocket`, :class:`ik.Hinge` or
        :class:`ik.TwistLimit`.

    Examples
    --------
    >>> chain = Chain([[0.0, 0, 0], [0, 1, 0], [0, 2, 0], [0, 3, 0]],
    ...               constraints={1: Hinge(axis=(1, 0, 0), limits=(0.0, 2.5))})
    >>> len(chain), chain.n_bones, chain.length
    (4, 3, 3.0)
    >>> r = chain.solve([0.0, 2.0, 1.0])
    >>> bool(r.reached), np.allclose(np.linalg.norm(np.diff(r.positions, axis=0), axis=1), 1.0)
    (True, True)
    """

    def __init__(
        self,
        positions: ArrayLike,
        *,
        frames: ArrayLike | Rotation | None = None,
        constraints: Sequence[Constraint | None] | Mapping[int, Constraint | None] | None = None,
    ) -> None:
        rest = as_points(positions, "positions", (-1, 3))
        if len(rest) < 2:
            raise IKError(f"positions: a chain needs at least 2 joints, got {len(rest)}")
        self._lengths = bone_lengths(rest, "positions")
        n = len(self._lengths)
        self._rest = rest
        self._frames = rest_frames(rest) if frames is None else as_rotation_matrices(frames, n + 1)
        self._dirs = fabrik.directions(rest)
        self._axes = np.einsum("nji,nj->ni", self._frames[:n], self._dirs)  # u0_i = F0_iᵀ d0_i
        self._constraints = self._parse_constraints(constraints, n)
        self._refs = perpendicular_axis(self._axes)  # FREE's reference, for every joint at once
        for i, c in enumerate(self._constraints):
            if c is not FREE:
                self._refs[i] = c.reference(self._axes[i])
        for a in (self._rest, self._lengths, self._frames, self._dirs, self._axes, self._refs):
            a.setflags(write=False)
        self._length = float(self._lengths.sum())
        self._free = all(c == FREE for c in self._constraints)
        # joints whose limits the backward pass must honour in reverse (joint 0 has no parent bone to turn)
        self._reverse_limits = any(_limits_direction(c) for c in self._constraints[1:])
        # the limits as the compiled passes take them (ik.fabrik), and every array of the
        # chain that the limited passes take, in their order (built once, not per solve)
        self._limits = encode(self._constraints)
        self._pass_arrays = (self._frames, self._axes, self._refs, self._dirs, self._lengths, *self._limits)

    @staticmethod
    def _parse_constraints(
        constraints: Sequence[Constraint | None] | Mapping[int, Constraint | None] | None, n: int
    ) -> list[Constraint]:
        out: list[Constraint] = [FREE] * n
        if constraints is None:
            return out
        items = constraints.items() if isinstance(constraints, Mapping) else enumerate(constraints)
        if not isinstance(constraints, Mapping) and len(constraints) != n:
            raise IKError(f"constraints: expected {n} entries (one per bone), got {len(constraints)}")
        for i, c in items:
            if not isinstance(i, (int, np.integer)) or not 0 <= i < n:
                raise IKError(f"constraints: joint index {i!r} out of range 0..{n - 1}")
            if c is not None and not isinstance(c, Constraint):
                raise IKError(f"constraints[{i}]: expected a BallSocket, Hinge or TwistLimit, got {type(c).__name__}")
            out[int(i)] = FREE if c is None or c == FREE else c
        return out

    # ------------------------------------------------------------------ properties
    @property
    def positions(self) -> np.ndarray:
        """Rest joint positions.

        Returns
        -------
        (n+1, 3) ndarray
            Read-only.

        Examples
        --------
        >>> Chain([[0.0, 0, 0], [0, 2, 0]]).positions.tolist()
        [[0.0, 0.0, 0.0], [0.0, 2.0, 0.0]]
        """
        return self._rest

    @property
    def lengths(self) -> np.ndarray:
        """Bone lengths.

        Returns
        -------
        (n,) ndarray
            Read-only.

        Examples
        --------
        >>> Chain([[0.0, 0, 0], [0, 2, 0], [0, 2, 1]]).lengths.tolist()
        [2.0, 1.0]
        """
        return self._lengths

    @property
    def length(self) -> float:
        """Total length: the reach from the root.

        Returns
        -------
        float
            The sum of the bone lengths.

        Examples
        --------
        >>> Chain([[0.0, 0, 0], [0, 2, 0], [0, 2, 1]]).length
        3.0
        """
        return self._length

    def bend_angle(self, pole: ArrayLike, positions: ArrayLike | None = None) -> float:
        """The ``pole_angle`` of :meth:`solve` that keeps ``positions``' bend: its angle from ``pole``.

        Parameters
        ----------
        pole : (3,) array_like
            The pole.
        positions : (n+1, 3) array_like, optional
            A pose of the chain; default the rest pose.

        Returns
        -------
        float
            Radians about the root → end-effector line, from the pole to the inner joints'
            mean offset from that line; 0.0 for a straight pose or a pole on the line.

        Examples
        --------
        >>> chain = Chain([[0.0, 0, 0], [1, 1, 0], [2, 0, 0]])  # bent toward +y
        >>> round(chain.bend_angle([1.0, 0.0, 5.0]), 12)  # a pole toward +z: a quarter turn back
        -1.570796326795
        >>> r = chain.solve([1.9, 0.0, 0.0], pole=[1.0, 0.0, 5.0], pole_angle=chain.bend_angle([1.0, 0.0, 5.0]))
        >>> bool(abs(r.positions[1, 2]) < 1e-9 and r.positions[1, 1] > 0.0)  # it still bends toward +y
        True
        """
        p = self._rest if positions is None else as_points(positions, "positions", (self.n_bones + 1, 3))
        q = as_points(pole, "pole", (3,))
        return float(fabrik.bend_angle(np.ascontiguousarray(p), np.ascontiguousarray(p[0]), q, self._length))

    @property
    def frames(self) -> np.ndarray:
        """Rest frames of the joints.

        Returns
        -------
        (n+1, 3, 3) ndarray
            Read-only rotation matrices (columns: the joint's local axes in world coordinates).

        Examples
        --------
        >>> np.allclose(Chain([[0.0, 0, 0], [0, 1, 0]]).frames, np.eye(3))
        True
        """
        return self._frames

    @property
    def rest_axes(self) -> np.ndarray:
        """Each bone's rest direction in its joint's rest frame.

        Returns
        -------
        (n, 3) ndarray
            Unit vectors (local +Y with the default frames).

        Examples
        --------
        >>> np.round(Chain([[0.0, 0, 0], [1, 0, 0]]).rest_axes, 12).tolist()
        [[0.0, 1.0, 0.0]]
        """
        return self._axes

    @property
    def constraints(self) -> tuple[Constraint | None, ...]:
        """The joint limits, one entry per bone.

        Returns
        -------
        tuple
            A constraint, or ``None`` for a free joint.

        Examples
        --------
        >>> Chain([[0.0, 0, 0], [0, 1, 0], [0, 2, 0]], constraints={1: BallSocket((0.5, 0.5))}).constraints
        (None, BallSocket(half_angles=(0.5, 0.5), twist=None, axis_reference=None))
        """
        return tuple(None if c is FREE else c for c in self._constraints)

    @property
    def n_bones(self) -> int:
        """Number of bones n (one less than the number of joints).

        Returns
        -------
        int
            ``len(chain) - 1``.

        Examples
        --------
        >>> Chain([[0.0, 0, 0], [0, 1, 0], [0, 2, 0]]).n_bones
        2
        """
        return len(self._lengths)

    @property
    def free(self) -> bool:
        """Whether no joint has limits (the solver then runs the plain FABRIK passes).

        Returns
        -------
        bool
            True when every constraint is ``None``.

        Examples
        --------
        >>> Chain([[0.0, 0, 0], [0, 1, 0]]).free
        True
        """
        return self._free

    def __len__(self) -> int:
        """Number of joints (n+1)."""
        return len(self._rest)

    def __repr__(self) -> str:
        return f"Chain({len(self)} joints, length {self._length:.6g})"

    # ------------------------------------------------------------------ frames
    def _carry(self, i: int, d_prev_rot: np.ndarray, d: np.ndarray) -> np.ndarray:
        """Untwisted rotation of bone i.

        The minimal rotation from ``D_{i-1} d⁰_i`` to ``d``, times ``D_{i-1}``; a reversal turns
        about the joint's reference axis (or hinge axis).
        """
        fallback = d_prev_rot @ (self._frames[i] @ self._refs[i])
        return minimal_rotation(d_prev_rot @ self._dirs[i], d, fallback) @ d_prev_rot

    def rotations(
        self, positions: ArrayLike, twist: ArrayLike | None = None, *, base: ArrayLike | None = None
    ) -> np.ndarray:
        """World rotations rest → posed of posed joint positions, by parallel transport.

        Parameters
        ----------
        positions : (..., n+1, 3) array_like
            Posed joints (one pose or a batch).
        twist : (..., n) array_like, optional
            Each joint's twist about its bone (radians); zero by default.
        base : (..., 3, 3) array_like, optional
            Rotation of joint 0's parent; identity by default.

        Returns
        -------
        (..., n+1, 3, 3) ndarray
            Entry n (the end effector) equals the last bone's.

        Examples
        --------
        >>> chain = Chain([[0.0, 0, 0], [0, 1, 0]])
        >>> np.round(chain.rotations([[0.0, 0, 0], [1, 0, 0]])[0] @ [0.0, 1.0, 0.0], 12).tolist()
        [1.0, 0.0, 0.0]
        """
        p = np.asarray(positions, dtype=float)
        if p.ndim < 2 or p.shape[-2:] != (len(self), 3):
            raise IKError(f"positions: expected shape (..., {len(self)}, 3), got {p.shape}")
        if not np.all(np.isfinite(p)):
            raise IKError("positions: contains NaN or inf")
        if p.ndim == 2:
            return self._rotations_one(p, twist, base)
        n = self.n_bones
        d, norms = unit(np.diff(p, axis=-2))
        if np.any(norms == 0.0):
            raise IKError("positions: two consecutive joints coincide; the bone has no direction")
        batch = p.shape[:-2]
        prev = np.broadcast_to(np.eye(3) if base is None else np.asarray(base, float), (*batch, 3, 3))
        tw = None if twist is None else np.broadcast_to(np.asarray(twist, dtype=float), (*batch, n))
        out = np.empty((*batch, n + 1, 3, 3))
        for i in range(n):
            r = self._carry(i, prev, d[..., i, :])
            if tw is not None:
                r = axis_angle(d[..., i, :], tw[..., i]) @ r
            out[..., i, :, :] = r
            prev = r
        out[..., n, :, :] = out[..., n - 1, :, :]
        return out

    def _rotations_one(self, p: np.ndarray, twist: ArrayLike | None, base: ArrayLike | None) -> np.ndarray:
        """:meth:`rotations` of one pose, compiled (:func:`ik.fabrik.rotations_one`)."""
        n = self.n_bones
        if np.any(np.all(p[1:] == p[:-1], axis=1)):
            raise IKError("positions: two consecutive joints coincide; the bone has no direction")
        tw = np.zeros(n) if twist is None else np.array(np.broadcast_to(np.asarray(twist, dtype=float), (n,)))
        b = _I3 if base is None else np.ascontiguousarray(base, dtype=float)
        return fabrik.rotations_one(np.ascontiguousarray(p), tw, b, self._frames, self._refs, self._dirs)

    def joint_motors(
        self,
        positions: ArrayLike,
        twist: ArrayLike | None = None,
        *,
        base: ArrayLike | None = None,
        rotations: np.ndarray | None = None,
    ) -> Motor:
        """Joint motors of posed positions: posed frame i × inverse rest frame i.

        Each has rotation ``D_i`` and translation ``p_i − D_i p⁰_i``, so it maps rest joint i
        exactly onto posed joint i and is exactly the identity at the rest pose.

        Parameters
        ----------
        positions : (..., n+1, 3) array_like
            Posed joints (a batch, e.g. :func:`ik.solve_batch`'s positions, works too).
        twist : (..., n) array_like, optional
            Joint twists (radians).
        base : (..., 3, 3) array_like, optional
            Rotation of joint 0's parent.
        rotations : (..., n+1, 3, 3) ndarray, optional
            Precomputed :meth:`rotations` of these positions.

        Returns
        -------
        rigkit.Motor
            Shape (..., n+1); the last entry is the end effector's.

        Examples
        --------
        >>> chain = Chain([[0.0, 0, 0], [0, 1, 0], [0, 2, 0]])
        >>> bool(chain.joint_motors(chain.positions).approx_equal(Motor.identity(3)).all())
        True
        """
        p = np.asarray(positions, dtype=float)
        rot = self.rotations(p, twist, base=base) if rotations is None else rotations
        return Motor.from_matrix(rigid_matrix(rot, p - np.einsum("...ij,...j->...i", rot, self._rest)))

    def frames_as_motors(self, positions: ArrayLike, rotations: np.ndarray) -> Motor:
        """Posed joint frames as motors: rotation ``D_i F⁰_i``, translation ``p_i``.

        Parameters
        ----------
        positions : (..., n+1, 3) array_like
            Posed joints.
        rotations : (..., n+1, 3, 3) ndarray
            Their :meth:`rotations`.

        Returns
        -------
        rigkit.Motor
            Shape (..., n+1).

        Examples
        --------
        >>> chain = Chain([[0.0, 0, 0], [0, 1, 0]])
        >>> m = chain.frames_as_motors(chain.positions, chain.rotations(chain.positions))
        >>> np.allclose(m.as_matrix()[:, :3, :3], chain.frames)
        True
        """
        return Motor.from_matrix(rigid_matrix(rotations @ self._frames, positions))

    # ------------------------------------------------------------------ passes
    def backward_pass(self, positions: ArrayLike, target: ArrayLike, rotations: np.ndarray | None = None) -> np.ndarray:
        """One FABRIK backward pass (used by :class:`ik.Tree`).

        The end effector goes on ``target``, then each joint toward its old position at its
        bone's length.

        Parameters
        ----------
        positions : (n+1, 3) array_like
            The current pose.
        target : (3,) array_like
            Where the end effector goes.
        rotations : (n, 3, 3) array_like, optional
            The bone rotations of the last :meth:`forward_pass`; with them a chain whose joints
            beyond the root limit the bone direction honours those limits in reverse.

        Returns
        -------
        (n+1, 3) ndarray
            The new pose (the root is generally moved off its pin).

        Examples
        --------
        >>> chain = Chain([[0.0, 0, 0], [0, 1, 0], [0, 2, 0]])
        >>> chain.backward_pass(chain.positions, [0.0, 3.0, 0.0]).tolist()
        [[0.0, 1.0, 0.0], [0.0, 2.0, 0.0], [0.0, 3.0, 0.0]]
        """
        end = np.array(target, dtype=float)
        points = np.array(positions, dtype=float)
        if self._reverse_limits and rotations is not None:
            rots = np.ascontiguousarray(rotations, dtype=float)
            kind, params, _, _ = self._limits
            fabrik.backward_limited(
                points, end, rots, self._frames, self._axes, self._refs, self._lengths, kind, params
            )
        else:
            fabrik.backward(points, end, self._lengths, self._dirs)
        return points

    def forward_pass(
        self, positions: ArrayLike, root: ArrayLike, twist: ArrayLike | None = None, base: ArrayLike | None = None
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
        """One FABRIK forward pass (used by :class:`ik.Tree`).

        The root goes on ``root``, then each joint toward its old position, each bone projected
        onto its joint's limits.

        Parameters
        ----------
        positions : (n+1, 3) array_like
            The current pose.
        root : (3,) array_like
            Where joint 0 goes.
        twist : (n,) array_like, optional
            Current joint twists (radians); zero by default.
        base : (3, 3) array_like, optional
            Rotation of joint 0's parent; identity by default.

        Returns
        -------
        positions : (n+1, 3) ndarray
            The new pose; it satisfies every joint limit.
        twist : (n,) ndarray
            The joint twists after the pass.
        rotations : (n, 3, 3) ndarray or None
            The bone rotations (input for :meth:`backward_pass`); None for a free chain.

        Examples
        --------
        >>> chain = Chain([[0.0, 0, 0], [0, 1, 0], [0, 2, 0]])
        >>> p, tw, rots = chain.forward_pass([[0.0, 1, 0], [0, 2, 0], [0, 3, 0]], [0.0, 0.0, 0.0])
        >>> p.tolist(), rots is None
        ([[0.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 2.0, 0.0]], True)
        """
        start = np.array(root, dtype=float)
        tw = np.zeros(self.n_bones) if twist is None else np.array(twist, dtype=float)
        points = np.array(positions, dtype=float)
        if self._free:
            fabrik.forward(points, start, self._lengths, self._dirs)
            return points, tw, None
        rots = np.empty((self.n_bones, 3, 3))
        b = _I3 if base is None else np.ascontiguousarray(base, dtype=float)
        self._forward_limited(points, start, tw, b, rots)
        return points, tw, rots

    # ------------------------------------------------------------------ solve
    def solve(
        self,
        target: ArrayLike,
        *,
        tolerance: float | None = None,
        max_iterations: int = 100,
        initial: IKResult | ArrayLike | None = None,
        root: ArrayLike | None = None,
        fixed_root: bool = True,
        pole: ArrayLike | None = None,
        pole_angle: float = 0.0,
        base: ArrayLike | None = None,
        stretch: float = 1.0,
    ) -> IKResult:
        """Pose the chain so that its end effector reaches ``target``.

        An unreachable target gives the chain stretched straight toward it (as far as the joint
        limits allow). The returned pose always keeps the bone lengths (times the result's
        ``scale``, see ``stretch``) and satisfies every joint limit.

        Parameters
        ----------
        target : (3,) array_like
            Where the end effector should go.
        tolerance : float, optional
            End-effector distance counted as reached; default 1e-6 × :attr:`length`.
        max_iterations : int, optional
            FABRIK iterations at most.
        initial : IKResult or (n+1, 3) array_like, optional
            Starting pose: a previous result (a warm start; its twists are kept) or positions;
            default the rest pose. It is moved rigidly onto the root.
        root : (3,) array_like, optional
            Where the root is pinned; default the rest root.
        fixed_root : bool, optional
            ``False`` lets the root be dragged.
        pole : (3,) array_like, optional
            The chain bends toward this point: each iteration turns its inner joints about the
            root → end-effector line so that their mean offset from it points there, and the
            answer is turned so once more when its limits and reach allow. The swivel is then
            the pole's, whatever the start (a warm start included).
        pole_angle : float, optional
            Radians about that line (right-handed, seen along root → end) from the pole to the
            bend; 0 (default) bends toward the pole. :meth:`bend_angle` of a pose gives the
            angle that keeps it, e.g. the rest pose of a limb whose pole is not in its bend.
        base : (3, 3) array_like, optional
            Rotation of joint 0's parent (used by :class:`ik.Tree`).
        stretch : float, optional
            The most the bone lengths may grow by (≥ 1): a target beyond reach (with the root
            fixed) is solved on bones scaled by s = min(distance / length, stretch), as
            FABRIK on the rest chain for the target brought in toward the root by 1/s and
            the answer scaled back by s about the root (angles, limits and the pole are
            unchanged by a dilation about the root). 1.0, the default, is the rigid chain.

        Returns
        -------
        IKResult
            The pose, its error and iteration count.

        Examples
        --------
        >>> chain = Chain([[0.0, 0, 0], [0, 1, 0], [0, 2, 0], [0, 3, 0]])
        >>> r = chain.solve([1.0, 1.5, 0.5])
        >>> bool(r.reached), bool(r.error <= 1e-6 * chain.length)
        (True, True)
        >>> r2 = chain.solve([1.1, 1.5, 0.5], initial=r)  # warm start along a dragged path
        >>> bool(r2.reached)
        True
        >>> far = chain.solve([0.0, 4.5, 0.0], stretch=2.0)  # beyond reach: the bones stretch by 1.5
        >>> bool(far.reached), far.scale
        (True, 1.5)
        >>> knee = chain.solve([1.0, 2.0, 0.0], pole=[0.0, 1.0, 5.0])  # bends toward +z
        >>> bool(knee.positions[1:3, 2].mean() > 0.1)
        True
        """
        t = as_points(target, "target", (3,))
        if not (isinstance(pole_angle, (int, float)) and math.isfinite(pole_angle)):
            raise IKError(f"pole_angle: expected a finite number of radians, got {pole_angle!r}")
        if pole is None and pole_angle != 0.0:
            raise IKError("pole_angle is the bend's angle from a pole: give the pole too")
        if not (isinstance(stretch, (int, float)) and math.isfinite(stretch) and stretch >= 1.0):
            raise IKError(f"stretch: expected a number >= 1, got {stretch!r}")
        if isinstance(initial, IKResult) and initial.scale != 1.0:
            # a stretched warm start: its rigid shape (the bones at rest length about its root)
            q = np.asarray(initial.positions)
            initial = dataclasses.replace(initial, positions=q[0] + (q - q[0]) / initial.scale, scale=1.0)
        if stretch > 1.0 and fixed_root:
            r0 = self._rest[0] if root is None else as_points(root, "root", (3,))
            s = min(float(np.linalg.norm(t - r0)) / self._length, float(stretch))
            if s > 1.0:
                return self._solve_scaled(s, r0, t, tolerance, max_iterations, initial, pole, pole_angle, base)
        tol = self._length * 1e-6 if tolerance is None else positive(tolerance, "tolerance")
        iters = count(max_iterations, "max_iterations")
        r = self._rest[0] if root is None else as_points(root, "root", (3,))
        pole_pt = None if pole is None else as_points(pole, "pole", (3,))
        base_rot = None if base is None else as_rotation_matrices(np.asarray(base)[None], 1, "base")[0]
        n = self.n_bones
        if initial is None:
            start, twist = self._rest, np.zeros(n)
        elif isinstance(initial, IKResult):
            if initial.positions.shape != (n + 1, 3):
                raise IKError(
                    f"initial: a result for a chain of {len(initial.positions)} joints, this chain has {n + 1}"
                )
            start, twist = initial.positions, np.array(initial.twist, dtype=float)
        else:
            start, twist = as_points(initial, "initial", (n + 1, 3)), np.zeros(n)
        start = start + (r - start[0])  # a new array: the solvers work on it in place

        if self._free and pole_pt is None:
            return self._solve_free(start, r, t, tol, iters, fixed_root, base_rot)
        return self._solve_constrained(start, r, t, tol, iters, fixed_root, pole_pt, float(pole_angle), base_rot, twist)

    def _solve_scaled(
        self,
        s: float,
        root: np.ndarray,
        t: np.ndarray,
        tolerance: float | None,
        max_iterations: int,
        initial: IKResult | ArrayLike | None,
        pole: ArrayLike | None,
        pole_angle: float,
        base: ArrayLike | None,
    ) -> IKResult:
        """:meth:`solve` on bones scaled by ``s``: the rigid solve in the space dilated by 1/s about the root."""
        tol = self._length * 1e-6 if tolerance is None else positive(tolerance, "tolerance")

        def shrink(x: ArrayLike) -> np.ndarray:
            return root + (np.asarray(x, dtype=float) - root) / s

        pole_s = None if pole is None else shrink(as_points(pole, "pole", (3,)))
        rigid = self.solve(
            shrink(t),
            tolerance=tol / s,
            max_iterations=max_iterations,
            initial=initial,
            root=root,
            pole=pole_s,
            pole_angle=pole_angle,
            base=base,
        )
        p = root + s * (np.asarray(rigid.positions) - root)
        p.setflags(write=False)
        err = float(np.linalg.norm(p[-1] - t))
        return dataclasses.replace(rigid, positions=p, error=err, reached=err <= tol, scale=s, _cache={})

    def _result(
        self, p: np.ndarray, t: np.ndarray, tol: float, it: int, twist: np.ndarray, base: np.ndarray | None = None
    ) -> IKResult:
        """The result owning ``p`` and ``twist`` (float64 arrays made by the solve, made read-only)."""
        p.setflags(write=False)
        twist.setflags(write=False)
        err = _distance(p[-1], t)
        return IKResult(self, p, err, it, err <= tol, twist, base)

    def _solve_free(
        self,
        start: np.ndarray,
        root: np.ndarray,
        t: np.ndarray,
        tol: float,
        iters: int,
        fixed_root: bool,
        base: np.ndarray | None,
    ) -> IKResult:
        # beyond reach, or so close to full reach that the straight chain is within
        # tolerance (FABRIK crawls near full extension)
        if fixed_root and _distance(root, t) >= self._length - tol:
            return self._result(self._straight(root, t), t, tol, 0, np.zeros(self.n_bones), base)
        points = start
        fabrik.forward(points, root, self._lengths, self._dirs)  # restore the bone lengths of `initial`
        if fixed_root:
            points = self._unstick(points, root, t, None, base)
        _, it = fabrik.iterate(points, root, t, self._lengths, self._dirs, tol, iters, fixed_root)
        return self._result(points, t, tol, it, np.zeros(self.n_bones), base)

    def _straight(self, root: np.ndarray, t: np.ndarray) -> np.ndarray:
        d, norm = unit(t - root)
        if norm == 0.0:
            d = self._dirs[0]
        return root + np.concatenate([[0.0], np.cumsum(self._lengths)])[:, None] * d

    def _unstick(
        self,
        p: np.ndarray,
        root: np.ndarray,
        t: np.ndarray,
        pole: np.ndarray | None,
        base: np.ndarray | None,
        tol: float = 0.0,
        pole_angle: float = 0.0,
    ) -> np.ndarray:
        """Tilt a straight chain whose target lies on its own line.

        FABRIK never leaves that line; the bones are tilted into a tent, kinked toward the pole,
        the first hinge's bend side or the root frame's reference axis, when the target is closer
        than full reach.
        """
        n = self.n_bones
        a = np.empty(3)
        if n < 2 or not fabrik.on_target_line(p, root, t, self._length, tol, a):
            return p
        base = np.eye(3) if base is None else base
        kink = n // 2
        w = None
        if pole is not None:
            w = pole - root - np.dot(pole - root, a) * a
            w = math.cos(pole_angle) * w + math.sin(pole_angle) * cross(a, w)  # the bend's side
        else:
            for k, c in enumerate(self._constraints):
                if isinstance(c, Hinge):
                    # positive hinge angles turn the child toward h × u0: kink away from it
                    lo, hi = c.limits
                    h = base @ self._frames[k] @ self._refs[k]
                    w = cross(a, h) * (1.0 if lo + hi >= 0 else -1.0)
                    kink = max(k, 1)
                    break
        if w is None or np.linalg.norm(w) < 1e-12:
            w = base @ self._frames[0] @ self._refs[0]
            w = w - np.dot(w, a) * a
        if np.linalg.norm(w) < 1e-12:
            w = perpendicular_axis(a)
        w = w / np.linalg.norm(w)
        along = np.sign(np.diff(p, axis=0) @ a)
        along[along == 0] = 1.0
        side = np.where(np.arange(n) < kink, 1.0, -1.0)
        dirs = (math.cos(fabrik.UNSTICK_TILT) * along)[:, None] * a + (math.sin(fabrik.UNSTICK_TILT) * side)[
            :, None
        ] * w
        return root + np.concatenate([[np.zeros(3)], np.cumsum(self._lengths[:, None] * dirs, axis=0)])

    # ------------------------------------------------------------------ constrained
    def _solve_constrained(
        self,
        start: np.ndarray,
        root: np.ndarray,
        t: np.ndarray,
        tol: float,
        iters: int,
        fixed_root: bool,
        pole: np.ndarray | None,
        pole_angle: float,
        base: np.ndarray | None,
        twist: np.ndarray,
    ) -> IKResult:
        base_m = _I3 if base is None else base
        # at or beyond full reach the straight chain is the answer, as far as the limits
        # allow: start from it (the forward pass bends it into the limits). With two bones or
        # more, not merely within tolerance of full reach: a limb nearly straight at rest (a
        # fox's front leg, at 99.94 %) aimed at its rest effector would lose the side its knee
        # bends to, and the limits and the pole would pick another one. One bone only aims.
        slack = tol if self.n_bones == 1 else 1e-12 * self._length
        if fixed_root and _distance(root, t) >= self._length - slack:
            start = self._straight(root, t)
        p, tw = start, twist
        rots = np.empty((self.n_bones, 3, 3))
        pole_pt = _NO_POLE if pole is None else pole
        line = np.empty(3)
        it = fabrik.solve_chain_limited(
            p, tw, root, t, fixed_root, pole_pt, pole_angle, base_m, rots, *self._pass_arrays, tol, iters,
            self._length, line,
        )  # fmt: skip
        if it < 0:  # straight on the target's line: tilt it, then solve (ik.fabrik.solve_chain_limited)
            p = self._unstick(p, root, t, pole, base, tol, pole_angle)
            self._forward_limited(p, root, tw, base_m, rots)
            it = fabrik.solve_limited(
                p, tw, root, t, fixed_root, pole_pt, pole_angle, base_m, rots, *self._pass_arrays, tol, iters
            )
        return self._result(p, t, tol, it, tw, base)

    def _forward_limited(
        self, p: np.ndarray, root: np.ndarray, tw: np.ndarray, base: np.ndarray, rots: np.ndarray
    ) -> None:
        fabrik.forward_limited(p, root, tw, base, rots, *self._pass_arrays)
