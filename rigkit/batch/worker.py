"""What a worker process does with one job: build (or reuse) the rig, bake, write, hash.

:func:`execute` runs in any process (a pool worker, a Dask worker, this one) and never raises
for a job's own failure: a bad character or rig file, an export error, a ``MemoryError``
under ``--max-memory`` all become a failed :class:`Result` with rigkit's one-line error.

Built rigs are kept in a small per-process LRU (:data:`RIG_CACHE_SIZE`) keyed by the
character's sha256 and the rig file's chains with their tracks and bake settings left out:
every take of one character on one set of chains (welding, harmonic fields, factorizations)
is built once per worker, however many rig files hold its takes.
"""

from __future__ import annotations

import collections
import dataclasses
import os
import pickle
import resource
import subprocess
import sys
import threading
import time
from dataclasses import dataclass, field
from typing import Any

from rigkit.atomic import DeadlinePassed, commit_by
from rigkit.batch.jobs import Job, sha256_file
from rigkit.errors import RigkitError
from rigkit.rig import Rig, RigSpec
from rigkit.rig.bake import bake_to_files

#: seconds past a job's --timeout before its process is killed: its outputs are committed only
#: before the limit (a commit is a few renames), so the kill never catches one half done
COMMIT_GRACE = 5.0

#: how many built rigs each worker process keeps
RIG_CACHE_SIZE = 4

_cache: collections.OrderedDict[tuple[str, str, str | None], Rig] = collections.OrderedDict()
_cache_lock = threading.Lock()
_rig_locks: dict[tuple[str, str, str | None], threading.Lock] = {}


@dataclass
class Result:
    """What became of one job.

    ``status`` is ``"done"`` or ``"failed"`` (the batch adds ``"skipped"``); ``error`` the
    one-line reason of a failure and ``kind`` its class (``"input"`` for rigkit's own
    errors, which a rerun with the same inputs would repeat; ``"memory"``, ``"timeout"``,
    ``"worker"``, ``"os"`` otherwise); ``outputs`` maps each written file to its size and
    sha256; ``report`` the export's figures; ``timings`` seconds per step; ``rig_cached``
    whether the built rig came from the worker's cache; ``worker`` the process that ran it.

    Examples
    --------
    >>> Result("hero/walk", "failed", error="hero.glb: not a glTF file", kind="input").status
    'failed'
    """

    id: str
    status: str
    error: str | None = None
    kind: str | None = None
    outputs: dict[str, dict[str, Any]] = field(default_factory=dict)
    report: dict[str, Any] = field(default_factory=dict)
    timings: dict[str, float] = field(default_factory=dict)
    rig_cached: bool = False
    worker: str = ""
    attempts: int = 1

    def as_dict(self) -> dict[str, Any]:
        """The result as plain JSON values."""
        return dataclasses.asdict(self)


def rig_key(character_sha: str, spec: RigSpec, deformer: str | None) -> tuple[str, str, str | None]:
    """The cache key of a built rig: what its construction depends on, and nothing else.

    The tracks and the bake settings (fps, duration, encoding) do not change how chains are
    bound to the character, so two rig files that differ only there share one built rig.

    Parameters
    ----------
    character_sha : str
        The character file's sha256.
    spec : RigSpec
        The rig file's spec.
    deformer : str or None
        The deformer override.

    Returns
    -------
    tuple
        (character sha256, the spec's chains as TOML without tracks, deformer).

    Examples
    --------
    >>> from rigkit.rig import RigSpec, TrackSpec
    >>> a = RigSpec.single(root="t0", tip="t6")
    >>> b = a.with_(fps=12.0)
    >>> c = RigSpec.single(root="t0", tip="t5")
    >>> rig_key("f00", a, None) == rig_key("f00", b, None), rig_key("f00", a, None) == rig_key("f00", c, None)
    (True, False)
    """
    chains = tuple(dataclasses.replace(c, track=None) for c in spec.chains)
    bare = dataclasses.replace(
        spec, chains=chains, fps=30.0, duration=None, encoding="morph", character=None, source=None
    )
    return character_sha, bare.to_toml(), deformer


