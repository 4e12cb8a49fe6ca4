"""A seeded, bounded fuzz suite: mutated characters and rig files through the real command line.

Every case is a file mutated from a development character (``tests/support/models.py``) or
from the default character (``rigkit sample``), or a mutated rig file, run as
``rigkit info|bake|render``. For every case the command must exit 0, or exit 2 with exactly
one line on stderr starting ``rigkit: error:`` (no traceback, no warning printed), within
the wall-time cap, under the address-space cap, and leave no temporary file behind.

The cases run in a few child processes (``resource.setrlimit(RLIMIT_AS)``), each calling
``rigkit.cli.main`` once per case with an alarm as the per-case time cap, so that hundreds
of cases cost one interpreter start; a handful of cases also run as real ``python -m
rigkit`` processes. The seed is fixed (``RIGKIT_FUZZ_SEED`` changes it) and
``RIGKIT_FUZZ_CASES`` multiplies the case counts for long local runs. The outcomes by
class are printed (``pytest -s``) and asserted.
"""

from __future__ import annotations

import base64
import collections
import json
import os
import random
import struct
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from rigkit import atomic
from support.models import model_path

SEED = int(os.environ.get("RIGKIT_FUZZ_SEED", "20261218"))
SCALE = float(os.environ.get("RIGKIT_FUZZ_CASES", "1"))
MEMORY_CAP = 3 << 30  # bytes of address space per child: no real character needs near this
CASE_SECONDS = 60  # wall time per case (the alarm in the driver); a normal case takes under 1 s
MODELS = ["CesiumMan.glb", "RiggedSimple.glb", "RiggedFigure.glb", "SimpleSkin.gltf", "AnimatedMorphCube.glb"]

# The driver: run rigkit.cli.main per case, record exit code, stderr, and escaped exceptions.
DRIVER = textwrap.dedent(
    """
    import contextlib, io, json, os, resource, signal, sys, traceback, warnings
    cap, seconds, cases_file = int(sys.argv[1]), int(sys.argv[2]), sys.argv[3]
    resource.setrlimit(resource.RLIMIT_AS, (cap, cap))
    warnings.simplefilter("always")  # a warning printed in any case is seen in that case
    from rigkit.cli.main import main

    class Timeout(BaseException):
        pass

    def alarm(signum, frame):
        raise Timeout()

    signal.signal(signal.SIGALRM, alarm)
    results = []
    for case in json.load(open(cases_file)):
        out, err = io.StringIO(), io.StringIO()
        os.chdir(case["cwd"])
        signal.alarm(seconds)
        try:
            with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
                code = main(case["argv"])
        except Timeout:
            code = "timeout"
        except BaseException:
            code = "exception"
            err.write(traceback.format_exc())
        finally:
            signal.alarm(0)
        results.append({"code": code, "stderr": err.getvalue()[-4000:]})
    json.dump(results, sys.stdout)
    """
)


# --- mutations ------------------------------------------------------------------------------

HOSTILE = [
    None, True, False, 0, -1, 1, 2, 3, 7, 255, 65535, 2**31, 2**63, -(2**63), 1e308, -1e308, 1e-320, 0.5,
    "", "x", "../x", "/dev/zero", "data:,", "nope.bin", [], [0], [-1], [1e308, 1e308, 0, 0], {}, {"x": 1},
    [None], [[]], "LINEAR", "STEP", "CUBICSPLINE", "translation", "rotation", "weights", "matrix",
]  # fmt: skip


def read_gltf(path: Path) -> tuple[dict, bytes | None]:
    """JSON and BIN chunk of a .glb, or the JSON of a .gltf (written here by hand, not by rigkit)."""
    data = path.read_bytes()
    if data[:4] != b"glTF":
        return json.loads(data), None
    n = struct.unpack_from("<I", data, 12)[0]
    js = json.loads(data[20 : 20 + n])
    rest = data[20 + n :]
    return js, (rest[8 : 8 + struct.unpack_from("<I", rest, 0)[0]] if len(rest) >= 8 else None)


