"""The viewer from outside: a real window on a private Xvfb display driven with xdotool,
and ``rigkit render`` writing a PNG that shows the character."""

import json
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from tooling import missing

HERE = Path(__file__).parent
ROOT = HERE.parent

# Runs the preview on the test double; prints where the handle is once the first frame is up.
CHILD = r"""
import json, sys
sys.path.insert(0, {tests!r})
from rigkit.viewer.display import init_gl
init_gl(False)
import pyglet
from rigkit.viewer.app import PreviewWindow
from viewer_double import TentacleRig
w = PreviewWindow(TentacleRig(), width=480, height=360, state_path={state!r}, samples=0)
def ready(dt):
    x, y = w.camera.project(w.target)[0]
    print(json.dumps({{"handle": [float(x), float(y)], "location": list(w.get_location()),
                      "size": list(w.get_size())}}), flush=True)
pyglet.clock.schedule_once(ready, 0.3)
pyglet.app.run(1 / 30)
"""


@pytest.fixture(scope="module")
def display():
    for tool in ("Xvfb", "xdotool"):
        if shutil.which(tool) is None:
            missing(f"{tool} (apt-get install xvfb xdotool)")
    from rigkit.viewer.display import virtual_display

    with virtual_display(800, 600) as name:
        yield name


def xdo(display, *args):
    subprocess.run(["xdotool", *map(str, args)], check=True, timeout=10, env={**os.environ, "DISPLAY": display})


def test_xdotool_drag_and_key_change_the_pose(display, tmp_path):
    state = tmp_path / "state.json"
    env = {**os.environ, "DISPLAY": display, "RIGKIT_GL": "x11"}
    child = subprocess.Popen([sys.executable, "-c", CHILD.format(tests=str(HERE), state=str(state))],
                             stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env, cwd=tmp_path)
    try:
        line = child.stdout.readline()
        if not line:
            pytest.fail(f"the preview did not start: {child.stderr.read()[-2000:]}")
        info = json.loads(line)
        (x, y), (lx, ly), (w, h) = info["handle"], info["location"], info["size"]
        sx, sy = lx + round(x), ly + h - round(y)  # screen coordinates: y down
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
        child.wait(20)
    finally:
        if child.poll() is None:
            child.kill()
            child.wait()
    assert child.returncode == 0, child.stderr.read()[-2000:]
    s = json.loads(state.read_text())
    end = np.array([sx + 80 - lx, h - (sy + 48 - ly)])  # the final cursor in window pixels, y up
    assert np.linalg.norm(np.array(s["handle_xy"]) - end) <= 2.0
    assert np.linalg.norm(np.array(s["target"]) - s["rest_target"]) > 0.1
    np.testing.assert_allclose(s["end_effector"], s["target"], atol=1e-3)
    assert s["max_displacement"] > 0.1 and s["solves"] >= 1
    assert s["skeleton"] is False
    assert s["frames"] > 3
