"""Camera, picking and overlay geometry of the viewer: pure numpy, no display needed."""

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from rigkit.errors import InputError
from rigkit.viewer.camera import OrbitCamera, look_at, perspective, ray_plane
from rigkit.viewer.overlay import grid_lines, motor_matrices, nice_step, overlay_lines

angles = st.floats(-3.0, 3.0)
pitches = st.floats(-1.4, 1.4)


def _camera(yaw, pitch, w=640, h=360, distance=4.0):
    cam = OrbitCamera(w, h)
    cam.center = np.array([0.3, 1.0, -0.2])
    cam.distance, cam.yaw, cam.pitch = distance, yaw, pitch
    return cam


def test_look_at_matches_pyglet_math():
    from pyglet.math import Mat4, Vec3  # pure Python: opens no display

    eye, center = np.array([1.0, 2.0, 3.0]), np.array([-0.5, 0.2, 0.1])
    ref = np.array(Mat4.look_at(Vec3(*eye), Vec3(*center), Vec3(0, 1, 0))).reshape(4, 4).T
    np.testing.assert_allclose(look_at(eye, center), ref, atol=1e-6)
    m = look_at(eye, center)
    np.testing.assert_allclose(m @ [*eye, 1], [0, 0, 0, 1], atol=1e-12)
    d = np.linalg.norm(center - eye)
    np.testing.assert_allclose(m @ [*center, 1], [0, 0, -d, 1], atol=1e-12)  # ahead is -z


def test_look_at_straight_down_is_finite():
    m = look_at([0, 5, 0], [0, 0, 0])
    assert np.all(np.isfinite(m))
    np.testing.assert_allclose(m[:3, :3] @ m[:3, :3].T, np.eye(3), atol=1e-12)


def test_perspective_maps_frustum_to_ndc_cube():
    fov, aspect, near, far = math.radians(50), 1.6, 0.1, 20.0
    p = perspective(fov, aspect, near, far)
    for z, ndc_z in ((near, -1.0), (far, 1.0)):
        top = z * math.tan(fov / 2)
        for corner in ([aspect * top, top], [-aspect * top, -top]):
            clip = p @ [*corner, -z, 1.0]
            np.testing.assert_allclose(clip[:3] / clip[3], [np.sign(corner[0]), np.sign(corner[1]), ndc_z], atol=1e-9)
    with pytest.raises(InputError):
        perspective(fov, aspect, 1.0, 0.5)


@given(angles, pitches, st.floats(0, 639), st.floats(0, 359))
def test_ray_and_project_are_inverse(yaw, pitch, x, y):
    cam = _camera(yaw, pitch)
    origin, direction = cam.ray(x, y)
    np.testing.assert_allclose(np.linalg.norm(direction), 1.0)
    for s in (0.5, 3.0, 10.0):
        xy, depth = cam.project(origin + s * direction)
        np.testing.assert_allclose(xy, [x, y], atol=1e-6)
        assert -1 <= depth <= 1


@given(angles, pitches, st.floats(0, 639), st.floats(0, 359))
def test_drag_point_is_under_cursor_on_camera_plane(yaw, pitch, x, y):
    cam = _camera(yaw, pitch)
    anchor = cam.center + np.array([0.2, -0.1, 0.3])
    p = cam.drag_point(x, y, anchor)
    assert p is not None
    np.testing.assert_allclose(np.dot(p - anchor, cam.forward), 0.0, atol=1e-9)
    np.testing.assert_allclose(cam.project(p)[0], [x, y], atol=1e-6)


def test_ray_plane_parallel_and_behind():
    assert ray_plane(np.zeros(3), np.array([1.0, 0, 0]), np.array([0, 1.0, 0]), np.array([0, 1.0, 0])) is None
    assert ray_plane(np.zeros(3), np.array([0, -1.0, 0]), np.array([0, 1.0, 0]), np.array([0, 1.0, 0])) is None
    np.testing.assert_allclose(
        ray_plane(np.zeros(3), np.array([0, 1.0, 0]), np.array([5, 2.0, 1]), np.array([0, 1.0, 0])), [0, 2, 0]
    )


