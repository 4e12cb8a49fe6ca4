"""The disk cache of the default rig's precomputation (rigkit.cache).

A rig built from cached entries must be the rig computed from scratch, to the bit; an entry
that is damaged, truncated, written for other arguments or rejected by its check is
recomputed and rewritten, never used; the cache can be turned off, and nothing is written
outside a scope or where the folder cannot be made.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest

from rigkit import cache
from rigkit.rig import default_rig

DETAIL = 0.3


@pytest.fixture
def folder(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    out = tmp_path / "cache"
    monkeypatch.setenv("RIGKIT_CACHE_DIR", str(out))
    monkeypatch.delenv("RIGKIT_CACHE", raising=False)
    return out


def entries(folder: Path) -> list[Path]:
    return sorted(folder.glob("*.npz")) if folder.is_dir() else []


def assert_same_rig(a, b) -> None:
    """Same character (arrays and texture bytes), same fields and parameters, same posed frame."""
    ca, cb = a.character, b.character
    for name in ("vertices", "faces", "normals", "uvs", "joints", "weights"):
        x, y = getattr(ca, name), getattr(cb, name)
        assert x.dtype == y.dtype and np.array_equal(x, y), name
    assert ca.materials[0].base_color_texture == cb.materials[0].base_color_texture
    assert ca.skeleton.names == cb.skeleton.names
    assert np.array_equal(ca.skeleton.parents, cb.skeleton.parents)
    assert np.array_equal(ca.skeleton.rest_world, cb.skeleton.rest_world)
    for ba, bb in zip(a.bindings, b.bindings, strict=True):
        assert np.array_equal(ba.lam, bb.lam, equal_nan=True), ba.name
        assert np.array_equal(ba.u, bb.u) and np.array_equal(ba.region, bb.region), ba.name
    tracks = a.tracks()
    targets = [tracks[name].at(0.7) for name in a.chain_names]
    pa, pb = a.pose_frame(targets), b.pose_frame(targets)
    assert np.array_equal(pa.positions, pb.positions) and np.array_equal(pa.normals, pb.normals)


def test_a_rig_from_the_cache_is_the_computed_rig(folder: Path) -> None:
    fresh = default_rig(DETAIL, cache=False)
    assert entries(folder) == []  # cache=False writes nothing
    first = default_rig(DETAIL)  # computes and stores
    stored = entries(folder)
    names = [p.name.split("-")[0] for p in stored]
    assert names.count("rigkit.creature.character_arrays") == 1
    assert names.count("rigkit.geometry.harmonic.harmonic_field") == len(fresh.bindings)
    inodes = {p: p.stat().st_ino for p in stored}
    loaded = default_rig(DETAIL)  # loads every entry, rewrites none (a rewrite is a rename: a new inode)
    assert {p: p.stat().st_ino for p in entries(folder)} == inodes
    assert_same_rig(fresh, first)
    assert_same_rig(fresh, loaded)


def test_changes_to_the_spec_key_their_own_fields(folder: Path) -> None:
    default_rig(DETAIL)
    before = set(entries(folder))
    other = default_rig(DETAIL, weighting="uniform")  # other fields, the same character
    added = set(entries(folder)) - before
    assert added and all(p.name.startswith("rigkit.geometry.harmonic.harmonic_field-") for p in added)
    assert_same_rig(default_rig(DETAIL, cache=False, weighting="uniform"), other)


@pytest.mark.parametrize("damage", ["flip a byte", "truncate", "another entry", "not a zip"])
def test_a_damaged_entry_is_recomputed_and_rewritten(folder: Path, damage: str) -> None:
    fresh = default_rig(DETAIL, cache=False)
    default_rig(DETAIL)
    stored = entries(folder)
    originals = {p: p.read_bytes() for p in stored}
    for i, p in enumerate(stored):
        data = originals[p]
        if damage == "flip a byte":  # inside the arrays, past the zip header
            at = len(data) // 2
            data = data[:at] + bytes([data[at] ^ 0x10]) + data[at + 1 :]
        elif damage == "truncate":
            data = data[: len(data) // 3]
        elif damage == "another entry":  # a valid entry, written for other arguments
            data = originals[stored[(i + 1) % len(stored)]]
        else:
            data = b"not an npz file"
        p.write_bytes(data)
    again = default_rig(DETAIL)
    assert_same_rig(fresh, again)
    assert {p: p.read_bytes() for p in entries(folder)} == originals  # rewritten as they were


def test_the_environment_turns_the_cache_off(folder: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    for off in ("0", "off", "No", "false"):
        monkeypatch.setenv("RIGKIT_CACHE", off)
        assert not cache.allowed()
        with cache.scope():
            assert cache.memoized(np.cumsum, np.arange(5.0)).tolist() == [0.0, 1.0, 3.0, 6.0, 10.0]
    default_rig(0.25)
    assert entries(folder) == []
    monkeypatch.setenv("RIGKIT_CACHE", "1")
    assert cache.allowed()


def test_memoized_outside_a_scope_only_calls(folder: Path) -> None:
    calls = []

    def twice(a: np.ndarray) -> np.ndarray:
        calls.append(1)
        return 2 * a

    assert cache.memoized(twice, np.ones(3)).tolist() == [2.0, 2.0, 2.0]
    assert calls == [1] and entries(folder) == []


def test_keys_arguments_and_checks(folder: Path) -> None:
    calls = []

    def parts(a: np.ndarray, scale: float = 1.0) -> dict[str, np.ndarray]:
        calls.append(1)
        return {"a": a * scale, "names": np.array(["x", "yz"])}

    with cache.scope():
        first = cache.memoized(parts, np.arange(3.0), scale=2.0)
        again = cache.memoized(parts, np.arange(3.0), scale=2.0)
        assert len(calls) == 1 and len(entries(folder)) == 1
        assert np.array_equal(first["a"], again["a"]) and again["names"].tolist() == ["x", "yz"]
        again["a"][0] = 7.0  # a loaded value is the caller's own copy
        assert cache.memoized(parts, np.arange(3.0), scale=2.0)["a"][0] == 0.0
        # other contents, dtype or shape of an argument: another entry
        cache.memoized(parts, np.arange(3.0), scale=3.0)
        cache.memoized(parts, np.arange(3), scale=2.0)
        cache.memoized(parts, np.arange(3.0).reshape(1, 3), scale=2.0)
        assert len(calls) == 4 and len(entries(folder)) == 4
        # a loaded value the caller's check rejects is recomputed
        cache.memoized(parts, np.arange(3.0), scale=2.0, check=lambda v: v["a"].shape == (4,))
        assert len(calls) == 5
        with pytest.raises(TypeError, match="cannot hash"):
            cache.memoized(parts, object())


def test_the_least_recently_used_entries_are_dropped(folder: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    calls = []

    def ramp(n: int) -> np.ndarray:
        calls.append(n)
        return np.arange(1000.0) + n  # every entry the same size

    stamp = [10**9]

    def date_all() -> None:
        # the clock's resolution may be coarse: give every entry its own time, in their order
        for p in sorted(entries(folder), key=lambda p: p.stat().st_mtime_ns):
            stamp[0] += 1
            os.utime(p, (stamp[0], stamp[0]))

    with cache.scope():
        for n in range(1, 6):
            cache.memoized(ramp, n)
            date_all()
        (size,) = {p.stat().st_size for p in entries(folder)}
        foreign = folder / "results.npz"  # someone else's file in the folder: never removed
        foreign.write_bytes(b"x" * 10 * size)
        cache.memoized(ramp, 1)  # a load is a use: now the most recent
        date_all()
        monkeypatch.setattr(cache, "MAX_BYTES", 3 * size + size // 2)  # room for three
        calls.clear()
        cache.memoized(ramp, 6)
        assert len(entries(folder)) == 4 and foreign.is_file() and calls == [6]
        for n in (6, 1, 5):  # the new one, the one used, the newest before: loaded
            assert cache.memoized(ramp, n)[0] == n
        assert calls == [6]
        cache.memoized(ramp, 4)  # dropped: recomputed
        assert calls == [6, 4]


def test_an_unwritable_folder_costs_only_time(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    blocker = tmp_path / "a-file"
    blocker.write_bytes(b"")
    monkeypatch.setenv("RIGKIT_CACHE_DIR", str(blocker / "cache"))  # below a file: cannot be made
    monkeypatch.delenv("RIGKIT_CACHE", raising=False)
    with cache.scope():
        assert cache.memoized(np.cumsum, np.arange(3.0)).tolist() == [0.0, 1.0, 3.0]
    assert blocker.read_bytes() == b""


def test_other_code_never_reads_an_entry(folder: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    calls = []

    def halve(a: np.ndarray) -> np.ndarray:
        calls.append(1)
        return a / 2

    with cache.scope():
        cache.memoized(halve, np.ones(2))
        cache.memoized(halve, np.ones(2))
        assert len(calls) == 1
        monkeypatch.setattr(cache, "code_digest", lambda: "0" * 64)  # an edited module, another version
        cache.memoized(halve, np.ones(2))
    assert len(calls) == 2 and len(entries(folder)) == 2
