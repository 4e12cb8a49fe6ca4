"""The preview window in-process (headless EGL): synthetic mouse and keys, GPU read-backs.

Runs on a tentacle test double (``tests/viewer_double.py``) with the rig interface, and on
the default rig when it exists.
"""

import ctypes

import numpy as np
import pytest

from support.tooling import missing
from support.viewer_double import TentacleRig

W, H = 480, 320


@pytest.fixture(scope="module")
def app():
    from rigkit.viewer.display import init_gl

    init_gl(True)
    try:
        import pyglet

        from rigkit.viewer import app as app_module

        probe = pyglet.window.Window(8, 8, visible=False)
        probe.close()
    except Exception as exc:  # pyglet raises platform-specific types
        missing(f"an OpenGL 3.3 context through headless EGL (Mesa libEGL): {type(exc).__name__}: {exc}")
    return app_module


@pytest.fixture
def window(app, tmp_path):
    w = app.PreviewWindow(TentacleRig(), width=W, height=H, visible=False, out_dir=tmp_path)
    w.dispatch_events()  # the window's own start-up events (a resize) come first
    w.on_draw()
    yield w
    w.close()


def gpu_floats(buffer, shape):
    """Read a scene buffer back from the GPU (what is really drawn)."""
    from pyglet import gl

    out = np.empty(shape, np.float32)
    gl.glBindBuffer(gl.GL_COPY_READ_BUFFER, buffer.id)
    gl.glGetBufferSubData(gl.GL_COPY_READ_BUFFER, 0, out.nbytes, out.ctypes.data_as(ctypes.c_void_p))
    gl.glBindBuffer(gl.GL_COPY_READ_BUFFER, 0)
    return out


def send(window, *event):
    window.dispatch_event(*event)
    window.dispatch_events()  # outside app.run() events wait in pyglet's queue


def drag(window, start, end, steps=6, button=None, modifiers=0):
    from pyglet.window import mouse

    button = mouse.LEFT if button is None else button
    x0, y0 = start
    send(window, "on_mouse_press", x0, y0, button, modifiers)
    px, py = x0, y0
    for s in np.linspace(0, 1, steps + 1)[1:]:
        x, y = round(x0 + s * (end[0] - x0)), round(y0 + s * (end[1] - y0))
        send(window, "on_mouse_drag", x, y, x - px, y - py, button, modifiers)
        px, py = x, y
    send(window, "on_mouse_release", px, py, button, modifiers)
    window.on_draw()


def key(window, symbol):
    send(window, "on_key_press", symbol, 0)
    window.on_draw()


def handle_xy(window):
    xy, _ = window.camera.project(window.target)
    return xy


def test_drag_moves_target_under_cursor_and_deforms(window):
    rest_gpu = gpu_floats(window.scene.positions, (window.scene.vertex_count, 3))
    np.testing.assert_allclose(rest_gpu, window.rig.rest_positions, atol=1e-6)
    start = np.round(handle_xy(window))
    end = start + np.array([70, -60])
    drag(window, start, end)
    # the handle sits under the cursor where the drag ended ...
    assert np.linalg.norm(handle_xy(window) - end) <= 2.0
    # ... the chain's end reached it (the double's chain is long enough) ...
    np.testing.assert_allclose(window.pose.joints[-1], window.target, atol=1e-3)
    assert np.linalg.norm(window.target - window.rig.rest_target) > 0.1
    # ... and the mesh on the GPU is the deformed one
    posed = gpu_floats(window.scene.positions, (window.scene.vertex_count, 3))
    np.testing.assert_allclose(posed, window.pose.positions, atol=1e-5)
    assert np.abs(posed - rest_gpu).max() > 0.1
    normals = gpu_floats(window.scene.normals, (window.scene.vertex_count, 3))
    np.testing.assert_allclose(normals, window.pose.normals, atol=1e-5)


def test_drag_target_stays_in_camera_plane(window):
    before = window.target.copy()
    forward = window.camera.forward
    start = np.round(handle_xy(window))
    drag(window, start, start + np.array([-40, -25]))
    assert abs(np.dot(window.target - before, forward)) < 1e-9


