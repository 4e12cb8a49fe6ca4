"""``rigkit render`` and baked-file evaluation: animation sampling, posed meshes, PNGs."""

import math
import os
import subprocess
import sys

import numpy as np
import pytest

from rigkit.gltf.animation import sample
from rigkit.viewer.baked import animation_duration, character_at
from support.viewer_double import TentacleRig


def test_sample_linear_step_and_hold():
    t = np.array([0.0, 1.0, 3.0])
    v = np.array([[0.0], [2.0], [6.0]])
    assert sample(t, v, "LINEAR", 0.5)[0] == pytest.approx(1.0)
    assert sample(t, v, "LINEAR", 2.0)[0] == pytest.approx(4.0)
    assert sample(t, v, "STEP", 2.9)[0] == 2.0
    assert sample(t, v, "LINEAR", -1.0)[0] == 0.0 and sample(t, v, "LINEAR", 9.0)[0] == 6.0


def test_sample_cubicspline_hits_keys_and_follows_tangents():
    t = np.array([0.0, 2.0])
    # in-tangent, value, out-tangent per key: a line of slope 3 written as a Hermite curve
    v = np.array([[3.0], [1.0], [3.0], [3.0], [7.0], [3.0]])
    for x in (0.0, 0.5, 1.3, 2.0):
        assert sample(t, v, "CUBICSPLINE", x)[0] == pytest.approx(1.0 + 3.0 * x)


def test_sample_rotation_is_slerp():
    half = math.sqrt(0.5)
    t = np.array([0.0, 1.0])
    q = np.array([[0, 0, 0, 1.0], [0, half, 0, half]])  # identity → 90° about y (xyzw)
    mid = sample(t, q, "LINEAR", 0.5, rotation=True)
    np.testing.assert_allclose(mid, [0, math.sin(math.pi / 8), 0, math.cos(math.pi / 8)], atol=1e-12)
    # the shorter way round when the second key has the opposite sign
    np.testing.assert_allclose(
        np.abs(sample(t, q * [[1], [-1]], "LINEAR", 0.5, rotation=True)), np.abs(mid), atol=1e-12
    )


@pytest.fixture(scope="module")
def baked(tmp_path_factory):
    from rigkit.gltf import Character, export_animation

    rig = TentacleRig()
    times = np.array([0.0, 0.5, 1.0, 1.5])
    targets = rig.rest_target + np.array([[0, 0, 0], [0.6, -0.4, 0.1], [1.0, -0.9, 0.3], [-0.5, -0.5, 0.4]])
    positions = np.stack([rig.pose(t).positions for t in targets])
    path = tmp_path_factory.mktemp("baked") / "tentacle.glb"
    export_animation(path, Character(rig.rest_positions, rig.faces), times, positions, encoding="morph")
    return path, times, positions, rig


def test_baked_file_at_time_is_the_baked_frame(baked):
    path, times, positions, _ = baked
    assert animation_duration(path) == pytest.approx(times[-1])
    for k in (0, 2, 3):
        np.testing.assert_allclose(character_at(path, times[k]).vertices, positions[k], atol=1e-5)
    # between frames glTF interpolates the weights linearly
    np.testing.assert_allclose(character_at(path, 0.75).vertices, 0.5 * (positions[1] + positions[2]), atol=1e-5)
    np.testing.assert_allclose(character_at(path, 99.0).vertices, positions[-1], atol=1e-5)


def _render(*args, env_extra=None):
    env = {k: v for k, v in os.environ.items() if k != "DISPLAY"}
    env["RIGKIT_GL"] = "egl"
    env.update(env_extra or {})
    return subprocess.run(
        [sys.executable, "-m", "rigkit", "render", *map(str, args)],
        capture_output=True,
        text=True,
        env=env,
        timeout=120,
    )


def _shows(image, positions, normals, rest=None, cam=None):
    """Fraction of camera-facing vertices whose pixel is not background, and the background share."""
    from rigkit.viewer.camera import OrbitCamera
    from rigkit.viewer.overlay import BACKGROUND

    h, w = image.shape[:2]
    if cam is None:
        cam = OrbitCamera(w, h)
        cam.look_broadside(positions if rest is None else rest)  # what render does: the preview's view on load,
        cam.frame_points(positions)  # the shown mesh filling the picture
    view = cam.eye - positions
    facing = np.einsum("ij,ij->i", normals, view / np.linalg.norm(view, axis=1)[:, None]) > 0.4
    xy, _ = cam.project(positions[facing])
    cols, rows = xy[:, 0].astype(int), (h - 1 - xy[:, 1]).astype(int)
    bg = np.round(np.array(BACKGROUND[:3]) * 255)
    on = np.abs(image[rows, cols, :3].astype(int) - bg).sum(1) > 30
    return on.mean(), np.mean(np.abs(image[..., :3].astype(int) - bg).sum(2) <= 30)


