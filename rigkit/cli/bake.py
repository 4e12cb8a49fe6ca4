"""``rigkit bake``: rig a glTF character from a rig file, bake its target track, export glTF."""

from __future__ import annotations

import argparse
import io
import sys
import time

from rigkit.errors import InputError
import numpy as np
from rigkit.atomic import write_bytes_atomic
from rigkit.gltf.validator import find_validator
from rigkit.gltf.validator import validate as run_validator
from rigkit.rig import Rig


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "bake",
        help="bake a rig's target track on a character and export an animated glTF",
        description="Rig FILE as the rig file RIG describes (chain, region, spline, deformer, track), "
                    "pose every frame of the track (FABRIK → key-motor fit → deformer) and write the "
                    "animation as glTF. Outputs are written atomically: a failed run leaves existing "
                    "files untouched.",
    )
    p.add_argument("file", metavar="FILE", help="character (.glb or .gltf)")
    p.add_argument("--rig", required=True, metavar="RIG", help="rig description file (TOML; see rigkit.rig.spec)")
    add_output_options(p, default_out=None)
    p.set_defaults(func=run)


def add_output_options(p: argparse.ArgumentParser, *, default_out: str | None) -> None:
    """Options shared by ``bake`` and ``demo``."""
    p.add_argument("--out", required=default_out is None, default=default_out, metavar="OUT.glb",
                   help="output file (.glb or .gltf + .bin)" + (f"; default {default_out}" if default_out else ""))
    p.add_argument("--encoding", choices=("morph", "pca", "skin"), default=None,
                   help="animation encoding: morph (exact), pca (compact), skin (joints = key motors); "
                        "default: the rig file's, else morph")
    p.add_argument("--deformer", choices=("spline", "harmonic"), default=None,
                   help="override the rig's deformer")
    p.add_argument("--fps", type=float, default=None, metavar="N", help="frames per second (default: rig file's, else 30)")
    p.add_argument("--duration", type=float, default=None, metavar="S", help="seconds to bake (default: the track's)")
    p.add_argument("--save-frames", default=None, metavar="FRAMES.npz",
                   help="also save the exact frames: 'times' (F,) and 'positions' (F, V, 3) in glTF world space, "
                        "vertices in the exported mesh's order")
    p.add_argument("--quiet", action="store_true", help="no progress bar")


class Progress:
    """A one-line progress bar on stderr (only when stderr is a terminal)."""

    def __init__(self, label: str, enabled: bool = True):
        self.label = label
        self.enabled = enabled and sys.stderr.isatty()
        self.t0 = time.perf_counter()

    def __call__(self, done: int, total: int) -> None:
        if not self.enabled:
            return
        width = 30
        fill = int(width * done / max(total, 1))
        rate = done / max(time.perf_counter() - self.t0, 1e-9)
        sys.stderr.write(f"\r{self.label} [{'#' * fill}{'.' * (width - fill)}] {done}/{total} frames "
                         f"({rate:.0f}/s)")
        if done == total:
            sys.stderr.write("\n")
        sys.stderr.flush()


def bake_and_export(rig, args: argparse.Namespace) -> dict:
    """Bake ``rig`` with the command's options, write the outputs, return a summary."""


    if args.deformer:
        rig.set_deformer(args.deformer)
    if args.fps is not None and not args.fps > 0:
        raise InputError(f"--fps must be positive, got {args.fps}")
    if args.duration is not None and not args.duration >= 0:
        raise InputError(f"--duration must be non-negative, got {args.duration}")
    encoding = args.encoding or rig.spec.encoding
    frames = rig.bake(fps=args.fps, duration=args.duration, progress=Progress("baking", not args.quiet))
    t0 = time.perf_counter()
    report = rig.export(args.out, frames, encoding=encoding)
    export_s = time.perf_counter() - t0
    if args.save_frames:
        buf = io.BytesIO()
        np.savez(buf, times=frames.times, positions=frames.positions.astype(np.float32))
        write_bytes_atomic(args.save_frames, buf.getvalue())
    return {"frames": frames, "report": report, "export_s": export_s, "encoding": encoding}


def print_summary(rig, result: dict, *, validate: bool = True) -> int:
    """Print what was made; run the Khronos validator when it is installed. Returns the exit code."""

    frames, report = result["frames"], result["report"]
    c = rig.character
    print(f"character   {c.name}: {c.n_vertices:,} vertices, {c.n_faces:,} triangles")
    print(f"chain       {rig.describe_chain()} ({len(rig.chain)} joints, length {rig.chain.length:.4g}); "
          f"{len(rig.region):,} vertices deformed")
    print(f"deformer    {rig.deformer}, {len(rig.basis)} key motors (degree {rig.basis.degree} B-spline)")
    fps = (len(frames.times) - 1) / frames.times[-1] if frames.times[-1] > 0 else 0.0
    print(f"frames      {len(frames.times)} at {fps:.4g} fps over "
          f"{frames.times[-1]:.3g} s; {frames.seconds_per_frame * 1e3:.2f} ms per frame "
          f"(solve + fit + deform); max IK error {frames.errors.max():.3g}")
    print(f"encoding    {report.encoding}: max vertex error {report.max_error:.3g} "
          f"({report.relative_error:.2g} of the bbox diagonal)"
          + (f", {report.targets} morph targets" if report.targets else "")
          + (f", {report.joints} joints" if report.joints else ""))
    print(f"output      {report.path} ({report.bytes / 1e6:.2f} MB, written in {result['export_s']:.2f} s)")
    code = 0
    if validate:
        if find_validator() is None:
            print("validator   not installed (Node.js and `npm ci` in the repository's tools/gltf-validator)")
        else:
            v = run_validator(report.path)
            print(f"validator   {v.summary()}")
            code = 0 if v.errors == 0 else 1
    return code


def run(args: argparse.Namespace) -> int:

    rig = Rig.from_file(args.file, args.rig)
    result = bake_and_export(rig, args)
    return print_summary(rig, result)
