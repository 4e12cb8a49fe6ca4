"""``rigkit sample``: write the embedded default character (a fire salamander) as a glTF file."""

from __future__ import annotations

import argparse

from rigkit.creature import DEFAULT_CHAIN, check_detail, default_character
from rigkit.errors import RigkitError
from rigkit.gltf import save_character
from rigkit.gltf.container import check_output_path


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``sample`` subcommand to ``sub`` (the ``rigkit`` subparsers)."""
    p = sub.add_parser(
        "sample",
        help="write the embedded default character as a .glb",
        description="Write the embedded default character — a procedural fire salamander with a "
        "12-joint tail chain (tail_00 → tail_11), skin weights, UVs and a texture — "
        "as a rest-pose glTF file. The file is written atomically: a failed run "
        "leaves any existing file untouched.",
    )
    p.add_argument("--out", required=True, metavar="FILE.glb", help="output file (.glb or .gltf)")
    p.add_argument(
        "--detail",
        type=float,
        default=1.0,
        metavar="D",
        help="mesh resolution, 0.25–4 (vertices ≈ 33,000·D²; 1.75 gives about 100,000); default 1",
    )
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Write the default character to ``args.out`` and print what it holds; the exit code."""
    check_output_path(args.out)  # cheap checks before seconds of mesh generation
    check_detail(args.detail)
    character = default_character(detail=args.detail)
    save_character(args.out, character)
    sk = character.skeleton
    if sk is None:  # the default character is always skinned; say so if that ever breaks
        raise RigkitError("the default character has no skeleton")
    chain = sk.chain(*DEFAULT_CHAIN)
    print(
        f"wrote {args.out}: {character.n_vertices} vertices, {character.n_faces} triangles, "
        f"{len(sk)} joints; tail chain {DEFAULT_CHAIN[0]} → {DEFAULT_CHAIN[1]} ({len(chain)} joints)"
    )
    return 0
