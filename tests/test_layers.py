"""The package layering: imports go only downward, facades import cleanly, privates stay private.

``LAYERS`` below is the one definition of rigkit's layers (``docs/architecture.md`` shows
it and explains it). Each module of ``rigkit``, ``ik`` and ``skins`` is parsed with
:mod:`ast`, every import statement is read (module level, inside functions, under
``TYPE_CHECKING``: an upward import anywhere is a dependency), and the tests fail when

- a module imports one from a higher layer,
- a module belongs to no layer (a new module must be placed in the table),
- a module imports a private name (``_x``) from another module, or a private module
  (``pkg._x``) from outside ``pkg``,
- a package facade cannot be imported first in a fresh interpreter (an import cycle).

The source is found through the packages the interpreter imports, so the tests check the
tree that is installed (editable or not), not a path of this repository.
"""

from __future__ import annotations

import ast
import importlib.util
import os
import re
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import pytest

# Lowest first. A module belongs to the entry with the longest prefix that names it or one
# of its parent packages; modules of one layer may import each other.
LAYERS: tuple[tuple[str, ...], ...] = (
    # 0: no project imports but each other: errors, the version, atomic file writes, the disk
    # cache, the compiler and its ahead-of-time build, deferred imports.
    ("rigkit.errors", "rigkit._version", "rigkit.atomic", "rigkit.cache", "rigkit.jit", "rigkit.aot", "rigkit.lazy"),
    # 1: the maths and the data model: motors, mesh geometry, the character, image codecs.
    ("rigkit.algebra", "rigkit.geometry", "rigkit.model", "rigkit.images"),
    # 2: the solvers and deformers, on motors and meshes.
    ("ik", "skins"),
    # 3: content: procedural characters and shapes, glTF in and out.
    ("rigkit.creature", "rigkit.shapes", "rigkit.gltf"),
    # 4: the rig: a chain, a fit and a deformer on one character.
    ("rigkit.rig",),
    # 5: the preview window and the offscreen renderer; batch bakes (a pool or a Dask cluster).
    ("rigkit.viewer", "rigkit.batch"),
    # 6: the command line.
    ("rigkit.cli", "rigkit.__main__"),
)

# The package facade re-exports names from every layer, so it stands above all of them: it
# may import anything, and nothing inside the packages may import it.
FACADE = "rigkit"
TOP = len(LAYERS)

PACKAGES = ("rigkit", "ik", "skins")

# Each must import first, alone, in a new interpreter.
FACADES = ("ik", "skins", "rigkit", "rigkit.rig", "rigkit.gltf", "rigkit.cli", "rigkit.batch")


def layer_of(module: str) -> int | None:
    """Layer index of a project module (``TOP`` for the facade), or None when unlisted."""
    if module == FACADE:
        return TOP
    best: tuple[int, int] | None = None  # (prefix length, layer)
    for level, prefixes in enumerate(LAYERS):
        for prefix in prefixes:
            if (module == prefix or module.startswith(prefix + ".")) and (best is None or len(prefix) > best[0]):
                best = (len(prefix), level)
    return None if best is None else best[1]


def package_root(name: str) -> Path:
    """Folder of an importable package, found without importing it."""
    spec = importlib.util.find_spec(name)
    assert spec is not None and spec.submodule_search_locations, f"package {name} is not importable"
    return Path(next(iter(spec.submodule_search_locations)))


def discover() -> dict[str, Path]:
    """Every module of the three packages: dotted name → source file."""
    modules: dict[str, Path] = {}
    for package in PACKAGES:
        root = package_root(package)
        for path in sorted(root.rglob("*.py")):
            parts = (package, *path.relative_to(root).with_suffix("").parts)
            if "__pycache__" in parts:
                continue
            if parts[-1] == "__init__":
                parts = parts[:-1]
            modules[".".join(parts)] = path
    return modules


MODULES = discover()


@dataclass(frozen=True)
class Import:
    """One imported module (and, for ``from m import n``, the name taken from it)."""

    importer: str
    target: str
    name: str | None
    line: int

    def where(self) -> str:
        """``importer:line`` for a failure message."""
        return f"{self.importer}:{self.line}"


def is_package(module: str) -> bool:
    """Whether a discovered module is a package (its source is an ``__init__.py``)."""
    return MODULES[module].name == "__init__.py"


def resolve_relative(importer: str, level: int, module: str | None) -> str:
    """Absolute name of ``from .{module} import ...`` written in ``importer``."""
    base = importer.split(".")
    # A package's own __init__ is its anchor; a plain module's anchor is its package.
    anchor = base if is_package(importer) else base[:-1]
    anchor = anchor[: len(anchor) - (level - 1)]
    return ".".join([*anchor, module] if module else anchor)


