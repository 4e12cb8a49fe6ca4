"""``rigkit batch`` / ``rigkit.batch.run``: a real Dask LocalCluster, the local pool, resume, isolation.

The batch: 8 jobs over two development characters (CesiumMan, RiggedFigure, rigged from their
``rigkit init`` starter rigs as tests/test_real_characters.py rigs them), the default
character (``rigkit sample``), a hostile character file and a bad rig file. Every take is
short (3 frames) so the whole module stays a few CPU-seconds per batch.
"""

from __future__ import annotations

import dataclasses
import hashlib
import io
import json
import os
import signal
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from rigkit.batch import Job, expand, load_jobs, run
from rigkit.batch.jobs import check_settings
from rigkit.batch.worker import clear_rig_cache, execute, rig_key
from rigkit.cli import main
from rigkit.errors import InputError
from rigkit.rig import RigSpec, TrackSpec
from support.models import model_path
from support.tooling import require_module

FPS, DURATION = "5", "0.4"  # 3 frames a take


def scaled(spec: RigSpec, k: float) -> RigSpec:
    """The rig with every chain's track offsets scaled by ``k``: another take, the same chains."""
    chains = []
    for c in spec.chains:
        t = c.track
        if t is not None:
            t = dataclasses.replace(t, targets=tuple(tuple(k * x for x in p) for p in t.targets))
        chains.append(dataclasses.replace(c, track=t))
    return dataclasses.replace(spec, chains=tuple(chains))


def init_rig(character: Path, out: Path) -> RigSpec:
    assert main(["init", str(character), "--out", str(out)]) == 0
    return RigSpec.load(out)


@pytest.fixture(scope="module")
def workspace(tmp_path_factory):
    """The characters, rig files and jobs file of the 8-job batch."""
    root = tmp_path_factory.mktemp("batch")
    (root / "chars").mkdir()
    (root / "rigs").mkdir()
    sal = root / "chars" / "salamander.glb"
    assert main(["sample", "--out", str(sal), "--detail", "0.4"]) == 0
    (root / "chars" / "hostile.glb").write_bytes(b"glTF\x02\x00\x00\x00" + b"\xff" * 64)
    base = init_rig(sal, root / "rigs" / "sal-a.rig.toml")
    scaled(base, 0.5).save(root / "rigs" / "sal-b.rig.toml")
    (root / "rigs" / "bad.rig.toml").write_text(
        'rigkit_rig = 2\n[[chain]]\nname = "arm"\nroot = "no_such_joint"\ntip = "head"\n'
    )
    cm = init_rig(model_path("CesiumMan.glb"), root / "rigs" / "cm-a.rig.toml")
    scaled(cm, -0.5).save(root / "rigs" / "cm-b.rig.toml")
    init_rig(model_path("RiggedFigure.glb"), root / "rigs" / "rf.rig.toml")
    cesium, figure = model_path("CesiumMan.glb"), model_path("RiggedFigure.glb")
    jobs = root / "jobs.toml"
    jobs.write_text(
        "rigkit_batch = 1\n"
        f"[settings]\nfps = {FPS}\nduration = {DURATION}\n"
        '[[jobs]]\ncharacters = ["chars/salamander.glb", "chars/hostile.glb"]\nrigs = ["rigs/sal-*.rig.toml"]\n'
        '[[jobs]]\ncharacters = ["chars/salamander.glb"]\nrigs = ["rigs/bad.rig.toml"]\n'
        f'[[jobs]]\ncharacters = ["{cesium}"]\nrigs = ["rigs/cm-a.rig.toml", "rigs/cm-b.rig.toml"]\n'
        "save_frames = true\n"
        f'[[jobs]]\ncharacters = ["{figure}"]\nrigs = ["rigs/rf.rig.toml"]\nencoding = "skin"\n'
    )
    return root


GOOD = {"salamander/sal-a", "salamander/sal-b", "CesiumMan/cm-a", "CesiumMan/cm-b", "RiggedFigure/rf"}
BAD = {"hostile/sal-a", "hostile/sal-b", "salamander/bad"}


