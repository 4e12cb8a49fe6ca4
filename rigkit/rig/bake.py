"""Baking a rig's tracks into frames, and writing them as an animated glTF.

:func:`bake` poses every frame of the chains' tracks (each frame warm-started from the
previous one) into preallocated arrays; :func:`export` writes baked frames in one of the
glTF encodings (:mod:`rigkit.gltf.export`). Both are functions over the rig's public API.
"""

from __future__ import annotations

import io
import os
import time
import zipfile
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from rigkit import lazy
from rigkit.algebra import Motor, rigid_matrix
from rigkit.atomic import transaction
from rigkit.errors import RigError
from rigkit.rig.track import Track

if TYPE_CHECKING:
    from scipy.spatial.transform import Rotation

    from rigkit.gltf import ExportReport, export_animation
else:  # imported at first use: a start-up from the cache calls none of it (rigkit.lazy)
    Rotation = lazy.attribute("scipy.spatial.transform", "Rotation")
    export_animation = lazy.attribute("rigkit.gltf", "export_animation")  # the export's, not a frame's

if TYPE_CHECKING:  # the rig calls these functions: a runtime import would be a cycle
    from rigkit.rig.rig import Pose, Rig

#: the most frames one bake makes unless ``max_frames`` says otherwise
MAX_FRAMES = 100_000
#: the most bytes the baked position and normal arrays may take unless ``max_bytes`` says otherwise
MAX_BYTES = 8 << 30


@dataclass(frozen=True, eq=False)
class Frames:
    """Baked frames of a rig.

    ``times`` (F,); ``positions``/``normals`` (F, V, 3); ``chains`` (C,) names; ``targets``
    (F, C, 3) each chain's IK target in world space; ``errors`` (F, C) effector distances;
    ``key_logs`` one (F, K_c, 6) array per chain; ``carriers`` (F, C, 8) each chain's carrying
    motion (its root parent joint's motion from rest); ``skeleton`` (F, J, 4, 4) posed world
    transforms of every joint, or None for a character without a skeleton; ``twists``
    (F, C, 2) each chain's twist at its root and tip in radians (:mod:`rigkit.rig.twist`), or
    None when no chain twists.

    Examples
    --------
    >>> from rigkit.rig import Rig, RigSpec, Track
    >>> from rigkit.shapes import skinned_tentacle
    >>> rig = Rig(skinned_tentacle(), RigSpec.single(root="t0", tip="t6", keys=4))
    >>> track = Track([0.0, 0.2], [[2.0, 0.0, 0.0], [1.7, 0.3, 0.0]])
    >>> frames = bake(rig, track, fps=10)
    >>> frames.chains, frames.times.shape, frames.positions.shape, frames.targets.shape
    (('chain',), (3,), (3, 768, 3), (3, 1, 3))
    >>> frames.key_logs[0].shape, frames.carriers.shape, frames.skeleton.shape
    ((3, 4, 6), (3, 1, 8), (3, 8, 4, 4))
    """

    times: np.ndarray
    positions: np.ndarray
    normals: np.ndarray
    chains: tuple[str, ...]
    targets: np.ndarray
    errors: np.ndarray
    key_logs: tuple[np.ndarray, ...]
    carriers: np.ndarray
    skeleton: np.ndarray | None
    seconds_per_frame: float = 0.0
    twists: np.ndarray | None = None


