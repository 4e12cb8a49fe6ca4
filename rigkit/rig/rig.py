"""The rig: IK targets → FABRIK → B-spline fit of joint motors → mesh deformer, per chain.

Everything runs on the character's own skeleton. A :class:`Rig` joins the parts on one
character (each chain's binding is described in :mod:`rigkit.rig.binding`). One frame,
:meth:`Rig.pose`:

1. **Solve, parents first.** Chains are solved in skeleton order, so a chain below another
   (an arm below a spine) starts from where its parent put it. Each chain is solved in its
   rest space: the target is brought back by the inverse of G, the motion of the chain's root
   parent joint, and FABRIK (warm-started from a previous :class:`Pose` when given) poses the
   chain's rest joints; everything the chain computes is then carried by G. Chains that
   share joints (a spine and two arms starting at its end) are solved together as one tree
   (:mod:`rigkit.rig.groups`).
2. **The skeleton follows.** The solved chain joints are pinned to their posed transforms
   and every other joint follows by forward kinematics: fingers with the hand, the head and
   both arms with a spine.
3. **Fit.** Each chain's bone frames are fitted by K key motors in log space (first key held
   at the base frame, last at the tip frame).
4. **Deform.** Each vertex is the character's own linear-blend skinning under the posed
   skeleton for the part of its skin weight that is on no chain bone, plus, for each chain,
   the chain's motor deformer (spline path or harmonic skinning) times its share, the skin
   weight on that chain's bones. At rest every motion is the identity and the mesh is exact;
   the blend follows the skin weights, so nothing tears where a limb meets the body.

A rig holds no per-call state: :meth:`Rig.pose` depends only on its arguments (warm starts
come from the ``warm`` pose the caller passes), so one rig can pose from several threads.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import os
import threading
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike

from ik.chain import Chain, IKResult
from ik.tree import TreeResult
from rigkit import lazy
from rigkit.algebra import Motor, rigid_matrix
from rigkit.algebra import kernels as K
from rigkit.errors import RigError, did_you_mean
from rigkit.images import decode_image
from rigkit.model import Character
from rigkit.rig import frame
from rigkit.rig.bake import Frames, bake, export
from rigkit.rig.binding import ChainBinding, ChainDeformer
from rigkit.rig.groups import ChainGroup, chain_groups, group_of
from rigkit.rig.rotation_track import RotationTrack
from rigkit.rig.scripted import default_tracks
from rigkit.rig.spec import DEFORMERS, RigSpec, StretchSpec
from rigkit.rig.track import Track
from rigkit.rig.twist import TwistSpec, tangent_roll, turn_about, twist_angles, twist_rotations, unwrap_roll
from skins.bases import Basis
from skins.spline_path import SplinePathDeformer
from skins.stretch import cross_section_log_scale

if TYPE_CHECKING:
    from scipy.spatial.transform import Rotation

    from rigkit.gltf import ExportReport, load_character
    from rigkit.gltf.animation import Clip, clips
    from rigkit.gltf.container import read_document
    from rigkit.gltf.skinning import skin_points
else:  # imported at first use: a start-up from the cache calls none of it (rigkit.lazy)
    Rotation = lazy.attribute("scipy.spatial.transform", "Rotation")
    # glTF reading and skinning: the default rig's first frame reads no file
    load_character = lazy.attribute("rigkit.gltf", "load_character")
    clips = lazy.attribute("rigkit.gltf.animation", "clips")
    read_document = lazy.attribute("rigkit.gltf.container", "read_document")
    skin_points = lazy.attribute("rigkit.gltf.skinning", "skin_points")

#: points drawn along each chain's posed centre line
PATH_SAMPLES = 48
#: a joint motion farther than this from a rotation (|RᵀR − I|) carries a stretched chain's scale
_SCALED = 1e-9
#: the carrier of a chain whose root's parent never moves (compared by identity: no work)
_IDENTITY = Motor.identity()
#: the chain parameters of a path's root and tip, where its twist is given
_ENDS = np.array([0.0, 1.0])


@dataclass(frozen=True, eq=False)
class ChainPose:
    """One chain of a solved frame (world space).

    Examples
    --------
    >>> from rigkit.shapes import skinned_tentacle
    >>> rig = Rig(skinned_tentacle(), RigSpec.single(root="t0", tip="t6", keys=4))
    >>> pose = rig.pose(rig.rest_target + [-0.3, 0.3, 0.0])
    >>> c = pose.chains[0]
    >>> c.name, c.points.shape, c.key_logs.shape, c.path.shape
    ('chain', (7, 3), (4, 6), (48, 3))
    >>> bool(c.reached), c.error < 1e-3
    (True, True)
    """

    name: str
    points: np.ndarray  #: (n+1, 3) solved IK points (joints, then the end site)
    target: np.ndarray  #: (3,) the IK target
    error: float  #: effector distance to the target
    reached: bool  #: whether the error is within the tolerance
    key_logs: np.ndarray  #: (K, 6) fitted keys X_j, relative to the chain's base (rest space)
    key_motors: Motor  #: (K,) each key's motion from rest (world)
    carrier: Motor  #: the motion G of the chain's root parent joint (identity: none)
    path: np.ndarray  #: (S, 3) the posed centre line
    fit_residual: float  #: max log residual of the key-motor fit
    ik: IKResult  #: the rest-space IK result (warm start for the next frame)
    tree: TreeResult | None = None  #: the solve of the chain's group (chains sharing joints; warm start)
    twist: np.ndarray | None = None  #: (2,) the path's twist at its root and tip, radians (rigkit.rig.twist)
    roll: float = 0.0  #: the twist target's roll, radians, unwrapped over frames
    scale: float = 1.0  #: the stretch of the chain's bones (1.0: rigid; see ChainSpec.stretch)
    #: (K, 2) the keys' log scales across and along a stretched chain, None when rigid
    scale_logs: np.ndarray | None = None


@dataclass(frozen=True, eq=False)
class Pose:
    """One solved and deformed frame of a rig.

    ``chains`` holds one :class:`ChainPose` per chain, in the rig's order; the single-chain
    attributes (``joints``, ``target``, ``key_motors`` …) are the first chain's, ``error``
    and ``fit_residual`` the largest over the chains.

    Examples
    --------
    >>> from rigkit.shapes import skinned_tentacle
    >>> rig = Rig(skinned_tentacle(), RigSpec.single(root="t0", tip="t6", keys=4))
    >>> pose = rig.pose(rig.rest_target + [-0.3, 0.3, 0.0])
    >>> pose.positions.shape, pose.normals.shape, pose.skeleton.shape
    ((768, 3), (768, 3), (8, 4, 4))
    >>> [c.name for c in pose.chains]
    ['chain']
    """

    positions: np.ndarray  #: (V, 3) deformed vertices (whole mesh)
    normals: np.ndarray  #: (V, 3) unit normals
    chains: tuple[ChainPose, ...]
    skeleton: np.ndarray | None  #: (J, 4, 4) posed world transforms of every joint

    def chain(self, name: str) -> ChainPose:
        """The chain called ``name``.

        Parameters
        ----------
        name : str
            A chain's name.

        Returns
        -------
        ChainPose
            That chain's part of the frame.

        Raises
        ------
        RigError
            If the rig has no chain of that name.

        Examples
        --------
        >>> from rigkit.shapes import skinned_tentacle
        >>> rig = Rig(skinned_tentacle(), RigSpec.single(root="t0", tip="t6", keys=4))
        >>> pose = rig.pose(rig.rest_target + [-0.3, 0.3, 0.0])
        >>> pose.chain("chain").points.shape
        (7, 3)
        """
        for c in self.chains:
            if c.name == name:
                return c
        names = [c.name for c in self.chains]
        raise RigError(f"no chain named {str(name)[:60]!r}{did_you_mean(name, names)} (chains: {', '.join(names)})")

    @property
    def joints(self) -> np.ndarray:
        """(n+1, 3) the first chain's solved IK points.

        Examples
        --------
        >>> from rigkit.shapes import skinned_tentacle
        >>> rig = Rig(skinned_tentacle(), RigSpec.single(root="t0", tip="t6", keys=4))
        >>> pose = rig.pose(rig.rest_target + [-0.3, 0.3, 0.0])
        >>> pose.joints.shape
        (7, 3)
        """
        return self.chains[0].points

    @property
    def target(self) -> np.ndarray:
        """(3,) the first chain's IK target.

        Examples
        --------
        >>> from rigkit.shapes import skinned_tentacle
        >>> rig = Rig(skinned_tentacle(), RigSpec.single(root="t0", tip="t6", keys=4))
        >>> pose = rig.pose(rig.rest_target + [-0.3, 0.3, 0.0])
        >>> pose.target.round(3).tolist()
        [1.7, 0.3, 0.0]
        """
        return self.chains[0].target

    @property
    def targets(self) -> dict[str, np.ndarray]:
        """Each chain's IK target, by chain name.

        Examples
        --------
        >>> from rigkit.shapes import skinned_tentacle
        >>> rig = Rig(skinned_tentacle(), RigSpec.single(root="t0", tip="t6", keys=4))
        >>> pose = rig.pose(rig.rest_target + [-0.3, 0.3, 0.0])
        >>> {k: v.round(3).tolist() for k, v in pose.targets.items()}
        {'chain': [1.7, 0.3, 0.0]}
        """
        return {c.name: c.target for c in self.chains}

    @property
    def key_motors(self) -> Motor:
        """(K,) the first chain's key motors (each key's motion from rest, world).

        Examples
        --------
        >>> from rigkit.shapes import skinned_tentacle
        >>> rig = Rig(skinned_tentacle(), RigSpec.single(root="t0", tip="t6", keys=4))
        >>> pose = rig.pose(rig.rest_target + [-0.3, 0.3, 0.0])
        >>> pose.key_motors.shape
        (4,)
        """
        return self.chains[0].key_motors

    @property
    def key_logs(self) -> np.ndarray:
        """(K, 6) the first chain's fitted key logs (rest space, relative to its base).

        Examples
        --------
        >>> from rigkit.shapes import skinned_tentacle
        >>> rig = Rig(skinned_tentacle(), RigSpec.single(root="t0", tip="t6", keys=4))
        >>> pose = rig.pose(rig.rest_target + [-0.3, 0.3, 0.0])
        >>> pose.key_logs.shape
        (4, 6)
        """
        return self.chains[0].key_logs

    @property
    def path(self) -> np.ndarray:
        """(S, 3) the first chain's posed centre line.

        Examples
        --------
        >>> from rigkit.shapes import skinned_tentacle
        >>> rig = Rig(skinned_tentacle(), RigSpec.single(root="t0", tip="t6", keys=4))
        >>> pose = rig.pose(rig.rest_target + [-0.3, 0.3, 0.0])
        >>> pose.path.shape
        (48, 3)
        """
        return self.chains[0].path

    @property
    def error(self) -> float:
        """The largest effector distance to its target over the chains.

        Examples
        --------
        >>> from rigkit.shapes import skinned_tentacle
        >>> rig = Rig(skinned_tentacle(), RigSpec.single(root="t0", tip="t6", keys=4))
        >>> pose = rig.pose(rig.rest_target + [-0.3, 0.3, 0.0])
        >>> 0.0 <= pose.error < 0.05
        True
        >>> rig.reset().error
        0.0
        """
        return max(c.error for c in self.chains)

    @property
    def reached(self) -> bool:
        """Whether every chain's effector is within the IK tolerance of its target.

        Examples
        --------
        >>> from rigkit.shapes import skinned_tentacle
        >>> rig = Rig(skinned_tentacle(), RigSpec.single(root="t0", tip="t6", keys=4))
        >>> rig.pose(rig.rest_target + [-0.3, 0.3, 0.0]).reached, rig.pose([0.0, 50.0, 0.0]).reached
        (True, False)
        """
        return all(c.reached for c in self.chains)

    @property
    def notes(self) -> tuple[str, ...]:
        """One warning per chain that missed its target (empty when every chain reached it).

        Examples
        --------
        >>> from rigkit.shapes import skinned_tentacle
        >>> rig = Rig(skinned_tentacle(), RigSpec.single(root="t0", tip="t6", keys=4))
        >>> rig.pose([0.0, 50.0, 0.0]).notes
        ("chain 'chain' missed its target by 48 (out of reach?)",)
        """
        return tuple(
            f"chain {c.name!r} missed its target by {c.error:.3g} (out of reach?)" for c in self.chains if not c.reached
        )

    def __repr__(self) -> str:
        chains = ", ".join(f"{c.name} error {c.error:.3g}{'' if c.reached else ' MISSED'}" for c in self.chains)
        return f"Pose({len(self.positions):,} vertices; {chains})"

    @property
    def fit_residual(self) -> float:
        """The largest key-motor fit residual over the chains.

        Examples
        --------
        >>> from rigkit.shapes import skinned_tentacle
        >>> rig = Rig(skinned_tentacle(), RigSpec.single(root="t0", tip="t6", keys=4))
        >>> pose = rig.pose(rig.rest_target + [-0.3, 0.3, 0.0])
        >>> bool(pose.fit_residual > 0.0), rig.reset().fit_residual < 1e-9
        (True, True)
        """
        return max(c.fit_residual for c in self.chains)


class _Blend:
    """The skinning half of a frame.

    It holds, per affected vertex, its weights ω on the skeleton's joints (the skin weight on
    no chain bone, in the character's k-influence layout).
    """

    def __init__(self, character: Character, bindings: tuple[ChainBinding, ...]):
        V = character.n_vertices
        sk = character.skeleton
        if sk is not None and character.joints is not None and character.weights is not None:
            idx = np.asarray(character.joints, dtype=np.int64)
            w = np.array(character.weights, dtype=np.float64)
        else:  # no skeleton: one pseudo-joint that never moves (the rest position)
            idx = np.zeros((V, 1), dtype=np.int64)
            w = np.ones((V, 1))
        moved = np.zeros(len(sk) if sk is not None else 1, dtype=bool)
        taken = np.zeros(V)
        for b in bindings:
            if b.joint_ids is not None and sk is not None:
                for j in b.joint_ids:
                    moved[j] = True
                    moved[sk.descendants(j)] = True
            if b.spec.region == "skin":
                on_bones = np.isin(idx[b.region], np.asarray(b.bones))
                w[b.region] = np.where(on_bones, 0.0, w[b.region])
            else:  # an explicit region takes its share of the whole vertex
                w[b.region] *= (1.0 - b.share)[:, None]
            taken[b.region] += b.share
        if np.any(taken > 1.0 + 1e-9):
            raise RigError(
                f"{int(np.sum(taken > 1 + 1e-9))} vertices are moved by more than one chain's "
                "explicit region; make the regions disjoint"
            )
        on_moved = (moved[idx] & (w > 0)).any(axis=1) | (taken > 0)
        self.vertices = np.flatnonzero(on_moved)  #: (A,) vertices a pose can move
        self.idx = np.ascontiguousarray(idx[self.vertices])  #: (A, k)
        self.w = np.ascontiguousarray(w[self.vertices])  #: (A, k)
        self.rest = np.asarray(character.vertices, dtype=np.float64)[self.vertices]
        self.rest_normals = np.asarray(character.normals, dtype=np.float64)[self.vertices]
        self.moved = moved
        self.w_sum = self.w.sum(axis=1, keepdims=True)
        slot = np.full(V, -1, dtype=np.int64)
        slot[self.vertices] = np.arange(len(self.vertices))
        #: per chain, the rows of its region in the affected set
        self.rows = tuple(slot[b.region] for b in bindings)
        self.joint_start, self.joint_rows = frame.joint_rows(self.w, self.idx, len(moved))  #: rows by joint

    def apply(
        self, deltas: np.ndarray | None, changed: np.ndarray | None = None, needed: np.ndarray | None = None
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Σ_j ω_j D_j p and Σ_j ω_j R_j n (A, 3) for joint deltas (J, 4, 4), and the rows that moved.

        ``deltas`` None means the rest pose. ``changed`` (J,) marks the joints that left their
        rest this frame: only the vertices weighted on one of them are blended, the others keep
        ω-scaled rest values, on the rows ``needed`` (A,) marks (default all; the others are
        then unset, as the caller reads only the rows that moved or that it marked).
        """
        active: np.ndarray = np.zeros(len(self.rest), dtype=bool)
        if deltas is None:
            total = self.w_sum
            return total * self.rest, total * self.rest_normals, active
        p, n = np.empty_like(self.rest), np.empty_like(self.rest_normals)
        moved = np.ones(len(deltas), dtype=bool) if changed is None else changed
        frame.blend(
            self.w,
            self.idx,
            self.w_sum,
            self.rest,
            self.rest_normals,
            np.ascontiguousarray(deltas),
            moved,
            np.ones(len(self.rest), dtype=bool) if needed is None else needed,
            p,
            n,
            active,
            self.joint_start,
            self.joint_rows,
        )
        return p, n, active


