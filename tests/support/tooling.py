"""How tests get their external tools (reference libraries, the glTF validator, a display).

Locally a missing tool skips the test with the reason. In CI (``RIGKIT_REQUIRE_TOOLS=1``,
set by ``.ci/run``) a missing tool fails the test instead, so a broken install step can
never turn into a green run that tested nothing.
"""

from __future__ import annotations

import importlib
import os
import types

import pytest

REQUIRE_TOOLS = os.environ.get("RIGKIT_REQUIRE_TOOLS") == "1"


def missing(what: str) -> None:
    """Skip (locally) or fail (in CI) because ``what`` is not available."""
    if REQUIRE_TOOLS:
        pytest.fail(f"required test tool missing: {what}", pytrace=False)
    pytest.skip(f"{what} not available")


def require_module(name: str) -> types.ModuleType:
    """Import a reference implementation (``clifford``, ``igl``, ``ikpy`` ...) or skip/fail."""
    try:
        return importlib.import_module(name)
    except ImportError as exc:
        missing(f"python module {name!r} ({exc})")
        raise  # unreachable: missing() always raises


def require_validator():
    """Return the ``node_modules`` folder of the Khronos glTF-Validator or skip/fail."""
    from rigkit.gltf.validator import find_validator

    found = find_validator()
    if found is None:
        missing("Khronos glTF-Validator (node + tools/gltf-validator; run `npm ci` there)")
    return found