def frame_times(
    tracks: Mapping[str, Track], fps: float, duration: float | None, *, max_frames: int = MAX_FRAMES
) -> np.ndarray:
    """Frame times 0, 1/fps, … over ``duration`` (default: the longest track).

    The limits are checked before anything is allocated.

    Parameters
    ----------
    tracks : dict of str to Track
        The tracks; the longest sets the default duration.
    fps : float
        Frames per second.
    duration : float or None
        Length in seconds; None: the longest track's.
    max_frames : int, optional
        The most frames allowed (:class:`RigError` beyond).

    Returns
    -------
    numpy.ndarray
        (F,) frame times in seconds, the last at or just before ``duration``.

    Examples
    --------
    >>> from rigkit.rig import Track
    >>> frame_times({"chain": Track([0.0, 0.5], [[0, 0, 0], [1, 0, 0]])}, 4, None).tolist()
    [0.0, 0.25, 0.5]
    >>> frame_times({}, 10, 0.2).tolist()
    [0.0, 0.1, 0.2]
    """
    if isinstance(fps, bool) or not isinstance(fps, (int, float, np.integer, np.floating)):
        raise RigError(f"fps must be a number, got {type(fps).__name__}")
    if not (np.isfinite(fps) and fps > 0):
        raise RigError(f"fps must be positive, got {fps}")
    if duration is None:
        duration = max(t.duration for t in tracks.values())
    if isinstance(duration, bool) or not (np.isfinite(duration) and duration >= 0):
        raise RigError(f"duration must be a non-negative number, got {duration}")
    count = float(np.floor(duration * fps + 1e-9)) + 1
    if count > max_frames:
        raise RigError(
            f"{duration:g} s at {fps:g} fps is {count:.0f} frames, more than the limit of {max_frames}; "
            "lower fps or duration, or raise max_frames (--max-frames)"
        )
    return np.arange(int(count)) / float(fps)


