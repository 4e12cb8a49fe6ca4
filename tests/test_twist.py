"""Twist along a chain (``twist = { start, end, target }``, :mod:`rigkit.rig.twist`).

Checked:

- no twist, a twist of zero and a tip target with nothing to follow give today's frames bit
  for bit (positions, normals, skeleton, key logs);
- a straight tube twisted by ``start = 0, end = 180`` turns each vertex about the tube's axis
  by π·u (measured on the mesh, about the world axis), and a bent one by θ(u) about its path;
- a tip rolled through 720° in 100 frames: the roll is unwrapped over time (no jump larger
  than the rotation track's own step, measured by scipy), the mesh rolls with it;
- the rest pose, rigid-motion covariance, warm-start continuity and the no-jump random walk
  hold with twist enabled; the tip's own vertices ride on the twisted tip joint;
- three.js plays the ``morph``, ``skin`` and ``skin+morph`` exports of a twisted take as
  rigkit baked it (a code-built tentacle and a skinned glTF character);
- a twist in a rig file round-trips, and bad twists raise one-line errors naming the field.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from rigkit import Motor
from rigkit.errors import RigError
from rigkit.rig import ChainSpec, Rig, RigSpec, Track, TrackSpec, TwistSpec, default_rig
from rigkit.rig.twist import tangent_roll, unwrap_angle
from rigkit.shapes import skinned_tentacle
from support.models import load_model
from support.rig_checks import moved_rigidly, tip_lag
from support.threejs import play, require_threejs

HALF = TwistSpec(start=0.0, end=180.0)


def tentacle(**kw) -> Rig:
    return Rig(skinned_tentacle(), RigSpec.single(root="t0", tip="t6", **({"keys": 5} | kw)))


def about_x(points: np.ndarray) -> np.ndarray:
    """Each point's angle about the world x axis (the straight tentacle's axis)."""
    return np.arctan2(points[:, 2], points[:, 1])


def wrapped(a: np.ndarray) -> np.ndarray:
    return np.angle(np.exp(1j * a))


def whole(b) -> np.ndarray:
    """The chain's region vertices its deformer moves alone, away from the axis."""
    rest = skinned_tentacle().vertices[b.region]
    return (b.share == 1.0) & (np.hypot(rest[:, 1], rest[:, 2]) > 1e-3)


# ---------------------------------------------------------------------- twist 0 is today's
def _same_frames(a, b) -> None:
    for name in ("positions", "normals", "skeleton", "targets", "errors", "carriers"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)
    for x, y in zip(a.key_logs, b.key_logs, strict=True):
        np.testing.assert_array_equal(x, y)


def test_a_zero_twist_bakes_todays_frames_bit_for_bit():
    plain, zero = default_rig(0.3), default_rig(0.3, twist=TwistSpec(0.0, 0.0))
    _same_frames(plain.bake(fps=6), zero.bake(fps=6))


@pytest.mark.parametrize("twist", [TwistSpec(), TwistSpec(0.0, 0.0, "tip")])
def test_a_zero_twist_or_a_tip_target_with_nothing_to_follow_is_todays_chain(twist):
    """A tip target on a chain whose tip turns with its last bone has no roll to follow."""
    track = Track([0.0, 0.5, 1.0], [[2.0, 0.0, 0.0], [1.4, 0.7, 0.2], [1.0, -0.3, 0.5]])
    for deformer in ("spline", "harmonic"):
        a, b = tentacle(deformer=deformer), tentacle(deformer=deformer, twist=twist)
        _same_frames(a.bake(track, fps=10), b.bake(track, fps=10))


