"""The ``rigkit`` command line: ``rigkit COMMAND --help`` for each command."""

from __future__ import annotations

import argparse
import contextlib
import importlib
import os
import sys

from rigkit._version import __version__
from rigkit.cli.commands import COMMANDS
from rigkit.errors import RigkitError


def build_parser() -> argparse.ArgumentParser:
    """The ``rigkit`` argument parser, with a subparser for each command that is built."""
    parser = argparse.ArgumentParser(
        prog="rigkit",
        description="IK-driven character rigging with conformal geometric algebra motors.",
    )
    parser.add_argument("--version", action="version", version=f"rigkit {__version__}")
    parser.add_argument("--traceback", action="store_true", help="show the full traceback on errors")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in COMMANDS:
        try:
            module = importlib.import_module(f"rigkit.cli.{name}")
        except ModuleNotFoundError as exc:
            if exc.name != f"rigkit.cli.{name}":
                raise
            continue  # command not built yet
        module.register(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Run ``rigkit`` with ``argv`` (default: the process's arguments); the exit code.

    Errors of rigkit and of the file system print one line and return 2 (``--traceback`` or
    ``RIGKIT_TRACEBACK`` re-raise them instead); an interrupt returns 130.
    """
    parser = build_parser()
    args = parser.parse_args(argv)
    if getattr(args, "func", None) is None:
        parser.print_help()
        return 0
    try:
        return int(args.func(args) or 0)
    except BrokenPipeError:
        # the reader went away (`rigkit info FILE | head`): not an error of ours
        with contextlib.suppress(OSError):
            # SIM115 cannot apply: the file becomes stdout for the rest of the process, so no
            # ``with`` block may close it.
            sys.stdout = open(os.devnull, "w")  # noqa: SIM115
        return 0
    except RigkitError as exc:
        if args.traceback or os.environ.get("RIGKIT_TRACEBACK"):
            raise
        print(f"rigkit: error: {exc}", file=sys.stderr)
        return 2
    except OSError as exc:
        if args.traceback or os.environ.get("RIGKIT_TRACEBACK"):
            raise
        print(f"rigkit: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("rigkit: interrupted", file=sys.stderr)
        return 130
