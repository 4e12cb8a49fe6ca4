"""Export baked frames by rewriting the character's own glTF document.

A character loaded from a file knows its document (``character.source``, a
:class:`rigkit.gltf.load.Source`). Instead of building a new scene, :func:`export_on_source`
copies that document — every node, mesh, material, texture, camera, animation, extension
and the asset's copyright — and adds the take as one new named animation, the first (the
one viewers play by default; the file's own clips follow, unchanged):

- ``skin``: rotation (and where needed translation and scale) channels on the file's own
  joint nodes, from the rig's posed skeleton; every other joint follows through the
  hierarchy, so the same nodes, names, inverse bind matrices and skin weights play the
  take. The deformer's own shape is approximated by the character's skinning; the error
  is measured and reported.
- ``skin+morph``: the same skeleton animation plus morph-target correctives: at each
  frame and vertex, the difference between the exact frame and what glTF skinning of the
  animated skeleton shows, brought into the mesh's bind space by the inverse of the
  vertex's blended skin matrix (glTF applies morphs before skinning). One sparse target
  per frame (exact), or compressed (``compress=True``).
- ``morph``: no skeleton channels; the correctives against the rest pose, one per frame.
- ``pca``: the ``morph`` correctives compressed to K targets within the error bound.

Meshes nothing moves keep their bytes; a mesh that receives targets keeps its attributes
(TANGENT too: the correctives carry it, as they carry the normals), and the file's
own morph targets keep their default weights in the take (other animations of them get
zero weights for the new targets). Skin weights that do not sum to one are renormalized.
Buffer data is copied view by view (so every accessor and image keeps its bytes); image
files beside a ``.gltf`` are embedded.
"""

from __future__ import annotations

import copy
import os
from dataclasses import dataclass
from dataclasses import replace as dataclass_replace
from typing import TYPE_CHECKING, Any

import numpy as np

from rigkit import lazy
from rigkit.algebra import rigid_matrix
from rigkit.errors import ExportError
from rigkit.geometry.tangents import deformed_tangents
from rigkit.gltf.accessors import BufferBuilder, quantize_weights
from rigkit.gltf.container import Document, write_gltf
from rigkit.gltf.encodings import as_float32, compress_displacements, size_note, target_bytes
from rigkit.gltf.load import Source, node_graph, node_matrix
from rigkit.gltf.skinning import (
    compact_influences,
    corrections_scratch,
    skin_corrections,
    skinned_distance,
)
from rigkit.gltf.uris import load_uri
from rigkit.jit import kernel
from rigkit.model import Character

if TYPE_CHECKING:
    from scipy.spatial.transform import Rotation
else:  # imported at first use: a start-up from the cache calls none of it (rigkit.lazy)
    Rotation = lazy.attribute("scipy.spatial.transform", "Rotation")

__all__ = [
    "CORRECTIVE_FLOOR",
    "REFUSED_EXTENSIONS",
    "SOURCE_ENCODINGS",
    "STATIC_FLOOR",
    "TANGENT_FLOOR",
    "export_on_source",
    "trs_decompose",
]

SOURCE_ENCODINGS = ("skin", "skin+morph", "morph", "pca")
#: extensions whose data an export cannot keep consistent (it rewrites accessors and buffers)
REFUSED_EXTENSIONS = frozenset({"KHR_draco_mesh_compression", "EXT_meshopt_compression"})
#: a vertex whose skinned tangent is more than this many degrees off the frame's gets a
#: corrective (TANGENT, and its position and normal with it) wherever its position is
TANGENT_FLOOR = 0.25
TANGENT_COS_FLOOR = float(np.cos(np.radians(TANGENT_FLOOR)))
#: corrections below this fraction of the bounding-box diagonal are not stored (float32
#: rounding of the joint keys alone moves vertices by ~1e-7 of it)
CORRECTIVE_FLOOR = 1e-6
#: the same without skeleton channels (``morph``, ``pca``): float32 resolution
STATIC_FLOOR = 1e-7
_INT16 = 32767.0


@dataclass(frozen=True)
class _Instance:
    """One primitive instance of the character in the source document."""

    start: int  # first vertex in the character's arrays
    stop: int
    node: int
    mesh: int
    primitive: int
    base: np.ndarray  # (V, 3) mesh-space positions with the default morph weights
    normals: np.ndarray | None  # (V, 3) mesh-space normals likewise
    joints: np.ndarray | None  # (V, k) influences, indices into the skin's joints
    weights: np.ndarray | None  # (V, k) as a viewer reads them (renormalized if need be)
    skin: int | None
    tangents: np.ndarray | None = None  # (V, 4) mesh-space tangents likewise (only with normals)
    faces: np.ndarray | None = None  # (F, 3) the primitive's triangles, its own vertex numbers


