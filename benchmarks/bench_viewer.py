"""The preview's frame: compute (solve, fit, deform, upload) and drawing at 1280×720.

Runs in a child process on a private Xvfb display with Mesa's llvmpipe (headless EGL when
Xvfb is missing), on the default rig (the tentacle test double when the default rig
cannot be built). Figures:

- compute per frame while dragging: ``rig.pose(target)`` plus the GPU upload, against
  the 8 ms budget (goal ratio ≤ 1);
- the upload alone (positions + normals through the mapped buffer) against pyglet's own
  vertex-list attribute assignment of the same arrays, measured in the same run;
- drawing while dragging (a new target each frame: solve + upload + draw + swap) and
  idle (draw + swap), as frame time against the 50 ms budget of 20 fps.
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

    def frames(drag: bool) -> float:
        times = []
        for tgt in targets:
            t0 = time.perf_counter()
            if drag:
                window._pending = tgt
            window.dispatch_events()
            window.on_draw()
            window.flip()
            gl.glFinish()
            times.append(time.perf_counter() - t0)
        return float(np.median(times))

    drag_frame = frames(True)
    idle_frame = frames(False)
    window.close()
    where = f"{label}, V={V}, {backend}, {renderer.split(' (')[0]}"
    med = lambda x: float(np.median(x))  # noqa: E731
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
            1e3 * drag_frame,
            "ms",
            reference="50 ms (20 fps) budget",
            reference_value=50.0,
            goal=1.0,
            fps=1.0 / drag_frame,
        ),
        record(
            f"viewer frame idle 1280x720 [{where}]",
            1e3 * idle_frame,
            "ms",
            reference="50 ms (20 fps) budget",
            reference_value=50.0,
            goal=1.0,
            fps=1.0 / idle_frame,
        ),
    ]


def run(quick: bool) -> list[dict]:
    import shutil

    from rigkit.viewer.display import virtual_display

    cmd = [sys.executable, "-m", "benchmarks.bench_viewer", "--child"] + (["--quick"] if quick else [])
    env = {**os.environ}
    if shutil.which("Xvfb"):
        with virtual_display(1280, 800) as display:
            env.update(DISPLAY=display, RIGKIT_GL="x11")
            out = subprocess.run(
                [*cmd, "--backend", "x11"], capture_output=True, text=True, env=env, cwd=ROOT, timeout=900
            )
    else:
        env.pop("DISPLAY", None)
        env["RIGKIT_GL"] = "egl"
        out = subprocess.run([*cmd, "--backend", "egl"], capture_output=True, text=True, env=env, cwd=ROOT, timeout=900)
    if out.returncode != 0:
        print(f"bench_viewer: child failed:\n{out.stderr[-3000:]}", file=sys.stderr)
        return []
    sys.stderr.write(out.stderr)
    return json.loads(out.stdout.strip().splitlines()[-1])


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
