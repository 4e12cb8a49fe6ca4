"""The preview's editing, timeline and export in-process (headless EGL), driven by events.

Undo/redo, axis and depth drags, snapping, several chains, the timeline (record, play,
scrub, trim), background export, the heat-map colour bar, the help and the keys' feedback,
and drawing only on change. The same window driven from outside (Xvfb + xdotool) is in
``test_viewer_outside.py``.
"""

import threading
import time

import numpy as np
import pytest
from test_viewer_window import H, W, app, drag, handle_xy, key, send  # noqa: F401  (the app fixture)

from support.viewer_double import TentacleRig


@pytest.fixture
def window(app, tmp_path):  # noqa: F811
    w = app.PreviewWindow(TentacleRig(), width=W, height=H, visible=False, out_dir=tmp_path, title="tentacle.glb")
    w.dispatch_events()
    w.on_draw()
    yield w
    w.close()


def keys():
    from pyglet.window import key as k

    return k


def press(window, symbol, modifiers=0):
    send(window, "on_key_press", symbol, modifiers)
    window.on_draw()


def test_title_names_the_file(window):
    assert window.caption == "rigkit preview — tentacle.glb"


def test_undo_redo_restore_the_exact_targets(window):
    k = keys()
    rest = window.target.copy()
    start = np.round(handle_xy(window))
    drag(window, start, start + np.array([40, -30]))
    first = window.target.copy()
    drag(window, np.round(handle_xy(window)), np.round(handle_xy(window)) + np.array([-25, 35]))
    second = window.target.copy()
    assert len(window.undo_stack) == 2 and not np.allclose(first, second)
    press(window, k.Z, k.MOD_CTRL)
    np.testing.assert_array_equal(window.target, first)  # exactly, not re-solved nearby
    press(window, k.Z, k.MOD_CTRL)
    np.testing.assert_array_equal(window.target, rest)
    press(window, k.Z, k.MOD_CTRL | k.MOD_SHIFT)
    np.testing.assert_array_equal(window.target, first)
    press(window, k.Y, k.MOD_CTRL)
    np.testing.assert_array_equal(window.target, second)
    press(window, k.Y, k.MOD_CTRL)
    assert "nothing to redo" in window._message
    # a new move after an undo drops the redo history
    press(window, k.Z, k.MOD_CTRL)
    press(window, k.R)  # reset is a move too
    np.testing.assert_array_equal(window.target, rest)
    assert window.redo_stack == []
    press(window, k.Z, k.MOD_CTRL)
    np.testing.assert_array_equal(window.target, first)
    # the mesh shown is the pose of the restored target
    np.testing.assert_allclose(window.pose.positions, window.rig.pose(first).positions, atol=1e-6)


@pytest.mark.parametrize("axis", [0, 1, 2])
def test_drag_with_an_axis_key_moves_along_that_axis_only(window, axis):
    k = keys()
    symbol = (k.X, k.Y, k.Z)[axis]
    window.camera.set_view((30.0, 20.0))  # no axis seen end-on
    window._update_handles()
    window.on_draw()
    before = window.target.copy()
    send(window, "on_key_press", symbol, 0)
    start = np.round(handle_xy(window))
    drag(window, start, start + np.array([45, 35]))
    send(window, "on_key_release", symbol, 0)
    moved = window.target - before
    others = [i for i in range(3) if i != axis]
    np.testing.assert_allclose(moved[others], 0.0, atol=1e-12)
    assert abs(moved[axis]) > 0.05
    # without the key the same drag moves in the camera plane: off the axis
    before = window.target.copy()
    start = np.round(handle_xy(window))
    drag(window, start, start + np.array([45, 35]))
    assert np.abs((window.target - before)[others]).max() > 0.01


def test_ctrl_drag_moves_in_depth(window):
    k = keys()
    before = window.target.copy()
    start = np.round(handle_xy(window))
    drag(window, start, start + np.array([0, 40]), modifiers=k.MOD_CTRL)
    moved = window.target - before
    ray = before - window.camera.eye
    assert np.linalg.norm(moved) > 0.05
    np.testing.assert_allclose(np.cross(moved, ray), 0.0, atol=1e-9)  # along the eye's ray through the target
    assert moved @ ray > 0  # up is away from the eye
    np.testing.assert_allclose(handle_xy(window), start, atol=1.0)  # it stays under the cursor's start


