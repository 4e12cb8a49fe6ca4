"""The one way rigkit compiles its per-frame kernels: ahead of time when built, else numba, cached on disk.

Every compiled kernel in ``rigkit``, ``ik`` and ``skins`` is declared with :func:`kernel`,
which returns a lazy :class:`Kernel`: importing a module of kernels imports no numba. At
its first call a kernel resolves its machine code:

- from the ahead-of-time module that :mod:`rigkit.aot` builds (``rigkit compile``) in
  rigkit's cache folder, when that module exists, its digest (:func:`aot_digest`) matches
  this install and the arguments' exact types (:func:`type_key`) are among those it was
  compiled for; no numba is imported then, and a start-up costs milliseconds per kernel
  instead of numba's import, its typing registry and the unpickling of its cache;
- else from numba's dispatcher (imported then), which loads its own on-disk cache or
  compiles. This is the path that always works: any argument type, kwargs, a missing,
  stale or disabled (``RIGKIT_AOT=0``) module.

Both paths compile the same Python function with the same options:

- ``cache=True``: a kernel is compiled once per install (numba keeps the machine code
  beside the module, or in the user's cache folder when that is not writable) and loaded
  from disk at later starts, never recompiled inside an interactive frame;
- ``nogil=True``: kernels release the GIL, so a background export does not stall the
  preview's thread;
- ``error_model="numpy"``: division by zero gives inf/nan as numpy does (the callers
  check their inputs and outputs) instead of raising from inside the loop;
- no ``fastmath``: results are IEEE float64, bit-reproducible across runs, so the
  tests' exactness checks (rest pose exact, seams closed to 1e-9) hold for compiled code.

Calling a kernel is :func:`kernel`'s only contract; ``.py_func`` (the Python function) and
``.dispatcher`` (numba's dispatcher, imported and created on access) are there for tests
and for numba: a kernel called from another kernel's compiled code is typed as its
dispatcher (:func:`register_with_numba`).

Compiled kernels are serial: the frame time does not depend on what else the machine runs
(no thread pool, no BLAS inside a kernel). Work that does call BLAS (the exports' matrix
products) runs under :class:`serial_blas`, for the same reason: a multithreaded BLAS waits
for its slowest thread, so with another process busy on the second core a product takes
several times as long as on one thread.

Examples
--------
>>> import numpy as np
>>> from rigkit.jit import kernel
>>> @kernel
... def total(a):
...     s = 0.0
...     for x in a:
...         s += x
...     return s
>>> float(total(np.arange(4.0)))
6.0
"""

from __future__ import annotations

import functools
import hashlib
import importlib.machinery
import importlib.util
import json
import os
import platform
import sys
import threading
from collections.abc import Callable, Iterator, Mapping
from contextlib import ContextDecorator, contextmanager
from pathlib import Path
from typing import Any, TypeVar, cast

import numpy as np
from threadpoolctl import threadpool_limits

from rigkit import cache

__all__ = [
    "OPTIONS",
    "Kernel",
    "aot_digest",
    "aot_enabled",
    "aot_paths",
    "arguments_key",
    "frozen_key",
    "kernel",
    "kernels",
    "prefer_jit",
    "python_calls",
    "register_with_numba",
    "serial_blas",
    "type_key",
]

F = TypeVar("F", bound=Callable[..., Any])

OPTIONS: dict[str, Any] = {"cache": True, "nogil": True, "error_model": "numpy"}

#: the packages whose kernels the ahead-of-time module may hold (their source keys it)
AOT_PACKAGES = ("rigkit", "ik", "skins")
_OFF = {"0", "off", "no", "false"}

# ndarray.flags.num bits (numpy's NPY_ARRAY_* constants, stable since numpy 1.0)
_ALIGNED, _WRITEABLE = 0x100, 0x400
# numba's layout by the two low bits, C- and F-contiguous: C first (a contiguous vector is
# both), else F, else A
_LAYOUT = ("A", "C", "F", "C")

_REGISTRY: list[Kernel] = []
_REGISTRY_LOCK = threading.Lock()
_AOT_LOCK = threading.Lock()
_aot_loaded: dict[str, dict[Any, Callable[..., Any]]] | None = None
_jit_only = False
# while python_calls() records: kernel name -> the argument keys Python called it with
_recorded: dict[str, set[tuple[Any, ...]]] | None = None


