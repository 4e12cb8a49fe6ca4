"""A local pool of worker processes that stops jobs over time and survives dying workers.

:class:`WorkerPool` wraps :class:`concurrent.futures.ProcessPoolExecutor` (forkserver, else
spawn: a forked copy of a process that holds threads or a GL context is not safe). Each worker
reports the job it starts, so the pool knows which process runs what:

- a job running longer than ``timeout`` seconds commits no output after that (its
  transaction refuses to: :func:`rigkit.atomic.commit_by`) and has its worker killed
  :data:`~rigkit.batch.worker.COMMIT_GRACE` seconds later (a worker cannot interrupt compiled
  code in itself); it is recorded failed, with nothing written, whichever comes first;
- a worker that dies mid-job (killed, out of memory) breaks the executor; the pool starts a
  new one and resubmits what was in flight: a job that had started is retried once, then
  recorded failed; a job still queued is resubmitted as it was;
- ``max_memory`` caps each worker's address space (``RLIMIT_AS``), so a job that needs more
  fails with a ``MemoryError`` instead of taking the machine down.

Outputs go through :func:`rigkit.atomic.transaction`, so a killed worker leaves no partial
file (its temporaries are removed by the next transaction in that folder).
"""

from __future__ import annotations

import concurrent.futures as cf
import contextlib
import functools
import multiprocessing
import os
import queue
import signal
import threading
import time
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass, field
from typing import Any

from rigkit.batch.jobs import Job
from rigkit.batch.worker import COMMIT_GRACE, Result, execute, limit_memory

#: attempts a job gets when its worker dies under it
MAX_ATTEMPTS = 2
#: times a job is resubmitted after its executor broke, whatever the cause
MAX_REQUEUES = 4

_started: Any = None  # in a worker: the queue it reports started jobs on


def _init_worker(started: Any, max_memory: int | None) -> None:
    global _started
    _started = started
    # Ctrl-C in the terminal reaches the whole process group: the parent decides what stops.
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    limit_memory(max_memory)


def _run(ticket: int, job: Job, timeout: float | None) -> Result:
    _started.put((ticket, os.getpid(), time.monotonic()))
    # outputs are committed only before the limit; the watcher kills COMMIT_GRACE after it
    return execute(job, None if timeout is None else time.time() + timeout)


@dataclass
class _Entry:
    job: Job
    outer: cf.Future
    attempts: int = 0
    inner: cf.Future | None = None
    pid: int | None = None
    started: float | None = None
    timed_out: bool = False
    requeued: int = 0
    generation: int = 0
    history: list[str] = field(default_factory=list)


