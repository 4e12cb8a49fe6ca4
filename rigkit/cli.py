"""The ``rigkit`` command line."""

from __future__ import annotations

import argparse
import os
import sys

from ._version import __version__
from .errors import RigkitError


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="rigkit",
        description="IK-driven character rigging with conformal geometric algebra motors.",
    )
    parser.add_argument("--version", action="version", version=f"rigkit {__version__}")
    parser.add_argument("--traceback", action="store_true", help="show the full traceback on errors")
    parser.add_subparsers(dest="command", metavar="COMMAND")
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if getattr(args, "func", None) is None:
        parser.print_help()
        return 0
    try:
        return int(args.func(args) or 0)
    except RigkitError as exc:
        if args.traceback or os.environ.get("RIGKIT_TRACEBACK"):
            raise
        print(f"rigkit: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("rigkit: interrupted", file=sys.stderr)
        return 130
