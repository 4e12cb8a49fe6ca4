"""The one way rigkit compiles its per-frame kernels: numba, cached on disk.

Every compiled kernel in ``rigkit``, ``ik`` and ``skins`` is declared with :func:`kernel`,
so they share one set of options:

- ``cache=True``: a kernel is compiled once per install (numba keeps the machine code
  beside the module, or in the user's cache folder when that is not writable) and loaded
  from disk at later starts, never recompiled inside an interactive frame;
- ``nogil=True``: kernels release the GIL, so a background export does not stall the
  preview's thread;
- ``error_model="numpy"``: division by zero gives inf/nan as numpy does (the callers
  check their inputs and outputs) instead of raising from inside the loop;
- no ``fastmath``: results are IEEE float64, bit-reproducible across runs, so the
  tests' exactness checks (rest pose exact, seams closed to 1e-9) hold for compiled code.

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

import os
import threading
from collections.abc import Callable
from contextlib import ContextDecorator
from typing import Any, TypeVar

import numba
from threadpoolctl import threadpool_limits

F = TypeVar("F", bound=Callable[..., Any])

OPTIONS: dict[str, Any] = {"cache": True, "nogil": True, "error_model": "numpy"}


def kernel(fn: F) -> F:
    """Compile ``fn`` with numba in nopython mode with rigkit's :data:`OPTIONS`.

    Parameters
    ----------
    fn : callable
        A function numba can compile in nopython mode (numpy arrays and scalars in and out).

    Returns
    -------
    callable
        The compiled dispatcher; it compiles on its first call for each argument type
        signature, or loads the cached machine code. A function with no source file (typed
        at a prompt or in a doctest) is compiled for the process only.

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
    return numba.njit(**options)(fn)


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