def test_rigkit_render_baked_file_shows_the_character(baked, tmp_path):
    from rigkit.images import decode_image
    from rigkit.viewer.baked import BakedTake
    from rigkit.viewer.offscreen import take_camera
    from support.tooling import missing

    path, _, _, _ = baked
    cam = take_camera(BakedTake(path), (320, 240))  # one camera for the whole take
    shots = []
    for t in (0.0, 1.0):
        out = tmp_path / f"shot{t}.png"
        r = _render(path, "--out", out, "--time", t, "--size", "320x240")
        if r.returncode != 0 and "no OpenGL context" in r.stderr:
            missing(f"headless EGL OpenGL for rigkit render: {r.stderr.strip()}")
        assert r.returncode == 0, r.stderr
        image = decode_image(out.read_bytes(), where=str(out))[..., :3]
        assert image.shape == (240, 320, 3)
        c = character_at(path, t)
        from rigkit.gltf import load_character

        on, background = _shows(image, c.vertices, c.normals, load_character(path).vertices, cam)
        assert on > 0.97
        assert background > 0.3  # the rest is the background (and the grid)
        shots.append(image)
    assert np.abs(shots[0].astype(int) - shots[1]).sum(2).astype(bool).mean() > 0.01  # the pose moved


def test_rigkit_render_errors_name_the_problem(tmp_path):
    r = _render(tmp_path / "missing.glb", "--out", tmp_path / "x.png")
    assert r.returncode == 2 and "missing.glb" in r.stderr and not (tmp_path / "x.png").exists()
    r = _render(tmp_path / "missing.glb", "--out", tmp_path / "x.png", "--size", "12by4")
    assert r.returncode == 2 and "--size" in r.stderr


@pytest.fixture(scope="module")
def character_and_rig(tmp_path_factory):
    from rigkit.creature import DEFAULT_CHAIN, default_character
    from rigkit.gltf import save_character
    from rigkit.rig.spec import RigSpec

    folder = tmp_path_factory.mktemp("character")
    save_character(folder / "salamander.glb", default_character(0.5))
    RigSpec.single(root=DEFAULT_CHAIN[0], tip=DEFAULT_CHAIN[1], keys=5, degree=3).save(folder / "tail.toml")
    return folder / "salamander.glb", folder / "tail.toml"


def test_rigkit_render_character_with_rig_file(character_and_rig, tmp_path):
    from rigkit.images import decode_image
    from rigkit.rig import Rig
    from support.tooling import missing

    glb, rig_file = character_and_rig
    out = tmp_path / "shot.png"
    r = _render(glb, "--rig", rig_file, "--out", out, "--size", "400x300")
    if r.returncode != 0 and "no OpenGL context" in r.stderr:
        missing(f"headless EGL OpenGL for rigkit render: {r.stderr.strip()}")
    assert r.returncode == 0, r.stderr
    image = decode_image(out.read_bytes(), where=str(out))[..., :3]
    from rigkit.viewer.offscreen import RigTake, take_camera
    from rigkit.viewer.overlay import TARGET

    rig = Rig.from_file(glb, rig_file)
    cam = take_camera(RigTake(rig), (400, 300))  # the rest pose, seen as the whole take of the rig's tracks is
    on, background = _shows(image, rig.rest_positions, rig.character.normals, cam=cam)
    assert on > 0.93 and background > 0.3  # (toes and claws are thinner than a pixel here)
    # the IK handle (orange) is drawn at the tail's tip
    (x, y), _ = cam.project(rig.rest_target)
    np.testing.assert_allclose(image[300 - 1 - int(y), int(x)], np.round(np.array(TARGET[:3]) * 255), atol=12)
    # a plain character file (no rig) renders too, textured
    r = _render(glb, "--out", tmp_path / "plain.png", "--size", "400x300")
    assert r.returncode == 0, r.stderr
    plain = decode_image((tmp_path / "plain.png").read_bytes(), where="plain.png")[..., :3]
    on, _ = _shows(plain, rig.rest_positions, rig.character.normals)
    assert on > 0.93


