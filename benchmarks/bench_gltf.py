"""Bake + export 120 frames of a 50,000-vertex character in each glTF encoding.

Bake: the default character posed by log-space blending of its joints' relative motors
(skins.weighted, 4 influences per vertex), positions and normals per frame. Export: the
``morph``, ``pca`` and ``skin`` encodings to ``.glb``. The reference measured in the same
run is the I/O floor: writing the raw float32 frames (positions + normals) to a file and
syncing it. The issue's goal is ≤ 3 s for morph and pca; the bake (the deformer, not
this package) is reported separately because on a shared 2-core machine it alone can
exceed that.
"""

from __future__ import annotations

import os
import tempfile
import time
from pathlib import Path

import numpy as np

from rigkit import Motor
from rigkit.creature import default_character, detail_for_vertices
from rigkit.gltf import export_animation

from ._util import record

GOAL_SECONDS = 3.0


def _frames(c, n_frames):
    from skins.weighted import WeightedDeformer

    sk = c.skeleton
    rest = Motor.from_matrix(sk.rest_world)
    deformer = WeightedDeformer.bind(c.vertices, c.dense_weights(), rest, k=4, faces=c.faces)
    J = len(sk)
    t = np.arange(n_frames) / 30.0
    # A travelling wave of bends along the skeleton, each joint about its own rest axes.
    phase = 2 * np.pi * (t[:, None] - np.arange(J)[None] / J)
    rv = np.zeros((n_frames, J, 3))
    rv[:, :, 1] = 0.25 * np.sin(phase)
    rv[:, :, 2] = 0.10 * np.cos(phase)
    local = Motor.from_rotvec(rv)
    parents = sk.parents
    # posed world motor of joint j: parent's posed motor · (rest_local · bend)
    rest_local = Motor.from_matrix(sk.local_rest())
    posed = [None] * J
    for j in range(J):
        m = rest_local[j] * local[:, j]
        posed[j] = m if parents[j] < 0 else posed[parents[j]] * m
    motors = Motor(np.stack([p.as_array() for p in posed], axis=1))  # (F, J)
    pos = np.empty((n_frames, c.n_vertices, 3))
    nrm = np.empty_like(pos)
    for f in range(n_frames):
        pos[f] = deformer.pose(motors[f])
        nrm[f] = deformer.pose_normals(motors[f], pos[f])
    return t, pos, nrm, motors, rest


def run(quick: bool) -> list[dict]:
    n_vertices, n_frames = (3_000, 10) if quick else (50_000, 120)
    c = default_character(detail_for_vertices(n_vertices))
    rows = []
    t0 = time.perf_counter()
    t, pos, nrm, motors, rest = _frames(c, n_frames)
    bake = time.perf_counter() - t0
    label = f"{c.n_vertices:,} v × {n_frames} frames"
    with tempfile.TemporaryDirectory() as d:
        floor_path = Path(d) / "raw.bin"
        t0 = time.perf_counter()
        with open(floor_path, "wb") as fh:
            pos.astype(np.float32).tofile(fh)
            nrm.astype(np.float32).tofile(fh)
            fh.flush()
            os.fsync(fh.fileno())
        floor = time.perf_counter() - t0
        rows.append(record(f"gltf bake ({label})", bake, "s", reference=None))
        # The skin encoding takes the relative motors D_j = R_j R_j0^-1 and the full weights.
        rel = motors * rest.inv()[None]
        for enc in ("morph", "pca", "skin"):
            out = Path(d) / f"{enc}.glb"
            t0 = time.perf_counter()
            rep = export_animation(out, c, t, pos, nrm, encoding=enc, skin=(rel, c.dense_weights()))
            export = time.perf_counter() - t0
            total = bake + export
            rows.append(record(
                f"gltf export {enc} ({label})", export, "s",
                reference="raw float32 frames write + fsync (I/O floor)", reference_value=floor,
                goal_seconds=GOAL_SECONDS if enc != "skin" else None, bake_plus_export=total,
                export_met_goal=(export <= GOAL_SECONDS) if enc != "skin" else None,
                targets=rep.targets, joints=rep.joints, relative_error=rep.relative_error))
            rows.append(record(f"gltf bake+export {enc} ({label})", total, "s",
                               goal_seconds=GOAL_SECONDS if enc != "skin" else None))
            rows.append(record(f"gltf {enc} file size ({label})", rep.bytes / 1e6, "MB",
                               reference="raw float32 frames (pos+normals)",
                               reference_value=2 * pos.size * 4 / 1e6, relative_error=rep.relative_error))
    return rows
