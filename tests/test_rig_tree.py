"""Chains that share joints, solved as one tree, on a real character: CesiumMan's spine with
both arms starting at the spine's end (the chest)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from rigkit.rig import ChainSpec, Rig, RigSpec
from support.models import load_model
from support.rig_checks import edge_ratios, seam_pairs
from support.tooling import require_validator

SPINE, CHEST, LEFT, RIGHT = "joint11", "joint12", "joint18", "joint15"


@pytest.fixture(scope="module")
def rig():
    c = load_model("CesiumMan.glb")
    spec = RigSpec(
        chains=(
            ChainSpec(name="spine", root=SPINE, tip=CHEST, keys=3),
            ChainSpec(name="left_arm", root=CHEST, tip=LEFT),
            ChainSpec(name="right_arm", root=CHEST, tip=RIGHT),
        )
    )
    return Rig(c, spec)


def posed_targets(rig, rng, angle=0.15):
    """Each chain's effector after turning the spine and arm joints at random (forward
    kinematics; the chest turns with the spine bone, as the tree's branching joint does)."""
    sk = rig.character.skeleton
    rest = sk.rest_world
    names = ("joint11", "joint16", "joint13", "joint17", "joint14")
    turn = {sk.index(n): Rotation.from_rotvec(angle * rng.normal(size=3)).as_matrix() for n in names}
    world = rest.copy()
    for j in range(len(sk)):
        p = int(sk.parents[j])
        local = rest[j] if p < 0 else np.linalg.inv(rest[p]) @ rest[j]
        local = local.copy()
        if j in turn:
            local[:3, :3] = local[:3, :3] @ turn[j]
        world[j] = local if p < 0 else world[p] @ local
    out = {}
    for b in rig.bindings:
        tip = b.joint_ids[-1]
        motion = world[tip] @ np.linalg.inv(rest[tip])
        out[b.name] = motion[:3, :3] @ b.rest_effector + motion[:3, 3]
    return out


def test_the_spine_and_both_arms_form_one_tree(rig):
    assert [g.members for g in rig.groups] == [(0, 1, 2)]
    # the chest's bone is both arms' first bone: neither arm's deformer takes it
    chest = rig.character.skeleton.index(CHEST)
    assert all(chest not in b.bones for b in rig.bindings)


def test_rest_targets_give_the_rest_mesh(rig):
    pose = rig.pose(dict(rig.rest_targets))
    np.testing.assert_allclose(pose.positions, rig.rest_positions, rtol=0, atol=1e-12)


def test_every_tip_reaches_its_target_and_the_mesh_holds(rig, tmp_path):
    c = rig.character
    sk = c.skeleton
    pairs = seam_pairs(c)
    rng = np.random.default_rng(7)
    worst, frames = (1.0, 1.0), []
    for _ in range(4):
        targets = posed_targets(rig, rng)
        pose = rig.pose(targets)
        for ch in pose.chains:
            assert np.linalg.norm(ch.points[-1] - targets[ch.name]) <= 2e-3 * rig.binding(ch.name).chain.length
        # every bone keeps its length
        w = pose.skeleton
        for j in range(1, len(sk)):
            p = int(sk.parents[j])
            rest = np.linalg.norm(sk.rest_positions[j] - sk.rest_positions[p])
            assert abs(np.linalg.norm(w[j][:3, 3] - w[p][:3, 3]) - rest) <= 1e-9
        # the chest turns once: the shoulders ride on it rigidly
        chest = sk.index(CHEST)
        for shoulder in ("joint16", "joint13"):
            s = sk.index(shoulder)
            want = w[chest] @ np.linalg.inv(sk.rest_world[chest]) @ np.append(sk.rest_positions[s], 1.0)
            np.testing.assert_allclose(w[s][:3, 3], want[:3], atol=1e-9)
        gap = np.linalg.norm(pose.positions[pairs[:, 0]] - pose.positions[pairs[:, 1]], axis=1)
        assert gap.max() <= 1e-9 * c.diagonal
        lo, hi = edge_ratios(c, pose.positions)
        worst = (min(worst[0], lo), max(worst[1], hi))
        frames.append(targets)
    assert worst[0] >= 0.5 and worst[1] <= 2.0, worst
    assert worst[1] > 1.01 or worst[0] < 0.99  # the poses really bend the mesh


def test_the_tree_bakes_and_exports(rig, tmp_path):
    from rigkit.rig import Track

    modules = require_validator()
    from rigkit.gltf.validator import validate

    rng = np.random.default_rng(3)
    keys = [dict(rig.rest_targets), posed_targets(rig, rng), dict(rig.rest_targets)]
    tracks = {n: Track([0.0, 0.5, 1.0], [k[n] for k in keys], "linear") for n in rig.chain_names}
    frames = rig.bake(tracks, fps=6)
    np.testing.assert_allclose(frames.positions[0], rig.rest_positions, rtol=0, atol=1e-12)
    out = tmp_path / "tree.glb"
    rig.export(out, frames)
    v = validate(out, modules=modules)
    assert v.errors == 0 and v.warnings == 0, v.summary()


