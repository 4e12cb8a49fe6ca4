"""``rigkit bake``: rig a glTF character from a rig file, bake its target track, export glTF."""

from __future__ import annotations

import argparse
import math
import os
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

from rigkit.atomic import signals_clean_up
from rigkit.errors import InputError
from rigkit.gltf.container import check_output_path, unrelated_sidecar
from rigkit.gltf.validator import find_validator
from rigkit.gltf.validator import validate as run_validator
from rigkit.rig import Rig
from rigkit.rig.bake import bake_to_files


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``bake`` subcommand to ``sub`` (the ``rigkit`` subparsers)."""
    p = sub.add_parser(
        "bake",
        help="bake a rig's target track on a character and export an animated glTF",
        description="Rig FILE as the rig file RIG describes (its chains, their limits, deformers and "
        "tracks), pose every frame (FABRIK → key-motor fit → deformer, on the character's "
        "own skeleton) and write the "
        "animation as glTF. The outputs are written to temporaries and committed together "
        "once all are complete: a failed or interrupted run leaves existing files untouched.",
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
        choices=("auto", "morph", "pca", "skin", "skin+morph"),
        default=None,
        help="animation encoding: skin (the file's own skeleton animated; the deformer's shape "
        "approximated, error reported), skin+morph (that plus exact morph correctives), morph "
        "(exact, one target per frame), pca (compact morph targets within --max-error); auto: "
        "skin for a skinned character from a file, else morph. The file's own animations, meshes, "
        "textures and extensions are kept, the take added as a new animation. Default: the rig "
        "file's, else auto",
    )
    p.add_argument(
        "--compress",
        action="store_true",
        help="skin+morph: compress the correctives like pca (within --max-error)",
    )
    p.add_argument(
        "--max-error",
        type=float,
        default=1e-4,
        metavar="E",
        help="pca and --compress: allowed max vertex error, relative to the bounding-box diagonal "
        "(default 1e-4); the export fails, naming the targets needed, when --max-targets cannot meet it",
    )
    p.add_argument(
        "--max-targets",
        type=int,
        default=8,
        metavar="K",
        help="pca and --compress: most morph targets (default 8, what every viewer morphs at once)",
    )
    p.add_argument(
        "--quantize",
        action="store_true",
        help="store morph position deltas as int16, each target scaled to its largest delta "
        "(KHR_mesh_quantization; the reported error includes the rounding)",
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


def same_file(a: str | os.PathLike, b: str | os.PathLike) -> bool:
    """Whether ``a`` and ``b`` name one file, hard links and symlinks included.

    ``os.path.samefile`` when both exist, else their resolved paths (``os.path.realpath``)
    are compared, which sees through symlinks to a file not made yet.

    Parameters
    ----------
    a, b : str or os.PathLike
        The two paths.

    Returns
    -------
    bool
        True when writing one would change the other.

    Examples
    --------
    >>> import os, tempfile
    >>> folder = tempfile.mkdtemp()
    >>> a, b = os.path.join(folder, "a"), os.path.join(folder, "b")
    >>> open(a, "w").close()
    >>> os.link(a, b)
    >>> same_file(a, b), same_file(a, os.path.join(folder, "c")), same_file(a, os.path.join(folder, ".", "a"))
    (True, False, True)
    """
    if os.path.exists(a) and os.path.exists(b):
        return os.path.samefile(a, b)
    return os.path.realpath(a) == os.path.realpath(b)


def check_outputs(args: argparse.Namespace, inputs: list[str | os.PathLike]) -> None:
    """Refuse, before any work, outputs that equal each other or an input, or an unrelated ``.bin``.

    Files are compared by :func:`same_file`, so a hard link or a symlink to an input is the
    input. For a ``.gltf`` ``--out`` its ``<stem>.bin`` is an output too, and an existing one
    that is not the buffer of an earlier export of that ``.gltf`` is refused
    (:func:`rigkit.gltf.container.unrelated_sidecar`): a run must never overwrite what it reads
    or a file it did not make.
    """
    outs: list[tuple[str, str]] = [("--out", os.fspath(args.out))]
    if Path(args.out).suffix.lower() == ".gltf":
        outs.append((f"--out {args.out} (its .bin)", os.fspath(Path(args.out).with_suffix(".bin"))))
    if args.save_frames:
        outs.append(("--save-frames", os.fspath(args.save_frames)))
    for k, (flag, path) in enumerate(outs):
        for other_flag, other in outs[:k]:
            if same_file(path, other):
                raise InputError(f"{flag} {path} is the same file as {other_flag}; give each output its own path")
        for src in inputs:
            if same_file(src, path):
                raise InputError(f"{flag} {path} would overwrite the input {src}; choose another output path")
    other_bin = unrelated_sidecar(args.out)
    if other_bin is not None:
        raise InputError(
            f"--out {args.out} would overwrite {other_bin}, which is not the buffer of an earlier export of "
            "that file; move it or choose another name"
        )


def check_options(args: argparse.Namespace) -> None:
    """The cheap checks of the shared output options, before any work."""
    if args.fps is not None and not (np.isfinite(args.fps) and args.fps > 0):
        raise InputError(f"--fps must be a positive number, got {args.fps}")
    if args.duration is not None and not (np.isfinite(args.duration) and args.duration >= 0):
        raise InputError(f"--duration must be a non-negative number, got {args.duration}")
    max_error, max_targets = getattr(args, "max_error", 1e-4), getattr(args, "max_targets", 1)
    if not (math.isfinite(max_error) and max_error > 0):
        raise InputError(f"--max-error must be a positive number, got {max_error}")
    if max_targets < 1:
        raise InputError(f"--max-targets must be at least 1, got {max_targets}")
    check_output_path(args.out)


def bake_and_export(rig: Rig, args: argparse.Namespace) -> dict[str, Any]:
    """Bake ``rig`` with the command's options, write the outputs, return a summary."""
    if args.deformer:
        rig.set_deformer(args.deformer)
    check_options(args)
    check_outputs(args, [])  # again, for `rigkit demo` and for files made since
    encoding = args.encoding or rig.spec.encoding
    # One transaction: the glTF file(s) and the frames are committed together, after all are
    # complete; SIGTERM and SIGHUP unwind like Ctrl-C, so no temporary stays behind.
    with signals_clean_up():
        take = bake_to_files(
            rig,
            args.out,
            fps=args.fps,
            duration=args.duration,
            encoding=encoding,
            save_frames=args.save_frames,
            tolerance=args.max_error,
            max_targets=args.max_targets,
            compress=args.compress,
            quantize=args.quantize,
            progress=Progress("baking", not args.quiet),
        )
    return {"frames": take.frames, "report": take.report, "export_s": take.export_seconds, "encoding": encoding}