def bake(
    rig: Rig,
    tracks: Track | Mapping[str, Track] | None = None,
    *,
    fps: float | None = None,
    duration: float | None = None,
    progress: Callable[[int, int], None] | None = None,
    max_frames: int = MAX_FRAMES,
    max_bytes: int = MAX_BYTES,
) -> Frames:
    """Pose every frame of the chains' tracks.

    Parameters
    ----------
    rig : the rig.
    tracks : ``{chain name: Track}`` (a chain not given keeps its rest pose relative to its
        parent), one Track for the first chain, or None for the rig's own (:meth:`Rig.tracks`).
    fps, duration : frame rate and length (default: the rig file's, else 30 fps over the
        longest track).
    progress : called with (frames done, frames in all) after each frame.
    max_frames, max_bytes : limits checked before the frame arrays are allocated.

    Returns
    -------
    Frames
        Every frame's positions, normals, targets, errors, key logs and skeleton.

    Examples
    --------
    >>> from rigkit.rig import Rig, RigSpec, Track
    >>> from rigkit.shapes import skinned_tentacle
    >>> rig = Rig(skinned_tentacle(), RigSpec.single(root="t0", tip="t6", keys=4))
    >>> track = Track([0.0, 0.2], [[2.0, 0.0, 0.0], [1.7, 0.3, 0.0]])
    >>> calls = []
    >>> frames = bake(rig, {"chain": track}, fps=10, progress=lambda done, total: calls.append(done))
    >>> frames.times.tolist(), calls
    ([0.0, 0.1, 0.2], [1, 2, 3])
    >>> bool(frames.errors.max() < 1e-3)
    True
    """
    rig.reset_deformers()  # the frames depend on the rig and the tracks, not on earlier poses
    if tracks is None:
        chosen = rig.tracks()
    elif isinstance(tracks, Track):
        chosen = {rig.chain_names[0]: tracks}
    else:
        chosen = dict(tracks)
        unknown = set(chosen) - set(rig.chain_names)
        if unknown:
            raise RigError(f"tracks for unknown chain(s) {sorted(unknown)} (chains: {', '.join(rig.chain_names)})")
    fps = rig.spec.fps if fps is None else fps
    duration = rig.spec.duration if duration is None else duration
    if duration is None:
        duration = rig.base_duration  # a rig on a clip takes the clip's length (None: the tracks')
    times = frame_times(chosen, fps, duration, max_frames=max_frames)
    F, V, C = len(times), rig.character.n_vertices, len(rig.chain_names)
    need = 2 * F * V * 3 * 8
    if need > max_bytes:
        raise RigError(
            f"{F} frames of {V} vertices need {need / 2**30:.1f} GiB, more than the limit of "
            f"{max_bytes / 2**30:.1f} GiB; bake fewer frames or raise max_bytes"
        )
    given = {name: chosen[name].at(times) for name in rig.chain_names if name in chosen}
    # chains with orientation = "track": their tips' world rotations, frame by frame
    turned = {name: r.matrices(times) for name, r in rig.rotation_tracks().items()}
    targets = np.empty((F, C, 3))
    positions = np.repeat(rig.rest_positions[None], F, axis=0)
    normals = np.repeat(np.asarray(rig.character.normals, dtype=np.float64)[None], F, axis=0)
    errors = np.empty((F, C))
    keys = [np.empty((F, b.n_keys, 6)) for b in rig.bindings]
    carriers = np.empty((F, C, 8))
    J = len(rig.character.skeleton) if rig.character.skeleton is not None else 0
    skeleton = np.empty((F, J, 4, 4)) if J else None
    twisted = any(c.twist is not None and c.twist.active for c in rig.spec.chains)
    twists = np.zeros((F, C, 2)) if twisted else None
    # On a base clip the rig file's offset targets are offsets from the effector in the clip
    # at that time, not from the rest effector their tracks were resolved with.
    offsets = [
        i for i, c in enumerate(rig.spec.chains) if tracks is None and (c.track is None or c.track.space == "offset")
    ]
    rest_effectors = np.array([b.rest_effector for b in rig.bindings])
    # the rig's own "carried" tracks are in their chains' rest space; tracks given here are world
    carried = rig.carried if tracks is None and any(rig.carried) else None
    warm: Pose | None = None
    t0 = time.perf_counter()
    for f in range(F):
        frame_targets = [given[name][f] if name in given else None for name in rig.chain_names]
        base = rig.base_pose(times[f])
        if base is not None and offsets:
            shift = rig.base_effectors(base) - rest_effectors
            for i in offsets:
                target = frame_targets[i]
                if target is not None:
                    frame_targets[i] = target + shift[i]
        turns = [turned[name][f] if name in turned else None for name in rig.chain_names] if turned else None
        warm = rig.pose_frame(
            frame_targets, warm=warm, out=(positions[f], normals[f]), base=base, rotations=turns, carried=carried
        )
        for c, cp in enumerate(warm.chains):
            targets[f, c] = cp.target
            errors[f, c] = cp.error
            keys[c][f] = cp.key_logs
            carriers[f, c] = cp.carrier.as_array()
            if twists is not None and cp.twist is not None:
                twists[f, c] = cp.twist
        if skeleton is not None and warm.skeleton is not None:
            skeleton[f] = warm.skeleton
        if progress is not None:
            progress(f + 1, F)
    spf = (time.perf_counter() - t0) / max(1, F)
    return Frames(
        times, positions, normals, rig.chain_names, targets, errors, tuple(keys), carriers, skeleton, spf, twists
    )