def test_out_of_reach_is_shown_and_snap_brings_the_target_to_the_tip(window):
    from rigkit.viewer.overlay import TARGET_OUT

    k = keys()
    window.camera.zoom(-8)  # far away: room to drag past the chain's reach
    window.on_draw()
    start = np.round(handle_xy(window))
    drag(window, start, start + np.array([150, 0]))
    c = window.pose.chains[0]
    assert np.linalg.norm(c.target - c.points[0]) > window.rig.length  # past reach
    assert "OUT OF REACH" in window.status_text() and f"IK error {c.error:.3g}" in window.status_text()
    assert tuple(window.scene._handle_colors[0]) == TARGET_OUT
    image = window.render_image()[..., :3].astype(int)
    x, y = handle_xy(window)
    np.testing.assert_allclose(image[H - 1 - int(y), int(x)], np.round(np.array(TARGET_OUT[:3]) * 255), atol=12)
    press(window, k.T)
    np.testing.assert_allclose(window.target, c.points[-1], atol=1e-12)
    assert window.pose.chains[0].reached and "OUT OF REACH" not in window.status_text()
    press(window, k.Z, k.MOD_CTRL)  # the snap is undoable
    np.testing.assert_array_equal(window.target, c.target)


def test_reach_sphere_is_drawn_on_demand(window):
    k = keys()
    press(window, k.K)  # skeleton off: the sphere alone in the overlay
    base = window.render_image()[..., :3].astype(int)
    press(window, k.O)
    assert window.show_reach and window.scene.guides.count > 0
    sphere = window.render_image()[..., :3].astype(int)
    changed = np.abs(sphere - base).sum(2) > 20
    # the outline circle: its radius on screen is the chain's length
    root = window.pose.chains[0].points[0]
    (cx, cy), _ = window.camera.project(root)
    ys, xs = np.nonzero(changed)
    r = np.hypot(xs - cx, (H - 1 - ys) - cy)
    assert changed.sum() > 100 and np.median(r) > 20
    press(window, k.O)
    np.testing.assert_array_equal(window.render_image()[..., :3].astype(int), base)


def test_cones_key_draws_cones(window):
    k = keys()
    window.rig.cone = 40.0
    window._info["chain"]["cone"] = 40.0
    press(window, k.J)
    assert window.show_cones and window.scene.guides.count > 0
    press(window, k.J)
    assert window.scene.guides.count == 0


def test_view_presets_and_framing_the_pose(window):
    k = keys()
    press(window, k.NUM_1)
    np.testing.assert_allclose(-window.camera.forward, [0, 0, 1], atol=1e-12)
    press(window, k._3)
    np.testing.assert_allclose(-window.camera.forward, [1, 0, 0], atol=1e-12)
    press(window, k.NUM_7)
    np.testing.assert_allclose(-window.camera.forward, [0, 1, 0], atol=1e-12)
    press(window, k.NUM_1, k.MOD_CTRL)
    np.testing.assert_allclose(-window.camera.forward, [0, 0, -1], atol=1e-12)
    press(window, k.NUM_3)
    start = np.round(handle_xy(window))
    drag(window, start, start + np.array([120, 90]))  # a big bend: the tip leaves the rest mesh's box
    press(window, k.F)
    xy, _ = window.camera.project(window.pose.positions)
    assert np.all((xy >= 0) & (xy <= [W, H]))  # the posed mesh is in view


def test_every_key_gives_feedback_and_is_in_the_help(window):
    from rigkit.viewer.app import HELP

    k = keys()
    for symbol in (
        k.G,
        k.W,
        k.K,
        k.J,
        k.O,
        k.D,
        k.M,
        k.N,
        k.B,
        k.T,
        k.TAB,
        k.F,
        k.P,
        k.E,
        k.SPACE,
        k.X,
        k.H,
        k.F1,
        k.A,
    ):
        window._message = ""
        press(window, symbol)
        assert window._message, k.symbol_string(symbol)
    for word in (
        "Esc/Q",
        "H/F1",
        "Ctrl+Z",
        "Ctrl+Shift+Z",
        "Tab",
        "X/Y/Z",
        "Ctrl",
        "Shift+F",
        "1/3/7",
        "Space",
        "[ / ]",
    ):
        assert word in HELP, word
    for letter in "DMWKJOGRTCENBPF":
        assert f"{letter}  " in HELP, letter