def type_key(value: Any) -> Any:
    """A hashable key of the numba type ``value`` would have, or None when rigkit does not model it.

    Two values with equal keys get the same numba type (``numba.typeof``), so machine code
    compiled for one is safe for the other: an ahead-of-time function does not check its
    arguments, and a float32, Fortran-ordered, strided or read-only array where it was
    compiled for a writable C-contiguous float64 one would crash the process.

    - arrays: ``(dtype, ndim, layout, writeable, aligned)``, the layout being ``C``, ``F``
      or ``A`` as numba assigns it (C first: a contiguous vector is both); the dtype object
      compares and hashes by kind, size and byte order, as numba types it;
    - scalars: their dtype's ``str`` (a Python float is ``<f8``, an int ``<i8`` when it fits,
      a bool ``|b1``): numba gives a Python float and a ``numpy.float64`` the same type;
    - tuples: ``("T", *keys)``; None: ``"none"``; anything else (an ndarray subclass, a
      list, a string, an int beyond 64 bits): None.

    Examples
    --------
    >>> import numpy as np
    >>> type_key(np.zeros((2, 3)))
    (dtype('float64'), 2, 'C', True, True)
    >>> type_key(np.zeros((2, 3))[:, ::2])[2], type_key(np.zeros((3, 2)).T)[2]
    ('A', 'F')
    >>> type_key(1.0) == type_key(np.float64(2.0)), type_key(1), type_key((True, None))
    (True, '<i8', ('T', '|b1', 'none'))
    """
    return arguments_key((value,))[0]


def arguments_key(args: tuple[Any, ...]) -> tuple[Any, ...]:
    """The :func:`type_key` of each argument: what a kernel call looks up in the AOT module.

    An array's key is computed inline (a kernel call checks every argument, and a frame
    makes dozens of calls): ``flags.num`` and the dtype object are the cheapest reads.

    Examples
    --------
    >>> import numpy as np
    >>> arguments_key((np.zeros(3), 2.0))
    ((dtype('float64'), 1, 'C', True, True), '<f8')
    """
    return tuple(
        [
            (a.dtype, a.ndim, _LAYOUT[(num := a.flags.num) & 3], num & _WRITEABLE != 0, num & _ALIGNED != 0)
            if type(a) is np.ndarray
            else _other_key(a)
            for a in args
        ]
    )


def _other_key(value: Any) -> Any:
    """:func:`type_key` of anything but an ndarray."""
    t = type(value)
    if t is float:
        return "<f8"
    if t is bool:
        return "|b1"
    if t is int:
        # numba types an int of 64 bits or more as uint64 or refuses it
        return "<i8" if -(1 << 63) < value < (1 << 63) else None
    if t is tuple:
        keys = arguments_key(value)
        return None if None in keys else ("T", *keys)
    if value is None:
        return "none"
    if isinstance(value, np.generic) and value.dtype.kind in "biufc":
        return value.dtype.str
    if t is complex:
        return "<c16"
    return None


def aot_enabled() -> bool:
    """Whether kernels may use the ahead-of-time module (``RIGKIT_AOT`` and the cache allow it).

    ``RIGKIT_AOT=0`` (or ``off``, ``no``, ``false``) and ``RIGKIT_CACHE=0`` turn it off, as
    does :func:`prefer_jit`.

    Examples
    --------
    >>> import os
    >>> saved, os.environ["RIGKIT_AOT"] = os.environ.get("RIGKIT_AOT"), "off"
    >>> aot_enabled()
    False
    >>> _ = os.environ.pop("RIGKIT_AOT") if saved is None else os.environ.update(RIGKIT_AOT=saved)
    """
    if _jit_only or not cache.allowed():
        return False
    return os.environ.get("RIGKIT_AOT", "").strip().lower() not in _OFF


def _cpu_identity() -> str:
    """The CPU model and its instruction-set flags: the module is compiled for this CPU."""
    if sys.platform.startswith("linux"):
        try:
            with open("/proc/cpuinfo", encoding="utf-8", errors="replace") as f:
                lines = []
                for line in f:  # the first processor's block is enough
                    if not line.strip():
                        break
                    if line.startswith(("vendor_id", "model name", "flags", "Features", "CPU part")):
                        lines.append(line.strip())
            return "\n".join(lines)
        except OSError:
            pass
    return platform.machine()


def _package_version_file(name: str) -> bytes:
    """The bytes of a package's ``_version.py`` (found without importing the package)."""
    try:
        spec = importlib.util.find_spec(name)
    except (ImportError, ValueError):
        return b""
    if spec is None or not spec.submodule_search_locations:
        return b""
    path = Path(next(iter(spec.submodule_search_locations))) / "_version.py"
    try:
        return path.read_bytes()
    except OSError:
        return b""


