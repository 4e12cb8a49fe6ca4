"""The real third-party characters in ``../shared/models/`` (beside the repository).

Tests that read them skip when the folder does not exist and, through
:func:`support.tooling.missing`, fail instead in CI (``RIGKIT_REQUIRE_TOOLS=1``).
The files are never copied into the project.
"""

from __future__ import annotations

from pathlib import Path

from support.tooling import missing

MODELS = Path(__file__).resolve().parents[2] / ".." / "shared" / "models"


def model_path(name: str) -> Path:
    """Path of ``../shared/models/<name>``, or skip (locally) / fail (CI) when it is absent."""
    path = MODELS / name
    if not path.is_file():
        missing(f"real model {path}")
    return path


def load_model(name: str):
    """The :class:`rigkit.model.Character` of ``../shared/models/<name>``."""
    from rigkit.gltf import load_character

    return load_character(model_path(name))
