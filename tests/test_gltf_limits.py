"""The glTF reader's limits: stated (``Limits``), raisable, and enforced before allocation."""

from __future__ import annotations

import base64
import json
import os
import subprocess
import sys
import textwrap
import tracemalloc
from pathlib import Path

import numpy as np
import pytest

from rigkit.errors import GLTFError
from rigkit.gltf import load_character
from rigkit.gltf.accessors import BufferBuilder
from rigkit.gltf.container import Document
from rigkit.gltf.load import DEFAULT_LIMITS, Limits
from rigkit.gltf.uris import load_uri

ROOT = Path(__file__).resolve().parents[1]


def _triangle(b: BufferBuilder, *, skinned: bool = False, targets: int = 0, scale: float = 1.0) -> dict:
    """One triangle primitive (optionally skinned to joint 0, with morph targets) as a mesh."""
    pos = b.add_accessor(np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0]], np.float32) * np.float32(scale), minmax=True)
    prim: dict = {"attributes": {"POSITION": pos}}
    if skinned:
        prim["attributes"]["JOINTS_0"] = b.add_accessor(np.zeros((3, 4), np.uint16))
        prim["attributes"]["WEIGHTS_0"] = b.add_accessor(np.tile(np.float32([1, 0, 0, 0]), (3, 1)))
    if targets:
        prim["targets"] = [
            {"POSITION": b.add_accessor(np.full((3, 3), 0.1 * (k + 1), np.float32), minmax=True)}
            for k in range(targets)
        ]
    return {"primitives": [prim]}


def _write(path: Path, doc: dict, b: BufferBuilder | None = None) -> Path:
    doc = {"asset": {"version": "2.0"}, **doc}
    if b is not None:
        blob = b.blob()
        uri = "data:application/octet-stream;base64," + base64.b64encode(blob).decode()
        doc.update(buffers=[{"byteLength": len(blob), "uri": uri}], bufferViews=b.views, accessors=b.accessors)
    path.write_text(json.dumps(doc))
    return path


def _instancing_bomb(path: Path, instances: int) -> Path:
    """A tiny file: one mesh of 87,381 zero-filled vertices (no bytes behind them) used by many nodes."""
    count = (1 << 20) // 12  # the most a zero-filled accessor may declare in a small file
    doc = {
        "accessors": [{"componentType": 5126, "type": "VEC3", "count": count}],
        "meshes": [{"primitives": [{"attributes": {"POSITION": 0}}]}],
        "nodes": [{"mesh": 0} for _ in range(instances)],
        "scenes": [{"nodes": list(range(instances))}],
    }
    return _write(path, doc)


def _peak_bytes(load, limit: int | None = None) -> int:
    """Peak memory numpy and Python allocate while ``load()`` runs (tracemalloc sees both).

    With ``limit``, fails the test as soon as the peak passes it, whatever ``load`` raises.
    A memory bound says "refused before decoding" without timing anything.
    """
    tracemalloc.start()
    try:
        try:
            load()
        finally:
            peak = tracemalloc.get_traced_memory()[1]
            if limit is not None:
                assert peak < limit, f"peak {peak:,} bytes"
    finally:
        tracemalloc.stop()
    return peak


# --- scene totals ------------------------------------------------------------------------


@pytest.mark.parametrize("instances", [100, 1000])
def test_instanced_mesh_fails_at_once_naming_the_limit(tmp_path, instances):
    path = _instancing_bomb(tmp_path / "bomb.gltf", instances)
    if instances == 100:
        assert path.stat().st_size < 2048
    with pytest.raises(GLTFError, match=r"Limits\.vertices = 5,000,000; raise it with load_character") as e:
        _peak_bytes(lambda: load_character(path), limit=64 << 20)  # refused from the declared counts
    assert "\n" not in str(e.value) and str(path) in str(e.value)
    assert f"{instances * ((1 << 20) // 12):,}" in str(e.value)


def test_instancing_bomb_under_a_small_address_space(tmp_path):
    """With the address space capped ~300 MB above the interpreter's, the bomb still fails cleanly."""
    path = _instancing_bomb(tmp_path / "bomb.gltf", 1000)
    script = textwrap.dedent(
        f"""
        import resource, sys
        from rigkit.errors import GLTFError
        from rigkit.gltf import load_character
        with open("/proc/self/status") as f:
            vm = next(int(line.split()[1]) * 1024 for line in f if line.startswith("VmSize:"))
        cap = vm + (300 << 20)
        resource.setrlimit(resource.RLIMIT_AS, (cap, cap))
        try:
            load_character({str(path)!r})
        except GLTFError as exc:
            print("GLTFError", exc)
            sys.exit(0)
        except MemoryError:
            print("MemoryError")
            sys.exit(3)
        sys.exit(2)
        """
    )
    if not Path("/proc/self/status").exists():
        pytest.skip("needs /proc to size the address-space cap")
    env = {**os.environ, "PYTHONPATH": str(ROOT), "OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1"}
    r = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=120, env=env)
    assert r.returncode == 0, r.stdout + r.stderr
    assert "Limits.vertices" in r.stdout