def test_warm_starts_and_a_changing_set_of_targets(rig):
    """Dragging warm-starts the tree; dropping an arm's target leaves it at rest relative to
    the chest (its parent) and solves the others as a smaller tree."""
    rng = np.random.default_rng(11)
    targets = posed_targets(rig, rng)
    cold = rig.pose(targets)
    warm = rig.pose(targets, warm=cold)
    for a, b in zip(cold.chains, warm.chains, strict=True):
        assert b.error <= max(a.error, 2e-3 * rig.binding(a.name).chain.length)
    fewer = {k: v for k, v in targets.items() if k != "right_arm"}
    pose = rig.pose(fewer)
    right = pose.chain("right_arm")
    np.testing.assert_allclose(right.points, right.carrier.apply(rig.binding("right_arm").rest_points), atol=1e-12)
    # from a warm start the untargeted arm goes back to its rest effector, carried by the chest
    again = rig.pose(fewer, warm=warm).chain("right_arm")
    rest_hand = again.carrier.apply(rig.binding("right_arm").rest_effector)
    assert np.linalg.norm(again.points[-1] - rest_hand) <= 2e-3 * rig.binding("right_arm").chain.length
    for name in fewer:
        assert pose.chain(name).error <= 2e-3 * rig.binding(name).chain.length


def test_a_tip_in_a_tree_follows_its_rotation(rig):
    rng = np.random.default_rng(5)
    targets = posed_targets(rig, rng)
    turn = Rotation.from_euler("xyz", [10.0, 20.0, -30.0], degrees=True)
    pose = rig.pose({**targets, "left_arm": (targets["left_arm"], turn)})
    hand = rig.character.skeleton.index(LEFT)
    np.testing.assert_allclose(pose.skeleton[hand][:3, :3], turn.as_matrix(), atol=1e-12)


def test_a_rig_file_with_a_tree_bakes_from_the_command_line(tmp_path):
    from rigkit.cli import main
    from support.models import model_path

    require_validator()
    rig_file = tmp_path / "tree.rig.toml"
    rig_file.write_text(
        """rigkit_rig = 2
[[chain]]
name = "spine"
root = "joint11"
tip = "joint12"
keys = 3
[chain.track]
times = [0.0, 1.0]
targets = [[0, 0, 0], [0.03, -0.002, 0.0]]
[[chain]]
name = "left_arm"
root = "joint12"
tip = "joint18"
[chain.track]
times = [0.0, 1.0]
targets = [[0, 0, 0], [0.08, 0.1, 0.05]]
[[chain]]
name = "right_arm"
root = "joint12"
tip = "joint15"
orientation = "track"
end_site = false
[chain.track]
times = [0.0, 1.0]
targets = [[0, 0, 0], [0.08, 0.1, -0.05]]
rotations = [[0, 0, 0, 1], [0.0, 0.0, 0.2588190, 0.9659258]]
"""
    )
    out, saved = tmp_path / "take.glb", tmp_path / "frames.npz"
    args = ["bake", str(model_path("CesiumMan.glb")), "--rig", str(rig_file), "--out", str(out)]
    assert main([*args, "--fps", "6", "--save-frames", str(saved), "--quiet"]) == 0
    data = np.load(saved)
    assert data["chains"].tolist() == ["spine", "left_arm", "right_arm"]
    assert np.isfinite(data["positions"]).all()


def test_hinged_arms_with_poles_pull_an_untargeted_spine():
    """The arms of ``rigkit init`` (elbow hinges, poles behind the elbows) rooted at the chest:
    with targets on the hands only, the tree turns the spine to help, and the hands arrive."""
    c = load_model("CesiumMan.glb")
    left = ChainSpec(name="left_arm", root=CHEST, tip=LEFT, hinge=("joint17",), pole=(-0.5977, 0.9778, -0.4951))
    right = ChainSpec(name="right_arm", root=CHEST, tip=RIGHT, hinge=("joint14",), pole=(-0.6046, 0.9772, 0.4887))
    rig = Rig(c, RigSpec(chains=(ChainSpec(name="spine", root=SPINE, tip=CHEST, keys=3), left, right)))
    rest = rig.rest_targets
    spine_joint = c.skeleton.index(SPINE)
    for off in ([0.12, 0.1, 0.05], [0.05, 0.15, -0.05]):
        off = np.array(off)
        pose = rig.pose({"left_arm": rest["left_arm"] + off, "right_arm": rest["right_arm"] + off * [1, 1, -1]})
        for name in ("left_arm", "right_arm"):
            assert pose.chain(name).error <= 2e-3 * rig.binding(name).chain.length
        assert not np.allclose(pose.skeleton[spine_joint], c.skeleton.rest_world[spine_joint])  # the spine helped
        lo, hi = edge_ratios(c, pose.positions)
        assert lo >= 0.5 and hi <= 2.0, (lo, hi)