def write_glb(path: Path, js: dict, blob: bytes | None) -> None:
    text = json.dumps(js).encode()
    text += b" " * (-len(text) % 4)
    body = struct.pack("<I4s", len(text), b"JSON") + text
    if blob is not None:
        blob = blob + b"\0" * (-len(blob) % 4)
        body += struct.pack("<I4s", len(blob), b"BIN\0") + blob
    path.write_bytes(struct.pack("<4sII", b"glTF", 2, 12 + len(body)) + body)


def leaves(node: object, prefix: tuple = ()) -> list[tuple]:
    """Every path to a value inside the JSON (objects and lists included)."""
    out = [prefix]
    if isinstance(node, dict):
        for k, v in node.items():
            out += leaves(v, (*prefix, k))
    elif isinstance(node, list):
        for i, v in enumerate(node[:64]):  # long arrays: their first entries stand for the rest
            out += leaves(v, (*prefix, i))
    return out


def set_at(js: dict, path: tuple, value: object) -> None:
    node: object = js
    for k in path[:-1]:
        node = node[k]  # type: ignore[index]
    node[path[-1]] = value  # type: ignore[index]


def mutate_json(rng: random.Random, js: dict, under: str | None = None) -> None:
    """Replace 1–3 values (anywhere, or under one top-level field) by hostile ones, or delete one."""
    paths = [p for p in leaves(js) if p and (under is None or p[0] == under)]
    for _ in range(rng.randint(1, 3)):
        if not paths:
            return
        path = rng.choice(paths)
        try:
            if rng.random() < 0.15 and isinstance(path[-1], str):
                parent: object = js
                for k in path[:-1]:
                    parent = parent[k]  # type: ignore[index]
                del parent[path[-1]]  # type: ignore[attr-defined]
            else:
                set_at(js, path, rng.choice(HOSTILE))
        except (KeyError, IndexError, TypeError):
            pass  # an earlier mutation already replaced a parent of this path
        paths = [p for p in leaves(js) if p and (under is None or p[0] == under)]


def flip_bytes(rng: random.Random, data: bytes, k: int | None = None) -> bytes:
    b = bytearray(data)
    for _ in range(k or rng.randint(1, 16)):
        if b:
            b[rng.randrange(len(b))] = rng.randrange(256)
    return bytes(b)


def case_files(rng: random.Random, source: Path, folder: Path, klass: str, n: int) -> list[Path]:
    """``n`` mutants of ``source`` of one class, written into ``folder``."""
    js0, blob0 = read_gltf(source)
    out = []
    for k in range(n):
        js, blob = json.loads(json.dumps(js0)), blob0
        path = folder / f"{source.stem}-{klass}-{k}.glb"
        if klass == "json":
            mutate_json(rng, js)
        elif klass == "animation" and js.get("animations"):
            mutate_json(rng, js, "animations")
        elif klass == "animation":
            js["animations"] = [{"samplers": [{"input": 0, "output": 0}], "channels": [{"sampler": 0, "target": {}}]}]
            mutate_json(rng, js, "animations")
        elif klass == "binary" and blob is not None:
            blob = flip_bytes(rng, blob, rng.randint(1, 200))
        elif klass == "uri":
            kinds = [("buffers", b) for b in range(len(js.get("buffers", [])))] + [
                ("images", i) for i in range(len(js.get("images", [])))
            ]
            if kinds:
                field, i = rng.choice(kinds)
                js[field][i]["uri"] = rng.choice(
                    ["../secret.bin", "/dev/zero", "pipe.bin", "nope.bin", "%2e%2e/x", "data:;base64,@@", "a\0b",
                     "http://example.com/x.bin", "data:application/octet-stream;base64,AAAA", "folder"]
                )  # fmt: skip
                js[field][i].pop("bufferView", None)
        elif klass == "texture":
            images = js.get("images", [])
            png = base64.b64encode(flip_bytes(rng, _png_header(rng), rng.randint(0, 4))).decode()
            uri = f"data:image/png;base64,{png}"
            if images:
                images[rng.randrange(len(images))] = {"uri": uri}
            else:
                js["images"] = [{"uri": uri}]
                js["textures"] = [{"source": 0}]
        if klass == "bytes":
            write_glb(path, js, blob)
            data = path.read_bytes()
            data = data[: rng.randrange(len(data))] if rng.random() < 0.5 else flip_bytes(rng, data)
            path.write_bytes(data)
        else:
            write_glb(path, js, blob)
        out.append(path)
    return out


