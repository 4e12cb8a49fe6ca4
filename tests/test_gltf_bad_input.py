"""Bad and hostile glTF input: one error type naming the file; a fuzzer finds nothing else."""

from __future__ import annotations

import json
import struct

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from rigkit.errors import GLTFError
from rigkit.gltf import load_character
from support.gltf_build import skinned_tube, write


def _glb(tmp_path, **kw) -> bytes:
    g, data, _ = skinned_tube(**kw)
    return write(g, data, tmp_path / "src.glb").read_bytes()


def _split(glb: bytes) -> tuple[dict, bytes]:
    jlen = struct.unpack_from("<I", glb, 12)[0]
    doc = json.loads(glb[20 : 20 + jlen])
    blen = struct.unpack_from("<I", glb, 20 + jlen)[0]
    return doc, glb[28 + jlen : 28 + jlen + blen]


def _join(doc: dict, binary: bytes) -> bytes:
    js = json.dumps(doc).encode()
    js += b" " * (-len(js) % 4)
    binary += b"\0" * (-len(binary) % 4)
    total = 12 + 8 + len(js) + 8 + len(binary)
    return (
        struct.pack("<4sII", b"glTF", 2, total)
        + struct.pack("<II", len(js), 0x4E4F534A)
        + js
        + struct.pack("<II", len(binary), 0x004E4942)
        + binary
    )


def _expect(tmp_path, data: bytes, match: str, name="bad.glb"):
    p = tmp_path / name
    p.write_bytes(data)
    with pytest.raises(GLTFError, match=match) as e:
        load_character(p)
    assert str(p) in str(e.value) and e.value.path == str(p)


def test_container_errors(tmp_path):
    glb = _glb(tmp_path)
    _expect(tmp_path, glb[:7], "truncated")
    _expect(tmp_path, glb[:-10], "truncated")
    _expect(tmp_path, b"gLTF" + glb[4:], "magic")
    _expect(tmp_path, glb[:4] + struct.pack("<I", 1) + glb[8:], "version")
    bad_chunk = bytearray(glb)
    struct.pack_into("<I", bad_chunk, 12, len(glb))  # JSON chunk longer than the file
    _expect(tmp_path, bytes(bad_chunk), "chunk")
    _expect(tmp_path, glb + b"\0" * 8, "length mismatch")


def test_invalid_json(tmp_path):
    _expect(tmp_path, b'{"asset": {"version": "2.0"', "invalid JSON", "bad.gltf")
    _expect(tmp_path, b"[1, 2]", "object", "bad.gltf")
    _expect(tmp_path, b'{"asset": {"version": "1.0"}}', "version", "bad.gltf")
    _expect(tmp_path, b"\xff\xfe{}", "UTF-8", "bad.gltf")
    _expect(tmp_path, b'{"asset": {"version": "2.0"}, "x": NaN}', "invalid JSON", "bad.gltf")


def test_accessor_past_its_buffer(tmp_path):
    doc, binary = _split(_glb(tmp_path))
    doc["accessors"][doc["meshes"][0]["primitives"][0]["attributes"]["POSITION"]]["count"] += 5
    _expect(tmp_path, _join(doc, binary), "need .* bytes")
    doc, binary = _split(_glb(tmp_path))
    doc["bufferViews"][0]["byteLength"] = len(binary) + 100
    _expect(tmp_path, _join(doc, binary), "runs past the end")


def test_indices_out_of_range(tmp_path):
    doc, binary = _split(_glb(tmp_path))
    acc = doc["accessors"][doc["meshes"][0]["primitives"][0]["indices"]]
    bv = doc["bufferViews"][acc["bufferView"]]
    b = bytearray(binary)
    struct.pack_into("<H", b, bv.get("byteOffset", 0), 999)
    _expect(tmp_path, _join(doc, bytes(b)), "indices reference vertex 999")


def test_joints_out_of_range(tmp_path):
    doc, binary = _split(_glb(tmp_path))
    acc = doc["accessors"][doc["meshes"][0]["primitives"][0]["attributes"]["JOINTS_0"]]
    bv = doc["bufferViews"][acc["bufferView"]]
    b = bytearray(binary)
    b[bv.get("byteOffset", 0)] = 77
    _expect(tmp_path, _join(doc, bytes(b)), "JOINTS reference joint 77")


def test_required_unsupported_extension(tmp_path):
    doc, binary = _split(_glb(tmp_path))
    doc["extensionsUsed"] = doc["extensionsRequired"] = ["KHR_draco_mesh_compression"]
    _expect(tmp_path, _join(doc, binary), "KHR_draco_mesh_compression")


@pytest.mark.parametrize(
    "uri",
    [
        "../secret.bin",
        "sub/../../secret.bin",
        "/etc/passwd",
        "%2E%2E/secret.bin",
        "http://example.com/a.bin",
        "https://x/b.bin",
        "//host/share/c.bin",
        "file:///etc/passwd",
        "C:/Windows/x.bin",
        "..\\secret.bin",
    ],
)
def test_uris_leaving_the_folder_are_refused(tmp_path, uri):
    g, data, _ = skinned_tube()
    folder = tmp_path / "model"
    folder.mkdir()
    (tmp_path / "secret.bin").write_bytes(data)
    path = write(g, data, folder / "m.gltf", uri="external")
    doc = json.loads(path.read_text())
    doc["buffers"][0]["uri"] = uri
    path.write_text(json.dumps(doc))
    with pytest.raises(GLTFError, match="refused") as e:
        load_character(path)
    assert "m.gltf" in str(e.value)