@pytest.fixture(scope="module")
def baked_default(tmp_path_factory):
    from rigkit.rig import default_rig

    rig = default_rig(0.5)
    frames = rig.bake(fps=10, duration=1.0)
    return rig, frames, tmp_path_factory.mktemp("encodings")


@pytest.mark.parametrize("encoding", ["morph", "pca", "skin"])
def test_baked_encodings_evaluate_to_the_frames(baked_default, encoding):
    """Whatever the encoding, the file at a frame's time is that frame, within the error the
    exporter reports for its encoding (morph: float32 rounding; pca and skin: approximations)."""
    rig, frames, folder = baked_default
    path = folder / f"take-{encoding}.glb"
    report = rig.export(path, frames, encoding=encoding, max_targets=len(frames.times))  # pca meets its bound
    for k in (0, 4, len(frames.times) - 1):
        err = np.abs(character_at(path, frames.times[k]).vertices - frames.positions[k]).max()
        assert err <= report.max_error + 1e-6, (k, err, report.max_error)


def _animated_tube(path):
    """A skinned tube (Z-up root matrix, wrapper node) with CUBICSPLINE, LINEAR and STEP channels."""
    import pygltflib

    from support.gltf_build import F32, skinned_tube, write

    gltf, data, _ = skinned_tube(z_up=True, wrapper=True)
    blob = bytearray(data)

    def add(array, kind):
        a = np.ascontiguousarray(array, np.float32)
        blob.extend(b"\0" * (-len(blob) % 4))
        gltf.bufferViews.append(pygltflib.BufferView(buffer=0, byteOffset=len(blob), byteLength=a.nbytes))
        blob.extend(a.tobytes())
        extra = {"min": [float(a.min())], "max": [float(a.max())]} if kind == "SCALAR" else {}
        gltf.accessors.append(
            pygltflib.Accessor(
                bufferView=len(gltf.bufferViews) - 1, componentType=F32, count=len(a), type=kind, **extra
            )
        )
        return len(gltf.accessors) - 1

    times = add([0.0, 0.6, 1.5], "SCALAR")
    half = np.sqrt(0.5)
    rot = np.array([[0, 0, 0, 1], [0.3, 0, 0, 0.954], [0, 0, half, half]])
    tangents = np.array([[0.1, 0, 0, 0], [0, 0.2, 0, 0], [0, 0, 0.1, 0]])
    cubic = np.stack([tangents, rot, -tangents], 1).reshape(-1, 4)  # in-tangent, value, out-tangent
    mid, tip, root = (next(i for i, n in enumerate(gltf.nodes) if n.name == k) for k in ("mid", "tip", "root"))
    samplers = [
        pygltflib.AnimationSampler(input=times, output=add(cubic, "VEC4"), interpolation="CUBICSPLINE"),
        pygltflib.AnimationSampler(input=times, output=add([[0, 1, 0], [0.3, 1.2, 0], [0, 0.6, 0.4]], "VEC3")),
        pygltflib.AnimationSampler(
            input=times, output=add([[1, 1, 1], [1.2, 1, 1], [1, 1, 0.8]], "VEC3"), interpolation="STEP"
        ),
    ]
    channels = [
        pygltflib.AnimationChannel(sampler=0, target=pygltflib.AnimationChannelTarget(node=mid, path="rotation")),
        pygltflib.AnimationChannel(sampler=1, target=pygltflib.AnimationChannelTarget(node=tip, path="translation")),
        pygltflib.AnimationChannel(sampler=2, target=pygltflib.AnimationChannelTarget(node=root, path="scale")),
    ]
    gltf.animations = [pygltflib.Animation(samplers=samplers, channels=channels)]
    gltf.buffers[0].byteLength = len(blob) + (-len(blob) % 4)
    return write(gltf, bytes(blob + b"\0" * (-len(blob) % 4)), path)


def test_baked_evaluation_agrees_with_the_independent_evaluator(tmp_path):
    from support.gltf_eval import Scene

    path = _animated_tube(tmp_path / "animated.glb")
    oracle = Scene(path)
    assert animation_duration(path) == pytest.approx(1.5)
    moved = False
    for t in (0.0, 0.3, 0.6, 1.1, 1.5, 2.0):
        ours = character_at(path, t).vertices
        ref = oracle.positions(t)
        np.testing.assert_allclose(ours, ref, atol=1e-5, err_msg=f"t = {t}")
        moved |= bool(np.abs(ref - oracle.positions(0.0)).max() > 0.05)
    assert moved