def test_points_behind_the_eye_do_not_project():
    cam = _camera(0.3, 0.2)
    xy, _ = cam.project(cam.eye - 2 * cam.forward)
    assert np.all(np.isnan(xy))


@pytest.mark.parametrize("size", [(640, 360), (360, 640), (500, 500)])
@pytest.mark.parametrize("yaw,pitch", [(0.0, 0.0), (2.0, 0.7), (-1.0, -1.2)])
def test_frame_fits_the_box(size, yaw, pitch):
    lo, hi = np.array([-0.4, 0.0, -0.3]), np.array([0.6, 2.5, 0.2])
    cam = _camera(yaw, pitch, *size)
    cam.frame(lo, hi)
    corners = np.array([[a, b, c] for a in (lo[0], hi[0]) for b in (lo[1], hi[1]) for c in (lo[2], hi[2])])
    xy, depth = cam.project(corners)
    assert np.all(xy >= 0) and np.all(xy[:, 0] <= size[0]) and np.all(xy[:, 1] <= size[1])
    assert np.all(np.abs(depth) < 1)
    # ... and fills a fair part of the view (not framed from far away)
    extent = (xy.max(0) - xy.min(0)) / size
    assert extent.max() > 0.6  # tight: one side reaches the margin
    np.testing.assert_allclose(cam.project(cam.center)[0], [size[0] / 2, size[1] / 2], atol=1e-9)
    # the corners' extent is centered in the view (left margin = right margin, top = bottom)
    lo_xy, hi_xy = xy.min(0), xy.max(0)
    np.testing.assert_allclose(lo_xy + hi_xy, size, rtol=0.02)


def test_frame_points_is_tight_on_the_points():
    rng = np.random.default_rng(3)
    pts = rng.normal(size=(20000, 3)) * [1.0, 0.2, 0.5] + [3, 1, -2]
    cam = _camera(0.4, 0.3)
    cam.frame_points(pts, margin=0.8)
    xy, depth = cam.project(pts)
    assert np.all(np.abs(depth) < 1)
    inside = (xy >= 0) & (xy <= [640, 360])
    assert inside.mean() > 0.999  # subsampled to 4096 points: nearly all in view
    extent = (np.percentile(xy, 100, 0) - np.percentile(xy, 0, 0)) / [640, 360]
    assert extent.max() > 0.7  # tight: the widest side fills about the margin
    box = _camera(0.4, 0.3)
    box.frame(pts.min(0), pts.max(0), margin=0.8)
    assert cam.distance < box.distance  # closer than framing the bounding box
    with pytest.raises(InputError):
        cam.frame_points(np.zeros((0, 3)))


def test_frame_rejects_non_finite_bounds():
    with pytest.raises(InputError):
        OrbitCamera().frame([0, 0, np.nan], [1, 1, 1])


def test_orbit_keeps_distance_and_clamps_pitch():
    cam = _camera(0.0, 0.0)
    for _ in range(200):
        cam.orbit(13.0, -29.0)
        np.testing.assert_allclose(np.linalg.norm(cam.eye - cam.center), cam.distance)
    assert cam.pitch == pytest.approx(math.radians(89.0))
    assert np.all(np.isfinite(cam.view()))


def test_pan_moves_the_center_with_the_mouse():
    cam = _camera(0.7, 0.4)
    before = cam.center.copy()
    cam.pan(25.0, -10.0)
    # the old center now appears (25, -10) pixels from the middle of the view: the scene followed
    xy, _ = cam.project(before)
    np.testing.assert_allclose(xy - [320, 180], [25, -10], atol=1e-6)


def test_zoom_is_multiplicative_and_bounded():
    cam = _camera(0.0, 0.0)
    d = cam.distance
    cam.zoom(2)
    assert cam.distance == pytest.approx(d * 0.81)
    cam.zoom(-2)
    assert cam.distance == pytest.approx(d)
    cam.zoom(1e6)
    assert cam.distance >= 1e-4


