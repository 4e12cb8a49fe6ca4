"""The viewer from outside: a real window on a private Xvfb display driven with xdotool.

The test finds the window with ``xdotool search``, computes where the IK handle is from
the rig and the framing rule (the camera frames the rest mesh: ``frame_points``), presses
on it, drags, releases, presses a key and Esc; the window writes its final state
(``--state``) when it closes.
"""

import json
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from support.tooling import missing
from support.viewer_double import TentacleRig

HERE = Path(__file__).parent
W, H = 480, 360

CHILD = r"""
import sys
sys.path.insert(0, {tests!r})
from rigkit.viewer.display import init_gl
init_gl(False)
from rigkit.viewer.app import run
from support.viewer_double import TentacleRig
run(TentacleRig(), width={w}, height={h}, state_path={state!r})
"""


@pytest.fixture(scope="module")
def display():
    for tool in ("Xvfb", "xdotool"):
        if shutil.which(tool) is None:
            missing(f"{tool} (apt-get install xvfb xdotool)")
    from rigkit.viewer.display import virtual_display

    with virtual_display(800, 600) as name:
        yield name


def xdo(display, *args) -> str:
    out = subprocess.run(
        ["xdotool", *map(str, args)],
        check=True,
        timeout=30,
        capture_output=True,
        text=True,
        env={**os.environ, "DISPLAY": display},
    )
    return out.stdout


def handle_on_screen(rig) -> np.ndarray:
    from rigkit.viewer.camera import OrbitCamera

    cam = OrbitCamera(W, H)
    cam.look_broadside(rig.rest_positions)
    cam.frame_points(rig.rest_positions)
    return cam.project(rig.rest_target)[0]


def drive(display, cmd, rig, tmp_path, env_extra=None):
    """Start ``cmd``, drag its handle by (+80, +48) screen pixels, press K, then Esc."""
    env = {**os.environ, "DISPLAY": display, "RIGKIT_GL": "x11", **(env_extra or {})}
    child = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env, cwd=tmp_path)
    try:
        try:
            wid = xdo(display, "search", "--sync", "--onlyvisible", "--name", "rigkit preview").split()[0]
        except subprocess.TimeoutExpired:
            pytest.fail(f"no preview window appeared: {child.stderr.read() if child.poll() is not None else ''}")
        geo = dict(line.split("=") for line in xdo(display, "getwindowgeometry", "--shell", wid).split())
        lx, ly = int(geo["X"]), int(geo["Y"])
        assert (int(geo["WIDTH"]), int(geo["HEIGHT"])) == (W, H)
        time.sleep(0.5)  # let the first frames draw
        x, y = handle_on_screen(rig)
        sx, sy = lx + round(x), ly + H - round(y)  # screen y grows downward
        xdo(display, "mousemove", sx, sy)
        time.sleep(0.2)
        xdo(display, "mousedown", 1)
        time.sleep(0.2)
        for k in range(1, 9):
            xdo(display, "mousemove", sx + 10 * k, sy + 6 * k)
            time.sleep(0.05)
        time.sleep(0.3)
        xdo(display, "mouseup", 1)
        time.sleep(0.3)
        xdo(display, "key", "k")  # skeleton off
        time.sleep(0.3)
        xdo(display, "key", "Escape")
        child.wait(30)
    finally:
        if child.poll() is None:
            child.kill()
            child.wait()
    assert child.returncode == 0, child.stderr.read()[-3000:]
    end = np.array([sx + 80 - lx, H - (sy + 48 - ly)])  # the last cursor position, window pixels, y up
    return json.loads((tmp_path / "state.json").read_text()), end


def check(state, end):
    assert np.linalg.norm(np.array(state["handle_xy"]) - end) <= 2.0
    assert np.linalg.norm(np.array(state["target"]) - state["rest_target"]) > 1e-3
    assert state["max_displacement"] > 1e-3 and state["solves"] >= 1
    assert state["skeleton"] is False
    assert state["frames"] > 3


def test_xdotool_drag_and_key_change_the_pose(display, tmp_path):
    rig = TentacleRig()
    cmd = [sys.executable, "-c", CHILD.format(tests=str(HERE), w=W, h=H, state=str(tmp_path / "state.json"))]
    state, end = drive(display, cmd, rig, tmp_path)
    check(state, end)
    np.testing.assert_allclose(state["end_effector"], state["target"], atol=1e-3)  # within the double's reach


@pytest.fixture(scope="module")
def default_rig():
    from rigkit.rig import default_rig

    return default_rig()


def test_rigkit_preview_default_character_with_xdotool(display, default_rig, tmp_path):
    cmd = [sys.executable, "-m", "rigkit", "preview", "--size", f"{W}x{H}", "--state", str(tmp_path / "state.json")]
    state, end = drive(display, cmd, default_rig, tmp_path)
    check(state, end)
    assert state["deformer"] == default_rig.deformer


