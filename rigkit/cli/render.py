"""``rigkit render [FILE] --out shot.png``: offscreen pictures (no window, no display needed)."""

from __future__ import annotations

import argparse
import os

from rigkit.cli.preview import load_rig


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``render`` subcommand to ``sub`` (the ``rigkit`` subparsers)."""
    p = sub.add_parser(
        "render",
        help="render a character or a baked file to PNG or JPEG, offscreen",
        description="Draw a character (with its rig overlay when a rig is given) or a baked animation "
        "file at a time, or a numbered sequence / contact sheet of its frames, without a window: "
        "headless EGL, or the X display in DISPLAY (RIGKIT_GL=egl|x11 chooses). One camera frames "
        "the whole take, so frames of one take line up. The picture type follows --out's suffix "
        "(.png, .jpg, .jpeg).",
    )
    p.add_argument("file", nargs="?", help="character or baked .glb/.gltf (default: the built-in character)")
    p.add_argument("--out", required=True, metavar="PICTURE", help="picture to write (.png, .jpg or .jpeg)")
    p.add_argument("--rig", metavar="RIG", help="rig file (TOML) for FILE: draws the chains and their targets")
    p.add_argument(
        "--time",
        type=float,
        default=None,
        metavar="T",
        help="seconds into the take (a baked file's animation, or the rig's tracks); default: 0, "
        "or the rest pose for a rig",
    )
    p.add_argument(
        "--frames",
        metavar="A:B:STEP",
        help="write frames A..B (every STEP) at --fps as OUT-NNNN.EXT (or one --sheet)",
    )
    p.add_argument("--fps", type=float, default=30.0, help="frame rate that numbers --frames (default 30)")
    p.add_argument("--sheet", action="store_true", help="with --frames: one contact sheet at --out")
    p.add_argument(
        "--camera",
        default=None,
        metavar="VIEW",
        help="front, back, side, left, top, bottom, or AZ,EL degrees (default: broadside to the character)",
    )
    p.add_argument("--size", default="1280x720", metavar="WxH", help="picture size (default 1280x720)")
    p.add_argument("--no-skeleton", action="store_true", help="leave out the rig overlay")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Render ``args.file`` (or the default character) offscreen to ``args.out``; the exit code."""
    from rigkit.atomic import write_bytes_atomic
    from rigkit.errors import InputError
    from rigkit.images import contact_sheet, encode_image, image_format
    from rigkit.viewer.camera import parse_view
    from rigkit.viewer.offscreen import Renderer, RigTake, Take, parse_frames, parse_size, take_camera

    # cheap checks first: nothing is loaded or drawn before the arguments are known good
    image_format(args.out)
    size = parse_size(args.size)
    view = None if args.camera is None else parse_view(args.camera)
    frames = None if args.frames is None else parse_frames(args.frames)
    if args.sheet and frames is None:
        raise InputError("--sheet needs --frames A:B:STEP (the frames to put on the sheet)")
    if frames is not None and args.time is not None:
        raise InputError("--time and --frames exclude each other (one picture, or a sequence)")
    if not (args.fps > 0 and args.fps < 1e4):
        raise InputError(f"--fps must be a positive frame rate, got {args.fps}")
    if args.time is not None and args.time < 0:
        raise InputError(f"--time {args.time:g}: a time in the take must not be negative")

    take: Take
    if args.file is not None and args.rig is None:
        from rigkit.viewer.baked import BakedTake

        take = BakedTake(args.file)
    else:
        take = RigTake(load_rig(args.file, args.rig))

    if frames is None:
        times: list[float | None] = [
            None if args.time is None and isinstance(take, RigTake) else take.check_time(args.time or 0.0)
        ]
    else:
        a, b, step = frames
        times = [
            take.check_time(n / args.fps, f"--frames frame {n} ({n / args.fps:g} s at {args.fps:g} fps)")
            for n in range(a, b + 1, step)
        ]
    camera = take_camera(take, size, view)
    first = take.snapshot(times[0])
    pictures = []
    with Renderer(first, size) as renderer:
        for k, t in enumerate(times):
            snap = first if k == 0 else take.snapshot(t)
            pictures.append(renderer.draw(snap, camera, skeleton=not args.no_skeleton))
    if frames is None:
        write_bytes_atomic(args.out, encode_image(pictures[0], args.out))
        print(f"wrote {args.out} ({size[0]}x{size[1]})")
    elif args.sheet:
        numbers = range(frames[0], frames[1] + 1, frames[2])
        captions = [f"{n}  {n / args.fps:.2f}s" for n in numbers]
        sheet = contact_sheet(pictures, captions)
        write_bytes_atomic(args.out, encode_image(sheet, args.out))
        print(f"wrote {args.out} ({len(pictures)} frames on a {sheet.shape[1]}x{sheet.shape[0]} sheet)")
    else:
        stem, suffix = os.path.splitext(args.out)
        numbers = range(frames[0], frames[1] + 1, frames[2])
        for n, picture in zip(numbers, pictures, strict=True):
            write_bytes_atomic(f"{stem}-{n:04d}{suffix}", encode_image(picture, args.out))
        print(f"wrote {len(pictures)} frames {stem}-{frames[0]:04d}{suffix} … {stem}-{frames[1]:04d}{suffix}")
    return 0