@functools.lru_cache(maxsize=1)
def aot_digest() -> str:
    """SHA-256 (hex) of everything the ahead-of-time machine code depends on.

    The source of ``rigkit``, ``ik`` and ``skins`` and rigkit's version
    (:func:`rigkit.cache.code_digest`: an edited file of an editable install changes it),
    the numba, llvmlite, numpy and Python versions, the platform and the CPU. A module built
    under another digest is never loaded.

    Examples
    --------
    >>> len(aot_digest())
    64
    """
    h = hashlib.sha256(cache.code_digest().encode())
    for part in (
        _package_version_file("numba"),
        _package_version_file("llvmlite"),
        np.__version__.encode(),
        sys.version.encode(),
        sys.implementation.cache_tag.encode(),
        sys.platform.encode(),
        platform.machine().encode(),
        _cpu_identity().encode(),
        repr(sorted(OPTIONS.items())).encode(),
    ):
        h.update(len(part).to_bytes(8, "little") + part)
    return h.hexdigest()


def aot_paths(folder: Path | None = None) -> tuple[str, Path, Path]:
    """The ahead-of-time module's name, extension file and manifest for this install's digest.

    Parameters
    ----------
    folder : pathlib.Path, optional
        The folder (default: ``aot`` in :func:`rigkit.cache.cache_folder`).

    Returns
    -------
    tuple of (str, pathlib.Path, pathlib.Path)
        The module name (it carries the digest, so a stale file is never even found), the
        extension module's path and the JSON manifest's path.

    Examples
    --------
    >>> name, ext, manifest = aot_paths(Path("/tmp/x"))
    >>> name.startswith("rigkit_aot_"), manifest.name == name + ".json"
    (True, True)
    """
    folder = cache.cache_folder() / "aot" if folder is None else folder
    name = f"rigkit_aot_{aot_digest()[:24]}"
    suffix = importlib.machinery.EXTENSION_SUFFIXES[0]
    return name, folder / (name + suffix), folder / (name + ".json")


def frozen_key(key: Any) -> Any:
    """An argument key as the AOT manifest writes it (lists, dtypes as ``str``), as :func:`type_key` returns it.

    Examples
    --------
    >>> import numpy as np
    >>> frozen_key(["<f8", 2, "C", True, True]) == type_key(np.zeros((2, 2)))
    True
    >>> frozen_key("<i8") == type_key(3)
    True
    """
    if not isinstance(key, (list, tuple)):
        return key
    if key and key[0] == "T":
        return ("T", *(frozen_key(k) for k in key[1:]))
    dtype, ndim, layout, writeable, aligned = key  # an array
    return (np.dtype(dtype), int(ndim), str(layout), bool(writeable), bool(aligned))


def _load_aot() -> dict[str, dict[Any, Callable[..., Any]]]:
    """Kernel name → {type key of its arguments: AOT function}; empty when there is no current module."""
    name, ext, manifest_path = aot_paths()
    try:
        manifest = json.loads(manifest_path.read_text(encoding="utf-8"))
        if manifest.get("digest") != aot_digest() or manifest.get("module") != name or not ext.is_file():
            return {}
        spec = importlib.util.spec_from_file_location(name, ext)
        if spec is None or spec.loader is None:
            return {}
        module = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(module)
        table: dict[str, dict[Any, Callable[..., Any]]] = {}
        for kernel_name, entries in manifest["kernels"].items():
            table[kernel_name] = {tuple(map(frozen_key, key)): getattr(module, symbol) for key, symbol in entries}
        return table
    except (OSError, ValueError, ImportError, KeyError, TypeError, AttributeError):
        return {}  # missing, unreadable or foreign: every kernel takes the JIT path


def _aot_table() -> Mapping[str, dict[Any, Callable[..., Any]]]:
    global _aot_loaded
    if not aot_enabled():
        return {}
    with _AOT_LOCK:
        if _aot_loaded is None:
            _aot_loaded = _load_aot()
        return _aot_loaded


_registered = False