def test_one_solve_per_frame_and_none_when_idle(window):
    from pyglet.window import mouse

    calls = window.rig.pose_calls
    for _ in range(3):
        window.on_draw()
    assert window.rig.pose_calls == calls  # idle frames solve nothing
    x, y = np.round(handle_xy(window))
    send(window, "on_mouse_press", x, y, mouse.LEFT, 0)
    for k in range(1, 8):  # many drag events between two frames ...
        send(window, "on_mouse_drag", x + 5 * k, y, 5, 0, mouse.LEFT, 0)
    window.on_draw()
    assert window.rig.pose_calls == calls + 1  # ... one solve, for the latest
    send(window, "on_mouse_release", x + 35, y, mouse.LEFT, 0)
    assert np.linalg.norm(handle_xy(window) - [x + 35, y]) <= 2.0


def test_press_off_handle_orbits_pans_and_zooms(window):
    from pyglet.window import key as keys
    from pyglet.window import mouse

    target = window.target.copy()
    yaw, center, distance = window.camera.yaw, window.camera.center.copy(), window.camera.distance
    drag(window, (20, 20), (80, 20))
    assert window.camera.yaw != yaw
    np.testing.assert_array_equal(window.target, target)  # orbiting leaves the target alone
    drag(window, (20, 20), (60, 50), button=mouse.RIGHT)
    assert np.linalg.norm(window.camera.center - center) > 1e-3
    c2 = window.camera.center.copy()
    drag(window, (20, 20), (60, 50), modifiers=keys.MOD_SHIFT)
    assert np.linalg.norm(window.camera.center - c2) > 1e-3
    send(window, "on_mouse_scroll", 100, 100, 0, 2)
    assert window.camera.distance < distance
    key(window, keys.F)  # frame again, from the current direction: the whole character in view
    xy, _ = window.camera.project(window.rig.rest_positions)
    assert np.all((xy >= 0) & (xy <= [W, H]))
    np.testing.assert_allclose(xy.min(0) + xy.max(0), [W, H], rtol=0.03)  # centered
    assert ((xy.max(0) - xy.min(0)) / [W, H]).max() > 0.75  # and filling the view (margin 0.8)


def _character_pixels(window, image):
    """Pixel colors where the mesh's camera-facing vertices project (inside the picture);
    vertices near the silhouette are left out (half their pixel is background)."""
    pos = window.pose.positions
    view = window.camera.eye - pos
    facing = np.einsum("ij,ij->i", window.pose.normals, view / np.linalg.norm(view, axis=1)[:, None]) > 0.4
    xy, _ = window.camera.project(pos)
    ok = (
        facing
        & np.all(np.isfinite(xy), 1)
        & (xy[:, 0] >= 1)
        & (xy[:, 0] < W - 1)
        & (xy[:, 1] >= 1)
        & (xy[:, 1] < H - 1)
    )
    cols, rows = xy[ok, 0].astype(int), (H - 1 - xy[ok, 1]).astype(int)
    return image[rows, cols, :3].astype(int)


def test_screenshot_shows_the_character(window, tmp_path):
    from pyglet.window import key as keys

    from rigkit.images import decode_image
    from rigkit.viewer.scene import BACKGROUND, MATERIAL

    key(window, keys.K)  # skeleton off: only the mesh over the background and grid
    key(window, keys.P)
    path = window.last_screenshot
    assert path is not None and path.parent == tmp_path and path.suffix == ".png"
    image = decode_image(path.read_bytes(), where=str(path))[..., :3]
    assert image.shape[:2] == (H, W)
    background = np.round(np.array(BACKGROUND[:3]) * 255)
    on = _character_pixels(window, image)
    assert len(on) > 100
    assert np.mean(np.abs(on - background).sum(1) > 30) > 0.95  # not background where the mesh is
    # the lit material: warm (red > blue) where the mesh is; the background is cool
    assert np.mean(on[:, 0] > on[:, 2] + 10) > 0.9 and MATERIAL[0] > MATERIAL[2]
    # far from the character (the top-left corner is above the horizon) it is background
    np.testing.assert_allclose(image[2, 2, :3], background, atol=3)


