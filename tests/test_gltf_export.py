"""Baked animation export: validator-clean in every encoding, round trips through the evaluator."""

from __future__ import annotations

import numpy as np
import pytest

from rigkit import Motor
from rigkit.errors import ExportError
from rigkit.gltf import export_animation, load_character
from rigkit.gltf.export import SkinFrames
from support.gltf_build import skinned_tube, write
from support.gltf_eval import Scene
from support.tooling import require_validator

F = 6


def _character(tmp_path, **kw):
    g, data, _ = skinned_tube(n_rings=7, m=8, **kw)
    return load_character(write(g, data, tmp_path / "in.gltf", uri="data-gltf-buffer"))


def _bend(c, frames=F):
    """Relative motors bending the tube about each joint's pivot, and the exact frames they
    produce under log-space blending (what rigkit's deformers compute)."""
    sk = c.skeleton
    J = len(sk)
    ang = np.linspace(0.0, 0.9, frames)
    rv = np.zeros((frames, J, 3))
    rv[:, :, 2] = ang[:, None] * np.arange(J)[None] / J
    piv = sk.rest_positions
    motors = Motor.from_translation(piv[None]) * Motor.from_rotvec(rv) * Motor.from_translation(-piv[None])
    W = c.dense_weights()
    pos = np.stack([Motor.blend(motors[f], W).apply(c.vertices) for f in range(frames)])
    return np.arange(frames) / 24.0, pos, motors, W


def _validate(path):
    require_validator()
    from rigkit.gltf.validator import validate

    r = validate(path)
    assert r.ok, r.summary()


@pytest.mark.parametrize("ext", ["glb", "gltf"])
@pytest.mark.parametrize("encoding", ["morph", "pca", "skin"])
@pytest.mark.parametrize("source", ["plain", "weights", "z_up", "unnamed", "wrapper"])
def test_encodings_validate_and_round_trip(tmp_path, encoding, ext, source):
    kw = {
        "weights": {"weight_scale": 0.6},
        "z_up": {"z_up": True},
        "unnamed": {"unnamed": True},
        "wrapper": {"wrapper": True},
    }.get(source, {})
    c = _character(tmp_path, **kw)
    t, pos, motors, W = _bend(c)
    out = tmp_path / f"anim.{ext}"
    rep = export_animation(out, c, t, pos, encoding=encoding, name="bend", skin=(motors, W))
    _validate(out)
    assert rep.bytes == sum(p.stat().st_size for p in tmp_path.glob("anim.*"))
    assert rep.frames == F and rep.encoding == encoding
    scene = Scene(out)
    assert scene.g.animations[0].name == "bend"
    shown = np.stack([scene.positions(ti) for ti in t])
    err = np.linalg.norm(shown - pos, axis=2).max()
    scale = np.abs(pos).max()
    if encoding == "morph":
        assert rep.targets == F
        assert err <= 8 * np.finfo(np.float32).eps * scale  # float32 precision
    else:
        assert err <= rep.max_error * (1 + 1e-3) + 4 * np.finfo(np.float32).eps * scale
    if encoding == "pca":
        assert 1 <= rep.targets <= 8 and rep.relative_error <= 1e-4
    if encoding == "skin":
        assert rep.joints == len(c.skeleton)
    if encoding != "skin":
        w = scene.accessor(scene.g.animations[0].samplers[0].output)
        assert w.min() >= 0.0 and w.max() <= 1.0
        keys = scene.accessor(scene.g.animations[0].samplers[0].input)[:, 0]
        np.testing.assert_allclose(keys, t, rtol=1e-7)
    # materials, textures and UVs survive
    back = load_character(out)
    # the file at rest (no animation playing) shows frame 0 (default morph weights / rest motors)
    np.testing.assert_allclose(back.vertices, pos[0], atol=rep.max_error + 1e-5)
    assert back.materials == c.materials
    np.testing.assert_allclose(back.uvs, c.uvs, atol=1e-6)


