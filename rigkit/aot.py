"""Build the ahead-of-time module of rigkit's kernels (``rigkit compile``), with ``numba.pycc``.

numba's JIT costs a start-up about a second before the first frame: importing numba, its
typing registry, unpickling every cached kernel. A ``numba.pycc`` extension module needs
none of it (it does not import numba), so the kernels :mod:`rigkit.jit` finds in it start
in milliseconds. :func:`build` makes that module:

1. it runs a workload (the caller's: ``rigkit compile`` runs the default rig's frames)
   under numba's JIT, so each kernel's dispatcher records the argument types it is called
   with;
2. it exports every signature Python called an eligible kernel with (:attr:`Kernel.aot_eligible
   <rigkit.jit.Kernel.aot_eligible>`) whose types :func:`rigkit.jit.type_key` models, with
   the JIT's options: ``error_model="numpy"`` and the GIL released, compiled for this CPU;
3. it writes the extension and a JSON manifest (digest, kernel → [type key, symbol]) into
   the cache folder's ``aot`` folder, atomically (:mod:`rigkit.atomic`), the manifest
   last; the module's name carries :func:`rigkit.jit.aot_digest`, so an edited source, an
   upgraded numba or numpy, another Python or CPU never loads it.

``numba.pycc`` is *pending deprecation* in numba (0.57 on; numba 0.68 still ships it). When
it goes, or when no C compiler is installed, :func:`build` raises
:class:`~rigkit.errors.RigkitError` and every kernel keeps the JIT path, which stays the
one that always works. Nothing is lost but start-up time.

Examples
--------
>>> import numpy as np
>>> from rigkit.jit import kernel
>>> from rigkit.aot import signature_key
>>> signature_key((), "doctest")
()
"""

from __future__ import annotations

import contextlib
import json
import os
import shutil
import tempfile
import time
import warnings
from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from rigkit import jit
from rigkit.atomic import transaction
from rigkit.errors import RigkitError

__all__ = ["BuildReport", "build", "exports", "signature_key"]


@dataclass(frozen=True)
class BuildReport:
    """What :func:`build` made.

    Attributes
    ----------
    module : pathlib.Path
        The extension module written.
    kernels : int
        How many kernels it holds.
    functions : int
        How many functions (one per kernel and argument type signature).
    skipped : tuple of str
        ``kernel(types)`` of the signatures it could not hold (they keep the JIT).
    workload_s, compile_s : float
        Seconds running the workload under the JIT, and compiling the module.
    """

    module: Path
    kernels: int
    functions: int
    skipped: tuple[str, ...]
    workload_s: float
    compile_s: float


def signature_key(args: tuple[Any, ...], where: str) -> Any:
    """The :func:`rigkit.jit.type_key` of arguments of these numba types (None when one is not modelled).

    Parameters
    ----------
    args : tuple of numba types
        A dispatcher's signature.
    where : str
        The kernel's name, for the error message.

    Returns
    -------
    tuple or None
        The key, JSON-able (tuples become lists in the manifest).

    Examples
    --------
    >>> from numba import types
    >>> signature_key((types.float64[:, ::1], types.int64), "k")
    (('<f8', 2, 'C', True, True), '<i8')
    >>> signature_key((types.float64[:, ::1], types.int64, types.UniTuple(types.float64, 3)), "k") is None
    True
    """
    keys = tuple(_numba_type_key(t) for t in args)
    return None if None in keys else keys


def _numba_type_key(t: Any) -> Any:
    from numba.core import types
    from numba.np.numpy_support import as_dtype

    if isinstance(t, types.Array):
        if not isinstance(t.dtype, (types.Boolean, types.Integer, types.Float, types.Complex)):
            return None  # records and other dtypes: their dtype.str is not one to one
        return (as_dtype(t.dtype).str, t.ndim, t.layout, t.mutable, t.aligned)
    if isinstance(t, (types.Boolean, types.Integer, types.Float, types.Complex)):
        return as_dtype(t).str
    if isinstance(t, types.NoneType):
        return "none"
    # Tuples are not modelled: a pycc function given a tuple argument reads the arguments
    # after it wrongly (ik.fabrik._put(a, i, (x, y, z)) wrote row 0 whatever i was), so a
    # kernel taking one stays on the JIT. Omitted defaults, lists, literals…: the JIT too.
    return None


def exports(
    called: Mapping[str, set[tuple[Any, ...]]],
) -> tuple[list[tuple[jit.Kernel, str, Any, Any]], list[str]]:
    """Every (kernel, symbol, type key, numba signature) Python called a kernel with, and the skipped.

    Parameters
    ----------
    called : mapping of str to set
        What :func:`rigkit.jit.python_calls` recorded. A signature a kernel was compiled for
        only as the callee of another kernel is not exported: its code is inside its
        caller's, and an entry point would only serve a Python call of a private helper.

    Returns
    -------
    tuple of (list, list of str)
        The exports, and ``kernel(types)`` for each signature called from Python but left
        to the JIT.

    Examples
    --------
    >>> entries, skipped = exports({})
    >>> entries, skipped
    ([], [])
    """
    entries: list[tuple[jit.Kernel, str, Any, Any]] = []
    skipped: list[str] = []
    names = [k.name for k in jit.kernels()]
    for i, k in enumerate(jit.kernels()):
        keys = called.get(k.name, set())
        signatures = k.signatures  # only kernels called under the JIT have any
        if not signatures or not keys or not k.aot_eligible:
            continue
        if names.count(k.name) > 1:
            skipped.extend(f"{k.name}{tuple(s)} (two kernels of that name)" for s in signatures)
            continue
        for j, sig in enumerate(signatures):
            key = signature_key(tuple(sig), k.name)
            if key is None:
                skipped.append(f"{k.name}{tuple(sig)}")
            elif tuple(map(jit.frozen_key, key)) in keys:
                entries.append((k, f"k{i}_{j}", key, k.dispatcher.overloads[sig].signature))
    return entries, skipped