def nearest_candidate(
    candidates: Sequence[IKResult], previous: IKResult, target: np.ndarray, tolerance: float
) -> IKResult:
    """The solution a frame keeps so that a bake never jumps: the best one the target's motion explains.

    A candidate is *explained* when no point moved from the previous frame's by more than
    twice the target's step plus the tolerance plus a quarter of the previous frame's error
    (:func:`is_explained`); of those the one with the smallest error wins (the first on a
    tie). When none is, the previous frame's solution is kept for this frame, with its
    error for ``target`` (a miss the bake reports), and the quarter of that error lets the
    chain catch up over the next frames: no frame jumps.

    Parameters
    ----------
    candidates : sequence of ik.IKResult
        Solutions for ``target`` (the warm-started solve first, then the one from rest …).
    previous : ik.IKResult
        The previous frame's solution (same chain, rest space).
    target : (3,) array
        This frame's target, in the chain's rest space.
    tolerance : float
        The IK tolerance (scene units).

    Returns
    -------
    ik.IKResult
        One of ``candidates``, or ``previous`` with its ``error`` and ``reached`` for ``target``.

    Examples
    --------
    >>> from ik import Chain
    >>> chain = Chain([[0.0, 0, 0], [0, 1, 0], [0, 2, 0]])
    >>> elbow_up = chain.solve([1.0, 1.0, 0.0], initial=[[0, 0, 0], [0, 1, 0], [1, 1, 0]])
    >>> near = chain.solve([1.0, 1.05, 0.0], initial=elbow_up)
    >>> far = chain.solve([1.0, 1.05, 0.0], initial=[[0, 0, 0], [1, 0, 0], [1, 1, 0]])  # elbow down
    >>> nearest_candidate([far, near], elbow_up, np.array([1.0, 1.05, 0.0]), 1e-3) is near
    True
    >>> kept = nearest_candidate([far], elbow_up, np.array([1.0, 1.05, 0.0]), 1e-3)  # only a jump on offer
    >>> kept.positions is elbow_up.positions, round(kept.error, 6), kept.reached
    (True, 0.05, False)
    """
    target = np.asarray(target, dtype=np.float64)
    explained = [c for c in candidates if is_explained(c, previous, target, tolerance)]
    if explained:
        return min(explained, key=lambda c: c.error)
    need = float(np.linalg.norm(previous.positions[-1] - target))
    return dataclasses.replace(previous, error=need, reached=need <= tolerance, iterations=0)


#: the share of its miss a chain held back by :func:`nearest_candidate` makes up per frame
CATCH_UP = 0.25
#: how many times a group is solved again so that a carried target follows a carrier the
#: group itself moves (a chain below another of the group)
CARRY_PASSES = 4


def is_explained(result: IKResult, previous: IKResult, target: np.ndarray, tolerance: float) -> bool:
    """Whether the target's motion explains how far ``result``'s points moved from ``previous``'s.

    The target's step is taken as how much further ``target`` is from the previous effector
    than the previous error (at most the real step, by the triangle inequality); no point may
    move more than 4 step + tolerance + previous error / 4.

    Examples
    --------
    >>> from ik import Chain
    >>> chain = Chain([[0.0, 0, 0], [0, 1, 0], [0, 2, 0]])
    >>> up, bent = chain.solve([0.0, 2.0, 0.0]), chain.solve([0.0, 1.0, 1.0])
    >>> is_explained(bent, up, np.array([0.0, 1.0, 1.0]), 1e-3), is_explained(bent, up, np.array([0.0, 2.0, 0.1]), 1e-3)
    (True, False)
    """
    need = float(np.linalg.norm(np.asarray(previous.positions[-1]) - target))
    step = max(need - previous.error, 0.0)  # how much further the target is: at most its own step
    moved = float(np.max(np.linalg.norm(np.asarray(result.positions) - np.asarray(previous.positions), axis=1)))
    # four times the step (an inner joint may swing further than the effector), the tolerance,
    # and a quarter of the previous miss, so that a chain held back catches up over a few frames
    return moved <= 4.0 * step + tolerance + CATCH_UP * previous.error


