"""IK on top of the character's own clips (``[track] base = "Walk"``).

Each frame starts from the clip's skeleton pose at that time; the chains' IK targets are
applied on top and every vertex is the character's own skinning under the posed skeleton.
Checked on the Fox walking while its neck follows a moving target:

- vertices with no weight on the neck chain (or below it) are the plain clip's, as three.js
  plays it, to 1e-6 of the bounding-box diagonal; the neck itself moves, towards the target;
- zero offsets everywhere give exactly the clip's pose (skeleton and vertices, bit for bit);
- the bake lasts the clip by default, a looping clip repeats, a chain may take its own clip;
- ``base``/``loop`` survive a rig-file round trip, and the command line bakes such a rig.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from rigkit.cli import main
from rigkit.errors import RigError
from rigkit.gltf.animation import clips
from rigkit.gltf.container import read_document
from rigkit.gltf.skinning import skin_points
from rigkit.rig import ChainSpec, Rig, RigSpec, TrackSpec
from support.models import load_model, model_path
from support.threejs import play

ZERO = TrackSpec((0.0,), ((0.0, 0.0, 0.0),), "linear", "offset")
#: the neck's target: up and forward of where the walk puts the head, and back
LOOK = TrackSpec((0.0, 0.35, 0.7), ((0.0, 0.0, 0.0), (0.0, 8.0, 6.0), (0.0, 0.0, 0.0)), "cubic", "offset")


@pytest.fixture(scope="module")
def fox(tmp_path_factory):
    out = tmp_path_factory.mktemp("fox") / "fox.rig.toml"
    assert main(["init", str(model_path("Fox.glb")), "--out", str(out)]) == 0
    spec = RigSpec.load(out)
    character = load_model("Fox.glb")
    return character, spec, clips(read_document(model_path("Fox.glb")))


def on_clip(spec: RigSpec, neck: TrackSpec, **settings) -> RigSpec:
    chains = tuple(dataclasses.replace(c, track=neck if c.name == "neck" else ZERO) for c in spec.chains)
    return dataclasses.replace(spec, chains=chains, **settings)


def clip_vertices(character, clip, times) -> np.ndarray:
    """The character's own skinning under the clip's pose (motions from rest)."""
    rest_inv = np.linalg.inv(character.skeleton.rest_world)
    return np.stack(
        [
            skin_points(
                clip.pose(character.skeleton, t) @ rest_inv, character.joints, character.weights, character.vertices
            )
            for t in times
        ]
    )


def below(character, joints) -> np.ndarray:
    """Vertices with skin weight on ``joints`` or their descendants."""
    sk = character.skeleton
    moving = set()
    for j in joints:
        moving |= {j, *sk.descendants(j).tolist()}
    hit = np.zeros(character.n_vertices, dtype=bool)
    for j in moving:
        hit |= ((character.joints == j) & (character.weights > 0)).any(axis=1)
    return hit


def test_the_fox_looks_at_a_moving_target_while_walking(fox, tmp_path):
    character, spec, found = fox
    walk = next(c for c in found if c.name == "Walk")
    rig = Rig(character, on_clip(spec, LOOK, base="Walk", loop=True), clips=found)
    frames = rig.bake(fps=30)
    assert frames.times[-1] == pytest.approx(walk.duration, abs=1 / 30)  # the clip's length by default
    wrapped = frames.times % walk.duration  # the clip loops: at its end it starts again
    shown = play(model_path("Fox.glb"), wrapped, clip=found.index(walk)).positions
    neck = rig.binding("neck")
    near = below(character, neck.joint_ids)
    assert (~near).sum() > 0.5 * character.n_vertices
    diag = character.diagonal
    far_gap = np.linalg.norm(frames.positions[:, ~near] - shown[:, ~near], axis=2).max()
    assert far_gap <= 1e-6 * diag, far_gap / diag
    near_gap = np.linalg.norm(frames.positions[:, near] - shown[:, near], axis=2).max()
    assert near_gap > 1e-2 * diag  # the head really turns away from the clip
    # the neck (one bone) points at its target: the effector lies on the ray root → target
    i = rig.chain_names.index("neck")
    root = frames.skeleton[:, neck.joint_ids[0], :3, 3]
    tip = np.array(
        [
            cp.points[-1]
            for cp in (
                rig.pose_frame(_targets(rig, frames, f), base=rig.base_pose(t)).chains[i]
                for f, t in enumerate(frames.times)
            )
        ]
    )
    to_target = frames.targets[:, i] - root
    to_tip = tip - root
    cos = np.einsum("fi,fi->f", to_target, to_tip) / np.linalg.norm(to_target, axis=1) / np.linalg.norm(to_tip, axis=1)
    assert cos.min() > 1 - 1e-6, cos.min()
    # the take exports through the frames: three.js plays the morph file as baked
    rig.export(tmp_path / "look.glb", frames, encoding="morph")
    played = play(tmp_path / "look.glb", frames.times).positions
    assert np.linalg.norm(played - frames.positions, axis=2).max() <= 1e-5 * diag


def _targets(rig, frames, f):
    return [frames.targets[f, c] for c in range(len(rig.chain_names))]


def test_zero_offsets_give_exactly_the_clip_pose(fox):
    character, spec, found = fox
    walk = next(c for c in found if c.name == "Walk")
    rig = Rig(character, on_clip(spec, ZERO, base="Walk"), clips=found)
    frames = rig.bake(fps=20)
    assert frames.times[-1] <= walk.duration < frames.times[-1] + 1 / 20
    for f, t in enumerate(frames.times):
        np.testing.assert_array_equal(frames.skeleton[f], walk.pose(character.skeleton, t))
    np.testing.assert_array_equal(frames.positions, clip_vertices(character, walk, frames.times))
    assert frames.errors.max() == 0.0
    shown = play(model_path("Fox.glb"), frames.times, clip=found.index(walk)).positions
    assert np.linalg.norm(frames.positions - shown, axis=2).max() <= 1e-6 * character.diagonal


def test_a_chain_may_take_its_own_clip(fox):
    character, spec, found = fox
    walk, run = (next(c for c in found if c.name == n) for n in ("Walk", "Run"))
    spec = on_clip(spec, dataclasses.replace(ZERO, base="Run"), base="Walk")
    rig = Rig(character, spec, clips=found)
    sk = character.skeleton
    neck = rig.binding("neck").joint_ids
    under = sorted({*neck, *(j for n in neck for j in sk.descendants(n).tolist())})
    for t in (0.1, 0.45):
        pose = rig.base_pose(t)
        w, r = walk.pose(sk, t), run.pose(sk, t)
        others = np.setdiff1d(np.arange(len(sk)), under)
        np.testing.assert_array_equal(pose[others], w[others])
        for j in under:  # each joint under the neck keeps its local transform in the run
            p = sk.parents[j]
            np.testing.assert_allclose(np.linalg.solve(pose[p], pose[j]), np.linalg.solve(r[p], r[j]), atol=1e-9)
        assert np.abs(pose[under] - w[under]).max() > 1e-3


def test_base_and_loop_survive_a_rig_file_round_trip(fox, tmp_path):
    _, spec, _ = fox
    spec = on_clip(spec, dataclasses.replace(LOOK, base="Run", loop=False), base="Walk", loop=True)
    path = tmp_path / "walk.rig.toml"
    spec.save(path)
    text = path.read_text()
    assert '[track]\nbase = "Walk"\nloop = true' in text
    again = RigSpec.load(path)
    assert again == spec
    assert again.base_of(again.chain("neck")) == ("Run", False)
    assert again.base_of(again.chain("tail")) == ("Walk", True)
    # a chain track may hold only its clip (its targets: zero offsets)
    only = RigSpec.from_toml(text.replace('[track]\nbase = "Walk"', '[track]\nbase = "Survey"'))
    assert only.base == "Survey"


def test_a_base_clip_the_character_does_not_have_is_named(fox):
    character, spec, found = fox
    with pytest.raises(RigError) as err:
        Rig(character, on_clip(spec, ZERO, base="Gallop"), clips=found)
    message = str(err.value)
    assert "\n" not in message and "'Gallop'" in message and "'Walk'" in message
    with pytest.raises(RigError, match="unknown key"):
        RigSpec.from_toml(spec.to_toml() + '\n[track]\nbase = "Walk"\nspeed = 2\n')


def test_the_command_line_bakes_a_rig_on_a_clip(fox, tmp_path):
    _, spec, found = fox
    rig_path = tmp_path / "walk.rig.toml"
    on_clip(spec, LOOK, base="Walk", loop=True).save(rig_path)
    out, saved = tmp_path / "walk.glb", tmp_path / "walk.npz"
    argv = ["bake", str(model_path("Fox.glb")), "--rig", str(rig_path), "--out", str(out)]
    assert main([*argv, "--fps", "10", "--save-frames", str(saved), "--quiet"]) == 0
    data = np.load(saved)
    walk = next(c for c in found if c.name == "Walk")
    assert data["times"][-1] <= walk.duration < data["times"][-1] + 0.1


def test_a_clip_with_scale_keys_near_one_poses_cesium_mans_arm(tmp_path):
    # CesiumMan's walk keys every joint's scale within 1e-6 of one: the arm's world frames are
    # rigid only to about 1e-6, which must not stop a bake on the clip
    character, found = load_model("CesiumMan.glb"), clips(read_document(model_path("CesiumMan.glb")))
    arm = TrackSpec((0.0, 1.0, 2.0), ((0.0, 0.0, 0.0), (0.1, 0.2, 0.1), (0.0, 0.0, 0.0)), "cubic", "offset")
    chain = ChainSpec(name="left_arm", root="joint16", tip="joint18", end_site=False, track=arm)
    spec = RigSpec(chains=(chain,), base=found[0].name, loop=True)
    frames = Rig(character, spec, clips=found).bake(fps=10)
    assert len(frames.times) == 21 and float(np.max(frames.errors)) < 1e-3 * 0.43 * 10
