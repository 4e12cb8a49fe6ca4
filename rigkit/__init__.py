"""rigkit: IK-driven character rigging and mesh deformation with CGA motors.

The package is layered (``docs/architecture.md``): :mod:`rigkit.algebra`,
:mod:`rigkit.geometry` and :mod:`rigkit.model` at the bottom; the :mod:`ik` solvers and
the :mod:`skins` deformers on them; :mod:`rigkit.gltf` and :mod:`rigkit.rig` above; the
viewer and the command line on top. This module re-exports the names a user reaches for
first. Nothing here opens a display: the viewer is imported only by ``rigkit preview``
and ``rigkit render``.
"""

from __future__ import annotations

import importlib

from rigkit._version import __version__
from rigkit.algebra import Motor
from rigkit.errors import (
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
from rigkit.geometry import (
    HarmonicSolver,
    SPDSolver,
    edge_weights,
    harmonic_field,
    harmonic_weights,
    laplacian,
    vertex_normals,
)
from rigkit.model import Character

#: names of the upper layers, resolved on first use: name -> module that defines it
_UPPER = {
    "DEFAULT_CHAIN": "rigkit.creature",
    "default_character": "rigkit.creature",
    "load_character": "rigkit.gltf",
    "Pose": "rigkit.rig",
    "Rig": "rigkit.rig",
    "RigSpec": "rigkit.rig",
    "Track": "rigkit.rig",
    "default_rig": "rigkit.rig",
}


def __getattr__(name: str) -> object:
    module = _UPPER.get(name)
    if module is None:
        raise AttributeError(f"module 'rigkit' has no attribute {name!r}")
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_UPPER))


__all__ = [
    "DEFAULT_CHAIN",
    "Character",
    "ExportError",
    "FitError",
    "GLTFError",
    "HarmonicSolver",
    "IKError",
    "InputError",
    "MeshError",
    "Motor",
    "MotorError",
    "Pose",
    "Rig",
    "RigError",
    "RigSpec",
    "RigkitError",
    "SPDSolver",
    "SolverError",
    "Track",
    "ViewerError",
    "__version__",
    "default_character",
    "default_rig",
    "edge_weights",
    "harmonic_field",
    "harmonic_weights",
    "laplacian",
    "load_character",
    "vertex_normals",
]
