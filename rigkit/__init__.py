"""rigkit: IK-driven character rigging and mesh deformation with CGA motors.

Public names are imported lazily (``rigkit.Motor`` loads ``rigkit.motor`` on first
use) so that ``import rigkit`` stays fast for the command line and never opens a
display. ``from rigkit import X`` works as usual.
"""

from __future__ import annotations

import importlib

from ._version import __version__
from .errors import (
    ExportError,
    FitError,
    GLTFError,
    IKError,
    InputError,
    MeshError,
    MotorError,
    RigError,
    RigkitError,
    SolverError,
    ViewerError,
)

# name -> module that defines it
_LAZY = {
    "Motor": "rigkit.motor",
    "laplacian": "rigkit.laplacian",
    "edge_weights": "rigkit.laplacian",
    "SPDSolver": "rigkit.linsolve",
    "vertex_normals": "rigkit.mesh",
    "harmonic_weights": "rigkit.harmonic",
    "harmonic_field": "rigkit.harmonic",
    "HarmonicSolver": "rigkit.harmonic",
    "Character": "rigkit.gltf",
    "load_character": "rigkit.gltf",
    "default_character": "rigkit.creature",
    "DEFAULT_CHAIN": "rigkit.creature",
    "Rig": "rigkit.rig",
    "Pose": "rigkit.rig",
    "default_rig": "rigkit.rig",
    "RigSpec": "rigkit.rigfile",
    "Track": "rigkit.track",
}

__all__ = [
    "__version__",
    "RigkitError", "InputError", "MotorError", "MeshError", "SolverError", "IKError",
    "FitError", "GLTFError", "ExportError", "RigError", "ViewerError",
    *_LAZY,
]


def __getattr__(name: str):
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module 'rigkit' has no attribute {name!r}")
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_LAZY))