def test_heat_map_has_a_labelled_colour_bar(window):
    from pyglet import gl

    from rigkit.viewer import scene as _scene
    from rigkit.viewer.overlay import heat_colors

    k = keys()
    press(window, k.M)
    assert window._bar.visible and "λ" in window._bar_name.text
    lo, hi = window.heat_range
    assert window._bar_lo.text == f"{lo:.3g}" and window._bar_hi.text == f"{hi:.3g}"
    window.on_draw()  # the whole frame, text and bar, into the back buffer
    gl.glReadBuffer(gl.GL_BACK)
    image = _scene.read_pixels(W, H)[..., :3].astype(int)
    x = int(window._bar.x + 9)
    y0, y1 = window._bar.y, window._bar.y + window._bar.height
    for frac in (0.1, 0.5, 0.9):
        y = int(y0 + frac * (y1 - y0))
        np.testing.assert_allclose(image[H - 1 - y, x], 255 * heat_colors(frac), atol=6)
    press(window, k.M)
    assert not window._bar.visible


def test_draws_only_when_something_changed(window):
    import pyglet

    window._draw_scheduled = False
    pyglet.clock.tick()
    assert not window._draw_scheduled and not window._ticking  # idle: nothing scheduled
    frames = window.frames
    for _ in range(3):
        pyglet.clock.tick()
    assert window.frames == frames
    send(window, "on_mouse_scroll", 10, 10, 0, 1)
    assert window._draw_scheduled  # a change asks for one frame


def _record(window, moves=((40, -30), (30, 20))):
    k = keys()
    press(window, k.C)
    for dxy in moves:
        start = np.round(handle_xy(window))
        drag(window, start, start + np.array(dxy), steps=5)
    press(window, k.C)


def test_recording_starts_with_the_drag_and_plays_back(window):
    from rigkit.rig.track import Track

    k = keys()
    press(window, k.C)
    time.sleep(0.3)  # waiting before the first drag is not part of the take
    start = np.round(handle_xy(window))
    drag(window, start, start + np.array([40, -30]), steps=5)
    press(window, k.C)
    assert window.track_times[0] == 0.0 and window.duration < 0.25
    times = np.array(window.track_times)
    targets = np.array([s["chain"] for s in window.track_targets])
    # scrub: the pose at t is the take's interpolated target
    for t in (0.3 * window.duration, 0.8 * window.duration):
        window.seek(t)
        np.testing.assert_allclose(window.target, Track(times, targets).at(t), atol=1e-12)
    press(window, k.HOME)
    assert window.time == 0.0
    np.testing.assert_allclose(window.target, targets[0], atol=1e-12)
    press(window, k.SPACE)
    assert window.playing and window._ticking
    window._tick(window.duration / 2)
    assert 0 < window.time < window.duration
    window._tick(window.duration)
    assert not window.playing and window.time == window.duration and not window._ticking
    np.testing.assert_allclose(window.target, targets[-1], atol=1e-12)