# ---------------------------------------------------------------------- the twist's shape
def test_a_straight_tube_twisted_half_a_turn_turns_linearly_with_the_parameter():
    rig = tentacle(twist=HALF)
    b = rig.bindings[0]
    pose = rig.pose()  # the rest target: the tube stays straight and only twists
    rest = rig.rest_positions[b.region]
    moved = pose.positions[b.region]
    sel = whole(b)
    turned = wrapped(about_x(moved) - about_x(rest))
    np.testing.assert_allclose(wrapped(turned - np.pi * b.u)[sel], 0.0, atol=1e-3)
    # about the axis: x and the distance to it stay (to the spline path's table bound)
    tol = 1e-6 * rig.character.diagonal
    np.testing.assert_allclose(moved[sel, 0], rest[sel, 0], atol=tol)
    radius = np.hypot(moved[:, 1], moved[:, 2]) - np.hypot(rest[:, 1], rest[:, 2])
    np.testing.assert_allclose(radius[sel], 0.0, atol=tol)
    # the sign: right-handed about the tangent root → tip (+x), so +90° takes +y toward +z
    quarter = tentacle(twist=TwistSpec(0.0, 90.0)).pose().positions[b.region]
    np.testing.assert_allclose(wrapped(about_x(quarter) - about_x(rest) - 0.5 * np.pi * b.u)[sel], 0.0, atol=1e-3)
    # the harmonic deformer blends the handles' twisted motions by harmonic coordinates, which
    # follow the chain parameter only roughly: the same turn, within a tenth of it
    h = rig.pose(deformer="harmonic").positions[b.region]
    assert np.abs(wrapped(about_x(h) - about_x(rest) - np.pi * b.u)[sel]).max() < 0.1 * np.pi
    # the tip joint turns with the path's end, and the tip's own vertices with it
    tip = rig.character.skeleton.rest_world[b.joint_ids[-1], :3, :3]
    turn = Rotation.from_matrix(pose.skeleton[b.joint_ids[-1], :3, :3] @ tip.T)
    assert abs(abs(turn.magnitude()) - np.pi) < 1e-9 and abs(abs(turn.as_rotvec()[0]) - np.pi) < 1e-9
    assert tip_lag(rig, pose, 0) < 2e-3 * b.chain.length


def test_a_bent_chain_twists_about_its_path():
    """Against the untwisted pose at the same target: in the posed path's frame S(u) each vertex
    is turned about the frame's +Y (the tangent) by θ(u) = start + (end − start)·u."""
    twist = TwistSpec(start=-30.0, end=250.0)
    plain, twisted = tentacle(), tentacle(twist=twist)
    target = np.array([1.1, 1.0, 0.4])
    a, t = plain.pose(target), twisted.pose(target)
    b = plain.bindings[0]
    np.testing.assert_array_equal(a.chains[0].key_logs, t.chains[0].key_logs)  # the fit is untwisted
    s = b.base * Motor.exp(b.basis(b.u) @ a.chains[0].key_logs)  # the posed path at each vertex
    la, lt = s.inv().apply(a.positions[b.region]), s.inv().apply(t.positions[b.region])
    sel = whole(b) & (np.hypot(la[:, 0], la[:, 2]) > 0.05)
    theta = np.radians(twist.start + (twist.end - twist.start) * b.u)
    got = np.arctan2(lt[:, 0], lt[:, 2]) - np.arctan2(la[:, 0], la[:, 2])  # right-handed about +Y: z → x
    np.testing.assert_allclose(wrapped(got - theta)[sel], 0.0, atol=1e-3)
    np.testing.assert_allclose(lt[sel, 1], la[sel, 1], atol=1e-6)  # along the tangent nothing moves


# ---------------------------------------------------------------------- 720° of roll
def rolling_rig(turns: float = 2.0, bend: float = 0.0, keys: int = 17):
    """A tentacle whose tip rolls ``turns`` whole turns about its axis in 100 frames (slerped
    keys 45° apart), its target swinging by ``bend``; the twist follows the tip's roll."""
    angles = np.radians(np.linspace(0.0, 360.0 * turns, keys))
    quats = tuple((float(np.sin(a / 2)), 0.0, 0.0, float(np.cos(a / 2))) for a in angles)
    times = tuple(np.linspace(0.0, 99 / 30, keys).tolist())
    offsets = tuple((-0.3 * bend * np.sin(a / turns / 2) ** 2, bend * np.sin(a / turns / 2), 0.0) for a in angles)
    track = TrackSpec(times, offsets, "linear", rotations=quats)
    return tentacle(orientation="track", track=track, twist=TwistSpec(target="tip"), fps=30.0)