def test_many_zero_filled_morph_targets_fail_before_decoding_gigabytes(tmp_path):
    count, targets = (1 << 20) // 12, 1100  # each target's zeros are 2 MiB decoded; 2.3 GB together
    accessors = [{"componentType": 5126, "type": "VEC3", "count": count} for _ in range(targets + 1)]
    prim = {"attributes": {"POSITION": 0}, "targets": [{"POSITION": t + 1} for t in range(targets)]}
    doc = {"accessors": accessors, "meshes": [{"primitives": [prim], "weights": [1.0] * targets}]}
    path = _write(tmp_path / "morphs.gltf", {**doc, "nodes": [{"mesh": 0}]})
    with pytest.raises(
        GLTFError, match=r"meshes\[0\]\.primitives\[0\]\.targets\[\d+\]\.POSITION .* Limits\.decoded_bytes"
    ):
        _peak_bytes(lambda: load_character(path), limit=(1 << 30) + (64 << 20))  # the decode budget, not 2.3 GB


def test_limits_are_raisable_and_each_total_is_checked(tmp_path):
    b = BufferBuilder()
    mesh = _triangle(b, targets=2)
    nodes = [{"mesh": 0} for _ in range(4)]
    path = _write(tmp_path / "four.gltf", {"meshes": [mesh], "nodes": nodes, "scenes": [{"nodes": [0, 1, 2, 3]}]}, b)
    assert load_character(path).n_faces == 4
    checks = [
        ("vertices", 11, 12),
        ("triangles", 3, 4),
        ("morph_targets", 7, 8),
        ("nodes", 3, 4),
        ("decoded_bytes", 71, 72),
    ]
    for name, value, total in checks:
        with pytest.raises(GLTFError, match=rf"{total:,} is more than Limits\.{name} = {value:,}; raise it"):
            load_character(path, limits=Limits(**{name: value}))
    exact = Limits(vertices=12, triangles=4, morph_targets=8, nodes=4, decoded_bytes=72)
    assert load_character(path, limits=exact).n_faces == 4
    with pytest.raises(GLTFError, match=r"Limits\.bytes"):
        load_character(path, limits=Limits(bytes=100))
    with pytest.raises(Exception, match="positive"):
        Limits(vertices=0)


def test_defaults_are_documented_and_met_by_no_real_character():
    assert Limits() == DEFAULT_LIMITS
    doc = Limits.__doc__ or ""
    for name in ("vertices", "triangles", "morph_targets", "joints", "nodes", "bytes", "decoded_bytes", "depth"):
        assert name in doc
    from support.gltf_build import shared_model

    for name in ("CesiumMan.glb", "Fox.glb", "RiggedFigure.glb", "RiggedSimple.glb", "SimpleSkin.gltf"):
        load_character(shared_model(name))  # skips when the models folder is absent


# --- files -------------------------------------------------------------------------------


def _run_isolated(code: str) -> subprocess.CompletedProcess:
    """Run ``code`` in a subprocess so that a reader hanging on a FIFO fails the test instead of hanging it."""
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60, env=env)


@pytest.mark.skipif(not hasattr(os, "mkfifo"), reason="needs FIFOs")
def test_fifo_buffer_and_fifo_file_are_refused_not_hung_on(tmp_path):
    os.mkfifo(tmp_path / "pipe.bin")
    gltf = _write(tmp_path / "m.gltf", {"buffers": [{"byteLength": 12, "uri": "pipe.bin"}]})
    os.mkfifo(tmp_path / "pipe.glb")
    code = textwrap.dedent(
        f"""
        from rigkit.errors import GLTFError
        from rigkit.gltf import load_character
        for p in ({str(gltf)!r}, {str(tmp_path / "pipe.glb")!r}):
            try:
                load_character(p)
            except GLTFError as exc:
                print(exc)
        """
    )
    r = _run_isolated(code)
    lines = r.stdout.splitlines()
    assert r.returncode == 0 and len(lines) == 2, r.stdout + r.stderr
    assert "buffers[0]: 'pipe.bin' is not a regular file" in lines[0]
    assert "pipe.glb: is not a regular file" in lines[1]


