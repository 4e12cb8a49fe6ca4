"""Exports onto the character's own file (issue #14 items 1, 2, 3, 5), on the real characters.

Each development character is rigged from its ``rigkit init`` starter rig and baked; every
encoding is written and checked with the independent evaluator (tests/support/gltf_eval.py)
and the Khronos validator:

- ``skin`` keeps the file's skeleton (joint nodes, names, hierarchy, inverse bind matrices),
  its own animations (byte-equal samplers) and textures, and plays within its reported error;
- ``skin+morph`` plays the rig's exact frames within 1e-5 of the diagonal, and with its
  morphs off the skeleton's pose (the ``skin`` export's);
- an exported file loads back and bakes again, with the same rig file, to the same frames;
- ``pca`` meets its bound or fails naming the targets needed; ``--quantize`` reports its error;
- 0 errors and 0 warnings from the validator for every encoding.
"""

from __future__ import annotations

import json

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from rigkit.cli import main
from rigkit.errors import ExportError
from rigkit.gltf import export_animation, load_character, save_character
from rigkit.gltf.container import read_document
from rigkit.rig import Rig, RigSpec
from rigkit.shapes import skinned_tentacle
from support.gltf_eval import Scene
from support.models import load_model, model_path
from support.tooling import require_validator

CHARACTERS = ("CesiumMan.glb", "Fox.glb", "RiggedFigure.glb", "RiggedSimple.glb")
FPS = 6.0


@pytest.fixture(scope="module", params=CHARACTERS)
def take(request, tmp_path_factory):
    name = request.param
    folder = tmp_path_factory.mktemp(name.split(".")[0])
    rig_file = folder / "starter.rig.toml"
    assert main(["init", str(model_path(name)), "--out", str(rig_file)]) == 0
    rig = Rig(load_model(name), RigSpec.load(rig_file))
    return name, rig, rig.bake(fps=FPS), folder, rig_file


def _validate(path):
    modules = require_validator()
    from rigkit.gltf.validator import validate

    v = validate(path, modules=modules)
    assert v.errors == 0 and v.warnings == 0, (path.name, v.summary())


def _played(path, times, animation=0):
    scene = Scene(path)
    return scene, np.stack([scene.positions(float(t), animation) for t in times])


def _frame_error(path, frames, diagonal, every=2):
    """Largest vertex distance (relative to ``diagonal``) between the file's take and the frames."""
    idx = np.arange(0, len(frames.times), every)
    _, shown = _played(path, frames.times[idx])
    return float(np.linalg.norm(shown - frames.positions[idx], axis=2).max() / diagonal)


def test_skin_animates_the_files_own_skeleton(take):
    name, rig, frames, folder, _ = take
    src = read_document(model_path(name))
    out = folder / "skin.glb"
    report = rig.export(out, frames, encoding="skin")
    _validate(out)
    doc = read_document(out)
    # the same skin: joint nodes, names, hierarchy, inverse bind matrices
    assert [s["joints"] for s in doc.json["skins"]] == [s["joints"] for s in src.json["skins"]]
    assert [n.get("name") for n in doc.json["nodes"]] == [n.get("name") for n in src.json["nodes"]]
    joints = {j for s in src.json["skins"] for j in s["joints"]}
    for j in joints:
        assert doc.json["nodes"][j].get("children", []) == src.json["nodes"][j].get("children", [])
    for s_new, s_old in zip(doc.json["skins"], src.json["skins"], strict=True):
        np.testing.assert_array_equal(
            doc.accessor(s_new["inverseBindMatrices"], "ibm"), src.accessor(s_old["inverseBindMatrices"], "ibm")
        )
    # the take is new and first; channels only on the file's joints, rotation on each
    take_anim = doc.json["animations"][0]
    assert take_anim["name"] == "rigkit" and report.joints > 0
    targets = {c["target"]["node"] for c in take_anim["channels"]}
    assert targets <= joints and len(targets) == report.joints
    # the file's own clips, unchanged: same names, channels and sampler values
    own = src.json.get("animations", [])
    assert len(doc.json["animations"]) == len(own) + 1
    for a_new, a_old in zip(doc.json["animations"][1:], own, strict=True):
        assert a_new.get("name") == a_old.get("name") and a_new["channels"] == a_old["channels"]
        for s_new, s_old in zip(a_new["samplers"], a_old["samplers"], strict=True):
            for key in ("input", "output"):
                np.testing.assert_array_equal(doc.accessor(s_new[key], key), src.accessor(s_old[key], key))
    # images byte for byte
    for i_new, i_old in zip(doc.json.get("images", []), src.json.get("images", []), strict=True):
        assert _image_bytes(doc, i_new) == _image_bytes(src, i_old)
    # plays within its reported error, which is the deformer's shape beyond plain skinning
    err = _frame_error(out, frames, rig.character.diagonal)
    assert err <= report.relative_error * (1 + 1e-4) + 1e-6
    assert report.relative_error > 1e-4  # the motor deformer is not linear blend skinning


