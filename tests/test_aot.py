"""The ahead-of-time kernels (``rigkit.aot``, ``rigkit compile``) against numba's JIT.

One module is built (in a subprocess, into a temporary cache folder) for the default rig's
first frame at a low detail, the start-up workload. Then, each in a fresh interpreter:

- the start-up imports neither numba nor any scipy subpackage, and its frame is the JIT's
  (``RIGKIT_AOT=0``) to the last bit; its kernels call kernels (``ik.fabrik.solve_chain_limited``
  calls three), so the build compiled nested calls through the lazy objects;
- a manifest whose digest is not this install's (a stale build) is ignored: the JIT serves;
- the type guard: arguments whose numba type is not the compiled one (float32, strided,
  Fortran-ordered, read-only arrays, a narrower integer) go to the JIT, without a crash,
  and give the JIT's result.

In-process, :func:`rigkit.jit.type_key` is checked against numba's own ``typeof`` over a zoo
of values (equal keys exactly when equal numba types), and against the build's mapping of
numba types (:func:`rigkit.aot.signature_key`).
"""

from __future__ import annotations

import importlib.util
import json
import os
import shutil
import subprocess
import sys
from pathlib import Path
from typing import cast

import numpy as np
import pytest

from rigkit import jit
from rigkit.aot import signature_key
from rigkit.jit import kernel, type_key
from support.tooling import missing

ROOT = Path(__file__).resolve().parents[1]

BUILD = """
from rigkit.aot import build
from rigkit.rig import default_rig

def workload():
    rig = default_rig(0.25)
    tracks = rig.tracks()
    rig.pose_frame([tracks[name].at(0.5) for name in rig.chain_names])

report = build(workload)
print(report.functions, report.module)
"""

FRAME = """
import sys
import numpy as np
from rigkit.rig import default_rig
rig = default_rig(0.25)
tracks = rig.tracks()
pose = rig.pose_frame([tracks[name].at(0.5) for name in rig.chain_names])
np.save(sys.argv[1], np.concatenate([pose.positions, pose.normals]))
print("numba" in sys.modules, sorted(m for m in sys.modules if m.startswith("scipy.")),
      sorted(m for m in sys.modules if m.startswith("rigkit.gltf")))
"""

GUARD = """
import sys
import numpy as np
from ik.fabrik import directions
from rigkit.rig.frame import fit_samples

p = np.cumsum(np.random.default_rng(0).normal(size=(9, 3)), axis=0)
exact = directions(p)
assert "numba" not in sys.modules, "the exact type should be served by the AOT module"
plain = directions.dispatcher(p)  # the JIT's compiled directions()
gap = np.abs(exact - plain).max()
assert np.array_equal(exact, plain), f"AOT vs JIT: max diff {gap!r}: {exact.tolist()} vs {plain.tolist()}"
# its Python function calls helpers the module does not hold (compiled into callers): the JIT's
assert np.allclose(directions.py_func(p), exact, rtol=1e-12, atol=1e-12)
readonly = p.copy()
readonly.setflags(write=False)
for name, arg, same_as in [
    ("strided", p[::2], p[::2].copy()),
    ("fortran", np.asfortranarray(p), p),
    ("read-only", readonly, p),
]:
    assert np.array_equal(directions(arg), directions(same_as)), name
p32 = p.astype(np.float32)
assert np.allclose(directions(p32), directions.py_func(p32), rtol=1e-6, atol=1e-6)
assert np.allclose(directions(p32), exact, rtol=1e-5, atol=1e-5)

n = 4
rot = np.repeat(np.eye(3)[None], n + 1, axis=0)
pos = np.cumsum(np.ones((n + 1, 3)), axis=0)
assert np.array_equal(fit_samples(rot, pos, rot.copy(), np.int32(n)), fit_samples(rot, pos, rot.copy(), n))
print("numba" in sys.modules)
"""