@pytest.fixture(scope="module")
def reference(workspace, tmp_path_factory):
    """Each job run on its own with ``rigkit bake``: its output files' bytes, or its one-line error."""
    ref = tmp_path_factory.mktemp("one-by-one")
    out: dict[str, dict[str, bytes] | str] = {}
    for job in load_jobs(workspace / "jobs.toml", ref).jobs:
        argv = ["bake", job.character, "--rig", job.rig, "--out", job.out, "--fps", FPS, "--duration", DURATION]
        argv += ["--quiet"] + (["--encoding", job.settings["encoding"]] if job.settings["encoding"] else [])
        argv += ["--save-frames", job.frames] if job.frames else []
        os.makedirs(os.path.dirname(job.out), exist_ok=True)
        r = subprocess.run([sys.executable, "-m", "rigkit", *argv], capture_output=True, text=True, timeout=600)
        if r.returncode == 2:
            (line,) = r.stderr.strip().splitlines()
            out[job.id] = line.removeprefix("rigkit: error: ")
        else:
            assert r.returncode in (0, 1), r.stderr  # 1: a validator complaint, not ours to judge here
            out[job.id] = {os.path.relpath(p, ref): Path(p).read_bytes() for p in job.outputs}
    assert {k for k, v in out.items() if isinstance(v, str)} == BAD
    return out


def outputs(folder: Path) -> dict[str, bytes]:
    return {
        os.path.relpath(p, folder): p.read_bytes()
        for p in folder.rglob("*")
        if p.is_file() and p.name != "manifest.json"
    }


def assert_batch_matches(result, out: Path, reference) -> None:
    assert {k for k, e in result.jobs.items() if e["status"] == "done"} == GOOD
    assert {k for k, e in result.jobs.items() if e["status"] == "failed"} == BAD
    expected = {}
    for job_id, ref in reference.items():
        entry = result.jobs[job_id]
        if isinstance(ref, str):
            assert entry["error"] == ref and entry["kind"] == "input", job_id  # the error `rigkit bake` gives
            assert "\n" not in entry["error"]
            continue
        expected.update(ref)
        for rel, info in entry["outputs"].items():
            data = (out / rel).read_bytes()
            assert info == {"bytes": len(data), "sha256": hashlib.sha256(data).hexdigest()}
        assert set(entry["outputs"]) == set(ref)
        for path, sha in entry["inputs"].items():
            assert hashlib.sha256(Path(path).read_bytes()).hexdigest() == sha
    assert outputs(out) == expected  # byte-identical, and nothing else (no temporaries, no partial file)
    on_disk = json.loads((out / "manifest.json").read_text())
    assert list(on_disk["jobs"]) == list(result.jobs)


@pytest.fixture(scope="module")
def cluster():
    require_module("distributed")
    import dask
    import distributed

    # A job whose worker dies is retried once elsewhere, then recorded as failed.
    with (
        dask.config.set({"distributed.scheduler.allowed-failures": 1}),
        distributed.LocalCluster(
            n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None, silence_logs=40
        ) as lc,
        distributed.Client(lc) as client,
    ):
        yield lc, client


def test_dask_batch_equals_bake_one_by_one_then_resumes(workspace, reference, cluster, tmp_path):
    lc, _ = cluster
    out = tmp_path / "out"
    lines = io.StringIO()
    result = run(workspace / "jobs.toml", out, scheduler=lc.scheduler_address, progress=lines)
    assert_batch_matches(result, out, reference)
    assert len(lines.getvalue().splitlines()) == 8 and not result.ok

    stamps = {p: p.stat().st_mtime_ns for p in out.rglob("*") if p.is_file() and p.name != "manifest.json"}
    again = run(workspace / "jobs.toml", out, scheduler=lc.scheduler_address)
    assert again.counts == {"done": 0, "failed": 0, "skipped": 8}
    assert {p: p.stat().st_mtime_ns for p in stamps} == stamps

    # one rig file changes: exactly its job runs again
    rig = workspace / "rigs" / "cm-b.rig.toml"
    old = rig.read_bytes()
    try:
        scaled(RigSpec.load(rig), 0.5).save(rig)
        third = run(workspace / "jobs.toml", out, scheduler=lc.scheduler_address)
    finally:
        rig.write_bytes(old)
    assert {k for k, e in third.jobs.items() if e["status"] != "skipped"} == {"CesiumMan/cm-b"}
    assert third.jobs["CesiumMan/cm-b"]["status"] == "done"
    changed = {p for p, t in stamps.items() if p.stat().st_mtime_ns != t}
    assert {p.relative_to(out).as_posix() for p in changed} == {"CesiumMan/cm-b.glb", "CesiumMan/cm-b.npz"}
    # --force: everything again, the same bytes
    forced = run(workspace / "jobs.toml", out, scheduler=lc.scheduler_address, force=True)
    assert forced.counts["skipped"] == 0
    assert_batch_matches(forced, out, reference)


