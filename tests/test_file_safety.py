"""One output transaction per command: nothing lost (old outputs stay byte-identical on any
failure, an interrupt or a kill), nothing left behind (no temporary survives a run, and a
killed run's temporaries are removed by the next)."""

from __future__ import annotations

import argparse
import errno
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

import rigkit.atomic as atomic
from rigkit.atomic import Interrupted, remove_stale_temporaries, signals_clean_up, transaction, write_bytes_atomic
from rigkit.cli.bake import check_outputs
from rigkit.cli.main import main
from rigkit.errors import InputError
from rigkit.gltf import save_character
from rigkit.rig import ChainSpec, RigSpec, TrackSpec
from rigkit.shapes import skinned_tentacle


def temporaries(folder: Path) -> list[str]:
    return sorted(n for n in os.listdir(folder) if atomic.TEMP_MARK in n)


def snapshot(folder: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in sorted(folder.iterdir()) if p.is_file()}


def fail_on_write(monkeypatch, k: int) -> list[int]:
    """Make the k-th low-level write of any transaction fail as a full disk would."""
    calls = [0]
    real = atomic._write

    def write(fd, data):
        calls[0] += 1
        if calls[0] == k:
            raise OSError(errno.ENOSPC, "No space left on device")
        real(fd, data)

    monkeypatch.setattr(atomic, "_write", write)
    return calls


# ------------------------------------------------------------------------ the API
def test_second_write_failing_keeps_every_file(tmp_path, monkeypatch):
    a, b = tmp_path / "a.bin", tmp_path / "b.bin"
    write_bytes_atomic(a, b"old a")
    write_bytes_atomic(b, b"old b")
    fail_on_write(monkeypatch, 2)
    with pytest.raises(OSError, match="No space"), transaction() as tx:
        tx.write(a, b"new a")
        tx.write(b, b"new b")
    assert snapshot(tmp_path) == {"a.bin": b"old a", "b.bin": b"old b"}
    assert temporaries(tmp_path) == []


def test_commit_renames_gltf_last_and_temporaries_carry_the_pid(tmp_path):
    with transaction() as tx:
        gltf = tx.path_for(tmp_path / "x.gltf")
        binary = tx.path_for(tmp_path / "x.bin")
        assert f"{atomic.TEMP_MARK}{os.getpid()}-" in gltf and gltf.endswith(".tmp")
        assert [Path(p).name for p in tx.paths] == ["x.bin", "x.gltf"]
        Path(binary).write_bytes(b"b")
        Path(gltf).write_bytes(b"{}")
        with pytest.raises(ValueError, match="twice"):
            tx.path_for(tmp_path / "x.bin")
    assert snapshot(tmp_path) == {"x.bin": b"b", "x.gltf": b"{}"}


def test_stale_temporaries_of_dead_processes_only_are_removed(tmp_path):
    dead = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"], capture_output=True, text=True)
    pid = int(dead.stdout)
    stale = tmp_path / f".take.glb{atomic.TEMP_MARK}{pid}-abc123.tmp"
    alive = tmp_path / f".take.glb{atomic.TEMP_MARK}{os.getppid()}-abc123.tmp"
    other = tmp_path / ".take.glb.tmp"  # not ours
    for p in (stale, alive, other):
        p.write_bytes(b"x")
    write_bytes_atomic(tmp_path / "take.glb", b"new")  # a run writing into the folder
    assert not stale.exists() and alive.exists() and other.exists()
    assert remove_stale_temporaries(tmp_path) == []


def test_signals_clean_up_removes_temporaries_and_restores_handlers(tmp_path):
    seen = []
    previous = signal.signal(signal.SIGTERM, lambda s, f: seen.append(s))
    try:
        write_bytes_atomic(tmp_path / "out.glb", b"old")
        with pytest.raises(Interrupted), signals_clean_up(), transaction() as tx:
            tx.write(tmp_path / "out.glb", b"new")
            os.kill(os.getpid(), signal.SIGTERM)
            time.sleep(5)  # the handler raises before this ends
        # the signal reached the handler that was there before, after the cleanup
        assert seen == [signal.SIGTERM]
        assert signal.getsignal(signal.SIGTERM) is not None and len(seen) == 1
        assert snapshot(tmp_path) == {"out.glb": b"old"}
    finally:
        signal.signal(signal.SIGTERM, previous)


