"""Bake + export 120 frames of a 50,000-vertex character in each glTF encoding.

Bake: the real pipeline — the default rig (FABRIK → key-motor fit → spline-path deformer)
posing the tail along its scripted track, positions and normals per frame. Export: the
``morph``, ``pca`` and ``skin`` encodings to ``.glb``. The reference measured in the same
run is the I/O floor: writing the raw float32 frames (positions + normals) to a file and
syncing it. The issue's goal is ≤ 3 s of bake + export for morph and pca.

On the file: the same character saved as ``.glb`` and loaded back (so it knows its source
document), baked again, and exported onto that file in every encoding. The goal of issue #14:
``skin+morph`` with compressed correctives (``compress=True``) ≤ 1.5× the ``morph`` export
of the same frames, timed interleaved in one process; the rows also give each encoding's
seconds, file size and error beside ``morph``.
"""

from __future__ import annotations

import os
import tempfile
import time
from pathlib import Path

import numpy as np

from rigkit.creature import detail_for_vertices
from rigkit.gltf import load_character, save_character
from rigkit.rig import Rig, default_rig

from ._util import best_interleaved, record

GOAL_SECONDS = 3.0
#: skin+morph (compressed correctives) export time over the morph export's, issue #14
GOAL_SKIN_MORPH_RATIO = 1.5


def run(quick: bool) -> list[dict]:
    n_vertices, n_frames = (3_000, 10) if quick else (50_000, 120)
    rig = default_rig(detail_for_vertices(n_vertices))
    c = rig.character
    track = rig.tracks()["tail"]  # the tail alone: the rig's other chains hold their rest
    rows = []
    t0 = time.perf_counter()
    frames = rig.bake({"tail": track}, fps=(n_frames - 1) / track.duration)
    bake = time.perf_counter() - t0
    t, pos, nrm = frames.times, frames.positions, frames.normals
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
        for enc in ("morph", "pca", "skin"):
            out = Path(d) / f"{enc}.glb"
            t0 = time.perf_counter()
            # pca meets its bound or fails (issue #14): allow up to one target per frame
            rep = rig.export(out, frames, encoding=enc, **({"max_targets": n_frames} if enc == "pca" else {}))
            export = time.perf_counter() - t0
            total = bake + export
            rows.append(
                record(
                    f"gltf export {enc} ({label})",
                    export,
                    "s",
                    reference="raw float32 frames write + fsync (I/O floor)",
                    reference_value=floor,
                    goal_seconds=GOAL_SECONDS if enc != "skin" else None,
                    bake_plus_export=total,
                    export_met_goal=(export <= GOAL_SECONDS) if enc != "skin" else None,
                    targets=rep.targets,
                    joints=rep.joints,
                    relative_error=rep.relative_error,
                )
            )
            rows.append(
                record(
                    f"gltf bake+export {enc} ({label})",
                    total,
                    "s",
                    goal_seconds=GOAL_SECONDS if enc != "skin" else None,
                )
            )
            rows.append(
                record(
                    f"gltf {enc} file size ({label})",
                    rep.bytes / 1e6,
                    "MB",
                    reference="raw float32 frames (pos+normals)",
                    reference_value=2 * pos.size * 4 / 1e6,
                    relative_error=rep.relative_error,
                )
            )
            # what `rigkit render FILE --time T` does before drawing: read, pose, load
            from rigkit.viewer.baked import character_at

            t0 = time.perf_counter()
            character_at(out, float(t[len(t) // 2]))
            rows.append(record(f"gltf pose {enc} file at a time ({label})", time.perf_counter() - t0, "s"))
    return rows + run_on_file(quick)


def run_on_file(quick: bool) -> list[dict]:
    """Exports onto the character's own file: every encoding beside ``morph``."""
    n_vertices, n_frames = (3_000, 10) if quick else (50_000, 120)
    made = default_rig(detail_for_vertices(n_vertices))
    rows = []
    with tempfile.TemporaryDirectory() as d:
        src = Path(d) / "creature.glb"
        save_character(src, made.character)
        rig = Rig(load_character(src), made.spec)
        c = rig.character
        track = rig.tracks()["tail"]
        frames = rig.bake({"tail": track}, fps=(n_frames - 1) / track.duration)
        label = f"{c.n_vertices:,} v × {n_frames} frames, on the file"
        runs = {
            "morph": {"encoding": "morph"},
            "skin": {"encoding": "skin"},
            "skin+morph": {"encoding": "skin+morph"},
            "skin+morph compressed": {"encoding": "skin+morph", "compress": True, "max_targets": n_frames},
            "pca": {"encoding": "pca", "max_targets": n_frames},
            "skin+morph quantized": {"encoding": "skin+morph", "quantize": True},
        }
        reports = {}

        def export(key: str):
            def go():
                reports[key] = rig.export(Path(d) / f"{key.replace(' ', '-')}.glb", frames, **runs[key])

            return go

        t_sm, t_morph = best_interleaved(export("skin+morph compressed"), export("morph"), 2 if quick else 3)
        times = {"skin+morph compressed": t_sm, "morph": t_morph}
        for key in runs:
            if key not in times:
                t0 = time.perf_counter()
                export(key)()
                times[key] = time.perf_counter() - t0
        m = reports["morph"]
        for key in runs:
            rep = reports[key]
            rows.append(
                record(
                    f"gltf export {key} ({label})",
                    times[key],
                    "s",
                    reference="morph export of the same frames (same run, interleaved for skin+morph compressed)",
                    reference_value=times["morph"],
                    goal=GOAL_SKIN_MORPH_RATIO if key == "skin+morph compressed" else None,
                    met_goal=(times[key] <= GOAL_SKIN_MORPH_RATIO * times["morph"])
                    if key == "skin+morph compressed"
                    else None,
                    bytes=rep.bytes,
                    morph_bytes=m.bytes,
                    targets=rep.targets,
                    joints=rep.joints,
                    relative_error=rep.relative_error,
                )
            )
            rows.append(
                record(
                    f"gltf {key} file size ({label})",
                    rep.bytes / 1e6,
                    "MB",
                    reference="morph file size",
                    reference_value=m.bytes / 1e6,
                    relative_error=rep.relative_error,
                    targets=rep.targets,
                )
            )
    return rows