def test_rigkit_preview_gltf_file_with_rig_file_with_xdotool(display, tmp_path):
    from rigkit.creature import DEFAULT_CHAIN, default_character
    from rigkit.gltf import save_character
    from rigkit.rig import Rig
    from rigkit.rig.spec import RigSpec

    glb, rig_file = tmp_path / "salamander.glb", tmp_path / "tail.toml"
    save_character(glb, default_character(0.5))
    RigSpec.single(root=DEFAULT_CHAIN[0], tip=DEFAULT_CHAIN[1], keys=4, degree=3, deformer="harmonic").save(rig_file)
    rig = Rig.from_file(glb, rig_file)
    cmd = [
        sys.executable,
        "-m",
        "rigkit",
        "preview",
        str(glb),
        "--rig",
        str(rig_file),
        "--size",
        f"{W}x{H}",
        "--state",
        str(tmp_path / "state.json"),
    ]
    state, end = drive(display, cmd, rig, tmp_path)
    check(state, end)
    assert state["deformer"] == "harmonic"  # the rig file's deformer


# -- editing, timeline and export driven from outside -------------------------------------

SLOW_CHILD = r"""
import sys, time
sys.path.insert(0, {tests!r})
from rigkit.viewer.display import init_gl
init_gl(False)
from rigkit.viewer.app import run
from support.viewer_double import TentacleRig
rig = TentacleRig()
bake = rig.bake
def slow_bake(tracks, fps=30, progress=None):  # a bake that takes seconds, like a real character's
    def step(done, total):
        time.sleep(0.08)
        progress(done, total)
    return bake(tracks, fps=fps, progress=step)
rig.bake = slow_bake
run(rig, width={w}, height={h}, state_path={state!r}, out_dir={out!r}, title="tentacle")
"""


def session(display, cmd, tmp_path, actions, name="rigkit preview"):
    """Start ``cmd``, find its window, run ``actions(act)`` with window-pixel helpers, close with Esc."""
    env = {**os.environ, "DISPLAY": display, "RIGKIT_GL": "x11"}
    child = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env, cwd=tmp_path)
    try:
        try:
            wid = xdo(display, "search", "--sync", "--onlyvisible", "--name", name).split()[0]
        except subprocess.TimeoutExpired:
            pytest.fail(f"no preview window appeared: {child.stderr.read() if child.poll() is not None else ''}")
        geo = dict(line.split("=") for line in xdo(display, "getwindowgeometry", "--shell", wid).split())
        lx, ly = int(geo["X"]), int(geo["Y"])
        time.sleep(0.5)

        class Act:
            title = xdo(display, "getwindowname", wid).strip()

            @staticmethod
            def move(x, y):  # window pixels, y up
                xdo(display, "mousemove", lx + round(x), ly + H - round(y))
                time.sleep(0.05)

            @staticmethod
            def drag(start, end, steps=8, hold=None):
                Act.move(*start)
                xdo(display, "mousedown", 1)
                time.sleep(0.15)
                if hold:
                    xdo(display, "keydown", hold)
                    time.sleep(0.1)
                for s in np.linspace(0, 1, steps + 1)[1:]:
                    Act.move(start[0] + s * (end[0] - start[0]), start[1] + s * (end[1] - start[1]))
                time.sleep(0.2)
                xdo(display, "mouseup", 1)
                if hold:
                    xdo(display, "keyup", hold)
                time.sleep(0.2)

            @staticmethod
            def key(*names, wait=0.3):
                xdo(display, "key", *names)
                time.sleep(wait)

        actions(Act)
        xdo(display, "key", "Escape")
        child.wait(60)
    finally:
        if child.poll() is None:
            child.kill()
            child.wait()
    assert child.returncode == 0, child.stderr.read()[-3000:]
    return json.loads((tmp_path / "state.json").read_text())


def _double_cmd(tmp_path, child=CHILD, **extra):
    return [
        sys.executable,
        "-c",
        child.format(tests=str(HERE), w=W, h=H, state=str(tmp_path / "state.json"), out=str(tmp_path), **extra),
    ]