@pytest.mark.parametrize("length", [0.013, 1.0, 7.3, 2500.0])
def test_nice_step(length):
    step = nice_step(length, 10)
    mantissa = step / 10 ** math.floor(math.log10(step) + 1e-12)
    assert any(math.isclose(mantissa, m) for m in (1, 2, 5, 10))
    assert length / 10 <= step < length / 10 * 2.5 + 1e-12


def test_grid_lies_on_the_ground_and_covers_the_box():
    lo, hi = np.array([-0.4, 0.1, -0.3]), np.array([0.6, 2.5, 0.2])
    seg, col = grid_lines(lo, hi)
    assert seg.shape[0] == col.shape[0] and seg.shape[0] % 2 == 0
    np.testing.assert_allclose(seg[:, 1], lo[1])
    assert seg[:, 0].min() < lo[0] and seg[:, 0].max() > hi[0]
    assert seg[:, 2].min() < lo[2] and seg[:, 2].max() > hi[2]
    assert np.all((col >= 0) & (col <= 1))


def test_overlay_lines_bones_axes_path():
    joints = np.array([[0, 0, 0], [0, 1, 0], [1, 1, 0.0]])
    mats = np.tile(np.eye(4), (2, 1, 1))
    mats[1, :3, 3] = [0, 1, 0]
    mats[1, :3, :3] = [[0, -1, 0], [1, 0, 0], [0, 0, 1]]  # 90° about z: x axis -> +y
    path = np.linspace([0, 0, 0], [1, 1, 0], 5)
    seg, col = overlay_lines(joints, mats, path, axis_length=0.1)
    assert len(seg) == 2 * 2 + 2 * 3 * 2 + 2 * 4
    np.testing.assert_allclose(seg[:4], [[0, 0, 0], [0, 1, 0], [0, 1, 0], [1, 1, 0]])
    axes = seg[4:16].reshape(2, 3, 2, 3)
    np.testing.assert_allclose(axes[1, 0, 1] - axes[1, 0, 0], [0, 0.1, 0], atol=1e-12)  # rotated x axis
    np.testing.assert_allclose(axes[0, 2, 1] - axes[0, 2, 0], [0, 0, 0.1], atol=1e-12)
    assert col.shape == (len(seg), 4)
    empty, _ = overlay_lines(None, None, None, 0.1)
    assert empty.shape == (0, 3)


def test_motor_matrices_accepts_motors():
    motor = pytest.importorskip("rigkit.algebra.motor")
    m = motor.Motor.from_rotvec(
        np.array([[0, 0, np.pi / 2], [0.3, 0, 0]]), translation=np.array([[1.0, 2, 3], [0, 0, 0]])
    )
    np.testing.assert_allclose(motor_matrices(m), m.as_matrix())
    assert motor_matrices(None).shape == (0, 4, 4)


def test_key_frames_sit_on_the_path_with_the_keys_rotation():
    from rigkit.viewer.overlay import key_frames

    rel = np.tile(np.eye(4), (3, 1, 1))
    rel[1, :3, :3] = [[0, -1, 0], [1, 0, 0], [0, 0, 1]]
    rel[1, :3, 3] = [5.0, 5.0, 5.0]  # a relative motor's translation is no position
    path = np.linspace([0, 0, 0], [0, 2, 0], 9)
    f = key_frames(rel, path, [0.0, 0.25, 1.0])
    np.testing.assert_allclose(f[:, :3, 3], [[0, 0, 0], [0, 0.5, 0], [0, 2, 0]])
    np.testing.assert_allclose(f[:, :3, :3], rel[:, :3, :3])
    np.testing.assert_allclose(key_frames(rel, path)[:, :3, 3], [[0, 0, 0], [0, 1, 0], [0, 2, 0]])
    np.testing.assert_allclose(key_frames(rel, None), rel)  # no path: the motors' own frames


