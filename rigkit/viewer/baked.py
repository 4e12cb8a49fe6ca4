"""A glTF file's animation evaluated at a time, as a picture's :class:`Snapshot`.

glTF animations drive node ``translation`` / ``rotation`` / ``scale`` and morph ``weights``.
Sampling them (glTF 2.0 §3.11: LINEAR — spherical-linear for rotations —, STEP, and
CUBICSPLINE Hermite with in-tangent, value, out-tangent triples scaled by the key
interval) gives the node values at time T; the document with those values written into
its nodes *is* the posed scene, which :func:`rigkit.gltf.load.character_from_document`
turns into a world-space mesh (it applies node transforms, morph weights and skins). So
this module only samples and rewrites the nodes in memory (no file is written), and
reuses the loader for everything else.
"""

from __future__ import annotations

import copy
import dataclasses
import os

import numpy as np
from scipy.spatial.transform import Rotation, Slerp

from rigkit.errors import GLTFError, InputError
from rigkit.gltf.container import Document, read_document
from rigkit.gltf.load import character_from_document
from rigkit.images import decode_image
from rigkit.model import Character
from rigkit.viewer.offscreen import Snapshot

_PATHS = {"translation": 3, "rotation": 4, "scale": 3}


def sample(times: np.ndarray, values: np.ndarray, interpolation: str, t: float, rotation: bool = False) -> np.ndarray:
    """Value of one animation sampler at time ``t`` (held constant outside its key range).

    ``values`` is (T, n) for LINEAR/STEP and (3T, n) — in-tangent, value, out-tangent per
    key — for CUBICSPLINE.
    """
    times = np.asarray(times, float).reshape(-1)
    n_keys = len(times)
    if interpolation == "CUBICSPLINE":
        v = np.asarray(values, float).reshape(n_keys, 3, -1)
        key_values = v[:, 1]
    else:
        key_values = np.asarray(values, float).reshape(n_keys, -1)
    if t <= times[0] or n_keys == 1:
        out = key_values[0]
    elif t >= times[-1]:
        out = key_values[-1]
    else:
        k = int(np.searchsorted(times, t, side="right") - 1)
        dt = times[k + 1] - times[k]
        s = (t - times[k]) / dt
        if interpolation == "STEP":
            out = key_values[k]
        elif interpolation == "CUBICSPLINE":
            p0, m0 = v[k, 1], dt * v[k, 2]
            p1, m1 = v[k + 1, 1], dt * v[k + 1, 0]
            s2, s3 = s * s, s * s * s
            out = (2 * s3 - 3 * s2 + 1) * p0 + (s3 - 2 * s2 + s) * m0 + (-2 * s3 + 3 * s2) * p1 + (s3 - s2) * m1
        elif rotation:  # scipy's Slerp takes the shorter way round, as glTF viewers do
            out = Slerp([0.0, 1.0], Rotation.from_quat(key_values[k : k + 2]))(s).as_quat()
        else:
            out = (1 - s) * key_values[k] + s * key_values[k + 1]
    if rotation:
        out = out / np.linalg.norm(out)
    return np.asarray(out, float)