def test_a_file_larger_than_byte_length_is_read_only_as_far_as_needed(tmp_path):
    big = tmp_path / "big.bin"
    with open(big, "wb") as f:
        f.truncate(3 << 30)  # 3 GiB, sparse: reading it all would take gigabytes
        f.seek(0)
        f.write(b"abcdefgh")
    data, mime = load_uri("big.bin", tmp_path, "m.gltf", "buffers[0]", length=8)
    assert data == b"abcdefgh" and mime is None
    # Through the loader the 3 GiB file is never read whole: refused against the read budget
    # while read_document reads buffer files whole, read only as far as byteLength once it
    # passes length=byteLength to load_uri (then the file just has no meshes).
    gltf = _write(tmp_path / "m.gltf", {"buffers": [{"byteLength": 8, "uri": "big.bin"}]})
    over = r"buffers\[0\]: reading 3,221,225,472 bytes of 'big.bin' goes over Limits\.bytes"
    with pytest.raises(GLTFError, match=rf"{over}|the scene has no mesh primitives"):
        _peak_bytes(lambda: load_character(gltf), limit=64 << 20)


def test_image_files_count_towards_the_bytes_read(tmp_path):
    from support.gltf_build import tiny_png

    (tmp_path / "skin.png").write_bytes(tiny_png() + b"\0" * 5000)
    b = BufferBuilder()
    mesh = _triangle(b)
    mesh["primitives"][0]["material"] = 0
    doc = {
        "meshes": [mesh],
        "nodes": [{"mesh": 0}],
        "materials": [{"pbrMetallicRoughness": {"baseColorTexture": {"index": 0}}}],
        "textures": [{"source": 0}],
        "images": [{"uri": "skin.png"}],
    }
    path = _write(tmp_path / "textured.gltf", doc, b)
    assert load_character(path).materials[0].base_color_texture is not None
    budget = path.stat().st_size + 1000
    with pytest.raises(GLTFError, match=r"images\[0\]: reading .* bytes of 'skin.png' goes over Limits\.bytes"):
        load_character(path, limits=Limits(bytes=budget))


# --- depth and sharing -------------------------------------------------------------------


def _chain(path: Path, depth: int, *, reverse: bool = False) -> Path:
    """A skinned triangle bound to a ``depth``-long joint chain; nodes listed parent-first or child-first."""
    b = BufferBuilder()
    mesh = _triangle(b, skinned=True)
    order = list(range(depth))  # chain position → node index
    if reverse:
        order = order[::-1]
    nodes: list[dict] = [{} for _ in range(depth)]
    for level in range(depth):
        node = nodes[order[level]]
        node.update(name=f"j{level}", translation=[0.0, 0.01, 0.0])
        if level + 1 < depth:
            node["children"] = [order[level + 1]]
    nodes.append({"mesh": 0, "skin": 0})
    doc = {
        "meshes": [mesh],
        "nodes": nodes,
        "skins": [{"joints": order}],
        "scenes": [{"nodes": [order[0], depth]}],
    }
    return _write(path, doc, b)


@pytest.mark.parametrize("reverse", [False, True])
def test_deep_joint_chains_load_or_fail_cleanly(tmp_path, reverse):
    c = load_character(_chain(tmp_path / "deep.gltf", 1100, reverse=reverse))
    assert c.skeleton is not None and len(c.skeleton.names) == 1100
    too_deep = _chain(tmp_path / "deeper.gltf", DEFAULT_LIMITS.depth + 10, reverse=reverse)
    with pytest.raises(GLTFError, match=r"depth in the hierarchy: 4,(097|106) is more than Limits\.depth = 4,096"):
        load_character(too_deep)
    assert len(load_character(too_deep, limits=Limits(depth=5000)).skeleton.names) == 4106


def test_meshes_down_a_deep_hierarchy_find_their_joint_in_linear_time(tmp_path):
    """4,000 nested mesh nodes under one joint: each finds the joint without walking up the chain."""
    depth = 4000
    b = BufferBuilder()
    meshes = [_triangle(b, skinned=True), _triangle(b)]
    nodes: list[dict] = [{"name": "root", "children": [1]}]
    for i in range(1, depth):
        nodes.append({"mesh": 1, "translation": [0.0, 0.001, 0.0], **({"children": [i + 1]} if i + 1 < depth else {})})
    nodes.append({"mesh": 0, "skin": 0})
    doc = {"meshes": meshes, "nodes": nodes, "skins": [{"joints": [0]}], "scenes": [{"nodes": [0, depth]}]}
    path = _write(tmp_path / "nested.gltf", doc, b)
    c = load_character(path)  # iterative: no RecursionError at 4,000 levels
    assert c.n_faces == depth and c.joints is not None and not c.joints.any()
    assert c.vertices[:, 1].max() == pytest.approx(1 + 0.001 * (depth - 1))