def _pose_frames(rig):
    """Each frame's pose, warm-started from the one before (what a bake does)."""
    tracks, turns = rig.tracks()["chain"], rig.rotation_tracks()["chain"]
    times = np.arange(100) / 30.0
    poses, pose = [], None
    for t in times:
        pose = rig.pose({"chain": (tracks.at(t), turns.at(t))}, warm=pose)
        poses.append(pose)
    return times, poses, turns.matrices(times)


def test_a_720_degree_roll_is_unwrapped_frame_to_frame():
    rig = rolling_rig()
    _, poses, turns = _pose_frames(rig)
    rolls = np.array([p.chains[0].roll for p in poses])
    step = Rotation.from_matrix(turns[1:] @ np.swapaxes(turns[:-1], 1, 2)).magnitude()  # the track's own
    np.testing.assert_allclose(np.diff(rolls), step, atol=1e-9)  # every frame turns on, the track's step
    assert rolls[-1] == pytest.approx(4.0 * np.pi, abs=1e-9)
    assert poses[0].chains[0].twist is None  # no roll yet: no twist
    for p in poses[1:]:  # the path's tip carries the roll
        np.testing.assert_array_equal(p.chains[0].twist, [0.0, p.chains[0].roll])
    # the mesh: every vertex the deformer moves alone is turned by roll·u about the axis
    b = rig.bindings[0]
    rest = rig.rest_positions[b.region]
    sel = whole(b)
    for p in poses[::7]:
        got = about_x(p.positions[b.region]) - about_x(rest)
        np.testing.assert_allclose(wrapped(got - p.chains[0].roll * b.u)[sel], 0.0, atol=1e-3)
    # no vertex jumps: a turn of at most the track's step about the axis, at its distance
    radius = np.hypot(rest[:, 1], rest[:, 2]).max()
    jumps = np.linalg.norm(np.diff([p.positions for p in poses], axis=0), axis=2).max(axis=1)
    assert np.all(jumps <= radius * step * (1 + 1e-6) + 1e-9)
    # the bake is the same frames
    frames = rig.bake()
    np.testing.assert_allclose(frames.positions, np.array([p.positions for p in poses]), rtol=0, atol=1e-12)
    np.testing.assert_allclose(frames.twists[:, 0, 1], rolls, atol=0)


def test_a_bent_chain_rolling_720_degrees_has_no_jump():
    rig = rolling_rig(bend=0.6)
    _, poses, turns = _pose_frames(rig)
    rolls = np.array([p.chains[0].roll for p in poses])
    step = Rotation.from_matrix(turns[1:] @ np.swapaxes(turns[:-1], 1, 2)).magnitude()
    assert np.all(np.abs(np.diff(rolls)) <= step + 1e-9)
    assert rolls[-1] == pytest.approx(4.0 * np.pi, abs=0.2)
    plain = dataclasses.replace(rig.spec.chains[0], twist=None)
    untwisted = Rig(rig.character, dataclasses.replace(rig.spec, chains=(plain,)))
    _, flat, _ = _pose_frames(untwisted)
    # what the twist adds per frame is bounded by the roll's step at the tube's radius
    b = rig.bindings[0]
    radius = np.hypot(*rig.rest_positions[b.region][:, 1:].T).max()
    jumps = np.linalg.norm(np.diff([p.positions for p in poses], axis=0), axis=2).max(axis=1)
    flat_jumps = np.linalg.norm(np.diff([p.positions for p in flat], axis=0), axis=2).max(axis=1)
    assert np.all(jumps <= flat_jumps + radius * np.abs(np.diff(rolls)) * 1.05 + 1e-9)


def test_roll_helpers_unwrap_and_measure_about_the_tangent():
    t = np.array([0.0, 0.6, 0.8])
    for angle in (0.3, -2.0, 3.1):
        swing = Rotation.from_rotvec(0.7 * np.array([1.0, 0.0, 0.0])).as_matrix()  # ⟂ to t
        turn = Rotation.from_rotvec(angle * t).as_matrix()
        assert tangent_roll(swing @ turn, t) == pytest.approx(angle, abs=1e-12)
    assert unwrap_angle(np.radians(10.0), np.radians(350.0)) == pytest.approx(np.radians(370.0))
    assert unwrap_angle(np.radians(-170.0), np.radians(170.0)) == pytest.approx(np.radians(190.0))