def test_pca_chooses_k_by_error_bound(tmp_path):
    c = _character(tmp_path)
    t, pos, _, _ = _bend(c, 12)
    loose = export_animation(tmp_path / "a.glb", c, t, pos, encoding="pca", tolerance=1e-2)
    tight = export_animation(tmp_path / "b.glb", c, t, pos, encoding="pca", tolerance=1e-6)
    assert loose.targets <= tight.targets
    assert loose.relative_error <= 1e-2 and tight.relative_error <= 1e-6
    # a bound the cap cannot meet fails, naming the bound and how many targets would meet it
    with pytest.raises(ExportError, match=r"the bound 1e-06 of the diagonal needs (\d+) targets \(2 reach") as e:
        export_animation(tmp_path / "c.glb", c, t, pos, encoding="pca", tolerance=1e-6, max_targets=2)
    assert not (tmp_path / "c.glb").exists()
    needed = int(str(e.value).split(" needs ")[1].split()[0])
    assert 2 < needed <= 12
    enough = export_animation(tmp_path / "c.glb", c, t, pos, encoding="pca", tolerance=1e-6, max_targets=needed)
    assert enough.targets <= needed and enough.relative_error <= 1e-6
    _validate(tmp_path / "c.glb")


def _brute_force_k(D: np.ndarray, half: float) -> tuple[int, float]:
    """The smallest K whose rank-K truncation (numpy's SVD) keeps every vertex within ``half``, and its error."""
    F, V = D.shape[:2]
    X = D.reshape(F, 3 * V) - D.reshape(F, 3 * V).mean(axis=0)
    u, s, vt = np.linalg.svd(X, full_matrices=False)
    for k in range(F + 1):
        r = (X - (u[:, :k] * s[:k]) @ vt[:k]).reshape(F, V, 3)
        err = float(np.sqrt((r**2).sum(axis=2)).max())
        if err <= half:
            return k, err
    raise AssertionError("unreachable: the full rank reproduces D")


@pytest.mark.parametrize("seed", range(6))
def test_compression_takes_the_smallest_k_and_reports_its_exact_error(seed):
    """compress_displacements evaluates the residual only where a vertex's bound could exceed
    the error found: its K and error must be those of a full search with numpy's SVD."""
    from rigkit.gltf.encodings import compress_displacements

    rng = np.random.default_rng(seed)
    F, V = 40, 500
    # well separated singular values (no near-ties between K and K + 1), errors on few vertices
    scales = 2.0 ** -np.arange(F)[:, None]
    D = (rng.normal(size=(F, F)) @ (scales * rng.normal(size=(F, 3 * V)))).reshape(F, V, 3)
    D[:, rng.integers(0, V, 20)] *= 30.0  # a few vertices carry most of the motion
    bound = 10.0 ** rng.uniform(-3, 0)
    want_k, want_err = _brute_force_k(D, 0.5 * bound)
    c = compress_displacements(D.copy(), bound, F)
    assert len(c.targets) == max(want_k, 1)
    np.testing.assert_allclose(c.max_error, want_err, rtol=1e-6, atol=1e-14)
    # what the result reconstructs is within the error it reports
    shown = c.offset + np.einsum("fk,kvi->fvi", c.weights, c.targets)
    assert np.sqrt(((shown - D) ** 2).sum(axis=2)).max() <= c.max_error * (1 + 1e-9) + 1e-14
    assert c.weights.min() >= 0.0 and c.weights.max() <= 1.0


def test_exports_run_blas_on_one_thread():
    """serial_blas pins every BLAS library to one thread inside and restores the count when the
    last open block exits (an export in a background thread may overlap another)."""
    import threadpoolctl

    from rigkit.jit import serial_blas

    def counts():
        return [i["num_threads"] for i in threadpoolctl.threadpool_info() if i["user_api"] == "blas"]

    before = counts()
    assert before, "numpy and scipy load a BLAS"
    one = [1] * len(before)
    outer = serial_blas()
    outer.__enter__()
    with serial_blas():
        assert counts() == one
    assert counts() == one  # the inner block's exit leaves the outer one's limit
    outer.__exit__(None, None, None)
    assert counts() == before