def trs_decompose(m: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Translations (..., 3), quaternions (..., 4) xyzw and scales (..., 3) of affine 4×4 matrices.

    A negative determinant goes into the first scale; shear is not representable (it is
    dropped, and an export measures what that costs).

    Examples
    --------
    >>> m = rigid_matrix(Rotation.from_euler("z", 90, degrees=True).as_matrix() * 2.0, [1.0, 2.0, 3.0])
    >>> t, q, s = trs_decompose(m)
    >>> t.tolist(), np.round(q, 6).tolist(), np.round(s, 12).tolist()
    ([1.0, 2.0, 3.0], [0.0, 0.0, 0.707107, 0.707107], [2.0, 2.0, 2.0])
    """
    m = np.asarray(m, dtype=np.float64)
    lin = m[..., :3, :3]
    scale = np.linalg.norm(lin, axis=-2)
    if np.any(scale < 1e-300):
        raise ExportError("a joint transform is singular (zero scale); it cannot be a node's TRS")
    r = lin / scale[..., None, :]
    flip = np.linalg.det(r) < 0
    scale[..., 0] = np.where(flip, -scale[..., 0], scale[..., 0])
    r[..., :, 0] = np.where(flip[..., None], -r[..., :, 0], r[..., :, 0])
    q = Rotation.from_matrix(r.reshape(-1, 3, 3)).as_quat().reshape(*m.shape[:-2], 4)
    return m[..., :3, 3].copy(), q, scale


def _trs_matrix(t: np.ndarray, q: np.ndarray, s: np.ndarray) -> np.ndarray:
    r = Rotation.from_quat(q.reshape(-1, 4)).as_matrix().reshape(*q.shape[:-1], 3, 3)
    return rigid_matrix(r * s[..., None, :], t)


def _topological(parent: np.ndarray) -> list[int]:
    kids: list[list[int]] = [[] for _ in parent]
    for c, p in enumerate(parent.tolist()):
        if p >= 0:
            kids[p].append(c)
    order, stack = [], [int(r) for r in np.flatnonzero(parent == -1)][::-1]
    while stack:
        n = stack.pop()
        order.append(n)
        stack.extend(reversed(kids[n]))
    return order


class _Writer:
    """The source document copied into one new buffer, ready for additions."""

    def __init__(self, doc: Document, path: str | os.PathLike):
        self.doc = doc
        self.js: dict[str, Any] = copy.deepcopy(doc.json)
        self.buf = BufferBuilder()
        self.notes: list[str] = []
        used = [e for e in self.js.get("extensionsUsed", []) if e in REFUSED_EXTENSIONS]
        if used:
            raise ExportError(
                f"the source file uses {used[0]}, whose compressed data an export cannot keep; "
                "decompress it first (e.g. gltf-transform)",
                path,
            )
        for i, view in enumerate(self.js.get("bufferViews", [])):
            b, off, n = view.get("buffer", 0), view.get("byteOffset", 0), view["byteLength"]
            pre = off % 4  # keep each view's alignment phase, so every accessor stays aligned
            k = self.buf.add_view(memoryview(doc.buffers[b])[off - pre : off + n])
            new = self.buf.views[k]
            new.update({key: v for key, v in view.items() if key not in ("buffer", "byteOffset", "byteLength")})
            new["byteOffset"] += pre
            new["byteLength"] = n
            assert k == i
        self.buf.accessors = self.js.pop("accessors", [])
        for i, image in enumerate(self.js.get("images", [])):
            uri = image.get("uri")
            if isinstance(uri, str) and not uri.startswith("data:"):
                data, _ = load_uri(uri, doc.base, doc.path, f"images[{i}].uri")
                image.pop("uri")
                image["bufferView"] = self.buf.add_view(data)
                image.setdefault("mimeType", "image/jpeg" if data[:2] == b"\xff\xd8" else "image/png")

    def root_skinned_meshes(self, parent: np.ndarray) -> None:
        """Skinned mesh nodes without children become scene roots without transforms.

        A viewer ignores a skinned mesh node's own and its parents' transforms (glTF §3.7.3),
        so nothing shown changes; the validator warns about both. Each goes into the scenes
        just before its former root, which keeps the loader's mesh order.
        """
        nodes = self.js.get("nodes", [])
        for n, node in enumerate(nodes):
            if "skin" not in node or "mesh" not in node or node.get("children"):
                continue
            for key in ("matrix", "translation", "rotation", "scale"):
                node.pop(key, None)
            p = int(parent[n])
            if p < 0:
                continue
            nodes[p]["children"].remove(n)
            if not nodes[p]["children"]:
                nodes[p].pop("children")
            top = p
            while parent[top] >= 0:
                top = int(parent[top])
            for scene in self.js.get("scenes", []):
                roots = scene.get("nodes", [])
                if top in roots:
                    roots.insert(roots.index(top), n)

    def add(self, kind: str, item: dict) -> int:
        items = self.js.setdefault(kind, [])
        items.append(item)
        return len(items) - 1

    def zeros(self, count: int, minmax: bool) -> int:
        """A VEC3 accessor of ``count`` zeros with no data (sparse without substitutions)."""
        return self.buf.add_accessor(np.zeros((1, 3), np.float32), count=count, minmax=minmax, sparse={})

    def delta(self, values: np.ndarray, rows: np.ndarray, count: int, *, minmax: bool) -> int:
        """A VEC3 target accessor: ``values`` (R, 3) float32 or int16 (KHR_mesh_quantization), at ``rows``.

        Sparse (glTF §3.6.2.3: 4 index bytes per stored row) when that is smaller than dense.
        """
        if len(rows) == 0:
            return self.zeros(count, minmax)
        quantized = values.dtype == np.int16
        item = values.itemsize * 3
        if (4 + item) * len(rows) < item * count:
            iv = self.buf.add_view(rows.astype(np.uint32).tobytes())
            vv = self.buf.add_view(np.ascontiguousarray(values).tobytes())
            sp = {
                "count": len(rows),
                "indices": {"bufferView": iv, "componentType": 5125},
                "values": {"bufferView": vv},
            }
            return self.buf.add_accessor(values, count=count, minmax=minmax, sparse=sp)
        full = np.zeros((count, 3), values.dtype)
        full[rows] = values
        if not quantized:
            return self.buf.add_accessor(full, minmax=minmax)
        # a vertex attribute's elements start on 4-byte boundaries (glTF §3.6.2.4): 3 shorts + 1 pad
        padded = np.zeros((count, 4), np.int16)
        padded[:, :3] = full
        view = self.buf.add_view(padded.tobytes(), stride=8)
        return self.buf.add_accessor(full, view=view, minmax=minmax)


def _instances(c: Character, w: _Writer, path: str | os.PathLike) -> list[_Instance]:
    doc, js = w.doc, w.js
    out = []
    for r in c.primitives:
        if r.node < 0 or r.mesh < 0 or r.primitive < 0:
            raise ExportError("the character's primitives do not name their source file's meshes", path)
        node = js["nodes"][r.node]
        mesh = js["meshes"][r.mesh]
        prim = mesh["primitives"][r.primitive]
        where = f"meshes[{r.mesh}].primitives[{r.primitive}]"
        attrs = prim["attributes"]
        base = doc.accessor(attrs["POSITION"], f"{where}.POSITION")
        V = r.vertex_stop - r.vertex_start
        if len(base) != V:
            raise ExportError(f"{where} has {len(base)} vertices in the source file, the character {V}", path)
        normals = doc.accessor(attrs["NORMAL"], f"{where}.NORMAL") if "NORMAL" in attrs else None
        # tangents count only with normals (glTF §3.7.2.1: without them a viewer ignores them)
        tangents = None
        if normals is not None and "TANGENT" in attrs:
            tangents = np.array(doc.accessor(attrs["TANGENT"], f"{where}.TANGENT"), dtype=np.float64)
            if tangents.shape != (V, 4):
                raise ExportError(f"{where}.TANGENT must be VEC4 with one row per vertex, got {tangents.shape}", path)
        mw = node.get("weights", mesh.get("weights")) or []
        for tw, tgt in zip(mw, prim.get("targets", []), strict=False):
            if tw and "POSITION" in tgt:
                base = base + tw * doc.accessor(tgt["POSITION"], f"{where}.targets.POSITION")
            if tw and "NORMAL" in tgt and normals is not None:
                normals = normals + tw * doc.accessor(tgt["NORMAL"], f"{where}.targets.NORMAL")
            if tw and "TANGENT" in tgt and tangents is not None:
                tangents[:, :3] += tw * doc.accessor(tgt["TANGENT"], f"{where}.targets.TANGENT")
        faces = None if tangents is None else np.asarray(c.faces[r.face_slice], dtype=np.int64) - r.vertex_start
        joints = weights = None
        skin = node.get("skin")
        if skin is not None and "JOINTS_0" in attrs:
            sets = []
            n = 0
            while f"JOINTS_{n}" in attrs:
                sets.append((doc.accessor(attrs[f"JOINTS_{n}"], where), doc.accessor(attrs[f"WEIGHTS_{n}"], where)))
                n += 1
            joints = np.concatenate([s[0] for s in sets], axis=1)
            weights = np.concatenate([s[1] for s in sets], axis=1)
            sums = weights.sum(axis=1)
            srt = np.sort(np.where(weights > 0, joints, -1 - np.arange(joints.shape[1])), axis=1)
            bad = (
                np.any((weights == 0) & (joints != 0), axis=1)
                | np.any(srt[:, 1:] == srt[:, :-1], axis=1)
                | (np.abs(sums - 1.0) > 2e-6)
            )
            if bad.any():
                joints, weights = _tidy_influences(w, prim, joints, weights, bad, where)
        else:
            skin = None
        out.append(
            _Instance(
                r.vertex_start,
                r.vertex_stop,
                r.node,
                r.mesh,
                r.primitive,
                base,
                normals,
                joints,
                weights,
                skin,
                tangents,
                faces,
            )
        )
    return out


def _tidy_influences(
    w: _Writer, prim: dict, joints: np.ndarray, weights: np.ndarray, bad: np.ndarray, where: str
) -> tuple[np.ndarray, np.ndarray]:
    """New JOINTS_n / WEIGHTS_n where rows break the validator's rules; the influences a viewer then reads.

    In the ``bad`` rows each joint comes at most once, unused slots get joint 0 and the
    weights sum to one (the skinning is the same, renormalized); every other row keeps its
    stored values exactly, in the stored component types.
    """
    attrs = prim["attributes"]
    n_bad = int(np.count_nonzero(np.abs(weights[bad].sum(axis=1) - 1.0) > 2e-6))
    j, wt = compact_influences(joints[bad], weights[bad], joints.shape[1])
    zero = wt.sum(axis=1) <= 0
    wt[zero, 0] = 1.0  # a skinned vertex needs weight: it rides on the skin's first joint
    new_j, new_w = joints.copy(), weights.copy()
    ctype = w.buf.accessors[attrs["WEIGHTS_0"]]["componentType"]
    if ctype == 5126:
        w32 = wt.astype(np.float32)
        top = np.argmax(w32, axis=1)
        rows = np.arange(len(w32))
        w32[rows, top] = 0.0
        w32[rows, top] = np.float32(1.0) - w32.sum(axis=1, dtype=np.float32)  # the sum is one in float32
        new_w[bad] = w32
        stored_w = new_w.astype(np.float32)
    else:
        dt = np.uint8 if ctype == 5121 else np.uint16
        top = float(np.iinfo(dt).max)
        q = quantize_weights(wt, dt)
        stored_w = np.round(weights * top).astype(dt)
        stored_w[bad] = q
        new_w = stored_w.astype(np.float64) / top
    new_j[bad] = np.where(new_w[bad] > 0, j, 0)
    jt = np.uint8 if w.buf.accessors[attrs["JOINTS_0"]]["componentType"] == 5121 else np.uint16
    for n in range(weights.shape[1] // 4):
        cols = slice(4 * n, 4 * n + 4)
        attrs[f"JOINTS_{n}"] = w.buf.add_accessor(np.ascontiguousarray(new_j[:, cols].astype(jt)))
        attrs[f"WEIGHTS_{n}"] = w.buf.add_accessor(np.ascontiguousarray(stored_w[:, cols]), normalized=ctype != 5126)
    if n_bad:
        w.notes.append(f"{where}: {n_bad} vertices' skin weights did not sum to one; renormalized")
    return new_j, new_w


def export_on_source(
    path: str | os.PathLike,
    character: Character,
    times: np.ndarray,
    positions: np.ndarray,
    normals: np.ndarray,
    *,
    encoding: str,
    skeleton: np.ndarray | None = None,
    name: str = "rigkit",
    tolerance: float = 1e-4,
    max_targets: int = 8,
    compress: bool = False,
    quantize: bool = False,
) -> tuple[str, int, float, int, int, tuple[str, ...]]:
    """Write checked frames as a new animation of ``character``'s own source document.

    Parameters
    ----------
    path : str or os.PathLike
        The output ``.glb`` / ``.gltf``.
    character : Character
        A character loaded from a file (``character.source`` is a :class:`Source`).
    times, positions, normals : ndarray
        (F,), (F, V, 3), (F, V, 3): checked frames (:func:`rigkit.gltf.encodings.check_frames`).
    encoding : str
        One of :data:`SOURCE_ENCODINGS`.
    skeleton : (F, J, 4, 4) ndarray, optional
        The posed world transforms of the character's skeleton per frame (required by
        ``skin`` and ``skin+morph``).
    name : str
        The new animation's name.
    tolerance, max_targets : float, int
        Compression bound (relative to the bounding-box diagonal) and largest K, for ``pca``
        and compressed ``skin+morph``.
    compress : bool
        Compress the ``skin+morph`` correctives like ``pca``.
    quantize : bool
        Store the morph position deltas as int16 (``KHR_mesh_quantization``), each target
        in units of its largest delta over 32767, its weights scaled to match.

    Returns
    -------
    tuple
        (encoding, bytes written, max vertex error, morph targets added, joints animated, notes).

    Raises
    ------
    ExportError
        For a character without a source document, a refused extension, a compression that
        cannot meet its bound, or deltas too large to quantize; nothing is written.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> from rigkit.gltf import load_character, save_character
    >>> from rigkit.shapes import skinned_tentacle
    >>> folder = pathlib.Path(tempfile.mkdtemp())
    >>> _ = save_character(folder / "t.glb", skinned_tentacle())
    >>> c = load_character(folder / "t.glb")
    >>> frames = np.stack([c.vertices, c.vertices + [0.0, 0.01, 0.0]])
    >>> out = export_on_source(folder / "m.glb", c, np.array([0.0, 1.0]), frames, np.stack([c.normals] * 2),
    ...                        encoding="morph")
    >>> out[0], out[3], out[2] < 1e-6
    ('morph', 2, True)
    """
    src = character.source
    if not isinstance(src, Source):
        raise ExportError("the character has no source file to export onto (load it with load_character)", path)
    if encoding not in SOURCE_ENCODINGS:
        raise ExportError(f"unknown encoding {encoding!r} (choose from {', '.join(SOURCE_ENCODINGS)})", path)
    animate = encoding in ("skin", "skin+morph")
    sk = character.skeleton
    F = len(times)
    if animate:
        if sk is None:
            raise ExportError(f"the {encoding} encoding needs a character with a skeleton", path)
        if skeleton is None or np.shape(skeleton) != (F, len(sk), 4, 4):
            raise ExportError(f"the {encoding} encoding needs the posed skeleton ({F}, {len(sk)}, 4, 4)", path)
    morph = encoding != "skin"
    packed = compress or encoding == "pca"
    diag = character.diagonal or 1.0
    w = _Writer(src.document, path)
    js = w.js
    inst = _instances(character, w, path)
    parent, rest_world = node_graph(src.document)
    order = _topological(parent)
    w.root_skinned_meshes(parent)
    N = len(parent)
    rest_local = np.stack([node_matrix(n, f"nodes[{i}]", src.document.path) for i, n in enumerate(js["nodes"])])

    # --- skeleton channels ----------------------------------------------------------------
    world = np.broadcast_to(rest_world, (F, N, 4, 4))  # what a viewer shows, per frame and node
    animated = np.zeros(N, dtype=bool)  # nodes with channels in the take
    moved = np.zeros(N, dtype=bool)  # nodes that leave their rest transform (animated or below one)
    n_joints = 0
    channels: list[dict] = []
    samplers: list[dict] = []
    tin = w.buf.add_accessor(as_float32(times), minmax=True)
    if animate:
        assert sk is not None and skeleton is not None
        joint_of = {n: j for j, n in enumerate(src.joint_nodes)}
        goal = np.empty((F, N, 4, 4))  # the posed world transform every node should take
        shown_local = np.broadcast_to(rest_local, (F, N, 4, 4)).copy()
        for n in order:
            p = int(parent[n])
            if n in joint_of:
                goal[:, n] = skeleton[:, joint_of[n]]
                up = goal[:, p] if p >= 0 else np.eye(4)
                local = np.linalg.solve(up, goal[:, n]) if p >= 0 else goal[:, n]
                k = _joint_channels(w, n, local, rest_local[n], tin, samplers, channels, diag)
                if k is not None:
                    shown_local[:, n] = k
                    animated[n] = True
                    n_joints += 1
            else:
                goal[:, n] = (goal[:, p] if p >= 0 else np.eye(4)) @ rest_local[n]
        world = np.empty((F, N, 4, 4))
        for n in order:
            p = int(parent[n])
            moved[n] = animated[n] or (p >= 0 and moved[p])
            if not moved[n]:  # exactly the rest: nothing below an unmoved node moves by rounding
                world[:, n] = rest_world[n]
            else:
                world[:, n] = world[:, p] @ shown_local[:, n] if p >= 0 else shown_local[:, n]

    # --- what the skeleton alone shows, and the correctives ----------------------------------
    ibms: dict[int, np.ndarray] = {}
    for s in {i.skin for i in inst if i.skin is not None}:
        skin = js["skins"][s]
        jl = skin["joints"]
        ibms[s] = (
            w.doc.accessor(skin["inverseBindMatrices"], f"skins[{s}].inverseBindMatrices")
            if "inverseBindMatrices" in skin
            else np.tile(np.eye(4), (len(jl), 1, 1))
        )
    # Without skeleton channels the shown pose is the file's rest, which the stored float32
    # positions and weights give to ~1e-7 of the diagonal: only what moves more needs a
    # target. With them, float32 keys alone move vertices by ~1e-7 too: a wider floor.
    floor = (CORRECTIVE_FLOOR if animate else STATIC_FLOOR) * diag
    err = 0.0
    # Per instance and frame: the rows that need a correction and their local deltas.
    local_d: list[list[tuple[np.ndarray, np.ndarray]]] = [[] for _ in inst]
    posed = [_Posed(ins, js, ibms) for ins in inst]
    cut = floor if morph else np.inf  # skin alone: only the distances
    for f in range(F):
        for i, ins in enumerate(inst):
            at = slice(ins.start, ins.stop)
            rows, d, far = posed[i].corrections(world[f], positions[f, at], normals[f, at], cut)
            err = max(err, far)
            if morph:
                local_d[i].append((rows, d))

    n_targets = 0
    if morph:
        targets, weights, merr, size_notes = _targets(
            inst, local_d, posed, F, packed, tolerance, max_targets, diag, quantize, encoding, floor
        )
        err = max(err, merr)
        w.notes += size_notes
        n_targets = weights.shape[1]
        if n_targets:
            label = "pc" if packed else "frame"
            names = [f"{name}.{label}{k}" for k in range(n_targets)]
            _attach(w, inst, targets, weights, tin, samplers, channels, names)
    if channels:  # first: what a viewer plays by default; the file's own clips follow unchanged
        js["animations"] = [{"name": name, "samplers": samplers, "channels": channels}, *js.get("animations", [])]
    if quantize and n_targets:
        w.notes.append(
            "morph position deltas stored as int16, each target in units of its largest delta / 32767 "
            "(KHR_mesh_quantization, weights scaled to match); the error includes it"
        )
        for key in ("extensionsUsed", "extensionsRequired"):
            lst = js.setdefault(key, [])
            if "KHR_mesh_quantization" not in lst:
                lst.append("KHR_mesh_quantization")
    size = write_gltf(path, js, w.buf)
    return encoding, size, err, n_targets, n_joints, tuple(w.notes)


def _joint_channels(
    w: _Writer,
    n: int,
    local: np.ndarray,
    rest: np.ndarray,
    tin: int,
    samplers: list[dict],
    channels: list[dict],
    diag: float,
) -> np.ndarray | None:
    """Channels for joint node ``n`` taking ``local`` (F, 4, 4); the local transforms shown, or None."""
    t, q, s = trs_decompose(local)
    rt, rq, rs = trs_decompose(rest)
    dq = np.abs(np.einsum("fi,i->f", q, rq))
    turn = bool(np.any(dq < 1.0 - 1e-12))
    move = bool(np.any(np.abs(t - rt) > 1e-9 * diag))
    grow = bool(np.any(np.abs(s - rs) > 1e-9 * np.abs(rs)))
    if not (turn or move or grow):
        return None
    node = w.js["nodes"][n]
    if "matrix" in node:  # an animated node is TRS only (glTF §3.11)
        node.pop("matrix")
        node.update({"translation": rt.tolist(), "rotation": rq.tolist(), "scale": rs.tolist()})
    # Keys on one hemisphere: consecutive dot products ≥ 0 (q and −q are one rotation).
    flips = np.einsum("fi,fi->f", q[1:], q[:-1]) < 0
    q[1:] *= np.cumprod(np.where(flips, -1.0, 1.0))[:, None]
    q32 = as_float32(q / np.linalg.norm(q, axis=1, keepdims=True))
    t32, s32 = as_float32(t), as_float32(s)
    F = len(local)
    # What a viewer composes: the stored keys where a channel is, the node's own values elsewhere.
    shown_t = t32.astype(np.float64) if move else np.broadcast_to(rt, (F, 3))
    shown_q = q32.astype(np.float64) if turn else np.broadcast_to(rq, (F, 4))
    shown_s = s32.astype(np.float64) if grow else np.broadcast_to(rs, (F, 3))
    for prop, data, on in (("translation", t32, move), ("rotation", q32, turn), ("scale", s32, grow)):
        if on:
            out = w.buf.add_accessor(np.ascontiguousarray(data))
            samplers.append({"input": tin, "output": out, "interpolation": "LINEAR"})
            channels.append({"sampler": len(samplers) - 1, "target": {"node": n, "path": prop}})
    return _trs_matrix(shown_t, shown_q, shown_s)


class _Posed:
    """How a viewer moves one instance.

    glTF skinning by its skin's joint matrices, or rigidly by its node's world matrix (a
    skin of that one joint).
    """

    def __init__(self, ins: _Instance, js: dict, ibms: dict) -> None:
        self.ins = ins
        if ins.skin is not None and ins.joints is not None and ins.weights is not None:
            self.nodes = np.asarray(js["skins"][ins.skin]["joints"], dtype=np.int64)
            self.ibm = ibms[ins.skin]
            self.joints, self.weights = ins.joints, ins.weights
        else:
            V = ins.stop - ins.start
            self.nodes = np.array([ins.node])
            self.ibm = np.eye(4)[None]
            self.joints, self.weights = np.zeros((V, 1), np.int64), np.ones((V, 1))
        # working space of skin_corrections, by whether the tangents are corrected too
        self._scratch: dict[bool, tuple[np.ndarray, np.ndarray]] = {}
        # the vertices the file gives a tangent (exporters write zero vectors where UVs are degenerate)
        self.tangent_set = (
            np.linalg.norm(ins.tangents[:, :3], axis=1) > 0.5 if ins.tangents is not None else np.zeros(0, bool)
        )
        self.frames: list[np.ndarray] = []  # the joint matrices of each frame corrected
        self.largest = 0.0  # the largest Frobenius norm of a corrected row's skin matrix

    def world_distance(self, f: int, rows: np.ndarray, shown: np.ndarray, at: np.ndarray, exact: np.ndarray) -> float:
        """The largest |B (shown[at] − exact)| at ``rows`` under frame ``f``'s skin matrices B."""
        if not len(rows):
            return 0.0
        return skinned_distance(self.frames[f], self.joints, self.weights, rows, shown, at, exact)

    def corrections(
        self, world: np.ndarray, positions: np.ndarray, normals: np.ndarray, floor: float
    ) -> tuple[np.ndarray, np.ndarray, float]:
        """Rows more than ``floor`` off the exact frame and their corrections (the next frame's).

        Under node transforms ``world`` (N, 4, 4): the rows, their bind-space corrections and
        the largest distance elsewhere (:func:`rigkit.gltf.skinning.skin_corrections`).
        """
        ins = self.ins
        mats = world[self.nodes] @ self.ibm
        tangents = None
        if ins.tangents is not None and ins.faces is not None and ins.normals is not None and np.isfinite(floor):
            # the frame's tangents: a vertex whose skinned tangent is off them gets a
            # corrective even where skinning alone puts the vertex within the floor
            exact = deformed_tangents(ins.base, ins.faces, positions, normals, ins.tangents)
            tangents = (ins.tangents[:, :3], exact, self.tangent_set, TANGENT_COS_FLOOR)
        with_t = tangents is not None
        if with_t not in self._scratch:
            self._scratch[with_t] = corrections_scratch(ins.stop - ins.start, ins.normals is not None, with_t)
        rows, d, largest, far, bad = skin_corrections(
            mats, self.joints, self.weights, ins.base, ins.normals, positions, normals, floor, self._scratch[with_t],
            tangents,
        )  # fmt: skip
        if bad >= 0:
            raise ExportError(
                f"vertex {bad} of meshes[{ins.mesh}].primitives[{ins.primitive}]: its blended skin matrix is "
                "singular; its correction cannot be expressed in bind space"
            )
        self.frames.append(mats)
        self.largest = max(self.largest, largest)
        return rows, d, far


