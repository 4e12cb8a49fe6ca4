"""IK over a character's own clip against playing the clip alone, timed in alternation.

Rows (the Fox of the development models, its ``rigkit init`` rig on the ``Walk`` clip):

- sampling the clip's skeleton pose (``Clip.pose``) against the same number of
  ``Skeleton.pose`` forward-kinematics passes from rest: what reading a clip costs per frame;
- a frame of the rig on the clip (``Rig.pose_frame(..., base=)``: the neck chain looking at a
  moving target, the six other chains following the clip) against the clip's own pose and
  linear-blend skinning (``Clip.pose`` + ``skin_points``): what IK on top of the clip adds.
"""

from __future__ import annotations

import dataclasses
import time

import numpy as np

from rigkit.gltf import load_character
from rigkit.gltf.animation import clips
from rigkit.gltf.container import read_document
from rigkit.gltf.skinning import skin_points
from rigkit.rig import Rig, TrackSpec
from rigkit.rig.limbs import starter_rig_toml
from rigkit.rig.spec import RigSpec

from ._util import best_interleaved, record
from .bench_rig import models_folder

ZERO = TrackSpec((0.0,), ((0.0, 0.0, 0.0),), "linear", "offset")
LOOK = TrackSpec((0.0, 0.35, 0.7), ((0.0, 0.0, 0.0), (0.0, 8.0, 6.0), (0.0, 0.0, 0.0)), "cubic", "offset")


def run(quick: bool) -> list[dict]:
    fox = models_folder() / "Fox.glb"
    if not fox.is_file():
        print(f"bench_clips: {fox} not found; skipped")
        return []
    n_frames, rounds = (5, 2) if quick else (22, 5)
    character = load_character(fox)
    found = clips(read_document(fox))
    walk = next(c for c in found if c.name == "Walk")
    spec = RigSpec.from_toml(starter_rig_toml(character, fox.name))
    chains = tuple(dataclasses.replace(c, track=LOOK if c.name == "neck" else ZERO) for c in spec.chains)
    rig = Rig(character, dataclasses.replace(spec, chains=chains, base="Walk", loop=True), clips=found)
    times = np.linspace(0.0, walk.duration, n_frames)
    sk = character.skeleton
    assert sk is not None and character.joints is not None and character.weights is not None
    rest_inv = np.linalg.inv(sk.rest_world)
    tracks = rig.tracks()
    rest_eff = np.array([b.rest_effector for b in rig.bindings])
    frames = []
    for t in times:  # the targets as bake makes them: offsets from the effectors in the clip
        base = rig.base_pose(t)
        shift = rig.base_effectors(base) - rest_eff
        frames.append((base, [tracks[n].at(t) + shift[i] for i, n in enumerate(rig.chain_names)]))

    def sample_clip() -> None:
        for t in times:
            walk.pose(sk, t)

    def forward_kinematics() -> None:
        for _ in times:
            sk.pose({0: sk.rest_world[0]})

    def rig_frames() -> None:
        for base, targets in frames:
            rig.pose_frame(targets, base=base)

    def clip_frames() -> None:
        for t in times:
            skin_points(walk.pose(sk, t) @ rest_inv, character.joints, character.weights, character.vertices)

    rows = []
    t0 = time.perf_counter()
    ours, ref = best_interleaved(sample_clip, forward_kinematics, rounds)
    rows.append(
        record(
            f"Clip.pose, Fox Walk ({len(sk)} joints), per frame",
            ours / n_frames,
            "s",
            reference="Skeleton.pose from rest",
            reference_value=ref / n_frames,
            seconds_in_bench=time.perf_counter() - t0,
        )
    )
    t0 = time.perf_counter()
    ours, ref = best_interleaved(rig_frames, clip_frames, rounds)
    rows.append(
        record(
            f"rig frame on a clip, Fox 7 chains ({character.n_vertices:,} v)",
            ours / n_frames,
            "s",
            reference="the clip's pose + LBS alone",
            reference_value=ref / n_frames,
            seconds_in_bench=time.perf_counter() - t0,
        )
    )
    return rows
