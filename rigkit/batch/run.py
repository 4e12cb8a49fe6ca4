"""Running a batch: skip what is done, schedule the rest, record every job in the manifest.

:func:`run` takes the jobs (a jobs file or :class:`~rigkit.batch.jobs.Job` values) and an
output folder. Jobs whose inputs, settings and outputs are unchanged since the manifest
recorded them are skipped; the rest go to a local :class:`~rigkit.batch.pool.WorkerPool`
or, with ``scheduler``, to a running ``dask.distributed`` scheduler (the ``cluster``
extra). After each job ``OUT/manifest.json`` is rewritten atomically, so an interrupted
batch resumes where it stopped.
"""

from __future__ import annotations

import contextlib
import json
import os
import secrets
import time
from collections.abc import Callable, Generator, Iterable, Sequence
from dataclasses import dataclass
from typing import IO, Any

from rigkit._version import __version__
from rigkit.atomic import remove_stale_temporaries, write_bytes_atomic
from rigkit.batch.jobs import Job, JobsFile, load_jobs, sha256_file
from rigkit.batch.pool import WorkerPool
from rigkit.batch.worker import Result, execute, execute_in_child
from rigkit.errors import InputError

MANIFEST = "manifest.json"
MANIFEST_VERSION = 1


@dataclass(frozen=True)
class BatchResult:
    """What a batch did: each job's manifest entry, by job id, in the jobs' order.

    Examples
    --------
    >>> b = BatchResult({"a/walk": {"status": "done"}, "b/walk": {"status": "failed"}}, "out/manifest.json")
    >>> b.counts, b.ok
    ({'done': 1, 'failed': 1, 'skipped': 0}, False)
    """

    jobs: dict[str, dict[str, Any]]
    manifest: str

    @property
    def counts(self) -> dict[str, int]:
        """How many jobs are done, failed and skipped."""
        out = {"done": 0, "failed": 0, "skipped": 0}
        for entry in self.jobs.values():
            out[entry["status"]] += 1
        return out

    @property
    def ok(self) -> bool:
        """Whether every job is done now or was done before (skipped)."""
        return all(e["status"] == "done" or e.get("outcome") == "done" for e in self.jobs.values())


def read_manifest(path: str | os.PathLike) -> dict[str, dict[str, Any]]:
    """The job entries of a manifest, by id; empty when there is none or it cannot be read.

    An unreadable manifest only means nothing is skipped: every job runs again.

    Parameters
    ----------
    path : str or os.PathLike
        The manifest file.

    Returns
    -------
    dict
        Job id to its entry.

    Examples
    --------
    >>> read_manifest("/nonexistent/manifest.json")
    {}
    """
    try:
        with open(path, "rb") as fh:
            doc = json.loads(fh.read())
    except (OSError, ValueError):
        return {}
    jobs = doc.get("jobs") if isinstance(doc, dict) and doc.get("rigkit_batch_manifest") == MANIFEST_VERSION else None
    return {k: v for k, v in jobs.items() if isinstance(v, dict)} if isinstance(jobs, dict) else {}


def still_valid(job: Job, entry: dict[str, Any] | None, out_dir: str) -> bool:
    """Whether a manifest entry still stands for ``job``: same inputs and settings, outputs intact.

    A job that was done stands while every output it wrote has the size and sha256 the
    manifest recorded. A job that failed with rigkit's own error (a bad character or rig
    file) stands while its inputs are unchanged, since it would fail the same way; other
    failures (a timeout, a dead worker, a file-system error) are tried again.

    Parameters
    ----------
    job : Job
        The job.
    entry : dict or None
        Its entry in the previous manifest.
    out_dir : str
        The output folder (manifest paths are relative to it).

    Returns
    -------
    bool
        True when the job can be skipped.

    Examples
    --------
    >>> job = Job("a/walk", "/a.glb", "/walk.rig.toml", {"/a.glb": "0f"}, {"fps": 30.0}, "/out/a/walk.glb")
    >>> still_valid(job, None, "/out")
    False
    >>> entry = {"inputs": {"/a.glb": "0f"}, "settings": {"fps": 30.0}, "status": "failed", "kind": "input"}
    >>> still_valid(job, entry, "/out"), still_valid(job, {**entry, "kind": "timeout"}, "/out")
    (True, False)
    """
    if entry is None or entry.get("inputs") != dict(job.inputs) or entry.get("settings") != dict(job.settings):
        return False
    outcome = entry.get("outcome", entry.get("status"))
    if outcome == "failed":
        return entry.get("kind") == "input" and job.error is None
    if outcome != "done":
        return False
    outputs = entry.get("outputs")
    if not isinstance(outputs, dict) or set(outputs) != {os.path.relpath(p, out_dir) for p in job.outputs}:
        return False
    for rel, info in outputs.items():
        path = os.path.join(out_dir, rel)
        try:
            if os.path.getsize(path) != info.get("bytes") or sha256_file(path) != info.get("sha256"):
                return False
        except OSError:
            return False
    return True


