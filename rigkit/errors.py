"""The one exception hierarchy of rigkit, shared by ``rigkit``, ``ik`` and ``skins``.

Every error rigkit raises on purpose derives from :class:`RigkitError`, so a caller
(or the CLI) can catch that single type. Errors about a bad argument also derive
from :class:`ValueError`, so ordinary Python code that expects ``ValueError`` for
bad input keeps working. Messages name the file, field or value at fault.
"""

from __future__ import annotations

import difflib
import os
from collections.abc import Iterable


class RigkitError(Exception):
    """Base class of every error raised by rigkit on purpose.

    Examples
    --------
    >>> from rigkit.errors import InputError, RigkitError
    >>> try:
    ...     raise InputError("bad value")
    ... except RigkitError as e:
    ...     print(type(e).__name__, e)
    InputError bad value
    """


class InputError(RigkitError, ValueError):
    """An argument has the wrong shape, type or value.

    Examples
    --------
    >>> from rigkit.errors import InputError
    >>> issubclass(InputError, ValueError)
    True
    """


class MotorError(InputError):
    """An array is not a motor (or bivector), or holds non-finite values.

    Examples
    --------
    >>> from rigkit.errors import InputError, MotorError
    >>> issubclass(MotorError, InputError)
    True
    """


class MeshError(InputError):
    """A mesh, a handle set or a boundary condition is unusable.

    Examples
    --------
    >>> from rigkit.errors import InputError, MeshError
    >>> issubclass(MeshError, InputError)
    True
    """


class SolverError(RigkitError):
    """A numerical solve failed (singular or ill-conditioned system).

    Examples
    --------
    >>> from rigkit.errors import RigkitError, SolverError
    >>> issubclass(SolverError, RigkitError), issubclass(SolverError, ValueError)
    (True, False)
    """


class IKError(InputError):
    """An IK chain, constraint or target is invalid.

    Examples
    --------
    >>> from rigkit.errors import IKError, InputError
    >>> issubclass(IKError, InputError)
    True
    """


class FitError(RigkitError):
    """A least-squares motor fit could not be computed reliably.

    Examples
    --------
    >>> from rigkit.errors import FitError, RigkitError
    >>> issubclass(FitError, RigkitError), issubclass(FitError, ValueError)
    (True, False)
    """


class GLTFError(RigkitError):
    """A glTF file cannot be read or written. ``path`` names the file.

    Parameters
    ----------
    message : str
        What went wrong.
    path : str or os.PathLike, optional
        The file at fault; the message is prefixed with it.

    Examples
    --------
    >>> from rigkit.errors import GLTFError
    >>> e = GLTFError("not a glTF file", path="model.glb")
    >>> e.path, str(e)
    ('model.glb', 'model.glb: not a glTF file')
    >>> print(GLTFError("no path").path)
    None
    """

    def __init__(self, message: str, path: str | os.PathLike | None = None):
        self.path = None if path is None else os.fspath(path)
        super().__init__(f"{self.path}: {message}" if self.path else message)


class ExportError(GLTFError):
    """An export was refused or failed; nothing was written.

    Examples
    --------
    >>> from rigkit.errors import ExportError, GLTFError
    >>> e = ExportError("refused", path="out.glb")
    >>> isinstance(e, GLTFError), str(e)
    (True, 'out.glb: refused')
    """


class RigError(InputError):
    """A rig description (Python or rig file) is invalid.

    Examples
    --------
    >>> from rigkit.errors import RigError
    >>> issubclass(RigError, ValueError)
    True
    """


class ViewerError(RigkitError):
    """The interactive preview or offscreen renderer cannot run.

    Examples
    --------
    >>> from rigkit.errors import RigkitError, ViewerError
    >>> issubclass(ViewerError, RigkitError)
    True
    """


def did_you_mean(name: object, choices: Iterable[str]) -> str:
    """A message's tail suggesting the valid name closest to a mistyped one, or "".

    The one place every "no such name" message gets its suggestion (joints, chains,
    commands, options), by :func:`difflib.get_close_matches`.

    Parameters
    ----------
    name : object
        The name given (anything that is not a string gets no suggestion).
    choices : iterable of str
        The valid names.

    Returns
    -------
    str
        ``" (did you mean 'x'?)"``, or ``""`` when nothing is close.

    Examples
    --------
    >>> did_you_mean("tail_12", ["tail_10", "tail_11", "neck"])
    " (did you mean 'tail_11'?)"
    >>> did_you_mean("zzz", ["neck"])
    ''
    """
    if not isinstance(name, str):
        return ""
    close = difflib.get_close_matches(name, list(choices), n=1, cutoff=0.6)
    return f" (did you mean {close[0]!r}?)" if close else ""
