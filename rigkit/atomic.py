"""Atomic file writes: a failed write leaves no partial file and never replaces an existing one.

- :func:`transaction`: several outputs written to temporaries and committed together, only
  once all of them are complete (one rename each); a failure before the commit removes every
  temporary and leaves every existing file byte-identical.
- :func:`atomic_write` / :func:`write_bytes_atomic`: one file, the same way.
- :func:`signals_clean_up`: in a command-line process, SIGTERM and SIGHUP unwind like SIGINT,
  so the temporaries of an open transaction are removed.
- :func:`remove_stale_temporaries`: the temporaries a killed run left behind (their pid is no
  longer alive); every transaction calls it for each folder it writes into.
- :func:`commit_by`: a deadline past which a transaction no longer commits (it raises
  :class:`DeadlinePassed` and leaves nothing), so a job stopped for its time limit is either
  committed whole before the limit or not at all, whoever kills its process afterwards.

A temporary is ``.<name>.rigkit-<pid>-<random>.tmp`` beside the file ``<name>`` it becomes,
so the final rename never crosses a file system and a stale one names the process that made it.
"""

from __future__ import annotations

import contextlib
import contextvars
import io
import os
import re
import secrets
import signal
import sys
import tempfile
import threading
import time
from collections.abc import Iterator
from types import FrameType
from typing import Any, BinaryIO, cast

__all__ = [
    "TEMP_MARK",
    "DeadlinePassed",
    "Interrupted",
    "Transaction",
    "atomic_write",
    "commit_by",
    "current_transaction",
    "remove_stale_temporaries",
    "signals_clean_up",
    "transaction",
    "write_bytes_atomic",
]

TEMP_MARK = ".rigkit-"
"""What every temporary's name holds, followed by the pid of the process that made it."""

_TEMP_NAME = re.compile(r"^\..*\.rigkit-(\d+)-[A-Za-z0-9_]+\.tmp$")
_SIGNALS = tuple(getattr(signal, name) for name in ("SIGINT", "SIGTERM", "SIGHUP") if hasattr(signal, name))
_CURRENT: contextvars.ContextVar[Transaction | None] = contextvars.ContextVar("rigkit_transaction", default=None)
_DEADLINE: contextvars.ContextVar[float | None] = contextvars.ContextVar("rigkit_commit_deadline", default=None)


class DeadlinePassed(TimeoutError):
    """Raised by a commit after the :func:`commit_by` deadline: the transaction wrote nothing."""


@contextlib.contextmanager
def commit_by(deadline: float | None) -> Iterator[None]:
    """Transactions in the block commit only before ``deadline`` (``time.time()`` seconds; None: any time).

    A batch job's time limit: its process is killed a grace period after the limit, and a
    commit the limit overtook raises :class:`DeadlinePassed` instead of renaming, so a killed
    job never leaves outputs behind nor a late one half of them.

    Examples
    --------
    >>> import os, tempfile, time
    >>> path = os.path.join(tempfile.mkdtemp(), "late.bin")
    >>> with commit_by(time.time() - 1.0):
    ...     try:
    ...         write_bytes_atomic(path, b"x")
    ...     except DeadlinePassed:
    ...         print("not written:", not os.path.exists(path))
    not written: True
    """
    token = _DEADLINE.set(deadline)
    try:
        yield
    finally:
        _DEADLINE.reset(token)


class Interrupted(KeyboardInterrupt):
    """Raised by the handlers of :func:`signals_clean_up` when SIGTERM or SIGHUP arrives.

    A ``KeyboardInterrupt`` subclass, so whatever cleans up after Ctrl-C (``finally``
    blocks, an open :class:`Transaction`) cleans up after it too.

    Parameters
    ----------
    signum : int
        The signal that arrived.

    Examples
    --------
    >>> import signal
    >>> Interrupted(signal.SIGTERM).signum == signal.SIGTERM
    True
    """

    def __init__(self, signum: int):
        super().__init__(f"signal {signum}")
        self.signum = signum


def _write(fd: int, data: bytes | bytearray | memoryview) -> None:
    """The one low-level write of every temporary (a loop over ``os.write``)."""
    view = memoryview(data).cast("B")
    while view:
        view = view[os.write(fd, view) :]


class _Sink(io.RawIOBase):
    """An open temporary: unbuffered, every ``write`` goes through :func:`_write`."""

    def __init__(self, fd: int):
        super().__init__()
        self._fd = fd

    def writable(self) -> bool:
        return True

    def fileno(self) -> int:
        return self._fd

    def write(self, data: Any) -> int:
        _write(self._fd, data)
        return memoryview(data).nbytes

    def close(self) -> None:
        if not self.closed:
            with contextlib.suppress(OSError):
                os.close(self._fd)
        super().close()