def test_skin_truncates_to_four_and_sums_to_one(tmp_path):
    c = _character(tmp_path)
    t, pos, motors, _ = _bend(c)
    J = len(c.skeleton)
    rng = np.random.default_rng(1)
    # Six motors, dense random weights: truncation to four must still give exact unit sums.
    m6 = Motor(np.concatenate([motors.as_array(), motors.as_array()], axis=1))
    W = rng.random((c.n_vertices, 2 * J))
    rep = export_animation(tmp_path / "s.glb", c, t, pos, encoding="skin", skin=SkinFrames.from_motors(m6, W))
    _validate(tmp_path / "s.glb")
    assert rep.joints == 2 * J and rep.notes
    scene = Scene(tmp_path / "s.glb")
    attrs = scene.g.meshes[0].primitives[0].attributes
    w = scene.accessor(attrs.WEIGHTS_0)
    np.testing.assert_array_equal(np.round(w * 65535).sum(axis=1), 65535)
    shown = np.stack([scene.positions(ti) for ti in t])
    assert np.linalg.norm(shown - pos, axis=2).max() <= rep.max_error * (1 + 1e-3) + 1e-6
    # the same motions given as quaternions + translations write the same animation
    rep2 = export_animation(
        tmp_path / "q.glb", c, t, pos, encoding="skin", skin=((m6.as_quaternion(), m6.translation), W)
    )
    assert rep2.max_error == pytest.approx(rep.max_error, rel=1e-9, abs=1e-12)


def test_negative_weights_refused_and_nothing_written(tmp_path):
    c = _character(tmp_path)
    t, pos, motors, W = _bend(c)
    W = W.copy()
    W[0] = 0.0
    W[0, :2] = (1.3, -0.3)  # a quadratic Lagrange basis goes negative like this
    out = tmp_path / "neg.glb"
    with pytest.raises(ExportError, match="negative"):
        export_animation(out, c, t, pos, encoding="skin", skin=(motors, W))
    assert not out.exists() and list(tmp_path.glob(".neg.glb*")) == []


def test_failed_export_keeps_existing_file(tmp_path, monkeypatch):
    c = _character(tmp_path)
    t, pos, _, _ = _bend(c)
    out = tmp_path / "keep.glb"
    out.write_bytes(b"previous")
    with pytest.raises(ExportError):
        export_animation(out, c, t[::-1], pos, encoding="morph")  # times not increasing
    assert out.read_bytes() == b"previous"
    # a failure while writing (disk full, say) also leaves the old file and no temporary
    import rigkit.gltf.container as container

    def boom(fh, buffer):
        fh.write(b"partial")
        raise OSError("disk full")

    monkeypatch.setattr(container, "_write_chunks", boom)
    for name in ("keep.glb", "keep.gltf"):
        (tmp_path / name).write_bytes(b"previous")
        with pytest.raises(OSError):
            export_animation(tmp_path / name, c, t, pos, encoding="morph")
        assert (tmp_path / name).read_bytes() == b"previous"
    assert not (tmp_path / "keep.bin").exists()
    assert [p.name for p in tmp_path.iterdir() if p.name.startswith(".")] == []


@pytest.mark.parametrize("bad", ["shape", "nan", "times", "encoding", "suffix"])
def test_bad_export_arguments(tmp_path, bad):
    c = _character(tmp_path)
    t, pos, _, _ = _bend(c)
    kw = {"encoding": "morph"}
    path = tmp_path / "x.glb"
    if bad == "shape":
        pos = pos[:, :-1]
    elif bad == "nan":
        pos = pos.copy()
        pos[0, 0, 0] = np.nan
    elif bad == "times":
        t = np.zeros_like(t)
    elif bad == "encoding":
        kw["encoding"] = "fbx"
    else:
        path = tmp_path / "x.obj"
    with pytest.raises(ExportError):
        export_animation(path, c, t, pos, **kw)
    assert not path.exists()


def test_single_frame_and_static_animation(tmp_path):
    c = _character(tmp_path)
    pos = np.repeat(c.vertices[None], 3, axis=0)
    for enc in ("morph", "pca"):
        rep = export_animation(tmp_path / f"{enc}.glb", c, [0.0, 0.5, 1.0], pos, encoding=enc)
        _validate(tmp_path / f"{enc}.glb")
        assert rep.max_error < 1e-6
    rep = export_animation(tmp_path / "one.glb", c, [0.0], pos[:1], encoding="morph")
    _validate(tmp_path / "one.glb")


