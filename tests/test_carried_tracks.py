"""``space = "carried"`` tracks: a chain's targets in its rest space, moved with its carrier."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from rigkit import RigError
from rigkit.algebra import Motor
from rigkit.rig import Rig, RigSpec
from rigkit.rig.spec import ChainSpec, TrackSpec
from rigkit.shapes import skinned_tentacle

#: the upper chain's root t3 hangs from t2, the lower chain's tip: the lower chain carries it
LOWER_TRACK = TrackSpec((0.0, 1.0), ((0.0, 0.0, 0.0), (-0.25, 0.35, 0.1)), "cubic")


def _rig(space: str, lower: bool = True) -> Rig:
    upper = TrackSpec((0.0, 1.0), ((0.0, 0.0, 0.0), (-0.2, 0.25, -0.1)), "linear", space)
    chains = (
        ChainSpec(name="lower", root="t0", tip="t2", keys=3, degree=2, track=LOWER_TRACK if lower else None),
        ChainSpec(name="upper", root="t3", tip="t6", keys=4, track=upper),
    )
    return Rig(skinned_tentacle(), RigSpec(chains=chains))


def test_a_carried_target_is_the_offset_target_while_nothing_carries_it():
    carried, offset = _rig("carried"), _rig("offset")
    assert carried.carried == (False, True) and offset.carried == (False, False)
    target = {"upper": offset.tracks()["upper"].at(0.7)}
    np.testing.assert_array_equal(carried.tracks()["upper"].at(0.7), target["upper"])
    a, b = carried.pose(target, carried=["upper"]), offset.pose(target)
    np.testing.assert_array_equal(a.positions, b.positions)
    np.testing.assert_array_equal(a.chain("upper").points, b.chain("upper").points)


def test_a_carried_chain_solves_in_its_rest_space_whatever_moves_its_root():
    """Posed below a moved chain, the carried chain's rest-space solve is the one it has alone."""
    rig = _rig("carried")
    local = rig.tracks()["upper"].at(0.8)
    lower = {"lower": rig.tracks()["lower"].at(1.0)}
    alone = rig.pose({"upper": local}, carried=["upper"])
    moved = rig.pose({**lower, "upper": local}, carried=["upper"])
    up = moved.chain("upper")
    assert alone.chain("upper").carrier.angle.max() == 0.0 and up.carrier.angle.max() > 0.1
    np.testing.assert_allclose(up.ik.positions, alone.chain("upper").ik.positions, atol=1e-9)
    np.testing.assert_allclose(up.target, up.carrier.apply(local), atol=1e-12)  # reported in world space
    np.testing.assert_allclose(up.points, up.carrier.apply(alone.chain("upper").points), atol=1e-9)
    assert up.reached
    # bone lengths are the rest lengths: a rigid carry of a rigid solve
    rest = np.linalg.norm(np.diff(rig.binding("upper").rest_points, axis=0), axis=1)
    np.testing.assert_allclose(np.linalg.norm(np.diff(up.points, axis=0), axis=1), rest, rtol=1e-12)
    # the same target given in world space is left behind by the moved root
    world = rig.pose({**lower, "upper": local})
    assert np.linalg.norm(world.chain("upper").points[-1] - up.points[-1]) > 0.05


def test_a_bake_carries_the_rigs_own_carried_tracks():
    rig = _rig("carried")
    frames = rig.bake(fps=10)
    k = rig.chain_names.index("upper")
    local = rig.tracks()["upper"].at(frames.times)
    for f in range(len(frames.times)):
        carrier = Motor(frames.carriers[f, k])
        np.testing.assert_allclose(frames.targets[f, k], carrier.apply(local[f]), atol=1e-12)
    assert frames.errors[:, k].max() <= rig.binding("upper").tolerance
    assert np.abs(frames.carriers[-1, k] - [1, 0, 0, 0, 0, 0, 0, 0]).max() > 1e-3  # it was carried
    # the same tracks handed to bake are world tracks, as any track given to it is
    given = rig.bake(rig.tracks(), fps=10)
    np.testing.assert_allclose(given.targets[:, k], local, atol=1e-12)


