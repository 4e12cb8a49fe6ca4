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
