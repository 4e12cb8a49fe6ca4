"""``rigkit batch`` on 2 workers against the same jobs run one by one with ``rigkit bake``.

The jobs: the embedded default character (written by ``rigkit sample``) with its ``rigkit
init`` starter rig, in 16 takes (rig files whose tracks differ: each chain's offsets scaled).
The reference runs ``python -m rigkit bake`` once per take, as a script would; the batch runs
them on the local pool of 2 processes, where each worker builds the rig once and bakes every
take it gets on it. Goal: the batch at most 1/1.7 of the reference's time.

A second row runs the same batch on a ``distributed.LocalCluster`` of 2 worker processes
(started before the clock) and reports the Dask path's extra time per job against the local
pool (skipped when Dask is not installed).
"""

from __future__ import annotations

import dataclasses
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from rigkit.batch import expand
from rigkit.batch import run as run_batch
from rigkit.cli import main
from rigkit.rig import RigSpec

from ._util import record

GOAL = 1 / 1.7


def takes(spec: RigSpec, n: int) -> list[RigSpec]:
    """``n`` takes of one rig: every chain's track offsets scaled by a different factor."""
    out = []
    for i in range(n):
        k = 0.25 + 0.75 * i / max(n - 1, 1)
        chains = []
        for c in spec.chains:
            t = c.track
            if t is not None:
                t = dataclasses.replace(t, targets=tuple(tuple(k * x for x in p) for p in t.targets))
            chains.append(dataclasses.replace(c, track=t))
        out.append(dataclasses.replace(spec, chains=tuple(chains)))
    return out


def one_by_one(jobs, fps: str, duration: str) -> None:
    for job in jobs:
        os.makedirs(os.path.dirname(job.out), exist_ok=True)
        argv = ["bake", job.character, "--rig", job.rig, "--out", job.out, "--fps", fps, "--duration", duration]
        subprocess.run([sys.executable, "-m", "rigkit", *argv, "--quiet"], check=True, capture_output=True)


def run(quick: bool = False):
    n, detail, fps, duration = (6, 0.3, "10", "0.5") if quick else (16, 0.6, "30", "1.0")
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp)
        character = root / "salamander.glb"
        with open(os.devnull, "w") as null:
            stdout, sys.stdout = sys.stdout, null
            try:
                main(["sample", "--out", str(character), "--detail", str(detail)])
                main(["init", str(character), "--out", str(root / "base.rig.toml")])
            finally:
                sys.stdout = stdout
        base = RigSpec.load(root / "base.rig.toml")
        for i, spec in enumerate(takes(base, n)):
            spec.save(root / f"take{i:02d}.rig.toml")
        group = {
            "characters": [str(character)],
            "rigs": ["take*.rig.toml"],
            "fps": float(fps),
            "duration": float(duration),
        }
        ref_jobs = expand([group], root / "ref", root=root)
        jobs = expand([group], root / "out", root=root)

        t0 = time.perf_counter()
        result = run_batch(jobs, root / "out", workers=2, force=True)
        t_batch = time.perf_counter() - t0
        assert result.counts["done"] == n, result.counts
        t0 = time.perf_counter()
        one_by_one(ref_jobs, fps, duration)
        t_ref = time.perf_counter() - t0
        yield record(
            f"batch: {n} takes of the default character, 2 workers",
            t_batch,
            "s",
            reference=f"{n} × rigkit bake, one by one",
            reference_value=t_ref,
            goal=GOAL,
        )

        try:
            import distributed
        except ImportError:
            return
        with (
            distributed.LocalCluster(
                n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None, silence_logs=40
            ) as cluster,
            distributed.Client(cluster) as client,
        ):
            t0 = time.perf_counter()
            result = run_batch(jobs, root / "out", scheduler=client, force=True)
            t_dask = time.perf_counter() - t0
            assert result.counts["done"] == n, result.counts
        yield record(
            "batch on a Dask LocalCluster (2 processes): extra time per job",
            (t_dask - t_batch) / n,
            "s",
            reference=f"local pool {t_batch:.1f} s, Dask {t_dask:.1f} s for {n} jobs",
        )