def skin_frames(rig: Rig, frames: Frames) -> tuple[Motor, np.ndarray]:
    """The ``skin`` encoding's joints for baked frames: motions (F, J′) and weights (V, J′).

    The joints are the character's own skeleton joints (their motions from rest; the skin
    weight on no chain bone), then, per chain, joints along the chain's path (the path's
    motion from rest, S(u) S̃⁰(u), carried like the chain) weighted by the chain's share:
    two per bone with hat weights for the spline deformer, one per key for the harmonic one.

    Parameters
    ----------
    rig : Rig
        The rig the frames were baked on.
    frames : Frames
        Its baked frames.

    Returns
    -------
    motions : Motor
        (F, J′) each joint's motion from rest per frame.
    weights : numpy.ndarray
        (V, J′) skin weights; each row sums to one.

    Examples
    --------
    >>> from rigkit.rig import Rig, RigSpec, Track
    >>> from rigkit.shapes import skinned_tentacle
    >>> rig = Rig(skinned_tentacle(), RigSpec.single(root="t0", tip="t6", keys=4))
    >>> track = Track([0.0, 0.2], [[2.0, 0.0, 0.0], [1.7, 0.3, 0.0]])
    >>> import numpy as np
    >>> motions, weights = skin_frames(rig, bake(rig, track, fps=10))
    >>> motions.shape, weights.shape
    ((3, 21), (768, 21))
    >>> bool(np.allclose(weights.sum(axis=1), 1.0))
    True
    """
    char = rig.character
    F, V = len(frames.times), char.n_vertices
    if frames.skeleton is not None and char.skeleton is not None:
        rest_world = np.asarray(char.skeleton.rest_world)
        delta = frames.skeleton @ np.linalg.inv(rest_world)
        if not np.allclose(np.swapaxes(delta[..., :3, :3], -1, -2) @ delta[..., :3, :3], np.eye(3), atol=1e-9):
            # a stretchy chain's joints scale, which these joints (motors) cannot: keep each
            # joint's rotation (the nearest, by scipy) and position; the report measures the rest
            rot = (
                Rotation.from_matrix(delta[..., :3, :3].reshape(-1, 3, 3))
                .as_matrix()
                .reshape((*delta.shape[:-2], 3, 3))
            )
            moved = frames.skeleton[..., :3, 3]
            delta = rigid_matrix(rot, moved - np.einsum("fjab,jb->fja", rot, rest_world[:, :3, 3]))
        motions = [Motor.from_matrix(delta).as_array()]
    else:
        motions = [Motor.identity((F, 1)).as_array()]
    weights = [rig.skeleton_weights()]
    for c, b in enumerate(rig.bindings):
        kind = rig.deformer_of(c)
        if kind == "spline":
            s = np.linspace(0.0, 1.0, 2 * b.chain.n_bones + 1)
            u = b.u
            cell = np.clip(np.searchsorted(s, u, side="right") - 1, 0, len(s) - 2)
            t = (u - s[cell]) / (s[cell + 1] - s[cell])
            w = np.zeros((len(u), len(s)))
            rows = np.arange(len(u))
            w[rows, cell] = 1.0 - t
            w[rows, cell + 1] += t
        else:
            s = b.basis.nodes
            hw = rig.chain_deformer(c, "harmonic").handle_weights
            assert hw is not None
            w = hw[b.region]
        full = np.zeros((V, len(s)))
        full[b.region] = b.share[:, None] * w
        weights.append(full)
        logs = frames.key_logs[c]
        carrier = Motor(frames.carriers[:, c])
        path = b.path_motions(logs, s, None if frames.twists is None else frames.twists[:, c])  # (F, S)
        motions.append((carrier.reshape(F, 1) * path).as_array())
    return Motor(np.concatenate(motions, axis=1)), np.concatenate(weights, axis=1)


def default_encoding(rig: Rig) -> str:
    """The encoding ``"auto"`` stands for: ``skin`` for a skinned character loaded from a file, else ``morph``.

    ``skin`` then animates the file's own skeleton; a character built in code has no file
    to keep, and its exact ``morph`` encoding stays the default.

    Examples
    --------
    >>> from rigkit.rig import Rig, RigSpec
    >>> from rigkit.shapes import skinned_tentacle
    >>> default_encoding(Rig(skinned_tentacle(), RigSpec.single(root="t0", tip="t6", keys=4)))
    'morph'
    """
    c = rig.character
    return "skin" if c.skeleton is not None and c.source is not None else "morph"


