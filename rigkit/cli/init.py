"""``rigkit init CHARACTER --out RIG.toml``: write a starter rig file for a character's own skeleton."""

from __future__ import annotations

import argparse
import os
import re
from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from rigkit.model import Character


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``init`` subcommand to ``sub`` (the ``rigkit`` subparsers)."""
    p = sub.add_parser(
        "init",
        help="write a starter rig file (one chain per limb) for a skinned glTF character",
        description="Find the limbs of a skinned glTF character's skeleton (arms, legs, neck, tail, "
        "spine; by joint names, or by shape when the joints are unnamed) and write a format-2 rig "
        "file with one chain per limb, each with a pole, hinge joints and a short test track, ready "
        "for `rigkit bake`. The file is written atomically; an existing file is replaced only with "
        "--force.",
    )
    p.add_argument("character", metavar="CHARACTER", help="a skinned .glb or .gltf file")
    p.add_argument("--out", required=True, metavar="RIG.toml", help="the rig file to write")
    p.add_argument("--force", action="store_true", help="replace the rig file if it exists")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Write a starter rig file for ``args.character`` to ``args.out`` and list its chains; the exit code."""
    from rigkit.atomic import write_bytes_atomic
    from rigkit.errors import InputError
    from rigkit.gltf import load_character
    from rigkit.gltf.uris import inside_folder
    from rigkit.rig.limbs import find_limbs, limb_chain

    src, out = Path(args.character), Path(args.out)
    if os.path.realpath(src) == os.path.realpath(out) or (out.exists() and src.exists() and src.samefile(out)):
        raise InputError(f"{out}: the rig file would replace the character it is made for")
    if out.exists() and not args.force:
        raise InputError(f"{out}: already exists (pass --force to replace it)")
    character = load_character(src)
    try:
        rel: str | None = Path(os.path.relpath(os.path.abspath(src), os.path.dirname(os.path.abspath(out)))).as_posix()
    except ValueError:  # another drive (Windows): no relative path exists
        rel = None
    if rel is not None and isinstance(inside_folder(rel, out.parent), str):
        rel = None  # a rig file names only a character in its own folder: give it as FILE to bake
    text, left_out = _buildable_rig(character, rel, src)
    write_bytes_atomic(out, text.encode("utf-8"))
    limbs = [limb for limb in find_limbs(character) if limb.name not in left_out]
    width = max(len(limb.name) for limb in limbs)
    for limb in limbs:
        c = limb_chain(character, limb)
        keys = "-" if c.max_keys is None else min(5, c.max_keys)
        print(
            f"{limb.name:<{width}}  {limb.root} → {limb.tip}: {c.bones} bones, length {c.length:.4g}, "
            f"{keys} keys, moves {c.vertices:,} vertices"
        )
    for name, why in left_out.items():
        print(f"note: left out {name}: {why}")
    print(f"wrote {out}: {len(limbs)} chains for {src.name}")
    if rel is None:
        print(f"note: {src} is outside the rig file's folder, so the rig names no character: ", end="")
        print(f"rigkit bake {src} --rig {out}")
    return 0


def _buildable_rig(character: Character, rel: str | None, src: Path) -> tuple[str, dict[str, str]]:
    """The starter rig's text, built once to check it: a chain the rig refuses is left out.

    Returns the text and {left-out chain: the rig's reason}, so that what ``rigkit init``
    writes always bakes (a limb whose tip owns no vertex, say, on odd skin weights).
    """
    from rigkit.errors import RigError
    from rigkit.rig import Rig, RigSpec
    from rigkit.rig.limbs import starter_rig_toml

    left_out: dict[str, str] = {}
    while True:
        try:
            text = starter_rig_toml(character, rel, leave_out=left_out)
        except RigError as exc:
            raise RigError(f"{src}: {exc}") from None
        try:
            Rig(character, RigSpec.from_toml(text))
        except RigError as exc:
            named = re.search(r"chain '([^']+)'", str(exc))
            if named is None or named.group(1) in left_out:
                raise RigError(f"{src}: the starter rig does not build: {exc}") from None
            left_out[named.group(1)] = str(exc).split(": ", 2)[-1]
            continue
        return text, left_out
