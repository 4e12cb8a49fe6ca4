"""``rigkit bake``: rig a glTF character from a rig file, bake its target track, export glTF."""

from __future__ import annotations

import argparse
import io
import os
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

from rigkit.atomic import write_bytes_atomic
from rigkit.errors import InputError
from rigkit.gltf.validator import find_validator
from rigkit.gltf.validator import validate as run_validator
from rigkit.rig import Rig


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``bake`` subcommand to ``sub`` (the ``rigkit`` subparsers)."""
    p = sub.add_parser(
        "bake",
        help="bake a rig's target track on a character and export an animated glTF",
        description="Rig FILE as the rig file RIG describes (its chains, their limits, deformers and "
        "tracks), pose every frame (FABRIK → key-motor fit → deformer, on the character's "
        "own skeleton) and write the "
        "animation as glTF. Outputs are written atomically: a failed run leaves existing "
        "files untouched.",
    )
    p.add_argument("file", metavar="FILE", help="character (.glb or .gltf)")
    p.add_argument("--rig", required=True, metavar="RIG", help="rig description file (TOML; see rigkit.rig.spec)")
    add_output_options(p, default_out=None)
    p.set_defaults(func=run)


def add_output_options(p: argparse.ArgumentParser, *, default_out: str | None) -> None:
    """Options shared by ``bake`` and ``demo``."""
    p.add_argument(
        "--out",
        required=default_out is None,
        default=default_out,
        metavar="OUT.glb",
        help="output file (.glb or .gltf + .bin)" + (f"; default {default_out}" if default_out else ""),
    )
    p.add_argument(
        "--encoding",
        choices=("morph", "pca", "skin"),
        default=None,
        help="animation encoding: morph (exact), pca (compact), skin (joints = key motors); "
        "default: the rig file's, else morph",
    )
    p.add_argument("--deformer", choices=("spline", "harmonic"), default=None, help="override the rig's deformer")
    p.add_argument(
        "--fps", type=float, default=None, metavar="N", help="frames per second (default: rig file's, else 30)"
    )
    p.add_argument("--duration", type=float, default=None, metavar="S", help="seconds to bake (default: the track's)")
    p.add_argument(
        "--save-frames",
        default=None,
        metavar="FRAMES.npz",
        help="also save the exact frames: 'times' (F,), 'positions' (F, V, 3) in glTF world space "
        "(vertices in the exported mesh's order), 'chains' (C,) names and 'targets' (F, C, 3) "
        "each chain's IK target",
    )
    p.add_argument("--quiet", action="store_true", help="no progress bar")


class Progress:
    """A one-line progress bar on stderr (only when stderr is a terminal)."""

    def __init__(self, label: str, enabled: bool = True):
        self.label = label
        self.enabled = enabled and sys.stderr.isatty()
        self.t0 = time.perf_counter()

    def __call__(self, done: int, total: int) -> None:
        """Show ``done`` of ``total`` frames (a newline once all are done)."""
        if not self.enabled:
            return
        width = 30
        fill = int(width * done / max(total, 1))
        rate = done / max(time.perf_counter() - self.t0, 1e-9)
        sys.stderr.write(f"\r{self.label} [{'#' * fill}{'.' * (width - fill)}] {done}/{total} frames ({rate:.0f}/s)")
        if done == total:
            sys.stderr.write("\n")
        sys.stderr.flush()


def check_outputs(args: argparse.Namespace, inputs: list[str | os.PathLike]) -> None:
    """Refuse, before any work, outputs that equal each other or an input.

    Paths are compared resolved, links included: a run must never overwrite what it reads.
    """
    outs = [("--out", args.out)] + ([("--save-frames", args.save_frames)] if args.save_frames else [])
    seen: dict[str, str] = {}
    for flag, path in outs:
        real = os.path.realpath(path)
        if real in seen:
            raise InputError(f"{flag} {path} is the same file as {seen[real]}; give each output its own path")
        seen[real] = flag
        for src in inputs:
            if os.path.realpath(src) == real or (
                os.path.exists(path) and os.path.exists(src) and os.path.samefile(src, path)
            ):
                raise InputError(f"{flag} {path} would overwrite the input {src}; choose another output path")
    if Path(args.out).suffix.lower() == ".gltf":
        bin_path = Path(args.out).with_suffix(".bin")
        for src in inputs:
            if os.path.realpath(src) == os.path.realpath(bin_path):
                raise InputError(f"--out {args.out} would overwrite the input {src} (its .bin); choose another name")


def bake_and_export(rig: Rig, args: argparse.Namespace) -> dict[str, Any]:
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
        np.savez(
            buf,
            times=frames.times,
            positions=frames.positions.astype(np.float32),
            chains=np.array(frames.chains),
            targets=frames.targets,
        )
        write_bytes_atomic(args.save_frames, buf.getvalue())
    return {"frames": frames, "report": report, "export_s": export_s, "encoding": encoding}


def print_summary(rig: Rig, result: dict[str, Any], *, validate: bool = True) -> int:
    """Print what was made; run the Khronos validator when it is installed. Returns the exit code."""
    frames, report = result["frames"], result["report"]
    c = rig.character
    print(f"character   {c.name}: {c.n_vertices:,} vertices, {c.n_faces:,} triangles")
    for i, b in enumerate(rig.bindings):
        label = "chains" if i == 0 else ""
        print(
            f"{label:<11} {b.describe()}: {b.chain.n_bones} bones, length {b.chain.length:.4g}, "
            f"{rig.deformer_of(i)} deformer with {b.n_keys} keys (degree {b.basis.degree}), "
            f"{len(b.region):,} vertices; max IK error {frames.errors[:, i].max():.3g}"
        )
    fps = (len(frames.times) - 1) / frames.times[-1] if frames.times[-1] > 0 else 0.0
    print(
        f"frames      {len(frames.times)} at {fps:.4g} fps over "
        f"{frames.times[-1]:.3g} s; {frames.seconds_per_frame * 1e3:.2f} ms per frame "
        f"(solve + fit + deform)"
    )
    print(
        f"encoding    {report.encoding}: max vertex error {report.max_error:.3g} "
        f"({report.relative_error:.2g} of the bbox diagonal)"
        + (f", {report.targets} morph targets" if report.targets else "")
        + (f", {report.joints} joints" if report.joints else "")
    )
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
    """Rig ``args.file`` with the rig file ``args.rig``, bake, export and print a summary; the exit code."""
    check_outputs(args, [args.file, args.rig])
    rig = Rig.from_file(args.file, args.rig)
    result = bake_and_export(rig, args)
    return print_summary(rig, result)