_Delta = tuple[np.ndarray, np.ndarray, np.ndarray | None, np.ndarray | None]  # rows, position, normal, tangent values


def _targets(
    inst: list[_Instance],
    local_d: list[list[tuple[np.ndarray, np.ndarray]]],
    posed: list[_Posed],
    F: int,
    packed: bool,
    tolerance: float,
    max_targets: int,
    diag: float,
    quantize: bool,
    encoding: str,
    floor: float,
) -> tuple[list[list[_Delta]], np.ndarray, float, list[str]]:
    """Per instance and target the stored (rows, position values, normal values); weights (F, K); error; notes.

    The error is measured in world space from the stored values: at a corrected vertex it is
    |B (shown − exact)| with B the vertex's blended linear skin matrix at that frame; at a
    vertex the frame leaves uncorrected (its skin alone is within the floor) it is bounded by
    the floor plus max‖B‖ times what the compressed targets add there.
    """
    has_n = [ins.normals is not None for ins in inst]
    has_t = [ins.tangents is not None for ins in inst]  # columns 6:9 of the deltas (normals first)
    if not packed:
        scale = np.ones(F)
        if quantize:
            reach = np.array(
                [
                    max(
                        (
                            float(np.abs(d[:, :3]).max(initial=0.0))
                            for d in (local_d[i][f][1] for i in range(len(inst)))
                        ),
                        default=0.0,
                    )
                    for f in range(F)
                ]
            )
            scale = _quantization_scale(reach, "frame")
        w32 = as_float32(np.diag(scale))
        out: list[list[_Delta]] = []
        err = 0.0
        for i in range(len(inst)):
            per = []
            for f in range(F):
                rows, d = local_d[i][f]
                k = float(w32[f, f])
                pv, shown = _store(d[:, :3] / k, quantize)
                err = max(err, posed[i].world_distance(f, rows, k * shown, np.arange(len(rows)), d))
                nv = as_float32(d[:, 3:6] / k) if has_n[i] else None
                tv = as_float32(d[:, 6:9] / k) if has_t[i] else None
                per.append((rows, pv, nv, tv))
            out.append(per)
        return out, w32, err, []
    # compressed: one dense block over every vertex some frame corrects
    union, slot = [], []
    for i, ins in enumerate(inst):
        hit = np.zeros(ins.stop - ins.start, dtype=bool)
        for rows, _ in local_d[i]:
            hit[rows] = True
        union.append(np.flatnonzero(hit))
        slot.append(np.cumsum(hit) - 1)  # a corrected row's place in union[i]
    offs = np.concatenate([[0], np.cumsum([len(u) for u in union])]).astype(np.int64)
    U = int(offs[-1])
    if U == 0:
        return [[] for _ in inst], np.zeros((F, 0), np.float32), 0.0, []
    # per instance and frame: where the frame's corrected rows sit in the block
    where = [[offs[i] + slot[i][rows] for rows, _ in local_d[i]] for i in range(len(inst))]
    D = np.zeros((F, U, 3))
    Nd = np.zeros((F, U, 3))
    Td = np.zeros((F, U, 3)) if any(has_t) else np.zeros((F, 0, 3))
    for i in range(len(inst)):
        for f, (_, d) in enumerate(local_d[i]):
            _scatter_rows(D[f], Nd[f], Td[f], where[i][f], d)
    smax = max(p.largest for p in posed) or 1.0
    comp = compress_displacements(D, tolerance * diag / smax, max_targets, what=encoding, unit=diag / smax, extra=1)
    T = np.concatenate([comp.offset[None], comp.targets])
    W = np.concatenate([np.ones((F, 1)), comp.weights], axis=1)
    if not np.any(np.abs(comp.offset) > floor / smax):  # nothing shared: no offset target
        T, W = T[1:], W[:, 1:]
    X = np.concatenate([np.ones((F, 1)), W], axis=1)
    ntargets, ttargets = (_fit_directions(X, W, len(T), deltas) for deltas in (Nd, Td))
    if quantize:
        sc = _quantization_scale(np.abs(T).max(axis=(1, 2)), "target")
        T, W = T / sc[:, None, None], W * sc
        ntargets, ttargets = ntargets / sc[:, None, None], ttargets / sc[:, None, None]
    w32 = as_float32(np.clip(W, 0.0, 1.0))
    exact_size = packed_size = 0
    for i, ins in enumerate(inst):
        V = ins.stop - ins.start
        exact_size += target_bytes(np.array([len(r) for r, _ in local_d[i]]), V)
        packed_size += target_bytes(np.full(len(T), len(union[i])), V)
    notes = size_note(encoding, packed_size, exact_size)
    stored = []
    deq = np.empty_like(T)
    for k in range(len(T)):
        v, deq[k] = _store(T[k], quantize)
        stored.append(v)
    err = 0.0
    flat = deq.reshape(len(deq), 3 * U)
    step = 16
    for f in range(F):
        if f % step == 0:  # the reconstructions of a block of frames, one matrix product
            block = (w32[f : f + step].astype(np.float64) @ flat).reshape(-1, U, 3)
            added = np.einsum("fvi,fvi->fv", block, block)  # |what the targets add|² per vertex
        recon, free = block[f % step], added[f % step]
        for i in range(len(inst)):
            rows, d = local_d[i][f]
            at = where[i][f]
            free[at] = 0.0  # corrected here: measured exactly below, not bounded
            if len(rows):
                err = max(err, posed[i].world_distance(f, rows, recon, at, d))
        err = max(err, floor + smax * float(np.sqrt(free.max(initial=0.0))))
    out = []
    for i in range(len(inst)):
        sl = slice(offs[i], offs[i + 1])
        out.append(
            [
                (
                    union[i],
                    stored[k][sl],
                    as_float32(ntargets[k][sl]) if has_n[i] else None,
                    as_float32(ttargets[k][sl]) if has_t[i] else None,
                )
                for k in range(len(T))
            ]
        )
    return out, w32, err, notes


