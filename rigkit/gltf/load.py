"""Read a glTF 2.0 character (.glb or .gltf) into a :class:`~rigkit.gltf.Character`.

The JSON is read as plain data and checked field by field while it is used (so a
malformed or hostile file can only raise :class:`~rigkit.errors.GLTFError`), buffers
come from the GLB BIN chunk, ``data:`` URIs or files beside the ``.gltf``
(:mod:`rigkit.gltf.uris`), arrays are decoded by :mod:`rigkit.gltf.accessors`.

The rest pose is what a viewer shows with no animation playing: every mesh primitive of
the scene in world space (node transforms applied; default morph weights applied;
skinned primitives skinned with the rest node transforms, their mesh node's own
transform ignored as the spec says).

Limits. A small file can describe a huge scene (nodes instancing one mesh a thousand
times, a deep hierarchy, accessors without bytes). :class:`Limits` bounds the whole scene
(vertices, triangles, morph targets, joints and nodes summed over every instance, bytes
read from disk, hierarchy depth, coordinate magnitude), and the totals are computed from
the JSON and checked *before* any array is decoded, so exceeding one fails at once with a
one-line :class:`~rigkit.errors.GLTFError` naming the limit and how to raise it
(``load_character(path, limits=Limits(vertices=...))``). The defaults
(:data:`DEFAULT_LIMITS`) are far above any real character and far below what would exhaust
memory. Traversals are iterative (no recursion on input depth), and each accessor is
decoded once however many primitives and nodes share it.
"""

from __future__ import annotations

import heapq
import os
import stat
from dataclasses import dataclass, fields
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from rigkit import lazy
from rigkit.algebra import rigid_matrix
from rigkit.errors import GLTFError, InputError
from rigkit.gltf.accessors import TYPE_SHAPES
from rigkit.gltf.container import Document, read_document
from rigkit.gltf.skinning import compact_influences, skin_points
from rigkit.gltf.uris import load_uri, read_budget
from rigkit.model import Character, Material, PrimitiveRange, Skeleton, unit_normals

if TYPE_CHECKING:
    from scipy.spatial.transform import Rotation
else:  # imported at first use: a start-up from the cache calls none of it (rigkit.lazy)
    Rotation = lazy.attribute("scipy.spatial.transform", "Rotation")

# read_document stays importable from here for existing callers (rigkit info); it lives in
# rigkit.gltf.container.
__all__ = [
    "DEFAULT_LIMITS",
    "Document",
    "Limits",
    "Source",
    "character_from_document",
    "load_character",
    "load_document",
    "node_graph",
    "node_hierarchy",
    "node_matrix",
    "node_trs",
    "read_document",
    "triangulate",
    "trs_matrices",
]

MAX_NODE_DEPTH = 4096


@dataclass(frozen=True, eq=False)
class Source:
    """The file a loaded :class:`~rigkit.model.Character` came from (``character.source``).

    An export rewrites this document instead of building a new scene, so everything the
    file had that rigkit does not touch is kept. ``joint_nodes[j]`` is the node of skeleton
    joint ``j``; the character's ``PrimitiveRange.mesh/primitive/node`` index the same JSON.

    Examples
    --------
    >>> s = Source(Document({"asset": {"version": "2.0"}}, [], "x.gltf", Path("."), 0), ())
    >>> s.document.path, s.joint_nodes
    ('x.gltf', ())
    """

    document: Document
    joint_nodes: tuple[int, ...]


@dataclass(frozen=True)
class Limits:
    """Bounds on a whole loaded scene, checked before the arrays they size are allocated.

    Every count is a total over the scene *as instanced*: a mesh used by 100 nodes counts
    100 times. Raise one by passing ``load_character(path, limits=Limits(vertices=10**8))``
    (the other fields keep their defaults).

    Attributes
    ----------
    vertices : int
        Vertices over all primitive instances (default 5,000,000; a detailed game or film
        character has well under a million, CesiumMan 3,273). The loaded arrays take about
        130 bytes per vertex, so the default keeps a load under a gigabyte.
    triangles : int
        Triangles over all primitive instances (default 10,000,000).
    morph_targets : int
        Morph targets over all primitive instances (default 10,000; facial rigs use a
        few hundred).
    joints : int
        Joints over all skins used by the scene (default 10,000; characters use tens to
        a few hundred).
    nodes : int
        Nodes in the file (default 100,000).
    bytes : int
        Bytes read from disk: the file itself plus every buffer and image file it
        references (default 2 GiB).
    decoded_bytes : int
        Bytes of the arrays decoded from accessors, as float64/int64, each accessor once
        however often it is used (default 1 GiB; CesiumMan decodes under 1 MB). This
        bounds what zero-filled or sparse accessors, many morph targets or many
        ``JOINTS_n`` sets could otherwise make a small file allocate.
    depth : int
        Levels of the node hierarchy (default 4,096; a long tail or rope has a few hundred).
    coordinate : float
        Largest magnitude allowed for a world-space vertex coordinate and for any entry of
        a node's world matrix or an inverse bind matrix (default 1e12). float64 carries
        about 16 significant digits, so beyond 1e12 a coordinate keeps less than a
        ten-thousandth of a unit of resolution and the rig's squared distances (1e24 and
        up) lose the precision the solvers need; real models are within 1e6.

    Examples
    --------
    >>> Limits().vertices, Limits(vertices=10).vertices
    (5000000, 10)
    """

    vertices: int = 5_000_000
    triangles: int = 10_000_000
    morph_targets: int = 10_000
    joints: int = 10_000
    nodes: int = 100_000
    bytes: int = 1 << 31
    decoded_bytes: int = 1 << 30
    depth: int = MAX_NODE_DEPTH
    coordinate: float = 1e12

    def __post_init__(self) -> None:
        for f in fields(self):
            v = getattr(self, f.name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not v > 0:
                raise InputError(f"Limits.{f.name} must be a positive number, got {v!r}")

    def exceeded(self, name: str, value: float, what: str, path: str) -> GLTFError:
        """The one-line error for ``value`` over the limit ``name``."""
        limit = getattr(self, name)
        return GLTFError(
            f"{what}: {value:,} is more than Limits.{name} = {limit:,}; "
            f"raise it with load_character(path, limits=Limits({name}=...))",
            path,
        )


DEFAULT_LIMITS = Limits()

# --- scene graph ----------------------------------------------------------------------


def _floats(value: object, n: int, where: str, path: str) -> np.ndarray:
    if (
        not isinstance(value, list)
        or len(value) != n
        or not all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in value)
    ):
        raise GLTFError(f"{where} must be an array of {n} numbers", path)
    a = np.array(value, dtype=np.float64)
    if not np.all(np.isfinite(a)):
        raise GLTFError(f"{where} holds non-finite numbers", path)
    return a