# ------------------------------------------------------------------------ rigkit bake
@pytest.fixture
def inputs(tmp_path) -> tuple[Path, Path]:
    char = tmp_path / "tentacle.glb"
    save_character(char, skinned_tentacle())
    rig = tmp_path / "tentacle.rig.toml"
    track = TrackSpec((0.0, 0.5, 1.0), ((0, 0, 0), (-0.8, 0.9, 0.2), (0, 0, 0)))
    RigSpec(
        chains=(ChainSpec(name="tentacle", root="t0", tip="t6", keys=4, track=track),),
        character="tentacle.glb",
        fps=8.0,
    ).save(rig)
    return char, rig


def bake_args(char, rig, out, *extra):
    return ["bake", str(char), "--rig", str(rig), "--out", str(out), "--quiet", *map(str, extra)]


def test_bake_disk_full_at_any_write_keeps_every_output(inputs, tmp_path, monkeypatch, capsys):
    char, rig = inputs
    outs = tmp_path / "outs"
    outs.mkdir()
    argv = bake_args(char, rig, outs / "take.gltf", "--save-frames", outs / "frames.npz")
    assert main(argv) == 0
    first = snapshot(outs)
    assert sorted(first) == ["frames.npz", "take.bin", "take.gltf"]
    calls = fail_on_write(monkeypatch, 0)
    assert main([*argv, "--fps", "4"]) == 0  # count the writes of a whole run
    n_writes, second = calls[0], snapshot(outs)
    assert n_writes >= 3 and all(second[k] != first[k] for k in first)
    for k in range(1, n_writes + 1):
        fail_on_write(monkeypatch, k)
        assert main(argv) == 2
        assert "No space left on device" in capsys.readouterr().err
        assert snapshot(outs) == second, f"write {k} of {n_writes}"
        assert temporaries(outs) == []


SLOW_DISK = textwrap.dedent(
    """
    import sys, time
    import rigkit.atomic as atomic
    real = atomic._write
    def slow(fd, data):
        real(fd, data)
        time.sleep(120)  # a very slow disk: the run is killed while it waits
    atomic._write = slow
    from rigkit.cli.main import main
    sys.exit(main(sys.argv[1:]))
    """
)


def start_slow_bake(argv: list[str], folder: Path) -> subprocess.Popen:
    """Start ``rigkit bake`` on a slow disk and wait until its first temporary appears."""
    proc = subprocess.Popen([sys.executable, "-c", SLOW_DISK, *argv], stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 120
    while not temporaries(folder):
        assert proc.poll() is None, proc.stderr.read() if proc.stderr else ""
        assert time.monotonic() < deadline, "no temporary appeared"
        time.sleep(0.02)
    return proc


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGHUP, signal.SIGINT])
def test_signal_mid_export_leaves_no_temporary_and_the_old_output(inputs, tmp_path, sig):
    char, rig = inputs
    outs = tmp_path / "outs"
    outs.mkdir()
    argv = bake_args(char, rig, outs / "take.gltf", "--save-frames", outs / "frames.npz")
    assert main(argv) == 0
    before = snapshot(outs)
    proc = start_slow_bake([*argv, "--fps", "4"], outs)
    proc.send_signal(sig)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == (130 if sig == signal.SIGINT else -sig), err
    assert "Traceback" not in err
    assert temporaries(outs) == []
    assert snapshot(outs) == before


def test_kill_9_then_the_next_run_removes_the_stale_temporary(inputs, tmp_path):
    char, rig = inputs
    outs = tmp_path / "outs"
    outs.mkdir()
    argv = bake_args(char, rig, outs / "take.glb")
    assert main(argv) == 0
    before = snapshot(outs)
    proc = start_slow_bake([*argv, "--fps", "4"], outs)
    proc.kill()
    proc.communicate(timeout=120)
    left = temporaries(outs)
    assert left and all(f"{atomic.TEMP_MARK}{proc.pid}-" in n for n in left)
    assert snapshot(outs) == before | {n: (outs / n).read_bytes() for n in left}  # the output is intact
    assert main([*argv, "--fps", "4"]) == 0
    assert temporaries(outs) == []
    assert sorted(snapshot(outs)) == ["take.glb"] and snapshot(outs) != before


# ------------------------------------------------------------------------ refused outputs
def test_an_unrelated_bin_is_refused_an_earlier_export_replaced(inputs, tmp_path, capsys):
    char, rig = inputs
    outs = tmp_path / "outs"
    outs.mkdir()
    (outs / "take.bin").write_bytes(b"someone's data")
    assert main(bake_args(char, rig, outs / "take.gltf")) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and str(outs / "take.bin") in err
    assert snapshot(outs) == {"take.bin": b"someone's data"}
    # a .gltf that is not ours does not make the .bin ours
    (outs / "take.gltf").write_text('{"asset": {"version": "2.0"}, "buffers": [{"uri": "other.bin"}]}')
    assert main(bake_args(char, rig, outs / "take.gltf")) == 2
    (outs / "take.bin").unlink()
    (outs / "take.gltf").unlink()
    assert main(bake_args(char, rig, outs / "take.gltf")) == 0
    first = snapshot(outs)
    assert main(bake_args(char, rig, outs / "take.gltf", "--fps", "4")) == 0  # replaces its own export
    assert sorted(snapshot(outs)) == ["take.bin", "take.gltf"] and snapshot(outs) != first


