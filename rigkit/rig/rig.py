"""The rig: IK targets → FABRIK → B-spline fit of joint motors → mesh deformer, per chain.

Everything runs on the character's own skeleton. A :class:`Rig` joins the parts on one
character (each chain's binding is described in :mod:`rigkit.rig.binding`). One frame,
:meth:`Rig.pose`:

1. **Solve, parents first.** Chains are solved in skeleton order, so a chain below another
   (an arm below a spine) starts from where its parent put it. Each chain is solved in its
   rest space: the target is brought back by the inverse of G, the motion of the chain's root
   parent joint, and FABRIK (warm-started from a previous :class:`Pose` when given) poses the
   chain's rest joints; everything the chain computes is then carried by G.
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
import os
import threading
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from ik.chain import Chain, IKResult
from rigkit.algebra import Motor, rigid_matrix
from rigkit.errors import RigError, did_you_mean
from rigkit.gltf import ExportReport, load_character
from rigkit.images import decode_image
from rigkit.model import Character
from rigkit.rig.bake import Frames, bake, export
from rigkit.rig.binding import ChainBinding, ChainDeformer
from rigkit.rig.scripted import default_tracks
from rigkit.rig.spec import DEFORMERS, RigSpec
from rigkit.rig.track import Track
from skins.bases import Basis

#: points drawn along each chain's posed centre line
PATH_SAMPLES = 48
#: the carrier of a chain whose root's parent never moves (compared by identity: no work)
_IDENTITY = Motor.identity()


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

    def apply(
        self, deltas: np.ndarray | None, changed: np.ndarray | None = None
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Σ_j ω_j D_j p and Σ_j ω_j R_j n (A, 3) for joint deltas (J, 4, 4), and the rows that moved.

        ``deltas`` None means the rest pose. ``changed`` (J,) marks the joints that left their
        rest this frame: only the vertices weighted on one of them are blended, the others keep
        ω-scaled rest values.
        """
        total = self.w_sum
        p, n = total * self.rest, total * self.rest_normals
        active: np.ndarray = np.zeros(len(self.rest), dtype=bool)
        if deltas is None:
            return p, n, active
        if changed is None:
            active[:] = True
        else:
            active = np.asarray((changed[self.idx] & (self.w > 0)).any(axis=1))
        rows = np.flatnonzero(active)
        w, idx = self.w[rows], self.idx[rows]
        m = np.einsum("ak,akij->aij", w, deltas[idx][..., :3, :])  # blended 3×4 rows
        p[rows] = np.einsum("aij,aj->ai", m[..., :3], self.rest[rows]) + m[..., 3]
        n[rows] = np.einsum("aij,aj->ai", m[..., :3], self.rest_normals[rows])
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