def register_with_numba() -> None:
    """Teach numba the type of a :class:`Kernel` (its dispatcher's), once per process.

    A kernel that calls another one reads it as a global of its function; numba types that
    global like the dispatcher behind it, so nested calls compile as before, in the JIT and
    in the ahead-of-time build. :attr:`Kernel.dispatcher` calls this before it imports any
    compiled code.

    Examples
    --------
    >>> register_with_numba()
    >>> register_with_numba()   # idempotent
    """
    global _registered
    with _REGISTRY_LOCK:
        if _registered:
            return
        from numba.core import types
        from numba.extending import typeof_impl

        @typeof_impl.register(Kernel)
        def _typeof_kernel(value: Kernel, c: Any) -> Any:
            return types.Dispatcher(value.dispatcher)

        _registered = True


class Kernel:
    """A compiled kernel, resolved lazily: the ahead-of-time function for the arguments' types, else numba's.

    Made by :func:`kernel`; called like the function it wraps (positional arguments; kwargs
    go to numba's dispatcher).

    Attributes
    ----------
    py_func : callable
        The Python function.
    name : str
        ``module.qualname``: the kernel's name in the ahead-of-time module.

    Examples
    --------
    >>> import numpy as np
    >>> @kernel
    ... def twice(a):
    ...     return 2.0 * a
    >>> isinstance(twice, Kernel), twice.py_func(1.5), twice(np.ones(2)).tolist()
    (True, 3.0, [2.0, 2.0])
    """

    def __init__(self, fn: Callable[..., Any], options: Mapping[str, Any]) -> None:
        functools.update_wrapper(self, fn)
        self.py_func = fn
        self.name = f"{fn.__module__}.{fn.__qualname__}"
        self._options = dict(options)
        self._dispatcher: Any = None
        self._aot: dict[Any, Callable[..., Any]] | None = None  # None: not resolved yet
        self._direct: Any = None  # the dispatcher, once resolved to no AOT entry: called at once
        self._lock = threading.Lock()

    @property
    def dispatcher(self) -> Any:
        """The numba dispatcher of :attr:`py_func` (numba is imported, and the dispatcher made, on first access)."""
        if self._dispatcher is None:
            register_with_numba()
            import numba

            with self._lock:
                if self._dispatcher is None:
                    self._dispatcher = numba.njit(**self._options)(self.py_func)
        return self._dispatcher

    @property
    def signatures(self) -> list[Any]:
        """The argument types numba compiled (or loaded) this kernel for in this process; none before a JIT call.

        Unlike :attr:`dispatcher`, reading it imports nothing.
        """
        return [] if self._dispatcher is None else list(self._dispatcher.signatures)

    @property
    def aot_eligible(self) -> bool:
        """Whether the ahead-of-time module may hold this kernel.

        Its module must be one of :data:`AOT_PACKAGES` (whose source keys the module) and
        have a source file, and the function must be a module-level one without closure
        (the name then says which function it is).
        """
        fn = self.py_func
        return (
            fn.__module__.split(".")[0] in AOT_PACKAGES
            and "<locals>" not in fn.__qualname__
            and not fn.__code__.co_freevars
            and os.path.isfile(fn.__code__.co_filename)
        )

    def _resolve(self) -> dict[Any, Callable[..., Any]]:
        table = _aot_table().get(self.name, {}) if self.aot_eligible else {}
        if not table and _recorded is None:
            self._direct = self.dispatcher  # no AOT entry: skip the type guard from now on
        self._aot = table
        return table

    def __call__(self, *args: Any, **kwargs: Any) -> Any:
        """The kernel's result: the AOT function on an exact type match, else the dispatcher's."""
        direct = self._direct
        if direct is not None:
            return direct(*args, **kwargs)
        table = self._aot
        if table is None:
            table = self._resolve()
        if table and not kwargs:
            fn = table.get(arguments_key(args))
            if fn is not None:
                return fn(*args)
        recorded = _recorded
        if recorded is not None and not kwargs:
            recorded.setdefault(self.name, set()).add(arguments_key(args))
        return self.dispatcher(*args, **kwargs)

    def __reduce__(self) -> str:
        # pickled by reference, as functions are: a worker imports the module and finds it
        return self.py_func.__qualname__

    def __repr__(self) -> str:
        return f"<rigkit kernel {self.name}>"


def kernels() -> list[Kernel]:
    """Every kernel made in this process so far, in order of definition.

    Examples
    --------
    >>> all(isinstance(k, Kernel) for k in kernels())
    True
    """
    with _REGISTRY_LOCK:
        return list(_REGISTRY)