def test_shared_accessors_and_morph_targets_are_decoded_once(tmp_path, monkeypatch):
    b = BufferBuilder()
    mesh = _triangle(b, targets=3)
    mesh["weights"] = [0.5, 0.25, 1.0]
    mesh["primitives"] = mesh["primitives"] * 4  # four primitives share every accessor
    n = 50
    doc = {"meshes": [mesh], "nodes": [{"mesh": 0} for _ in range(n)], "scenes": [{"nodes": list(range(n))}]}
    path = _write(tmp_path / "shared.gltf", doc, b)
    calls: dict[object, int] = {}
    original = Document.accessor

    def counting(self, index, where):
        calls[index] = calls.get(index, 0) + 1
        return original(self, index, where)

    monkeypatch.setattr(Document, "accessor", counting)
    c = load_character(path)
    assert c.n_faces == 4 * n
    assert calls == dict.fromkeys(range(4), 1)  # POSITION and three targets, once each
    np.testing.assert_allclose(c.vertices[0], [0.4, 0.4, 0.4])  # 0.5·0.1 + 0.25·0.2 + 1·0.3 per axis


# --- magnitudes --------------------------------------------------------------------------


def test_coordinates_beyond_the_bound_are_refused_naming_where(tmp_path):
    b = BufferBuilder()
    mesh = _triangle(b)
    far = _write(tmp_path / "far.gltf", {"meshes": [mesh], "nodes": [{"mesh": 0, "translation": [2e12, 0, 0]}]}, b)
    with pytest.raises(GLTFError, match=r"nodes\[0\]'s world transform has an entry beyond 1e\+12"):
        load_character(far)
    assert load_character(far, limits=Limits(coordinate=1e13)).vertices[:, 0].min() == 2e12
    b = BufferBuilder()
    huge = _write(tmp_path / "huge.gltf", {"meshes": [_triangle(b, scale=1e13)], "nodes": [{"mesh": 0}]}, b)
    with pytest.raises(GLTFError, match=r"meshes\[0\]\.primitives\[0\] under nodes\[0\] has world coordinates beyond"):
        load_character(huge)
    nested = [{"children": [1], "scale": [1e9] * 3}, {"mesh": 0, "scale": [1e9] * 3}]
    b = BufferBuilder()
    deep = _write(tmp_path / "nested.gltf", {"meshes": [_triangle(b)], "nodes": nested, "scenes": [{"nodes": [0]}]}, b)
    with pytest.raises(GLTFError, match=r"nodes\[1\]'s world transform"):
        load_character(deep)


@pytest.mark.parametrize(
    ("matrix", "what"),
    [
        (np.zeros((4, 4)), r"is singular \(all zero\)"),
        (np.diag([1.0, 0.0, 1.0, 1.0]), "is singular"),
        (np.diag([1.0, 1.0, 1.0, 1.0]) * 1e13, "has an entry beyond 1e"),
    ],
)
def test_bad_inverse_bind_matrices_are_refused_naming_the_joint(tmp_path, matrix, what):
    b = BufferBuilder()
    mesh = _triangle(b, skinned=True)
    ibm = np.stack([np.eye(4), matrix]).astype(np.float32)
    acc = b.add_accessor(ibm)
    nodes = [{"name": "hip", "children": [1]}, {"name": "knee"}, {"mesh": 0, "skin": 0}]
    doc = {"meshes": [mesh], "nodes": nodes, "skins": [{"joints": [0, 1], "inverseBindMatrices": acc}]}
    path = _write(tmp_path / "ibm.gltf", {**doc, "scenes": [{"nodes": [0, 2]}]}, b)
    with pytest.raises(GLTFError, match=rf"skins\[0\]\.inverseBindMatrices\[1\] of joint nodes\[1\] 'knee' {what}"):
        load_character(path)


def test_a_small_uniform_scale_is_not_singular(tmp_path):
    b = BufferBuilder()
    mesh = _triangle(b, skinned=True)
    acc = b.add_accessor(np.diag([0.001, 0.001, 0.001, 1.0]).astype(np.float32)[None])
    doc = {"meshes": [mesh], "nodes": [{"name": "root"}, {"mesh": 0, "skin": 0}]}
    path = _write(tmp_path / "small.gltf", {**doc, "skins": [{"joints": [0], "inverseBindMatrices": acc}]}, b)
    assert load_character(path).skeleton is not None