def _outputs(out, frames=None) -> argparse.Namespace:
    return argparse.Namespace(out=str(out), save_frames=None if frames is None else str(frames))


def test_check_outputs_sees_hard_links_and_symlinks(inputs, tmp_path):
    char, rig = inputs
    hard = tmp_path / "hard.glb"
    os.link(char, hard)
    soft = tmp_path / "soft.toml"
    soft.symlink_to(rig)
    dangling = tmp_path / "later.npz"
    dangling.symlink_to(tmp_path / "take.glb")  # to an output not written yet
    for ns, what in (
        (_outputs(hard), "would overwrite the input"),
        (_outputs(tmp_path / "take.glb", soft), "would overwrite the input"),
        (_outputs(tmp_path / "take.glb", dangling), "same file"),
        (_outputs(tmp_path / "take.gltf", tmp_path / "take.bin"), "same file"),
        (_outputs(tmp_path / "." / "hard.glb"), "would overwrite the input"),
    ):
        with pytest.raises(InputError, match=what):
            check_outputs(ns, [char, rig])
    # a .gltf whose .bin is a hard link to an input
    os.link(rig, tmp_path / "linked.bin")
    with pytest.raises(InputError, match="would overwrite the input"):
        check_outputs(_outputs(tmp_path / "linked.gltf"), [char, rig])
    check_outputs(_outputs(tmp_path / "fresh.gltf", tmp_path / "fresh.npz"), [char, rig])  # fine


def test_cli_refuses_a_hard_link_to_an_input(inputs, tmp_path, capsys):
    char, rig = inputs
    hard = tmp_path / "hard.glb"
    os.link(char, hard)
    before = snapshot(tmp_path)
    assert main(bake_args(char, rig, hard)) == 2
    assert "would overwrite the input" in capsys.readouterr().err
    assert snapshot(tmp_path) == before


# ------------------------------------------------------------------ real file systems
def _root_or_skip(what: str) -> None:
    if os.geteuid() != 0:
        pytest.skip(f"{what} needs root (CI runs as root)")


@pytest.fixture
def small_disk(tmp_path):
    """A 1 MiB tmpfs: a real disk that fills up (no monkeypatching)."""
    _root_or_skip("mounting a tmpfs")
    mount = tmp_path / "disk"
    mount.mkdir()
    r = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=1m", "tmpfs", str(mount)], capture_output=True, text=True)
    if r.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs here: {r.stderr.strip()}")
    try:
        yield mount
    finally:
        subprocess.run(["umount", "-l", str(mount)], check=False)


def test_a_really_full_disk_keeps_every_previous_file(inputs, small_disk):
    char, rig = inputs
    small = bake_args(char, rig, small_disk / "take.glb", "--save-frames", small_disk / "frames.npz", "--fps", "1")
    assert main(small) == 0
    before = snapshot(small_disk)
    big = bake_args(char, rig, small_disk / "take.glb", "--save-frames", small_disk / "frames.npz", "--duration", 20)
    r = subprocess.run([sys.executable, "-m", "rigkit", *big], capture_output=True, text=True, timeout=300)
    assert r.returncode == 2, r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("rigkit: error:") and "No space left" in lines[0], r.stderr
    assert snapshot(small_disk) == before
    assert temporaries(small_disk) == []


def test_an_immutable_output_is_left_as_it_was(inputs, tmp_path):
    _root_or_skip("chattr +i")
    char, rig = inputs
    out = tmp_path / "take.glb"
    assert main(bake_args(char, rig, out)) == 0
    before = out.read_bytes()
    r = subprocess.run(["chattr", "+i", str(out)], capture_output=True, text=True)
    if r.returncode != 0:
        pytest.skip(f"chattr +i is not supported here: {r.stderr.strip()}")
    try:
        p = subprocess.run(
            [sys.executable, "-m", "rigkit", *bake_args(char, rig, out, "--fps", "4")],
            capture_output=True,
            text=True,
            timeout=300,
        )
    finally:
        subprocess.run(["chattr", "-i", str(out)], check=False)
    assert p.returncode == 2, p.stderr
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("rigkit: error:") and str(out) in lines[0], p.stderr
    assert out.read_bytes() == before
    assert temporaries(tmp_path) == []
