"""Atomic writes: all or nothing, ordinary permissions."""

import os
import stat

import pytest

from rigkit.atomic import atomic_write, write_bytes_atomic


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
