"""Subcommands of the ``rigkit`` CLI: one module each, each with ``register(subparsers)``.

``register`` adds an ``argparse`` subparser and sets ``func`` (called with the parsed
arguments; returns the exit code). Modules import their heavy dependencies inside
``func`` so that ``rigkit --help`` stays fast.
"""

# Order of appearance in ``rigkit --help``.
COMMANDS = ["demo", "info", "init", "sample", "bake", "batch", "preview", "render", "compile"]