def _fit_directions(X: np.ndarray, W: np.ndarray, K: int, deltas: np.ndarray) -> np.ndarray:
    """(K, U, 3) normal or tangent targets for the compressed position targets' weights.

    ``deltas`` (F, U, 3) per frame, ``X`` = [1, W] (F, K + 1): the least-squares fit of the
    deltas on the weights, the constant part riding on the offset target (weight 1 in every
    frame) when there is one.
    """
    F, U = deltas.shape[:2]
    if U == 0:  # no instance has this attribute
        return np.zeros((K, 0, 3))
    fit = (np.linalg.pinv(X) @ deltas.reshape(F, 3 * U)).reshape(-1, U, 3)
    base, targets = fit[0], fit[1:]  # targets is a view of fit, which nothing else reads
    if K and np.any(np.abs(base) > 0) and W[:, 0].min() == 1.0:
        targets[0] += base
    return targets


@kernel
def _scatter_rows(D: np.ndarray, N: np.ndarray, T: np.ndarray, at: np.ndarray, d: np.ndarray) -> None:
    # D[at] = d[:, :3] and, when d has them, N[at] = d[:, 3:6] (normals) and T[at] = d[:, 6:9]
    # (tangents); one pass, no temporaries
    with_n = d.shape[1] >= 6
    with_t = d.shape[1] >= 9
    for r in range(at.shape[0]):
        for i in range(3):
            D[at[r], i] = d[r, i]
            if with_n:
                N[at[r], i] = d[r, 3 + i]
            if with_t:
                T[at[r], i] = d[r, 6 + i]


