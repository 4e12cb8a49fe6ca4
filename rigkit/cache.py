"""A disk cache of deterministic precomputation, so the default rig starts without recomputing it.

:func:`default_rig <rigkit.rig.default_rig>` builds the same character and solves the same
harmonic fields on every start. Inside a :func:`scope`, :func:`memoized` keeps such results
in the user's cache folder and loads them at the next start instead:

- an entry is keyed by a SHA-256 of the function's name, its arguments' contents (arrays by
  dtype, shape and bytes), the rigkit version and the source of every module of ``rigkit``,
  ``ik`` and ``skins`` (so editing the code, or installing another version, never reads an
  entry that code did not write);
- an entry is one ``.npz`` file of plain arrays (read with ``allow_pickle=False``: no code
  runs on load), written atomically (:mod:`rigkit.atomic`), holding its key and a SHA-256
  of its arrays; it is used only when both match and the caller's check accepts the
  values, else it is recomputed and rewritten; a cache that cannot be read or written
  costs time, never a failure;
- the folder is ``$RIGKIT_CACHE_DIR``, else ``$XDG_CACHE_HOME/rigkit``, else
  ``~/.cache/rigkit``; ``RIGKIT_CACHE=0`` (or ``off``, ``no``, ``false``) turns the cache
  off, as does ``scope(enabled=False)``. The folder holds at most :data:`MAX_BYTES` of
  entries: the least recently used go first (a load counts as a use).

Outside a :func:`scope`, :func:`memoized` just calls the function: only callers that ask for
it (the default rig) write anything to the user's disk.

Examples
--------
>>> import os, tempfile
>>> import numpy as np
>>> from rigkit import cache
>>> saved, os.environ["RIGKIT_CACHE_DIR"] = os.environ.get("RIGKIT_CACHE_DIR"), tempfile.mkdtemp()
>>> with cache.scope():
...     first = cache.memoized(np.cumsum, np.arange(4.0))   # computed and stored
>>> with cache.scope():
...     again = cache.memoized(np.cumsum, np.arange(4.0))   # loaded
>>> again.tolist(), len(os.listdir(os.environ["RIGKIT_CACHE_DIR"]))
([0.0, 1.0, 3.0, 6.0], 1)
>>> _ = os.environ.pop("RIGKIT_CACHE_DIR") if saved is None else os.environ.update(RIGKIT_CACHE_DIR=saved)
"""

from __future__ import annotations

import contextlib
import contextvars
import functools
import hashlib
import io
import os
import re
import zipfile
from collections.abc import Callable, Iterator, Mapping
from pathlib import Path
from typing import Any, TypeVar

import numpy as np

from rigkit._version import __version__
from rigkit.atomic import transaction

__all__ = ["MAX_BYTES", "allowed", "cache_folder", "code_digest", "memoized", "scope"]

#: the most bytes of entries the folder keeps (the detail-1 default rig takes 8 MB, detail 4 about 130 MB)
MAX_BYTES = 512 << 20
#: the packages whose source keys every entry
_PACKAGES = ("rigkit", "ik", "skins")
_OFF = {"0", "off", "no", "false"}
_KEY, _DIGEST, _VALUE = "__key__", "__digest__", "__value__"
#: what an entry's file is called (other files in the folder are never removed)
_ENTRY_NAME = re.compile(r"^[\w.]+-[0-9a-f]{32}\.npz$")

T = TypeVar("T", np.ndarray, dict[str, np.ndarray])

_ACTIVE: contextvars.ContextVar[bool] = contextvars.ContextVar("rigkit_cache_scope", default=False)


def allowed() -> bool:
    """Whether the environment allows the cache (``RIGKIT_CACHE`` is not ``0``/``off``/``no``/``false``).

    Examples
    --------
    >>> import os
    >>> saved, os.environ["RIGKIT_CACHE"] = os.environ.get("RIGKIT_CACHE"), "off"
    >>> allowed()
    False
    >>> os.environ["RIGKIT_CACHE"] = "1"
    >>> allowed()
    True
    >>> _ = os.environ.pop("RIGKIT_CACHE") if saved is None else os.environ.update(RIGKIT_CACHE=saved)
    """
    return os.environ.get("RIGKIT_CACHE", "").strip().lower() not in _OFF


def cache_folder() -> Path:
    """The folder the entries live in (see the module docstring); it need not exist yet.

    Examples
    --------
    >>> import os
    >>> saved, os.environ["RIGKIT_CACHE_DIR"] = os.environ.get("RIGKIT_CACHE_DIR"), "/tmp/rigkit-cache"
    >>> str(cache_folder())
    '/tmp/rigkit-cache'
    >>> _ = os.environ.pop("RIGKIT_CACHE_DIR") if saved is None else os.environ.update(RIGKIT_CACHE_DIR=saved)
    """
    explicit = os.environ.get("RIGKIT_CACHE_DIR")
    if explicit:
        return Path(explicit)
    xdg = os.environ.get("XDG_CACHE_HOME")
    return (Path(xdg) if xdg else Path.home() / ".cache") / "rigkit"


@functools.lru_cache(maxsize=1)
def code_digest() -> str:
    """SHA-256 (hex) of the rigkit version and every ``.py`` file of ``rigkit``, ``ik`` and ``skins``.

    Read once per process (about a megabyte of source).

    Examples
    --------
    >>> len(code_digest())
    64
    """
    import importlib.util

    h = hashlib.sha256(__version__.encode())
    for package in _PACKAGES:
        spec = importlib.util.find_spec(package)
        roots = list(spec.submodule_search_locations or []) if spec is not None else []
        for root in roots:
            for path in sorted(Path(root).rglob("*.py")):
                h.update(str(path.relative_to(root)).encode() + b"\0")
                h.update(path.read_bytes())
    return h.hexdigest()