# ---------------------------------------------------------------------- the rig's invariants
@pytest.mark.parametrize("orientation", ["follow", "hold"])
def test_the_rest_pose_is_exact_with_a_tip_target(orientation):
    for rig in (
        tentacle(twist=TwistSpec(target="tip"), orientation=orientation),
        default_rig(0.3, twist=TwistSpec(target="tip")),
    ):
        for deformer in rig.deformers:
            p = rig.pose(deformer=deformer)
            np.testing.assert_array_equal(p.positions, rig.rest_positions)
            np.testing.assert_allclose(p.skeleton, rig.character.skeleton.rest_world, atol=1e-12)


@pytest.mark.parametrize(("deformer", "tol"), [("harmonic", 1e-12), ("spline", 1e-6)])
def test_a_twisted_pose_is_covariant_under_a_rigid_motion(deformer, tol):
    base = skinned_tentacle()
    g = Motor.from_rotvec([0.3, -1.1, 0.4], [2.0, -1.0, 0.5])
    moved = moved_rigidly(base, g)
    spec = RigSpec.single(root="t0", tip="t6", keys=4, deformer=deformer, twist=TwistSpec(20.0, 200.0))
    a, b = Rig(base, spec), Rig(moved, spec)
    target = np.array([1.0, 1.0, -0.4])
    pa, pb = a.pose(target), b.pose(g.apply(target))
    np.testing.assert_allclose(pb.positions, g.apply(pa.positions), rtol=0, atol=tol * base.diagonal)
    np.testing.assert_allclose(pb.skeleton, g.as_matrix() @ pa.skeleton, atol=1e-12)


def test_warm_started_twisted_motion_is_continuous():
    rig = tentacle(twist=TwistSpec(0.0, 270.0))
    t = np.linspace(0, 1, 60)
    targets = np.stack([2.0 - 0.8 * t, 0.9 * np.sin(np.pi * t), 0.3 * t], axis=1)
    prev, pose, steps = rig.pose().positions, None, []
    for tgt in targets:
        pose = rig.pose(tgt, warm=pose)
        steps.append(np.abs(pose.positions - prev).max())
        prev = pose.positions
        assert tip_lag(rig, pose, 0) < 2e-3 * rig.bindings[0].chain.length
    assert max(steps[1:]) < 4 * np.linalg.norm(np.diff(targets, axis=0), axis=1).max()


def test_a_random_walk_of_a_twisted_chain_never_jumps():
    """The bound of tests/test_bake_no_jump.py on a shorter walk, the chain twisted 1.5 turns."""
    rig = tentacle(keys=4, cone=35.0, twist=TwistSpec(0.0, 540.0))
    b = rig.bindings[0]
    length, tol = b.chain.length, b.tolerance
    root, p = b.rest_points[0], np.array(b.rest_points[-1])
    rng = np.random.default_rng(20)
    walk = []
    for _ in range(600):
        walk.append(p.copy())
        p = p + rng.normal(scale=0.03 * length, size=3)
        d = np.linalg.norm(p - root)
        if d > 1.05 * length:
            p = root + (p - root) / d * (2.1 * length - d)
    frames = rig.bake({"chain": Track(np.arange(len(walk)) / 30.0, np.array(walk))}, fps=30.0)
    step = np.linalg.norm(np.diff(frames.targets[:, 0], axis=0), axis=1)
    jump = np.linalg.norm(np.diff(frames.positions, axis=0), axis=2).max(axis=1)
    assert np.all(jump <= 1.5 * (4.0 * step + tol + 0.25 * frames.errors[:-1, 0]))


def test_a_twisted_chain_at_rest_keeps_its_shape_frame_after_frame():
    """A chain at rest that only twists is deformed once and kept (rigkit.rig.rig._deform_chain):
    what it shows is what a fresh rig computes, before and after other poses."""
    rig, fresh = tentacle(twist=HALF), tentacle(twist=HALF)
    first = rig.pose()
    rig.pose(np.array([1.2, 0.9, 0.3]))
    again = rig.pose()
    want = fresh.pose()
    for p in (first, again):
        np.testing.assert_array_equal(p.positions, want.positions)
        np.testing.assert_array_equal(p.normals, want.normals)
        np.testing.assert_array_equal(p.skeleton, want.skeleton)
    assert not np.array_equal(want.positions, rig.rest_positions)


