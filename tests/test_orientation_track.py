"""``orientation = "track"``: a chain's tip joint follows a track of rotations."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from rigkit.errors import RigError
from rigkit.rig import Rig, RigSpec, RotationTrack, TrackSpec
from rigkit.shapes import skinned_tentacle
from support.models import load_model

TIMES = (0.0, 0.5, 1.0, 1.5)
OFFSETS = ((0.0, 0.0, 0.0), (-0.2, 0.3, 0.0), (-0.3, 0.2, 0.2), (0.0, 0.0, 0.0))
#: [x, y, z, w] keys: rest, 40° about z, 70° about a tilted axis, rest again
QUATS = tuple(
    tuple(float(x) for x in Rotation.from_rotvec(v).as_quat())
    for v in ([0.0, 0.0, 0.0], [0.0, 0.0, np.radians(40)], np.radians(70) * np.array([0.6, 0.0, 0.8]), [0, 0, 0])
)


def tentacle_rig(space="offset", quats=QUATS, offsets=OFFSETS):
    track = TrackSpec(TIMES, offsets, "linear", space, rotations=quats)
    return Rig(skinned_tentacle(), RigSpec.single(root="t0", tip="t6", keys=4, orientation="track", track=track))


def slerp(q0, q1, s):
    """Quaternion slerp written out (independent of scipy's Slerp)."""
    q0, q1 = np.asarray(q0, float), np.asarray(q1, float)
    if q0 @ q1 < 0:
        q1 = -q1
    theta = np.arccos(np.clip(q0 @ q1, -1.0, 1.0))
    if theta < 1e-12:
        return q0
    return (np.sin((1 - s) * theta) * q0 + np.sin(s * theta) * q1) / np.sin(theta)


@pytest.mark.parametrize("space", ["offset", "world"])
def test_the_tip_follows_the_track_at_the_keys_and_between(space):
    rig = tentacle_rig(space)
    tip = rig.binding("chain").joint_ids[-1]
    rest = rig.character.skeleton.rest_world[tip, :3, :3]
    frames = rig.bake(fps=8)
    for f, t in enumerate(frames.times):
        k = min(int(np.searchsorted(TIMES, t, side="right")) - 1, len(TIMES) - 2)
        s = (t - TIMES[k]) / (TIMES[k + 1] - TIMES[k])
        q = slerp(QUATS[k], QUATS[k + 1], s)
        want = Rotation.from_quat(q).as_matrix()
        if space == "offset":
            want = want @ rest
        got = frames.skeleton[f][tip, :3, :3]
        atol = 1e-12 if np.isclose(s, 0.0) or np.isclose(s, 1.0) else 1e-9
        np.testing.assert_allclose(got, want, atol=atol)
    # continuous: no frame-to-frame jump beyond the steepest key interval's angular speed
    rots = Rotation.from_matrix(frames.skeleton[:, tip, :3, :3])
    step = (rots[1:] * rots[:-1].inv()).magnitude()
    keys = Rotation.from_quat(np.array(QUATS))
    speed = ((keys[1:] * keys[:-1].inv()).magnitude() / np.diff(TIMES)).max()
    assert step.max() <= speed / 8 + 1e-9


def test_a_track_that_holds_rest_gives_the_rest_mesh():
    rest_q = ((0.0, 0.0, 0.0, 1.0),) * len(TIMES)
    rig = tentacle_rig(quats=rest_q, offsets=((0.0, 0.0, 0.0),) * len(TIMES))
    frames = rig.bake(fps=4)
    for positions in frames.positions:
        np.testing.assert_allclose(positions, rig.rest_positions, rtol=0, atol=1e-12)


def test_the_rotations_round_trip_through_the_rig_file(tmp_path):
    rig = tentacle_rig()
    path = tmp_path / "tentacle.rig.toml"
    rig.spec.save(path)
    assert "rotations = [[" in path.read_text()
    loaded = RigSpec.load(path)
    assert loaded == rig.spec
    assert loaded.chains[0].track.rotations == QUATS


def test_a_rotation_given_to_pose_turns_the_tip():
    rig = Rig(skinned_tentacle(), RigSpec.single(root="t0", tip="t6", keys=4))
    tip = rig.binding("chain").joint_ids[-1]
    r = Rotation.from_euler("xyz", [20.0, -35.0, 50.0], degrees=True)
    p = rig.rest_target + np.array([-0.3, 0.3, 0.0])
    pose = rig.pose({"chain": (p, r)})
    np.testing.assert_allclose(pose.skeleton[tip][:3, :3], r.as_matrix(), atol=1e-12)
    plain = rig.pose({"chain": p})
    np.testing.assert_allclose(pose.chains[0].points, plain.chains[0].points, atol=0)  # the solve is the same
    # the vertices the tip owns turn with it
    assert np.abs(pose.positions - plain.positions).max() > 1e-3


def test_bad_rotation_tracks_say_which_field():
    with pytest.raises(RigError, match="rotations"):
        TrackSpec(TIMES, OFFSETS, rotations=QUATS[:2]).rotation_track(np.eye(3), "x")  # count checked on use
    with pytest.raises(RigError, match=r"one \[x, y, z, w\] per time"):
        tentacle_rig(quats=QUATS[:3])
    with pytest.raises(RigError, match="not a rotation"):
        tentacle_rig(quats=((0.0, 0.0, 0.0, 0.0),) * 4)
    with pytest.raises(RigError, match="orientation = 'track'"):
        RigSpec.single(root="t0", tip="t6", track=TrackSpec(TIMES, OFFSETS, rotations=QUATS))
    with pytest.raises(RigError, match="needs rotations"):
        rig = Rig(
            skinned_tentacle(),
            RigSpec.single(root="t0", tip="t6", keys=4, orientation="track", track=TrackSpec(TIMES, OFFSETS)),
        )
        rig.rotation_tracks()
    text = RigSpec.single(root="t0", tip="t6", orientation="track", track=TrackSpec(TIMES, OFFSETS)).to_toml()
    with pytest.raises(RigError, match="rotations"):
        RigSpec.from_toml(text.replace("targets =", "rotations = [1, 2]\ntargets ="))
    with pytest.raises(Exception, match="one time per rotation"):
        RotationTrack(np.array([0.0]), Rotation.from_quat([[0, 0, 0, 1], [0, 0, 0, 1]]))


def test_cesium_man_turns_its_head_with_a_track():
    """The neck chain of a real character: the head joint takes the track's rotation exactly."""
    c = load_model("CesiumMan.glb")
    text = """
rigkit_rig = 2
[[chain]]
name = "neck"
root = "joint19"
tip = "joint20"
end_site = false
orientation = "track"
[chain.track]
interpolation = "linear"
times = [0.0, 1.0]
targets = [[0.0, 0.0, 0.0], [0.0, -0.005, 0.02]]
rotations = [[0.0, 0.0, 0.0, 1.0], [0.0, 0.3826834, 0.0, 0.9238795]]
"""
    rig = Rig(c, RigSpec.from_toml(text))
    frames = rig.bake(fps=4)
    tip = c.skeleton.index("joint20")
    want = Rotation.from_quat([0.0, 0.3826834, 0.0, 0.9238795]).as_matrix() @ c.skeleton.rest_world[tip, :3, :3]
    np.testing.assert_allclose(frames.skeleton[-1][tip, :3, :3], want, atol=1e-12)
    np.testing.assert_allclose(frames.positions[0], c.vertices, rtol=0, atol=1e-12)
    head = c.dense_weights()[:, tip] > 0.99
    moved = np.linalg.norm(frames.positions[-1][head] - c.vertices[head], axis=1)
    assert moved.max() > 0.01  # the head turned