def kill_busy_worker(client, killed: list[int]) -> None:
    """Kill (SIGKILL) a Dask worker that the scheduler says is running a task, once."""
    if killed:
        return
    busy = [addr for addr, keys in client.processing().items() if keys]
    if busy:
        pid = client.run(os.getpid, workers=busy[:1])[busy[0]]
        os.kill(pid, signal.SIGKILL)
        killed.append(pid)


def test_a_killed_dask_worker_loses_nothing(workspace, reference, cluster, tmp_path):
    _, client = cluster
    out = tmp_path / "out"
    killed: list[int] = []
    result = run(
        workspace / "jobs.toml",
        out,
        scheduler=client,  # the test's own client: one event loop for the batch and the kill
        on_result=lambda r: kill_busy_worker(client, killed),
    )
    assert killed
    assert_batch_matches(result, out, reference)
    client.wait_for_workers(2, timeout=120)  # the nanny restarts it for the next test


def descendants(pid: int) -> dict[int, int]:
    """Every live descendant process of ``pid``, with its depth below it (Linux /proc)."""
    parent = {}
    for entry in os.listdir("/proc"):
        if entry.isdigit():
            try:
                stat = Path(f"/proc/{entry}/stat").read_text()
            except OSError:
                continue
            parent[int(entry)] = int(stat.rsplit(")", 1)[1].split()[1])
    depth = {pid: 0}
    changed = True
    while changed:
        changed = False
        for child, ppid in parent.items():
            if ppid in depth and child not in depth:
                depth[child] = depth[ppid] + 1
                changed = True
    del depth[pid]
    return depth