class Rig:
    """A posable rig of one or more IK chains on a character.

    Build one with :meth:`from_spec` (a :class:`~rigkit.rig.spec.RigSpec`), :meth:`from_file`
    (a character file and a rig file) or :func:`rigkit.rig.default_rig`. ``rig.pose(targets)``
    solves and deforms one frame; :func:`rigkit.rig.bake.bake` (``rig.bake``) poses every
    frame of the chains' tracks; ``rig.export(path, frames)`` writes an animated glTF.

    Parameters
    ----------
    character : Character
        The character to rig.
    spec : RigSpec
        Its chains and settings.
    clips : sequence of Clip, optional
        The character's animation clips (:func:`rigkit.gltf.animation.clips`), which the
        spec's ``base`` clips name; :meth:`from_file` reads them from the character's file.

    Examples
    --------
    >>> import rigkit
    >>> rig = rigkit.default_rig(detail=0.3)
    >>> rig.chain_names[:2]
    ('tail', 'neck')
    >>> pose = rig.pose({"tail": rig.rest_targets["tail"] + [0.0, 0.1, 0.0]})
    >>> pose.positions.shape == rig.rest_positions.shape
    True
    """

    deformers = DEFORMERS

    def __init__(self, character: Character, spec: RigSpec, *, clips: Sequence[Clip] = ()):
        self.character = character
        self.spec = spec
        self.clips = tuple(clips)
        built = tuple(ChainBinding.build(character, c, spec) for c in spec.chains)
        self.bindings: tuple[ChainBinding, ...] = built
        #: chains that share joints, each group solved as one tree (see rigkit.rig.groups)
        self.groups: tuple[ChainGroup, ...] = chain_groups(character, built)
        self._group_of = {k: g for g in self.groups for k in g.members}
        for k in self._group_of:
            if (tw := built[k].spec.twist) is not None and tw.active:
                raise RigError(
                    f"{spec.source or 'rig'}: chain {built[k].name!r}: twist is not supported yet on a chain "
                    "that shares joints with another chain"
                )
            if built[k].spec.stretch is not None:
                raise RigError(
                    f"{spec.source or 'rig'}: chain {built[k].name!r}: stretch is not supported yet on chains "
                    "that share joints with another chain"
                )
        #: per chain, whether its rig-file track is ``space = "carried"``: its targets are in the
        #: chain's rest space and move with its carrier (what :meth:`pose_frame`'s ``carried`` takes)
        self.carried: tuple[bool, ...] = tuple(
            b.spec.track is not None and b.spec.track.space == "carried" for b in built
        )
        #: each chain's stretch settings as used now (the preview toggles them; see set_stretch)
        self._stretch: dict[str, StretchSpec | None] = {b.name: b.spec.stretch for b in built}
        self._active: dict[frozenset[int], ChainGroup | None] = {}  # trees of a group's targeted chains
        sk = character.skeleton
        depth = [0 if b.joint_ids is None or sk is None else _depth(sk.parents, b.joint_ids[0]) for b in built]
        #: chain indices in solve order (parents first; ties keep the rig's order)
        self._order = tuple(sorted(range(len(built)), key=lambda i: depth[i]))
        self._blend = _Blend(character, built)
        self._rest = np.asarray(character.vertices, dtype=np.float64)
        self._rest_normals = np.asarray(character.normals, dtype=np.float64)
        if sk is not None:
            self._rest_world = np.asarray(sk.rest_world)
            self._rest_world_inv = np.linalg.inv(self._rest_world)
        self._path_u = np.linspace(0.0, 1.0, PATH_SAMPLES)
        #: each chain's rest centre line at the path samples, its spline weights, and the line
        #: bound to the rest path (S⁰(u)⁻¹ applied), so a posed path is one exp and one apply
        self._rest_lines = {b.name: _centre_line(b, self._path_u) for b in built}
        self._path_w = {b.name: b.basis(self._path_u) for b in built}
        self._path_bound = {
            b.name: (b.base * Motor.exp(self._path_w[b.name] @ b.rest_fit.key_logs))
            .inv()
            .apply(self._rest_lines[b.name])
            for b in built
        }
        #: each chain's base frame B (1, 8) and inverse rest keys (K, 8), as motor components
        self._key_rows = {b.name: (b.base.as_array().reshape(1, 8), K.reverse(b.rest_keys.as_array())) for b in built}
        #: each chain's rest pose as an IK result (the warm start of a chain at rest)
        self._rest_results = {b.name: b.chain.solve(b.rest_effector) for b in built}
        #: each chain at rest with nothing moving its root (shared by every frame that leaves it there)
        self._rest_poses = {b.name: self._rest_pose(b, b.rest_effector, _IDENTITY) for b in built}
        for rest in self._rest_poses.values():
            rest.points.setflags(write=False)
            rest.path.setflags(write=False)
            rest.target.setflags(write=False)
        self._deformer_override: str | None = None
        self._deformers: dict[tuple[int, str], ChainDeformer] = {}
        #: (chain, deformer) → the last shape of that chain at rest under a twist (see _deform_chain)
        self._twisted_rest: dict[tuple[int, str], tuple[bytes, np.ndarray, np.ndarray]] = {}
        #: chain → its joints' last world transforms at rest under a twist (see _chain_world)
        self._twisted_world: dict[str, tuple[bytes, dict[int, np.ndarray]]] = {}
        #: chain → the roll of its tip at rest (tangent_roll; None: undefined), see _twist
        self._rest_rolls: dict[str, float | None] = {}
        self._lock = threading.Lock()  # guards the lazily built caches (deformers, trees) only
        self._bases, self._base_owner = self._plan_bases()
        self._warm()

    def _warm(self) -> None:
        """Pose one frame with every chain just off its rest target, and forget it.

        The frame's compiled kernels (FABRIK, the fit, the deformers, the blend) are loaded
        from numba's cache (or compiled, once per install) here, when the rig is built, and
        never inside the first interactive frame; the chains' deformers get built too.
        """
        nudge = np.full(3, 1e-3 / np.sqrt(3.0))
        rest = self.rest_targets
        self.pose({b.name: rest[b.name] + nudge * b.chain.length for b in self.bindings})

    # ------------------------------------------------------------------ construction
    @classmethod
    def from_spec(cls, character: Character, spec: RigSpec) -> Rig:
        """A rig of ``spec``'s chains on ``character``.

        Parameters
        ----------
        character : Character
            The character to rig.
        spec : RigSpec
            Its chains and settings.

        Returns
        -------
        Rig
            The rig.

        Examples
        --------
        >>> from rigkit.shapes import skinned_tentacle
        >>> rig = Rig.from_spec(skinned_tentacle(), RigSpec.single(root="t0", tip="t6", keys=4))
        >>> rig.chain_names
        ('chain',)
        """
        return cls(character, spec)

    @classmethod
    def from_file(cls, character_path: str | os.PathLike | None, rig_path: str | os.PathLike) -> Rig:
        """A rig from a rig file; ``character_path`` overrides the file's ``character``.

        Parameters
        ----------
        character_path : str or os.PathLike or None
            The character file (glTF); None: the rig file's ``character``.
        rig_path : str or os.PathLike
            The rig file (TOML).

        Returns
        -------
        Rig
            The rig of the file's chains on the character.

        Examples
        --------
        >>> from rigkit.shapes import skinned_tentacle
        >>> import os, tempfile
        >>> from rigkit.gltf import save_character
        >>> folder = tempfile.mkdtemp()
        >>> _ = save_character(os.path.join(folder, "tentacle.glb"), skinned_tentacle())
        >>> spec = RigSpec.single(root="t0", tip="t6", keys=4, character="tentacle.glb")
        >>> spec.save(os.path.join(folder, "tentacle.rig.toml"))
        >>> Rig.from_file(None, os.path.join(folder, "tentacle.rig.toml")).chain_names
        ('chain',)
        """
        spec = RigSpec.load(rig_path)
        path = character_path if character_path is not None else spec.resolve_character()
        if path is None:
            raise RigError(f"{rig_path}: no character given (pass FILE or set 'character' in the rig file)")
        return cls.for_file(path, spec)

    @classmethod
    def for_file(cls, character_path: str | os.PathLike, spec: RigSpec) -> Rig:
        """A rig of ``spec`` on the character file at ``character_path``, with its clips when ``spec`` uses them.

        Parameters
        ----------
        character_path : str or os.PathLike
            The ``.glb`` or ``.gltf`` character.
        spec : RigSpec
            The rig.

        Returns
        -------
        Rig
            The rig; the character's animation clips are read only when a track names a base clip.

        Examples
        --------
        >>> import os, tempfile
        >>> from rigkit.gltf import save_character
        >>> from rigkit.shapes import skinned_tentacle
        >>> path = os.path.join(tempfile.mkdtemp(), "t.glb")
        >>> _ = save_character(path, skinned_tentacle())
        >>> Rig.for_file(path, RigSpec.single(root="t0", tip="t6", keys=4)).chain_names
        ('chain',)
        """
        uses_clips = any(spec.base_of(c)[0] is not None for c in spec.chains)
        character = load_character(character_path)
        return cls(character, spec, clips=clips(read_document(character_path)) if uses_clips else ())

    def __repr__(self) -> str:
        c = self.character
        return (
            f"Rig({c.name!r}: {c.n_vertices:,} vertices, {len(self.bindings)} chain(s) {self.describe_chain()}; "
            f"{self.deformer} deformer)"
        )

    def describe_chain(self) -> str:
        """The chains as the user named them.

        Returns
        -------
        str
            Each chain's name, root and tip, comma-separated.

        Examples
        --------
        >>> from rigkit.shapes import skinned_tentacle
        >>> rig = Rig(skinned_tentacle(), RigSpec.single(root="t0", tip="t6", keys=4))
        >>> rig.describe_chain()
        "'chain' ('t0' → 't6')"
        """
        return ", ".join(b.describe() for b in self.bindings)

    def with_tracks(self, spec: RigSpec) -> Rig:
        """A rig sharing this one's built chains, with the tracks, base clips and bake settings of ``spec``.

        Binding chains to a character (regions, fields, factorizations) does not depend on
        the tracks, so rig files that differ only in their tracks and ``[bake]`` settings can
        share one built rig: the copy shares this rig's chains and deformer caches and bakes
        exactly as a rig built from ``spec`` would.

        Parameters
        ----------
        spec : RigSpec
            A spec whose chains equal this rig's but for their tracks.

        Returns
        -------
        Rig
            A new rig sharing this one's built state.

        Raises
        ------
        RigError
            If ``spec``'s chains differ from this rig's in anything but their tracks.

        Examples
        --------
        >>> from rigkit.shapes import skinned_tentacle
        >>> rig = Rig(skinned_tentacle(), RigSpec.single(root="t0", tip="t6", keys=4))
        >>> rig.with_tracks(rig.spec.with_(fps=12.0)).spec.fps
        12.0
        """
        if not isinstance(spec, RigSpec):
            raise RigError(f"spec must be a RigSpec, got {type(spec).__name__}")
        untracked = [dataclasses.replace(c, track=None) for c in spec.chains]
        if untracked != [dataclasses.replace(c, track=None) for c in self.spec.chains]:
            raise RigError(f"{spec.source or 'spec'}: its chains differ from the rig's (only the tracks may)")
        copy = object.__new__(Rig)
        copy.__dict__.update(self.__dict__)
        copy.spec = spec
        # the bindings keep their built state; their chain specs (tracks, rotations) are spec's
        copy.bindings = tuple(dataclasses.replace(b, spec=c) for b, c in zip(self.bindings, spec.chains, strict=True))
        copy._bases, copy._base_owner = copy._plan_bases()  # per-chain base clips live in the tracks
        return copy

    # ------------------------------------------------------------------ properties
    @property
    def chain_names(self) -> tuple[str, ...]:
        """The chains' names, in the rig's order.

        Examples
        --------
        >>> from rigkit.shapes import skinned_tentacle
        >>> rig = Rig(skinned_tentacle(), RigSpec.single(root="t0", tip="t6", keys=4))
        >>> rig.chain_names
        ('chain',)
        """
        return tuple(b.name for b in self.bindings)

    def binding(self, name: str) -> ChainBinding:
        """The binding of the chain called ``name``.

        Parameters
        ----------
        name : str
            A chain's name.

        Returns
        -------
        ChainBinding
            That chain bound to the character.

        Examples
        --------
        >>> from rigkit.shapes import skinned_tentacle
        >>> rig = Rig(skinned_tentacle(), RigSpec.single(root="t0", tip="t6", keys=4))
        >>> rig.binding("chain").n_keys
        4
        """
        for b in self.bindings:
            if b.name == name:
                return b
        raise RigError(
            f"no chain named {str(name)[:60]!r}{did_you_mean(name, self.chain_names)} "
            f"(chains: {', '.join(self.chain_names)})"
        )

    @property
    def chain(self) -> Chain:
        """The first chain's FABRIK chain (rest space).

        Examples
        --------
        >>> from rigkit.shapes import skinned_tentacle
        >>> rig = Rig(skinned_tentacle(), RigSpec.single(root="t0", tip="t6", keys=4))
        >>> rig.chain.n_bones, rig.chain.length
        (6, 2.0)
        """
        return self.bindings[0].chain

    @property
    def faces(self) -> np.ndarray:
        """(F, 3) the character's triangles.

        Examples
        --------
        >>> from rigkit.shapes import skinned_tentacle
        >>> rig = Rig(skinned_tentacle(), RigSpec.single(root="t0", tip="t6", keys=4))
        >>> rig.faces.shape
        (1504, 3)
        """
        return self.character.faces

    @property
    def uvs(self) -> np.ndarray | None:
        """(V, 2) the character's texture coordinates, or None.

        Examples
        --------
        >>> from rigkit.shapes import skinned_tentacle
        >>> rig = Rig(skinned_tentacle(), RigSpec.single(root="t0", tip="t6", keys=4))
        >>> rig.uvs.shape
        (768, 2)
        """
        return self.character.uvs

    @property
    def rest_positions(self) -> np.ndarray:
        """(V, 3) the character's rest vertices.

        Examples
        --------
        >>> from rigkit.shapes import skinned_tentacle
        >>> rig = Rig(skinned_tentacle(), RigSpec.single(root="t0", tip="t6", keys=4))
        >>> rig.rest_positions.shape
        (768, 3)
        """
        return self._rest

    @property
    def rest_targets(self) -> dict[str, np.ndarray]:
        """Each chain's effector at rest (its tip joint or end site), world space.

        Examples
        --------
        >>> from rigkit.shapes import skinned_tentacle
        >>> rig = Rig(skinned_tentacle(), RigSpec.single(root="t0", tip="t6", keys=4))
        >>> {k: v.tolist() for k, v in rig.rest_targets.items()}
        {'chain': [2.0, 0.0, 0.0]}
        """
        return {b.name: b.rest_effector for b in self.bindings}

    @property
    def rest_target(self) -> np.ndarray:
        """The first chain's effector at rest.

        Examples
        --------
        >>> from rigkit.shapes import skinned_tentacle
        >>> rig = Rig(skinned_tentacle(), RigSpec.single(root="t0", tip="t6", keys=4))
        >>> rig.rest_target.tolist()
        [2.0, 0.0, 0.0]
        """
        return self.bindings[0].rest_effector

    @property
    def basis(self) -> Basis:
        """The first chain's key-motor basis (a clamped B-spline, :mod:`skins.bases`).

        Examples
        --------
        >>> from rigkit.shapes import skinned_tentacle
        >>> rig = Rig(skinned_tentacle(), RigSpec.single(root="t0", tip="t6", keys=4))
        >>> rig.basis.nodes.shape
        (4,)
        """
        return self.bindings[0].basis

    @property
    def key_parameters(self) -> np.ndarray:
        """(K,) the first chain's key parameters (the Greville abscissae of its basis).

        Examples
        --------
        >>> from rigkit.shapes import skinned_tentacle
        >>> rig = Rig(skinned_tentacle(), RigSpec.single(root="t0", tip="t6", keys=4))
        >>> rig.key_parameters.round(3).tolist()
        [0.0, 0.333, 0.667, 1.0]
        """
        return self.bindings[0].basis.nodes

    @property
    def region(self) -> np.ndarray:
        """Indices of the vertices any chain's deformer moves.

        Examples
        --------
        >>> from rigkit.shapes import skinned_tentacle
        >>> rig = Rig(skinned_tentacle(), RigSpec.single(root="t0", tip="t6", keys=4))
        >>> rig.region.shape
        (592,)
        """
        return np.unique(np.concatenate([b.region for b in self.bindings]))

    @property
    def moved_vertices(self) -> np.ndarray:
        """Indices of the vertices a pose can move (the others are exactly at rest).

        Examples
        --------
        >>> from rigkit.shapes import skinned_tentacle
        >>> rig = Rig(skinned_tentacle(), RigSpec.single(root="t0", tip="t6", keys=4))
        >>> rig.moved_vertices.shape
        (608,)
        """
        return self._blend.vertices.copy()

    @property
    def parameters(self) -> np.ndarray:
        """(V,) the first chain's parameter u of every vertex (0 off its region, 1 at its tip).

        Examples
        --------
        >>> from rigkit.shapes import skinned_tentacle
        >>> rig = Rig(skinned_tentacle(), RigSpec.single(root="t0", tip="t6", keys=4))
        >>> u = rig.parameters
        >>> u.shape, float(u.min()), float(u.max())
        ((768,), 0.0, 1.0)
        """
        return self.bindings[0].u_full(self.character.n_vertices)

    @property
    def texture(self) -> np.ndarray | None:
        """The base-colour texture as RGBA uint8 (H, W, 4), or None.

        Examples
        --------
        >>> from rigkit.shapes import skinned_tentacle
        >>> rig = Rig(skinned_tentacle(), RigSpec.single(root="t0", tip="t6", keys=4))
        >>> print(rig.texture)  # the tentacle has a colour, no texture
        None
        """
        mats = self.character.materials
        if not mats or mats[0].base_color_texture is None:
            return None
        return decode_image(mats[0].base_color_texture, where=f"material {mats[0].name!r} base color texture")

    @property
    def deformer(self) -> str:
        """The deformer every chain uses when one is set, else the first chain's.

        Examples
        --------
        >>> from rigkit.shapes import skinned_tentacle
        >>> rig = Rig(skinned_tentacle(), RigSpec.single(root="t0", tip="t6", keys=4))
        >>> rig.deformer
        'spline'
        >>> rig.set_deformer("harmonic")
        >>> rig.deformer
        'harmonic'
        """
        return self._deformer_override or self.bindings[0].spec.deformer

    def set_deformer(self, name: str) -> None:
        """Use ``name`` (``"spline"`` or ``"harmonic"``) for every chain from now on.

        Parameters
        ----------
        name : str
            A deformer's name (one of ``Rig.deformers``).

        Examples
        --------
        >>> from rigkit.shapes import skinned_tentacle
        >>> rig = Rig(skinned_tentacle(), RigSpec.single(root="t0", tip="t6", keys=4))
        >>> rig.set_deformer("harmonic")
        >>> rig.deformer_of(0)
        'harmonic'
        """
        if name not in self.deformers:
            raise RigError(f"unknown deformer {name!r} (choose from {', '.join(self.deformers)})")
        self._deformer_override = name

    def set_twist(self, name: str, twist: TwistSpec | None) -> None:
        """Give chain ``name`` the twist ``twist`` (None: none) from now on (the preview's key).

        Only the chain's spec changes: its binding's built state does not depend on the twist.

        Parameters
        ----------
        name : str
            A chain's name.
        twist : TwistSpec or None
            The chain's new twist.

        Raises
        ------
        RigError
            If the chain is unknown, shares joints with another chain, or the twist is unusable.

        Examples
        --------
        >>> from rigkit.shapes import skinned_tentacle
        >>> rig = Rig(skinned_tentacle(), RigSpec.single(root="t0", tip="t6", keys=4))
        >>> rig.set_twist("chain", TwistSpec(end=90.0))
        >>> rig.spec.chains[0].twist.end
        90.0
        """
        i = self.chain_names.index(self.binding(name).name)
        b = self.bindings[i]
        where = f"{self.spec.source or 'rig'}: chain {name!r}"
        if twist is not None:
            if not isinstance(twist, TwistSpec):
                raise RigError(f"{where}: twist must be a TwistSpec or None, got {type(twist).__name__}")
            twist.check(where)
            if twist.active and i in self._group_of:
                raise RigError(f"{where}: twist is not supported yet on a chain that shares joints with another chain")
        chain = dataclasses.replace(b.spec, twist=twist)
        chains = tuple(chain if k == i else c for k, c in enumerate(self.spec.chains))
        self.spec = dataclasses.replace(self.spec, chains=chains)
        self.bindings = tuple(dataclasses.replace(b, spec=chain) if k == i else c for k, c in enumerate(self.bindings))

    def stretch_of(self, name: str) -> StretchSpec | None:
        """The stretch settings chain ``name`` solves with now (None: rigid).

        Parameters
        ----------
        name : str
            A chain of the rig.

        Returns
        -------
        StretchSpec or None

        Examples
        --------
        >>> from rigkit.shapes import skinned_tentacle
        >>> rig = Rig(skinned_tentacle(), RigSpec.single(root="t0", tip="t6", keys=4))
        >>> rig.stretch_of("chain") is None
        True
        """
        self.binding(name)  # names the chain in the error
        return self._stretch[name]

    def set_stretch(self, name: str, stretch: StretchSpec | bool | None) -> None:
        """Turn chain ``name``'s stretch on or off for the poses after this call.

        On: a :class:`StretchSpec`, or True for the rig file's settings (else the defaults);
        off: None or False. A chain that shares joints with another chain cannot stretch yet
        (its tree is solved rigid): turning it on raises :class:`RigError`.

        Parameters
        ----------
        name : str
            A chain of the rig.
        stretch : StretchSpec, bool or None
            The settings, or on/off.

        Examples
        --------
        >>> from rigkit.shapes import skinned_tentacle
        >>> rig = Rig(skinned_tentacle(), RigSpec.single(root="t0", tip="t6", keys=4))
        >>> rig.set_stretch("chain", True)
        >>> rig.stretch_of("chain")
        StretchSpec(max=1.5, volume='preserve', bulge_max=2.0)
        >>> round(rig.pose(rig.rest_target * 1.3).chains[0].scale, 6)
        1.3
        """
        b = self.binding(name)
        if stretch is True:
            stretch = b.spec.stretch or StretchSpec()
        elif stretch is False:
            stretch = None
        if stretch is not None:
            if self._group_of.get(self.bindings.index(b)) is not None:
                raise RigError(f"chain {name!r}: stretch is not supported yet on chains that share joints")
            dataclasses.replace(b.spec, stretch=stretch).check(self.spec.source or "rig")
        self._stretch[name] = stretch

    def deformer_of(self, i: int) -> str:
        """The deformer chain i uses (its rig-file setting unless :meth:`set_deformer` chose one).

        Parameters
        ----------
        i : int
            The chain's index in the rig's order.

        Returns
        -------
        str
            The deformer's name.

        Examples
        --------
        >>> from rigkit.shapes import skinned_tentacle
        >>> rig = Rig(skinned_tentacle(), RigSpec.single(root="t0", tip="t6", keys=4))
        >>> rig.deformer_of(0)
        'spline'
        """
        return self._kind(i, None)

    def skeleton_weights(self) -> np.ndarray:
        """(V, J) the part of each vertex's skin weight that the character's own skinning keeps.

        That is the weight on no chain bone; a character without a skeleton gets (V, 1)
        weights of the rest position. With the chains' shares each row sums to one.

        Returns
        -------
        numpy.ndarray
            (V, J) weights on the skeleton's joints.

        Examples
        --------
        >>> from rigkit.shapes import skinned_tentacle
        >>> rig = Rig(skinned_tentacle(), RigSpec.single(root="t0", tip="t6", keys=4))
        >>> rig.skeleton_weights().shape
        (768, 8)
        """
        bl = self._blend
        V = self.character.n_vertices
        if self.character.skeleton is None:
            out = np.ones((V, 1))
            for b in self.bindings:
                out[b.region, 0] -= b.share
            return out
        out = self.character.dense_weights()
        out[bl.vertices] = 0.0
        np.add.at(out, (np.repeat(bl.vertices, bl.idx.shape[1]), bl.idx.ravel()), bl.w.ravel())
        return out

    def _kind(self, i: int, deformer: str | None) -> str:
        kind = deformer or self._deformer_override or self.bindings[i].spec.deformer
        if kind not in self.deformers:
            raise RigError(f"unknown deformer {kind!r} (choose from {', '.join(self.deformers)})")
        return kind

    def chain_deformer(self, i: int, kind: str) -> ChainDeformer:
        """Chain i's deformer of ``kind``, built on first use (harmonic weights are a solve).

        Parameters
        ----------
        i : int
            The chain's index in the rig's order.
        kind : str
            ``"spline"`` or ``"harmonic"``.

        Returns
        -------
        ChainDeformer
            The deformer (cached on the rig).

        Examples
        --------
        >>> from rigkit.shapes import skinned_tentacle
        >>> rig = Rig(skinned_tentacle(), RigSpec.single(root="t0", tip="t6", keys=4))
        >>> d = rig.chain_deformer(0, "spline")
        >>> d.kind, d is rig.chain_deformer(0, "spline")
        ('spline', True)
        """
        key = (i, kind)
        d = self._deformers.get(key)
        if d is None:
            with self._lock:
                d = self._deformers.get(key)
                if d is None:
                    d = ChainDeformer.build(self.bindings[i], self.character, kind)
                    self._deformers[key] = d
        return d

    def reset_deformers(self) -> None:
        """Return every deformer built so far to its state when it was built.

        The spline-path deformer refines its fast path's grid when a pose needs it and keeps
        the finer grid (:meth:`skins.spline_path.SplinePathDeformer.reset`), so without this a
        frame's rounding could depend on the frames posed before it. :func:`rigkit.rig.bake.bake`
        calls it first: a bake is the same, to the bit, on a new rig and on one that has
        posed other takes (``rigkit batch`` reuses one rig for every take of a character).

        Examples
        --------
        >>> import numpy as np
        >>> from rigkit.shapes import skinned_tentacle
        >>> rig = Rig(skinned_tentacle(), RigSpec.single(root="t0", tip="t6", keys=4))
        >>> track = Track([0.0, 0.3], [[2.0, 0.0, 0.0], [2.0, 0.4, 0.2]])
        >>> first = rig.bake(track, fps=10).positions
        >>> bool(np.array_equal(rig.bake(track, fps=10).positions, first))
        True
        """
        for d in list(self._deformers.values()):
            if isinstance(d.deformer, SplinePathDeformer):
                d.deformer.reset()
        with self._lock:
            self._twisted_rest.clear()
            self._twisted_world.clear()

    def fields(self) -> dict[str, np.ndarray]:
        """Scalar fields (V,) for heat maps, per chain.

        They are the harmonic field λ, the chain parameter u, the deformer's share of each
        vertex, and each key's harmonic weight.

        Returns
        -------
        dict of str to numpy.ndarray
            (V,) fields by name; a chain after the first prefixes its name (``"neck.lambda"``).

        Examples
        --------
        >>> from rigkit.shapes import skinned_tentacle
        >>> rig = Rig(skinned_tentacle(), RigSpec.single(root="t0", tip="t6", keys=4))
        >>> sorted(rig.fields())
        ['harmonic_0', 'harmonic_1', 'harmonic_2', 'harmonic_3', 'lambda', 'parameter', 'share']
        """
        V = self.character.n_vertices
        out: dict[str, np.ndarray] = {}
        for i, b in enumerate(self.bindings):
            pre = "" if i == 0 else f"{b.name}."
            out[pre + "lambda"] = np.nan_to_num(b.lam, nan=0.0)
            out[pre + "parameter"] = b.u_full(V)
            share = np.zeros(V)
            share[b.region] = b.share
            out[pre + "share"] = share
            if i == 0:
                w = self.chain_deformer(0, "harmonic").handle_weights
                assert w is not None
                for j in range(w.shape[1]):
                    out[f"harmonic_{j}"] = w[:, j]
        return out

    # ------------------------------------------------------------------ posing
    def _targets(self, targets: Any) -> tuple[list[np.ndarray | None], list[np.ndarray | None] | None]:
        """One world target per chain in the rig's order, and the tip rotations given with them.

        A chain not given has None; the rotations are None when none is given.
        """
        out: list[np.ndarray | None] = [None] * len(self.bindings)
        turns: list[np.ndarray | None] = [None] * len(self.bindings)
        if targets is None:
            return out, None
        items = targets.items() if isinstance(targets, Mapping) else [(self.bindings[0].name, targets)]
        names = self.chain_names
        for name, t in items:
            if name not in names:
                raise RigError(
                    f"targets: no chain named {str(name)[:60]!r}{did_you_mean(name, names)} "
                    f"(chains: {', '.join(names)})"
                )
            i = names.index(name)
            if isinstance(t, tuple) and len(t) == 2 and isinstance(t[1], Rotation):
                b = self.bindings[i]
                if b.joint_ids is None:
                    raise RigError(f"target of chain {name!r}: a rotation turns a skeleton joint; the chain has none")
                r = t[1]
                if not r.single:
                    raise RigError(f"target of chain {name!r}: expected one Rotation, got {len(r)}")
                turns[i] = r.as_matrix()
                t = t[0]
            out[i] = _point(t, f"target of chain {name!r}")
        return out, (turns if any(r is not None for r in turns) else None)

    def pose(
        self,
        targets: ArrayLike | Mapping[str, ArrayLike | tuple[ArrayLike, Rotation]] | None = None,
        *,
        warm: Pose | None = None,
        deformer: str | None = None,
        base: np.ndarray | None = None,
        carried: Iterable[str] = (),
    ) -> Pose:
        """Solve every chain for its target, pose the skeleton, fit and deform.

        Parameters
        ----------
        targets : ``{chain name: (3,)}`` world targets, or one (3,) target for the first
            chain; a chain not given keeps its rest pose relative to its parent joint (its
            target is its rest effector, carried by whatever moved the chain's root). A
            target may be a pair ``(point, rotation)``, ``rotation`` a single
            :class:`scipy.spatial.transform.Rotation`: the tip joint's world rotation (any
            ``orientation``; a chain with ``orientation = "track"`` given only a point holds
            its tip's rest orientation, as ``"hold"`` does).
        warm : a previous :class:`Pose` of this rig to start FABRIK from (smooth along a
            dragged path); default the rest pose.
        deformer : ``"spline"`` or ``"harmonic"`` for every chain this call.
        base : (J, 4, 4) a skeleton pose to start from, e.g. ``rig.base_pose(t)`` (see
            :meth:`pose_frame`); default the rest pose.
        carried : names of chains whose targets are in their rest space, moved with the
            chain's carrier (a ``space = "carried"`` track's targets; see :attr:`carried`).

        Returns
        -------
        Pose
            The solved and deformed frame.

        Examples
        --------
        >>> from rigkit.shapes import skinned_tentacle
        >>> rig = Rig(skinned_tentacle(), RigSpec.single(root="t0", tip="t6", keys=4))
        >>> pose = rig.pose({"chain": rig.rest_target + [-0.3, 0.3, 0.0]})
        >>> pose.positions.shape, bool(pose.chains[0].reached)
        ((768, 3), True)
        >>> again = rig.pose(rig.rest_target + [-0.3, 0.35, 0.0], warm=pose, deformer="harmonic")
        >>> bool(again.error < 1e-3)
        True
        >>> from scipy.spatial.transform import Rotation
        >>> turn = Rotation.from_euler("z", 30, degrees=True)
        >>> turned = rig.pose({"chain": (rig.rest_target + [-0.3, 0.3, 0.0], turn)})
        >>> tip = rig.binding("chain").joint_ids[-1]
        >>> round(float(np.degrees(Rotation.from_matrix(turned.skeleton[tip][:3, :3]).magnitude())), 9)
        30.0
        """
        points, turns = self._targets(targets)
        names = set(carried)
        if unknown := names - set(self.chain_names):
            raise RigError(f"carried: no chain named {sorted(unknown)[0]!r} (chains: {', '.join(self.chain_names)})")
        flags = [name in names for name in self.chain_names] if names else None
        return self.pose_frame(points, warm=warm, deformer=deformer, base=base, rotations=turns, carried=flags)

    def pose_frame(
        self,
        targets: list[np.ndarray | None],
        *,
        warm: Pose | None = None,
        deformer: str | None = None,
        out: tuple[np.ndarray, np.ndarray] | None = None,
        base: np.ndarray | None = None,
        rotations: list[np.ndarray | None] | None = None,
        carried: Sequence[bool] | None = None,
    ) -> Pose:
        """:meth:`pose` for already checked targets.

        ``targets`` holds one per chain, in rig order, None for a chain that keeps its rest
        pose; ``out`` optionally gives the (V, 3) arrays to write positions and normals into,
        which must hold the rest positions and normals (only what moves is written).

        ``base`` (J, 4, 4), a clip's skeleton pose (:meth:`base_pose`), makes the frame start
        from it instead of the rest pose: each chain is solved by FABRIK from its pose in the
        base (a chain whose target is None or its effector there keeps that pose exactly), the
        joints below follow with their local transforms in the base, and every vertex is the
        character's own linear-blend skinning under the posed skeleton (the chains' motor
        deformers, fitted on the rest pose, are not used; ``warm`` and ``deformer`` neither).

        Parameters
        ----------
        targets : list of numpy.ndarray or None
            One (3,) world target per chain, in the rig's order, or None for a chain at rest.
        warm : Pose, optional
            A previous pose of this rig to start FABRIK from.
        deformer : str, optional
            ``"spline"`` or ``"harmonic"`` for every chain this call.
        out : tuple of numpy.ndarray, optional
            (V, 3) arrays that receive the positions and normals.
        base : numpy.ndarray, optional
            (J, 4, 4) world transforms of the skeleton to start from (default: the rest pose).
        rotations : list of numpy.ndarray or None, optional
            One (3, 3) world rotation per chain for its tip joint, or None (the chain's
            ``orientation`` decides).
        carried : sequence of bool, optional
            Per chain: its target is in the chain's rest space and moves with the chain's
            carrier, the motion the chains above it gave its root's parent joint (for the
            rig's own tracks, :attr:`carried`); default: every target is in world space.

        Returns
        -------
        Pose
            The solved and deformed frame.

        Examples
        --------
        >>> from rigkit.shapes import skinned_tentacle
        >>> rig = Rig(skinned_tentacle(), RigSpec.single(root="t0", tip="t6", keys=4))
        >>> import numpy as np
        >>> positions, normals = np.empty((768, 3)), np.empty((768, 3))
        >>> pose = rig.pose_frame([np.array([1.7, 0.3, 0.0])], out=(positions, normals))
        >>> pose.positions is positions, bool(pose.error < 1e-3)
        (True, True)
        """
        if warm is not None and not isinstance(warm, Pose):
            raise RigError(f"warm must be a Pose of this rig (or None), got {type(warm).__name__}")
        if deformer is not None and deformer not in self.deformers:
            raise RigError(f"unknown deformer {deformer!r} (choose from {', '.join(self.deformers)})")
        carry = [False] * len(self.bindings) if carried is None else [bool(c) for c in carried]
        if len(carry) != len(self.bindings):
            raise RigError(f"carried needs one flag per chain ({len(self.bindings)}), got {len(carry)}")
        if base is not None:
            twisted = any(b.spec.twist is not None and b.spec.twist.active for b in self.bindings)
            turned = rotations is not None and any(r is not None for r in rotations)
            if self.groups or twisted or turned:
                raise RigError(
                    f"{self.spec.source or 'rig'}: a base clip cannot be combined yet with chains that share joints, "
                    "with orientation = 'track' or with twist"
                )
            if any(carry):
                # on a clip a carried target is an offset from the chain's effector in the clip,
                # which the clip moves with everything above the chain, as an offset track's is
                shift = self.base_effectors(base) - np.array([b.rest_effector for b in self.bindings])
                targets = [t + shift[i] if carry[i] and t is not None else t for i, t in enumerate(targets)]
            return self._pose_on_base(targets, base, out)
        sk = self.character.skeleton
        n = len(self.bindings)
        solved: list[ChainPose | None] = [None] * n
        world = None if sk is None else self._rest_world.copy()
        changed = None if sk is None else np.zeros(len(sk), dtype=bool)
        pinned: dict[int, np.ndarray] = {}
        turns: list[np.ndarray | None] = [None] * n if rotations is None else list(rotations)
        tried: set[int] = set()  # groups already solved (or found to need no tree) this frame
        # The skeleton is posed from the pins only when something reads it: a group's solve,
        # a chain hanging from a joint a chain moves, the frame's deltas (Skeleton.pose is a
        # function of the pins, so posing once after several chains gives the same bits).
        stale = False
        for i in self._order:
            b = self.bindings[i]
            group = self._group_of.get(i)
            if group is not None and id(group) not in tried and world is not None:
                tried.add(id(group))
                if stale and sk is not None:
                    world, changed = sk.pose(pinned)
                    stale = False
                grown = self._solve_group(group, targets, turns, warm, world, pinned, solved, carry)
                if grown is not None:
                    world, changed = grown
            if solved[i] is not None:
                continue  # solved with its group
            if stale and sk is not None and b.parent >= 0 and self._blend.moved[b.parent]:
                world, changed = sk.pose(pinned)
                stale = False
            carrier = self._carrier(b, world)
            before = warm.chains[i] if warm is not None and len(warm.chains) == n else None
            prev = None if before is None else before.ik
            roll = None if before is None else before.roll
            chain_pose = self._solve_chain(b, targets[i], carrier, prev, turns[i], roll, before, carry[i])
            solved[i] = chain_pose
            moves = chain_pose.ik is not self._rest_results[b.name] or carrier is not _IDENTITY or turns[i] is not None
            moves = moves or chain_pose.twist is not None  # its joints turn about their bones
            if b.joint_ids is not None and sk is not None and world is not None and moves:  # world: None iff sk is
                pinned.update(self._chain_world(b, chain_pose, carrier, turns[i]))
                stale = True
        if stale and sk is not None:
            world, changed = sk.pose(pinned)
        chains = tuple(c for c in solved if c is not None)
        deltas = None if world is None else world @ self._rest_world_inv
        if out is None:
            positions, normals = self._rest.copy(), self._rest_normals.copy()
        else:
            positions, normals = out
        self._deform_into(chains, deltas, changed, deformer, positions, normals)
        return Pose(positions, normals, chains, world)

    def _carrier(self, b: ChainBinding, world: np.ndarray | None) -> Motor:
        return self._joint_motion(b.parent, world, None if b.joint_ids is None else b.joint_ids[0])

    def _joint_motion(self, j: int, world: np.ndarray | None, anchor: int | None = None) -> Motor:
        """The motion from rest of joint ``j`` (-1: none), exactly the identity when it is at rest.

        Below a stretched chain joint ``j``'s transform scales too. What hangs below it is
        carried by the rigid part of that motion — the rotation nearest it (the polar factor)
        — placed so that joint ``anchor`` (the carried chain's root; default ``j``) is where
        the skeleton put it: a stretchy spine carries its neck and arms, unscaled.
        """
        if j < 0 or world is None or not self._blend.moved[j] or np.array_equal(world[j], self._rest_world[j]):
            return _IDENTITY  # exactly: a chain below a chain at rest is at rest too
        m = world[j] @ self._rest_world_inv[j]
        r = m[:3, :3]
        if np.abs(r.T @ r - np.eye(3)).max() > _SCALED:
            u, _, vt = np.linalg.svd(r)
            a = j if anchor is None else anchor
            m = np.eye(4)
            m[:3, :3] = u @ vt  # a proper rotation: the scales are positive
            m[:3, 3] = world[a][:3, 3] - m[:3, :3] @ self._rest_world[a][:3, 3]
        return Motor.from_matrix(m)

    def _active_group(self, group: ChainGroup, targets: list[np.ndarray | None]) -> ChainGroup | None:
        """The tree of ``group``'s chains that have a target and of the chains above them."""
        aimed = [k for k in group.members if targets[k] is not None]
        reach = set().union(*(group.joints_of(k) for k in aimed)) if aimed else set()
        keep = frozenset(k for k in group.members if k in aimed or group.joints_of(k)[-1] in reach)
        if keep == frozenset(group.members):
            return group
        if len(keep) < 2:
            return None
        with self._lock:
            if keep not in self._active:
                ids = {k: set(self.bindings[k].joint_ids or ()) for k in keep}
                reached, frontier = {min(keep)}, [min(keep)]
                while frontier:  # the kept chains must still share joints as one piece
                    a = frontier.pop()
                    nxt = [b for b in keep if b not in reached and ids[a] & ids[b]]
                    reached.update(nxt)
                    frontier += nxt
                joined = reached == set(keep)
                self._active[keep] = group_of(self.character, self.bindings, sorted(keep)) if joined else None
            return self._active[keep]

    def _solve_group(
        self,
        group: ChainGroup,
        targets: list[np.ndarray | None],
        turns: list[np.ndarray | None],
        warm: Pose | None,
        world: np.ndarray,
        pinned: dict[int, np.ndarray],
        solved: list[ChainPose | None],
        carry: Sequence[bool],
    ) -> tuple[np.ndarray, np.ndarray] | None:
        """Solve chains that share joints as one tree (:mod:`rigkit.rig.groups`).

        The tree joins the chains that have a target and those above them; a chain without a
        target and with no targeted chain below it keeps its rest pose relative to its parent
        joint, solved alone afterwards, as a chain below another always does. Returns the
        posed skeleton, or None when fewer than two chains remain, or when the group is at
        rest relative to its carrier (every target is its chain's rest effector and the warm
        start is at rest): then each chain is solved alone, which gives the rest pose exactly.
        A carried target (``carry``) moves with the group's carrier, the motion of the joint
        above the whole tree; that of a chain hanging end to end below another member moves
        with its root's parent joint, as a lone chain's does, followed by solving the tree
        again (:data:`CARRY_PASSES` times at most).
        """
        sk = self.character.skeleton
        assert sk is not None, "a group has skeleton joints"
        active = self._active_group(group, targets)
        if active is None:
            return None
        group = active
        g_motion = self._joint_motion(group.carrier, world)
        inv = g_motion.inv()
        local: dict[int, np.ndarray] = {}
        for k in group.members:
            t = targets[k]
            if t is not None:
                local[k] = np.asarray(t, dtype=np.float64) if carry[k] else inv.apply(t)
        n = len(self.bindings)
        prev = warm.chains[group.members[0]].tree if warm is not None and len(warm.chains) == n else None
        if prev is not None and (
            len(prev.results) != len(group.tree.chains)
            or any(r.chain is not c for r, c in zip(prev.results, group.tree.chains, strict=True))
        ):
            prev = None  # a solve of another set of chains (the targeted ones changed)
        still = all(
            np.linalg.norm(t - self.bindings[k].rest_effector) <= 1e-12 * self.bindings[k].chain.length
            for k, t in local.items()
        )
        if not local or (still and prev is None):
            return None
        b0 = self.bindings[group.members[0]]
        tol = min(self.bindings[k].tolerance for k in group.members)
        poles = {k: inv.apply(p) for k in group.members if (p := self.bindings[k].pole) is not None}
        res = group.solve(local, tolerance=tol, max_iterations=b0.max_iterations, warm=prev, poles=poles)
        if prev is not None and not res.reached:
            cold = group.solve(local, tolerance=tol, max_iterations=b0.max_iterations, poles=poles)
            if cold.error < res.error:
                res = cold
        g_mat = g_motion.as_matrix()
        # A carried target of a chain hanging end to end below another of the group (sharing
        # only its root joint) moves with its root's parent joint, as a lone chain's does: the
        # tree moves that joint, so the tree is solved again toward where the target went
        inner = self._carried_below(group, [k for k in local if carry[k]])
        for _ in range(CARRY_PASSES if inner else 0):
            world, _ = sk.pose(self._group_pins(group, res, g_mat, turns, pinned))
            moved = False
            for k in inner:
                b = self.bindings[k]
                assert targets[k] is not None
                carrier = self._carrier(b, world)  # its root's parent joint, as for a lone chain
                goal = inv.apply(carrier.apply(np.asarray(targets[k], dtype=np.float64)))
                moved = moved or float(np.linalg.norm(goal - local[k])) > 0.1 * b.tolerance
                local[k] = goal
            if not moved:
                break
            res = group.solve(local, tolerance=tol, max_iterations=b0.max_iterations, warm=res, poles=poles)
        pinned.update(self._group_pins(group, res, g_mat, turns, pinned))
        world, changed = sk.pose(pinned)
        for k in group.members:
            b = self.bindings[k]
            ids = b.joint_ids
            assert ids is not None  # a group's chains are skeleton chains
            carrier = self._joint_motion(group.carrier_of[k], world, ids[0])
            effector = g_motion.apply(np.asarray(res.results[group.effector[k]].positions[-1]))
            given = targets[k]
            if given is not None:
                target = g_motion.apply(local[k]) if carry[k] else np.array(given, dtype=np.float64)
                error = float(np.linalg.norm(effector - target))
            else:  # a passenger: pulled by nothing, it hangs where its group put it
                target, error = effector, 0.0
            reached = error <= b.tolerance
            ik_res = group.member_result(k, b.chain, res, carrier.inv() * g_motion, error, reached)
            pose = self._fit_chain(b, ik_res, target, carrier)
            solved[k] = dataclasses.replace(pose, tree=res) if k == group.members[0] else pose
        return world, changed

    def _carried_below(self, group: ChainGroup, carried: list[int]) -> list[int]:
        """The ``carried`` members that hang end to end below another member (their root's parent is its joint).

        A member sharing bones with another (its root inside another's run) keeps the group's
        carrier: its target is read in the tree's rest space.
        """
        bones = {k: set(self.bindings[k].joint_ids[:-1]) for k in group.members}  # type: ignore[index]
        out = []
        for k in carried:
            others = set().union(*(v for m, v in bones.items() if m != k))
            if not bones[k] & others and self.bindings[k].parent in others:
                out.append(k)
        return out

    def _group_pins(
        self,
        group: ChainGroup,
        res: TreeResult,
        g_mat: np.ndarray,
        turns: list[np.ndarray | None],
        pinned: dict[int, np.ndarray],
    ) -> dict[int, np.ndarray]:
        """``pinned`` with the joints of a group's solve, each tip that holds or follows a track of rotations turned."""
        pins = dict(pinned)
        pins.update(group.world(res, g_mat, self._rest_world))
        for k in group.members:
            tip = group.joints_of(k)[-1]
            rot = self._tip_rotation(self.bindings[k], turns[k])
            if rot is not None:
                pins[tip] = pins[tip].copy()
                pins[tip][:3, :3] = rot
        return pins

    def _solve_chain(
        self,
        b: ChainBinding,
        target: np.ndarray | None,
        carrier: Motor,
        warm: IKResult | None,
        turn: np.ndarray | None = None,
        roll: float | None = None,
        previous: ChainPose | None = None,
        carried: bool = False,
    ) -> ChainPose:
        """FABRIK in the chain's rest space.

        A warm solve that misses or jumps is retried from rest, and :func:`nearest_candidate`
        keeps the warm, the cold or the previous frame's solution: the best one the target's
        motion explains (FABRIK creeps toward targets near full reach from a bent start, and
        a solve may land in another configuration: a jump). ``turn`` is this frame's tip
        rotation and ``roll`` the previous frame's twist roll, for the chain's twist;
        ``previous`` is the previous frame's pose of the chain, kept when this one is the same.
        A ``carried`` target is in the rest space already: the carrier takes it to the world.
        """
        # a chain whose root nothing moved (the common case) needs no motor work: the identity
        # moves nothing, exactly
        still = carrier is _IDENTITY
        inv = carrier.inv()
        if target is None or carried:
            local = b.rest_effector if target is None else np.asarray(target, dtype=np.float64)
            target = local if still else carrier.apply(local)
        else:
            local = np.asarray(target, dtype=np.float64) if still else inv.apply(target)
        if self._at_rest(b, local, warm):  # nothing to solve: the rest pose, exactly
            twist, roll = self._twist(b, self._rest_results[b.name], carrier, turn, roll)
            if still:  # the shared rest pose (what _rest_pose gives for the identity), with this frame's twist
                rest = self._rest_poses[b.name]
                if twist is None and np.array_equal(target, rest.target):
                    return rest  # a rest track's every frame: the shared pose itself
                if (  # a twisted chain held at rest: the previous frame's pose, when it is this one
                    twist is not None
                    and previous is not None
                    and previous.ik is rest.ik
                    and previous.carrier is _IDENTITY
                    and previous.roll == roll
                    and previous.twist is not None
                    and np.array_equal(previous.twist, twist)
                    and np.array_equal(previous.target, target)
                ):
                    return previous
                target = np.array(target, dtype=np.float64)
                target.setflags(write=False)  # shared by the next frame's pose when it is the same
                if twist is None:
                    return dataclasses.replace(rest, target=target)
                return dataclasses.replace(rest, target=target, twist=twist, roll=roll)
            return self._rest_pose(b, target, carrier, (twist, roll))
        pole = b.pole if b.pole is None or still else inv.apply(b.pole)
        # the bend keeps the rest pose's angle from the pole: the rest pose is the answer at rest
        angle = b.pole_angle if pole is None or still else b.chain.bend_angle(pole)
        stretch = self._stretch[b.name]
        st = 1.0 if stretch is None else stretch.max
        solve = functools.partial(
            b.chain.solve,
            tolerance=b.tolerance,
            max_iterations=b.max_iterations,
            pole=pole,
            pole_angle=angle,
            stretch=st,
        )
        res = solve(local, initial=warm)
        if warm is not None and not (res.reached and is_explained(res, warm, local, b.tolerance)):
            cold = solve(local)
            res = nearest_candidate([res, cold], warm, local, b.tolerance)
            if res.iterations == 0 and res.positions is warm.positions:
                # every answer jumps: step a quarter of the way from the held pose toward the
                # target instead (what is_explained allows), so a held chain catches up
                effector = np.asarray(warm.positions[-1])
                toward = effector + CATCH_UP * (local - effector)
                part = solve(toward, initial=warm)
                if is_explained(part, warm, local, b.tolerance):
                    miss = float(np.linalg.norm(np.asarray(part.positions[-1]) - local))
                    res = dataclasses.replace(part, error=miss, reached=miss <= b.tolerance)
        return self._fit_chain(b, res, target, carrier, self._twist(b, res, carrier, turn, roll))

    def _twist(
        self, b: ChainBinding, res: IKResult, carrier: Motor, turn: np.ndarray | None, previous: float | None
    ) -> tuple[np.ndarray | None, float]:
        """The chain's twist at its root and tip (None: no twist) and its roll (:mod:`rigkit.rig.twist`).

        The roll is measured against the tip joint's orientation turning with the chain's last
        bone, about that bone (world), and unwrapped against ``previous``, the last frame's.
        """
        tw = b.spec.twist
        if tw is None or not tw.active:
            return None, 0.0
        roll = 0.0
        tip = self._tip_rotation(b, turn) if tw.target == "tip" and b.joint_ids is not None else None
        if tip is not None:
            assert b.joint_ids is not None
            # a chain at rest under a still root, its tip at its rest or held rotation: the
            # same roll every frame, measured once
            resting = res is self._rest_results[b.name] and carrier is _IDENTITY and turn is None
            if resting and b.name in self._rest_rolls:
                raw = self._rest_rolls[b.name]
            else:
                last = res.rotations()[b.keys_fit.bones - 1]
                if carrier is not _IDENTITY:
                    last = carrier.as_matrix()[:3, :3] @ last
                follow = last @ self._rest_world[b.joint_ids[-1], :3, :3]
                tangent = last @ b.chain.frames[b.keys_fit.bones - 1][:, 1]
                raw = tangent_roll(tip @ follow.T, tangent)
                if resting:
                    self._rest_rolls[b.name] = raw
            roll = unwrap_roll(raw, previous)
        angles = twist_angles(tw, _ENDS, roll)
        if angles is not None:
            angles.setflags(write=False)  # a frame's pose may be shared by the next (_solve_chain)
        return angles, roll

    def _rest_pose(
        self,
        b: ChainBinding,
        target: np.ndarray,
        carrier: Motor,
        twist: tuple[np.ndarray | None, float] = (None, 0.0),
    ) -> ChainPose:
        """The chain at rest in its rest space, carried by ``carrier`` (``twist``: :meth:`_twist`'s)."""
        res = self._rest_results[b.name]
        return ChainPose(
            b.name,
            carrier.apply(res.positions),
            np.array(target, dtype=np.float64),
            0.0,
            True,
            b.rest_fit.key_logs,
            carrier * Motor.identity(b.n_keys),
            carrier,
            carrier.apply(self._rest_lines[b.name]),
            float(b.rest_fit.max_residual),
            res,
            twist=twist[0],
            roll=twist[1],
        )

    def _fit_chain(
        self,
        b: ChainBinding,
        res: IKResult,
        target: np.ndarray,
        carrier: Motor,
        twist: tuple[np.ndarray | None, float] = (None, 0.0),
        rotations: np.ndarray | None = None,
    ) -> ChainPose:
        """The key-motor fit and centre line of a solved chain (``res`` in its rest space).

        ``twist`` is :meth:`_twist`'s: the path's twist (its own channel beside the key logs,
        which stay the untwisted fit's) and the roll. ``rotations`` (n+1, 3, 3) are the
        chain's rotations from rest, default the IK result's. The motors are composed on raw
        components (the kernels of :mod:`rigkit.algebra.kernels`, in the order :class:`Motor`
        would): a frame does this for every chain.
        """
        positions = np.asarray(res.positions)
        key_logs, residual = b.keys_fit.fit_logs(res.rotations() if rotations is None else rotations, positions)
        base, rest_inv = self._key_rows[b.name]
        motions = K.product(K.product(base, K.exp(key_logs)), rest_inv)
        path = K.apply(K.product(base, K.exp(self._path_w[b.name] @ key_logs)), self._path_bound[b.name])
        points = np.array(positions, dtype=np.float64)
        if carrier is not _IDENTITY:  # (the identity moves nothing, exactly)
            c = carrier.as_array().reshape(1, 8)
            motions, points, path = K.product(c, motions), K.apply(c, points), K.apply(c, path)
        scale_logs = None
        st = self._stretch[b.name]
        if res.scale != 1.0 and st is not None:
            along = math.log(res.scale)
            scale_logs = b.keys_fit.scale_logs(float(cross_section_log_scale(along, st.volume, st.bulge_max)), along)
            scale_logs.setflags(write=False)
        return ChainPose(
            b.name,
            points,
            np.array(target, dtype=np.float64),
            float(res.error),
            bool(res.reached),
            key_logs,
            Motor(motions, normalize=False),
            carrier,
            path,
            residual,
            res,
            twist=twist[0],
            roll=twist[1],
            scale=float(res.scale),
            scale_logs=scale_logs,
        )

    def _at_rest(self, b: ChainBinding, local_target: np.ndarray, warm: IKResult | None) -> bool:
        """Whether the chain's answer is its rest pose.

        It is when the target is the rest effector (to rounding) and the chain starts from
        rest, or from a pose the rest pose follows on from without a jump (:func:`is_explained`:
        a chain coming back to rest, within its tolerance of it, lands on it exactly, so a take
        whose targets come back ends on its first frame). FABRIK itself would not always keep a
        straight limb there (it tilts a stretched chain toward its pole to unstick it).
        """
        rest = self._rest_results[b.name]
        if np.linalg.norm(local_target - rest.positions[-1]) > 1e-12 * b.chain.length:
            return False
        return (
            warm is None
            or warm is rest
            or np.array_equal(warm.positions, rest.positions)
            or (warm.scale == 1.0 and is_explained(rest, warm, local_target, b.tolerance))
        )

    def _chain_world(
        self, b: ChainBinding, pose: ChainPose, carrier: Motor, turn: np.ndarray | None = None
    ) -> dict[int, np.ndarray]:
        """Posed world transforms of the chain's joints.

        They are G · D_i · rest_i, with D_i the IK joint motion (rotation R_i about the joint,
        which moves to p_i); the tip's rotation is then set by :meth:`_tip_rotation`. A chain
        at rest that only twists keeps the same transforms while its twist stays: they are kept.
        A stretched chain's D_i also scales about the rest joint, in its rest chain frame F⁰_i,
        by the deformers' scales (across the bone, and along it: the frame's y) at the middle of
        the bone the joint drives (the tip joint: at the tip), so the character's own skinning
        near the chain (its tip, its seams) and a skin export stretch with it.
        """
        assert b.joint_ids is not None
        if pose.twist is None or pose.ik is not self._rest_results[b.name] or carrier is not _IDENTITY:
            return self._posed_joints(b, pose, carrier, turn)
        key = pose.twist.tobytes() + (b"" if turn is None else np.asarray(turn, dtype=np.float64).tobytes())
        with self._lock:
            hit = self._twisted_world.get(b.name)
        if hit is None or hit[0] != key:
            hit = (key, self._posed_joints(b, pose, carrier, turn))
            with self._lock:
                self._twisted_world[b.name] = hit
        return {j: m.copy() for j, m in hit[1].items()}  # the caller's to change (a group's pins do)

    def _posed_joints(
        self, b: ChainBinding, pose: ChainPose, carrier: Motor, turn: np.ndarray | None
    ) -> dict[int, np.ndarray]:
        """:meth:`_chain_world`, computed."""
        assert b.joint_ids is not None
        rot = pose.ik.rotations()
        tw = b.spec.twist
        if pose.twist is not None:  # each joint turned about its bone as the path is (rigkit.rig.twist)
            rot = twist_rotations(rot, b.chain.frames, pose.twist, b.sample_u, b.keys_fit.bones)
        pos = np.asarray(pose.ik.positions)
        if pose.scale_logs is not None:
            m = len(b.joint_ids)
            u = np.append(b.sample_u[1 : 2 * m - 1 : 2], 1.0)  # bone midpoints, then the tip
            f = np.exp(b.basis(u) @ pose.scale_logs)[:, [0, 1, 0]]  # (m, 3)
            rest_f = np.asarray(b.chain.frames)[:m]
            rot = np.array(rot[:m]) @ (rest_f * f[:, None, :]) @ np.swapaxes(rest_f, -1, -2)
            d = rigid_matrix(rot, pos[:m] - np.einsum("nij,nj->ni", rot, b.rest_points[:m]))
        else:
            d = rigid_matrix(rot, pos - np.einsum("nij,nj->ni", rot, b.rest_points))
        if carrier is not _IDENTITY:
            d = carrier.as_matrix() @ d
        out = {j: d[i] @ self._rest_world[j] for i, j in enumerate(b.joint_ids)}
        tip_rot = self._tip_rotation(b, turn)
        if tip_rot is not None:
            if tw is not None and tw.end != 0.0:  # a given tip rotation takes the twist's end angle on top
                tangent = d[b.keys_fit.bones - 1, :3, :3] @ b.chain.frames[b.keys_fit.bones - 1][:, 1]
                tip_rot = turn_about(tip_rot, tangent, np.radians(tw.end))
            out[b.joint_ids[-1]][:3, :3] = tip_rot
        return out

    def _tip_rotation(self, b: ChainBinding, turn: np.ndarray | None) -> np.ndarray | None:
        """The tip joint's world rotation when it is not the last bone's, else None.

        A rotation given for this frame (``orientation = "track"``, or a ``(point, Rotation)``
        target) is the tip's world rotation; ``orientation = "hold"`` keeps its rest world
        rotation.
        """
        assert b.joint_ids is not None
        if turn is not None:
            return turn
        if b.spec.orientation in ("hold", "track"):
            return self._rest_world[b.joint_ids[-1], :3, :3]
        return None

    def _deform_into(
        self,
        chains: tuple[ChainPose, ...],
        deltas: np.ndarray | None,
        changed: np.ndarray | None,
        deformer: str | None,
        positions: np.ndarray,
        normals: np.ndarray,
    ) -> None:
        bl = self._blend
        if bl.vertices.size == 0:
            return
        at_rest = [
            c.ik is self._rest_results[b.name] and c.carrier is _IDENTITY and c.twist is None
            for b, c in zip(self.bindings, chains, strict=True)
        ]
        moving: np.ndarray = np.zeros(len(bl.rest), dtype=bool)  # the rows a chain's deformer adds to
        for i, still in enumerate(at_rest):
            if not still:
                moving[bl.rows[i]] = True
        p, nrm, touched = bl.apply(deltas, changed, moving)
        touched |= moving
        for i, (b, c) in enumerate(zip(self.bindings, chains, strict=True)):
            rows = bl.rows[i]
            if at_rest[i]:  # the deformer's rest is exact: it adds its share of the rest, where it matters
                frame.add_rest_rows(p, nrm, rows, b.share, bl.rest, bl.rest_normals, touched)
                continue
            if c.ik is self._rest_results[b.name] and c.twist is None:  # at rest, carried by its parent
                dp, dn = bl.rest[rows], bl.rest_normals[rows]
            else:
                dp, dn = self._deform_chain(i, self._kind(i, deformer), c)
            if c.carrier is not _IDENTITY:
                dp = c.carrier.apply(dp)
                dn = c.carrier.apply_vector(dn)
            frame.add_rows(p, rows, b.share, np.ascontiguousarray(dp))
            frame.add_rows(nrm, rows, b.share, np.ascontiguousarray(dn))
        # rows nothing moved keep the exact rest values the output arrays hold
        frame.write_rows(positions, normals, bl.vertices, p, nrm, touched, bl.rest_normals)

    def _deform_chain(self, i: int, kind: str, c: ChainPose) -> tuple[np.ndarray, np.ndarray]:
        """The chain's region deformed (rest space), read-only.

        A chain at rest that only twists (a static ``twist`` on a limb left alone) has the same
        shape every frame its twist stays: that shape is kept, as the rest is for a chain at
        rest, instead of being deformed again each frame.
        """
        d = self.chain_deformer(i, kind)
        if c.twist is None or c.ik is not self._rest_results[c.name]:
            return d.deform(c.key_logs, c.twist, c.scale_logs)
        key = c.twist.tobytes()
        with self._lock:
            hit = self._twisted_rest.get((i, kind))
        if hit is not None and hit[0] == key:
            return hit[1], hit[2]
        dp, dn = d.deform(c.key_logs, c.twist)
        dp.setflags(write=False)
        dn.setflags(write=False)
        with self._lock:
            self._twisted_rest[(i, kind)] = (key, dp, dn)
        return dp, dn

    def reset(self) -> Pose:
        """The rest pose.

        Returns
        -------
        Pose
            The frame with every chain at its rest target.

        Examples
        --------
        >>> from rigkit.shapes import skinned_tentacle
        >>> rig = Rig(skinned_tentacle(), RigSpec.single(root="t0", tip="t6", keys=4))
        >>> import numpy as np
        >>> bool(np.allclose(rig.reset().positions, rig.rest_positions))
        True
        """
        return self.pose()

    # ------------------------------------------------------------------ base clips
    def _plan_bases(self) -> tuple[tuple[tuple[Clip, bool], ...], np.ndarray | None]:
        """The base clips the spec names (with their loop flags) and which one owns each joint.

        A chain with a base clip of its own hands it to its joints and everything below them;
        every other joint takes the rig's ``[track] base`` (owner −1: the rest pose).
        """
        where = self.spec.source or "rig"
        named = [(self.spec.base, self.spec.loop)] + [self.spec.base_of(c) for c in self.spec.chains]
        if all(name is None for name, _ in named):
            return (), None
        sk = self.character.skeleton
        if sk is None:
            raise RigError(f"{where}: a base clip needs a character with a skeleton")
        by_name = {c.name: c for c in self.clips}
        keys: list[tuple[str | None, bool]] = []
        for name, loop in named:
            if name is not None and name not in by_name:
                have = ", ".join(repr(c) for c in by_name) or "it has none"
                raise RigError(f"{where}: track.base {name!r} is not one of the character's clips ({have})")
            if name is not None and (name, loop) not in keys:
                keys.append((name, loop))
        rig_wide = keys.index((self.spec.base, self.spec.loop)) if self.spec.base is not None else -1
        owner = np.full(len(sk), rig_wide, dtype=np.int64)
        for i in self._order:  # parents first: a lower chain's own clip wins below it
            c, b = self.spec.chains[i], self.bindings[i]
            if c.track is not None and c.track.base is not None and b.joint_ids is not None:
                k = keys.index(self.spec.base_of(c))
                for j in b.joint_ids:
                    owner[j] = k
                    owner[sk.descendants(j)] = k
        chosen = tuple((by_name[str(name)], loop) for name, loop in keys)
        for clip, _ in chosen:
            if len(clip.joint_nodes) != len(sk):
                raise RigError(f"{where}: clip {clip.name!r} does not pose this character's skeleton")
        return chosen, owner

    @property
    def base_duration(self) -> float | None:
        """The longest base clip's duration (None when the rig has no base clip).

        Examples
        --------
        >>> from rigkit.shapes import skinned_tentacle
        >>> print(Rig(skinned_tentacle(), RigSpec.single(root="t0", tip="t6", keys=4)).base_duration)
        None
        """
        return max((c.duration for c, _ in self._bases), default=None)

    def base_pose(self, t: float) -> np.ndarray | None:
        """(J, 4, 4) the skeleton's world transforms in the base clip(s) at time ``t``.

        A looping clip repeats (time modulo its duration); otherwise it holds its first and
        last pose outside its keys. None when the rig has no base clip.

        Parameters
        ----------
        t : float
            Seconds.

        Returns
        -------
        numpy.ndarray or None
            The base pose, in skeleton joint order.

        Examples
        --------
        >>> from rigkit.shapes import skinned_tentacle
        >>> print(Rig(skinned_tentacle(), RigSpec.single(root="t0", tip="t6", keys=4)).base_pose(0.5))
        None
        """
        sk, owner = self.character.skeleton, self._base_owner
        if owner is None or sk is None:
            return None
        worlds = []
        for clip, loop in self._bases:
            local_t = float(t) % clip.duration if loop and clip.duration > 0 else float(t)
            worlds.append(clip.pose(sk, local_t))
        if len(worlds) == 1 and (owner == 0).all():
            return worlds[0]
        out = np.empty_like(self._rest_world)
        mixed = np.zeros(len(sk), dtype=bool)  # a joint with another clip's joint above it
        for j, parent in enumerate(sk.parents.tolist()):
            w = self._rest_world if owner[j] < 0 else worlds[owner[j]]
            if parent < 0 or (owner[j] == owner[parent] and not mixed[parent]):
                out[j] = w[j]  # the clip's own world transform, exactly
            else:
                out[j] = out[parent] @ np.linalg.solve(w[parent], w[j])
                mixed[j] = True
        return out

    def base_effectors(self, base: np.ndarray) -> np.ndarray:
        """(C, 3) each chain's effector carried by its tip joint in the pose ``base`` (rig order).

        Parameters
        ----------
        base : numpy.ndarray
            (J, 4, 4) skeleton world transforms (:meth:`base_pose`).

        Returns
        -------
        numpy.ndarray
            One effector per chain; a chain given by explicit positions keeps its rest one.

        Examples
        --------
        >>> from rigkit.shapes import skinned_tentacle
        >>> rig = Rig(skinned_tentacle(), RigSpec.single(root="t0", tip="t6", keys=4))
        >>> rig.base_effectors(rig.character.skeleton.rest_world).tolist() == [rig.rest_target.tolist()]
        True
        """
        out = np.empty((len(self.bindings), 3))
        for i, b in enumerate(self.bindings):
            if b.joint_ids is None:
                out[i] = b.rest_effector
                continue
            tip = b.joint_ids[-1]
            m = base[tip] @ self._rest_world_inv[tip]
            out[i] = m[:3, :3] @ b.rest_effector + m[:3, 3]
        return out

    def _pose_on_base(
        self, targets: list[np.ndarray | None], base: np.ndarray, out: tuple[np.ndarray, np.ndarray] | None
    ) -> Pose:
        """:meth:`pose_frame` from a base skeleton pose (see there)."""
        sk = self.character.skeleton
        where = self.spec.source or "rig"
        if sk is None or self.character.joints is None or self.character.weights is None:
            raise RigError(f"{where}: a base pose needs a character with a skeleton and skin weights")
        base = np.asarray(base, dtype=np.float64)
        if base.shape != self._rest_world.shape or not np.all(np.isfinite(base)):
            raise RigError(f"base pose must be finite with shape {self._rest_world.shape}, got {base.shape}")
        world = base
        pinned: dict[int, np.ndarray] = {}
        solved: list[ChainPose | None] = [None] * len(self.bindings)
        for i in self._order:
            b = self.bindings[i]
            if b.joint_ids is None:
                raise RigError(f"{where}: chain {b.name!r} is given by positions; a base pose needs skeleton joints")
            chain_pose, posed = self._solve_on_base(b, targets[i], world)
            solved[i] = chain_pose
            if posed:
                pinned.update(posed)
                world, _ = sk.pose(pinned, base=base)
        deltas = world @ self._rest_world_inv
        p, n = skin_points(deltas, self.character.joints, self.character.weights, self._rest, self._rest_normals)
        still = np.asarray(self.character.weights).sum(axis=1) == 0  # no joint moves them: rest, as loaded
        p[still], n[still] = self._rest[still], self._rest_normals[still]
        if out is None:
            positions, normals = p, n
        else:
            positions, normals = out
            positions[:], normals[:] = p, n
        return Pose(positions, normals, tuple(c for c in solved if c is not None), world)

    def _solve_on_base(
        self, b: ChainBinding, target: np.ndarray | None, world: np.ndarray
    ) -> tuple[ChainPose, dict[int, np.ndarray]]:
        """One chain on a base pose: FABRIK in its rest space from its pose in ``world``.

        The chain is carried by its root joint's motion C; in rest space each joint's base
        motion A_k is C⁻¹ · world_k · rest_k⁻¹. The solved joints keep their base rotations
        turned by the parallel transport from the base bone directions to the solved ones.
        The pole, given in the rest pose, is carried by C too.
        Returns the chain pose and the joints to pin (none when the base pose is the answer).
        """
        assert b.joint_ids is not None
        ids = list(b.joint_ids)
        c_m = world[ids[0]] @ self._rest_world_inv[ids[0]]
        carrier = Motor.from_matrix(_snap_rigid(c_m))
        a = np.linalg.solve(c_m, world[ids] @ self._rest_world_inv[ids])  # (m, 4, 4) base motions, rest space
        a = _snap_rigid(a)  # a clip's scale keys a rounding away from one (CesiumMan's) leave no motor
        rest_pts = np.asarray(b.rest_points)
        motion = np.concatenate([a, a[-1:]]) if b.has_end_site else a  # the end site rides on the tip
        start = np.einsum("kij,kj->ki", motion[:, :3, :3], rest_pts) + motion[:, :3, 3]
        if target is None:
            target = carrier.apply(start[-1])
        local = carrier.inv().apply(np.asarray(target, dtype=np.float64))
        twist = np.zeros(len(rest_pts) - 1)
        if np.linalg.norm(local - start[-1]) <= 1e-12 * b.chain.length:  # the base pose is the answer
            res = IKResult(b.chain, start, 0.0, 0, True, twist)
            rot, posed = motion[:, :3, :3], {}
        else:
            # the pole rides with the chain's root (a clip may walk the character anywhere)
            # the bend keeps its angle from the pole in the clip's pose: the clip's knee swivel
            # stays, and a small offset moves the pose a little
            angle = 0.0 if b.pole is None else b.chain.bend_angle(b.pole, start)
            res = b.chain.solve(
                local,
                tolerance=b.tolerance,
                max_iterations=b.max_iterations,
                initial=start,
                pole=b.pole,
                pole_angle=angle,
            )
            p = np.asarray(res.positions)
            turn = b.chain.rotations(p) @ np.swapaxes(b.chain.rotations(start), -1, -2)
            rot = turn @ motion[:, :3, :3]
            if b.spec.orientation == "hold":
                rot[len(ids) - 1] = motion[len(ids) - 1, :3, :3]
            d = rigid_matrix(rot, p - np.einsum("kij,kj->ki", rot, rest_pts))
            posed = {j: c_m @ d[k] @ self._rest_world[j] for k, j in enumerate(ids)}
        chain_pose = self._fit_chain(b, res, np.asarray(target, dtype=np.float64), carrier, rotations=rot)
        return chain_pose, posed

    # ------------------------------------------------------------------ baking
    def rotation_tracks(self) -> dict[str, RotationTrack]:
        """The tip rotation track of each chain with ``orientation = "track"``, from the rig file.

        Returns
        -------
        dict of str to RotationTrack
            World rotations of each such chain's tip joint, by chain name.

        Raises
        ------
        RigError
            If such a chain's track has no rotations.

        Examples
        --------
        >>> from rigkit.shapes import skinned_tentacle
        >>> from rigkit.rig import TrackSpec
        >>> track = TrackSpec((0.0, 1.0), ((0.0, 0.0, 0.0),) * 2, rotations=((0, 0, 0, 1), (0, 0, 0.5, 0.866)))
        >>> spec = RigSpec.single(root="t0", tip="t6", keys=4, orientation="track", track=track)
        >>> rig = Rig(skinned_tentacle(), spec)
        >>> list(rig.rotation_tracks())
        ['chain']
        """
        out = {}
        for b in self.bindings:
            if b.spec.orientation != "track" or b.joint_ids is None:
                continue
            where = f"{self.spec.source or 'rig'}: chain {b.name!r} track"
            if b.spec.track is None:
                raise RigError(f"{where}: orientation = 'track' needs [chain.track] rotations")
            out[b.name] = b.spec.track.rotation_track(self._rest_world[b.joint_ids[-1], :3, :3], where)
        return out

    def tracks(self) -> dict[str, Track]:
        """Each chain's track from the rig file.

        Chains that have none get the scripted track (:func:`rigkit.rig.scripted.default_tracks`).
        A ``space = "carried"`` track's targets are in its chain's rest space: pose them with
        ``carried=`` (:attr:`carried`), as :meth:`bake` does.

        Returns
        -------
        dict of str to Track
            Each chain's track, by chain name.

        Examples
        --------
        >>> from rigkit.shapes import skinned_tentacle
        >>> rig = Rig(skinned_tentacle(), RigSpec.single(root="t0", tip="t6", keys=4))
        >>> {name: t.duration for name, t in rig.tracks().items()}
        {'chain': 4.0}
        """
        return default_tracks(self.bindings)

    def track(self) -> Track:
        """The first chain's track.

        Returns
        -------
        Track
            The first chain's track (see :meth:`tracks`).

        Examples
        --------
        >>> from rigkit.shapes import skinned_tentacle
        >>> rig = Rig(skinned_tentacle(), RigSpec.single(root="t0", tip="t6", keys=4))
        >>> t = rig.track()
        >>> t.interpolation, t.targets.shape
        ('cubic', (6, 3))
        """
        return self.tracks()[self.bindings[0].name]

    def bake(self, tracks: Track | Mapping[str, Track] | None = None, **options: Any) -> Frames:
        """Pose every frame of the chains' tracks; see :func:`rigkit.rig.bake.bake`.

        Parameters
        ----------
        tracks : Track or dict of str to Track, optional
            The tracks to bake (default: the rig's own).
        **options
            ``fps``, ``duration``, ``progress``, ``max_frames``, ``max_bytes`` as for :func:`rigkit.rig.bake.bake`.

        Returns
        -------
        Frames
            The baked frames.

        Examples
        --------
        >>> from rigkit.shapes import skinned_tentacle
        >>> rig = Rig(skinned_tentacle(), RigSpec.single(root="t0", tip="t6", keys=4))
        >>> frames = rig.bake(Track([0.0, 0.2], [[2.0, 0.0, 0.0], [1.7, 0.3, 0.0]]), fps=10)
        >>> frames.times.tolist(), frames.positions.shape
        ([0.0, 0.1, 0.2], (3, 768, 3))
        """
        return bake(self, tracks, **options)

    def export(
        self,
        path: str | os.PathLike,
        frames: Frames | None = None,
        *,
        track: Track | Mapping[str, Track] | None = None,
        encoding: str | None = None,
        name: str = "rigkit",
        **options: Any,
    ) -> ExportReport:
        """Bake (unless ``frames`` are given) and write an animated glTF.

        See :func:`rigkit.rig.bake.export`.

        Parameters
        ----------
        path : str or os.PathLike
            The ``.glb`` or ``.gltf`` file to write.
        frames : Frames, optional
            Already baked frames; default: bake ``track``.
        track : Track or dict of str to Track, optional
            The tracks to bake when no ``frames`` are given (default: the rig's own).
        encoding : str, optional
            ``"morph"``, ``"pca"``, ``"skin"``, ``"skin+morph"`` or ``"auto"`` (default: the
            rig file's ``encoding``).
        name : str, optional
            The new animation's name.
        **options
            ``tolerance``, ``max_targets``, ``compress``, ``quantize`` of
            :func:`rigkit.rig.bake.export`.

        Returns
        -------
        ExportReport
            What was written.

        Examples
        --------
        >>> from rigkit.shapes import skinned_tentacle
        >>> rig = Rig(skinned_tentacle(), RigSpec.single(root="t0", tip="t6", keys=4))
        >>> import os, tempfile
        >>> path = os.path.join(tempfile.mkdtemp(), "tentacle.glb")
        >>> frames = rig.bake(Track([0.0, 0.2], [[2.0, 0.0, 0.0], [1.7, 0.3, 0.0]]), fps=10)
        >>> report = rig.export(path, frames)
        >>> os.path.exists(path)
        True
        """
        return export(self, path, frames, tracks=track, encoding=encoding, name=name, **options)