def test_image_uri_is_checked_too(tmp_path):
    g, data, _ = skinned_tube()
    path = write(g, data, tmp_path / "m.gltf", uri="data-gltf-buffer")
    doc = json.loads(path.read_text())
    doc["images"][0] = {"uri": "../../../etc/hostname"}
    path.write_text(json.dumps(doc))
    with pytest.raises(GLTFError, match="refused"):
        load_character(path)


def test_small_file_declaring_huge_accessor(tmp_path):
    doc, binary = _split(_glb(tmp_path))
    pos = doc["meshes"][0]["primitives"][0]["attributes"]["POSITION"]
    doc["accessors"][pos]["count"] = 2**40
    _expect(tmp_path, _join(doc, binary), "Limits.vertices")  # the scene total, before any decoding
    doc["accessors"][pos]["count"] = 4_000_000  # under the scene limit: the accessor's own check
    _expect(tmp_path, _join(doc, binary), "need")
    # without a bufferView (zero-filled, sparse-style) the size is capped against the file size
    del doc["accessors"][pos]["bufferView"]
    doc["accessors"][pos].pop("byteOffset", None)
    _expect(tmp_path, _join(doc, binary), "zero-filled")
    doc, binary = _split(_glb(tmp_path))
    doc["buffers"][0]["byteLength"] = 2**40
    _expect(tmp_path, _join(doc, binary), "declares")


def test_missing_file_and_cycles(tmp_path):
    with pytest.raises(GLTFError, match="cannot read"):
        load_character(tmp_path / "nope.glb")
    doc, binary = _split(_glb(tmp_path))
    doc["nodes"][3]["children"] = [1]  # tip → root: a cycle
    _expect(tmp_path, _join(doc, binary), "cycle|more than one parent")


# --- fuzzing ---------------------------------------------------------------------------

_SEEDS = {}


def _exported(folder, encoding: str) -> bytes:
    """A file rigkit wrote: a partly moving tube, so morph targets are sparse and data-less."""
    from rigkit import Motor
    from rigkit.gltf import export_animation

    c = load_character(write(*skinned_tube()[:2], folder / "src.glb"))
    pos = np.repeat(c.vertices[None], 3, axis=0)
    pos[1:, c.vertices[:, 1] > 1.5] += 0.1
    motors = Motor.from_translation(np.zeros((3, len(c.skeleton), 3)))
    path = folder / "exported.glb"
    export_animation(path, c, [0.0, 0.5, 1.0], pos, encoding=encoding, skin=(motors, c.dense_weights()))
    return path.read_bytes()


_KINDS = ["plain", "sparse", "interleaved", "z_up", "exported_morph", "exported_skin"]


def _seed(tmp_path_factory, kind: str) -> bytes:
    if kind.startswith("exported_") and kind not in _SEEDS:
        _SEEDS[kind] = _exported(tmp_path_factory.mktemp(kind), kind.split("_")[1])
    if kind not in _SEEDS:
        kw = {
            "plain": {},
            "sparse": {"sparse": True},
            "interleaved": {"interleave": True, "two_sets": True},
            "z_up": {"z_up": True, "wrapper": False, "weights_u8": True},
        }[kind]
        _SEEDS[kind] = _glb(tmp_path_factory.mktemp(kind), **kw)
    return _SEEDS[kind]


@settings(max_examples=150, suppress_health_check=[HealthCheck.function_scoped_fixture], deadline=None)
@given(
    kind=st.sampled_from(_KINDS),
    edits=st.lists(st.tuples(st.integers(0, 10**6), st.integers(0, 255)), min_size=1, max_size=8),
    cut=st.one_of(st.none(), st.integers(0, 10**6)),
)
def test_fuzz_binary_mutations(tmp_path_factory, kind, edits, cut):
    data = bytearray(_seed(tmp_path_factory, kind))
    for pos, val in edits:
        data[pos % len(data)] = val
    if cut is not None:
        data = data[: cut % (len(data) + 1)]
    p = tmp_path_factory.getbasetemp() / "fuzz.glb"
    p.write_bytes(bytes(data))
    try:
        c = load_character(p)
    except GLTFError:
        return
    assert np.all(np.isfinite(c.vertices)) and np.all(np.isfinite(c.normals))


_VALUES = st.one_of(
    st.none(),
    st.booleans(),
    st.integers(-3, 2**33),
    st.floats(allow_nan=True),
    st.text(max_size=5),
    st.lists(st.integers(-2, 40), max_size=5),
    st.dictionaries(st.text(max_size=3), st.integers(), max_size=2),
)


def _paths(obj, prefix=()):
    if isinstance(obj, dict):
        for k, v in obj.items():
            yield (*prefix, k)
            yield from _paths(v, (*prefix, k))
    elif isinstance(obj, list):
        for i, v in enumerate(obj):
            yield (*prefix, i)
            yield from _paths(v, (*prefix, i))


@settings(max_examples=200, suppress_health_check=[HealthCheck.function_scoped_fixture], deadline=None)
@given(kind=st.sampled_from(_KINDS), data=st.data())
def test_fuzz_json_mutations(tmp_path_factory, kind, data):
    doc, binary = _split(_seed(tmp_path_factory, kind))
    paths = list(_paths(doc))
    for _ in range(data.draw(st.integers(1, 4))):
        path = data.draw(st.sampled_from(paths))
        target = doc
        try:
            for k in path[:-1]:
                target = target[k]
            if data.draw(st.booleans()) and isinstance(target, dict):
                target.pop(path[-1], None)
            else:
                target[path[-1]] = data.draw(_VALUES)
        except (KeyError, IndexError, TypeError):
            continue
    p = tmp_path_factory.getbasetemp() / "fuzzj.glb"
    try:
        p.write_bytes(_join(doc, binary))
    except ValueError:  # json.dumps of NaN keys etc.
        return
    try:
        c = load_character(p)
    except GLTFError:
        return
    assert np.all(np.isfinite(c.vertices))
