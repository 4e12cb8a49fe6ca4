"""The ``rigkit`` command line: one module per command (:mod:`rigkit.cli.commands` lists them)."""

from rigkit.cli.main import build_parser, main

__all__ = ["build_parser", "main"]