def export(
    rig: Rig,
    path: str | os.PathLike,
    frames: Frames | None = None,
    *,
    tracks: Track | Mapping[str, Track] | None = None,
    encoding: str | None = None,
    name: str = "rigkit",
    tolerance: float = 1e-4,
    max_targets: int = 8,
    compress: bool = False,
    quantize: bool = False,
) -> ExportReport:
    """Bake (unless ``frames`` are given) and write an animated glTF; returns the export report.

    A character loaded from a file is exported onto its own document: its skeleton, other
    animations, meshes, materials and textures are kept and the take is added as the
    animation ``name`` (:mod:`rigkit.gltf.rewrite`). There ``skin`` animates the file's own
    joints from the posed skeleton, and ``skin+morph`` adds the correctives that make it
    play the deformer's exact frames.

    Parameters
    ----------
    rig : Rig
        The rig.
    path : str or os.PathLike
        The ``.glb`` or ``.gltf`` file to write.
    frames : Frames, optional
        Already baked frames; default: bake ``tracks``.
    tracks : Track or dict of str to Track, optional
        The tracks to bake when no ``frames`` are given.
    encoding : str, optional
        ``"morph"``, ``"pca"``, ``"skin"``, ``"skin+morph"`` or ``"auto"``
        (:func:`default_encoding`); default: the rig file's ``encoding``.
    name : str, optional
        The new animation's name.
    tolerance, max_targets : float, int, optional
        The compression bound (max vertex error relative to the bounding-box diagonal) and
        the most morph targets, for ``pca`` and compressed ``skin+morph``.
    compress : bool, optional
        Compress the ``skin+morph`` correctives like ``pca``.
    quantize : bool, optional
        Store morph position deltas as int16, each target scaled to its largest delta
        (``KHR_mesh_quantization``).

    Returns
    -------
    ExportReport
        What was written and how close it is to the exact frames.

    Examples
    --------
    >>> from rigkit.rig import Rig, RigSpec, Track
    >>> from rigkit.shapes import skinned_tentacle
    >>> rig = Rig(skinned_tentacle(), RigSpec.single(root="t0", tip="t6", keys=4))
    >>> track = Track([0.0, 0.2], [[2.0, 0.0, 0.0], [1.7, 0.3, 0.0]])
    >>> import os, tempfile
    >>> path = os.path.join(tempfile.mkdtemp(), "tentacle.glb")
    >>> report = export(rig, path, tracks=track, encoding="skin")
    >>> os.path.exists(path), report.encoding
    (True, 'skin')
    """
    frames = bake(rig, tracks) if frames is None else frames
    encoding = rig.spec.encoding if encoding is None else encoding
    if encoding == "auto":
        encoding = default_encoding(rig)
    sourced = rig.character.source is not None and frames.skeleton is not None
    skin = skin_frames(rig, frames) if encoding == "skin" and not sourced else None
    return export_animation(
        path,
        rig.character,
        frames.times,
        frames.positions,
        frames.normals,
        encoding=encoding,
        name=name,
        skin=skin,
        skeleton=frames.skeleton,
        tolerance=tolerance,
        max_targets=max_targets,
        compress=compress,
        quantize=quantize,
    )


def frames_npz(frames: Frames) -> bytes:
    """The exact frames as ``.npz`` bytes (what ``rigkit bake --save-frames`` writes).

    The archive holds ``times`` (F,), ``positions`` (F, V, 3) float32, ``chains`` (C,) and
    ``targets`` (F, C, 3). Its bytes depend on the frames only: ``numpy.savez`` stamps each
    member with the current time, which would make two bakes of one take differ, so every
    member here carries the zip format's earliest date instead.

    Parameters
    ----------
    frames : Frames
        Baked frames.

    Returns
    -------
    bytes
        An uncompressed ``.npz`` archive that ``numpy.load`` reads.

    Examples
    --------
    >>> import io
    >>> from rigkit.rig import Rig, RigSpec, Track
    >>> from rigkit.shapes import skinned_tentacle
    >>> rig = Rig(skinned_tentacle(), RigSpec.single(root="t0", tip="t6", keys=4))
    >>> frames = bake(rig, Track([0.0, 0.2], [[2.0, 0.0, 0.0], [1.7, 0.3, 0.0]]), fps=10)
    >>> data = np.load(io.BytesIO(frames_npz(frames)))
    >>> sorted(data.files), data["positions"].shape, frames_npz(frames) == frames_npz(frames)
    (['chains', 'positions', 'targets', 'times'], (3, 768, 3), True)
    """
    members = {
        "times": frames.times,
        "positions": frames.positions.astype(np.float32),
        "chains": np.array(frames.chains),
        "targets": frames.targets,
    }
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", zipfile.ZIP_STORED) as zf:
        for name, array in members.items():
            info = zipfile.ZipInfo(name + ".npy", date_time=(1980, 1, 1, 0, 0, 0))
            member = io.BytesIO()
            np.lib.format.write_array(member, np.asanyarray(array), allow_pickle=False)
            zf.writestr(info, member.getvalue())
    return buf.getvalue()