def test_twist_is_refused_where_it_is_not_supported_yet():
    rig = tentacle(twist=HALF)
    with pytest.raises(RigError, match=r"a base clip cannot be combined yet .* with twist"):
        rig.pose_frame([None], base=np.asarray(rig.character.skeleton.rest_world))
    spine, left, right = (
        ChainSpec(name="spine", root="joint11", tip="joint12", keys=3),
        ChainSpec(name="left_arm", root="joint12", tip="joint18", twist=HALF),
        ChainSpec(name="right_arm", root="joint12", tip="joint15"),
    )
    with pytest.raises(RigError, match="chain 'left_arm': twist is not supported yet on a chain that shares joints"):
        Rig(load_model("CesiumMan.glb"), RigSpec(chains=(spine, left, right)))


# ---------------------------------------------------------------------- rig files
def test_a_twist_round_trips_through_a_rig_file_and_bad_ones_name_the_field(tmp_path):
    spec = RigSpec.single(root="t0", tip="t6", keys=4, twist=TwistSpec(-15.0, 200.0, "tip"))
    text = spec.to_toml()
    assert 'twist = { start = -15.0, end = 200.0, target = "tip" }' in text
    assert RigSpec.from_toml(text) == spec
    table = RigSpec.from_toml('rigkit_rig = 2\n[[chain]]\nroot = "t0"\ntip = "t6"\n[chain.twist]\nend = 90\n')
    assert table.chains[0].twist == TwistSpec(0.0, 90.0, "none")
    bad = [
        ("twist = { end = true }", r"twist: end = True is invalid \(expected a number\)"),
        ("twist = { end = 90, roll = 3 }", r"unknown key\(s\) \['roll'\] in twist"),
        ('twist = { target = "root" }', "twist.target must be one of 'none', 'tip', got 'root'"),
        ("twist = 90", r"\[twist\] must be a table"),
    ]
    head = text.split("twist = {")[0]
    tail = text.split("}", 1)[1]
    for line, message in bad:
        with pytest.raises(RigError, match=message) as err:
            RigSpec.from_toml(head + line + tail, source="tail.rig.toml")
        assert "\n" not in str(err.value) and "tail.rig.toml" in str(err.value)


# ---------------------------------------------------------------------- three.js
def _twisted_take(rig, track, fps):
    frames = rig.bake(track, fps=fps)
    untwisted = Rig(
        rig.character,
        dataclasses.replace(rig.spec, chains=tuple(dataclasses.replace(c, twist=None) for c in rig.spec.chains)),
    )
    flat = untwisted.bake(track, fps=fps)
    return frames, float(np.linalg.norm(frames.positions - flat.positions, axis=2).max())


@pytest.mark.parametrize("encoding", ["morph", "skin"])
def test_threejs_plays_a_twisted_tentacle_as_baked(encoding, tmp_path):
    require_threejs()
    rig = tentacle(keys=4, twist=TwistSpec(0.0, 300.0))
    track = Track([0.0, 0.5, 1.0], [[2.0, 0.0, 0.0], [1.4, 0.8, 0.2], [1.1, -0.4, 0.5]])
    frames, twisted_by = _twisted_take(rig, track, 8)
    diag = rig.character.diagonal
    assert twisted_by > 0.1 * diag  # the twist really shows
    out = tmp_path / f"{encoding}.glb"
    report = rig.export(out, frames, encoding=encoding)
    played = play(out, frames.times)
    gap = float(np.linalg.norm(played.positions - frames.positions, axis=2).max())
    if encoding == "morph":
        assert gap <= 1e-5 * diag
    else:  # the path's joints: within the error the export reports
        assert gap <= report.max_error + 1e-6 * diag
        assert report.max_error <= 0.1 * twisted_by


