"""The rig frame against a numpy 4-influence linear-blend-skinning pass, timed in alternation.

The rig frame is every chain's FABRIK solve + key-motor fit + deform + normals; the
skinning pass covers the whole mesh.

Rows:

- the embedded default character with all six chains (tail, neck and a front leg moving
  along the default tracks, the other legs holding), goal 1.5;
- a skinned humanoid — CesiumMan, from the development models the tests use, subdivided twice,
  skin weights interpolated — rigged with both arms and both legs from its ``rigkit init``
  starter rig, goal 1.5;
- ``rigkit bake``'s work for a 2-chain, 120-frame take on CesiumMan (load, bake, export
  morph) against loading the file and writing the same frames as morph targets alone.

The LBS reference gathers each vertex's four joint matrices (float64) and applies their
blend: the per-frame work of a game engine's CPU skinning in numpy.
"""

from __future__ import annotations

import dataclasses
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from rigkit.gltf import export_animation, load_character
from rigkit.model import Character
from rigkit.rig import Rig, RigSpec, TrackSpec, default_rig
from rigkit.rig.limbs import starter_rig_toml

from ._util import best_interleaved, record

GOAL = 1.5


def models_folder() -> Path:
    """Where the tests find the real third-party characters (``tests/support/models.py`` says)."""
    tests = Path(__file__).resolve().parents[1] / "tests"
    if str(tests) not in sys.path:
        sys.path.insert(0, str(tests))
    from support.models import MODELS

    return Path(MODELS)