def test_baked_file_is_posed_in_memory(baked, monkeypatch):
    """character_at poses the document in memory: no temporary file, no write at all."""
    import builtins
    import tempfile

    path = baked[0]
    expected = character_at(path, 0.75).vertices

    def refuse(*args, **kwargs):
        raise AssertionError("character_at wrote a file")

    real_open = builtins.open

    def read_only_open(file, mode="r", *args, **kwargs):
        if any(m in mode for m in "wax+"):
            refuse()
        return real_open(file, mode, *args, **kwargs)

    for name in ("mkstemp", "mkdtemp", "NamedTemporaryFile", "TemporaryDirectory"):
        monkeypatch.setattr(tempfile, name, refuse)
    monkeypatch.setattr(builtins, "open", read_only_open)
    np.testing.assert_array_equal(character_at(path, 0.75).vertices, expected)


@pytest.mark.parametrize("name", ["CesiumMan.glb", "Fox.glb"])
def test_shared_models_pose_like_the_independent_evaluator(name):
    from support.gltf_build import shared_model
    from support.gltf_eval import Scene, unit_weight_vertices

    path = shared_model(name)
    scene = Scene(path)
    # rigkit renormalizes skin weights that do not sum to one (CesiumMan has some); the
    # evaluator applies them as stored, so compare the vertices where both agree on the weights
    exact = unit_weight_vertices(scene, 1e-3)
    assert len(exact) > 0.9 * len(scene.positions(0.0, None))
    end = animation_duration(path)
    assert end > 0
    for t in (0.0, 0.37 * end, end):
        c = character_at(path, t)
        ref = scene.positions(t)
        assert ref.shape == c.vertices.shape
        np.testing.assert_allclose(c.vertices[exact], ref[exact], atol=1e-4 * np.ptp(ref, axis=0).max())


@pytest.mark.parametrize("name", ["CesiumMan.glb", "Fox.glb"])
def test_shared_models_render_with_their_texture(name):
    from rigkit.gltf import load_character
    from rigkit.images import decode_image
    from rigkit.viewer.baked import snapshot_of_file
    from support.gltf_build import shared_model

    path = shared_model(name)
    snap = snapshot_of_file(path, 0.5)
    material = load_character(path).materials[0]
    assert snap.texture is not None and snap.uvs is not None
    np.testing.assert_array_equal(snap.texture, decode_image(material.base_color_texture, where=name))
    assert snap.texture.shape[2] == 4 and snap.texture[..., :3].std() > 10  # a picture, not a flat colour


def _decode(path):
    from rigkit.images import decode_image

    return decode_image(path.read_bytes(), where=str(path))[..., :3].astype(int)


def _ok(r):
    from support.tooling import missing

    if r.returncode != 0 and "no OpenGL context" in r.stderr:
        missing(f"headless EGL OpenGL for rigkit render: {r.stderr.strip()}")
    assert r.returncode == 0, r.stderr


def test_render_sequence_keeps_one_camera_for_the_take(baked, tmp_path):
    """Frames of one take differ only where the character (and its shadow) is: the camera
    does not move between them, and a single --time picture is the sequence's frame."""
    from rigkit.gltf import load_character
    from rigkit.viewer.baked import BakedTake
    from rigkit.viewer.offscreen import take_camera

    path = baked[0]
    _ok(_render(path, "--out", tmp_path / "seq.png", "--frames", "0:45:15", "--size", "320x240"))
    files = [tmp_path / f"seq-{n:04d}.png" for n in (0, 15, 30, 45)]
    assert all(f.exists() for f in files) and not (tmp_path / "seq.png").exists()
    pictures = [_decode(f) for f in files]
    cam = take_camera(BakedTake(path), (320, 240))
    y0 = load_character(path).vertices[:, 1].min()

    def footprint(t):
        v = character_at(path, t).vertices
        ground = v.copy()
        ground[:, 1] = y0
        xy, _ = cam.project(np.vstack([v, ground]))
        lo, hi = np.floor(xy.min(0)) - 32, np.ceil(xy.max(0)) + 32  # and the soft shadow's spread
        mask = np.zeros((240, 320), bool)
        mask[max(0, int(240 - hi[1])) : int(240 - lo[1]), max(0, int(lo[0])) : int(hi[0])] = True
        return mask

    for k, n in enumerate((15, 30, 45), start=1):
        changed = np.abs(pictures[k] - pictures[0]).sum(2) > 0
        assert changed.mean() > 0.005  # the character moved ...
        allowed = footprint(0.0) | footprint(n / 30)
        assert not np.any(changed & ~allowed)  # ... and nothing else did: the grid stayed put
    _ok(_render(path, "--out", tmp_path / "one.png", "--time", 1.0, "--size", "320x240"))
    np.testing.assert_array_equal(_decode(tmp_path / "one.png"), pictures[2])


