"""Imports deferred to first use, for the heavy scipy subpackages a start-up does not need.

``import scipy.sparse`` or ``scipy.spatial.transform`` costs a start-up a few hundred
milliseconds (scipy.spatial imports its KD-tree, Qhull and distance modules, and every
subpackage parses its docstrings), yet the default rig's first frame calls neither: the
rig loads its precomputed fields from the disk cache. A module that uses them at module
level writes::

    from rigkit import lazy
    sp = lazy.module("scipy.sparse")
    Rotation = lazy.attribute("scipy.spatial.transform", "Rotation")

and the import happens at the first attribute access, call or ``isinstance`` check. Under
``TYPE_CHECKING`` the plain import stays, so mypy sees the real names.

Examples
--------
>>> import sys
>>> m = module("json")
>>> m.dumps([1])
'[1]'
>>> Decimal = attribute("decimal", "Decimal")
>>> isinstance(Decimal("1.5"), Decimal), Decimal("1.5") * 2
(True, Decimal('3.0'))
"""

from __future__ import annotations

import importlib
import threading
from typing import Any

__all__ = ["attribute", "module"]

_MISSING = object()


class _Deferred:
    """A module, or one of its attributes, imported at first use."""

    __slots__ = ("_lock", "_module", "_name", "_value")

    def __init__(self, module: str, name: str | None) -> None:
        self._module = module
        self._name = name
        self._value: Any = _MISSING
        self._lock = threading.Lock()

    def _load(self) -> Any:
        value = self._value
        if value is _MISSING:
            with self._lock:  # two threads' first uses import once
                if self._value is _MISSING:
                    imported = importlib.import_module(self._module)
                    self._value = imported if self._name is None else getattr(imported, self._name)
                value = self._value
        return value

    def __getattr__(self, attr: str) -> Any:
        return getattr(self._load(), attr)

    def __call__(self, *args: Any, **kwargs: Any) -> Any:
        return self._load()(*args, **kwargs)

    def __instancecheck__(self, obj: object) -> bool:
        return isinstance(obj, self._load())

    def __subclasscheck__(self, cls: type) -> bool:
        return issubclass(cls, self._load())

    def __mro_entries__(self, bases: tuple[Any, ...]) -> tuple[Any, ...]:
        return (self._load(),)  # `class X(Deferred)` subclasses the real class

    def __repr__(self) -> str:
        what = self._module if self._name is None else f"{self._module}.{self._name}"
        state = "imported" if self._value is not _MISSING else "not imported yet"
        return f"<deferred {what} ({state})>"


def module(name: str) -> Any:
    """The module ``name``, imported at its first attribute access.

    Parameters
    ----------
    name : str
        The absolute module name.

    Returns
    -------
    Any
        A stand-in that forwards attribute access to the module.

    Examples
    --------
    >>> module("math").sqrt(4.0)
    2.0
    """
    return _Deferred(name, None)


def attribute(module: str, name: str) -> Any:
    """``from module import name``, imported at its first use (a call, an attribute, ``isinstance``).

    Parameters
    ----------
    module : str
        The absolute module name.
    name : str
        The attribute taken from it.

    Returns
    -------
    Any
        A stand-in for the attribute.

    Examples
    --------
    >>> attribute("math", "hypot")(3.0, 4.0)
    5.0
    """
    return _Deferred(module, name)
