"""Atomic file writes: a failed write leaves no partial file and never replaces an existing one."""

from __future__ import annotations

import contextlib
import os
import tempfile
from collections.abc import Iterator
from typing import BinaryIO


@contextlib.contextmanager
def atomic_write(path: str | os.PathLike) -> Iterator[BinaryIO]:
    """Open a temporary file beside ``path`` for binary writing; rename it over ``path`` on success.

    The temporary file lives in the destination folder so the final ``os.replace`` is a
    same-filesystem rename (atomic on POSIX and Windows). If the body raises, the
    temporary file is removed and ``path`` is untouched.

    Parameters
    ----------
    path : str or os.PathLike
        The file to write (created or replaced).

    Returns
    -------
    contextlib.AbstractContextManager of BinaryIO
        A context manager yielding the open temporary file.

    Examples
    --------
    >>> import os, tempfile
    >>> from rigkit.atomic import atomic_write
    >>> path = os.path.join(tempfile.mkdtemp(), "out.bin")
    >>> with atomic_write(path) as fh:
    ...     _ = fh.write(b"abc")
    >>> open(path, "rb").read()
    b'abc'
    >>> try:
    ...     with atomic_write(path) as fh:
    ...         _ = fh.write(b"partial")
    ...         raise RuntimeError("failed")
    ... except RuntimeError:
    ...     pass
    >>> open(path, "rb").read(), os.listdir(os.path.dirname(path))
    (b'abc', ['out.bin'])
    """
    path = os.fspath(path)
    folder = os.path.dirname(os.path.abspath(path))
    fd, tmp = tempfile.mkstemp(prefix="." + os.path.basename(path) + ".", suffix=".tmp", dir=folder)
    # mkstemp makes the file owner-only; give it the permissions an ordinary open() would.
    umask = os.umask(0)
    os.umask(umask)
    with contextlib.suppress(OSError):
        os.chmod(tmp, 0o666 & ~umask)
    try:
        with os.fdopen(fd, "wb") as fh:
            yield fh
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise


def write_bytes_atomic(path: str | os.PathLike, data: bytes) -> None:
    """Write ``data`` to ``path`` atomically.

    Parameters
    ----------
    path : str or os.PathLike
        The file to write (created or replaced).
    data : bytes
        Its whole new content.

    Examples
    --------
    >>> import os, tempfile
    >>> from rigkit.atomic import write_bytes_atomic
    >>> path = os.path.join(tempfile.mkdtemp(), "data.bin")
    >>> write_bytes_atomic(path, b"rig")
    >>> open(path, "rb").read()
    b'rig'
    """
    with atomic_write(path) as fh:
        fh.write(data)