def test_keys_toggle_what_they_say(window):
    from pyglet.window import key as keys

    def image():
        return window.render_image()[..., :3].astype(int)

    base = image()
    key(window, keys.W)
    assert window.wireframe
    wire = image()
    assert np.abs(wire - base).sum(2).astype(bool).mean() > 0.005  # the edges show
    key(window, keys.W)
    assert not window.wireframe
    np.testing.assert_array_equal(image(), base)

    key(window, keys.K)
    assert not window.skeleton
    joints_xy, _ = window.camera.project(window.pose.joints[1:-1])

    def joint_color_at(img):
        return [img[H - 1 - int(y), int(x)] for x, y in joints_xy]

    from rigkit.viewer.scene import JOINT

    joint = np.round(np.array(JOINT[:3]) * 255)
    assert all(np.abs(c - joint).sum() > 40 for c in joint_color_at(image()))
    key(window, keys.K)
    assert window.skeleton
    assert all(np.abs(c - joint).sum() < 40 for c in joint_color_at(image()))

    grid = window.scene.show_grid
    key(window, keys.G)
    assert window.scene.show_grid is not grid
    help_ = window.show_help
    key(window, keys.H)
    assert window.show_help is not help_ and window._help.visible is not help_


def test_heat_map_key_uploads_the_field(window):
    from pyglet.window import key as keys

    assert window.heat_field is None
    key(window, keys.M)
    assert window.heat_field == "lambda"
    lam = window.rig.fields()["lambda"]
    gpu = gpu_floats(window.scene.scalars, (window.scene.vertex_count,))
    np.testing.assert_allclose(gpu, (lam - lam.min()) / (lam.max() - lam.min()), atol=1e-6)
    heat = window.render_image()[..., :3].astype(int)
    on = _character_pixels(window, heat)
    assert np.std(on, 0).max() > 30  # a ramp of colors, not one material color
    key(window, keys.M)
    assert window.heat_field is None


def test_deformer_key_switches_and_redeforms(window):
    from pyglet.window import key as keys

    start = np.round(handle_xy(window))
    drag(window, start, start + np.array([80, -70]))
    before = window.pose.positions.copy()
    key(window, keys.M)
    assert window.heat_field == "lambda"
    key(window, keys.D)
    assert window.rig.deformer == "harmonic"
    assert np.abs(window.pose.positions - before).max() > 1e-4  # re-deformed with the new deformer
    np.testing.assert_allclose(window.pose.target, window.target)
    assert window.heat_field is None  # "lambda" is not a field of this deformer
    key(window, keys.M)
    assert window.heat_field == "harmonic_0"
    key(window, keys.D)
    assert window.rig.deformer == "spline"


def test_reset_key_restores_rest_pose(window):
    from pyglet.window import key as keys

    start = np.round(handle_xy(window))
    drag(window, start, start + np.array([60, -60]))
    key(window, keys.R)
    np.testing.assert_allclose(window.target, window.rig.rest_target)
    posed = gpu_floats(window.scene.positions, (window.scene.vertex_count, 3))
    np.testing.assert_allclose(posed, window.rig.rest_positions, atol=1e-6)


def test_record_bake_export(window, tmp_path):
    from pyglet.window import key as keys

    key(window, keys.E)
    assert window.last_export is None  # nothing recorded yet
    key(window, keys.C)
    assert window.recording
    start = np.round(handle_xy(window))
    drag(window, start, start + np.array([50, -40]), steps=8)
    key(window, keys.C)
    assert not window.recording
    assert len(window.track_times) == 1 + 8
    assert np.all(np.diff(window.track_times) > 0)
    target = window.target.copy()
    key(window, keys.E)
    assert window.exporting  # in the background ...
    path = window.finish_export()  # ... until it is done
    assert path is not None and path.exists() and path.parent == tmp_path and path.suffix == ".glb"
    assert window.rig.exports == [str(path)]
    np.testing.assert_allclose(window.target, target)  # baking does not move the view's pose