def posed_json(doc: Document, t: float, animation: int = 0) -> dict:
    """A copy of the document's JSON with ``animations[animation]`` applied at time ``t``."""
    gl = dict(doc.json)
    gl["nodes"] = [copy.copy(n) for n in doc.items("nodes")]  # only node values change
    anims = doc.items("animations")
    if not anims:
        return gl
    where = f"animations[{animation}]"
    anim = doc.item("animations", animation, where)
    if not isinstance(anim, dict):
        raise GLTFError(f"{where} is not a JSON object", doc.path)
    samplers, channels = anim.get("samplers", []), anim.get("channels", [])
    for name, value in (("samplers", samplers), ("channels", channels)):
        if not isinstance(value, list):
            raise GLTFError(f"{where}.{name} is not a list", doc.path)
    for ci, ch in enumerate(channels):
        cw = f"{where}.channels[{ci}]"
        tgt = ch.get("target", {}) if isinstance(ch, dict) else None
        if not isinstance(tgt, dict):
            raise GLTFError(f"{cw}: the channel or its target is not a JSON object", doc.path)
        node_i, path = tgt.get("node"), tgt.get("path")
        if node_i is None or path not in (*_PATHS, "weights"):
            continue  # pointer/extension channels move nothing we draw
        doc.item("nodes", node_i, f"{cw}.target.node")  # checks the index
        si = ch.get("sampler")
        if isinstance(si, bool) or not isinstance(si, int) or not 0 <= si < len(samplers):
            raise GLTFError(f"{cw}.sampler refers to a sampler the animation does not have", doc.path)
        smp = samplers[si]
        if not isinstance(smp, dict):
            raise GLTFError(f"{where}.samplers[{si}] is not a JSON object", doc.path)
        times = doc.accessor(smp.get("input"), f"{where}.samplers[{si}].input").reshape(-1)
        values = doc.accessor(smp.get("output"), f"{where}.samplers[{si}].output")
        interp = smp.get("interpolation", "LINEAR")
        if interp not in ("LINEAR", "STEP", "CUBICSPLINE"):
            raise GLTFError(f"{where}.samplers[{si}].interpolation {interp!r} is not a glTF interpolation", doc.path)
        try:
            value = sample(times, values, interp, t, rotation=path == "rotation")
        except ValueError as exc:  # zero quaternions, key counts that do not match
            raise GLTFError(f"{where}.samplers[{si}]: cannot sample ({exc})", doc.path) from None
        out = gl["nodes"][node_i]
        if path in _PATHS and "matrix" in out:  # an animated node is TRS (spec); drop its matrix
            m = np.asarray(out.pop("matrix"), float).reshape(4, 4).T
            out.setdefault("translation", m[:3, 3].tolist())
        out[path] = [float(x) for x in value]
    return gl


def posed_character(doc: Document, t: float, animation: int = 0) -> Character:
    """The document's character posed by ``animations[animation]`` at time ``t``.

    Its rest pose when it has no animation. The posed JSON is handed to the loader in
    memory, sharing the document's buffers; errors name the document's file.
    """
    if not np.isfinite(t):
        raise InputError(f"--time must be a finite number of seconds, got {t}")
    if not doc.items("animations"):
        return character_from_document(doc)
    return character_from_document(dataclasses.replace(doc, json=posed_json(doc, float(t), animation)))


def character_at(path: str | os.PathLike, t: float = 0.0, animation: int = 0) -> Character:
    """The file's character posed by its animation at time ``t``, as a :class:`rigkit.gltf.Character`.

    Its rest pose when it has no animation.
    """
    if not np.isfinite(t):
        raise InputError(f"--time must be a finite number of seconds, got {t}")
    return posed_character(read_document(path), t, animation)


def animation_duration(path: str | os.PathLike) -> float:
    """The last key time over all samplers of the file's first animation (0 without one)."""
    doc = read_document(path)
    anims = doc.items("animations")
    if not anims:
        return 0.0
    end = 0.0
    for si, smp in enumerate(doc.item("animations", 0, "animations[0]").get("samplers", [])):
        end = max(end, float(doc.accessor(smp.get("input"), f"animations[0].samplers[{si}].input").max()))
    return end


def snapshot_of_file(path: str | os.PathLike, t: float = 0.0) -> Snapshot:
    """What ``rigkit render FILE --time T`` draws: the mesh at T, textured if it has one."""
    doc = read_document(path)  # read once: the posed and the rest character share it
    c = posed_character(doc, t)
    rest = character_from_document(doc).vertices  # the view depends on the rest shape, not on t
    if rest.shape != c.vertices.shape:
        rest = c.vertices
    texture = None
    if c.materials and c.materials[0].base_color_texture is not None:
        texture = decode_image(
            c.materials[0].base_color_texture,
            where=f"{os.fspath(path)}: material {c.materials[0].name!r} base color texture",
        )
    return Snapshot(c.faces, c.vertices, c.normals, c.uvs if texture is not None else None, texture, rest)