def test_xdotool_axis_drag_undo_redo(display, tmp_path):
    rig = TentacleRig()
    start = handle_on_screen(rig)
    seen = {}

    def actions(act):
        seen["title"] = act.title
        act.drag(start, start + np.array([70, 45]), hold="x")  # X held: along world x only
        act.key("ctrl+z")
        act.key("ctrl+shift+z")

    state = session(display, _double_cmd(tmp_path), tmp_path, actions)
    moved = np.array(state["target"]) - state["rest_target"]
    assert abs(moved[0]) > 0.05
    np.testing.assert_array_equal(moved[1:], 0.0)  # exactly on the axis
    assert state["undo"] == 1 and state["redo"] == 0

    def undo_only(act):
        act.drag(start, start + np.array([50, 30]))
        act.key("ctrl+z")

    state = session(display, _double_cmd(tmp_path), tmp_path, undo_only)
    assert state["target"] == state["rest_target"]  # undo restores the exact previous target
    assert state["redo"] == 1


def _baked_take(tmp_path):
    from rigkit.gltf import Character, export_animation

    rig = TentacleRig()
    times = np.array([0.0, 0.5, 1.0, 1.5])
    targets = rig.rest_target + np.array([[0, 0, 0], [0.6, -0.4, 0.1], [1.0, -0.9, 0.3], [-0.5, -0.5, 0.4]])
    positions = np.stack([rig.pose(t).positions for t in targets])
    path = tmp_path / "take.glb"
    export_animation(path, Character(rig.rest_positions, rig.faces), times, positions, encoding="morph")
    return path


def test_xdotool_baked_glb_plays(display, tmp_path):
    path = _baked_take(tmp_path)
    cmd = [
        sys.executable,
        "-m",
        "rigkit",
        "preview",
        str(path),
        "--size",
        f"{W}x{H}",
        "--state",
        str(tmp_path / "state.json"),
    ]
    seen = {}

    def actions(act):
        seen["title"] = act.title
        act.key("space", wait=0.8)

    state = session(display, cmd, tmp_path, actions)
    assert "take.glb" in seen["title"]
    assert state["baked"] and state["duration"] == pytest.approx(1.5)
    assert state["time"] > 0.2  # it played ...
    assert state["frames"] > 10  # ... drawing frame after frame
    assert state["max_displacement"] > 0.05


def test_xdotool_scrub_shows_what_render_draws_at_that_time(display, tmp_path):
    from rigkit.images import decode_image

    path = _baked_take(tmp_path)
    cmd = [
        sys.executable, "-m", "rigkit", "preview", str(path), "--size", f"{W}x{H}",
        "--state", str(tmp_path / "state.json"), "--out-dir", str(tmp_path),
    ]  # fmt: skip
    x = 10 + 0.6 * (W - 20)  # 60 % along the timeline bar

    def actions(act):
        act.key("h")  # help off (the screenshot has no text anyway)
        act.move(x, 46 + 10)
        xdo(display, "click", 1)
        time.sleep(0.4)
        act.key("p", wait=0.8)

    state = session(display, cmd, tmp_path, actions)
    t = state["time"]
    assert t == pytest.approx(0.6 * 1.5, abs=1.5 / (W - 20) * 2)
    shot = decode_image(Path(state["last_screenshot"]).read_bytes(), where="shot")[..., :3].astype(int)
    pictures = {}
    for name, when in (("same", t), ("other", 0.3)):
        out = tmp_path / f"{name}.png"
        args = ["render", str(path), "--time", repr(when), "--size", f"{W}x{H}", "--out", str(out)]
        env = {**os.environ, "DISPLAY": display, "RIGKIT_GL": "x11"}
        r = subprocess.run(
            [sys.executable, "-m", "rigkit", *args], capture_output=True, text=True, timeout=120, env=env
        )
        assert r.returncode == 0, r.stderr
        pictures[name] = decode_image(out.read_bytes(), where=name)[..., :3].astype(int)
    # the same picture up to anti-aliasing (render multisamples, the preview on llvmpipe does not)
    same = (np.abs(shot - pictures["same"]).sum(2) > 60).mean()
    other = (np.abs(shot - pictures["other"]).sum(2) > 60).mean()
    assert same < 0.01 and other > 5 * max(same, 0.002), (same, other)


def test_xdotool_export_in_the_background_keeps_drawing(display, tmp_path):
    rig = TentacleRig()
    start = handle_on_screen(rig)

    def actions(act):
        act.key("c")
        act.drag(start, start + np.array([60, 40]), steps=12)
        act.key("c")
        act.key("e", wait=0.1)
        for k in range(4):  # drag while the take bakes (the slow bake takes seconds)
            p = start + np.array([60, 40]) + np.array([(-1) ** k * 20, 10])
            act.drag(start + np.array([60, 40]), p, steps=4)
            act.drag(p, start + np.array([60, 40]), steps=4)

    state = session(display, _double_cmd(tmp_path, SLOW_CHILD), tmp_path, actions, name="tentacle")
    assert state["frames_during_export"] > 5  # frames kept coming while the export ran
    assert state["last_export"] is not None and Path(state["last_export"]).exists()
    assert state["solves"] > 10
