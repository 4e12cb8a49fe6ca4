"""A glTF file's animation evaluated at a time, as a picture's :class:`Snapshot`.

glTF animations drive node ``translation`` / ``rotation`` / ``scale`` and morph ``weights``.
Sampling them (glTF 2.0 §3.11: LINEAR — spherical-linear for rotations —, STEP, and
CUBICSPLINE Hermite with in-tangent, value, out-tangent triples scaled by the key
interval) gives the node values at time T; the document with those values written into
its nodes *is* the posed scene, which :func:`rigkit.gltf.load_character` turns into a
world-space mesh (it applies node transforms, morph weights and skins). So this module
only samples and rewrites the nodes, and reuses the loader for everything else.
"""

from __future__ import annotations

import base64
import copy
import json
import os
import struct
import tempfile
from pathlib import Path

import numpy as np

from rigkit.errors import GLTFError, InputError
from rigkit.viewer.offscreen import Snapshot
from rigkit.gltf.uris import load_uri
from rigkit.gltf import load_character
from rigkit.gltf.load import read_document
from rigkit.images import decode_image

_PATHS = {"translation": 3, "rotation": 4, "scale": 3}


def _slerp(a: np.ndarray, b: np.ndarray, s: float) -> np.ndarray:
    a, b = a / np.linalg.norm(a), b / np.linalg.norm(b)
    d = float(np.dot(a, b))
    if d < 0:  # the shorter way round
        b, d = -b, -d
    if d > 0.9995:
        q = a + s * (b - a)
    else:
        th = np.arccos(d)
        q = (np.sin((1 - s) * th) * a + np.sin(s * th) * b) / np.sin(th)
    return q / np.linalg.norm(q)


def sample(times: np.ndarray, values: np.ndarray, interpolation: str, t: float,
           rotation: bool = False) -> np.ndarray:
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
        elif rotation:
            out = _slerp(key_values[k], key_values[k + 1], s)
        else:
            out = (1 - s) * key_values[k] + s * key_values[k + 1]
    if rotation:
        out = out / np.linalg.norm(out)
    return np.asarray(out, float)


def posed_json(doc, t: float, animation: int = 0) -> dict:
    """A copy of the document's JSON with ``animations[animation]`` applied at time ``t``."""
    gl = copy.deepcopy(doc.json)
    anims = doc.items("animations")
    if not anims:
        return gl
    where = f"animations[{animation}]"
    anim = doc.item("animations", animation, where)
    samplers = anim.get("samplers", [])
    for ci, ch in enumerate(anim.get("channels", [])):
        cw = f"{where}.channels[{ci}]"
        tgt = ch.get("target", {}) if isinstance(ch, dict) else {}
        node_i, path = tgt.get("node"), tgt.get("path")
        if node_i is None or path not in (*_PATHS, "weights"):
            continue  # pointer/extension channels move nothing we draw
        node = doc.item("nodes", node_i, f"{cw}.target.node")
        si = ch.get("sampler")
        if isinstance(si, bool) or not isinstance(si, int) or not 0 <= si < len(samplers):
            raise GLTFError(f"{cw}.sampler refers to a sampler the animation does not have", doc.path)
        smp = samplers[si]
        times = doc.accessor(smp.get("input"), f"{where}.samplers[{si}].input").reshape(-1)
        values = doc.accessor(smp.get("output"), f"{where}.samplers[{si}].output")
        interp = smp.get("interpolation", "LINEAR")
        if interp not in ("LINEAR", "STEP", "CUBICSPLINE"):
            raise GLTFError(f"{where}.samplers[{si}].interpolation {interp!r} is not a glTF interpolation",
                            doc.path)
        value = sample(times, values, interp, t, rotation=path == "rotation")
        out = gl["nodes"][node_i]
        if path in _PATHS and "matrix" in node:  # an animated node is TRS (spec); drop its matrix
            m = np.asarray(node["matrix"], float).reshape(4, 4).T
            out.pop("matrix")
            out.setdefault("translation", m[:3, 3].tolist())
        out[path] = [float(x) for x in value]
    return gl


def _glb(gl: dict, doc) -> bytes:
    """A self-contained GLB of ``gl`` (buffer 0 in the BIN chunk, the rest as data URIs)."""

    gl = copy.deepcopy(gl)
    for i, buf in enumerate(gl.get("buffers", [])):
        buf.pop("uri", None)
        if i > 0:
            buf["uri"] = "data:application/octet-stream;base64," + base64.b64encode(doc.buffers[i]).decode()
    for i, image in enumerate(gl.get("images", [])):
        if isinstance(image, dict) and "uri" in image and not str(image["uri"]).startswith("data:"):
            data, _ = load_uri(image["uri"], doc.base, doc.path, f"images[{i}]")
            image["uri"] = f"data:{image.get('mimeType', 'image/png')};base64," + base64.b64encode(data).decode()
    text = json.dumps(gl, separators=(",", ":")).encode()
    text += b" " * (-len(text) % 4)
    blob = doc.buffers[0] if doc.buffers else b""
    blob += b"\0" * (-len(blob) % 4)
    chunks = struct.pack("<II", len(text), 0x4E4F534A) + text
    if blob:
        chunks += struct.pack("<II", len(blob), 0x004E4942) + blob
    return struct.pack("<4sII", b"glTF", 2, 12 + len(chunks)) + chunks


def character_at(path: str | os.PathLike, t: float = 0.0, animation: int = 0):
    """The file's character posed by its animation at time ``t`` (its rest pose when it has
    no animation), as a :class:`rigkit.gltf.Character`."""

    if not np.isfinite(t):
        raise InputError(f"--time must be a finite number of seconds, got {t}")
    doc = read_document(path)
    if not doc.items("animations"):
        return load_character(path)
    gl = posed_json(doc, float(t), animation)
    with tempfile.TemporaryDirectory(prefix="rigkit-render-") as tmp:
        posed = Path(tmp) / (Path(path).stem + ".glb")
        posed.write_bytes(_glb(gl, doc))
        try:
            return load_character(posed)
        except GLTFError as exc:  # name the user's file, not the temporary one
            msg, prefix = str(exc), f"{posed}: "
            raise GLTFError(msg[len(prefix):] if msg.startswith(prefix) else msg, path) from None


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


    c = character_at(path, t)
    rest = load_character(path).vertices  # the view depends on the rest shape, not on t
    if rest.shape != c.vertices.shape:
        rest = c.vertices
    texture = None
    if c.materials and c.materials[0].base_color_texture is not None:
        texture = decode_image(c.materials[0].base_color_texture,
                               where=f"{os.fspath(path)}: material {c.materials[0].name!r} base color texture")
    return Snapshot(c.faces, c.vertices, c.normals, c.uvs if texture is not None else None, texture, rest)
