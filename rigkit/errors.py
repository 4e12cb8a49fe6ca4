"""The one exception hierarchy of rigkit, shared by ``rigkit``, ``ik`` and ``skins``.

Every error rigkit raises on purpose derives from :class:`RigkitError`, so a caller
(or the CLI) can catch that single type. Errors about a bad argument also derive
from :class:`ValueError`, so ordinary Python code that expects ``ValueError`` for
bad input keeps working. Messages name the file, field or value at fault.
"""

from __future__ import annotations

import os


class RigkitError(Exception):
    """Base class of every error raised by rigkit on purpose."""


class InputError(RigkitError, ValueError):
    """An argument has the wrong shape, type or value."""


class MotorError(InputError):
    """An array is not a motor (or bivector), or holds non-finite values."""


class MeshError(InputError):
    """A mesh, a handle set or a boundary condition is unusable."""


class SolverError(RigkitError):
    """A numerical solve failed (singular or ill-conditioned system)."""


class IKError(InputError):
    """An IK chain, constraint or target is invalid."""


class FitError(RigkitError):
    """A least-squares motor fit could not be computed reliably."""


class GLTFError(RigkitError):
    """A glTF file cannot be read or written. ``path`` names the file."""

    def __init__(self, message: str, path: str | os.PathLike | None = None):
        self.path = None if path is None else os.fspath(path)
        super().__init__(f"{self.path}: {message}" if self.path else message)


class ExportError(GLTFError):
    """An export was refused or failed; nothing was written."""


class RigError(InputError):
    """A rig description (Python or rig file) is invalid."""


class ViewerError(RigkitError):
    """The interactive preview or offscreen renderer cannot run."""