def _png_header(rng: random.Random) -> bytes:
    """A PNG whose header claims a random (often huge) size over a tiny or missing body."""
    import zlib

    w, h = rng.choice([(1, 1), (4, 4), (20000, 20000), (0, 5), (1 << 31, 1)])

    def chunk(kind: bytes, data: bytes) -> bytes:
        return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data))

    ihdr = struct.pack(">IIBBBBB", w, h, 8, rng.choice([2, 3, 6]), 0, 0, 0)
    body = chunk(b"IHDR", ihdr[: rng.choice([13, 13, 13, 5])])
    if rng.random() < 0.5:
        body += chunk(b"PLTE", bytes(rng.choice([3, 4, 768])))
    body += chunk(b"IDAT", zlib.compress(bytes(rng.randrange(1, 4096))))
    return b"\x89PNG\r\n\x1a\n" + body + chunk(b"IEND", b"")


RIG_VALUES = {
    "number": ["-1", "0", "1", "2", "3", "0.5", "1e300", "1e-300", "nan", "inf", "-inf", "1e9", "100000", "0.0001"],
    "string": ['"tail_12"', '"tail_11"', '"tail_00"', '"bogus"', '""', '"skin"', '"pca"', '"harmonic"', '"cubic"'],
    "array": ["[]", "[1, 2]", "[[0, 0, 0]]", "[0, 1, 1e9]", "[[1e154, 0, 0]]", "[nan, 0, 0]", "[1, 0]", "[0, 0, 0]"],
    "other": ["true", "{}", '"../x.glb"', '"/dev/zero"', "[true]", '"1"'],
}
RIG_KEYS = ["fps", "duration", "keys", "cone", "pole", "root", "tip", "times", "hinge", "tolerance", "degree"]


def _kind(value: str) -> str:
    v = value.split("#", 1)[0].strip()
    return (
        "string"
        if v.startswith('"')
        else "array"
        if v.startswith("[")
        else "number"
        if v[:1] in "-.0123456789"
        else "other"
    )


def mutate_rig(rng: random.Random, text: str) -> str:
    """Replace a value (mostly by one of its own kind), delete a line, or add a key or a table."""
    lines = text.splitlines()
    for _ in range(1 if rng.random() < 0.7 else 2):
        editable = [i for i, line in enumerate(lines) if "=" in line and not line.lstrip().startswith("#")]
        i = rng.choice(editable)
        key, value = (x.strip() for x in lines[i].split("=", 1))
        r = rng.random()
        if r < 0.75:
            kind = _kind(value) if rng.random() < 0.8 else rng.choice(list(RIG_VALUES))
            lines[i] = f"{key} = {rng.choice(RIG_VALUES[kind])}"
        elif r < 0.85:
            del lines[i]
        elif r < 0.95:
            kind = rng.choice(list(RIG_VALUES))
            lines.insert(i, f"{rng.choice(RIG_KEYS)} = {rng.choice(RIG_VALUES[kind])}")
        else:
            lines.insert(i, rng.choice(["[[chain]]", "[ik]", "[bake]", "x = " + "[" * 200 + "]" * 200]))
    return "\n".join(lines) + "\n"


# --- running --------------------------------------------------------------------------------


def run_batch(cases: list[dict], tmp_path: Path, timeout: float) -> list[dict]:
    cases_file = tmp_path / f"cases-{len(list(tmp_path.glob('cases-*')))}.json"
    cases_file.write_text(json.dumps(cases))
    env = {**os.environ, "RIGKIT_GL": os.environ.get("RIGKIT_GL", "egl")}
    r = subprocess.run(
        [sys.executable, "-c", DRIVER, str(MEMORY_CAP), str(CASE_SECONDS), str(cases_file)],
        capture_output=True,
        text=True,
        timeout=timeout,
        env=env,
    )
    assert r.returncode == 0, f"the fuzz driver died ({r.returncode}): {r.stderr[-3000:]}"
    return json.loads(r.stdout)


