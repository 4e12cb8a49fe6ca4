"""The preview's frame: compute (solve, fit, deform, upload) and drawing at 1280×720.

Runs in a child process on a private Xvfb display with Mesa's llvmpipe (headless EGL when
Xvfb is missing), on the default rig (the tentacle test double when the default rig
cannot be built). Figures:

- compute per frame while dragging: ``rig.pose(target)`` plus the GPU upload, against
  the 8 ms budget (goal ratio ≤ 1);
- the upload alone (positions + normals through the mapped buffer) against pyglet's own
  vertex-list attribute assignment of the same arrays, measured in the same run;
- a drag through the window's own event path (mouse-drag events, then one drawn and
  swapped frame each): the frame-time distribution (median, p10, p90, max) against the
  33 ms budget of 30 fps, with the machine's load average beside it;
- the same drag while an export bakes in the background thread (the window must keep
  drawing: the distribution shows by how much the export slows it);
- ``rigkit preview`` as a user starts it on the default character: seconds from the
  command to the first drawn frame (goal ≤ 3 s), and its CPU use while the window sits
  idle (goal ≤ 2 % of a core; the window draws only on change).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from benchmarks._util import record

ROOT = Path(__file__).resolve().parent.parent


def _rig(quick: bool):
    try:
        from rigkit.rig import default_rig

        return default_rig(), "default rig"
    except Exception as exc:  # the rig is built elsewhere; fall back so the viewer is still measured
        sys.path.insert(0, str(ROOT / "tests"))
        from support.viewer_double import TentacleRig

        print(
            f"bench_viewer: default rig unavailable ({type(exc).__name__}: {exc}); using the test double",
            file=sys.stderr,
        )
        return TentacleRig(rings=161, sides=64), "tentacle double"


def _targets(rig, n: int) -> np.ndarray:
    """A drag as a person makes it, one target per frame.

    From the tip's rest position along a smooth loop of 0.3 chain lengths, a few percent of
    the chain per frame.
    """
    joints = np.asarray(rig.reset().joints, float)
    length = float(np.linalg.norm(np.diff(joints, axis=0), axis=1).sum())
    a = np.linspace(0, 2 * np.pi, n, endpoint=False)
    offset = np.stack([np.sin(a), 0.5 * np.sin(2 * a) + 0.5 * (1 - np.cos(a)), 1 - np.cos(a)], 1)
    return np.asarray(rig.rest_target, float) + 0.3 * length / 2 * offset


def _child(quick: bool, backend: str) -> list[dict]:
    from rigkit.viewer.display import init_gl

    init_gl(backend == "egl")
    from pyglet import gl

    from rigkit.viewer.app import PreviewWindow

    rig, label = _rig(quick)
    window = PreviewWindow(rig, width=1280, height=720, visible=backend != "egl")
    renderer = gl.gl_info.get_renderer()
    V = len(rig.rest_positions)
    n = 6 if quick else 40
    targets = _targets(rig, n)
    for _ in range(2):  # warm up: shaders, first uploads, caches
        window.dispatch_events()
        window.on_draw()
        window.flip()

    # compute: solve + fit + deform + upload, and its parts
    pose_t, upload_t, total_t = [], [], []
    pose = None
    for tgt in targets:
        t0 = time.perf_counter()
        pose = rig.pose(tgt, warm=pose)  # warm-started along the drag, as the preview does
        t1 = time.perf_counter()
        window._show(pose)
        gl.glFinish()
        t2 = time.perf_counter()
        pose_t.append(t1 - t0)
        upload_t.append(t2 - t1)
        total_t.append(t2 - t0)

    # upload reference: pyglet's vertex list, same arrays (position and normal attributes)
    prog = window.scene.mesh_program
    vlist = prog.vertex_list(V, gl.GL_TRIANGLES, position="f", normal="f")
    ref_t = []
    for tgt in targets[: max(2, n // 4)]:
        pose = rig.pose(tgt)
        t0 = time.perf_counter()
        vlist.position[:] = pose.positions.ravel()
        vlist.normal[:] = pose.normals.ravel()
        vlist.draw(gl.GL_POINTS)  # forces the copy to the GPU
        gl.glFinish()
        ref_t.append(time.perf_counter() - t0)
    vlist.delete()
    ours_upload = []
    for tgt in targets[: max(2, n // 4)]:
        pose = rig.pose(tgt)
        t0 = time.perf_counter()
        window.scene.set_mesh(pose.positions, pose.normals)
        gl.glFinish()
        ours_upload.append(time.perf_counter() - t0)

    def drag_frames(count: int) -> list[float]:
        """Frame times of a drag through the event path: press on the handle, move, one frame per move."""
        from pyglet.window import mouse

        x0, y0 = window.camera.project(window.target)[0]
        window.dispatch_event("on_mouse_press", x0, y0, mouse.LEFT, 0)
        times = []
        a = np.linspace(0, 2 * np.pi, count, endpoint=False)
        px, py = x0, y0
        for k in range(count):  # a loop of 120 × 80 pixels around the handle's start
            x, y = x0 + 60 * np.sin(a[k]), y0 + 40 * (1 - np.cos(a[k]))
            t0 = time.perf_counter()
            window.dispatch_event("on_mouse_drag", x, y, x - px, y - py, mouse.LEFT, 0)
            window.draw(1 / 60)  # solve + upload + draw + swap, as the event loop does
            gl.glFinish()
            times.append(time.perf_counter() - t0)
            px, py = x, y
        window.dispatch_event("on_mouse_release", px, py, mouse.LEFT, 0)
        window.draw(1 / 60)
        return times

    window._enable_event_queue = False  # events reach the handlers at once, as inside pyglet.app.run
    count = 12 if quick else 120
    load_before = os.getloadavg()[0]
    drag_t = drag_frames(count)
    load_after = os.getloadavg()[0]

    # the same drag while the take bakes in the background
    tracks = rig.tracks() if hasattr(rig, "tracks") else None
    export_t: list[float] = []
    export_done = None
    if tracks is not None:
        duration = 1.0 if quick else 4.0
        times = np.linspace(0.0, duration, 41)
        window.track_times = list(times)
        window.track_targets = [{n: tr.at(t) for n, tr in tracks.items()} for t in times]
        window.trim = [0.0, duration]
        import tempfile

        out = Path(tempfile.mkdtemp()) / "take.glb"
        t_export = time.perf_counter()
        window.export_recording(out)
        while window.exporting and (len(export_t) < count or not quick):
            export_t += drag_frames(6)
            window._check_export()
        window.finish_export()
        export_done = time.perf_counter() - t_export
    window.close()
    where = f"{label}, V={V}, {backend}, {renderer.split(' (')[0]}"
    med = lambda x: float(np.median(x))  # noqa: E731

    def dist(x: list[float]) -> dict:
        a = 1e3 * np.asarray(x)
        return {
            "p10_ms": float(np.percentile(a, 10)),
            "p90_ms": float(np.percentile(a, 90)),
            "max_ms": float(a.max()),
            "frames": len(a),
        }

    load = {"load_avg_1min": round(0.5 * (load_before + load_after), 2), "cpus": os.cpu_count()}
    extra_records = []
    if export_t:
        extra_records.append(
            record(
                f"viewer frame dragging during a background export 1280x720 [{where}]",
                1e3 * med(export_t),
                "ms",
                reference="33 ms (30 fps) budget",
                reference_value=1e3 / 30,
                goal=1.0,
                fps=1.0 / med(export_t),
                export_s=export_done,
                **dist(export_t),
                **load,
            )
        )
    return [
        record(
            f"viewer compute/frame (solve+fit+deform+upload) [{where}]",
            1e3 * med(total_t),
            "ms",
            reference="8 ms budget",
            reference_value=8.0,
            goal=1.0,
            pose_ms=1e3 * med(pose_t),
            upload_ms=1e3 * med(upload_t),
        ),
        record(
            f"  of which rig.pose (solve+fit+deform) [{where}]",
            1e3 * med(pose_t),
            "ms",
            reference="8 ms budget",
            reference_value=8.0,
            goal=1.0,
        ),
        record(
            f"  of which viewer upload (mesh+overlay) [{where}]",
            1e3 * med(upload_t),
            "ms",
            reference="8 ms budget",
            reference_value=8.0,
            goal=1.0,
        ),
        record(
            f"viewer mesh upload (mapped buffer) [{where}]",
            1e3 * med(ours_upload),
            "ms",
            reference="pyglet vertex_list attribute assignment",
            reference_value=1e3 * med(ref_t),
            goal=0.2,
        ),
        record(
            f"viewer frame while dragging 1280x720 [{where}]",
            1e3 * med(drag_t),
            "ms",
            reference="33 ms (30 fps) budget",
            reference_value=1e3 / 30,
            goal=1.0,
            fps=1.0 / med(drag_t),
            **dist(drag_t),
            **load,
        ),
        *extra_records,
    ]


def _cpu_seconds(pid: int) -> float:
    """User + system CPU time of process ``pid`` so far (Linux /proc)."""
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def _window_drawn(display: str, env: dict) -> bool:
    """Whether a visible preview window shows a drawn frame (not a blank, uniform window)."""
    found = subprocess.run(
        ["xdotool", "search", "--onlyvisible", "--name", "rigkit preview"], capture_output=True, text=True, env=env
    )
    if found.returncode != 0 or not found.stdout.split():
        return False
    shot = subprocess.run(
        ["import", "-window", found.stdout.split()[0], "-depth", "8", "rgb:-"], capture_output=True, env=env
    )
    pixels = np.frombuffer(shot.stdout, np.uint8)
    return shot.returncode == 0 and pixels.size > 0 and float(pixels.std()) > 5.0


def _start_and_idle(display: str, quick: bool) -> list[dict]:
    """``rigkit preview`` as a user runs it: time to the first frame, then CPU use at rest."""
    import shutil
    import tempfile

    if shutil.which("xdotool") is None or shutil.which("import") is None:
        print("bench_viewer: xdotool or ImageMagick import missing; start-up and idle not measured", file=sys.stderr)
        return []
    env = {**os.environ, "DISPLAY": display, "RIGKIT_GL": "x11"}
    state = Path(tempfile.mkdtemp()) / "state.json"
    cmd = [sys.executable, "-m", "rigkit", "preview", "--size", "1280x720", "--state", str(state)]
    load = os.getloadavg()[0]
    t0 = time.perf_counter()
    child = subprocess.Popen(cmd, env=env, cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    try:
        first = None
        while time.perf_counter() - t0 < 120 and child.poll() is None:
            if _window_drawn(display, env):
                first = time.perf_counter() - t0
                break
            time.sleep(0.02)
        if first is None:
            print(f"bench_viewer: the preview drew no frame: {child.stderr.read() if child.poll() is not None else ''}")
            return []
        time.sleep(1.0)  # let start-up work (first notifications, their expiry) settle
        span = 3.0 if quick else 10.0
        c0, w0 = _cpu_seconds(child.pid), time.perf_counter()
        time.sleep(span)
        idle = (_cpu_seconds(child.pid) - c0) / (time.perf_counter() - w0)
        subprocess.run(["xdotool", "search", "--name", "rigkit preview", "key", "Escape"], env=env, capture_output=True)
        child.wait(30)
    finally:
        if child.poll() is None:
            child.kill()
            child.wait()
    where = f"default character, Xvfb, load {load:.1f} on {os.cpu_count()} CPUs"
    return [
        record(
            f"rigkit preview: command to first frame [{where}]",
            first,
            "s",
            reference="3 s goal",
            reference_value=3.0,
            goal=1.0,
        ),
        record(
            f"rigkit preview: CPU at rest (% of a core) [{where}]",
            100 * idle,
            "%",
            reference="2 % goal",
            reference_value=2.0,
            goal=1.0,
            seconds=span,
        ),
    ]


def run(quick: bool) -> list[dict]:
    import shutil

    from rigkit.viewer.display import virtual_display

    cmd = [sys.executable, "-m", "benchmarks.bench_viewer", "--child"] + (["--quick"] if quick else [])
    env = {**os.environ}
    outside: list[dict] = []
    if shutil.which("Xvfb"):
        with virtual_display(1280, 800) as display:
            env.update(DISPLAY=display, RIGKIT_GL="x11")
            out = subprocess.run(
                [*cmd, "--backend", "x11"], capture_output=True, text=True, env=env, cwd=ROOT, timeout=900
            )
            outside = _start_and_idle(display, quick)
    else:
        env.pop("DISPLAY", None)
        env["RIGKIT_GL"] = "egl"
        out = subprocess.run([*cmd, "--backend", "egl"], capture_output=True, text=True, env=env, cwd=ROOT, timeout=900)
    if out.returncode != 0:
        print(f"bench_viewer: child failed:\n{out.stderr[-3000:]}", file=sys.stderr)
        return []
    sys.stderr.write(out.stderr)
    return json.loads(out.stdout.strip().splitlines()[-1]) + outside


if __name__ == "__main__":
    import argparse

    ap = argparse.ArgumentParser()
    ap.add_argument("--child", action="store_true")
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--backend", default="x11", choices=["x11", "egl"])
    a = ap.parse_args()
    if a.child:
        print(json.dumps(_child(a.quick, a.backend)))
    else:
        for r in run(a.quick):
            print(r)
