"""``rigkit compile``: build the ahead-of-time kernels, so later starts import no numba.

The workload is what ``rigkit demo`` and ``rigkit preview`` reach: the default rig, its
frames, a bake and a glTF export. ``rigkit demo`` and ``rigkit preview`` start this command
in the background at the end of a run when this install has no module yet (see
:func:`build_in_background`), so the second start after ``pip install`` is the fast one.
"""

from __future__ import annotations

import argparse
import contextlib
import os
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

from rigkit import jit
from rigkit.errors import RigkitError


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``compile`` subcommand to ``sub`` (the ``rigkit`` subparsers)."""
    p = sub.add_parser(
        "compile",
        help="compile the kernels ahead of time for a fast start (rigkit demo does it once by itself)",
        description="Run the default rig's frames, bake and export under numba's JIT, then compile "
        "every kernel signature they used into one extension module (numba.pycc, needs a C "
        "compiler) in rigkit's cache folder. Later starts load it without importing numba; "
        "a changed source, numba, numpy, Python or CPU makes kernels use the JIT again until "
        "the next compile. RIGKIT_AOT=0 turns the module off.",
    )
    p.add_argument("--detail", type=float, default=0.5, metavar="D", help="the workload's mesh detail (default 0.5)")
    p.add_argument("--quiet", action="store_true", help="print nothing on success")
    p.add_argument("--verbose", action="store_true", help="show numba's and the C compiler's progress")
    p.set_defaults(func=run)


def workload(detail: float) -> None:
    """What ``rigkit demo`` and the first preview frames do, with the default rig at ``detail``."""
    from rigkit.rig import default_rig

    rig = default_rig(detail)
    tracks = rig.tracks()
    pose = None
    out = (rig.rest_positions.copy(), np.asarray(rig.character.normals).copy())
    for t in (0.0, 0.5, 1.0):  # the preview's path: warm-started frames into its buffers
        pose = rig.pose_frame([tracks[name].at(t) for name in rig.chain_names], warm=pose, out=out)
    rig.pose_frame([tracks[name].at(0.25) for name in rig.chain_names])
    frames = rig.bake(fps=8.0)
    with tempfile.TemporaryDirectory() as tmp:
        rig.export(Path(tmp) / "workload.glb", frames)


def run(args: argparse.Namespace) -> int:
    """Build the module; the exit code (2: it could not be built, the JIT stays in use)."""
    from rigkit.aot import build
    from rigkit.creature import check_detail

    check_detail(args.detail)
    if not jit.aot_enabled():
        raise RigkitError("rigkit compile: RIGKIT_AOT=0 or RIGKIT_CACHE=0 is set, so the module would never be used")
    with _build_lock() as mine:
        if not mine:
            if not args.quiet:
                print("rigkit compile: another compile of this install is running")
            return 0
        failed = _failure_marker()
        try:
            report = build(lambda: workload(args.detail), verbose=args.verbose)
        except RigkitError as exc:
            # remembered, so that a demo does not start a compile that fails again after every
            # run; an explicit `rigkit compile` still tries (and the next source edit forgets it)
            with contextlib.suppress(OSError):
                failed.write_text(str(exc) + "\n")
            raise
        with contextlib.suppress(OSError):
            failed.unlink(missing_ok=True)
    if not args.quiet:
        print(
            f"compiled {report.functions} functions of {report.kernels} kernels into {report.module} "
            f"(workload {report.workload_s:.1f} s, compile {report.compile_s:.1f} s)"
        )
        if report.skipped:
            print(f"left to the JIT: {len(report.skipped)} signatures (types the module cannot check)")
    return 0


@contextlib.contextmanager
def _build_lock():  # type: ignore[no-untyped-def]
    """One compile per install at a time: a lock file holding the pid (True when this process holds it)."""
    _, ext, _ = jit.aot_paths()
    lock = ext.with_suffix(".lock")
    lock.parent.mkdir(parents=True, exist_ok=True)
    try:
        fd = os.open(lock, os.O_CREAT | os.O_EXCL | os.O_WRONLY)
    except FileExistsError:
        if _lock_alive(lock):
            yield False
            return
        with contextlib.suppress(OSError):
            os.unlink(lock)  # its process died: take it over
        fd = os.open(lock, os.O_CREAT | os.O_EXCL | os.O_WRONLY)
    try:
        os.write(fd, str(os.getpid()).encode())
        os.close(fd)
        yield True
    finally:
        with contextlib.suppress(OSError):
            os.unlink(lock)


def _failure_marker() -> Path:
    """The file that says a compile of this install's digest failed (the error, one line)."""
    _, ext, _ = jit.aot_paths()
    return ext.with_suffix(".failed")


def _lock_alive(lock: Path) -> bool:
    try:
        pid = int(lock.read_text().strip() or 0)
        os.kill(pid, 0)
    except (OSError, ValueError):
        return False
    return pid > 0


def build_in_background() -> bool:
    """Start ``rigkit compile`` detached when this install has no current module; whether it started.

    Nothing starts when the module exists, a compile for this install failed, the cache or
    the module is turned off
    (``RIGKIT_AOT=0``, ``RIGKIT_CACHE=0``) or ``RIGKIT_AOT_BUILD=0`` says not to (the test
    suite sets it). The child's output goes to a log beside the module.
    """
    if not jit.aot_enabled() or os.environ.get("RIGKIT_AOT_BUILD", "").strip().lower() in {"0", "off", "no", "false"}:
        return False
    _, ext, manifest = jit.aot_paths()
    if (manifest.is_file() and ext.is_file()) or _failure_marker().exists():
        return False  # built, or it failed for this install already (no C compiler, no pycc)
    lock = ext.with_suffix(".lock")
    if lock.exists() and _lock_alive(lock):
        return False
    with contextlib.suppress(OSError):
        ext.parent.mkdir(parents=True, exist_ok=True)
        with open(ext.parent / "compile.log", "ab") as log:
            subprocess.Popen(
                [sys.executable, "-m", "rigkit", "compile", "--quiet"],
                stdin=subprocess.DEVNULL,
                stdout=log,
                stderr=log,
                start_new_session=True,  # it outlives this command and its Ctrl-C
            )
        print(
            "rigkit: compiling the kernels ahead of time in the background, for a faster start next time",
            file=sys.stderr,
        )
        return True
    return False