@dataclass(frozen=True, eq=False)
class Take:
    """One take baked and written by :func:`bake_to_files`.

    ``frames`` the baked frames, ``report`` the export's report, ``bake_seconds`` and
    ``export_seconds`` the wall time of each step (the export's includes the frames file).

    Examples
    --------
    >>> Take.__dataclass_fields__.keys()
    dict_keys(['frames', 'report', 'bake_seconds', 'export_seconds'])
    """

    frames: Frames
    report: ExportReport
    bake_seconds: float
    export_seconds: float


def bake_to_files(
    rig: Rig,
    out: str | os.PathLike,
    *,
    tracks: Track | Mapping[str, Track] | None = None,
    fps: float | None = None,
    duration: float | None = None,
    encoding: str | None = None,
    save_frames: str | os.PathLike | None = None,
    progress: Callable[[int, int], None] | None = None,
    **export_options: Any,
) -> Take:
    """Bake a take and write its glTF (and its frames), all committed together.

    What ``rigkit bake`` and every job of ``rigkit batch`` do: :func:`bake`, :func:`export`
    to ``out`` and, when asked, :func:`frames_npz` to ``save_frames``, in one
    :func:`rigkit.atomic.transaction`, so a failure or an interruption at any point leaves
    every existing output untouched and no partial file.

    Parameters
    ----------
    rig : Rig
        The rig.
    out : str or os.PathLike
        The ``.glb`` or ``.gltf`` file to write.
    tracks : Track or dict of str to Track, optional
        The tracks (default: the rig's own, :meth:`Rig.tracks`).
    fps, duration : float, optional
        As for :func:`bake` (default: the rig file's).
    encoding : str, optional
        As for :func:`export` (default: the rig file's).
    save_frames : str or os.PathLike, optional
        Also write the exact frames there (``.npz``).
    progress : callable, optional
        Called with (frames done, frames in all) after each frame.
    **export_options
        ``tolerance``, ``max_targets``, ``compress``, ``quantize``: as for :func:`export`.

    Returns
    -------
    Take
        The frames, the export report and the timings.

    Examples
    --------
    >>> import os, tempfile
    >>> from rigkit.rig import Rig, RigSpec, Track
    >>> from rigkit.shapes import skinned_tentacle
    >>> rig = Rig(skinned_tentacle(), RigSpec.single(root="t0", tip="t6", keys=4))
    >>> folder = tempfile.mkdtemp()
    >>> take = bake_to_files(
    ...     rig, os.path.join(folder, "take.glb"), tracks=Track([0.0, 0.2], [[2.0, 0.0, 0.0], [1.7, 0.3, 0.0]]),
    ...     fps=10, save_frames=os.path.join(folder, "take.npz"))
    >>> sorted(os.listdir(folder)), take.report.frames
    (['take.glb', 'take.npz'], 3)
    """
    with transaction() as tx:
        t0 = time.perf_counter()
        frames = bake(rig, tracks, fps=fps, duration=duration, progress=progress)
        t1 = time.perf_counter()
        report = export(rig, out, frames, encoding=encoding, **export_options)
        if save_frames is not None:
            tx.write(save_frames, frames_npz(frames))
        t2 = time.perf_counter()
    return Take(frames, report, t1 - t0, t2 - t1)


__all__ = [
    "MAX_BYTES",
    "MAX_FRAMES",
    "Frames",
    "Take",
    "bake",
    "bake_to_files",
    "default_encoding",
    "export",
    "frame_times",
    "frames_npz",
    "skin_frames",
]
