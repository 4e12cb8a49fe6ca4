"""Harmonic skinning frames against compiled skinning; the frame under load; kernel start-up; cage cost.

- One harmonic-skinning frame (`skins.HarmonicSkin.pose`) of a 100,000-vertex tube with 8
  ring handles against compiled 8-influence linear blend skinning on the same mesh and the
  same weights (`benchmarks.references.lbs`, same precision), goal ≤ 1.0; in float32 too
  (reported); with weights truncated to 4 against compiled 4-influence LBS (goal ≤ 1.0); and,
  for context, against compiled dual-quaternion skinning with the 8 influences (no goal).
  Each pair is timed in alternation, best of rounds.
- The same float64 frame with the other core busy (a spinning child process pinned to it,
  resumed and paused between rounds with SIGCONT / SIGSTOP) against the frame with it paused,
  default BLAS settings, goal ≤ 1.2 (wall time; the thread CPU times beside it): the per-frame
  loop is serial and calls no BLAS, so a busy core does not stall it (the numpy form's
  per-slab matmul went to multithreaded OpenBLAS and was 27× slower). On a machine loaded by
  other processes the wall ratio also measures that load; the thread CPU ratio does not.
- First-run compile time and cached start-up of the per-frame kernels (weighted blend-exp-apply,
  spline-path table and deform), which the deformers compile or load when bound: binding a
  small harmonic skin and spline path in a child process with an empty numba cache folder,
  then in a second child with the cache filled, less a second bind in the same process (the
  first frame's time beside it).
- Cage harmonic coordinates for a 290-vertex cage at resolution 48: precomputation time and
  peak memory, measured in a child process (tracemalloc peak of numpy and Python buffers;
  the sparse Cholesky factor lives in C memory and is not included).
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import tempfile
import time

import numpy as np

from benchmarks._util import best_interleaved, record
from benchmarks.references import dqs, dual_quaternions, influences, joint_matrices, lbs
from rigkit.shapes import tube


def _tube(n_vertices: int, sections: int = 24):
    rings = max(n_vertices // sections, 8)
    v, f = tube(rings, sections, radius=1.0, height=10.0)
    return v, f, rings


def _busy_ratio(frame, rounds: int) -> tuple[float, float, float, float]:
    """Best frame times with a spinning child on another core, and with it paused.

    Returns (busy wall, idle wall, busy thread CPU, idle thread CPU). The child is pinned to
    the last core this process may use; rounds alternate between it running (SIGCONT) and
    paused (SIGSTOP), so load from elsewhere hits both alike. The thread CPU time of a frame
    does not count time the frame was preempted for (other processes on a shared machine), but
    does count any spinning of worker threads inside the frame, which is how a multithreaded
    BLAS loses when a core is taken.
    """
    cores = sorted(os.sched_getaffinity(0))
    child = subprocess.Popen([sys.executable, "-c", "while True: pass"])
    try:
        if len(cores) > 1:
            os.sched_setaffinity(child.pid, {cores[-1]})
        os.kill(child.pid, signal.SIGSTOP)
        best = [float("inf")] * 4
        for _ in range(rounds):
            for busy in (True, False):
                os.kill(child.pid, signal.SIGCONT if busy else signal.SIGSTOP)
                for _ in range(3):
                    w0, c0 = time.perf_counter(), time.thread_time()
                    frame()
                    w, c = time.perf_counter() - w0, time.thread_time() - c0
                    i = 0 if busy else 1
                    best[i], best[i + 2] = min(best[i], w), min(best[i + 2], c)
        return best[0], best[1], best[2], best[3]
    finally:
        child.kill()
        child.wait()


_STARTUP = """
import json, time
import numpy as np
from rigkit.algebra.motor import Motor
from rigkit.shapes import tube
from skins import HarmonicSkin
from skins.spline_path import SplinePathDeformer
v, f = tube(12, 8, radius=1.0, height=4.0)
rest = Motor.from_translation([[0, 0, 0], [0, 0, 4.0]])
posed = Motor.from_rotvec([[0, 0, 0], [0.3, 0, 0]]) * rest
def bind_and_frame():
    # the deformers compile or load their kernels when bound (not in the first frame)
    t = time.perf_counter()
    skin = HarmonicSkin(v, f, [np.arange(8), np.arange(88, 96)])
    sp = SplinePathDeformer(v, v[:, 2] / 4.0, rest, rest_normals=np.tile([1.0, 0, 0], (len(v), 1)), mode="path")
    t_bind = time.perf_counter() - t
    skin.pose(posed)
    sp.pose_and_normals(posed)
    sp.pose(posed, exact=True)
    return t_bind, time.perf_counter() - t - t_bind
first = bind_and_frame()
again = bind_and_frame()
print(json.dumps(dict(bind=first[0], frame=first[1], bind_again=again[0], frame_again=again[1])))
"""


def _startup() -> tuple[dict, dict]:
    """(first run, cached run) of the start-up child, in a fresh numba cache folder."""
    with tempfile.TemporaryDirectory() as cache:
        env = dict(os.environ, NUMBA_CACHE_DIR=cache)
        runs = []
        for _ in range(2):
            res = subprocess.run([sys.executable, "-c", _STARTUP], capture_output=True, text=True, check=True, env=env)
            runs.append(json.loads(res.stdout.strip().splitlines()[-1]))
    return runs[0], runs[1]


def _cage_child(resolution: int) -> dict:
    code = f"""