def test_textured_character_uses_its_texture(app, tmp_path):
    w = app.PreviewWindow(TentacleRig(textured=True), width=W, height=H, visible=False, out_dir=tmp_path)
    try:
        assert w.scene.texture and not w.scene.show_grid
        w.skeleton = False
        on = _character_pixels(w, w.render_image())
        tex = w.rig.texture[..., :3].reshape(-1, 3).astype(int)
        # the checker's two colors are far apart; both show up (lit) on the mesh
        blueish = on[:, 2] > on[:, 0] + 20
        assert 0.2 < blueish.mean() < 0.8 and len(np.unique(tex, axis=0)) == 2
    finally:
        w.close()


def test_state_written_on_close(app, tmp_path):
    import json

    path = tmp_path / "state.json"
    w = app.PreviewWindow(TentacleRig(), width=W, height=H, visible=False, state_path=path)
    w.on_draw()
    start = np.round(handle_xy(w))
    drag(w, start, start + np.array([40, -30]))
    target = w.target.tolist()
    w.close()
    state = json.loads(path.read_text())
    np.testing.assert_allclose(state["target"], target)
    assert state["max_displacement"] > 0.05 and state["solves"] >= 1


def test_scene_rejects_bad_input(window):
    from rigkit.errors import InputError
    from rigkit.viewer.scene import Scene

    rest = window.rig.rest_positions
    with pytest.raises(InputError, match="faces"):
        Scene(np.array([[0, 1, len(rest)]]), rest)
    with pytest.raises(InputError, match="rest_positions"):
        Scene(window.rig.faces, rest[:, :2])
    with pytest.raises(InputError, match="non-finite"):
        Scene(window.rig.faces, np.where(np.arange(len(rest))[:, None] == 3, np.nan, rest))
    with pytest.raises(InputError, match="texture"):
        Scene(window.rig.faces, rest, np.zeros((len(rest), 2)), np.zeros((4, 4, 4), np.float32))
    with pytest.raises(InputError, match="positions/normals"):
        window.scene.set_mesh(rest[:-1], rest[:-1])
    with pytest.raises(InputError, match="field"):
        window.scene.set_field(np.zeros(3))


def test_constant_and_nan_fields_stay_finite(window):
    n = window.scene.vertex_count
    assert window.scene.set_field(np.full(n, 2.0)) == (2.0, 2.0)
    np.testing.assert_allclose(gpu_floats(window.scene.scalars, (n,)), 0.5)
    f = np.linspace(0, 1, n)
    f[::7] = np.nan
    window.scene.set_field(f)
    gpu = gpu_floats(window.scene.scalars, (n,))
    assert np.all(np.isfinite(gpu)) and gpu.min() >= 0 and gpu.max() <= 1


def test_resize_updates_the_camera(window):
    send(window, "on_resize", 300, 200)
    assert (window.camera.width, window.camera.height) == (300, 200)
    send(window, "on_resize", W, H)


def test_preview_without_a_display_says_so(tmp_path):
    import os
    import subprocess
    import sys

    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "RIGKIT_GL")}
    r = subprocess.run(
        [sys.executable, "-m", "rigkit", "preview"], capture_output=True, text=True, env=env, timeout=60, cwd=tmp_path
    )
    assert r.returncode == 2 and "needs a display" in r.stderr


@pytest.fixture(scope="module")
def small_default_rig():
    from rigkit.rig import default_rig

    return default_rig(0.5)