def node_matrix(node: dict, where: str, path: str) -> np.ndarray:
    """A node's local 4×4 transform: ``matrix`` (column-major) or T · R · S.

    Parameters
    ----------
    node : dict
        A glTF node's JSON.
    where, path : str
        The node (``"nodes[3]"``) and the file, for error messages.

    Returns
    -------
    (4, 4) float64 ndarray
        Applied to column vectors. A rotation quaternion is normalized first (the zero
        quaternion counts as no rotation).

    Examples
    --------
    >>> m = node_matrix({"rotation": [0, 0, 1, 0], "translation": [1, 2, 3]}, "nodes[0]", "x.glb")
    >>> np.round(m @ [1.0, 0.0, 0.0, 1.0], 12).tolist()
    [0.0, 2.0, 3.0, 1.0]
    """
    if "matrix" in node:
        return _floats(node["matrix"], 16, f"{where}.matrix", path).reshape(4, 4).T
    t, q, s = node_trs(node, where, path)
    return trs_matrices(t, q, s)


def node_trs(node: dict, where: str, path: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A node's translation (3,), rotation (4,) x, y, z, w and scale (3,), glTF's defaults filled in.

    Examples
    --------
    >>> t, q, s = node_trs({"scale": [2, 2, 2]}, "nodes[0]", "x.glb")
    >>> t.tolist(), q.tolist(), s.tolist()
    ([0.0, 0.0, 0.0], [0.0, 0.0, 0.0, 1.0], [2.0, 2.0, 2.0])
    """
    t = _floats(node["translation"], 3, f"{where}.translation", path) if "translation" in node else np.zeros(3)
    q = _floats(node["rotation"], 4, f"{where}.rotation", path) if "rotation" in node else np.array([0.0, 0, 0, 1])
    s = _floats(node["scale"], 3, f"{where}.scale", path) if "scale" in node else np.ones(3)
    return t, q, s


def trs_matrices(translation: np.ndarray, rotation: np.ndarray, scale: np.ndarray) -> np.ndarray:
    """T · R · S as 4×4 matrices, for one node or a batch ((..., 3), (..., 4), (..., 3)).

    The rotation quaternions (x, y, z, w) are normalized; a zero quaternion counts as no
    rotation.

    Examples
    --------
    >>> m = trs_matrices(np.array([1.0, 2, 3]), np.array([0.0, 0, 1, 0]), np.ones(3))
    >>> np.round(m @ [1.0, 0.0, 0.0, 1.0], 12).tolist()
    [0.0, 2.0, 3.0, 1.0]
    """
    q = np.asarray(rotation, dtype=np.float64)
    big = np.max(np.abs(q), axis=-1, keepdims=True)
    zero = big == 0
    # scaled by the largest component first: the norm of [1e308, 1e308, 0, 0] would overflow
    q = np.where(zero, (0.0, 0.0, 0.0, 1.0), q / np.where(zero, 1.0, big))
    r = Rotation.from_quat(q.reshape(-1, 4)).as_matrix().reshape(*q.shape[:-1], 3, 3)
    linear = r * np.asarray(scale, dtype=np.float64)[..., None, :]
    return rigid_matrix(linear, translation)


def node_graph(doc: Document, limits: Limits = DEFAULT_LIMITS) -> tuple[np.ndarray, np.ndarray]:
    """(N,) parent index per node (−1 for roots) and (N, 4, 4) world matrices; checks the forest.

    Iterative, whatever the node order: each node's depth is its parent's plus one, so a
    hierarchy deeper than ``limits.depth`` is refused even when listed parent-first.

    Examples
    --------
    >>> doc = Document({"nodes": [{"children": [1], "translation": [1, 0, 0]}, {"translation": [0, 2, 0]}]},
    ...                [], "x.gltf", Path("."), 0)
    >>> parent, world = node_graph(doc)
    >>> parent.tolist(), world[1][:3, 3].tolist()
    ([-1, 0], [1.0, 2.0, 0.0])
    """
    nodes = doc.items("nodes")
    N = len(nodes)
    if len(nodes) > limits.nodes:
        raise limits.exceeded("nodes", len(nodes), "the file's nodes", doc.path)
    parent = np.full(N, -1, dtype=np.int64)
    for i in range(N):
        node = doc.item("nodes", i, f"nodes[{i}]")
        children = node.get("children", [])
        if not isinstance(children, list):
            raise GLTFError(f"nodes[{i}].children must be an array", doc.path)
        for c in children:
            doc.item("nodes", c, f"nodes[{i}].children")
            if parent[c] != -1 or c == i:
                raise GLTFError(f"nodes[{c}] has more than one parent (the node graph must be a forest)", doc.path)
            parent[c] = i
    world = np.zeros((N, 4, 4))
    depth = np.zeros(N, dtype=np.int64)  # levels from the root, 1 for a root; 0 until computed
    on_path = np.zeros(N, dtype=bool)
    bound = limits.coordinate
    for i in range(N):
        chain = []
        j = i
        while j != -1 and depth[j] == 0:
            if on_path[j]:
                raise GLTFError(f"nodes[{j}] is part of a cycle (the node graph must be a forest)", doc.path)
            on_path[j] = True
            chain.append(j)
            j = int(parent[j])
        top = 0 if j == -1 else int(depth[j])
        if top + len(chain) > limits.depth:
            raise limits.exceeded("depth", top + len(chain), f"nodes[{chain[0]}]'s depth in the hierarchy", doc.path)
        above = np.eye(4) if j == -1 else world[j]
        for k in reversed(chain):
            above = above @ node_matrix(nodes[k], f"nodes[{k}]", doc.path)
            if not np.all(np.abs(above) <= bound):
                raise GLTFError(
                    f"nodes[{k}]'s world transform has an entry beyond {bound:g} (Limits.coordinate)", doc.path
                )
            world[k] = above
            top += 1
            depth[k] = top
            on_path[k] = False
    return parent, world


def _nearest_ancestor_in(parent: np.ndarray, marked: set[int]) -> np.ndarray:
    """(N,) each node's nearest proper ancestor in ``marked`` (−1 when none), in one linear pass.

    ``parent`` must be a forest (:func:`node_graph` checks it); nodes are visited parents
    first, so each one reads its parent's answer instead of walking up the hierarchy.
    """
    n_nodes = len(parent)
    kids: list[list[int]] = [[] for _ in range(n_nodes)]
    for c, p in enumerate(parent.tolist()):
        if p != -1:
            kids[p].append(c)
    above = np.full(n_nodes, -1, dtype=np.int64)
    stack = [int(r) for r in np.flatnonzero(parent == -1)]
    while stack:
        n = stack.pop()
        for c in kids[n]:
            above[c] = n if n in marked else above[n]
            stack.append(c)
    return above


def _scene_nodes(doc: Document, parent: np.ndarray) -> list[int]:
    """Nodes of the default scene in depth-first order (all root nodes when there are no scenes)."""
    scenes = doc.items("scenes")
    if scenes:
        s = doc.json.get("scene", 0)
        roots = doc.item("scenes", s, "scene").get("nodes", [])
        if not isinstance(roots, list):
            raise GLTFError(f"scenes[{s}].nodes must be an array", doc.path)
        for r in roots:
            doc.item("nodes", r, f"scenes[{s}].nodes")
    else:
        roots = [int(i) for i in np.flatnonzero(parent == -1)]
    order, seen = [], set()
    stack = list(reversed(roots))
    while stack:
        n = stack.pop()
        if n in seen:
            continue
        seen.add(n)
        order.append(n)
        stack.extend(reversed(doc.items("nodes")[n].get("children", [])))
    return order


# --- primitives -----------------------------------------------------------------------


def triangulate(indices: np.ndarray, mode: int, where: str, path: str) -> np.ndarray:
    """(F, 3) triangles from an index list in mode 4 (list), 5 (strip) or 6 (fan).

    Strips alternate the winding of every other triangle so all keep the first one's
    orientation (glTF §3.7.2.1).

    Examples
    --------
    >>> triangulate(np.arange(5), 5, "meshes[0].primitives[0]", "x.glb").tolist()
    [[0, 1, 2], [1, 3, 2], [2, 3, 4]]
    >>> triangulate(np.arange(5), 6, "meshes[0].primitives[0]", "x.glb").tolist()
    [[0, 1, 2], [0, 2, 3], [0, 3, 4]]
    """
    n = len(indices)
    if mode == 4:
        if n % 3:
            raise GLTFError(f"{where}: {n} indices is not a multiple of 3 for TRIANGLES", path)
        return indices.reshape(-1, 3)
    if n < 3:
        return np.zeros((0, 3), dtype=np.int64)
    i = np.arange(n - 2)
    if mode == 5:  # strips alternate winding so every triangle keeps the first one's orientation
        odd = (i % 2).astype(bool)
        a, b, c = indices[i], indices[i + 1], indices[i + 2]
        return np.stack([a, np.where(odd, c, b), np.where(odd, b, c)], axis=1)
    return np.stack([np.full(n - 2, indices[0]), indices[i + 1], indices[i + 2]], axis=1)


@dataclass
class _Prim:
    positions: np.ndarray
    normals: np.ndarray | None
    uvs: np.ndarray | None
    faces: np.ndarray
    joints: np.ndarray | None
    weights: np.ndarray | None
    material: int | None
    mesh: int
    index: int
    node: int


class _Accessors:
    """Decodes each accessor once per load: primitives, nodes and morph targets share them.

    The arrays are read-only, so a caller that wants to change one copies it first. The
    declared size of each new accessor (as decoded, 8 bytes a component) is added up and
    checked against ``limits.decoded_bytes`` before it is decoded.
    """

    def __init__(self, doc: Document, limits: Limits = DEFAULT_LIMITS) -> None:
        self.doc = doc
        self.limits = limits
        self.cache: dict[int, np.ndarray] = {}
        self.decoded = 0

    def __call__(self, index: object, where: str) -> np.ndarray:
        key = index if isinstance(index, int) and not isinstance(index, bool) else None
        if key is not None and key in self.cache:
            return self.cache[key]
        atype = _declared(self.doc, index, "type")
        shape = TYPE_SHAPES.get(atype, ()) if isinstance(atype, str) else ()
        size = _declared_count(self.doc, index) * int(np.prod(shape, dtype=np.int64)) * 8
        if self.decoded + size > self.limits.decoded_bytes:
            raise self.limits.exceeded(
                "decoded_bytes", self.decoded + size, f"decoding {where} (arrays decoded so far)", self.doc.path
            )
        self.decoded += size
        a = self.doc.accessor(index, where)
        a.setflags(write=False)
        if key is not None:
            self.cache[key] = a
        return a


def _declared(doc: Document, index: object, key: str) -> object:
    """A field of ``accessors[index]`` read from the JSON alone (None when absent or malformed)."""
    accessors = doc.json.get("accessors")
    if isinstance(index, bool) or not isinstance(index, int) or not isinstance(accessors, list):
        return None
    if not 0 <= index < len(accessors) or not isinstance(accessors[index], dict):
        return None
    value = accessors[index].get(key)
    return value if isinstance(value, (int, str)) and not isinstance(value, bool) else None


def _declared_count(doc: Document, index: object) -> int:
    """An accessor's declared ``count`` (0 when malformed: decoding reports it)."""
    count = _declared(doc, index, "count")
    return count if isinstance(count, int) and count > 0 else 0


def _check_scene_totals(doc: Document, mesh_nodes: list[int], limits: Limits) -> None:
    """Vertices, triangles and morph targets over every primitive instance, from the JSON, before decoding."""
    nodes = doc.items("nodes")
    per_mesh: dict[int, tuple[int, int, int]] = {}
    total = [0, 0, 0]
    for n in mesh_nodes:
        mi = nodes[n]["mesh"]
        mesh = doc.item("meshes", mi, f"nodes[{n}].mesh")
        if mi not in per_mesh:
            v_sum = f_sum = t_sum = 0
            plist = mesh.get("primitives")
            for prim in plist if isinstance(plist, list) else []:
                if not isinstance(prim, dict):
                    continue
                attrs = prim.get("attributes")
                v = _declared_count(doc, attrs.get("POSITION")) if isinstance(attrs, dict) else 0
                k = _declared_count(doc, prim["indices"]) if "indices" in prim else v
                f = k // 3 if prim.get("mode", 4) == 4 else max(k - 2, 0)
                targets = prim.get("targets", [])
                v_sum, f_sum = v_sum + v, f_sum + f
                t_sum += len(targets) if isinstance(targets, list) else 0
            per_mesh[mi] = (v_sum, f_sum, t_sum)
        for i, x in enumerate(per_mesh[mi]):
            total[i] += x
    for name, value in zip(("vertices", "triangles", "morph_targets"), total, strict=True):
        if value > getattr(limits, name):
            raise limits.exceeded(
                name, value, f"the scene's {name.replace('_', ' ')} over all mesh instances", doc.path
            )


def _check_coordinates(p: _Prim, limits: Limits, path: str) -> None:
    if not np.all(np.abs(p.positions) <= limits.coordinate):
        raise GLTFError(
            f"meshes[{p.mesh}].primitives[{p.index}] under nodes[{p.node}] has world coordinates beyond "
            f"{limits.coordinate:g} (Limits.coordinate)",
            path,
        )


def _read_primitive(
    doc: Document,
    mi: int,
    pi: int,
    prim: dict,
    node_i: int,
    mesh_weights: list[float] | None,
    accessor: _Accessors | None = None,
) -> _Prim:
    w = f"meshes[{mi}].primitives[{pi}]"
    path = doc.path
    decode = accessor if accessor is not None else _Accessors(doc)
    mode = prim.get("mode", 4)
    if mode in (0, 1, 2, 3):
        kind = {0: "POINTS", 1: "LINES", 2: "LINE_LOOP", 3: "LINE_STRIP"}[mode]
        raise GLTFError(f"{w} has mode {kind}: only triangle primitives make a character mesh", path)
    if mode not in (4, 5, 6):
        raise GLTFError(f"{w}.mode = {mode!r} is not a glTF primitive mode", path)
    attrs = prim.get("attributes")
    if not isinstance(attrs, dict) or "POSITION" not in attrs:
        raise GLTFError(f"{w} has no POSITION attribute", path)

    def attr(name: str, width: int) -> np.ndarray:
        a = decode(attrs[name], f"{w}.attributes.{name}")
        if a.ndim != 2 or a.shape[1] != width:
            raise GLTFError(f"{w}.attributes.{name} must be VEC{width}, got shape {a.shape[1:]}", path)
        if name != "POSITION" and len(a) != len(pos):
            raise GLTFError(f"{w}.attributes.{name} has {len(a)} elements, POSITION has {len(pos)}", path)
        return a

    pos = attr("POSITION", 3)  # attr checks the other attributes' lengths against it
    V = len(pos)
    normals = attr("NORMAL", 3) if "NORMAL" in attrs else None
    uvs = attr("TEXCOORD_0", 2) if "TEXCOORD_0" in attrs else None

    targets = prim.get("targets", [])
    if targets:
        if not isinstance(targets, list):
            raise GLTFError(f"{w}.targets must be an array", path)
        morph_weights = mesh_weights if mesh_weights is not None else [0.0] * len(targets)
        if len(morph_weights) != len(targets):
            raise GLTFError(f"{w} has {len(targets)} morph targets but {len(morph_weights)} default weights", path)
        pos = pos.copy()
        for t, (tgt, tw) in enumerate(zip(targets, morph_weights, strict=True)):
            if not isinstance(tgt, dict):
                raise GLTFError(f"{w}.targets[{t}] is not a JSON object", path)
            if tw and "POSITION" in tgt:
                pos += tw * _target(doc, decode, tgt, "POSITION", f"{w}.targets[{t}]", V)
            if tw and "NORMAL" in tgt and normals is not None:
                normals = normals + tw * _target(doc, decode, tgt, "NORMAL", f"{w}.targets[{t}]", V)

    if "indices" in prim:
        idx = decode(prim["indices"], f"{w}.indices")
        if idx.ndim != 1 or idx.dtype.kind != "i":
            raise GLTFError(f"{w}.indices must be a SCALAR unsigned integer accessor", path)
        if len(idx) and (idx.min() < 0 or idx.max() >= V):
            raise GLTFError(f"{w}.indices reference vertex {int(idx.max())} but POSITION has {V}", path)
    else:
        idx = np.arange(V, dtype=np.int64)
    faces = triangulate(idx, mode, w, path)

    joints: np.ndarray | None = None
    weights: np.ndarray | None = None
    sets = []
    n = 0
    while f"JOINTS_{n}" in attrs or f"WEIGHTS_{n}" in attrs:
        if f"JOINTS_{n}" not in attrs or f"WEIGHTS_{n}" not in attrs:
            raise GLTFError(f"{w} has only one of JOINTS_{n} / WEIGHTS_{n}", path)
        j = attr(f"JOINTS_{n}", 4)
        wt = attr(f"WEIGHTS_{n}", 4)
        if j.dtype.kind != "i" or not _attrs_is_int(doc, attrs[f"JOINTS_{n}"]):
            raise GLTFError(f"{w}.attributes.JOINTS_{n} must hold unsigned integers", path)
        if np.any(wt < 0):
            raise GLTFError(f"{w}.attributes.WEIGHTS_{n} holds negative weights", path)
        sets.append((j, wt.astype(np.float64)))
        n += 1
    if sets:
        joints = np.concatenate([s[0] for s in sets], axis=1)
        weights = np.concatenate([s[1] for s in sets], axis=1)
    material = prim.get("material")
    if material is not None:
        doc.item("materials", material, f"{w}.material")
    return _Prim(pos, normals, uvs, faces, joints, weights, material, mi, pi, node_i)


def _attrs_is_int(doc: Document, index: object) -> bool:
    acc = doc.item("accessors", index, "accessor")
    return not acc.get("normalized", False) and acc.get("componentType") in (5121, 5123, 5125)


def _target(doc: Document, decode: _Accessors, tgt: dict, name: str, where: str, V: int) -> np.ndarray:
    a = decode(tgt[name], f"{where}.{name}")
    if a.shape != (V, 3):
        raise GLTFError(f"{where}.{name} must be VEC3 with {V} elements, got {a.shape}", doc.path)
    return a


# --- materials ------------------------------------------------------------------------


def _image_bytes(doc: Document, image: dict, where: str) -> bytes:
    if "uri" in image:
        data, _ = load_uri(image["uri"], doc.base, doc.path, where)
        return data
    if "bufferView" in image:
        bv = doc.item("bufferViews", image["bufferView"], f"{where}.bufferView")
        doc.item("buffers", bv.get("buffer"), f"{where}.bufferView.buffer")  # checks the index
        data = doc.buffers[bv["buffer"]]
        off, length = bv.get("byteOffset", 0), bv.get("byteLength")
        if not all(
            isinstance(x, int) and not isinstance(x, bool) and x >= 0 for x in (off, length)
        ) or off + length > len(data):
            raise GLTFError(f"{where}: its bufferView lies outside its buffer", doc.path)
        return data[off : off + length]
    raise GLTFError(f"{where} has neither uri nor bufferView", doc.path)


def _material(doc: Document, index: int, notes: list[str]) -> Material:
    w = f"materials[{index}]"
    m = doc.item("materials", index, w)
    pbr = m.get("pbrMetallicRoughness", {})
    if not isinstance(pbr, dict):
        raise GLTFError(f"{w}.pbrMetallicRoughness is not an object", doc.path)
    texture, mime = None, "image/png"
    info = pbr.get("baseColorTexture")
    if isinstance(info, dict) and "index" in info:
        tex = doc.item("textures", info["index"], f"{w}.baseColorTexture")
        if "source" in tex:
            img = doc.item("images", tex["source"], f"textures[{info['index']}].source")
            data = _image_bytes(doc, img, f"images[{tex['source']}]")
            if data[:8] == b"\x89PNG\r\n\x1a\n":
                texture, mime = data, "image/png"
            elif data[:3] == b"\xff\xd8\xff":
                texture, mime = data, "image/jpeg"
            else:
                notes.append(f"{w}: base color image is neither PNG nor JPEG; dropped")
            if info.get("texCoord", 0) != 0:
                notes.append(
                    f"{w}: base color texture uses TEXCOORD_{info.get('texCoord')}; rigkit keeps TEXCOORD_0 only"
                )
    name = m.get("name", f"material{index}")
    try:
        return Material(
            name=str(name),
            base_color_factor=tuple(
                _floats(pbr.get("baseColorFactor", [1.0, 1.0, 1.0, 1.0]), 4, f"{w}.baseColorFactor", doc.path)
            ),
            base_color_texture=texture,
            texture_mime=mime,
            metallic_factor=_number(pbr.get("metallicFactor", 1.0), f"{w}.metallicFactor", doc.path),
            roughness_factor=_number(pbr.get("roughnessFactor", 1.0), f"{w}.roughnessFactor", doc.path),
            double_sided=bool(m.get("doubleSided", False)),
            alpha_mode=m.get("alphaMode", "OPAQUE"),
            alpha_cutoff=_number(m.get("alphaCutoff", 0.5), f"{w}.alphaCutoff", doc.path),
        )
    except InputError as exc:
        raise GLTFError(str(exc), doc.path) from None


def _number(x: object, where: str, path: str) -> float:
    if isinstance(x, bool) or not isinstance(x, (int, float)) or not np.isfinite(x):
        raise GLTFError(f"{where} must be a number, got {x!r}", path)
    return float(x)


# --- the character --------------------------------------------------------------------


def _skeleton(
    doc: Document,
    skins_used: list[int],
    parent: np.ndarray,
    world: np.ndarray,
    notes: list[str],
    limits: Limits = DEFAULT_LIMITS,
) -> tuple[Skeleton, dict[int, int], dict[int, np.ndarray]]:
    """The union of the skins' joints as one topologically sorted skeleton.

    Returns it, node index → joint index, and skin index → its joints' skeleton indices.
    Inverse bind matrices that are singular, all zero or beyond ``limits.coordinate`` are
    refused, naming the skin and the joint.
    """
    ibm_of: dict[int, np.ndarray] = {}
    skin_nodes: dict[int, list[int]] = {}
    n_joints = 0
    for s in skins_used:
        jl = doc.item("skins", s, f"skins[{s}]").get("joints")
        n_joints += len(jl) if isinstance(jl, list) else 0
    if n_joints > limits.joints:
        raise limits.exceeded("joints", n_joints, "the joints of the scene's skins", doc.path)
    for s in skins_used:
        w = f"skins[{s}]"
        skin = doc.item("skins", s, w)
        jl = skin.get("joints")
        if not isinstance(jl, list) or not jl:
            raise GLTFError(f"{w}.joints must be a non-empty array", doc.path)
        for j in jl:
            doc.item("nodes", j, f"{w}.joints")
        if len(set(jl)) != len(jl):
            raise GLTFError(f"{w}.joints lists a node twice", doc.path)
        if "inverseBindMatrices" in skin:
            ibm = doc.accessor(skin["inverseBindMatrices"], f"{w}.inverseBindMatrices")
            if ibm.shape != (len(jl), 4, 4):
                raise GLTFError(f"{w}.inverseBindMatrices must be {len(jl)} MAT4, got {ibm.shape}", doc.path)
            _check_inverse_binds(doc, ibm, jl, w, limits)
        else:
            ibm = np.tile(np.eye(4), (len(jl), 1, 1))
        for j, m in zip(jl, ibm, strict=True):
            ibm_of.setdefault(j, m)
        skin_nodes[s] = jl
    joint_nodes = set(ibm_of)

    # Each joint's parent is its nearest joint ancestor (non-joint nodes in between are
    # folded into the world transforms). Keep the skins' joint order where it already
    # lists parents first; otherwise move the fewest joints needed (a stable topological sort).
    above = _nearest_ancestor_in(parent, joint_nodes)

    def joint_parent(n: int) -> int:
        return int(above[n])

    listed = list(dict.fromkeys(j for s in skins_used for j in skin_nodes[s]))
    jparent = {n: joint_parent(n) for n in listed}
    rank = {n: i for i, n in enumerate(listed)}
    kids: dict[int, list[int]] = {}
    for n in listed:
        kids.setdefault(jparent[n], []).append(n)
    ready = [(rank[n], n) for n in kids.get(-1, [])]
    heapq.heapify(ready)
    order = []
    while ready:
        _, n = heapq.heappop(ready)
        order.append(n)
        for k in kids.get(n, []):
            heapq.heappush(ready, (rank[k], k))
    index = {n: i for i, n in enumerate(order)}
    parents = [-1 if jparent[n] == -1 else index[jparent[n]] for n in order]
    names, seen, unnamed = [], set(), 0
    for n in order:
        name = doc.items("nodes")[n].get("name")
        if not isinstance(name, str) or not name:
            name, unnamed = f"joint{n}", unnamed + 1
        if name in seen:
            name = f"{name}.{n}"
        seen.add(name)
        names.append(name)
    if unnamed:
        notes.append(f"{unnamed} joints had no name; named joint<node index>")
    sk = Skeleton(names, parents, world[order], np.stack([ibm_of[n] for n in order]))
    remap = {s: np.array([index[n] for n in jl], dtype=np.int64) for s, jl in skin_nodes.items()}
    return sk, index, remap


def _check_inverse_binds(doc: Document, ibm: np.ndarray, jl: list[int], w: str, limits: Limits) -> None:
    """Refuse inverse bind matrices that are all zero, singular or beyond ``limits.coordinate``."""
    linear = ibm[:, :3, :3]
    scale = np.abs(linear).max(axis=(1, 2))
    det = np.abs(np.linalg.det(linear))
    # Relative to the matrix's own scale, so a tiny uniform scale (0.01 units) is not "singular".
    singular = (scale == 0) | (det <= 1e-12 * scale**3)
    huge = ~np.all(np.abs(ibm) <= limits.coordinate, axis=(1, 2))
    for bad, what in (
        (huge, f"has an entry beyond {limits.coordinate:g} (Limits.coordinate)"),
        (singular, "is singular"),
    ):
        if bad.any():
            k = int(np.flatnonzero(bad)[0])
            j = jl[k]
            name = doc.items("nodes")[j].get("name")
            label = f" {name!r}" if isinstance(name, str) and name else ""
            zero = " (all zero)" if what == "is singular" and scale[k] == 0 else ""
            raise GLTFError(f"{w}.inverseBindMatrices[{k}] of joint nodes[{j}]{label} {what}{zero}", doc.path)


def load_character(path: str | os.PathLike, *, limits: Limits | None = None) -> Character:
    """Load every triangle primitive of a glTF file's scene as one world-space :class:`Character`.

    Parameters
    ----------
    path : str or os.PathLike
        A ``.glb`` or ``.gltf`` file (a regular file; it and what it references are
        read within ``limits.bytes``).
    limits : Limits, optional
        Bounds on the whole scene (:data:`DEFAULT_LIMITS` when omitted); raise one with
        e.g. ``limits=Limits(vertices=10**8)``.

    Returns
    -------
    Character
        The rest pose (node transforms, default morph weights and skins applied), with the
        union of the skins' joints as its skeleton and the materials the primitives use.

    Raises
    ------
    GLTFError
        Naming the file, for anything it cannot read, and for a scene over a limit (the
        message names the limit and how to raise it).

    Examples
    --------
    >>> import tempfile, pathlib
    >>> from rigkit.gltf import save_character
    >>> tetra = Character(vertices=np.eye(4)[:, :3], faces=np.array([[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]]))
    >>> out = pathlib.Path(tempfile.mkdtemp()) / "tetra.glb"
    >>> _ = save_character(out, tetra)
    >>> load_character(out).n_faces
    4
    """
    return load_document(path, limits=limits)[1]


def load_document(path: str | os.PathLike, *, limits: Limits | None = None) -> tuple[Document, Character]:
    """The parsed document of a glTF file and its :class:`Character`, read within ``limits``.

    What :func:`load_character` does, keeping the document for callers that also read
    fields the character does not hold (``rigkit info``: animations, materials).

    Parameters
    ----------
    path : str or os.PathLike
        A ``.glb`` or ``.gltf`` file (a regular file: a FIFO, device or folder is refused
        without blocking on it).
    limits : Limits, optional
        As for :func:`load_character`.

    Returns
    -------
    tuple of (Document, Character)

    Examples
    --------
    >>> import tempfile, pathlib
    >>> from rigkit.gltf import save_character
    >>> tetra = Character(vertices=np.eye(4)[:, :3], faces=np.array([[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]]))
    >>> out = pathlib.Path(tempfile.mkdtemp()) / "tetra.glb"
    >>> _ = save_character(out, tetra)
    >>> doc, character = load_document(out)
    >>> doc.json["asset"]["version"], character.n_faces
    ('2.0', 4)
    """
    limits = DEFAULT_LIMITS if limits is None else limits
    spath = os.fspath(path)
    try:
        st = os.stat(path)
    except OSError as exc:
        raise GLTFError(f"cannot read file ({exc.strerror or exc})", spath) from None
    if not stat.S_ISREG(st.st_mode):
        raise GLTFError("is not a regular file (a FIFO, socket, device or folder); refused", spath)
    if st.st_size > limits.bytes:
        raise limits.exceeded("bytes", st.st_size, "the file's size", spath)
    hint = "raise it with load_character(path, limits=Limits(bytes=...))"
    with read_budget(limits.bytes, limits.bytes, hint):  # the file, its buffers and image files alike
        doc = read_document(path)
        return doc, character_from_document(doc, limits=limits)


def _skins_used(doc: Document, mesh_nodes: list[int]) -> list[int]:
    """The skins the scene's mesh nodes use, in first-use order (indices checked)."""
    nodes = doc.items("nodes")
    used: list[int] = []
    for n in mesh_nodes:
        if "skin" in nodes[n]:
            doc.item("skins", nodes[n]["skin"], f"nodes[{n}].skin")
            if nodes[n]["skin"] not in used:
                used.append(nodes[n]["skin"])
    return used


def node_hierarchy(doc: Document, *, limits: Limits | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Each node's parent, and the node of each joint of the character's skeleton.

    The joints are in the order of :attr:`Character.skeleton` as :func:`character_from_document`
    builds it (the union of the scene's skins, parents first), so a node-space pose (an
    animation's) can be read out per joint.

    Parameters
    ----------
    doc : Document
        A parsed glTF file.
    limits : Limits, optional
        As for :func:`load_character`.

    Returns
    -------
    parent : numpy.ndarray
        (N,) int64, each node's parent node (−1 for a root); the graph is checked to be a forest.
    joints : numpy.ndarray
        (J,) int64 node indices, empty when the scene has no skin.

    Examples
    --------
    >>> nodes = [{"children": [1]}, {"translation": [0.0, 1.0, 0.0]}, {"mesh": 0, "skin": 0}]
    >>> gl = {"asset": {"version": "2.0"}, "nodes": nodes, "scenes": [{"nodes": [0, 2]}],
    ...       "skins": [{"joints": [1, 0]}], "meshes": [{"primitives": []}]}
    >>> parent, joints = node_hierarchy(Document(gl, [], "x.gltf", Path("."), 0))
    >>> parent.tolist(), joints.tolist()
    ([-1, 0, -1], [0, 1])
    """
    limits = DEFAULT_LIMITS if limits is None else limits
    parent, world = node_graph(doc, limits)
    nodes = doc.items("nodes")
    used = _skins_used(doc, [n for n in _scene_nodes(doc, parent) if "mesh" in nodes[n]])
    if not used:
        return parent, np.zeros(0, dtype=np.int64)
    _, joint_of_node, _ = _skeleton(doc, used, parent, world, [], limits)
    order = sorted(joint_of_node, key=joint_of_node.__getitem__)
    return parent, np.array(order, dtype=np.int64)


def character_from_document(doc: Document, *, limits: Limits | None = None) -> Character:
    """The :class:`Character` of an already parsed document (see :func:`load_character`).

    The document may be one rewritten in memory, for example posed by an animation
    (:func:`rigkit.viewer.baked.character_at`); errors name ``doc.path``.

    Parameters
    ----------
    doc : Document
        JSON and buffers, as :func:`rigkit.gltf.container.read_document` returns them.
    limits : Limits, optional
        As for :func:`load_character` (:data:`DEFAULT_LIMITS` when omitted).

    Returns
    -------
    Character
        As :func:`load_character`.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> from rigkit.gltf import save_character
    >>> tetra = Character(vertices=np.eye(4)[:, :3], faces=np.array([[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]]))
    >>> out = pathlib.Path(tempfile.mkdtemp()) / "tetra.glb"
    >>> _ = save_character(out, tetra)
    >>> doc = read_document(out)
    >>> doc.json["nodes"][0]["translation"] = [0.0, 0.0, 5.0]  # move it in memory
    >>> float(character_from_document(doc).vertices[:, 2].min())
    5.0
    """
    limits = DEFAULT_LIMITS if limits is None else limits
    parent, world = node_graph(doc, limits)
    notes: list[str] = []
    order = _scene_nodes(doc, parent)
    nodes = doc.items("nodes")
    mesh_nodes = [n for n in order if "mesh" in nodes[n]]
    skins_used = _skins_used(doc, mesh_nodes)
    _check_scene_totals(doc, mesh_nodes, limits)
    skeleton, joint_of_node, remap = (
        _skeleton(doc, skins_used, parent, world, notes, limits) if skins_used else (None, {}, {})
    )
    decode = _Accessors(doc, limits)
    joint_above = _nearest_ancestor_in(parent, set(joint_of_node)) if skeleton is not None else parent

    prims: list[_Prim] = []
    for n in mesh_nodes:
        node = nodes[n]
        mi = node["mesh"]
        mesh = doc.item("meshes", mi, f"nodes[{n}].mesh")
        plist = mesh.get("primitives")
        if not isinstance(plist, list) or not plist:
            raise GLTFError(f"meshes[{mi}].primitives must be a non-empty array", doc.path)
        mw = node.get("weights", mesh.get("weights"))
        if mw is not None:
            mw = list(_floats(mw, len(mw) if isinstance(mw, list) else -1, f"nodes[{n}] morph weights", doc.path))
        for pi, prim in enumerate(plist):
            if not isinstance(prim, dict):
                raise GLTFError(f"meshes[{mi}].primitives[{pi}] is not a JSON object", doc.path)
            p = _read_primitive(doc, mi, pi, prim, n, mw, decode)
            _pose_primitive(doc, p, node, n, world, joint_above, skeleton, joint_of_node, remap, notes)
            _check_coordinates(p, limits, doc.path)
            prims.append(p)
    if not prims:
        raise GLTFError("the scene has no mesh primitives", doc.path)
    joint_nodes = tuple(sorted(joint_of_node, key=joint_of_node.__getitem__))
    return _merge(doc, prims, skeleton, notes, Source(doc, joint_nodes))


def _pose_primitive(
    doc: Document,
    p: _Prim,
    node: dict,
    n: int,
    world: np.ndarray,
    joint_above: np.ndarray,
    skeleton: Skeleton | None,
    joint_of_node: dict[int, int],
    remap: dict[int, np.ndarray],
    notes: list[str],
) -> None:
    """Move a primitive's attributes to world space; express its influences in skeleton joints.

    ``joint_above`` holds each node's nearest joint ancestor (:func:`_nearest_ancestor_in`).
    """
    w = f"meshes[{p.mesh}].primitives[{p.index}]"
    if "skin" in node and p.joints is not None:
        # _skeleton covers every skin a node uses, and JOINTS_n always come with WEIGHTS_n.
        if skeleton is None or p.weights is None:
            raise GLTFError(f"{w} is skinned but has no skeleton or no weights", doc.path)
        jmap = remap[node["skin"]]
        if p.joints.size and (p.joints.min() < 0 or p.joints.max() >= len(jmap)):
            raise GLTFError(
                f"{w} JOINTS reference joint {int(p.joints.max())} but skins[{node['skin']}] has {len(jmap)}", doc.path
            )
        sums = p.weights.sum(axis=1)
        bad = int(np.count_nonzero(np.abs(sums - 1.0) > 2e-3))
        if bad:
            notes.append(f"{w}: {bad} vertices had skin weights not summing to one; normalized")
        j, wt = compact_influences(jmap[p.joints], p.weights)
        zero = wt.sum(axis=1) == 0
        if zero.any():
            notes.append(f"{w}: {int(zero.sum())} skinned vertices have no weight; left static")
        mats = skeleton.rest_world @ skeleton.inverse_bind
        normals = p.normals if p.normals is not None else np.zeros_like(p.positions)
        pos, nrm = skin_points(mats, j, wt, p.positions, normals)
        pos[zero] = p.positions[zero]
        p.positions, p.joints, p.weights = pos, j, wt
        if p.normals is not None:
            p.normals = nrm
        return
    m = world[n]
    p.positions = p.positions @ m[:3, :3].T + m[:3, 3]
    if p.normals is not None:
        nm = np.linalg.inv(m[:3, :3]).T if abs(np.linalg.det(m[:3, :3])) > 1e-300 else m[:3, :3]
        p.normals = p.normals @ nm.T
    if np.linalg.det(m[:3, :3]) < 0:
        p.faces = p.faces[:, ::-1].copy()  # a mirroring transform flips the winding (spec §3.5.3)
    p.joints = p.weights = None
    if skeleton is not None:
        # An unskinned mesh under a joint moves rigidly with that joint.
        a = n if n in joint_of_node else int(joint_above[n])
        if a != -1:
            V = len(p.positions)
            p.joints = np.full((V, 1), joint_of_node[a], dtype=np.int64)
            p.weights = np.ones((V, 1))


def _merge(doc: Document, prims: list[_Prim], skeleton: Skeleton | None, notes: list[str], source: Source) -> Character:
    mats_used: dict[int, int] = {}
    materials: list[Material] = []
    for p in prims:
        if p.material is not None and p.material not in mats_used:
            mats_used[p.material] = len(materials)
            materials.append(_material(doc, p.material, notes))
    any_uv = any(p.uvs is not None for p in prims)
    k = max([p.joints.shape[1] for p in prims if p.joints is not None], default=1)
    verts, norms, uvs, faces, joints, weights, ranges = [], [], [], [], [], [], []
    vs = fs = 0
    for p in prims:
        V = len(p.positions)
        verts.append(p.positions)
        norms.append(p.normals if p.normals is not None else unit_normals(p.positions, p.faces))
        if any_uv:
            uvs.append(p.uvs if p.uvs is not None else np.zeros((V, 2)))
        faces.append(p.faces + vs)
        if skeleton is not None:
            j = np.zeros((V, k), np.int64)
            wt = np.zeros((V, k))
            if p.joints is not None and p.weights is not None:  # always set together
                j[:, : p.joints.shape[1]], wt[:, : p.weights.shape[1]] = p.joints, p.weights
            joints.append(j)
            weights.append(wt)
        ranges.append(
            PrimitiveRange(
                vs,
                vs + V,
                fs,
                fs + len(p.faces),
                None if p.material is None else mats_used[p.material],
                p.mesh,
                p.index,
                p.node,
            )
        )
        vs += V
        fs += len(p.faces)
    first = doc.items("meshes")[prims[0].mesh].get("name")
    name = first if isinstance(first, str) and first else Path(doc.path).stem
    try:
        return Character(
            vertices=np.concatenate(verts),
            faces=np.concatenate(faces),
            normals=np.concatenate(norms),
            uvs=np.concatenate(uvs) if any_uv else None,
            materials=tuple(materials),
            primitives=tuple(ranges),
            skeleton=skeleton,
            joints=np.concatenate(joints) if skeleton is not None else None,
            weights=np.concatenate(weights) if skeleton is not None else None,
            name=name,
            notes=tuple(notes),
            source=source,
        )
    except InputError as exc:
        raise GLTFError(str(exc), doc.path) from None
