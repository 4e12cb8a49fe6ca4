"""rigkit.gltf.animation: clips sample as the independent evaluator does; damaged ones say why.

The damage test takes the real characters' animations and breaks them in the ways issue
#18 found (``rigkit render`` used to answer with tracebacks): an output whose count does
not match its input, a null target, a ``matrix`` node driven by channels, samplers given as
an object, non-increasing times, NaN keys, accessors of the wrong type. Each must be one
:class:`GLTFError` line naming the file and the field at fault, both from :func:`clips` and
from the renderer's :func:`posed_character`.
"""

from __future__ import annotations

import copy
import dataclasses
import struct

import numpy as np
import pytest
from scipy.spatial.transform import Rotation, Slerp

from rigkit.errors import GLTFError
from rigkit.gltf.animation import clips, sample
from rigkit.gltf.container import read_document
from rigkit.gltf.load import character_from_document
from rigkit.viewer.baked import posed_character
from support.gltf_eval import Scene
from support.models import model_path

ANIMATED = ("CesiumMan.glb", "Fox.glb", "RiggedFigure.glb", "RiggedSimple.glb")


def test_rotation_keys_blend_as_scipys_slerp():
    rng = np.random.default_rng(18)
    q = Rotation.random(200, random_state=rng).as_quat()
    q[100:] = (Rotation.from_quat(q[:100]) * Rotation.from_rotvec(rng.normal(scale=1e-7, size=(100, 3)))).as_quat()
    signs = rng.choice([-1.0, 1.0], size=(200, 1))  # either sign of a key is the same rotation
    times = np.array([0.0, 0.5])
    for a, b, s in zip(q[::2], (q * signs)[1::2], rng.uniform(size=100), strict=True):
        ours = Rotation.from_quat(sample(times, np.stack([a, b]), "LINEAR", 0.5 * s, rotation=True))
        ref = Slerp([0.0, 1.0], Rotation.from_quat([a, b]))(s)
        assert (ours.inv() * ref).magnitude() < 1e-12


@pytest.mark.parametrize("name", ANIMATED)
def test_clip_world_matrices_are_the_independent_evaluators(name):
    path = model_path(name)
    doc, scene = read_document(path), Scene(path)
    found = clips(doc)
    assert len(found) == len(scene.g.animations) > 0
    for k, clip in enumerate(found):
        assert clip.duration == max(float(scene.accessor(s.input).max()) for s in scene.g.animations[k].samplers)
        for t in np.array([-0.2, 0.0, 0.31, 0.77, 1.0, 1.4]) * clip.duration:
            ref = np.stack(scene.world(scene.pose(k, t)[0]))
            # 1e-6: the evaluator blends nearly equal quaternions linearly, rigkit slerps them
            np.testing.assert_allclose(clip.world_matrices(t), ref, rtol=0, atol=1e-6 * max(1.0, np.abs(ref).max()))


@pytest.mark.parametrize("name", ANIMATED)
def test_clip_pose_skins_the_character_as_the_loader_poses_the_file(name):
    """The rig's skinning (joint motions from rest, on the loaded vertices) under Clip.pose is
    what the loader makes of the file with the clip's values written into its nodes."""
    path = model_path(name)
    doc = read_document(path)
    c = character_from_document(doc)
    clip = clips(doc)[0]
    ones = np.ones((c.n_vertices, 1))
    moved = 0.0
    for t in (0.0, 0.4 * clip.duration, clip.duration):
        world = clip.pose(c.skeleton, t)
        assert world.shape == (len(c.skeleton), 4, 4)
        motion = (world @ np.linalg.inv(c.skeleton.rest_world))[c.joints][..., :3, :]
        skinned = np.einsum("vk,vkij,vj->vi", c.weights, motion, np.hstack([c.vertices, ones]))
        posed = posed_character(doc, t).vertices
        np.testing.assert_allclose(skinned, posed, rtol=0, atol=1e-6 * c.diagonal)
        moved = max(moved, float(np.abs(skinned - c.vertices).max()))
    assert moved > 1e-2 * c.diagonal  # the clip moves the mesh


# --- damaged animations ---------------------------------------------------------------


def _float_slot(gl: dict, accessor: int, key: int, comp: int = 0) -> int:
    acc = gl["accessors"][accessor]
    view = gl["bufferViews"][acc["bufferView"]]
    width = {"SCALAR": 1, "VEC3": 3, "VEC4": 4}[acc["type"]]
    stride = view.get("byteStride") or 4 * width
    return view.get("byteOffset", 0) + acc.get("byteOffset", 0) + key * stride + 4 * comp