def test_scrubbing_on_the_timeline_bar(window):
    from pyglet.window import mouse

    _record(window)
    y = 46 + 10  # on the bar
    send(window, "on_mouse_press", W // 2, y, mouse.LEFT, 0)
    assert window._drag == "scrub"
    assert window.time == pytest.approx(window.duration * (W // 2 - 10) / (W - 20))
    send(window, "on_mouse_drag", W - 10, y, W // 2 - 10, 0, mouse.LEFT, 0)
    send(window, "on_mouse_release", W - 10, y, mouse.LEFT, 0)
    assert window.time == pytest.approx(window.duration)


def test_trimmed_take_is_what_gets_exported(window):
    from rigkit.rig.track import Track
    from rigkit.viewer.app import trimmed

    k = keys()
    _record(window)
    times = np.array(window.track_times)
    targets = np.array([s["chain"] for s in window.track_targets])
    t_in, t_out = 0.25 * window.duration, 0.7 * window.duration
    window.seek(t_in)
    press(window, k.BRACKETLEFT)
    window.seek(t_out)
    press(window, k.BRACKETRIGHT)
    assert window.trim == [t_in, t_out]
    press(window, k.B)  # 60 fps
    assert window.fps == 60.0
    path = window.export_recording(wait=True)
    assert path == window.last_export and path.exists()
    import json

    report = json.loads(path.read_text())
    baked = np.array(report["targets"])
    track = Track(times, targets)
    expected = track.at(np.clip(t_in + np.arange(len(baked)) / 60.0, t_in, t_out))
    np.testing.assert_allclose(baked, expected, atol=1e-9)  # the cut take, from the in-point, at 60 fps
    assert len(baked) == int(np.floor((t_out - t_in) * 60 + 1e-9)) + 1
    cut_t, cut_p = trimmed(times, targets, t_in, t_out)
    assert cut_t[0] == 0.0 and cut_t[-1] == pytest.approx(t_out - t_in)
    np.testing.assert_allclose(cut_p[[0, -1]], track.at([t_in, t_out]), atol=1e-12)


def test_export_runs_in_the_background_while_the_window_draws(window, monkeypatch):
    """While the take bakes in its thread, drags are still solved and frames still drawn."""
    k = keys()
    _record(window)
    release = threading.Event()
    real_bake = window.rig.bake

    def slow_bake(tracks, fps=30, progress=None):
        def step(done, total):
            progress(done, total)
            if done == 1:
                release.wait(20)  # hold the export until the window has worked meanwhile

        return real_bake(tracks, fps=fps, progress=step)

    monkeypatch.setattr(window.rig, "bake", slow_bake)
    press(window, k.E)
    assert window.exporting and window._export_thread.is_alive()
    frames, solves = window.frames, window.solves
    for _ in range(3):
        start = np.round(handle_xy(window))
        drag(window, start, start + np.array([10, 8]), steps=3)
    assert window.exporting and window._export_thread.is_alive()  # still baking ...
    assert window.frames >= frames + 3 and window.solves >= solves + 3  # ... and the window kept working
    assert window.frames_during_export >= 3
    assert window._ex_fill.visible and window._ex_fill.width > 0  # the progress bar shows
    release.set()
    assert window.finish_export() is not None and not window.exporting


def test_several_chains_each_have_a_handle_picked_by_click(app, tmp_path):  # noqa: F811
    from rigkit.rig import default_rig

    rig = default_rig(0.5)
    w = app.PreviewWindow(rig, width=W, height=H, visible=False, out_dir=tmp_path)
    try:
        w.dispatch_events()
        w.on_draw()
        assert w.chains == rig.chain_names and len(w.scene._handles) == len(rig.chain_names)
        before = {n: v.copy() for n, v in w.targets.items()}
        # a chain other than the first: the one whose handle is nearest the picture's middle
        xy, _ = w.camera.project(np.array([before[n] for n in w.chains]))
        others = [i for i in range(1, len(w.chains)) if np.all(np.isfinite(xy[i]))]
        i = min(others, key=lambda j: np.linalg.norm(xy[j] - xy[np.arange(len(xy)) != j], axis=1).min() * -1)
        start = np.round(xy[i])
        assert w.handle_at(*start) == i
        drag(w, start, start + np.array([15, 20]))
        assert w.selected == i
        name = w.chains[i]
        assert np.linalg.norm(w.targets[name] - before[name]) > 1e-3
        for n in w.chains:  # only that chain's target moved
            if n != name:
                np.testing.assert_array_equal(w.targets[n], before[n])
        np.testing.assert_allclose(w.pose.chain(name).target, w.targets[name])
        press(w, keys().TAB)
        assert w.selected == (i + 1) % len(w.chains)
    finally:
        w.close()


def test_a_baked_file_plays_and_scrubs_to_its_frames(app, tmp_path):  # noqa: F811
    from test_viewer_window import gpu_floats

    from rigkit.gltf import Character, export_animation
    from rigkit.viewer.baked import BakedTake, character_at

    rig = TentacleRig()
    targets = rig.rest_target + np.array([[0, 0, 0], [0.6, -0.4, 0.1], [1.0, -0.9, 0.3]])
    path = tmp_path / "take.glb"
    positions = np.stack([rig.pose(t).positions for t in targets])
    export_animation(path, Character(rig.rest_positions, rig.faces), np.array([0.0, 0.5, 1.0]), positions)
    w = app.PreviewWindow(take=BakedTake(path), width=W, height=H, visible=False, title="take.glb")
    try:
        w.on_draw()
        assert w.baked and w.chains == () and w.duration == pytest.approx(1.0)
        for t in (0.25, 0.5, 1.0):
            w.seek(t)
            w.on_draw()
            gpu = gpu_floats(w.scene.positions, (w.scene.vertex_count, 3))
            np.testing.assert_allclose(gpu, character_at(path, t).vertices, atol=1e-5)
        press(w, keys().HOME)
        press(w, keys().SPACE)
        assert w.playing
        w._tick(0.4)
        assert w.time == pytest.approx(0.4)
        press(w, keys().D)  # keys that need a rig say so
        assert "baked" in w._message
    finally:
        w.close()


def test_s_toggles_stretch_on_the_selected_chain_and_the_status_shows_it(app, tmp_path):  # noqa: F811
    from rigkit.rig import Rig, RigSpec
    from rigkit.shapes import skinned_tentacle

    rig = Rig(skinned_tentacle(), RigSpec.single(root="t0", tip="t6", keys=4))
    w = app.PreviewWindow(rig, width=W, height=H, visible=False, out_dir=tmp_path)
    try:
        w.dispatch_events()
        w.on_draw()
        w.set_targets({"chain": rig.rest_target * 1.3})
        w.on_draw()
        assert w.state()["stretch"] == {"chain": 1.0} and "stretch" not in w.status_text()
        rigid = w.pose.positions.copy()
        L = rig.bindings[0].chain.length
        assert w.reach(0) == pytest.approx(L)
        press(w, keys().S)
        assert rig.stretch_of("chain") is not None
        assert w.reach(0) == pytest.approx(1.5 * L)  # the reach sphere shows the stretch limit
        assert w.state()["stretch"]["chain"] == pytest.approx(1.3)
        assert "stretch x1.300" in w.status_text()
        assert w.pose.positions[:, 0].max() > rigid[:, 0].max() + 0.5  # the tip reaches the target
        press(w, keys().S)
        assert rig.stretch_of("chain") is None and w.state()["stretch"] == {"chain": 1.0}
        np.testing.assert_array_equal(w.pose.positions, rigid)
    finally:
        w.close()


def test_s_on_a_rig_without_stretch_says_so(window):
    press(window, keys().S)
    assert window._message == "this rig has no stretch to toggle"


def test_twist_turns_and_stretch_toggles_are_undo_steps(app, tmp_path):  # noqa: F811
    """Ctrl+Z takes back a twist turn (V) or a stretch toggle (S) as it takes back a drag."""
    from rigkit.rig import Rig, RigSpec
    from rigkit.shapes import skinned_tentacle

    rig = Rig(skinned_tentacle(), RigSpec.single(root="t0", tip="t6", keys=4))
    w = app.PreviewWindow(rig, width=W, height=H, visible=False, out_dir=tmp_path)
    k = keys()
    try:
        w.dispatch_events()
        w.on_draw()
        w.set_targets({"chain": rig.rest_target * 1.3})  # beyond reach: stretch shows
        w.on_draw()
        base = w.pose.positions.copy()
        press(w, k.V)  # twist 45° at the tip
        assert rig.binding("chain").spec.twist.end == pytest.approx(45.0)
        twisted = w.pose.positions.copy()
        assert np.abs(twisted - base).max() > 1e-3
        press(w, k.S)  # stretch on
        assert rig.stretch_of("chain") is not None
        assert len(w.undo_stack) == 3 and w.redo_stack == []  # the move, the turn, the toggle
        press(w, k.Z, k.MOD_CTRL)
        assert rig.stretch_of("chain") is None
        np.testing.assert_array_equal(w.pose.positions, twisted)
        press(w, k.Z, k.MOD_CTRL)
        assert rig.binding("chain").spec.twist is None
        np.testing.assert_array_equal(w.pose.positions, base)  # the untwisted pose, exactly
        press(w, k.Y, k.MOD_CTRL)  # redo the turn
        assert rig.binding("chain").spec.twist.end == pytest.approx(45.0)
        np.testing.assert_array_equal(w.pose.positions, twisted)
        press(w, k.R)  # a new step drops the redo history: the toggle is gone
        assert w.redo_stack == [] and rig.stretch_of("chain") is None
    finally:
        w.close()
