"""Atomic writes: all or nothing, ordinary permissions."""

import os
import stat

import pytest

import rigkit.atomic as atomic
from rigkit.atomic import TEMP_MARK, atomic_write, transaction, write_bytes_atomic


def test_write_replaces_only_on_success(tmp_path):
    p = tmp_path / "out.bin"
    write_bytes_atomic(p, b"first")
    with pytest.raises(RuntimeError), atomic_write(p) as fh:
        fh.write(b"partial")
        raise RuntimeError("boom")
    assert p.read_bytes() == b"first"
    assert os.listdir(tmp_path) == ["out.bin"]  # no temporary left behind


def test_permissions_follow_umask(tmp_path):
    old = os.umask(0o022)
    try:
        p = tmp_path / "shared.glb"
        write_bytes_atomic(p, b"x")
        assert stat.S_IMODE(p.stat().st_mode) == 0o644
    finally:
        os.umask(old)


def test_writes_inside_a_transaction_join_it(tmp_path):
    a, b = tmp_path / "a.bin", tmp_path / "b.bin"
    with pytest.raises(RuntimeError), transaction():
        write_bytes_atomic(a, b"a")
        with atomic_write(b) as fh:
            fh.write(b"b")
        assert sorted(p.name for p in tmp_path.iterdir() if TEMP_MARK not in p.name) == []  # not yet
        raise RuntimeError("boom")
    assert os.listdir(tmp_path) == []
    with transaction():
        write_bytes_atomic(a, b"a")
        write_bytes_atomic(b, b"b")
    assert a.read_bytes() + b.read_bytes() == b"ab" and sorted(os.listdir(tmp_path)) == ["a.bin", "b.bin"]


def test_a_rename_failing_in_the_commit_puts_the_renamed_files_back(tmp_path, monkeypatch):
    old = {"x.bin": b"old bin", "x.gltf": b"old gltf"}
    for name, data in old.items():
        write_bytes_atomic(tmp_path / name, data)
    real, calls = os.replace, []

    def replace(src, dst):
        calls.append(dst)
        if len(calls) == 3:  # the .gltf (last), after the .bin and the new .npz went through
            raise OSError(5, "Input/output error")
        real(src, dst)

    monkeypatch.setattr(atomic.os, "replace", replace)
    with pytest.raises(OSError, match="Input/output"), transaction() as tx:
        tx.write(tmp_path / "x.gltf", b"new gltf")
        tx.write(tmp_path / "x.bin", b"new bin")
        tx.write(tmp_path / "new.npz", b"new")
    monkeypatch.undo()
    assert [os.path.basename(d) for d in calls] == ["x.bin", "new.npz", "x.gltf", "x.bin"]  # then the .bin back
    assert {p.name: p.read_bytes() for p in tmp_path.iterdir()} == old


def test_a_transaction_past_its_commit_deadline_writes_nothing_and_keeps_what_was_there(tmp_path):
    import time

    from rigkit.atomic import DeadlinePassed, commit_by, transaction

    old = tmp_path / "a.glb"
    old.write_bytes(b"old")
    with commit_by(time.time() - 0.01), pytest.raises(DeadlinePassed), transaction() as tx:
        tx.write(old, b"new")
        tx.write(tmp_path / "a.npz", b"frames")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.glb"] and old.read_bytes() == b"old"
    with commit_by(time.time() + 60.0), transaction() as tx:  # before it: committed whole
        tx.write(old, b"new")
        tx.write(tmp_path / "a.npz", b"frames")
    assert old.read_bytes() == b"new" and (tmp_path / "a.npz").read_bytes() == b"frames"