def prefer_jit(enabled: bool = True) -> bool:
    """Make every kernel of this process use numba's dispatcher (the AOT build's workload runs so).

    Parameters
    ----------
    enabled : bool
        True: the JIT from now on; False: back to the AOT module where it applies (each
        kernel resolves again at its next call).

    Returns
    -------
    bool
        The previous setting.

    Examples
    --------
    >>> import numpy as np
    >>> @kernel
    ... def inc(a):
    ...     return a + 1.0
    >>> before = prefer_jit()
    >>> float(inc(np.float64(1.0)))
    2.0
    >>> prefer_jit(before)
    True
    """
    global _jit_only
    previous, _jit_only = _jit_only, bool(enabled)
    for k in kernels():
        k._aot = k._direct = None  # resolved again at the next call
    return previous


@contextmanager
def python_calls() -> Iterator[Mapping[str, set[tuple[Any, ...]]]]:
    """Run the block on numba's JIT and record the argument types Python calls each kernel with.

    Calls made from compiled code (a kernel calling a kernel) are not Python calls: they
    are compiled into their caller, so the ahead-of-time module needs no entry point for
    them (:func:`rigkit.aot.build` exports only what this records).

    Yields
    ------
    Mapping of str to set
        Kernel name → the :func:`arguments_key` of each call from Python, filled while the
        block runs.

    Examples
    --------
    >>> import numpy as np
    >>> @kernel
    ... def half(x):
    ...     return 0.5 * x
    >>> @kernel
    ... def halves(a):
    ...     return half(a[0]) + half(a[1])
    >>> with python_calls() as calls:
    ...     _ = halves(np.ones(2))
    >>> sorted(name.rsplit(".", 1)[-1] for name in calls)
    ['halves']
    """
    global _recorded
    previous = prefer_jit()
    outer, _recorded = _recorded, {}
    calls = _recorded
    for k in kernels():
        k._aot = k._direct = None  # through the recording branch of __call__
    try:
        yield calls
    finally:
        _recorded = outer
        prefer_jit(previous)


def kernel(fn: F) -> F:
    """Declare ``fn`` a compiled kernel (nopython mode, rigkit's :data:`OPTIONS`), compiled lazily.

    Parameters
    ----------
    fn : callable
        A function numba can compile in nopython mode (numpy arrays and scalars in and out).

    Returns
    -------
    callable
        A :class:`Kernel`: at its first call it takes the ahead-of-time module's function
        for the arguments' types when there is one, else numba's dispatcher, which compiles
        on its first call for each argument type signature or loads the cached machine code.
        A function with no source file (typed at a prompt or in a doctest) is compiled for
        the process only.

    Examples
    --------
    >>> import numpy as np
    >>> @kernel
    ... def scale(a, s):
    ...     out = np.empty_like(a)
    ...     for i in range(a.shape[0]):
    ...         out[i] = a[i] * s
    ...     return out
    >>> scale(np.ones(3), 2.0).tolist()
    [2.0, 2.0, 2.0]
    """
    options = dict(OPTIONS)
    # A function typed at a prompt or in a doctest has no source file to key a cache on;
    # it is compiled for this process only.
    options["cache"] = os.path.isfile(fn.__code__.co_filename)
    k = Kernel(fn, options)
    with _REGISTRY_LOCK:
        _REGISTRY.append(k)
    return cast(F, k)


class serial_blas(ContextDecorator):  # lower case: it is used like a function
    """BLAS (OpenBLAS, MKL, …) at one thread inside the block or decorated function.

    The libraries' previous thread counts come back when the last block still open exits
    (blocks may nest or overlap in several threads, as a preview exporting in the
    background does). The limit is process-wide while it holds: BLAS has no per-thread
    setting.

    Examples
    --------
    >>> import numpy as np
    >>> with serial_blas():
    ...     float((np.ones((2, 3)) @ np.ones((3, 2)))[0, 0])
    3.0
    >>> @serial_blas()
    ... def gram(a):
    ...     return a @ a.T
    >>> gram(np.eye(2)).tolist()
    [[1.0, 0.0], [0.0, 1.0]]
    """

    _lock = threading.Lock()
    _open = 0  # blocks inside the limit, in every thread
    _limits: Any = None  # the limiter of the outermost block

    def __enter__(self) -> serial_blas:
        cls = type(self)
        with cls._lock:
            if cls._open == 0:
                cls._limits = threadpool_limits(limits=1, user_api="blas")
            cls._open += 1
        return self

    def __exit__(self, *exc: object) -> None:
        cls = type(self)
        with cls._lock:
            cls._open -= 1
            if cls._open == 0:
                cls._limits.restore_original_limits()
                cls._limits = None