def missed_frames(rig: Rig, frames: Any) -> list[str]:
    """One note per chain whose IK error exceeded its tolerance in some frames of a bake."""
    notes = []
    for i, b in enumerate(rig.bindings):
        errors = frames.errors[:, i]
        missed = np.flatnonzero(errors > b.tolerance)
        if missed.size:
            worst = int(missed[np.argmax(errors[missed])])
            notes.append(
                f"chain {b.spec.name!r} missed its target (IK error over the tolerance {b.tolerance:.3g}) in "
                f"{missed.size} of {len(errors)} frames, worst {errors[worst]:.3g} at {frames.times[worst]:.3g} s"
            )
    return notes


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
    if len(frames.times) > 1 and frames.times[-1] > 0:
        fps = (len(frames.times) - 1) / frames.times[-1]
        span = f"{len(frames.times)} at {fps:.4g} fps over {frames.times[-1]:.3g} s"
    else:  # --duration 0: one still pose, which has no frame rate
        span = f"1 (a still pose at {frames.times[0]:.3g} s)"
    print(f"frames      {span}; {frames.seconds_per_frame * 1e3:.2f} ms per frame (solve + fit + deform)")
    print(
        f"encoding    {report.encoding}: max vertex error {report.max_error:.3g} "
        f"({report.relative_error:.2g} of the bbox diagonal)"
        + (f", {report.targets} morph targets" if report.targets else "")
        + (f", {report.joints} joints" if report.joints else "")
    )
    for note in report.notes:
        print(f"note        {note}")
    print(f"output      {report.path} ({report.bytes / 1e6:.2f} MB, written in {result['export_s']:.2f} s)")
    for note in missed_frames(rig, frames):
        print(f"note        {note}")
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
    check_options(args)
    check_outputs(args, [args.file, args.rig])
    rig = Rig.from_file(args.file, args.rig)
    result = bake_and_export(rig, args)
    return print_summary(rig, result)