@contextlib.contextmanager
def scope(enabled: bool | None = None) -> Iterator[None]:
    """Let :func:`memoized` use the disk cache in the body (this thread or task only).

    Parameters
    ----------
    enabled : bool, optional
        False: the body computes everything (and writes nothing); None (default): as the
        environment says (:func:`allowed`).

    Returns
    -------
    contextlib.AbstractContextManager of None
        The scope.

    Examples
    --------
    >>> import numpy as np
    >>> with scope(enabled=False):
    ...     memoized(np.cumsum, np.arange(3.0)).tolist()   # computed, nothing written
    [0.0, 1.0, 3.0]
    """
    on = allowed() if enabled is None else bool(enabled)
    token = _ACTIVE.set(on)
    try:
        yield
    finally:
        _ACTIVE.reset(token)


def _feed(h: Any, value: Any) -> None:
    """Hash ``value``'s type and content (arrays by dtype, shape and bytes)."""
    if isinstance(value, np.ndarray):
        a = np.ascontiguousarray(value)
        h.update(f"array {a.dtype.str} {a.shape}\0".encode())
        h.update(a.view(np.uint8).reshape(-1) if a.size else b"")
    elif isinstance(value, (list, tuple)):
        h.update(f"{type(value).__name__} {len(value)}\0".encode())
        for v in value:
            _feed(h, v)
    elif isinstance(value, Mapping):
        h.update(f"mapping {len(value)}\0".encode())
        for k in sorted(value):
            _feed(h, k)
            _feed(h, value[k])
    elif value is None or isinstance(value, (bool, int, float, str, np.generic)):
        h.update(f"{type(value).__name__} {value!r}\0".encode())
    else:
        raise TypeError(f"cache key: cannot hash a {type(value).__name__}")


def _payload_digest(key: str, arrays: Mapping[str, np.ndarray]) -> str:
    h = hashlib.sha256(key.encode())
    for name in sorted(arrays):
        h.update(name.encode() + b"\0")
        _feed(h, arrays[name])
    return h.hexdigest()


def _load(path: Path, key: str) -> dict[str, np.ndarray] | None:
    """The entry's arrays when the file holds ``key`` and its digest matches, else None."""
    try:
        with np.load(path, allow_pickle=False) as z:
            arrays = {name: z[name] for name in z.files}
    except (OSError, ValueError, EOFError, KeyError, zipfile.BadZipFile):
        return None  # missing, unreadable, truncated or not an npz: recompute
    stored_key, stored = arrays.pop(_KEY, None), arrays.pop(_DIGEST, None)
    if stored_key is None or stored is None or str(stored_key) != key:
        return None
    return arrays if str(stored) == _payload_digest(key, arrays) else None


def _store(path: Path, key: str, arrays: Mapping[str, np.ndarray]) -> None:
    """Write the entry atomically, then drop the least recently used beyond :data:`MAX_BYTES`."""
    buf = io.BytesIO()
    entry: dict[str, Any] = {**arrays, _KEY: np.array(key), _DIGEST: np.array(_payload_digest(key, arrays))}
    np.savez(buf, **entry)
    with contextlib.suppress(OSError):  # a read-only or full disk: the next start recomputes
        path.parent.mkdir(parents=True, exist_ok=True)
        with transaction() as tx:  # its own commit, not that of an export in progress
            tx.write(path, buf.getbuffer())
        stats = [(p, p.stat()) for p in path.parent.glob("*.npz") if _ENTRY_NAME.match(p.name)]
        total = 0
        for p, st in sorted(stats, key=lambda ps: ps[1].st_mtime, reverse=True):
            total += st.st_size
            if total > MAX_BYTES and p != path:  # the entry just written stays
                p.unlink()


def memoized(fn: Callable[..., T], *args: Any, check: Callable[[T], bool] | None = None, **kwargs: Any) -> T:
    """``fn(*args, **kwargs)``, from the disk cache when a :func:`scope` allows it.

    Parameters
    ----------
    fn : callable
        A deterministic function of its arguments (and of rigkit's code) returning an
        array or a dict of arrays (str → ndarray).
    *args, **kwargs
        Its arguments: arrays, numbers, strings, None, and tuples, lists or dicts of those.
    check : callable, optional
        Called on a loaded value; False discards it (recomputed and rewritten).

    Returns
    -------
    numpy.ndarray or dict of str to numpy.ndarray
        What ``fn`` returns (a loaded array is a fresh, writable copy).

    Examples
    --------
    >>> import numpy as np
    >>> memoized(np.cumsum, np.arange(3.0)).tolist()   # no scope: just called
    [0.0, 1.0, 3.0]
    """
    if not _ACTIVE.get():
        return fn(*args, **kwargs)
    name = f"{fn.__module__}.{fn.__qualname__}"
    h = hashlib.sha256(f"{name}\0{code_digest()}\0".encode())
    _feed(h, (args, kwargs))
    key = h.hexdigest()
    safe = re.sub(r"[^\w.]", "", name)  # a file name of the dotted name (no <locals>)
    path = cache_folder() / f"{safe}-{key[:32]}.npz"
    arrays = _load(path, key)
    if arrays is not None:
        value: Any = arrays[_VALUE] if set(arrays) == {_VALUE} else arrays
        if check is None or check(value):
            with contextlib.suppress(OSError):
                os.utime(path)  # used: the last to be dropped
            return value
    value = fn(*args, **kwargs)
    _store(path, key, {_VALUE: value} if isinstance(value, np.ndarray) else value)
    return value