def cached_rig(job: Job, spec: RigSpec) -> tuple[Rig, bool, threading.Lock]:
    """The built rig of a job's character and chains, from this process's cache when it is there.

    Two threads of one process (a Dask worker) that need the same rig build it once. A rig
    is not safe to pose from two threads at once (its deformers refine their grids as they
    go), so the rig comes with its lock: hold it while posing.

    Parameters
    ----------
    job : Job
        The job (its character path and inputs' hashes).
    spec : RigSpec
        Its rig file, read.

    Returns
    -------
    tuple of (Rig, bool, threading.Lock)
        The rig, whether it came from the cache, and the lock to hold while posing it.

    Examples
    --------
    >>> import os, tempfile
    >>> from rigkit.gltf import save_character
    >>> from rigkit.shapes import skinned_tentacle
    >>> from rigkit.batch.jobs import expand
    >>> folder = tempfile.mkdtemp()
    >>> _ = save_character(os.path.join(folder, "t.glb"), skinned_tentacle())
    >>> clear_rig_cache()
    >>> for take, fps in (("a", 10.0), ("b", 20.0)):
    ...     RigSpec.single(root="t0", tip="t6", keys=4, fps=fps).save(os.path.join(folder, take + ".rig.toml"))
    >>> group = {"characters": ["t.glb"], "rigs": ["a.rig.toml", "b.rig.toml"]}
    >>> a, b = expand([group], os.path.join(folder, "out"), root=folder)
    >>> rig_a, hit_a, _ = cached_rig(a, RigSpec.load(a.rig))
    >>> rig_b, hit_b, _ = cached_rig(b, RigSpec.load(b.rig))
    >>> rig_a is rig_b, hit_a, hit_b
    (True, False, True)
    """
    assert job.character is not None
    key = rig_key(job.inputs.get(job.character) or sha256_file(job.character), spec, job.settings.get("deformer"))
    with _cache_lock:
        lock = _rig_locks.setdefault(key, threading.Lock())
    with lock:
        with _cache_lock:
            if key in _cache:
                _cache.move_to_end(key)
                return _cache[key], True, lock
        rig = Rig.for_file(job.character, spec)
        if job.settings.get("deformer"):
            rig.set_deformer(job.settings["deformer"])
        with _cache_lock:
            _cache[key] = rig
            while len(_cache) > RIG_CACHE_SIZE:
                old, _ = _cache.popitem(last=False)
                _rig_locks.pop(old, None)
    return rig, False, lock


def clear_rig_cache() -> None:
    """Forget the rigs this process built (the next job of each character builds its rig again).

    Examples
    --------
    >>> clear_rig_cache()
    """
    with _cache_lock:
        _cache.clear()
        _rig_locks.clear()


def output_info(paths: tuple[str, ...]) -> dict[str, dict[str, Any]]:
    """Each file's size and sha256.

    Parameters
    ----------
    paths : tuple of str
        The files.

    Returns
    -------
    dict
        ``{path: {"bytes": int, "sha256": str}}``.

    Examples
    --------
    >>> import os, tempfile
    >>> path = os.path.join(tempfile.mkdtemp(), "a.bin")
    >>> open(path, "wb").close()
    >>> output_info((path,))[path]["bytes"]
    0
    """
    return {p: {"bytes": os.path.getsize(p), "sha256": sha256_file(p)} for p in paths}


def execute(job: Job, deadline: float | None = None) -> Result:
    """Run one job here: its outputs are written atomically, its failure is its result.

    Parameters
    ----------
    job : Job
        The job.
    deadline : float, optional
        ``time.time()`` past which its outputs are not committed (:func:`rigkit.atomic.commit_by`):
        the job then fails as a ``timeout``, having written nothing.

    Returns
    -------
    Result
        ``done`` with the outputs' sizes and hashes, or ``failed`` with the one-line error.

    Examples
    --------
    >>> import os, tempfile
    >>> from rigkit.gltf import save_character
    >>> from rigkit.shapes import skinned_tentacle
    >>> from rigkit.batch.jobs import expand
    >>> folder = tempfile.mkdtemp()
    >>> _ = save_character(os.path.join(folder, "t.glb"), skinned_tentacle())
    >>> RigSpec.single(root="t0", tip="t6", keys=4, duration=0.2, fps=10).save(os.path.join(folder, "r.rig.toml"))
    >>> open(os.path.join(folder, "bad.glb"), "wb").close()
    >>> group = {"characters": ["t.glb", "bad.glb"], "rigs": ["r.rig.toml"]}
    >>> good, bad = expand([group], os.path.join(folder, "out"), root=folder)
    >>> execute(good).status, execute(bad).status
    ('done', 'failed')
    """
    t0 = time.perf_counter()
    result = Result(job.id, "failed", worker=f"{os.uname().nodename}:{os.getpid()}")
    try:
        if job.error is not None:
            raise _Known(job.error)
        spec = RigSpec.load(job.rig)
        if job.settings.get("base"):  # the job's base clip replaces the rig file's (rig-wide)
            spec = dataclasses.replace(spec, base=job.settings["base"])
        if job.character is None:
            raise _Known(f"{job.rig}: no character given")
        built, result.rig_cached, lock = cached_rig(job, spec)
        rig = built.with_tracks(spec)  # this job's tracks and base clips on the shared built rig
        t1 = time.perf_counter()
        s = job.settings
        os.makedirs(os.path.dirname(job.out), exist_ok=True)
        # the copy shares the built rig's deformers: another thread of this process may be
        # baking a take on them
        with lock, commit_by(deadline):
            take = bake_to_files(
                rig,
                job.out,
                fps=spec.fps if s.get("fps") is None else s["fps"],
                duration=spec.duration if s.get("duration") is None else s["duration"],
                encoding=s.get("encoding") or spec.encoding,
                save_frames=job.frames,
            )
        r = take.report
        result.report = {
            "encoding": r.encoding,
            "frames": r.frames,
            "max_error": r.max_error,
            "relative_error": r.relative_error,
            "targets": r.targets,
            "joints": r.joints,
        }
        result.timings = {"rig_s": t1 - t0, "bake_s": take.bake_seconds, "export_s": take.export_seconds}
        result.outputs = output_info(job.outputs)
        result.status = "done"
    except DeadlinePassed:
        result.error, result.kind = "stopped at its --timeout (it had not written its outputs)", "timeout"
    except (RigkitError, _Known) as exc:
        result.error, result.kind = str(exc), "input"
    except MemoryError:
        result.error, result.kind = "ran out of memory (the --max-memory limit, or the machine's)", "memory"
    except OSError as exc:
        result.error, result.kind = f"{exc}", "os"
    result.timings["total_s"] = time.perf_counter() - t0
    return result