def imports_of(module: str) -> list[Import]:
    """Every project import in a module's source, wherever the statement sits."""
    tree = ast.parse(MODULES[module].read_text(encoding="utf-8"), filename=str(MODULES[module]))
    found: list[Import] = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            found.extend(Import(module, alias.name, None, node.lineno) for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            source = resolve_relative(module, node.level, node.module) if node.level else (node.module or "")
            for alias in node.names:
                # `from pkg import sub` imports the submodule pkg.sub when there is one.
                submodule = f"{source}.{alias.name}"
                if submodule in MODULES:
                    found.append(Import(module, submodule, None, node.lineno))
                else:
                    found.append(Import(module, source, alias.name, node.lineno))
    return [imp for imp in found if imp.target.split(".")[0] in PACKAGES]


ALL_IMPORTS = [imp for module in sorted(MODULES) for imp in imports_of(module)]


def is_private(name: str) -> bool:
    """``_x`` is private; dunders (``__version__``) are not."""
    return name.startswith("_") and not (name.startswith("__") and name.endswith("__"))


def test_layer_table_names_real_modules() -> None:
    """Every listed prefix is a module of the tree, or a planned one (a typo is caught)."""
    planned: set[str] = set()  # prefixes of modules being written, none now
    missing = [p for layer in LAYERS for p in layer if p not in MODULES and p not in planned]
    assert not missing, f"layer table names modules that do not exist: {missing}"


def test_every_module_has_a_layer() -> None:
    """A new module must be placed in LAYERS before it can be imported by anything."""
    unlisted = sorted(m for m in MODULES if layer_of(m) is None)
    assert not unlisted, f"modules in no layer (add them to LAYERS in {Path(__file__).name}): {unlisted}"


def test_the_graph_is_not_empty() -> None:
    """Guard against a parser that finds nothing (and so passes vacuously)."""
    assert len(MODULES) > 30
    assert sum(1 for imp in ALL_IMPORTS if layer_of(imp.target) == 0) > 10


def test_imports_only_go_down() -> None:
    """No module imports one of a higher layer, nor the rigkit facade."""
    upward = []
    for imp in ALL_IMPORTS:
        if imp.importer == FACADE:
            continue
        mine, theirs = layer_of(imp.importer), layer_of(imp.target)
        if mine is not None and theirs is not None and theirs > mine:
            what = "the rigkit facade" if theirs == TOP else f"{imp.target} (layer {theirs})"
            upward.append(f"{imp.where()} (layer {mine}) imports {what}")
    assert not upward, "imports that go up a layer:\n" + "\n".join(upward)


def test_no_private_imports_across_modules() -> None:
    """Private names stay in their module; private modules stay in their package."""
    leaks = []
    for imp in ALL_IMPORTS:
        if imp.name is not None and is_private(imp.name) and imp.target != imp.importer:
            leaks.append(f"{imp.where()} imports {imp.name} from {imp.target}")
        parts = imp.target.split(".")
        for i, part in enumerate(parts):
            owner = ".".join(parts[:i])
            if is_private(part) and not (imp.importer == owner or imp.importer.startswith(owner + ".")):
                leaks.append(f"{imp.where()} imports the private module {imp.target} from outside {owner}")
                break
    assert not leaks, "private imports across modules:\n" + "\n".join(leaks)


def test_architecture_page_shows_this_table() -> None:
    """docs/architecture.md's layer table lists exactly the modules of LAYERS, layer by layer."""
    page = Path(__file__).resolve().parents[1] / "docs" / "architecture.md"
    rows = re.findall(r"^\| (\d+) \| ([^|]+) \|", page.read_text(encoding="utf-8"), flags=re.MULTILINE)
    documented = {int(level): tuple(re.findall(r"`([\w.]+)`", names)) for level, names in rows}
    expected = dict(enumerate(LAYERS))
    assert documented == expected, f"{page.name}'s layer table differs from LAYERS in {Path(__file__).name}"


@pytest.mark.parametrize("facade", FACADES)
def test_facade_imports_first_in_a_fresh_interpreter(facade: str) -> None:
    """Importing a facade before anything else must not hit a partly initialised module."""
    # The child sees the same tree as this process: the folders holding the three packages.
    roots = dict.fromkeys(str(package_root(p).parent) for p in PACKAGES)
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([*roots, os.environ.get("PYTHONPATH", "")])}
    result = subprocess.run(
        [sys.executable, "-c", f"import {facade}"], env=env, capture_output=True, text=True, timeout=120
    )
    assert result.returncode == 0, f"import {facade} failed in a fresh interpreter:\n{result.stderr}"