@contextlib.contextmanager
def _jit_options() -> Iterator[None]:
    """Give pycc, which compiles with numba's default flags,: give them the JIT's error model and GIL release.

    ``numba.pycc`` builds its ``Flags`` itself and takes no options; a subclass with
    rigkit's settings as defaults stands in while the module compiles, so the AOT function
    divides by zero as the JIT one does (inf, not an exception) and lets other threads run.
    """
    import numba.pycc.compiler as pycc_compiler

    base = pycc_compiler.Flags

    class RigkitFlags(base):  # type: ignore[misc, valid-type]
        def __init__(self, *args: Any, **kwargs: Any) -> None:
            super().__init__(*args, **kwargs)
            self.error_model = jit.OPTIONS["error_model"]
            self.release_gil = bool(jit.OPTIONS["nogil"])

    pycc_compiler.Flags = RigkitFlags  # type: ignore[misc]
    try:
        yield
    finally:
        pycc_compiler.Flags = base  # type: ignore[misc]


def build(workload: Callable[[], object], folder: Path | None = None, verbose: bool = False) -> BuildReport:
    """Run ``workload`` under the JIT, then compile what its kernels saw into the ahead-of-time module.

    Parameters
    ----------
    workload : callable
        Calls the kernels with the argument types they should start fast for.
    folder : pathlib.Path, optional
        Where to write (default: ``aot`` in the cache folder, where kernels look).
    verbose : bool
        Let numba and the C compiler print their progress.

    Returns
    -------
    BuildReport
        What was written.

    Raises
    ------
    RigkitError
        numba.pycc or a C compiler is missing, or the compiler failed; the folder is unchanged.

    Examples
    --------
    Compiling takes a minute or two (the C compiler builds numba's helpers too), so the
    doctests only check what a build would be named:

    >>> jit.aot_paths()[0].startswith("rigkit_aot_")
    True
    >>> from rigkit.rig import default_rig  # doctest: +SKIP
    >>> report = build(lambda: default_rig(0.25).pose_frame([None] * 6))  # doctest: +SKIP
    >>> report.functions > 0, report.module.parent.name  # doctest: +SKIP
    (True, 'aot')
    """
    with jit.python_calls() as called:  # the workload reaches the dispatchers, which record its signatures
        t0 = time.perf_counter()
        workload()
        t1 = time.perf_counter()
    entries, skipped = exports(called)
    name, ext, manifest_path = jit.aot_paths(folder)
    report = BuildReport(ext, len({k.name for k, *_ in entries}), len(entries), tuple(skipped), t1 - t0, 0.0)
    if not entries:
        return report
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # pycc's pending-deprecation notice: the docs say it
            from numba.pycc import CC
    except ImportError as exc:
        raise RigkitError(f"rigkit compile: numba.pycc is not available ({exc}); kernels keep the JIT") from exc
    tmp = Path(tempfile.mkdtemp(prefix="rigkit-aot-"))
    try:
        cc = CC(name, source_module=__name__)
        cc.output_dir = str(tmp)
        cc.target_cpu = "host"  # the JIT's code for this CPU; the digest names the CPU
        cc.verbose = verbose
        for k, symbol, _, sig in entries:
            cc.export(symbol, sig)(k.py_func)
        with _jit_options():
            try:
                cc.compile()
            except Exception as exc:  # the C toolchain raises its own types (CompileError, LinkError, OSError)
                raise RigkitError(f"rigkit compile: compiling {name} failed: {str(exc).splitlines()[0]}") from exc
        built = tmp / cc.output_file
        manifest: dict[str, Any] = {"digest": jit.aot_digest(), "module": name, "kernels": {}}
        for k, symbol, key, _ in entries:
            manifest["kernels"].setdefault(k.name, []).append([key, symbol])
        ext.parent.mkdir(parents=True, exist_ok=True)
        with transaction() as tx:  # the manifest, which makes the module visible, lands with it
            tx.write(ext, built.read_bytes())
            tx.write(manifest_path, json.dumps(manifest, indent=1).encode())
        _remove_stale(ext.parent, name)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return BuildReport(
        ext, report.kernels, report.functions, report.skipped, report.workload_s, time.perf_counter() - t1
    )


def _remove_stale(folder: Path, keep: str) -> None:
    """Drop modules of other digests (an earlier version's): they can never load again."""
    for path in folder.glob("rigkit_aot_*"):
        if not path.name.startswith(keep + "."):
            with contextlib.suppress(OSError):
                os.unlink(path)