def is_explained(result: IKResult, previous: IKResult, target: np.ndarray, tolerance: float) -> bool:
    """Whether the target's motion explains how far ``result``'s points moved from ``previous``'s.

    The target's step is taken as how much further ``target`` is from the previous effector
    than the previous error (at most the real step, by the triangle inequality); no point may
    move more than 2 step + tolerance + previous error / 4.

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
    # twice the step (an inner joint may swing further than the effector), the tolerance, and a
    # quarter of the previous miss, so that a chain held back catches up over a few frames
    return moved <= 4.0 * step + tolerance + 0.25 * previous.error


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

    def __init__(self, character: Character, spec: RigSpec):
        self.character = character
        self.spec = spec
        built = tuple(ChainBinding.build(character, c, spec) for c in spec.chains)
        self._check_overlap(built)
        self.bindings: tuple[ChainBinding, ...] = built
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
        #: each chain's rest pose as an IK result (the warm start of a chain at rest)
        self._rest_results = {b.name: b.chain.solve(b.rest_effector) for b in built}
        self._deformer_override: str | None = None
        self._deformers: dict[tuple[int, str], ChainDeformer] = {}
        self._lock = threading.Lock()  # guards the lazily built deformer cache only

    @staticmethod
    def _check_overlap(bindings: tuple[ChainBinding, ...]) -> None:
        owner: dict[int, str] = {}
        for b in bindings:
            for j in b.bones:
                if j in owner:
                    raise RigError(
                        f"chains {owner[j]!r} and {b.name!r} both bend the bone of joint {j}; "
                        "a bone belongs to one chain (start one chain where the other ends)"
                    )
                owner[j] = b.name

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
        return cls(load_character(path), spec)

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
    def _targets(self, targets: ArrayLike | Mapping[str, ArrayLike] | None) -> list[np.ndarray | None]:
        """One world target per chain, in the rig's order; None for a chain not given."""
        out: list[np.ndarray | None] = [None] * len(self.bindings)
        if targets is None:
            return out
        if isinstance(targets, Mapping):
            names = self.chain_names
            for name, t in targets.items():
                if name not in names:
                    raise RigError(
                        f"targets: no chain named {str(name)[:60]!r}{did_you_mean(name, names)} "
                        f"(chains: {', '.join(names)})"
                    )
                out[names.index(name)] = _point(t, f"target of chain {name!r}")
            return out
        out[0] = _point(targets, f"target of chain {self.bindings[0].name!r}")
        return out

    def pose(
        self,
        targets: ArrayLike | Mapping[str, ArrayLike] | None = None,
        *,
        warm: Pose | None = None,
        deformer: str | None = None,
    ) -> Pose:
        """Solve every chain for its target, pose the skeleton, fit and deform.

        Parameters
        ----------
        targets : ``{chain name: (3,)}`` world targets, or one (3,) target for the first
            chain; a chain not given keeps its rest pose relative to its parent joint (its
            target is its rest effector, carried by whatever moved the chain's root).
        warm : a previous :class:`Pose` of this rig to start FABRIK from (smooth along a
            dragged path); default the rest pose.
        deformer : ``"spline"`` or ``"harmonic"`` for every chain this call.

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
        """
        return self.pose_frame(self._targets(targets), warm=warm, deformer=deformer)

    def pose_frame(
        self,
        targets: list[np.ndarray | None],
        *,
        warm: Pose | None = None,
        deformer: str | None = None,
        out: tuple[np.ndarray, np.ndarray] | None = None,
    ) -> Pose:
        """:meth:`pose` for already checked targets.

        ``targets`` holds one per chain, in rig order, None for a chain that keeps its rest
        pose; ``out`` optionally gives the (V, 3) arrays to write positions and normals into,
        which must hold the rest positions and normals (only what moves is written).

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
        sk = self.character.skeleton
        n = len(self.bindings)
        solved: list[ChainPose | None] = [None] * n
        world = None if sk is None else self._rest_world.copy()
        changed = None if sk is None else np.zeros(len(sk), dtype=bool)
        pinned: dict[int, np.ndarray] = {}
        for i in self._order:
            b = self.bindings[i]
            carrier = self._carrier(b, world)
            prev = warm.chains[i].ik if warm is not None and len(warm.chains) == n else None
            chain_pose = self._solve_chain(b, targets[i], carrier, prev)
            solved[i] = chain_pose
            moves = chain_pose.ik is not self._rest_results[b.name] or carrier is not _IDENTITY
            if b.joint_ids is not None and sk is not None and world is not None and moves:  # world: None iff sk is
                pinned.update(self._chain_world(b, chain_pose, carrier))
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
        if (
            b.parent < 0
            or world is None
            or not self._blend.moved[b.parent]
            or np.array_equal(world[b.parent], self._rest_world[b.parent])
        ):
            return _IDENTITY  # exactly: a chain below a chain at rest is at rest too
        return Motor.from_matrix(world[b.parent] @ self._rest_world_inv[b.parent])

    def _solve_chain(
        self, b: ChainBinding, target: np.ndarray | None, carrier: Motor, warm: IKResult | None
    ) -> ChainPose:
        """FABRIK in the chain's rest space.

        A warm solve that misses or jumps is retried from rest, and :func:`nearest_candidate`
        keeps the warm, the cold or the previous frame's solution: the best one the target's
        motion explains (FABRIK creeps toward targets near full reach from a bent start, and
        a solve may land in another configuration: a jump).
        """
        inv = carrier.inv()
        if target is None:
            local = b.rest_effector
            target = carrier.apply(local)
        else:
            local = inv.apply(target)
        if self._at_rest(b, local, warm):  # nothing to solve: the rest pose, exactly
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
            )
        pole = None if b.pole is None else inv.apply(b.pole)
        res = b.chain.solve(local, tolerance=b.tolerance, max_iterations=b.max_iterations, initial=warm, pole=pole)
        if warm is not None and not (res.reached and is_explained(res, warm, local, b.tolerance)):
            cold = b.chain.solve(local, tolerance=b.tolerance, max_iterations=b.max_iterations, pole=pole)
            res = nearest_candidate([res, cold], warm, local, b.tolerance)
        positions = np.asarray(res.positions)
        fit = b.keys_fit.fit(res.rotations(), positions)
        motions = carrier * ((b.base * Motor.exp(fit.key_logs)) * b.rest_keys.inv())
        path = (b.base * Motor.exp(self._path_w[b.name] @ fit.key_logs)).apply(self._path_bound[b.name])
        return ChainPose(
            b.name,
            carrier.apply(positions),
            np.array(target, dtype=np.float64),
            float(res.error),
            bool(res.reached),
            fit.key_logs,
            motions,
            carrier,
            carrier.apply(path),
            float(fit.max_residual),
            res,
        )

    def _at_rest(self, b: ChainBinding, local_target: np.ndarray, warm: IKResult | None) -> bool:
        """Whether the chain's answer is its rest pose.

        It is when the target is the rest effector (to rounding) and the chain starts from
        rest. FABRIK itself would not always keep a straight limb there (it tilts a stretched
        chain toward its pole to unstick it).
        """
        rest = self._rest_results[b.name]
        if np.linalg.norm(local_target - rest.positions[-1]) > 1e-12 * b.chain.length:
            return False
        return warm is None or warm is rest or np.array_equal(warm.positions, rest.positions)

    def _chain_world(self, b: ChainBinding, pose: ChainPose, carrier: Motor) -> dict[int, np.ndarray]:
        """Posed world transforms of the chain's joints.

        They are G · D_i · rest_i, with D_i the IK joint motion (rotation R_i about the joint,
        which moves to p_i); with ``orientation = "hold"`` the tip keeps its rest world rotation.
        """
        assert b.joint_ids is not None
        rot = pose.ik.rotations()
        pos = np.asarray(pose.ik.positions)
        d = rigid_matrix(rot, pos - np.einsum("nij,nj->ni", rot, b.rest_points))
        if carrier is not _IDENTITY:
            d = carrier.as_matrix() @ d
        out = {j: d[i] @ self._rest_world[j] for i, j in enumerate(b.joint_ids)}
        if b.spec.orientation == "hold":
            j = b.joint_ids[-1]
            out[j][:3, :3] = self._rest_world[j, :3, :3]
        return out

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
        p, nrm, touched = bl.apply(deltas, changed)
        at_rest = [
            c.ik is self._rest_results[b.name] and c.carrier is _IDENTITY
            for b, c in zip(self.bindings, chains, strict=True)
        ]
        for i, still in enumerate(at_rest):
            if not still:
                touched[bl.rows[i]] = True
        for i, (b, c) in enumerate(zip(self.bindings, chains, strict=True)):
            rows, s = bl.rows[i], b.share[:, None]
            if at_rest[i]:  # the deformer's rest is exact: it adds its share of the rest, where it matters
                sel = touched[rows]
                p[rows[sel]] += s[sel] * bl.rest[rows[sel]]
                nrm[rows[sel]] += s[sel] * bl.rest_normals[rows[sel]]
                continue
            if c.ik is self._rest_results[b.name]:  # at rest, carried by its parent
                dp, dn = bl.rest[rows], bl.rest_normals[rows]
            else:
                dp, dn = self.chain_deformer(i, self._kind(i, deformer)).deform(c.key_logs)
            if c.carrier is not _IDENTITY:
                dp = c.carrier.apply(dp)
                dn = c.carrier.apply_vector(dn)
            p[rows] += s * dp
            nrm[rows] += s * dn
        # rows nothing moved keep the exact rest values the output arrays hold
        rows = np.flatnonzero(touched)
        out = bl.vertices[rows]
        positions[out] = p[rows]
        length = np.linalg.norm(nrm[rows], axis=1, keepdims=True)
        normals[out] = np.divide(nrm[rows], length, out=bl.rest_normals[rows].copy(), where=length > 1e-300)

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

    # ------------------------------------------------------------------ baking
    def tracks(self) -> dict[str, Track]:
        """Each chain's track from the rig file.

        Chains that have none get the scripted track (:func:`rigkit.rig.scripted.default_tracks`).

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
            ``"morph"``, ``"pca"`` or ``"skin"`` (default: the rig file's ``encoding``).
        name : str, optional
            The glTF scene's name.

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
        return export(self, path, frames, tracks=track, encoding=encoding, name=name)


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