def verdict(result: dict, folder: Path) -> str:
    """``ok``, ``error`` (a clean one-line refusal), or what went wrong."""
    leftovers = [p.name for p in folder.rglob("*") if atomic.TEMP_MARK in p.name]
    if leftovers:
        return f"temporary left: {leftovers}"
    code, err = result["code"], result["stderr"]
    if code == 0:
        return "ok" if not err.strip() or not _stray(err) else f"exit 0 with stderr: {err[:300]!r}"
    if code == 2 and err.count("\n") == 1 and err.startswith("rigkit: error: ") and "Traceback" not in err:
        return "error"
    return f"exit {code}: {err[-1500:]}"


def _stray(err: str) -> bool:
    """stderr of a successful run may hold a progress line or a note, never a warning or traceback."""
    return "Traceback" in err or "Warning" in err or "rigkit: error" in err


def counts(n: int) -> int:
    return max(1, round(n * SCALE))


@pytest.fixture(scope="module")
def sample(tmp_path_factory) -> Path:
    """The default character as a file (``rigkit sample``, small detail for speed)."""
    from rigkit.cli.main import main

    path = tmp_path_factory.mktemp("sample") / "salamander.glb"
    assert main(["sample", "--out", str(path), "--detail", "0.25"]) == 0
    return path


def test_fuzz_characters_through_rigkit_info(tmp_path, sample, capsys):
    rng = random.Random(SEED)
    sources = [sample] + [model_path(name) for name in MODELS]
    plan = {"json": 8, "binary": 2, "bytes": 3, "uri": 2, "animation": 3, "texture": 1}
    folder = tmp_path / "cases"
    folder.mkdir()
    (folder / "folder").mkdir()
    os.mkfifo(folder / "pipe.bin")
    (tmp_path / "secret.bin").write_bytes(b"\0" * 4096)
    cases, classes = [], []
    for source in sources:
        for klass, n in plan.items():
            for path in case_files(rng, source, folder, klass, counts(n)):
                cases.append(
                    {"argv": ["info", str(path)] + (["--json"] if rng.random() < 0.3 else []), "cwd": str(folder)}
                )
                classes.append(klass)
    results = run_batch(cases, tmp_path, timeout=60 + 10 * len(cases))
    report(cases, classes, results, folder, capsys)


def test_fuzz_rig_files_through_rigkit_bake(tmp_path, sample, capsys):
    from rigkit.cli.main import main

    rng = random.Random(SEED + 1)
    folder = tmp_path / "rigs"
    folder.mkdir()
    char = folder / "salamander.glb"
    os.link(sample, char)
    base = folder / "base.toml"
    assert main(["init", str(char), "--out", str(base)]) == 0
    text = base.read_text()
    cases, classes = [], []
    for k in range(counts(24)):
        rig = folder / f"rig-{k}.toml"
        rig.write_text(mutate_rig(rng, text))
        out = folder / f"out-{k}.{rng.choice(['glb', 'gltf'])}"
        argv = ["bake", str(char), "--rig", str(rig), "--out", str(out), "--quiet", "--duration", "0.4", "--fps", "5"]
        cases.append({"argv": argv, "cwd": str(folder)})
        classes.append("rig file")
    results = run_batch(cases, tmp_path, timeout=60 + 20 * len(cases))
    report(cases, classes, results, folder, capsys)


def test_fuzz_animations_and_textures_through_rigkit_render(tmp_path, capsys):
    rng = random.Random(SEED + 2)
    folder = tmp_path / "render"
    folder.mkdir()
    cases, classes = [], []
    for name in ["CesiumMan.glb", "RiggedSimple.glb", "AnimatedMorphCube.glb"]:
        for klass in ("animation", "texture"):
            for path in case_files(rng, model_path(name), folder, klass, counts(3)):
                t = rng.choice(["0", "0.5", "1e9", "-1", "nan"])
                argv = ["render", str(path), "--out", str(path.with_suffix(".png")), "--size", "64x48", "--time", t]
                cases.append({"argv": argv, "cwd": str(folder)})
                classes.append(klass)
    results = run_batch(cases, tmp_path, timeout=60 + 20 * len(cases))
    report(cases, classes, results, folder, capsys)