def _centre_line(b: ChainBinding, u: np.ndarray) -> np.ndarray:
    """(S, 3) points of the chain's rest polyline at arc-length parameters u."""
    pts = b.rest_joints
    cum = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(pts, axis=0), axis=1))])
    return np.stack([np.interp(u, cum / cum[-1], pts[:, k]) for k in range(3)], axis=1)


def _depth(parents: np.ndarray, j: int) -> int:
    d = 0
    while parents[j] >= 0:
        j = int(parents[j])
        d += 1
    return d


def _point(value: ArrayLike, what: str) -> np.ndarray:
    try:
        p = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise RigError(f"{what}: expected an (x, y, z) point, got {str(value)[:60]!r}") from None
    if p.shape != (3,):
        raise RigError(f"{what}: expected an (x, y, z) point, got shape {p.shape}")
    if not np.all(np.isfinite(p)) or np.abs(p).max() > 1e12:
        raise RigError(f"{what}: coordinates must be finite and below 1e12, got {p.tolist()}")
    return p


__all__ = ["PATH_SAMPLES", "ChainPose", "Pose", "Rig"]


#: how far from orthonormal a clip's joint frame may be and still be taken as rigid
_SNAP_RIGID = 1e-4


def _snap_rigid(m: np.ndarray) -> np.ndarray:
    """(…, 4, 4) transforms with each 3×3 block within ``_SNAP_RIGID`` of a rotation replaced by it.

    Clips exported with scale keys a rounding away from one (CesiumMan's walk: 1 ± 1e-6 per
    joint) compose to frames that are rigid only to about 1e-6; the nearest rotation (polar
    factor) is what they mean. Blocks further off are left for :meth:`Motor.from_matrix` to
    refuse.

    Parameters
    ----------
    m : numpy.ndarray
        (…, 4, 4) homogeneous transforms.

    Returns
    -------
    numpy.ndarray
        A copy, the near-rigid blocks snapped.

    Examples
    --------
    >>> m = np.eye(4)
    >>> m[0, 0] = 1.0 + 2e-6
    >>> bool(np.allclose(_snap_rigid(m), np.eye(4), atol=1e-12))
    True
    """
    out = np.array(m, dtype=np.float64, copy=True)
    r = out[..., :3, :3]
    err = np.abs(np.swapaxes(r, -1, -2) @ r - np.eye(3)).max(axis=(-2, -1))
    near = (err <= _SNAP_RIGID) & (np.linalg.det(r) > 0)
    if near.any():
        u, _, vt = np.linalg.svd(r[near])
        r[near] = u @ vt
    return out