class _Known(Exception):
    """A failure known before the job ran (an unreadable input), reported as the job's error."""


def limit_memory(max_bytes: int | None) -> None:
    """Cap this process's address space (``RLIMIT_AS``) at ``max_bytes``; None leaves it.

    Parameters
    ----------
    max_bytes : int or None
        The limit in bytes.

    Examples
    --------
    >>> limit_memory(None)  # no limit: nothing changes
    """
    if max_bytes is None:
        return
    _, hard = resource.getrlimit(resource.RLIMIT_AS)
    cap = max_bytes if hard == resource.RLIM_INFINITY else min(max_bytes, hard)
    resource.setrlimit(resource.RLIMIT_AS, (cap, hard))


def execute_in_child(job: Job, timeout: float | None, max_memory: int | None) -> Result:
    """Run one job in a new interpreter, stopped after ``timeout`` s, its memory capped.

    For processes that cannot hold a pool of their own (a Dask worker is a daemonic
    process): the child caps its address space before it imports anything heavy, reads the
    job from its stdin and writes the result to its stdout (both pickled). It builds its rig
    afresh: the per-process cache does not outlive it.

    Parameters
    ----------
    job : Job
        The job.
    timeout : float or None
        Seconds before the child is killed.
    max_memory : int or None
        The child's address-space limit in bytes.

    Returns
    -------
    Result
        The job's result; a child killed or dead is a failed result.

    Examples
    --------
    >>> job = Job("a/walk", None, "/walk.rig.toml", {}, {}, "/out/a/walk.glb", error="walk.rig.toml: missing")
    >>> execute_in_child(job, 60.0, None).error
    'walk.rig.toml: missing'
    """
    argv = [sys.executable, "-m", "rigkit.batch.worker"]
    # the child commits its outputs only before the limit, and is killed a grace period after
    # it: a job the limit stops leaves nothing, one that made it is done
    deadline = None if timeout is None else time.time() + timeout
    try:
        done = subprocess.run(
            argv,
            input=pickle.dumps((job, max_memory, deadline)),
            capture_output=True,
            timeout=None if timeout is None else timeout + COMMIT_GRACE,
        )
    except subprocess.TimeoutExpired:
        return Result(job.id, "failed", error=f"stopped after the --timeout of {timeout:g} s", kind="timeout")
    if done.returncode != 0:
        tail = (done.stderr.decode("utf-8", "replace").strip().splitlines() or [""])[-1]
        memory = "MemoryError" in tail or (max_memory is not None and done.returncode < 0)
        what = f"its process ended with status {done.returncode}" + (f" ({tail})" if tail else "")
        return Result(job.id, "failed", error=what, kind="memory" if memory else "worker")
    return Result(**pickle.loads(done.stdout))


def _child_main() -> None:
    job, max_memory, deadline = pickle.loads(sys.stdin.buffer.read())
    limit_memory(max_memory)
    # plain values: run as ``-m``, this module is ``__main__`` here, and a pickled Result
    # would name a class the parent does not have
    sys.stdout.buffer.write(pickle.dumps(execute(job, deadline).as_dict()))


__all__ = [
    "COMMIT_GRACE",
    "RIG_CACHE_SIZE",
    "Result",
    "cached_rig",
    "clear_rig_cache",
    "execute",
    "execute_in_child",
    "limit_memory",
    "output_info",
    "rig_key",
]

if __name__ == "__main__":
    _child_main()