def test_carried_space_round_trips_and_refuses_what_it_cannot_do_yet(tmp_path):
    rig = _rig("carried")
    path = tmp_path / "rig.toml"
    rig.spec.save(path)
    assert 'space = "carried"' in path.read_text() and RigSpec.load(path) == rig.spec
    with pytest.raises(RigError, match="no chain named 'arm'"):
        rig.pose({"upper": np.zeros(3)}, carried=["arm"])
    with pytest.raises(RigError, match="one flag per chain"):
        rig.pose_frame([None, None], carried=[True])
    turned = TrackSpec((0.0,), ((0.0, 0.0, 0.0),), "linear", "carried", rotations=((0.0, 0.0, 0.0, 1.0),))
    with pytest.raises(RigError, match="'carried' cannot be combined yet"):
        ChainSpec(name="upper", root="t3", tip="t6", orientation="track", track=turned).check("rig.toml")


def test_on_a_base_clip_a_carried_target_is_an_offset_from_the_effector_in_the_clip():
    rig = _rig("carried", lower=False)
    g = Motor.from_rotvec([0.1, 0.3, -0.2]) * Motor.from_translation([0.2, -0.1, 0.3])
    base = g.as_matrix() @ rig.character.skeleton.rest_world  # the whole skeleton moved: a valid pose
    local = rig.tracks()["upper"].at(1.0)
    shift = rig.base_effectors(base) - np.array([b.rest_effector for b in rig.bindings])
    carried = rig.pose_frame([None, local], base=base, carried=[False, True])
    world = rig.pose_frame([None, local + shift[1]], base=base)
    np.testing.assert_array_equal(carried.positions, world.positions)
    assert np.abs(shift[1]).max() > 0.1


def test_chains_sharing_joints_take_carried_targets_too():
    """A group (chains sharing joints, one tree) reads a carried target in its rest space."""
    chains = (
        ChainSpec(name="top", root="t0", tip="t1", keys=3, degree=2),
        ChainSpec(name="base", root="t2", tip="t5", keys=4),
        ChainSpec(name="long", root="t3", tip="t6", keys=4),  # shares t3 … t5 with "base"
    )
    rig = Rig(skinned_tentacle(), RigSpec(chains=chains))
    assert rig.groups
    local = {"long": rig.binding("long").rest_effector + np.array([-0.15, 0.2, 0.05])}
    b = rig.binding("top")  # one bone: its target turned on the bone's sphere
    top = {"top": b.rest_points[0] + Rotation.from_rotvec([0, 0, 0.3]).apply(b.rest_effector - b.rest_points[0])}
    alone = rig.pose(local, carried=["long"])
    moved = rig.pose({**top, **local}, carried=["long"])
    long_ = moved.chain("long")
    assert long_.reached and moved.chain("top").reached
    carrier = Motor.from_matrix(moved.skeleton[1] @ np.linalg.inv(rig.character.skeleton.rest_world[1]))
    np.testing.assert_allclose(long_.target, carrier.apply(local["long"]), atol=1e-12)
    np.testing.assert_allclose(long_.points, carrier.apply(alone.chain("long").points), atol=1e-9)


def test_a_carried_target_follows_a_carrier_its_own_group_moves():
    """Two chains end to end share a joint and are solved as one tree; the lower one's carried
    target moves with the upper one's solve, as a lone chain's moves with its carrier. Before,
    it was read in the tree's rest space only and missed by up to a fifth of its length."""
    chains = (
        ChainSpec(name="upper", root="t0", tip="t3", keys=4),
        ChainSpec(name="lower", root="t3", tip="t6", keys=4),  # t3: the upper's tip, the lower's root
    )
    rig = Rig(skinned_tentacle(), RigSpec(chains=chains))
    assert [sorted(rig.chain_names[m] for m in g.members) for g in rig.groups] == [["lower", "upper"]]
    up, low = rig.binding("upper"), rig.binding("lower")
    bend = Rotation.from_rotvec([0.0, 0.0, 0.5]).apply(up.rest_effector - up.rest_points[0])
    upper_t = up.rest_points[0] + 0.97 * bend  # turned and bent a little: t3 moves and turns
    local = low.rest_effector + np.array([-0.1, 0.15, 0.05])  # the lower's target in its rest space
    pose = rig.pose({"upper": upper_t, "lower": local}, carried=["lower"])
    lower = pose.chain("lower")
    assert pose.chain("upper").reached and lower.reached, (pose.chain("upper").error, lower.error)
    assert lower.carrier.angle.max() > 0.2  # the upper chain really moved what carries it
    np.testing.assert_allclose(lower.target, lower.carrier.apply(local), atol=1e-9)