class WorkerPool:
    """``workers`` processes running :func:`rigkit.batch.worker.execute`, with limits.

    Parameters
    ----------
    workers : int
        How many processes.
    timeout : float, optional
        Seconds a job may run before its worker is killed and the job recorded failed.
    max_memory : int, optional
        Each worker's address-space limit in bytes.

    Examples
    --------
    >>> import os, tempfile
    >>> from rigkit.batch.jobs import expand
    >>> folder = tempfile.mkdtemp()
    >>> open(os.path.join(folder, "bad.glb"), "wb").close()
    >>> from rigkit.rig import RigSpec
    >>> RigSpec.single(root="t0", tip="t6").save(os.path.join(folder, "r.rig.toml"))
    >>> (job,) = expand([{"characters": ["bad.glb"], "rigs": ["r.rig.toml"]}], os.path.join(folder, "out"), root=folder)
    >>> with WorkerPool(1) as pool:
    ...     result = pool.submit(job).result()
    >>> result.status, result.kind
    ('failed', 'input')
    """

    def __init__(self, workers: int, *, timeout: float | None = None, max_memory: int | None = None):
        if workers < 1:
            raise ValueError(f"workers must be at least 1, got {workers}")
        methods = multiprocessing.get_all_start_methods()
        self._ctx = multiprocessing.get_context("forkserver" if "forkserver" in methods else "spawn")
        self.workers = workers
        self.timeout = timeout
        self.max_memory = max_memory
        self._started = self._ctx.Queue()
        self._lock = threading.RLock()
        self._entries: dict[int, _Entry] = {}
        self._next = 0
        self._generation = 0
        self._kills: set[int] = set()  # generations broken by a --timeout kill
        self._executor = self._new_executor()
        self._closed = False
        self._watcher = threading.Thread(target=self._watch, name="rigkit-batch-watch", daemon=True)
        self._watcher.start()

    def _new_executor(self) -> cf.ProcessPoolExecutor:
        return cf.ProcessPoolExecutor(
            self.workers, mp_context=self._ctx, initializer=_init_worker, initargs=(self._started, self.max_memory)
        )

    def __enter__(self) -> WorkerPool:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def submit(self, job: Job) -> cf.Future:
        """Queue ``job``; the future's result is its :class:`~rigkit.batch.worker.Result`.

        Parameters
        ----------
        job : Job
            The job.

        Returns
        -------
        concurrent.futures.Future
            Resolves to the job's result (never to an exception for the job's own failure).
        """
        with self._lock:
            ticket = self._next
            self._next += 1
            entry = _Entry(job, cf.Future())
            self._entries[ticket] = entry
            self._dispatch(ticket, entry)
        return entry.outer

    def _dispatch(self, ticket: int, entry: _Entry) -> None:
        entry.pid = entry.started = None
        entry.generation = self._generation
        try:
            entry.inner = self._executor.submit(_run, ticket, entry.job, self.timeout)
        except BrokenProcessPool:
            self._restart()
            entry.generation = self._generation
            entry.inner = self._executor.submit(_run, ticket, entry.job, self.timeout)
        entry.inner.add_done_callback(functools.partial(self._finished, ticket))

    def _restart(self) -> None:
        self._executor.shutdown(wait=False, cancel_futures=True)
        self._generation += 1
        self._executor = self._new_executor()

    def _finished(self, ticket: int, fut: cf.Future) -> None:
        with self._lock:
            entry = self._entries.get(ticket)
            if entry is None or entry.inner is not fut:
                return
            if fut.cancelled():
                exc: BaseException | None = BrokenProcessPool("cancelled")
            else:
                exc = fut.exception()
            if exc is None:
                result = fut.result()
                result.attempts = entry.attempts + 1
                self._resolve(ticket, result)
                return
            self._drain()
            if entry.timed_out:
                error = f"stopped after the --timeout of {self.timeout:g} s"
                self._resolve(ticket, self._failed(entry, error, "timeout"))
                return
            if not isinstance(exc, BrokenProcessPool):
                self._resolve(ticket, self._failed(entry, f"{type(exc).__name__}: {exc}", "worker"))
                return
            if entry.generation == self._generation:
                self._restart()
            # A job that had started when its worker (or a neighbour) died is charged an attempt,
            # unless the pool broke because the pool itself stopped a job over its --timeout.
            if entry.pid is not None and entry.generation not in self._kills:
                entry.attempts += 1
                entry.history.append(f"worker {entry.pid} died")
                if entry.attempts >= MAX_ATTEMPTS:
                    error = f"its worker process died {entry.attempts} times (killed or out of memory)"
                    self._resolve(ticket, self._failed(entry, error, "worker"))
                    return
            entry.requeued += 1
            if self._closed or entry.requeued > MAX_REQUEUES:
                # workers that die before they start anything (a --max-memory below what an
                # interpreter needs) must not requeue a job for ever
                error = "the batch was stopped" if self._closed else "the worker processes keep dying before they start"
                self._resolve(ticket, self._failed(entry, error, "worker"))
                return
            self._dispatch(ticket, entry)

    def _failed(self, entry: _Entry, error: str, kind: str) -> Result:
        error = (error.strip().splitlines() or ["(no message)"])[0]  # the manifest keeps one line
        return Result(entry.job.id, "failed", error=error, kind=kind, attempts=entry.attempts + (kind == "timeout"))

    def _resolve(self, ticket: int, result: Result) -> None:
        entry = self._entries.pop(ticket)
        if not entry.outer.done():
            entry.outer.set_result(result)

    def _drain(self) -> None:
        while True:
            try:
                ticket, pid, started = self._started.get_nowait()
            except (queue.Empty, OSError, ValueError):
                return
            entry = self._entries.get(ticket)
            if entry is not None:
                entry.pid, entry.started = pid, started

    def _watch(self) -> None:
        while not self._closed:
            try:
                ticket, pid, started = self._started.get(timeout=0.1)
            except queue.Empty:
                ticket = None
            except (OSError, ValueError, EOFError):
                return
            with self._lock:
                if ticket is not None:
                    entry = self._entries.get(ticket)
                    if entry is not None:
                        entry.pid, entry.started = pid, started
                if self.timeout is None:
                    continue
                now = time.monotonic()
                for entry in self._entries.values():
                    over = now - (entry.started or now) - self.timeout
                    if entry.pid is not None and not entry.timed_out and over > COMMIT_GRACE:
                        entry.timed_out = True
                        self._kills.add(entry.generation)
                        with contextlib.suppress(ProcessLookupError):
                            os.kill(entry.pid, signal.SIGKILL)

    def close(self) -> None:
        """Stop the workers (jobs still running are abandoned) and the watcher."""
        self._closed = True
        with self._lock:
            entries = list(self._entries.items())
            for ticket, entry in entries:
                if entry.pid is not None:  # abandoned mid-job: its outputs stay uncommitted
                    with contextlib.suppress(ProcessLookupError):
                        os.kill(entry.pid, signal.SIGKILL)
                if ticket in self._entries:
                    self._resolve(ticket, self._failed(entry, "the batch was stopped", "worker"))
        self._executor.shutdown(wait=True, cancel_futures=True)
        self._watcher.join(timeout=2)
        self._started.close()


__all__ = ["MAX_ATTEMPTS", "WorkerPool"]