import json, time
import numpy as np, trimesh
from skins.cage import cage_harmonic_coordinates
cage = trimesh.creation.uv_sphere(radius=1.0, count=[9, 18])
cage.merge_vertices()
v, f = np.asarray(cage.vertices) * [1.0, 0.6, 1.6], np.asarray(cage.faces)
rng = np.random.default_rng(0)
p = rng.uniform(-1, 1, size=(20000, 3))
p = p[np.linalg.norm(p, axis=1) < 0.85] * [1.0, 0.6, 1.6]
cage_harmonic_coordinates(v, f, p[:10], 6)  # warm imports
import tracemalloc
tracemalloc.start()
t = time.perf_counter()
lam, grid = cage_harmonic_coordinates(v, f, p, {resolution}, return_grid=True)
dt = time.perf_counter() - t
numpy_peak = tracemalloc.get_traced_memory()[1]
tracemalloc.stop()
print(json.dumps(dict(seconds=dt, traced_mb=numpy_peak / 2**20,
      cage_vertices=len(v),
      points=len(p), shape=grid.shape, interior=grid.n_interior, boundary=grid.n_boundary,
      stages=grid.seconds)))
"""
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    return json.loads(res.stdout.strip().splitlines()[-1])


def run(quick: bool) -> list[dict]:
    from rigkit import Motor
    from skins import HarmonicSkin

    n = 5_000 if quick else 100_000
    rounds = 5 if quick else 15
    v, f, rings = _tube(n)
    V = len(v)
    K = 8
    ring_ids = np.linspace(0, rings - 1, K).round().astype(int)
    handles = [np.arange(r * 24, (r + 1) * 24) for r in ring_ids]
    rng = np.random.default_rng(0)
    z = v[ring_ids * 24, 2]
    rest = Motor.from_translation(np.c_[np.zeros((K, 2)), z])  # handle frames on the axis
    posed = Motor.from_rotvec(rng.normal(scale=0.4, size=(K, 3)), rng.normal(scale=0.3, size=(K, 3))) * rest
    rel = posed * rest.inv()
    out = []
    skin = HarmonicSkin(v, f, handles, rest)
    W = np.asarray(skin.full_weights)
    rows = []
    for name, dt in (("float64", np.float64), ("float32", np.float32)):
        s = skin if dt == np.float64 else HarmonicSkin(v, f, handles, rest, dtype=dt)
        joints, w8 = influences(W, K, dt)
        p, mats, o = v.astype(dt), joint_matrices(rel, dt), np.empty((V, 3), dt)
        on = np.concatenate(handles)  # one-hot rows: there both are the handle's rigid motion
        assert np.allclose(lbs(p, joints, w8, mats, o)[on], s.pose(posed)[on], atol=1e-4), "LBS reference is off"
        t, t_ref = best_interleaved(lambda s=s: s.pose(posed), lambda: lbs(p, joints, w8, mats, o), rounds)
        rows.append(
            record(
                f"skins.harmonic_skin frame {V} verts 8 handles ({name}) vs compiled LBS8",
                t,
                "s",
                reference=f"compiled {name} LBS, 8 influences (benchmarks.references.lbs)",
                reference_value=t_ref,
                goal=1.0 if dt == np.float64 else None,
            )
        )
        if dt == np.float64:
            dq = dual_quaternions(rel)
            t, t_ref = best_interleaved(lambda: skin.pose(posed), lambda: dqs(p, joints, w8, dq, o), rounds)
            context = record(
                f"skins.harmonic_skin frame {V} verts 8 handles (float64) vs compiled DQS8",
                t,
                "s",
                reference="compiled float64 dual-quaternion skinning, 8 influences",
                reference_value=t_ref,
            )
    out.extend(rows)
    skin4 = HarmonicSkin(v, f, handles, rest, k=4)
    idx, val = skin4.influences
    j4, w4 = np.ascontiguousarray(idx, dtype=np.int32), np.ascontiguousarray(val)
    mats, o = joint_matrices(rel), np.empty((V, 3))
    t, t_ref = best_interleaved(lambda: skin4.pose(posed), lambda: lbs(v, j4, w4, mats, o), rounds)
    out.append(
        record(
            f"skins.harmonic_skin frame {V} verts k=4 (float64) vs compiled LBS4",
            t,
            "s",
            reference="compiled float64 LBS, the same 4 influences",
            reference_value=t_ref,
            truncation_error=skin4.truncation_error(posed).max,
        )
    )
    out.append(context)
    t_busy, t_idle, cpu_busy, cpu_idle = _busy_ratio(lambda: skin.pose(posed), rounds)
    out.append(
        record(
            f"skins.harmonic_skin frame {V} verts 8 handles, other core busy vs idle",
            t_busy,
            "s",
            reference="the same frame with the spinning child paused",
            reference_value=t_idle,
            goal=1.2,
            thread_cpu_busy_s=cpu_busy,
            thread_cpu_idle_s=cpu_idle,
            thread_cpu_ratio=cpu_busy / cpu_idle,
        )
    )
    first, cached = _startup()
    # a small mesh: binding's time beyond a second bind in the same process is the kernels'
    # compile (or cache load); the first frame after it shows no compile left
    out.append(
        record(
            "per-frame kernels: compile at first bind, empty numba cache",
            first["bind"] - first["bind_again"],
            "s",
            first_frame_s=first["frame"],
        )
    )
    out.append(
        record(
            "per-frame kernels: load at first bind, cache filled",
            cached["bind"] - cached["bind_again"],
            "s",
            first_frame_s=cached["frame"],
            next_frame_s=cached["frame_again"],
        )
    )
    cage = _cage_child(12 if quick else 48)
    out.append(
        record(
            f"skins.cage precompute {cage['cage_vertices']}-vertex cage, grid {'x'.join(map(str, cage['shape']))}",
            cage["seconds"],
            "s",
            points=cage["points"],
            interior=cage["interior"],
            boundary=cage["boundary"],
            stages=cage["stages"],
        )
    )
    out.append(record("skins.cage precompute peak memory (traced numpy buffers)", cage["traced_mb"], "MB"))
    return out