def _entry(job: Job, result: Result, out_dir: str) -> dict[str, Any]:
    entry = {
        "character": job.character,
        "rig": job.rig,
        "inputs": dict(job.inputs),
        "settings": dict(job.settings),
        **{k: v for k, v in result.as_dict().items() if k not in ("id", "outputs")},
        "outputs": {os.path.relpath(p, out_dir): info for p, info in result.outputs.items()},
    }
    return entry


def _write_manifest(path: str, jobs_file: str | None, entries: dict[str, dict[str, Any]]) -> None:
    doc = {"rigkit_batch_manifest": MANIFEST_VERSION, "rigkit": __version__, "jobs_file": jobs_file, "jobs": entries}
    write_bytes_atomic(path, (json.dumps(doc, indent=1, allow_nan=False) + "\n").encode("utf-8"))


def _local(jobs: Sequence[Job], workers: int, timeout: float | None, max_memory: int | None) -> Generator[Result]:
    import concurrent.futures as cf

    with WorkerPool(min(workers, len(jobs)), timeout=timeout, max_memory=max_memory) as pool:
        futures = [pool.submit(job) for job in jobs]
        for fut in cf.as_completed(futures):
            yield fut.result()


def dask_task(job: Job, timeout: float | None, max_memory: int | None) -> Result:
    """Run one job on a Dask worker (the function the scheduler is sent).

    Without limits the job runs in the worker's own process, whose rig cache the worker's
    later jobs share. With ``timeout`` or ``max_memory`` it runs in a child process of its
    own (:func:`~rigkit.batch.worker.execute_in_child`): a thread cannot be stopped, the
    limit must not apply to the Dask worker itself, and a Dask worker is a daemonic process,
    which may not keep a process pool.

    Parameters
    ----------
    job : Job
        The job.
    timeout : float or None
        As for :func:`run`.
    max_memory : int or None
        As for :func:`run`.

    Returns
    -------
    Result
        The job's result.

    Examples
    --------
    >>> job = Job("a/walk", None, "/walk.rig.toml", {}, {}, "/out/a/walk.glb", error="walk.rig.toml: missing")
    >>> dask_task(job, None, None).error
    'walk.rig.toml: missing'
    """
    if timeout is None and max_memory is None:
        return execute(job)
    return execute_in_child(job, timeout, max_memory)


def _dask(jobs: Sequence[Job], scheduler: Any, timeout: float | None, max_memory: int | None) -> Generator[Result]:
    try:
        import distributed
    except ImportError:
        raise InputError(
            f"--scheduler {scheduler} needs Dask: install the cluster extra (pip install 'rigkit[cluster]')"
        ) from None
    own = not isinstance(scheduler, distributed.Client)
    try:
        client = distributed.Client(scheduler, set_as_default=False, timeout="20s") if own else scheduler
    except OSError as exc:
        raise InputError(f"--scheduler {scheduler}: cannot reach the Dask scheduler ({exc})") from None
    try:
        token = secrets.token_hex(4)
        futures = {
            client.submit(dask_task, job, timeout, max_memory, key=f"rigkit-batch-{token}-{i}", pure=False): job
            for i, job in enumerate(jobs)
        }
        # with_results: each result is fetched as its task ends, before a worker that dies
        # later can take it down with it (the scheduler would run the job again)
        for fut, value in distributed.as_completed(futures, with_results=True, raise_errors=False):
            job = futures.pop(fut)
            fut.release()
            if fut.status == "error" and isinstance(value, tuple):  # (type, exception, traceback)
                value = value[1]
            if isinstance(value, Result):
                yield value
            elif isinstance(value, distributed.KilledWorker):
                yield Result(job.id, "failed", error=f"its Dask worker died running it ({value})", kind="worker")
            else:  # the task's own exception (Dask hands it back as the value)
                yield Result(job.id, "failed", error=f"{type(value).__name__}: {value}", kind="worker")
    finally:
        if own:
            client.close()