def test_default_rig_drag_solves_and_deforms(app, small_default_rig, tmp_path):
    rig = small_default_rig
    w = app.PreviewWindow(rig, width=W, height=H, visible=False, out_dir=tmp_path)
    try:
        w.dispatch_events()
        w.on_draw()
        assert w.scene.texture  # the salamander is textured
        rest_joints = np.asarray(w.pose.joints)
        chain_length = np.linalg.norm(np.diff(rest_joints, axis=0), axis=1).sum()
        start = np.round(handle_xy(w))
        end = start + np.array([-30, 40])  # lift the tail
        drag(w, start, end)
        assert np.linalg.norm(handle_xy(w) - end) <= 2.0
        assert np.linalg.norm(w.target - rig.rest_target) > 0.02 * chain_length
        assert np.linalg.norm(w.pose.joints[-1] - w.target) <= 0.01 * chain_length
        posed = gpu_floats(w.scene.positions, (w.scene.vertex_count, 3))
        np.testing.assert_allclose(posed, w.pose.positions, atol=1e-5)
        assert np.abs(posed - rig.rest_positions).max() > 0.02 * chain_length
        # the keys work on the real rig too
        key(w, pyglet_key("M"))
        assert w.heat_field == "lambda"
        key(w, pyglet_key("D"))
        assert rig.deformer == "harmonic"
        key(w, pyglet_key("D"))
        key(w, pyglet_key("R"))
        np.testing.assert_allclose(w.target, rig.rest_target)
    finally:
        w.close()


def pyglet_key(name):
    from pyglet.window import key as keys

    return getattr(keys, name)


def test_default_rig_record_bake_export_is_valid_gltf(app, small_default_rig, tmp_path, monkeypatch):
    from rigkit.gltf.validator import validate
    from rigkit.viewer import app as app_module
    from support.tooling import require_validator

    rig = small_default_rig
    w = app.PreviewWindow(rig, width=W, height=H, visible=False, out_dir=tmp_path)
    try:
        w.dispatch_events()
        w.on_draw()
        clock = iter(np.arange(0.0, 100.0, 0.1))  # a drag of 0.1 s per event, as a person would
        monkeypatch.setattr(app_module.time, "perf_counter", lambda: float(next(clock)))
        key(w, pyglet_key("C"))
        start = np.round(handle_xy(w))
        drag(w, start, start + np.array([-20, 30]), steps=6)
        key(w, pyglet_key("C"))
        key(w, pyglet_key("E"))
        w.finish_export()
        monkeypatch.undo()
        assert w.last_export is not None, w._message
        require_validator()
        report = validate(w.last_export)
        assert report.ok and not report.errors, report.messages
    finally:
        w.close()


def test_preview_of_a_file_without_rig_file_says_what_is_missing(tmp_path):
    import os
    import subprocess
    import sys

    from rigkit.creature import default_character
    from rigkit.gltf import save_character

    save_character(tmp_path / "creature.glb", default_character(0.25))  # a character, not a baked take

    def preview(name):
        env = {**os.environ, "RIGKIT_GL": "x11", "DISPLAY": os.environ.get("DISPLAY", ":0")}
        cmd = [sys.executable, "-m", "rigkit", "preview", name]
        return subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=60, cwd=tmp_path)

    r = preview("creature.glb")
    assert r.returncode == 2 and "--rig" in r.stderr and "creature.glb" in r.stderr
    r = preview("nope.glb")  # a missing file is said to be missing, not asked a rig file for
    assert r.returncode == 2 and "nope.glb" in r.stderr and "--rig" not in r.stderr


def test_a_rig_the_scene_refuses_leaves_no_window(app):
    import pyglet

    from rigkit.errors import InputError

    rig = TentacleRig()
    rig.faces = rig.faces + 10_000  # indices outside the mesh
    before = len(pyglet.app.windows)
    with pytest.raises(InputError, match="faces"):
        app.PreviewWindow(rig, width=W, height=H, visible=False)
    assert len(pyglet.app.windows) == before


def test_hovering_the_handle_highlights_it(window):
    from rigkit.viewer.overlay import TARGET, TARGET_ACTIVE

    def color():
        return tuple(window.scene._handle_colors[0])

    x, y = handle_xy(window)
    send(window, "on_mouse_motion", x + 40, y + 40, 0, 0)
    assert color() == TARGET
    send(window, "on_mouse_motion", x + 3, y - 2, 0, 0)
    assert color() == TARGET_ACTIVE
    send(window, "on_mouse_motion", x + 40, y + 40, 0, 0)
    assert color() == TARGET