@contextlib.contextmanager
def _signals_blocked() -> Iterator[None]:
    """Hold the cleanup signals back (main thread, POSIX) while a name is made or renamed."""
    mask = getattr(signal, "pthread_sigmask", None)
    if mask is None or threading.current_thread() is not threading.main_thread():
        yield
        return
    old = mask(signal.SIG_BLOCK, _SIGNALS)
    try:
        yield
    finally:
        mask(signal.SIG_SETMASK, old)


def _pid_alive(pid: int) -> bool:
    if pid <= 0:
        return True  # not a pid we made: leave the file alone
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except (PermissionError, OSError):
        return True  # someone else's live process (or we cannot tell)
    return True


def remove_stale_temporaries(folder: str | os.PathLike) -> list[str]:
    """Remove the temporaries in ``folder`` left by runs whose process is no longer alive.

    Only names of the form ``.<name>.rigkit-<pid>-<random>.tmp`` are considered, and only
    when ``<pid>`` is not this process and no process with that pid exists.

    Parameters
    ----------
    folder : str or os.PathLike
        The folder to clean (a missing or unreadable folder is left alone).

    Returns
    -------
    list of str
        The names removed.

    Examples
    --------
    >>> import os, tempfile
    >>> folder = tempfile.mkdtemp()
    >>> dead = os.path.join(folder, ".take.glb.rigkit-999999999-abc.tmp")
    >>> open(dead, "wb").close()
    >>> remove_stale_temporaries(folder), os.listdir(folder)
    (['.take.glb.rigkit-999999999-abc.tmp'], [])
    """
    removed: list[str] = []
    try:
        names = os.listdir(folder)
    except OSError:
        return removed
    for name in names:
        m = _TEMP_NAME.match(name)
        if m is None or int(m.group(1)) == os.getpid() or _pid_alive(int(m.group(1))):
            continue
        with contextlib.suppress(OSError):
            os.unlink(os.path.join(folder, name))
            removed.append(name)
    return removed