class Reporter:
    """Progress over a batch: one bar on a terminal, one line per job in a pipe, a summary.

    Parameters
    ----------
    total : int
        Jobs to run (not counting skipped ones).
    stream : file, optional
        Where to write (default stderr); None for nothing.
    bar : bool, optional
        Draw a bar (default: when ``stream`` is a terminal).

    Examples
    --------
    >>> import io
    >>> out = io.StringIO()
    >>> r = Reporter(2, out)
    >>> r.update(Result("a/walk", "done", timings={"total_s": 1.5}))
    >>> r.update(Result("b/walk", "failed", error="b.glb: not a glTF file"))
    >>> print(out.getvalue().strip())
    [1/2] done    a/walk (1.5 s)
    [2/2] failed  b/walk: b.glb: not a glTF file
    """

    def __init__(self, total: int, stream: IO[str] | None = None, bar: bool | None = None):
        self.total = total
        self.stream = stream
        self.bar = bool(stream is not None and stream.isatty()) if bar is None else bar
        self.done = self.failed = 0
        self.t0 = time.perf_counter()

    def update(self, result: Result) -> None:
        """Count one finished job and show it."""
        if result.status == "done":
            self.done += 1
        else:
            self.failed += 1
        if self.stream is None:
            return
        n = self.done + self.failed
        if self.bar:
            width = 30
            fill = int(width * n / max(self.total, 1))
            elapsed = time.perf_counter() - self.t0
            eta = elapsed / n * (self.total - n)
            self.stream.write(
                f"\r[{'#' * fill}{'.' * (width - fill)}] {self.done} done, {self.failed} failed, "
                f"{self.total - n} left, ETA {int(eta) // 60}:{int(eta) % 60:02d} "
            )
            if n == self.total:
                self.stream.write("\n")
        else:
            what = f"({result.timings.get('total_s', 0.0):.1f} s)" if result.status == "done" else f"{result.error}"
            sep = " " if result.status == "done" else ": "
            self.stream.write(f"[{n}/{self.total}] {result.status:<7} {result.id}{sep}{what}\n")
        self.stream.flush()


def summary_table(result: BatchResult) -> str:
    """The final table: one row per job (status, seconds, size, error), then the counts.

    Parameters
    ----------
    result : BatchResult
        The batch.

    Returns
    -------
    str
        Lines to print.

    Examples
    --------
    >>> jobs = {"a/walk": {"status": "done", "timings": {"total_s": 2.0},
    ...                    "outputs": {"a/walk.glb": {"bytes": 2_500_000}}}}
    >>> print(summary_table(BatchResult(jobs, "out/manifest.json")))
    job     status   seconds     MB  error
    a/walk  done         2.0   2.50
    1 done, 0 failed, 0 skipped; manifest out/manifest.json
    """
    width = max([3, *(len(k) for k in result.jobs)])
    statuses = {
        k: e["status"] if e["status"] != "skipped" else f"skip/{e.get('outcome', '?')}" for k, e in result.jobs.items()
    }
    sw = max([7, *(len(s) for s in statuses.values())])  # "skip/failed" is wider than the header
    lines = [f"{'job':<{width}}  {'status':<{sw}} {'seconds':>8}     MB  error"]
    for job_id, e in result.jobs.items():
        status = statuses[job_id]
        secs = (e.get("timings") or {}).get("total_s")
        size = sum(int(o.get("bytes", 0)) for o in (e.get("outputs") or {}).values())
        row = f"{job_id:<{width}}  {status:<{sw}} {'-' if secs is None else f'{secs:.1f}':>8} "
        row += f"{size / 1e6:>6.2f}" if size else f"{'-':>6}"
        if e.get("error"):
            row += f"  {e['error']}"
        lines.append(row.rstrip())
    c = result.counts
    lines.append(f"{c['done']} done, {c['failed']} failed, {c['skipped']} skipped; manifest {result.manifest}")
    return "\n".join(lines)