def test_cull_side_closed_open_inside_out_and_seams():
    import trimesh

    from rigkit.viewer.overlay import cull_side

    box = trimesh.creation.box()
    v, f = np.asarray(box.vertices), np.asarray(box.faces)
    assert cull_side(v, f) == "back"
    assert cull_side(v, f[:, ::-1]) == "front"  # inside out
    assert cull_side(v, f[1:]) is None  # a hole
    g = f.copy()
    g[0] = g[0, ::-1]
    assert cull_side(v, g) is None  # one flipped face
    # a UV seam: split vertex 0 into a duplicate used by some faces; still closed when welded
    v2 = np.vstack([v, v[:1]])
    f2 = f.copy()
    f2[:4][f2[:4] == 0] = len(v)
    assert cull_side(v2, f2) == "back"
    from support.viewer_double import TentacleRig

    rig = TentacleRig()
    assert cull_side(rig.rest_positions, rig.faces) == "back"


def test_look_broadside_sees_a_long_shape_from_its_side():
    rng = np.random.default_rng(0)
    for axis in ([0, 0, 1.0], [1.0, 0, 0], [0.6, 0, -0.8]):
        a = np.array(axis)
        pts = rng.uniform(-1, 1, (3000, 1)) * 2 * a + rng.normal(size=(3000, 3)) * 0.1
        cam = _camera(0.0, 0.3)
        cam.look_broadside(pts, angle=math.radians(35))
        f = cam.forward * [1, 0, 1]
        f /= np.linalg.norm(f)
        assert abs(np.dot(f, a)) == pytest.approx(math.sin(math.radians(35)), abs=0.03)
        if abs(a[2]) > 0.3:  # the end that faces +Z is the near one (the eye turns to the front)
            front = a if a[2] > 0 else -a
            assert np.dot(cam.eye - cam.center, front) > 0
    round_ = rng.normal(size=(2000, 3))
    cam = _camera(0.7, 0.3)
    cam.look_broadside(round_)
    assert cam.yaw == 0.7  # no long axis: the view stays


def test_view_presets_look_along_the_axes():
    from rigkit.viewer.camera import parse_view

    cam = OrbitCamera(640, 360)
    for name, eye_dir in (("front", [0, 0, 1]), ("side", [1, 0, 0]), ("left", [-1, 0, 0]), ("top", [0, 1, 0])):
        cam.set_view(parse_view(name))
        np.testing.assert_allclose(-cam.forward, eye_dir, atol=1e-12)
        v = cam.view()[:3, :3]
        np.testing.assert_allclose(v @ v.T, np.eye(3), atol=1e-12)
    cam.set_view("top")  # like Blender's numpad 7: +X to the right, -Z (glTF's back) up the screen
    np.testing.assert_allclose(cam.view()[0, :3], [1, 0, 0], atol=1e-12)
    np.testing.assert_allclose(cam.view()[1, :3], [0, 0, -1], atol=1e-12)
    assert parse_view(" 30,-15 ") == (30.0, -15.0)
    for bad in ("diagonal", "30", "10,95", "nan,0"):
        with pytest.raises(InputError, match="--camera"):
            parse_view(bad)


@given(angles, pitches)
def test_orbit_up_is_the_world_up_seen_from_the_side(yaw, pitch):
    """The orbit's own up vector gives the same view as world +Y wherever both are defined."""
    cam = _camera(yaw, pitch)
    np.testing.assert_allclose(cam.view(), look_at(cam.eye, cam.center), atol=1e-9)


def test_frame_take_keeps_every_frame_in_view():
    rng = np.random.default_rng(3)
    rest = rng.normal(size=(200, 3))
    frames = [rest + np.array([2.0, 0.5, 0.0]) * k for k in range(4)]
    cam = OrbitCamera(640, 360)
    cam.frame_take(rest, frames, "front")
    for f in frames:
        xy, depth = cam.project(f)
        assert np.all((xy >= 0) & (xy <= [640, 360])) and np.all(np.abs(depth) < 1)