def _image_bytes(doc, image):
    view = doc.json["bufferViews"][image["bufferView"]]
    off = view.get("byteOffset", 0)
    return doc.buffers[view["buffer"]][off : off + view["byteLength"]]


def test_skin_plus_morph_plays_the_exact_frames(take):
    _name, rig, frames, folder, _ = take
    out = folder / "skin+morph.glb"
    report = rig.export(out, frames, encoding="skin+morph")
    _validate(out)
    assert report.relative_error <= 1e-5 and report.targets == len(frames.times)
    assert _frame_error(out, frames, rig.character.diagonal) <= 1e-5
    # morphs off: the skeleton alone, what the skin export plays
    skin = folder / "skin-only.glb"
    rig.export(skin, frames, encoding="skin")
    scene = Scene(out)
    for node in scene.g.nodes:
        if node.mesh is not None and scene.g.meshes[node.mesh].weights:
            scene.g.meshes[node.mesh].weights = [0.0] * len(scene.g.meshes[node.mesh].weights)
    weights_channels = [c for c in scene.g.animations[0].channels if c.target.path == "weights"]
    assert weights_channels
    scene.g.animations[0].channels = [c for c in scene.g.animations[0].channels if c.target.path != "weights"]
    t = float(frames.times[len(frames.times) // 2])
    np.testing.assert_allclose(scene.positions(t), Scene(skin).positions(t), rtol=0, atol=1e-6 * rig.character.diagonal)


def test_an_export_bakes_again_to_the_same_frames(take):
    _name, rig, frames, folder, rig_file = take
    out = folder / "again.glb"
    rig.export(out, frames, encoding="skin+morph")
    again = Rig(load_character(out), RigSpec.load(rig_file)).bake(fps=FPS)
    # the file's rest pose is the source's to float32 (it keeps the source's own accessors)
    np.testing.assert_allclose(again.positions, frames.positions, rtol=0, atol=1e-6 * rig.character.diagonal)


ENCODINGS = ("morph", "pca", "skin+pca", "skin+morph+quantize", "morph+quantize", "skin+pca+quantize")


@pytest.mark.parametrize("encoding", ENCODINGS)
def test_every_encoding_validates_and_reports_its_error(take, encoding):
    _name, rig, frames, folder, _ = take
    out = folder / f"{encoding}.glb"
    kw = {"compress": "skin+pca" in encoding, "quantize": encoding.endswith("+quantize")}
    enc = encoding.removesuffix("+quantize").replace("skin+pca", "skin+morph")
    # every character quantizes, whatever its deltas' size (the Fox's reach tens of units)
    report = rig.export(out, frames, encoding=enc, max_targets=len(frames.times) + 1, **kw)
    _validate(out)
    err = _frame_error(out, frames, rig.character.diagonal)
    assert err <= report.relative_error * (1 + 1e-4) + 2e-7
    if enc in ("pca",) or kw["compress"]:
        assert report.relative_error <= 1e-4
    elif kw["quantize"]:
        # int16 steps of a target's largest delta / 32767: deltas up to the diagonal round by
        # up to √3/2 / 32767 ≈ 2.6e-5 of it
        assert report.relative_error <= 1e-5 + 2.7e-5
    else:
        assert report.relative_error <= 1e-5
    if kw["quantize"]:
        doc = read_document(out)
        assert "KHR_mesh_quantization" in doc.json["extensionsRequired"]
        assert any("int16" in n for n in report.notes)


def test_pca_meets_its_bound_or_says_how_many_targets_it_needs(take):
    _name, rig, frames, folder, _ = take
    out = folder / "pca8.glb"
    try:
        report = rig.export(out, frames, encoding="pca", tolerance=1e-5)
    except ExportError as e:
        msg = str(e)
        assert "\n" not in msg and "the bound 1e-05 of the diagonal needs" in msg and not out.exists()
        needed = int(msg.split(" needs ")[1].split()[0])
        assert needed > 8
        report = rig.export(out, frames, encoding="pca", tolerance=1e-5, max_targets=needed)
        assert report.targets <= needed
    assert report.relative_error <= 1e-5
    assert _frame_error(out, frames, rig.character.diagonal, every=3) <= 1e-5


def test_cesium_man_keeps_its_19_joints_walk_and_texture(tmp_path):
    c = load_model("CesiumMan.glb")
    assert len(c.skeleton) == 19
    src = read_document(model_path("CesiumMan.glb"))
    # one joint turned about its origin, the rest following; the frames are its plain skinning
    sk = c.skeleton
    t = np.arange(4) / 4
    pose = []
    for ti in t:
        turn = np.eye(4)
        turn[:3, :3] = Rotation.from_euler("x", 60 * ti, degrees=True).as_matrix()
        o = sk.rest_world[5][:3, 3]
        about = np.eye(4)
        about[:3, 3] = o - turn[:3, :3] @ o
        pose.append(sk.pose({5: about @ turn @ sk.rest_world[5]})[0])
    pose = np.stack(pose)
    deltas = pose @ np.linalg.inv(sk.rest_world)
    W = c.dense_weights()
    frames = np.einsum("vj,fjik,vk->fvi", W, deltas[..., :3, :], np.c_[c.vertices, np.ones(c.n_vertices)])
    out = tmp_path / "cesium.gltf"  # .gltf + .bin output too
    report = export_animation(out, c, t, frames, encoding="skin", skeleton=pose)
    _validate(out)
    doc = read_document(out)
    # plain skinning plays exactly, to the renormalized weights' 16 bits (210 vertices' sums were off)
    assert report.joints == 1 and report.max_error <= 1e-5 * c.diagonal
    assert _frame_error_of(out, t, frames) <= report.max_error * (1 + 1e-4) + 1e-7
    assert len(doc.json["skins"][0]["joints"]) == 19
    assert [a.get("name") for a in doc.json["animations"]][1:] == [a.get("name") for a in src.json["animations"]]
    assert _image_bytes(doc, doc.json["images"][0])[:2] == b"\xff\xd8"  # the JPEG stays a JPEG
    assert _image_bytes(doc, doc.json["images"][0]) == _image_bytes(src, src.json["images"][0])
    # the walk, now the second clip, still plays as in the source file (where the source's
    # weights sum to one: the others, renormalized, now play as rigkit and the validator read them)
    src_scene, out_scene = Scene(model_path("CesiumMan.glb")), Scene(out)
    sums = src_scene.accessor(src_scene.g.meshes[0].primitives[0].attributes.WEIGHTS_0).sum(axis=1)
    ok = np.abs(sums - 1) < 1e-6
    assert ok.mean() > 0.9
    for ti in (0.3, 1.1):
        np.testing.assert_allclose(out_scene.positions(ti, 1)[ok], src_scene.positions(ti, 0)[ok], rtol=0, atol=1e-6)


def _frame_error_of(path, times, frames):
    _, shown = _played(path, times)
    return float(np.linalg.norm(shown - frames, axis=2).max())


def test_the_asset_block_and_the_clips_are_kept(take):
    name, rig, frames, folder, _ = take
    out = folder / "kept.glb"
    rig.export(out, frames)  # the default encoding of a skinned character from a file: skin
    doc = read_document(out)
    src = read_document(model_path(name))
    for key in ("copyright", "extras"):  # the Fox is CC-BY: its attribution must travel with it
        assert doc.json["asset"].get(key) == src.json["asset"].get(key), key
    if name == "Fox.glb":
        assert "copyright" in doc.json["asset"]
    own = [a.get("name") for a in src.json.get("animations", [])]
    assert [a.get("name") for a in doc.json["animations"]] == ["rigkit", *own]
    assert doc.json["animations"][0]["channels"][0]["target"]["path"] in ("rotation", "translation")


def test_morph_targets_of_the_file_keep_playing(tmp_path):
    """AnimatedMorphCube: its own two targets and their animation survive new correctives."""
    c = load_model("AnimatedMorphCube.glb")
    src = model_path("AnimatedMorphCube.glb")
    t = np.linspace(0.0, 1.0, 5)
    bump = np.sin(np.pi * t)[:, None, None] * 0.05 * c.diagonal * (c.vertices[None, :, 1:2] > 0)
    frames = c.vertices[None] + bump * np.array([0.0, 1.0, 0.0])
    out = tmp_path / "cube.glb"
    report = export_animation(out, c, t, frames, encoding="morph")
    _validate(out)
    assert report.relative_error <= 1e-5
    scene = Scene(out)
    shown = np.stack([scene.positions(ti, 0) for ti in t])
    assert np.linalg.norm(shown - frames, axis=2).max() <= 1e-5 * c.diagonal
    before, after = Scene(src), scene
    for ti in (0.4, 1.3):  # the file's own animation, now the second, plays as before
        np.testing.assert_allclose(after.positions(ti, 1), before.positions(ti, 0), rtol=0, atol=1e-6)
    # the cube has tangents (and tangent targets of its own): they stay, every target gets a
    # TANGENT displacement, and the played tangents stay across the played normals
    prim = read_document(out).json["meshes"][0]["primitives"][0]
    own = read_document(src).json["meshes"][0]["primitives"][0]
    assert prim["attributes"]["TANGENT"] == own["attributes"]["TANGENT"]
    assert all("TANGENT" in tgt for tgt in prim["targets"])
    assert not [n for n in report.notes if "TANGENT" in n], report.notes
    for ti in t:
        tan, nrm = scene.directions("TANGENT", ti, 0), scene.directions("NORMAL", ti, 0)
        assert np.abs(np.einsum("ij,ij->i", tan, nrm)).max() < 5e-3


def test_an_extension_rigkit_cannot_keep_is_refused(tmp_path):
    path = tmp_path / "t.gltf"
    save_character(path, skinned_tentacle())
    js = json.loads(path.read_text())
    js["extensionsUsed"] = ["KHR_draco_mesh_compression"]
    path.write_text(json.dumps(js))
    c = load_character(path)
    with pytest.raises(ExportError, match="KHR_draco_mesh_compression") as e:
        export_animation(tmp_path / "o.glb", c, [0.0], c.vertices[None], encoding="morph")
    assert "\n" not in str(e.value) and not (tmp_path / "o.glb").exists()


def test_extensions_and_extras_pass_through(tmp_path):
    path = tmp_path / "t.gltf"
    save_character(path, skinned_tentacle())
    js = json.loads(path.read_text())
    js["extensionsUsed"] = ["KHR_materials_emissive_strength"]
    glow = {"KHR_materials_emissive_strength": {"emissiveStrength": 2.0}}
    js["materials"] = [{"name": "glow", "emissiveFactor": [1.0, 0.5, 0.0], "extensions": glow}]
    js["meshes"][0]["primitives"][0]["material"] = 0
    js["asset"]["extras"] = {"author": "someone"}
    js["nodes"][0]["extras"] = {"tag": 7}
    path.write_text(json.dumps(js))
    c = load_character(path)
    out = tmp_path / "o.glb"
    export_animation(out, c, [0.0, 1.0], np.stack([c.vertices, c.vertices * 1.01]), encoding="morph")
    _validate(out)
    doc = read_document(out).json
    assert doc["extensionsUsed"] == ["KHR_materials_emissive_strength"]
    assert doc["materials"][0]["extensions"] == js["materials"][0]["extensions"]
    assert doc["asset"]["extras"] == {"author": "someone"} and doc["nodes"][0]["extras"] == {"tag": 7}