@pytest.mark.parametrize("encoding", ["morph", "skin+morph", "skin"])
def test_threejs_plays_a_twisted_gltf_character_as_baked(encoding, tmp_path):
    require_threejs()
    character = load_model("RiggedSimple.glb")
    track = TrackSpec((0.0, 1.0, 2.0), ((0.0, 0.0, 0.0), (3.9, -1.9, 0.0), (0.0, 0.0, 0.0)), "cubic")
    spec = RigSpec.single(root="joint2", tip="joint3", keys=3, degree=2, track=track, twist=TwistSpec(0.0, 120.0))
    rig = Rig(character, spec)
    frames, twisted_by = _twisted_take(rig, None, 6)
    diag = rig.character.diagonal
    assert twisted_by > 0.02 * diag
    out = tmp_path / f"{encoding.replace('+', '-')}.glb"
    report = rig.export(out, frames, encoding=encoding)
    played = play(out, frames.times)
    gap = float(np.linalg.norm(played.positions - frames.positions, axis=2).max())
    if encoding == "skin":  # the file's own joints, twisted: what linear blend skinning of them shows
        assert gap <= report.max_error + 1e-6 * diag
    else:
        assert gap <= 1e-5 * diag


# ---------------------------------------------------------------------- the sample
def test_the_twist_tentacle_sample_renders_and_exports(tmp_path):
    import re
    import subprocess
    import sys
    from pathlib import Path

    from rigkit.gltf.validator import validate
    from rigkit.images import decode_image
    from support.tooling import require_validator

    modules = require_validator()
    sample = Path(__file__).resolve().parent.parent / "samples" / "twist_tentacle.py"
    res = subprocess.run(
        [sys.executable, str(sample), "--png", str(tmp_path), "--glb", str(tmp_path)],
        capture_output=True,
        text=True,
        timeout=300,
        cwd=tmp_path,
    )
    assert res.returncode == 0, res.stderr
    worst = float(re.search(r"largest difference from the formula: (\S+)°", res.stdout).group(1))
    assert worst < np.degrees(1e-3)
    assert "roll: 0.0° → 720.0° over 100 frames, largest step 7.27°" in res.stdout
    img = decode_image((tmp_path / "twist_tentacle.png").read_bytes(), where="twist_tentacle.png")
    assert img.shape[:2] == (540, 960)
    assert (img.reshape(-1, img.shape[2]) != img[0, 0]).any(axis=1).mean() > 0.05  # both tentacles show
    assert validate(tmp_path / "twist_roll.glb", modules=modules).ok


# ---------------------------------------------------------------------- the preview's key
def test_the_preview_twist_key_turns_the_selected_chain(tmp_path):
    from test_viewer_window import H, W, send

    from rigkit.viewer.display import init_gl
    from support.tooling import missing

    init_gl(True)  # headless EGL, before pyglet opens anything
    try:  # the in-process preview needs an OpenGL 3.3 context
        import pyglet
        from pyglet.window import key

        from rigkit.viewer import app

        pyglet.window.Window(8, 8, visible=False).close()
    except Exception as exc:  # pyglet raises platform-specific types
        missing(f"an OpenGL 3.3 context through headless EGL (Mesa libEGL): {type(exc).__name__}: {exc}")
    rig = tentacle()
    w = app.PreviewWindow(rig, width=W, height=H, visible=False, out_dir=tmp_path)
    try:
        w.dispatch_events()
        w.on_draw()
        rest = np.array(w.pose.positions)
        send(w, "on_key_press", key.V, 0)
        send(w, "on_key_press", key.V, 0)
        assert rig.spec.chains[0].twist == TwistSpec(0.0, 90.0)
        assert "twist of chain: 0° at the root → 90° at the tip" in w._message
        want = tentacle(twist=TwistSpec(0.0, 90.0)).pose()
        np.testing.assert_array_equal(w.pose.positions, want.positions)  # the same pose a rig file gives
        send(w, "on_key_press", key.V, key.MOD_SHIFT)
        send(w, "on_key_press", key.V, key.MOD_SHIFT)
        np.testing.assert_array_equal(w.pose.positions, rest)  # back to no twist: the rest, exactly
    finally:
        w.close()