def _first_channel_using(gl: dict, field: str, accessor: int) -> str:
    """The field the validator meets first for a damaged accessor (files share them)."""
    for a, anim in enumerate(gl["animations"]):
        if field == "input":  # every sampler's times are checked, in order, before the channels
            for s, smp in enumerate(anim["samplers"]):
                if smp["input"] == accessor:
                    return f"animations[{a}].samplers[{s}].input"
        for ch in anim["channels"]:
            if anim["samplers"][ch["sampler"]][field] == accessor:
                return f"animations[{a}].samplers[{ch['sampler']}].{field}"
    raise AssertionError("accessor unused")


def damage(kind: str, gl: dict, blob: bytearray, rng: np.random.Generator) -> str:
    """Break ``gl`` / ``blob`` in place one way; return the field the error must name."""
    a = int(rng.integers(len(gl["animations"])))
    anim = gl["animations"][a]
    s = int(rng.integers(len(anim["samplers"])))
    c = int(rng.integers(len(anim["channels"])))
    if kind == "output count":
        ch = anim["channels"][c]
        smp = anim["samplers"][ch["sampler"]]
        gl["accessors"].append(dict(gl["accessors"][smp["output"]], count=gl["accessors"][smp["output"]]["count"] - 1))
        smp["output"] = len(gl["accessors"]) - 1
        return _first_channel_using(gl, "output", smp["output"])
    if kind == "null target":
        anim["channels"][c]["target"] = None
        return f"animations[{a}].channels[{c}].target"
    if kind == "matrix node":
        node = anim["channels"][c]["target"]["node"]
        gl["nodes"][node].update(matrix=[1.0, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1])
        first = next(i for i, ch in enumerate(anim["channels"]) if ch["target"]["node"] == node)
        earlier = [
            f"animations[{b}].channels[{i}].target.node"
            for b in range(a)
            for i, ch in enumerate(gl["animations"][b]["channels"])
            if ch["target"]["node"] == node
        ]
        return earlier[0] if earlier else f"animations[{a}].channels[{first}].target.node"
    if kind == "samplers as a dict":
        anim["samplers"] = {str(i): x for i, x in enumerate(anim["samplers"])}
        return f"animations[{a}].samplers"
    if kind == "non-increasing times":
        acc = anim["samplers"][s]["input"]
        k = int(rng.integers(1, gl["accessors"][acc]["count"]))
        before = struct.unpack_from("<f", blob, _float_slot(gl, acc, k - 1))[0]
        struct.pack_into("<f", blob, _float_slot(gl, acc, k), before - float(rng.uniform(0.0, 0.1)))
        return _first_channel_using(gl, "input", acc)
    if kind == "NaN key":
        ch = anim["channels"][c]
        acc = anim["samplers"][ch["sampler"]]["output"]
        k = int(rng.integers(gl["accessors"][acc]["count"]))
        struct.pack_into("<f", blob, _float_slot(gl, acc, k), float("nan"))
        return _first_channel_using(gl, "output", acc)
    if kind == "input of the wrong type":
        ch = anim["channels"][c]
        anim["samplers"][ch["sampler"]]["input"] = anim["samplers"][ch["sampler"]]["output"]  # VEC3/VEC4 keys
        return f"animations[{a}].samplers[{ch['sampler']}].input"
    if kind == "output of the wrong type":
        ch = anim["channels"][c]
        smp = anim["samplers"][ch["sampler"]]
        smp["output"] = smp["input"]  # SCALAR times where VEC3/VEC4 values belong
        return _first_channel_using(gl, "output", smp["output"])
    raise AssertionError(kind)


KINDS = (
    "output count",
    "null target",
    "matrix node",
    "samplers as a dict",
    "non-increasing times",
    "NaN key",
    "input of the wrong type",
    "output of the wrong type",
)


@pytest.mark.parametrize("name", ("CesiumMan.glb", "Fox.glb"))
@pytest.mark.parametrize("kind", KINDS)
def test_damaged_animations_are_one_line_errors_naming_the_field(name, kind):
    doc = read_document(model_path(name))
    rng = np.random.default_rng([KINDS.index(kind), len(name)])
    for _ in range(6):
        gl, blob = copy.deepcopy(doc.json), bytearray(doc.buffers[0])
        field = damage(kind, gl, blob, rng)
        bad = dataclasses.replace(doc, json=gl, buffers=[bytes(blob), *doc.buffers[1:]])
        for call in (lambda d=bad: clips(d), lambda d=bad: posed_character(d, 0.3)):
            with pytest.raises(GLTFError) as err:
                call()
            message = str(err.value)
            assert "\n" not in message and message.startswith(f"{doc.path}: "), message
            assert f"{field} " in message or f"{field}:" in message, (field, message)