def test_partial_motion_uses_sparse_targets(tmp_path):
    c = _character(tmp_path)
    t = np.arange(4) / 10.0
    pos = np.repeat(c.vertices[None], 4, axis=0)
    tip = c.vertices[:, 1] > 1.6  # only the tip moves; frame 0 is the rest pose
    for f in range(1, 4):
        pos[f, tip] += (0.05 * f, 0.0, 0.02)
    nrm = np.repeat(c.normals[None], 4, axis=0)
    dense_pos = pos + 1e-3 * np.arange(4)[:, None, None]  # every vertex moves: dense targets
    sparse = export_animation(tmp_path / "sparse.glb", c, t, pos, nrm, encoding="morph")
    dense = export_animation(tmp_path / "dense.glb", c, t, dense_pos, nrm, encoding="morph")
    _validate(tmp_path / "sparse.glb")
    assert sparse.bytes < dense.bytes
    scene = Scene(tmp_path / "sparse.glb")
    targets = scene.g.meshes[0].primitives[0].targets
    kinds = [scene.g.accessors[tg["POSITION"] if isinstance(tg, dict) else tg.POSITION] for tg in targets]
    assert kinds[0].bufferView is None and kinds[0].sparse is None  # rest frame: no data at all
    assert all(k.sparse is not None for k in kinds[1:])
    shown = np.stack([scene.positions(ti) for ti in t])
    assert np.abs(shown - pos).max() <= 1e-6
    back = load_character(tmp_path / "sparse.glb")
    np.testing.assert_allclose(back.vertices, c.vertices, atol=1e-6)  # default weights: frame 0


def _multi_primitive_character():
    """Three primitives (two materials, one texture), an empty one, a static prop, a loose vertex."""
    from rigkit.gltf import Character, Material, PrimitiveRange, Skeleton
    from support.gltf_build import tiny_png, tube

    v1, f1, s1 = tube(5, 6)
    v2, f2, _ = tube(3, 4, length=0.5, radius=0.1)
    v2 = v2 + np.array([1.0, 0.0, 0.0])
    V1, V2 = len(v1), len(v2)
    verts = np.concatenate([v1, v2, v2 + np.array([0, 0, 1.0])])
    faces = np.concatenate([f1, f2 + V1, f2 + V1 + V2])
    prims = (
        PrimitiveRange(0, V1, 0, len(f1), material=0),
        PrimitiveRange(V1, V1, len(f1), len(f1), material=1),  # empty
        PrimitiveRange(V1, V1 + V2, len(f1), len(f1) + len(f2), material=1),  # static prop
        PrimitiveRange(V1 + V2, V1 + 2 * V2, len(f1) + len(f2), len(faces), material=None),
    )
    rest = np.tile(np.eye(4), (2, 1, 1))
    rest[1, :3, 3] = (0, 1, 0)
    W = np.zeros((len(verts), 2))
    W[:V1, 0], W[:V1, 1] = 1 - s1, s1
    W[V1 + V2 :, 1] = 1.0
    W[V1 + V2, 1] = 0.0  # a loose vertex in a skinned primitive
    uvs = np.concatenate([np.stack([s1, s1], 1), np.zeros((2 * V2, 2))])
    mats = (Material("skin", base_color_texture=tiny_png()), Material("prop", base_color_factor=(0.2, 0.4, 0.6, 1)))
    return Character(
        verts,
        faces,
        uvs=uvs,
        materials=mats,
        primitives=prims,
        skeleton=Skeleton(["hip", "knee"], [-1, 0], rest),
        joints=np.tile([0, 1], (len(verts), 1)),
        weights=W,
        name="multi",
    )