def _quantization_scale(reach: np.ndarray, what: str) -> np.ndarray:
    """Per target, the mesh length one stored int16 unit stands for: its largest delta over 32767.

    A quantized target stores its deltas divided by this scale as (non-normalized) int16
    and plays with its weight multiplied by it, so the weights stay in [0, 1] whatever the
    deltas' size (up to 32767 mesh units). The scale is float32 (what the weight keys hold),
    rounded up so that no delta leaves the int16 range.
    """
    if np.any(reach > _INT16):
        k = int(np.argmax(reach))
        raise ExportError(
            f"--quantize: {what} {k}'s morph delta reaches {reach[k]:.3g} mesh units, more than the 32767 "
            "an int16 delta with a weight of at most 1 covers (KHR_mesh_quantization); export without --quantize"
        )
    unit = as_float32(np.where(reach > 0, reach / _INT16, 1.0))
    return np.where(unit.astype(np.float64) * _INT16 < reach, np.nextafter(unit, np.float32(np.inf)), unit)


def _store(d: np.ndarray, quantize: bool) -> tuple[np.ndarray, np.ndarray]:
    """The stored values of deltas (float32, or int16 in units of the target's scale) and what a viewer reads."""
    if quantize:
        q = np.round(np.clip(d, -_INT16, _INT16)).astype(np.int16)
        return q, q.astype(np.float64)
    v = as_float32(d)
    return v, v.astype(np.float64)