def run(
    jobs: JobsFile | Iterable[Job] | str | os.PathLike,
    out: str | os.PathLike,
    *,
    workers: int | None = None,
    scheduler: Any = None,
    timeout: float | None = None,
    max_memory: int | None = None,
    force: bool = False,
    progress: IO[str] | None = None,
    on_result: Callable[[Result], None] | None = None,
) -> BatchResult:
    """Run a batch of bakes into ``out``, skipping jobs already done; the manifest's entries.

    Parameters
    ----------
    jobs : JobsFile, iterable of Job, str or os.PathLike
        The jobs, or a jobs file to read (see :mod:`rigkit.batch.jobs`).
    out : str or os.PathLike
        The output folder (made if missing); ``out/manifest.json`` records every job.
    workers : int, optional
        Local worker processes (default: the cores this process may use).
    scheduler : str or distributed.Client, optional
        A ``dask.distributed`` scheduler's address (``tcp://host:8786``) or a client: run the
        jobs there instead (default: the jobs file's ``[cluster]`` scheduler, else locally).
        The workers must see the inputs and ``out`` at the same paths.
    timeout : float, optional
        Seconds a job may run; it is then stopped and recorded failed.
    max_memory : int, optional
        Bytes of address space a job may use (``RLIMIT_AS`` of the process running it).
    force : bool, optional
        Run every job, even those the manifest says are done.
    progress : file, optional
        Where progress goes (a bar on a terminal, lines otherwise); None for none.
    on_result : callable, optional
        Called in this process with each job's result as it arrives.

    Returns
    -------
    BatchResult
        Each job's manifest entry.

    Examples
    --------
    >>> import os, tempfile
    >>> from rigkit.gltf import save_character
    >>> from rigkit.rig import RigSpec
    >>> from rigkit.shapes import skinned_tentacle
    >>> from rigkit.batch.jobs import expand
    >>> folder = tempfile.mkdtemp()
    >>> _ = save_character(os.path.join(folder, "t.glb"), skinned_tentacle())
    >>> RigSpec.single(root="t0", tip="t6", keys=4, duration=0.2, fps=10).save(os.path.join(folder, "r.rig.toml"))
    >>> jobs = expand([{"characters": ["t.glb"], "rigs": ["r.rig.toml"]}], os.path.join(folder, "out"), root=folder)
    >>> run(jobs, os.path.join(folder, "out"), workers=1).counts
    {'done': 1, 'failed': 0, 'skipped': 0}
    >>> run(jobs, os.path.join(folder, "out"), workers=1).counts  # nothing changed: nothing to do
    {'done': 0, 'failed': 0, 'skipped': 1}
    """
    out_dir = os.path.abspath(os.fspath(out))
    if isinstance(jobs, str | os.PathLike):
        jobs = load_jobs(jobs, out_dir)
    jobs_file = jobs.path if isinstance(jobs, JobsFile) else None
    if isinstance(jobs, JobsFile):
        scheduler = scheduler if scheduler is not None else jobs.scheduler
        jobs = jobs.jobs
    job_list = list(jobs)
    if timeout is not None and not timeout > 0:
        raise InputError(f"--timeout must be positive, got {timeout}")
    if max_memory is not None and max_memory <= 0:
        raise InputError(f"--max-memory must be positive, got {max_memory}")
    if workers is None:
        workers = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)
    if workers < 1:
        raise InputError(f"--workers must be at least 1, got {workers}")
    os.makedirs(out_dir, exist_ok=True)
    manifest = os.path.join(out_dir, MANIFEST)
    previous = {} if force else read_manifest(manifest)
    entries: dict[str, dict[str, Any]] = {}
    todo: list[Job] = []
    for job in job_list:
        if job.id in entries:
            raise InputError(f"two jobs are named {job.id}; give the characters or rig files distinct names")
        prev = previous.get(job.id)
        if prev is not None and still_valid(job, prev, out_dir):
            entries[job.id] = {**prev, "outcome": prev.get("outcome", prev["status"]), "status": "skipped"}
        else:
            entries[job.id] = {}  # keeps the jobs' order in the manifest
            todo.append(job)
    reporter = Reporter(len(todo), progress)
    by_id = {job.id: job for job in job_list}

    def record(result: Result) -> None:
        entries[result.id] = _entry(by_id[result.id], result, out_dir)
        _write_manifest(manifest, jobs_file, {k: v for k, v in entries.items() if v})
        reporter.update(result)
        if on_result is not None:
            on_result(result)

    # Jobs that failed before running (an unreadable input) are recorded here, not sent out.
    runnable = []
    for job in todo:
        if job.error is not None:
            record(execute(job))
        else:
            runnable.append(job)
    if runnable:
        if scheduler:
            stream = _dask(runnable, scheduler, timeout, max_memory)
        else:
            stream = _local(runnable, workers, timeout, max_memory)
        with contextlib.closing(stream):
            for result in stream:
                record(result)
    _write_manifest(manifest, jobs_file, {k: v for k, v in entries.items() if v})
    if not scheduler:
        # A worker killed mid-job leaves its temporaries; its retry removed those in its own
        # folder, and this catches the rest (this machine's pids only: a cluster's are not ours).
        for folder in {os.path.dirname(p) for job in job_list for p in job.outputs}:
            remove_stale_temporaries(folder)
    return BatchResult(entries, manifest)


__all__ = ["MANIFEST", "BatchResult", "Reporter", "dask_task", "read_manifest", "run", "still_valid", "summary_table"]