def lbs4(character: Character, rng: np.random.Generator):
    """A 4-influence float64 LBS pass over the whole mesh with random joint motions."""
    idx = np.ascontiguousarray(np.asarray(character.joints)[:, :4])
    w = np.ascontiguousarray(np.asarray(character.weights)[:, :4])
    J = len(character.skeleton) if character.skeleton is not None else 1
    q = rng.normal(size=(J, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    from scipy.spatial.transform import Rotation

    mats = np.zeros((J, 3, 4))
    mats[:, :, :3] = Rotation.from_quat(q).as_matrix()
    mats[:, :, 3] = rng.normal(size=(J, 3))
    pts, nrm = np.asarray(character.vertices), np.asarray(character.normals)

    def run() -> None:
        a = np.einsum("vk,vkij->vij", w, mats[idx])
        p = np.einsum("vij,vj->vi", a[:, :, :3], pts) + a[:, :, 3]
        n = np.einsum("vij,vj->vi", a[:, :, :3], nrm)
        n /= np.linalg.norm(n, axis=1, keepdims=True)
        return p

    return run


def frames_of(rig: Rig, n: int):
    """A function that poses ``n`` frames of the rig's tracks in order, warm-started."""
    tracks = rig.tracks()
    duration = max(t.duration for t in tracks.values())
    times = np.linspace(0.0, duration, n)
    targets = [[tracks[name].at(t) for name in rig.chain_names] for t in times]
    out = (rig.rest_positions.copy(), np.asarray(rig.character.normals).copy())

    def run() -> None:
        pose = None
        for tg in targets:
            pose = rig.pose_frame(tg, warm=pose, out=out)

    return run


def subdivide(c: Character, times: int) -> Character:
    """Midpoint subdivision (each triangle into four), skin weights and UVs interpolated.

    The edge midpoints are shared, so seams stay seams.
    """
    V, F = np.asarray(c.vertices), np.asarray(c.faces)
    W = c.dense_weights()
    uv = None if c.uvs is None else np.asarray(c.uvs)
    for _ in range(times):
        e = np.sort(np.concatenate([F[:, [0, 1]], F[:, [1, 2]], F[:, [2, 0]]]), axis=1)
        uniq, inv = np.unique(e, axis=0, return_inverse=True)
        mid = len(V) + inv.reshape(3, -1).T  # (F, 3): midpoints of edges 01, 12, 20
        V = np.vstack([V, 0.5 * (V[uniq[:, 0]] + V[uniq[:, 1]])])
        W = np.vstack([W, 0.5 * (W[uniq[:, 0]] + W[uniq[:, 1]])])
        if uv is not None:
            uv = np.vstack([uv, 0.5 * (uv[uniq[:, 0]] + uv[uniq[:, 1]])])
        a, b, d = F[:, 0], F[:, 1], F[:, 2]
        m01, m12, m20 = mid[:, 0], mid[:, 1], mid[:, 2]
        F = np.concatenate(
            [
                np.stack([a, m01, m20], 1),
                np.stack([m01, b, m12], 1),
                np.stack([m20, m12, d], 1),
                np.stack([m01, m12, m20], 1),
            ]
        )
    top = np.argsort(-W, axis=1)[:, :4]
    tw = np.take_along_axis(W, top, axis=1)
    return Character(
        vertices=V,
        faces=F,
        uvs=uv,
        materials=c.materials,
        skeleton=c.skeleton,
        joints=top,
        weights=tw,
        name=f"{c.name} x{4**times}",
    )


def humanoid_rig(character: Character, chains: tuple[str, ...]) -> Rig:
    spec = RigSpec.from_toml(starter_rig_toml(character, None))
    rest = TrackSpec((0.0,), ((0.0, 0.0, 0.0),), "linear")
    return Rig(
        character,
        dataclasses.replace(
            spec, chains=tuple(c if c.name in chains else dataclasses.replace(c, track=rest) for c in spec.chains)
        ),
    )


def frame_row(name: str, rig: Rig, n_frames: int, rounds: int, rng: np.random.Generator) -> dict:
    ours, ref = best_interleaved(frames_of(rig, n_frames), lbs4(rig.character, rng), rounds)
    per = ours / n_frames
    return record(
        f"rig frame, {name}",
        per * 1e3,
        "ms",
        reference="numpy 4-influence LBS, whole mesh",
        reference_value=ref * 1e3,
        goal=GOAL,
        lbs4_ms=ref * 1e3,
    )


def run(quick: bool) -> list[dict]:
    rng = np.random.default_rng(0)
    n_frames, rounds = (10, 2) if quick else (60, 5)
    rows = []
    rig = default_rig(0.4 if quick else 1.0)
    rows.append(frame_row(f"default character, 6 chains ({rig.character.n_vertices:,} v)", rig, n_frames, rounds, rng))
    cesium = models_folder() / "CesiumMan.glb"
    if not cesium.is_file():
        print(f"bench_rig: {cesium} not found; the humanoid rows are skipped")
        return rows
    base = load_character(cesium)
    humanoid = subdivide(base, 1 if quick else 2)
    rig = humanoid_rig(humanoid, ("left_arm", "right_arm", "left_leg", "right_leg"))
    rows.append(frame_row(f"humanoid, 4 chains ({humanoid.n_vertices:,} v)", rig, n_frames, rounds, rng))

    # rigkit bake of a 2-chain 120-frame take (load + bake + export) against load + export alone
    frames_n = 30 if quick else 120
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "take.glb"

        def bake() -> None:
            c = load_character(cesium)
            r = humanoid_rig(c, ("left_arm", "right_leg"))
            f = r.bake(fps=frames_n / 4.0, duration=4.0 * (frames_n - 1) / frames_n)
            r.export(out, f, encoding="morph")

        c0 = load_character(cesium)
        r0 = humanoid_rig(c0, ("left_arm", "right_leg"))
        f0 = r0.bake(fps=frames_n / 4.0, duration=4.0 * (frames_n - 1) / frames_n)

        def write_only() -> None:
            c = load_character(cesium)
            export_animation(out, c, f0.times, f0.positions, f0.normals, encoding="morph")

        t0 = time.perf_counter()
        ours, ref = best_interleaved(bake, write_only, 2 if quick else 3)
        rows.append(
            record(
                f"rigkit bake, CesiumMan 2 chains {len(f0.times)} frames",
                ours,
                "s",
                reference="load + write the same morph frames",
                reference_value=ref,
                seconds_in_bench=time.perf_counter() - t0,
            )
        )
    return rows
