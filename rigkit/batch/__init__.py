"""Batch bakes: many characters × many takes, on this machine or a ``dask.distributed`` cluster.

- :func:`run` (:mod:`rigkit.batch.run`): run a batch into a folder, skipping what is done,
  recording every job in ``manifest.json``; ``rigkit batch JOBS.toml --out DIR`` calls it.
- :func:`load_jobs`, :class:`Job` (:mod:`rigkit.batch.jobs`): jobs files and their jobs.
- :class:`WorkerPool` (:mod:`rigkit.batch.pool`): the local pool (timeouts, memory limits,
  retries of jobs whose worker died).
- :func:`execute` (:mod:`rigkit.batch.worker`): one job, in whatever process runs it, with
  the per-process cache of built rigs.
"""

from rigkit.batch.jobs import Job, JobsFile, expand, load_jobs
from rigkit.batch.pool import WorkerPool
from rigkit.batch.run import BatchResult, run, summary_table
from rigkit.batch.worker import Result, execute

__all__ = [
    "BatchResult",
    "Job",
    "JobsFile",
    "Result",
    "WorkerPool",
    "execute",
    "expand",
    "load_jobs",
    "run",
    "summary_table",
]
