"""``rigkit render [FILE] --out shot.png``: an offscreen picture (no window, no display needed)."""

from __future__ import annotations

import argparse

from rigkit.cli.preview import check_input, load_rig


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``render`` subcommand to ``sub`` (the ``rigkit`` subparsers)."""
    p = sub.add_parser(
        "render",
        help="render a character or a baked file to PNG, offscreen",
        description="Draw a character (with its rig overlay when a rig is given) or a baked animation "
        "file at a time into a PNG, without a window: headless EGL, or the X display in "
        "DISPLAY (RIGKIT_GL=egl|x11 chooses).",
    )
    p.add_argument("file", nargs="?", help="character or baked .glb/.gltf (default: the built-in character)")
    p.add_argument("--out", required=True, metavar="PNG", help="picture to write")
    p.add_argument("--rig", metavar="RIG", help="rig file (TOML) for FILE: draws the chain and its target")
    p.add_argument(
        "--time",
        type=float,
        default=0.0,
        metavar="T",
        help="seconds into the file's animation (baked files; default 0)",
    )
    p.add_argument("--size", default="1280x720", metavar="WxH", help="picture size (default 1280x720)")
    p.add_argument("--no-skeleton", action="store_true", help="leave out the rig overlay")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Render ``args.file`` (or the default character) offscreen to the PNG ``args.out``; the exit code."""
    from rigkit.viewer.offscreen import Snapshot, parse_size, render_png

    size = parse_size(args.size)
    for path, what in ((args.file, "FILE"), (args.rig, "--rig")):
        if path is not None:
            check_input(path, what)
    snapshot = None
    if args.file is not None and args.rig is None:
        from rigkit.viewer.baked import snapshot_of_file

        snapshot = snapshot_of_file(args.file, args.time)
    if snapshot is None:
        snapshot = Snapshot.of_rig(load_rig(args.file, args.rig))
    render_png(snapshot, args.out, size, skeleton=not args.no_skeleton)
    print(f"wrote {args.out} ({size[0]}x{size[1]})")
    return 0