def test_a_few_cases_as_real_processes_under_the_caps(tmp_path, sample):
    """The same contract for real ``python -m rigkit`` processes (limits, exit codes, stderr)."""
    rng = random.Random(SEED + 3)
    folder = tmp_path / "real"
    folder.mkdir()
    paths = case_files(rng, sample, folder, "json", 2) + case_files(rng, sample, folder, "bytes", 2)
    bomb = folder / "bomb.gltf"  # one mesh of 87,381 zero-filled vertices used by 1,000 nodes (about 15 GB)
    count = (1 << 20) // 12
    bomb.write_text(
        json.dumps(
            {
                "asset": {"version": "2.0"},
                "accessors": [{"componentType": 5126, "type": "VEC3", "count": count}],
                "meshes": [{"primitives": [{"attributes": {"POSITION": 0}}]}],
                "nodes": [{"mesh": 0} for _ in range(1000)],
                "scenes": [{"nodes": list(range(1000))}],
            }
        )
    )
    code = (
        f"import resource, runpy, sys; resource.setrlimit(resource.RLIMIT_AS, ({MEMORY_CAP}, {MEMORY_CAP})); "
        "sys.argv = ['rigkit', 'info', sys.argv[1]]; runpy.run_module('rigkit', run_name='__main__')"
    )
    for path in [*paths, bomb]:
        r = subprocess.run(
            [sys.executable, "-c", code, str(path)], capture_output=True, text=True, timeout=CASE_SECONDS
        )
        verdict_ = verdict({"code": r.returncode, "stderr": r.stderr}, folder)
        assert verdict_ in ("ok", "error"), f"{path.name}: {verdict_}"
    assert "Limits.vertices" in r.stderr  # the bomb is refused by its limit, before allocating


def report(cases: list[dict], classes: list[str], results: list[dict], folder: Path, capsys) -> None:
    table: dict[str, collections.Counter] = collections.defaultdict(collections.Counter)
    failures = []
    for case, klass, result in zip(cases, classes, results, strict=True):
        v = verdict(result, folder)
        table[klass]["ok" if v == "ok" else "error" if v == "error" else "FAIL"] += 1
        if v not in ("ok", "error"):
            failures.append(f"{' '.join(case['argv'])}: {v}")
    with capsys.disabled():
        print(f"\nfuzz {cases[0]['argv'][0]} (seed {SEED}): {len(cases)} cases")
        for klass, c in table.items():
            n = sum(c.values())
            print(f"  {klass:<10} {n:4d} cases: {c['ok']} exit 0, {c['error']} one-line errors, {c['FAIL']} failures")
    if os.environ.get("RIGKIT_FUZZ_SHOW"):
        with capsys.disabled():
            for case, result in zip(cases, results, strict=True):
                print(" ".join(case["argv"][:2]), "→", result["code"], result["stderr"].strip()[:600])
    assert not failures, f"{len(failures)} of {len(cases)} cases broke the contract:\n" + "\n".join(failures[:10])


def test_the_defects_the_fuzz_found_stay_fixed(tmp_path):
    """Found at RIGKIT_FUZZ_SEED=99, RIGKIT_FUZZ_CASES=4: numpy warnings printed before the answer."""
    import warnings

    import numpy as np

    from rigkit.errors import GLTFError
    from rigkit.gltf.accessors import BufferBuilder
    from rigkit.gltf.container import read_document, write_gltf
    from rigkit.gltf.load import node_matrix

    with warnings.catch_warnings():
        warnings.simplefilter("error")
        # a huge rotation quaternion: normalized without overflow (it was "overflow in dot")
        m = node_matrix({"rotation": [1e308, 1e308, 0, 0]}, "nodes[0]", "x.glb")
        expected = node_matrix({"rotation": [0.5**0.5, 0.5**0.5, 0, 0]}, "nodes[0]", "x.glb")
        np.testing.assert_allclose(m, expected, atol=1e-15)
        # signalling NaNs in float data: refused without an "invalid value in cast" warning
        b = BufferBuilder()
        b.add_accessor(np.frombuffer(struct.pack("<3I", 0x7F800001, 0, 0), np.float32).reshape(1, 3))
        path = tmp_path / "snan.glb"
        write_gltf(path, {"scenes": [{}]}, b)
        with pytest.raises(GLTFError, match="non-finite"):
            read_document(path).accessor(0, "accessors[0]")
