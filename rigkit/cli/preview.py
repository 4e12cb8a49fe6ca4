"""``rigkit preview [FILE] [--rig RIG]``: the interactive window with a draggable IK target."""

from __future__ import annotations

import argparse
import os

from rigkit.cli.compile import build_in_background
from rigkit.errors import InputError, RigError, ViewerError
from rigkit.rig import Rig, default_rig
from rigkit.rig.spec import ENCODINGS


def load_rig(file: str | None, rig: str | None) -> Rig:
    """The rig on ``file`` with rig file ``rig``, or the default character's rig."""
    if file is None:
        if rig is not None:
            return Rig.from_file(None, rig)

        return default_rig()

    check_input(file, "FILE")
    need_rig(file, rig)
    assert rig is not None  # need_rig refused the file without one
    return Rig.from_file(file, rig)


def need_rig(file: str | None, rig: str | None) -> None:
    """A one-line error when a character file is given without a rig file."""
    if file is not None and rig is None:
        raise RigError(
            f"{file}: a character needs a rig file to pose it: pass --rig RIG "
            "(a baked file with an animation plays without one; rigkit render FILE draws a character)"
        )


def check_input(path: str, what: str) -> None:
    """A one-line error unless ``path`` is an existing file (before any slow work)."""
    if not os.path.exists(path):
        raise InputError(f"{what} {path}: no such file")
    if os.path.isdir(path):
        raise InputError(f"{what} {path}: is a folder, not a file")


def _is_animated(file: str) -> bool:
    """Whether ``file`` is a glTF file with an animation (a baked take the preview can play)."""
    from rigkit.gltf.container import read_document

    return bool(read_document(file).items("animations"))


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``preview`` subcommand to ``sub`` (the ``rigkit`` subparsers)."""
    p = sub.add_parser(
        "preview",
        help="open the interactive preview (drag the IK target)",
        description="Open a character in a window: drag the orange IK target handle and the chain "
        "solves and the mesh deforms live. Press H in the window for the keys.",
    )
    p.add_argument("file", nargs="?", help="character .glb/.gltf (default: the built-in character)")
    p.add_argument("--rig", metavar="RIG", help="rig file (TOML) for FILE")
    p.add_argument("--size", default="1280x720", metavar="WxH", help="window size (default 1280x720)")
    p.add_argument(
        "--out-dir",
        default=".",
        metavar="DIR",
        help="folder for screenshots (P) and exported takes (E); default: current folder",
    )
    p.add_argument("--state", metavar="JSON", help="write the final view state here when the window closes")
    p.add_argument(
        "--encoding",
        choices=ENCODINGS,
        default=None,
        help="glTF encoding of exported takes (default: the rig file's; N in the window switches)",
    )
    p.add_argument("--fps", type=float, default=30.0, help="frame rate of exported takes (default 30; B switches)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Open the interactive preview window and print the final target when it closes; the exit code."""
    from rigkit.viewer.display import check_display, init_gl
    from rigkit.viewer.offscreen import parse_size

    width, height = parse_size(args.size)
    # cheap checks first: the files and the folder, then the display, then the slow rig
    for path, what in ((args.file, "FILE"), (args.rig, "--rig")):
        if path is not None:
            check_input(path, what)
    baked = args.file is not None and args.rig is None and _is_animated(args.file)
    if not baked:  # a baked take plays without a rig; a character needs one
        need_rig(args.file, args.rig)
    if not os.path.exists(args.out_dir):
        raise ViewerError(f"--out-dir {args.out_dir}: no such folder (create it first)")
    if not os.path.isdir(args.out_dir):
        raise ViewerError(f"--out-dir {args.out_dir}: is a file, not a folder")
    if init_gl():
        raise ViewerError(
            "the preview needs a display: set DISPLAY (or run it under xvfb-run); "
            "for pictures without one use `rigkit render`"
        )
    check_display()
    if not (0 < args.fps <= 1000):
        raise ViewerError(f"--fps must be a frame rate in (0, 1000], got {args.fps}")
    rig, take = None, None
    if baked:
        from rigkit.viewer.baked import BakedTake

        take = BakedTake(args.file)  # a baked take: play and scrub it
    else:
        rig = load_rig(args.file, args.rig)
    try:
        from rigkit.viewer import app
    except Exception as exc:  # pyglet raises platform-specific types when the display is unusable
        raise ViewerError(f"cannot open the display {os.environ.get('DISPLAY')!r}: {exc}") from exc
    state = app.run(
        rig,
        take=take,
        width=width,
        height=height,
        out_dir=args.out_dir,
        state_path=args.state,
        title=os.path.basename(args.file) if args.file else "built-in character",
        encoding=args.encoding,
        fps=args.fps,
    )
    if state.get("target") is not None:
        print(f"final target: {state.get('target')}")
    build_in_background()  # the first run after an install: the next one starts without numba
    return 0