def _attach(
    w: _Writer,
    inst: list[_Instance],
    targets: list[list[_Delta]],
    weights: np.ndarray,
    tin: int,
    samplers: list[dict],
    channels: list[dict],
    names: list[str],
) -> None:
    """Add the targets to the meshes that need them and a weights channel per mesh node."""
    js = w.js
    K = weights.shape[1]
    by_node: dict[int, list[int]] = {}
    for i, ins in enumerate(inst):
        by_node.setdefault(ins.node, []).append(i)
    claimed: set[int] = set()
    extended: dict[int, int] = {}  # mesh → its own target count before
    for n, idx in by_node.items():
        if not any(len(targets[i][k][0]) for i in idx for k in range(len(targets[i]))):
            continue  # nothing to correct on this node: its mesh keeps its bytes
        node = js["nodes"][n]
        m = node["mesh"]
        if m in claimed:  # a second instance of one mesh needs its own targets: a copy of the mesh
            js["meshes"].append(copy.deepcopy(js["meshes"][m]))
            m = node["mesh"] = len(js["meshes"]) - 1
            for other in idx:
                inst[other] = dataclass_replace(inst[other], mesh=m)
        claimed.add(m)
        mesh = js["meshes"][m]
        k0 = len(mesh["primitives"][0].get("targets", []))
        extended[m] = k0
        of_prim = {inst[i].primitive: i for i in idx}
        for p, prim in enumerate(mesh["primitives"]):
            count = w.buf.accessors[prim["attributes"]["POSITION"]]["count"]
            has_n = "NORMAL" in prim["attributes"]
            has_t = has_n and "TANGENT" in prim["attributes"]  # without normals a viewer ignores it
            new = []
            for k in range(K):
                if p in of_prim:
                    rows, pv, nv, tv = targets[of_prim[p]][k]
                else:
                    rows, pv, nv, tv = np.zeros(0, np.int64), np.zeros((0, 3), np.float32), None, None
                t = {"POSITION": w.delta(pv, rows, count, minmax=True)}
                for name, values, present in (("NORMAL", nv, has_n), ("TANGENT", tv, has_t)):
                    if present:  # zero where this primitive has none (another instance of its mesh)
                        t[name] = w.delta(
                            values if values is not None else np.zeros((0, 3), np.float32),
                            rows if values is not None else rows[:0],
                            count,
                            minmax=False,
                        )
                new.append(t)
            prim["targets"] = prim.get("targets", []) + new
        defaults = list(node.get("weights", mesh.get("weights", [0.0] * k0)))
        if k0 or "weights" in mesh:
            mesh["weights"] = list(mesh.get("weights", [0.0] * k0)) + [0.0] * K
        if "weights" in node:
            node["weights"] = list(node["weights"]) + [0.0] * K
        extras = mesh.setdefault("extras", {}) if isinstance(mesh.get("extras", {}), dict) else None
        if extras is not None:
            old = extras.get("targetNames", [f"target{k}" for k in range(k0)] if k0 else [])
            extras["targetNames"] = list(old) + names
        out = np.concatenate([np.tile(as_float32(defaults), (len(weights), 1)), weights], axis=1)
        acc = w.buf.add_accessor(np.ascontiguousarray(out, dtype=np.float32).reshape(-1))
        samplers.append({"input": tin, "output": acc, "interpolation": "LINEAR"})
        channels.append({"sampler": len(samplers) - 1, "target": {"node": n, "path": "weights"}})
    _pad_weight_animations(w, extended, K)


def _pad_weight_animations(w: _Writer, extended: dict[int, int], K: int) -> None:
    """The file's own morph-weight animations of extended meshes get zero weights for the new targets."""
    js = w.js
    done: dict[int, int] = {}
    for anim in js.get("animations", []):
        for ch in anim.get("channels", []):
            tgt = ch.get("target", {})
            n = tgt.get("node")
            if tgt.get("path") != "weights" or n is None or js["nodes"][n].get("mesh") not in extended:
                continue
            k0 = extended[js["nodes"][n]["mesh"]]
            sampler = anim["samplers"][ch["sampler"]]
            key = id(sampler)
            if key in done:
                continue
            vals = w.doc.accessor(sampler["output"], "animation sampler output")
            rows = vals.reshape(-1, k0) if k0 else vals.reshape(-1, 0)
            padded = np.concatenate([rows, np.zeros((len(rows), K))], axis=1)
            sampler["output"] = w.buf.add_accessor(as_float32(padded).reshape(-1))
            done[key] = sampler["output"]