def _env(cache: Path, **extra: str) -> dict[str, str]:
    """The child's environment: this tree, the given cache folder, no background compile."""
    env = {k: v for k, v in os.environ.items() if k not in ("RIGKIT_AOT", "RIGKIT_CACHE")}
    env.update(PYTHONPATH=os.pathsep.join([str(ROOT), env.get("PYTHONPATH", "")]), RIGKIT_CACHE_DIR=str(cache))
    env["RIGKIT_AOT_BUILD"] = "0"
    env.update(extra)
    return env


def _python(code: str, env: dict[str, str], *args: str) -> str:
    result = subprocess.run(
        [sys.executable, "-c", code, *args], env=env, capture_output=True, text=True, timeout=900, cwd=ROOT
    )
    assert result.returncode == 0, f"child failed ({result.returncode}):\n{result.stderr[-3000:]}"
    return result.stdout.strip()


@pytest.fixture(scope="module")
def built(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A cache folder holding the AOT module of the start-up workload (and the rig's disk cache)."""
    if shutil.which(os.environ.get("CC", "cc")) is None and shutil.which("gcc") is None:
        missing("a C compiler (numba.pycc links the ahead-of-time module with it)")
    if importlib.util.find_spec("numba.pycc") is None:  # found, not imported: no deprecation notice
        missing("numba.pycc (numba dropped it? the kernels keep the JIT)")
    cache = tmp_path_factory.mktemp("aot-cache")
    out = _python(BUILD, _env(cache))
    assert int(out.split()[0]) > 5, out
    return cache


def _frame(cache: Path, tmp: Path, name: str, **extra: str) -> tuple[np.ndarray, str]:
    path = tmp / f"{name}.npy"
    out = _python(FRAME, _env(cache, **extra), str(path))
    return np.load(path), out


def test_start_up_imports_no_numba_and_matches_the_jit_to_the_bit(built: Path, tmp_path: Path) -> None:
    aot, aot_modules = _frame(built, tmp_path, "aot")
    # no numba, no scipy subpackage, no glTF code: the first frame reads no file
    assert aot_modules == "False [] []", f"the start-up imported {aot_modules}"
    jitted, jit_modules = _frame(built, tmp_path, "jit", RIGKIT_AOT="0")
    assert jit_modules.startswith("True"), "RIGKIT_AOT=0 must use numba"
    assert np.isfinite(aot).all()
    assert np.array_equal(aot, jitted), f"AOT and JIT differ by up to {np.abs(aot - jitted).max():.3g}"


def test_the_module_holds_what_python_called_not_the_helpers_compiled_into_callers(built: Path) -> None:
    (manifest,) = (built / "aot").glob("rigkit_aot_*.json")
    names = set(json.loads(manifest.read_text())["kernels"])
    assert "ik.fabrik.solve_chain_limited" in names  # the rig calls it from Python
    # compiled into solve_chain_limited only: an entry point would serve nothing but py_func
    assert not names & {"ik.fabrik._put", "ik.fabrik._row", "ik.fabrik._sub", "ik.fabrik._unit"}, names


def test_a_stale_module_is_never_loaded(built: Path, tmp_path: Path) -> None:
    stale = tmp_path / "cache"
    shutil.copytree(built, stale)
    (manifest,) = (stale / "aot").glob("rigkit_aot_*.json")
    data = json.loads(manifest.read_text())
    data["digest"] = "0" * 64  # built by other source, numba or CPU
    manifest.write_text(json.dumps(data))
    frame, modules = _frame(stale, tmp_path, "stale")
    assert modules.startswith("True"), "a stale module must leave every kernel to the JIT"
    fresh, _ = _frame(built, tmp_path, "fresh")
    assert np.array_equal(frame, fresh)


def test_arguments_of_another_type_take_the_jit_without_a_crash(built: Path) -> None:
    assert _python(GUARD, _env(built)) == "True"


def test_another_source_digest_names_another_module(monkeypatch: pytest.MonkeyPatch) -> None:
    name, _, _ = jit.aot_paths(Path("/x"))
    jit.aot_digest.cache_clear()
    monkeypatch.setattr(jit.cache, "code_digest", lambda: "an edited source")
    try:
        other, _, _ = jit.aot_paths(Path("/x"))
    finally:
        jit.aot_digest.cache_clear()
    assert other != name


def _zoo() -> list[object]:
    a = np.arange(12.0).reshape(3, 4)
    ro = a.copy()
    ro.setflags(write=False)
    unaligned = np.frombuffer(b"\0" + a.tobytes(), dtype=np.float64, offset=1, count=12).reshape(3, 4)
    return [
        a,
        a.T,
        a[:, ::2],
        a[0],
        a[:, 0],
        ro,
        unaligned,
        a.astype(np.float32),
        a.astype(np.int32),
        a.astype(np.int64),
        a.astype(np.bool_),
        np.zeros((2, 2, 2)),
        np.zeros(0),
        1.0,
        np.float64(1.0),
        np.float32(1.0),
        1,
        np.int64(1),
        np.int32(1),
        True,
        np.bool_(True),
        1j,
        None,
        (1.0, 2.0),
        (1.0, 2),
        (a, 1.0),
    ]


def _aligned(v: object) -> bool:
    return not isinstance(v, np.ndarray) or bool(v.flags.aligned)


def test_type_key_is_equal_exactly_when_numba_types_are() -> None:
    import numba

    values = _zoo()
    keys = [type_key(v) for v in values]
    types_ = [numba.typeof(v) for v in values]
    assert None not in keys
    for i in range(len(values)):
        for j in range(len(values)):
            same_type = types_[i] == types_[j]
            if keys[i] == keys[j]:  # the guard's safety: one key, one numba type
                assert same_type, (values[i], values[j], types_[i], types_[j])
            elif _aligned(values[i]) == _aligned(values[j]):
                # numba types an unaligned array like an aligned one; the key is stricter
                # (such an array takes the JIT), otherwise they agree
                assert not same_type, (values[i], values[j], types_[i])


def test_the_build_maps_numba_types_to_the_same_keys() -> None:
    import numba

    for v in filter(_aligned, _zoo()):
        if isinstance(v, tuple):  # the build leaves tuple arguments to the JIT (pycc misreads them)
            assert signature_key((numba.typeof(v),), "zoo") is None, v
            continue
        assert signature_key((numba.typeof(v),), "zoo") == (type_key(v),), v
    assert type_key([1.0]) is None and type_key("s") is None and type_key(1 << 70) is None
    # numba refuses a big-endian array; its key matches no compiled entry, so the JIT says so
    assert type_key(np.zeros(2, ">f8")) != type_key(np.zeros(2))


@kernel
def _inner(x: float) -> float:
    return 2.0 * x


@kernel
def _outer(a: np.ndarray) -> float:
    s = 0.0
    for v in a:
        s += _inner(v)  # a kernel called from compiled code: numba types the lazy object
    return s


def test_kernels_call_kernels_and_keep_their_python_function() -> None:
    assert isinstance(_outer, jit.Kernel)
    assert _outer(np.arange(4.0)) == 12.0 == _outer.py_func(np.arange(4.0))
    # the inner kernel was compiled through its dispatcher, for the outer one's float64 calls
    inner = cast(jit.Kernel, _inner)
    assert len(_outer.signatures) == 1 and [tuple(map(str, sig)) for sig in inner.signatures] == [("float64",)]
    assert not _outer.aot_eligible  # a test module's source does not key the AOT module


def test_no_background_compile_when_off_or_failed_before(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    from rigkit.cli.compile import build_in_background

    monkeypatch.setenv("RIGKIT_CACHE_DIR", str(tmp_path))
    monkeypatch.delenv("RIGKIT_CACHE", raising=False)
    monkeypatch.setenv("RIGKIT_AOT_BUILD", "0")
    assert not build_in_background()
    monkeypatch.delenv("RIGKIT_AOT_BUILD")
    monkeypatch.setenv("RIGKIT_AOT", "0")
    assert not build_in_background()
    monkeypatch.delenv("RIGKIT_AOT")
    _, ext, _ = jit.aot_paths()
    ext.parent.mkdir(parents=True)
    ext.with_suffix(".failed").write_text("rigkit compile: no C compiler\n")
    assert not build_in_background()  # it failed for this install: not after every demo
    assert list(ext.parent.iterdir()) == [ext.with_suffix(".failed")]