def test_local_pool_without_dask_and_a_killed_worker(workspace, reference, tmp_path):
    """The same batch on the local pool in a process where Dask cannot be imported."""
    if not Path("/proc/self/stat").exists():
        pytest.skip("finding the pool's worker processes needs /proc")
    out = tmp_path / "out"
    script = f"""
import os, signal, sys
sys.modules["dask"] = sys.modules["distributed"] = None  # as if the cluster extra were not installed
from rigkit.batch import run
from rigkit.batch.run import MANIFEST
sys.path.insert(0, {str(Path(__file__).parent)!r})
from test_batch import descendants
killed = []
def kill_one(result):
    # the pool's workers are the forkserver's children: two levels below this process
    workers = [p for p, d in descendants(os.getpid()).items() if d == 2]
    if not killed and workers:
        os.kill(workers[0], signal.SIGKILL)
        killed.append(workers[0])
result = run({str(workspace / "jobs.toml")!r}, {str(out)!r}, workers=2, on_result=kill_one)
assert killed
print(sum(e.get("attempts", 1) > 1 for e in result.jobs.values()))
"""
    r = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=900)
    assert r.returncode == 0, r.stderr
    from rigkit.batch.run import read_manifest

    entries = read_manifest(out / "manifest.json")
    assert int(r.stdout.split()[-1]) >= 1  # the job its worker was running ran a second time
    assert_batch_matches(type("R", (), {"jobs": entries})(), out, reference)

    # and without Dask a --scheduler says what to install, in one line
    r = subprocess.run(
        [
            sys.executable,
            "-c",
            'import sys; sys.modules["distributed"] = None\nfrom rigkit.cli import main\n'
            f"sys.exit(main(['batch', {str(workspace / 'jobs.toml')!r}, '--out', {str(tmp_path / 'x')!r}, "
            "'--scheduler', 'tcp://127.0.0.1:9']))",
        ],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert r.returncode == 2 and "rigkit[cluster]" in r.stderr and len(r.stderr.strip().splitlines()) == 1


def tentacle_jobs(tmp_path, **settings):
    tmp_path.mkdir(parents=True, exist_ok=True)
    from rigkit.gltf import save_character
    from rigkit.shapes import skinned_tentacle

    save_character(tmp_path / "t.glb", skinned_tentacle())
    spec = RigSpec.single(root="t0", tip="t6", keys=4, fps=10.0, duration=0.3)
    spec.save(tmp_path / "a.rig.toml")
    other = TrackSpec((0.0, 0.3), ((0.0, 0.0, 0.0), (0.0, 0.4, 0.2)))
    dataclasses.replace(spec, chains=(dataclasses.replace(spec.chains[0], track=other),)).save(tmp_path / "b.rig.toml")
    group = {"characters": ["t.glb"], "rigs": ["a.rig.toml", "b.rig.toml"], **settings}
    return expand([group], tmp_path / "out", root=tmp_path)


def test_takes_of_one_character_share_one_built_rig_and_the_same_bytes(tmp_path):
    a, b = tentacle_jobs(tmp_path, save_frames=True)
    assert rig_key(a.inputs[a.character], RigSpec.load(a.rig), None) == rig_key(
        b.inputs[b.character], RigSpec.load(b.rig), None
    )
    clear_rig_cache()
    first = execute(a)
    shared = execute(b)  # the rig built for a, b's own track
    assert not first.rig_cached and shared.rig_cached and shared.status == "done"
    cached_bytes = {p: Path(p).read_bytes() for p in b.outputs}
    clear_rig_cache()
    fresh = execute(b)
    assert not fresh.rig_cached
    assert {p: Path(p).read_bytes() for p in b.outputs} == cached_bytes
    assert fresh.outputs == shared.outputs
    data = np.load(b.frames)  # b's own track, not a's
    assert not np.allclose(data["targets"], np.load(a.frames)["targets"])


def test_a_job_over_its_timeout_is_stopped_and_leaves_nothing(tmp_path):
    (job,) = tentacle_jobs(tmp_path, duration=60.0, fps=100.0)[:1]  # seconds of work: over the limit
    result = run([job], tmp_path / "out", workers=1, timeout=0.5)
    entry = result.jobs[job.id]
    assert entry["status"] == "failed" and entry["kind"] == "timeout" and "--timeout" in entry["error"]
    assert [p.name for p in (tmp_path / "out").rglob("*") if p.is_file()] == ["manifest.json"]


def test_a_job_over_its_memory_limit_fails_alone(tmp_path):
    jobs = tentacle_jobs(tmp_path)
    result = run(jobs, tmp_path / "out", workers=1, max_memory=64 << 20)
    assert {e["status"] for e in result.jobs.values()} == {"failed"}
    assert all(e["error"] and "\n" not in e["error"] for e in result.jobs.values())
    assert [p.name for p in (tmp_path / "out").rglob("*") if p.is_file()] == ["manifest.json"]


def test_jobs_file_errors_are_one_line_and_name_the_place(tmp_path):
    (tmp_path / "c.glb").write_bytes(b"")
    RigSpec.single(root="t0", tip="t6").save(tmp_path / "r.rig.toml")
    cases = {
        'rigkit_batch = 1\n[[jobs]]\nrigs = ["nothing-*.toml"]\n': "matches no file",
        'rigkit_batch = 1\n[[jobs]]\ncharacters = ["c.glb"]\nrigs = ["r.rig.toml"]\nfsp = 3\n': "unknown key 'fsp'",
        'rigkit_batch = 1\n[settings]\nbase = 3\n[[jobs]]\nrigs = ["r.rig.toml"]\n': "base must be the name",
        'rigkit_batch = 1\n[settings]\nencoding = "mp4"\n[[jobs]]\nrigs = ["r.rig.toml"]\n': "encoding must be",
        "rigkit_batch = 2\n": "rigkit_batch = 1",
        "[[jobs]\n": "not valid TOML",
        'rigkit_batch = 1\n[[jobs]]\ncharacters = ["c.glb"]\nrigs = ["r.rig.toml", "r.toml"]\n': "both write",
    }
    (tmp_path / "r.toml").write_bytes((tmp_path / "r.rig.toml").read_bytes())
    for text, message in cases.items():
        path = tmp_path / "jobs.toml"
        path.write_text(text)
        with pytest.raises(InputError, match=message) as info:
            load_jobs(path, tmp_path / "out")
        assert "\n" not in str(info.value) and str(path) in str(info.value)
    with pytest.raises(InputError, match="positive"):
        check_settings({"fps": float("nan")}, "x")


def test_a_rig_without_a_character_fails_its_job_only(tmp_path):
    RigSpec.single(root="t0", tip="t6").save(tmp_path / "r.rig.toml")
    (job,) = expand([{"rigs": ["r.rig.toml"]}], tmp_path / "out", root=tmp_path)
    assert isinstance(job, Job) and job.error and "no character" in job.error
    result = run([job], tmp_path / "out", workers=1)
    assert result.jobs[job.id]["status"] == "failed" and result.jobs[job.id]["error"] == job.error


def test_dask_jobs_with_limits_run_in_a_child_of_the_worker(cluster, tmp_path):
    """A Dask worker cannot stop a thread or keep a pool: with limits each job gets a child process."""
    _, client = cluster
    short, _ = tentacle_jobs(tmp_path / "a")
    clear_rig_cache()
    here = execute(short)
    data = Path(short.out).read_bytes()
    result = run([short], tmp_path / "a" / "out", scheduler=client, max_memory=8 << 30, force=True)
    entry = result.jobs[short.id]
    assert entry["status"] == "done" and entry["outputs"] == {
        os.path.relpath(short.out, tmp_path / "a" / "out"): here.outputs[short.out]
    }
    assert Path(short.out).read_bytes() == data
    # seconds of work (a fresh interpreter, its rig, 6,000 frames), over a limit of one: past
    # it the job commits nothing, and its process is killed COMMIT_GRACE later. With a limit
    # of five the job once finished just as the kill came: recorded timed out, its file written
    (long,) = tentacle_jobs(tmp_path / "b", duration=60.0, fps=100.0)[:1]
    result = run([long], tmp_path / "b" / "out", scheduler=client, timeout=1.0)
    assert result.jobs[long.id]["kind"] == "timeout" and not Path(long.out).exists()
    assert [p.name for p in (tmp_path / "b" / "out").rglob("*") if p.is_file()] == ["manifest.json"]


def test_the_command_prints_a_table_and_resumes(tmp_path, capsys):
    tentacle_jobs(tmp_path)
    jobs = tmp_path / "jobs.toml"
    jobs.write_text('rigkit_batch = 1\n[[jobs]]\ncharacters = ["t.glb"]\nrigs = ["*.rig.toml"]\n')
    out = tmp_path / "takes"
    assert main(["batch", str(jobs), "--out", str(out), "--workers", "1"]) == 0
    captured = capsys.readouterr()
    assert captured.out.splitlines()[-1] == f"2 done, 0 failed, 0 skipped; manifest {out / 'manifest.json'}"
    assert sorted(line.split()[1] for line in captured.err.splitlines()) == ["done", "done"]  # a pipe: one line a job
    assert main(["batch", str(jobs), "--out", str(out), "--quiet"]) == 0
    captured = capsys.readouterr()
    assert [line.split()[1] for line in captured.out.splitlines()[1:3]] == ["skip/done", "skip/done"]
    assert captured.err == ""


def test_a_jobs_base_clip_bakes_the_take_on_the_characters_clip(tmp_path):
    """``base`` in a jobs file poses every frame of its jobs on that clip, as the rig file's
    ``[track] base`` would (the Fox's neck looks around while it walks)."""
    fox = model_path("Fox.glb")
    assert main(["init", str(fox), "--out", str(tmp_path / "fox.rig.toml")]) == 0
    spec = dataclasses.replace(RigSpec.load(tmp_path / "fox.rig.toml"), fps=8.0, duration=0.5, encoding="morph")
    spec.save(tmp_path / "fox.rig.toml")
    group = {"characters": [str(fox)], "rigs": ["fox.rig.toml"], "base": "Walk", "save_frames": True}
    (job,) = expand([group], tmp_path / "out", root=tmp_path)
    clear_rig_cache()
    assert execute(job).status == "done"
    from rigkit.rig import Rig

    on_clip = Rig.for_file(fox, dataclasses.replace(spec, base="Walk")).bake()
    plain = Rig.for_file(fox, spec).bake()
    saved = np.load(job.frames)["positions"]
    diag = float(np.linalg.norm(np.ptp(on_clip.positions[0], axis=0)))
    assert np.abs(saved - on_clip.positions).max() <= 1e-6 * diag  # float32 storage of the same frames
    assert np.abs(saved - plain.positions).max() > 1e-2 * diag  # and the walk really moved it


def test_summary_table_columns_line_up_with_skipped_jobs():
    from rigkit.batch.run import BatchResult, summary_table

    jobs = {
        "fox/walk": {"status": "skipped", "outcome": "failed", "timings": {"total_s": 1.3}, "error": "bad joint"},
        "fox/wave": {"status": "done", "timings": {"total_s": 12.0}, "outputs": {"w.glb": {"bytes": 1_200_000}}},
    }
    lines = summary_table(BatchResult(jobs, "out/manifest.json")).splitlines()
    ends = {line.index("seconds") + len("seconds") for line in lines[:1]}
    ends |= {line.index(secs) + len(secs) for line, secs in zip(lines[1:3], ("1.3", "12.0"), strict=True)}
    assert len(ends) == 1, "\n".join(lines)
