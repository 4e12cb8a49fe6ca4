"""``rigkit demo``: the main job on the embedded default character."""

from __future__ import annotations

import argparse

from rigkit.cli.bake import add_output_options, bake_and_export, check_options, check_outputs, print_summary
from rigkit.cli.compile import build_in_background
from rigkit.creature import check_detail
from rigkit.rig import default_rig


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``demo`` subcommand to ``sub`` (the ``rigkit`` subparsers)."""
    p = sub.add_parser(
        "demo",
        help="pose the default character's tail, neck and a leg along scripted tracks and export a GLB",
        description="The whole pipeline on the embedded default character (a fire salamander): "
        "scripted IK-target tracks for its 12-joint tail, its neck and a front leg (its "
        "other legs hold their rest), FABRIK, a least-squares cubic "
        "B-spline fit of the joint motors, spline-path deformation over a harmonic field, "
        "and a baked glTF animation. Prints a summary and, when the Khronos glTF-Validator "
        "is installed, its verdict.",
    )
    add_output_options(p, default_out="rigkit-demo.glb")
    p.add_argument(
        "--detail",
        type=float,
        default=1.0,
        metavar="D",
        help="character mesh resolution, 0.25–4 (vertices ≈ 33,000·D²); default 1",
    )
    p.add_argument("--no-validate", action="store_true", help="skip the glTF validator")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Bake the default character's rig and export it; the exit code (1: the validator found errors)."""
    check_detail(args.detail)  # cheap checks before the rig is built: a bad value fails at once
    check_options(args)
    check_outputs(args, [])
    rig = default_rig(args.detail)
    result = bake_and_export(rig, args)
    code = print_summary(rig, result, validate=not args.no_validate)
    build_in_background()  # the first run after an install: the next one starts without numba
    return code
