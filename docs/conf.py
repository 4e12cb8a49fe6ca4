"""Sphinx configuration for the rigkit API reference (``sphinx-build -W -b html docs OUT``)."""

from __future__ import annotations

import logging
import re
import sys
import types
from pathlib import Path

# Document the tree these docs sit in, not whichever rigkit happens to be installed.
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from rigkit import __version__

# autosummary imports every submodule to list it, and importing rigkit.__main__ runs the
# command line (with sphinx-build's arguments). An empty stand-in keeps it from running.
sys.modules.setdefault("rigkit.__main__", types.ModuleType("rigkit.__main__"))

project = "rigkit"
author = "the rigkit authors"
copyright = "2026, the rigkit authors"
release = __version__
version = ".".join(__version__.split(".")[:2])

extensions = [
    "sphinx.ext.autodoc",
    "sphinx.ext.autosummary",
    "sphinx.ext.mathjax",
    "sphinx.ext.viewcode",
    "numpydoc",
    "myst_parser",
]

source_suffix = {".rst": "restructuredtext", ".md": "markdown"}
exclude_patterns = ["_build"]
templates_path = ["_templates"]

# The viewer imports pyglet's GL at module level; mocking it lets autodoc read the viewer's
# docstrings on a machine with no display and no GL.
autodoc_mock_imports = ["pyglet"]
autodoc_typehints = "none"  # numpydoc's Parameters/Returns carry the types
autodoc_default_options = {"members": True, "show-inheritance": True}
autodoc_member_order = "bysource"

# One generated page per module (docs/api/generated/, not committed), all its members on it.
autosummary_generate = True
autosummary_imported_members = False

# numpydoc renders the Parameters/Returns/Examples sections; autodoc already lists the
# members, so numpydoc's own member tables (which want a page per member) are turned off.
numpydoc_show_class_members = False
numpydoc_class_members_toctree = False
numpydoc_attributes_as_param_list = False

myst_heading_anchors = 3

html_theme = "alabaster"
html_static_path: list[str] = []
html_title = f"rigkit {release}"

# Docstrings that do not parse as reStructuredText yet. Their docutils errors are counted and
# reported at the end instead of failing the -W build; every other docstring must be clean.
# Fix the docstring, then delete its entry.
KNOWN_BROKEN_DOCSTRINGS: tuple[str, ...] = ()

# The docstrings write norms and absolute values as |x| (they are read in help() as much as
# here), and rigkit's docs use no reST substitutions, so a bar in running text is a bar.
_LITERAL_SPANS = re.compile(r"(``.+?``|`[^`]+`)")


def _escape_bars(line: str) -> str:
    """Escape ``|`` outside inline literals and roles so docutils does not read |x| as a substitution."""
    parts = _LITERAL_SPANS.split(line)
    return "".join(part if i % 2 else part.replace("|", r"\|") for i, part in enumerate(parts))


def _bars_as_text(app: object, what: str, name: str, obj: object, options: object, lines: list[str]) -> None:
    """autodoc-process-docstring hook: leave literal blocks, doctests, tables and line blocks alone."""
    literal_indent: int | None = None  # indentation of the line that opened a "::" block
    in_doctest = False
    for i, line in enumerate(lines):
        stripped = line.strip()
        indent = len(line) - len(line.lstrip())
        if literal_indent is not None:
            if not stripped or indent > literal_indent:
                continue
            literal_indent = None
        if in_doctest:
            in_doctest = bool(stripped)
            continue
        if stripped.startswith(">>>"):
            in_doctest = True
            continue
        if stripped == "|" or stripped.startswith(("| ", "+-", "+=")):  # line blocks and grid tables
            continue
        if "|" in line:
            lines[i] = _escape_bars(line)
        if stripped.endswith("::"):
            literal_indent = indent


class _KnownBrokenFilter(logging.Filter):
    """Hold back docutils messages about the docstrings in KNOWN_BROKEN_DOCSTRINGS."""

    def __init__(self) -> None:
        super().__init__()
        self.held: dict[str, int] = {}

    def filter(self, record: logging.LogRecord) -> bool:
        location = str(getattr(record, "location", "") or "")
        for name in KNOWN_BROKEN_DOCSTRINGS:
            if f"docstring of {name}:" in location:
                self.held[name] = self.held.get(name, 0) + 1
                return False
        return True


_known_broken = _KnownBrokenFilter()


def _report_known_broken(app: object, exception: BaseException | None) -> None:
    for name, count in sorted(_known_broken.held.items()):
        print(f"docs: {count} docutils message(s) held back for the known broken docstring of {name}")


def setup(app: object) -> None:
    """Register the docstring hooks (Sphinx calls this after reading the configuration)."""
    app.connect("autodoc-process-docstring", _bars_as_text)  # type: ignore[attr-defined]
    app.connect("build-finished", _report_known_broken)  # type: ignore[attr-defined]
    # docutils' messages go through this one Sphinx logger (sphinx.util.docutils).
    logging.getLogger("sphinx.sphinx.util.docutils").addFilter(_known_broken)