class Transaction:
    """Outputs written to temporaries, committed together by :meth:`commit`.

    Use it through :func:`transaction`, which commits on success and calls :meth:`abort`
    on any exception (an interrupt included).

    Examples
    --------
    >>> import os, tempfile
    >>> folder = tempfile.mkdtemp()
    >>> tx = Transaction()
    >>> tx.write(os.path.join(folder, "a.bin"), b"a")
    >>> os.listdir(folder) != ["a.bin"]  # only a temporary so far
    True
    >>> tx.commit()
    >>> os.listdir(folder)
    ['a.bin']
    """

    def __init__(self) -> None:
        self._temps: dict[str, str] = {}  # destination (absolute) -> its temporary
        self._folders: set[str] = set()
        self._done = False

    @property
    def paths(self) -> list[str]:
        """The destinations registered so far, in commit order (``.gltf`` files last).

        Examples
        --------
        >>> import os, tempfile
        >>> folder = tempfile.mkdtemp()
        >>> tx = Transaction()
        >>> for name in ("take.gltf", "take.bin"):
        ...     _ = tx.path_for(os.path.join(folder, name))
        >>> [os.path.basename(p) for p in tx.paths]
        ['take.bin', 'take.gltf']
        >>> tx.abort()
        """
        return sorted(self._temps, key=lambda p: p.lower().endswith(".gltf"))

    def path_for(self, path: str | os.PathLike) -> str:
        """A new empty temporary beside ``path`` that becomes ``path`` at the commit.

        For writers that need a file name; the temporary's permissions follow the umask,
        as an ordinary ``open`` would make them.

        Parameters
        ----------
        path : str or os.PathLike
            The destination; each may be registered once per transaction.

        Returns
        -------
        str
            The temporary's path.

        Raises
        ------
        ValueError
            When ``path`` is already part of the transaction, or it has ended.

        Examples
        --------
        >>> import os, tempfile
        >>> out = os.path.join(tempfile.mkdtemp(), "frames.txt")
        >>> with transaction() as tx:
        ...     with open(tx.path_for(out), "w") as fh:
        ...         _ = fh.write("12 frames")
        >>> open(out).read()
        '12 frames'
        """
        if self._done:
            raise ValueError("the transaction has already ended")
        dest = os.path.abspath(os.fspath(path))
        if dest in self._temps:
            raise ValueError(f"{os.fspath(path)} is written twice in one transaction")
        folder = os.path.dirname(dest)
        if folder not in self._folders:
            remove_stale_temporaries(folder)
            self._folders.add(folder)
        prefix = "." + os.path.basename(dest) + f"{TEMP_MARK}{os.getpid()}-"
        with _signals_blocked():
            fd, tmp = tempfile.mkstemp(prefix=prefix, suffix=".tmp", dir=folder)
            self._temps[dest] = tmp
        os.close(fd)
        umask = os.umask(0)
        os.umask(umask)
        with contextlib.suppress(OSError):
            os.chmod(tmp, 0o666 & ~umask)
        return tmp

    @contextlib.contextmanager
    def open(self, path: str | os.PathLike) -> Iterator[BinaryIO]:
        """Open a temporary for ``path`` for binary writing (flushed to disk on success).

        Parameters
        ----------
        path : str or os.PathLike
            The destination.

        Returns
        -------
        contextlib.AbstractContextManager of BinaryIO
            A context manager yielding the open temporary (unbuffered).

        Examples
        --------
        >>> import os, tempfile
        >>> out = os.path.join(tempfile.mkdtemp(), "out.bin")
        >>> with transaction() as tx, tx.open(out) as fh:
        ...     fh.writelines([b"ab", b"c"])
        >>> open(out, "rb").read()
        b'abc'
        """
        tmp = self.path_for(path)
        with _Sink(os.open(tmp, os.O_WRONLY | getattr(os, "O_BINARY", 0))) as fh:
            yield cast(BinaryIO, fh)
            os.fsync(fh.fileno())

    def write(self, path: str | os.PathLike, data: bytes | bytearray | memoryview) -> None:
        """Write all of ``data`` to a temporary that becomes ``path`` at the commit.

        Parameters
        ----------
        path : str or os.PathLike
            The destination.
        data : bytes-like
            Its whole new content.

        Examples
        --------
        >>> import os, tempfile
        >>> out = os.path.join(tempfile.mkdtemp(), "out.bin")
        >>> with transaction() as tx:
        ...     tx.write(out, b"rig")
        >>> open(out, "rb").read()
        b'rig'
        """
        with self.open(path) as fh:
            fh.write(data)

    def commit(self) -> None:
        """Rename every temporary over its destination (``.gltf`` JSON last), signals held back.

        Should a rename fail part way (a file system error), the files already renamed are
        put back: each existing destination is first hard-linked to a backup temporary,
        where the file system allows hard links.

        Examples
        --------
        >>> Transaction().commit()  # nothing registered: nothing to do
        """
        if self._done:
            raise ValueError("the transaction has already ended")
        deadline = _DEADLINE.get()
        if deadline is not None and time.time() > deadline:
            raise DeadlinePassed(f"the time limit passed before {len(self.paths)} output(s) were committed")
        with _signals_blocked():
            self._done = True
            backups: dict[str, str | None] = {}  # destination -> its backup (None: it did not exist)
            try:
                for dest in self.paths:
                    backups[dest] = self._backup(dest)
                done = []
                try:
                    for dest in self.paths:
                        os.replace(self._temps[dest], dest)
                        del self._temps[dest]
                        done.append(dest)
                except BaseException:
                    for dest in reversed(done):
                        self._restore(dest, backups[dest])
                    raise
            finally:
                for backup in backups.values():
                    if backup:
                        with contextlib.suppress(OSError):
                            os.unlink(backup)
                self._remove_temporaries()
        for folder in self._folders:
            _fsync_folder(folder)

    @staticmethod
    def _backup(dest: str) -> str | None:
        if not os.path.lexists(dest):
            return None
        folder, name = os.path.split(dest)
        backup = os.path.join(folder, f".{name}{TEMP_MARK}{os.getpid()}-{secrets.token_hex(4)}.tmp")
        try:
            os.link(dest, backup, follow_symlinks=False)
        except OSError:
            return "" if os.path.lexists(dest) else None  # no hard links here: no rollback for it
        return backup

    @staticmethod
    def _restore(dest: str, backup: str | None) -> None:
        with contextlib.suppress(OSError):
            if backup is None:
                os.unlink(dest)
            elif backup:
                os.replace(backup, dest)

    def abort(self) -> None:
        """Remove every temporary; the destinations stay as they were.

        Examples
        --------
        >>> import os, tempfile
        >>> folder = tempfile.mkdtemp()
        >>> tx = Transaction()
        >>> tx.write(os.path.join(folder, "a.bin"), b"a")
        >>> tx.abort()
        >>> os.listdir(folder)
        []
        """
        with _signals_blocked():
            self._done = True
            self._remove_temporaries()

    def _remove_temporaries(self) -> None:
        for tmp in self._temps.values():
            with contextlib.suppress(OSError):
                os.unlink(tmp)
        self._temps.clear()


