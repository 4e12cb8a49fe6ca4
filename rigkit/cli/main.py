"""The ``rigkit`` command line: ``rigkit COMMAND --help`` for each command."""

from __future__ import annotations

import argparse
import contextlib
import importlib
import os
import sys

from rigkit._version import __version__
from rigkit.cli.commands import COMMANDS
from rigkit.errors import RigkitError, did_you_mean


def _subparsers(parser: argparse.ArgumentParser) -> dict[str, argparse.ArgumentParser]:
    """The command name → parser map of ``parser``'s subcommands."""
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            return dict(action.choices)
    return {}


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


def _rig_file_given_as_positional(sub: argparse.ArgumentParser, rest: list[str]) -> None:
    """Say how a rig file is given when it comes as a second positional (``rigkit bake CHAR RIG.toml``).

    argparse would report the missing ``--rig`` and the stray file in separate words; a user
    who typed the rig file's name meant it as the rig.
    """
    options = {o for action in sub._actions for o in action.option_strings}
    if "--rig" not in options or any(a == "--rig" or a.startswith("--rig=") for a in rest):
        return
    positional = [a for a in rest if not a.startswith("-")]
    stray = next((a for a in positional[1:] if a.lower().endswith(".toml")), None)
    if stray is not None:
        sub.error(f"a rig file is given with --rig: {sub.prog} {positional[0][:120]} --rig {stray[:120]}")


def main(argv: list[str] | None = None) -> int:
    """Run ``rigkit`` with ``argv`` (default: the process's arguments); the exit code.

    Errors of rigkit and of the file system print one line and return 2 (``--traceback`` or
    ``RIGKIT_TRACEBACK`` re-raise them instead); an interrupt returns 130.
    """
    parser = build_parser()
    argv = sys.argv[1:] if argv is None else list(argv)
    commands = _subparsers(parser)
    command = next((a for a in argv if not a.startswith("-")), None)
    if command is not None and command not in commands:
        hint = did_you_mean(command, commands)
        parser.error(f"unknown command {command[:60]!r}{hint} (choose from {', '.join(commands)})")
    if command is not None:
        _rig_file_given_as_positional(commands[command], argv[argv.index(command) + 1 :])
    args, extra = parser.parse_known_args(argv)
    if extra:
        # the command's own parser reports them, with its usage and the closest option
        sub = commands[args.command] if getattr(args, "command", None) else parser
        options = [o for action in sub._actions for o in action.option_strings]
        sub.error(f"unrecognized arguments: {' '.join(extra)[:200]}{did_you_mean(extra[0].split('=')[0], options)}")
    if getattr(args, "func", None) is None:
        parser.print_help(sys.stderr)  # no command is a usage error: help, and exit 2
        return 2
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