@pytest.mark.parametrize("ext", ["glb", "gltf"])
def test_multi_primitive_character(tmp_path, ext):
    c = _multi_primitive_character()
    from rigkit.gltf import save_character

    save_character(tmp_path / f"rest.{ext}", c)
    _validate(tmp_path / f"rest.{ext}")
    back = load_character(tmp_path / f"rest.{ext}")
    assert len(back.primitives) == 3  # the empty primitive is dropped
    np.testing.assert_allclose(back.vertices, c.vertices, atol=1e-6)  # same order
    assert [p.material for p in back.primitives] == [0, 1, None]
    assert back.materials == c.materials
    # the static prop has no weight; the loose vertex rides on the root joint
    w = back.dense_weights()
    V1 = c.primitives[0].vertex_stop
    assert np.all(w[c.primitives[2].vertex_slice] == 0)
    np.testing.assert_allclose(w[c.primitives[3].vertex_start], [1.0, 0.0])
    # partial motion of the prop only: sparse targets across several primitives
    t = [0.0, 0.5, 1.0]
    pos = np.repeat(c.vertices[None], 3, axis=0)
    pos[1:, c.primitives[2].vertex_slice] += 0.2
    pos[2, :V1] *= 1.1
    rep = export_animation(tmp_path / f"anim.{ext}", c, t, pos, encoding="morph")
    _validate(tmp_path / f"anim.{ext}")
    shown = np.stack([Scene(tmp_path / f"anim.{ext}").positions(ti) for ti in t])
    assert np.abs(shown - pos).max() <= 1e-6 and rep.max_error <= 1e-6


def test_skin_with_absolute_motors_and_rest(tmp_path):
    c = _character(tmp_path)
    t, pos, motors, W = _bend(c)
    rest = Motor.from_matrix(c.skeleton.rest_world)
    relative = export_animation(tmp_path / "r.glb", c, t, pos, encoding="skin", skin=(motors, W))
    absolute = export_animation(tmp_path / "a.glb", c, t, pos, encoding="skin", skin=(motors * rest[None], W, rest))
    _validate(tmp_path / "a.glb")
    assert absolute.max_error == pytest.approx(relative.max_error, rel=1e-3, abs=1e-6)
    scene = Scene(tmp_path / "a.glb")
    shown = np.stack([scene.positions(ti) for ti in t])
    assert np.linalg.norm(shown - pos, axis=2).max() <= absolute.max_error * (1 + 1e-3) + 1e-6
    # at rest (no animation) the joints sit at the rest motors: the file shows the rest mesh
    np.testing.assert_allclose(load_character(tmp_path / "a.glb").vertices, c.vertices, atol=1e-5)


def _image_bytes(path) -> list[bytes]:
    """Every image's bytes, read with pygltflib (independent of rigkit's reader)."""
    import pygltflib

    g = pygltflib.GLTF2().load(str(path))
    blob = g.binary_blob()
    out = []
    for im in g.images:
        bv = g.bufferViews[im.bufferView]
        out.append(bytes(blob[(bv.byteOffset or 0) : (bv.byteOffset or 0) + bv.byteLength]))
    return out


@pytest.mark.parametrize("name", ["CesiumMan.glb", "Fox.glb"])
@pytest.mark.parametrize("ext", ["glb", "gltf"])
def test_shared_models_keep_their_textures_byte_for_byte(tmp_path, name, ext):
    """A real JPEG (CesiumMan) or PNG (Fox) texture goes out exactly as it came in, and the
    re-exported character is validator-clean."""
    from rigkit.gltf import save_character
    from rigkit.gltf.container import read_document
    from support.gltf_build import shared_model

    source = shared_model(name)
    c = load_character(source)
    out = tmp_path / f"copy.{ext}"
    save_character(out, c)
    _validate(out)
    original = _image_bytes(source)
    doc = read_document(out)
    exported = []
    for im in doc.json["images"]:
        view = doc.json["bufferViews"][im["bufferView"]]
        exported.append(doc.buffers[view["buffer"]][view.get("byteOffset", 0) :][: view["byteLength"]])
    assert exported and all(e in original for e in exported)
    assert [im["mimeType"] for im in doc.json["images"]] == [
        m.texture_mime for m in c.materials if m.base_color_texture is not None
    ]
    if ext == "glb":
        assert _image_bytes(out) == exported  # pygltflib reads the same bytes back
    back = load_character(out)
    np.testing.assert_allclose(back.vertices, c.vertices, atol=1e-5 * c.diagonal)


def test_runtime_does_not_need_pygltflib():
    """pygltflib is a test dependency only: reading, writing and posing use plain dicts."""
    import subprocess
    import sys

    code = (
        "import sys; import rigkit.gltf, rigkit.gltf.container, rigkit.viewer.baked, rigkit.images; "
        "print('pygltflib' in sys.modules)"
    )
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert r.stdout.strip() == "False"