def _fsync_folder(folder: str) -> None:
    if not hasattr(os, "O_DIRECTORY"):
        return
    with contextlib.suppress(OSError):
        fd = os.open(folder, os.O_RDONLY | os.O_DIRECTORY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)


def current_transaction() -> Transaction | None:
    """The innermost open :func:`transaction` of this thread (or task), else None.

    Writers such as :func:`rigkit.gltf.container.write_gltf` join it, so that a command
    commits all of its outputs at once.

    Examples
    --------
    >>> current_transaction() is None
    True
    >>> with transaction() as tx:
    ...     current_transaction() is tx
    True
    """
    return _CURRENT.get()


@contextlib.contextmanager
def transaction() -> Iterator[Transaction]:
    """Open a :class:`Transaction`: commit it when the body succeeds, abort it when it raises.

    While it is open it is :func:`current_transaction`, so writers called in the body add
    their files to it instead of committing each on its own.

    Returns
    -------
    contextlib.AbstractContextManager of Transaction
        A context manager yielding the transaction.

    Examples
    --------
    >>> import os, tempfile
    >>> folder = tempfile.mkdtemp()
    >>> a, b = os.path.join(folder, "a.bin"), os.path.join(folder, "b.bin")
    >>> write_bytes_atomic(a, b"old")
    >>> try:
    ...     with transaction() as tx:
    ...         tx.write(a, b"new")
    ...         raise OSError("disk full")  # before b is written
    ... except OSError:
    ...     pass
    >>> open(a, "rb").read(), sorted(os.listdir(folder))
    (b'old', ['a.bin'])
    >>> with transaction() as tx:
    ...     tx.write(a, b"new")
    ...     tx.write(b, b"too")
    >>> open(a, "rb").read(), sorted(os.listdir(folder))
    (b'new', ['a.bin', 'b.bin'])
    """
    tx = Transaction()
    token = _CURRENT.set(tx)
    try:
        try:
            yield tx
        finally:
            _CURRENT.reset(token)
    except BaseException:
        tx.abort()
        raise
    try:
        tx.commit()
    except DeadlinePassed:
        tx.abort()
        raise


@contextlib.contextmanager
def signals_clean_up() -> Iterator[None]:
    """Make SIGTERM and SIGHUP raise :class:`Interrupted` in the body, then restore the handlers.

    For the command-line process only (a library must not take over signals): the body
    unwinds as after Ctrl-C, so open transactions remove their temporaries; then the
    previous handlers are restored and the signal is delivered again, so the process ends
    the way it would have (killed by SIGTERM, exit status 143 in a shell). A second signal
    while unwinding is held until then. Outside the main thread it does nothing.

    Returns
    -------
    contextlib.AbstractContextManager of None
        A context manager.

    Examples
    --------
    >>> import signal
    >>> before = signal.getsignal(signal.SIGTERM)
    >>> with signals_clean_up():
    ...     signal.getsignal(signal.SIGTERM) is before
    False
    >>> signal.getsignal(signal.SIGTERM) is before
    True
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    caught: list[int] = []

    def handler(signum: int, frame: FrameType | None) -> None:
        if not caught:
            caught.append(signum)
            raise Interrupted(signum)

    names = [s for s in _SIGNALS if s != getattr(signal, "SIGINT", None)]
    previous = {s: signal.signal(s, handler) for s in names}
    try:
        yield
    except Interrupted as exc:
        if exc.signum not in previous:
            raise
    finally:
        for s, h in previous.items():
            signal.signal(s, h)
    if caught:
        sys.stderr.flush()
        os.kill(os.getpid(), caught[0])
        raise Interrupted(caught[0])  # the restored handler did not end the process


@contextlib.contextmanager
def atomic_write(path: str | os.PathLike) -> Iterator[BinaryIO]:
    """Open a temporary file beside ``path`` for binary writing; rename it over ``path`` on success.

    The temporary file lives in the destination folder so the final ``os.replace`` is a
    same-filesystem rename (atomic on POSIX and Windows). If the body raises, the
    temporary file is removed and ``path`` is untouched. Inside an open
    :func:`transaction` the file joins it and is renamed at its commit instead.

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
    tx = current_transaction()
    if tx is not None:
        with tx.open(path) as fh:
            yield fh
        return
    with transaction() as tx, tx.open(path) as fh:
        yield fh


def write_bytes_atomic(path: str | os.PathLike, data: bytes) -> None:
    """Write ``data`` to ``path`` atomically (joining the open :func:`transaction`, if any).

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
