"""The interactive rig frame — FABRIK solve + key-motor fit + deform — on the default character.

Per frame the IK target moves along the default scripted track (warm-started solves, as
when dragging). Sizes: the embedded character (~33k vertices), 50k and 100k versions.
The goal is an 8 ms frame at 50,000 vertices (the rest of a 60 fps frame is for drawing):
``ratio`` is our time over that 8 ms budget. For scale, a float32 4-influence numpy LBS
pass over the same whole mesh is timed in the same run and reported beside it.
"""

from __future__ import annotations

import time

import numpy as np

from rigkit.creature import detail_for_vertices
from rigkit.rig import default_rig

from ._util import record

BUDGET_S = 0.008


def _lbs_time(rig, repeat: int = 5) -> float:
    c = rig.character
    idx = np.asarray(c.joints)[:, :4]
    w = np.asarray(c.weights, dtype=np.float32)[:, :4]
    J = len(c.skeleton)
    mats = np.tile(np.eye(4, dtype=np.float32)[:3].reshape(1, 12), (J, 1))
    pts = np.asarray(c.vertices, dtype=np.float32)
    best = np.inf
    for _ in range(repeat):
        t0 = time.perf_counter()
        a = w[:, 0, None] * mats[idx[:, 0]]
        for k in range(1, idx.shape[1]):
            a += w[:, k, None] * mats[idx[:, k]]
        a = a.reshape(-1, 3, 4)
        np.einsum("vij,vj->vi", a[:, :, :3], pts) + a[:, :, 3]
        best = min(best, time.perf_counter() - t0)
    return best


def _frame_time(rig, n_frames: int, repeat: int) -> tuple[float, dict]:
    track = rig.default_track()
    targets = track.at(np.linspace(0.0, track.duration, n_frames))
    rig.reset()
    rig.pose(targets[0])
    best, parts = np.inf, {}
    for _ in range(repeat):
        rig.reset()
        t0 = time.perf_counter()
        for tgt in targets:
            rig.pose(tgt)
        best = min(best, (time.perf_counter() - t0) / n_frames)
    # where the time goes (one more pass, stage by stage)
    t0 = time.perf_counter()
    results = [rig.solve(t) for t in targets]
    t1 = time.perf_counter()
    fits = [rig.fit(r) for r in results]
    t2 = time.perf_counter()
    d = rig._deformer_for(rig.deformer)
    for f in fits:
        if rig.deformer == "spline":
            d.pose_and_normals(logs=f.key_logs)
        else:
            logs = rig.handle_logs(f.key_logs)
            d.pose(logs=logs)
            d.pose_normals(logs=logs)
    t3 = time.perf_counter()
    parts = {"solve_ms": (t1 - t0) / n_frames * 1e3, "fit_ms": (t2 - t1) / n_frames * 1e3,
             "deform_ms": (t3 - t2) / n_frames * 1e3}
    return best, parts


def run(quick: bool) -> list[dict]:
    sizes = [None] if quick else [None, 50_000, 100_000]
    n_frames, repeat = (20, 1) if quick else (120, 3)
    rows = []
    for n in sizes:
        rig = default_rig(0.4 if quick else (1.0 if n is None else detail_for_vertices(n)))
        label = f"{rig.character.n_vertices:,} v, {len(rig.region):,} deformed"
        lbs = _lbs_time(rig)
        for deformer in ("spline", "harmonic"):
            rig.set_deformer(deformer)
            t, parts = _frame_time(rig, n_frames, repeat)
            rows.append(record(f"rig frame {deformer} ({label})", t * 1e3, "ms",
                               reference="8 ms frame budget", reference_value=BUDGET_S * 1e3,
                               goal=1.0 if n == 50_000 else None, lbs4_whole_mesh_ms=lbs * 1e3, **parts))
    return rows