def test_render_contact_sheet_tiles_the_frames(baked, tmp_path):
    path = baked[0]
    _ok(_render(path, "--out", tmp_path / "seq.png", "--frames", "0:45:15", "--size", "160x120"))
    _ok(_render(path, "--out", tmp_path / "sheet.png", "--frames", "0:45:15", "--size", "160x120", "--sheet"))
    sheet = _decode(tmp_path / "sheet.png")
    assert sheet.shape == (240, 320, 3)  # 4 tiles, 2 × 2
    for i, n in enumerate((0, 15, 30, 45)):
        r, c = divmod(i, 2)
        tile = sheet[r * 120 + 20 : (r + 1) * 120, c * 160 : (c + 1) * 160]  # below the caption
        np.testing.assert_array_equal(tile, _decode(tmp_path / f"seq-{n:04d}.png")[20:])


def test_render_writes_jpeg_for_jpg(baked, tmp_path):
    path = baked[0]
    _ok(_render(path, "--out", tmp_path / "x.png", "--size", "160x120"))
    _ok(_render(path, "--out", tmp_path / "x.jpg", "--size", "160x120"))
    data = (tmp_path / "x.jpg").read_bytes()
    assert data[:3] == b"\xff\xd8\xff"
    assert np.abs(_decode(tmp_path / "x.jpg") - _decode(tmp_path / "x.png")).mean() < 4  # the same picture


def test_render_refuses_bad_arguments_before_any_work(baked, tmp_path):
    path = baked[0]
    for args, words in (
        (("--out", tmp_path / "x.tiff"), (".tiff",)),
        (("--out", tmp_path / "x.png", "--time", "9"), ("9", "tentacle.glb", "1.5")),
        (("--out", tmp_path / "x.png", "--time", "-1"), ("-1", "negative")),
        (("--out", tmp_path / "x.png", "--frames", "0:90"), ("frame 46", "tentacle.glb")),
        (("--out", tmp_path / "x.png", "--frames", "5:2"), ("--frames",)),
        (("--out", tmp_path / "x.png", "--sheet"), ("--sheet",)),
        (("--out", tmp_path / "x.png", "--camera", "diagonal"), ("--camera", "diagonal")),
    ):
        r = _render(path, *args)
        assert r.returncode == 2, (args, r.stderr)
        assert all(w in r.stderr for w in words), (args, r.stderr)
        assert "Traceback" not in r.stderr
    assert not list(tmp_path.iterdir())  # nothing written
    # a missing file with a bad suffix: the suffix is checked first, without opening the file
    r = _render(tmp_path / "missing.glb", "--out", tmp_path / "x.bmp")
    assert r.returncode == 2 and ".bmp" in r.stderr


def test_render_ground_shadow_darkens_under_the_character(baked, tmp_path):
    """The contact shadow: the ground right under the tentacle's base is darker than the
    ground far from it, both seen through the same camera."""
    from rigkit.viewer.baked import BakedTake
    from rigkit.viewer.offscreen import take_camera

    path = baked[0]
    _ok(_render(path, "--out", tmp_path / "high.png", "--time", 0, "--size", "320x240", "--camera", "30,40"))
    image = _decode(tmp_path / "high.png")
    cam = take_camera(BakedTake(path), (320, 240), (30.0, 40.0))
    toward = np.array([np.cos(np.radians(30)), 0.0, -np.sin(np.radians(30))])  # across the view, on the ground
    rest = character_at(path, 0.0).vertices
    base = rest[rest[:, 1] < rest[:, 1].min() + 0.02]
    r = 0.5 * (base.max(0) - base.min(0)).max()  # the tube's radius at the base
    centre = base.mean(0)
    pix = []
    for offset in (1.25 * r, 4 * r):  # just outside the tube's outline, and far away, on the ground
        p = centre + offset * toward
        (x, y), _ = cam.project(p)
        pix.append(image[240 - 1 - int(y), int(x)].sum())
    assert pix[0] < pix[1] - 25
