"""rigkit: IK-driven character rigging and mesh deformation with CGA motors.

The package is layered (``docs/architecture.md``): :mod:`rigkit.algebra`,
:mod:`rigkit.geometry` and :mod:`rigkit.model` at the bottom; the :mod:`ik` solvers and
the :mod:`skins` deformers on them; :mod:`rigkit.gltf` and :mod:`rigkit.rig` above; the
viewer and the command line on top. This module re-exports the names a user reaches for
first. Nothing here opens a display: the viewer is imported only by ``rigkit preview``
and ``rigkit render``.
"""

from __future__ import annotations

from rigkit._version import __version__
from rigkit.algebra import Motor
from rigkit.creature import DEFAULT_CHAIN, default_character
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
from rigkit.gltf import load_character
from rigkit.model import Character
from rigkit.rig import Pose, Rig, RigSpec, Track, default_rig

__all__ = [
    "__version__",
    "RigkitError", "InputError", "MotorError", "MeshError", "SolverError", "IKError",
    "FitError", "GLTFError", "ExportError", "RigError", "ViewerError",
    "Motor", "laplacian", "edge_weights", "SPDSolver", "vertex_normals", "harmonic_weights",
    "harmonic_field", "HarmonicSolver", "Character", "load_character", "default_character",
    "DEFAULT_CHAIN", "Rig", "Pose", "default_rig", "RigSpec", "Track",
]
