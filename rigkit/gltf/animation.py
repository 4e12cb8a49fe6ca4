"""glTF animations as validated clips, sampled at any time.

A glTF animation drives node ``translation`` / ``rotation`` / ``scale`` and morph
``weights`` through samplers (glTF 2.0 §3.11: LINEAR — spherical-linear for rotations —,
STEP, and CUBICSPLINE Hermite with in-tangent, value, out-tangent triples scaled by the key
interval). :func:`clips` reads every animation of a document into a :class:`Clip`, checking
everything sampling relies on first, so a damaged file gives one :class:`GLTFError` naming
the field (``animations[0].samplers[2].output``) instead of a traceback or a NaN:

- ``samplers`` and ``channels`` are arrays of objects, a channel's ``target`` is an object
  and its ``sampler`` an index of the animation's samplers;
- a sampler's ``input`` is a float scalar accessor of finite, non-negative, strictly
  increasing times, its ``interpolation`` a glTF one, its ``output`` finite, of the type
  the channel's path needs (VEC3, VEC4 quaternions of non-zero length, SCALAR weights) and
  of the count the input implies (×3 for CUBICSPLINE, × the morph targets for weights);
- no two channels drive the same node property, and no channel drives a node given by a
  ``matrix`` (the spec forbids both).

A channel without ``target.node`` (an extension's) moves nothing and is kept out.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from rigkit.errors import GLTFError, InputError
from rigkit.gltf.container import Document
from rigkit.gltf.load import node_hierarchy, node_matrix, node_trs, trs_matrices
from rigkit.model import Skeleton

#: the node properties an animation channel may drive, and their width (weights: per target)
PATHS = {"translation": 3, "rotation": 4, "scale": 3, "weights": 1}
INTERPOLATIONS = ("LINEAR", "STEP", "CUBICSPLINE")
_TYPES = {"translation": "VEC3", "rotation": "VEC4", "scale": "VEC3", "weights": "SCALAR"}
_FLOAT = 5126
#: the normalized integer component types a rotation or weights output may also use (§3.11)
_NORMALIZED = (5120, 5121, 5122, 5123)


def sample(times: np.ndarray, values: np.ndarray, interpolation: str, t: float, rotation: bool = False) -> np.ndarray:
    """Value of one animation sampler at time ``t`` (held constant outside its key range).

    Parameters
    ----------
    times : numpy.ndarray
        (K,) strictly increasing key times.
    values : numpy.ndarray
        (K, n) for LINEAR and STEP; (3K, n) or (K, 3, n) — in-tangent, value, out-tangent
        per key — for CUBICSPLINE.
    interpolation : str
        ``"LINEAR"``, ``"STEP"`` or ``"CUBICSPLINE"``.
    t : float
        The time in seconds.
    rotation : bool, optional
        The values are (x, y, z, w) quaternions: LINEAR is a slerp (the shorter way round, as
        glTF viewers do) and the result is normalized.

    Returns
    -------
    numpy.ndarray
        (n,) float64.

    Examples
    --------
    >>> sample(np.array([0.0, 1.0]), np.array([[0.0], [2.0]]), "LINEAR", 0.25).tolist()
    [0.5]
    >>> sample(np.array([0.0, 1.0]), np.array([[0.0], [2.0]]), "STEP", 0.99).tolist()
    [0.0]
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
        norm = float(np.linalg.norm(out))
        if norm <= 1e-12:  # a cubic spline between opposite keys can pass through zero: take a key
            out = key_values[min(int(np.searchsorted(times, t)), n_keys - 1)]
            norm = float(np.linalg.norm(out))
        if norm <= 1e-12:
            raise InputError(f"cannot sample a rotation at {t:g} s: its key is a zero quaternion")
        out = out / norm
    return np.asarray(out, float)


def _slerp(a: np.ndarray, b: np.ndarray, s: float) -> np.ndarray:
    """Spherical-linear blend of two quaternions the shorter way round, as glTF viewers do.

    Written out rather than through scipy's ``Slerp``, whose set-up per call costs more than
    a whole frame of a clip's other work.
    """
    a, b = a / np.linalg.norm(a), b / np.linalg.norm(b)
    d = float(a @ b)
    if d < 0.0:  # q and -q are the same rotation: go the short way
        b, d = -b, -d
    if d > 1.0 - 1e-12:  # (nearly) the same key: the chord is the arc to rounding
        return (1.0 - s) * a + s * b
    theta = math.acos(d)
    return (math.sin((1.0 - s) * theta) * a + math.sin(s * theta) * b) / math.sin(theta)


@dataclass(frozen=True, eq=False)
class Channel:
    """One animated node property: its node, path and validated keys.

    ``values`` is (K, n), or (K, 3, n) (in-tangent, value, out-tangent) for CUBICSPLINE;
    ``n`` is 3, 4 (x, y, z, w quaternions) or the node's morph target count.

    Examples
    --------
    >>> ch = Channel(0, "translation", np.array([0.0, 2.0]), np.array([[0.0, 0, 0], [2.0, 0, 0]]), "LINEAR")
    >>> ch.at(0.5).tolist(), ch.duration
    ([0.5, 0.0, 0.0], 2.0)
    """

    node: int
    path: str
    times: np.ndarray
    values: np.ndarray
    interpolation: str

    @property
    def duration(self) -> float:
        """The last key time."""
        return float(self.times[-1])

    def at(self, t: float) -> np.ndarray:
        """The property's value at time ``t`` (see :func:`sample`)."""
        return sample(self.times, self.values, self.interpolation, t, rotation=self.path == "rotation")


@dataclass(frozen=True, eq=False)
class Clip:
    """One glTF animation of a document, validated; sample it at any time.

    Build clips with :func:`clips`. Outside its keys each channel holds its first or last
    value; nodes no channel drives keep their own transform.

    Examples
    --------
    >>> from pathlib import Path
    >>> from rigkit.gltf.accessors import BufferBuilder
    >>> b = BufferBuilder()
    >>> t = b.add_accessor(np.array([0.0, 1.0], np.float32))
    >>> v = b.add_accessor(np.array([[0, 0, 0], [0, 2, 0]], np.float32))
    >>> gl = {"asset": {"version": "2.0"}, "nodes": [{"children": [1]}, {"translation": [1.0, 0, 0]}],
    ...       "accessors": b.accessors, "bufferViews": b.views, "buffers": [{"byteLength": b.length}],
    ...       "animations": [{"name": "lift", "samplers": [{"input": t, "output": v}],
    ...                       "channels": [{"sampler": 0, "target": {"node": 0, "path": "translation"}}]}]}
    >>> (clip,) = clips(Document(gl, [b.blob()], "x.gltf", Path("."), b.length))
    >>> clip.name, clip.duration, clip.sample(0.5)
    ('lift', 1.0, {0: {'translation': [0.0, 1.0, 0.0]}})
    >>> clip.world_matrices(0.5)[1, :3, 3].tolist()
    [1.0, 1.0, 0.0]
    """

    name: str
    index: int
    channels: tuple[Channel, ...]
    path: str  #: the file, for error messages
    nodes: tuple[dict, ...]  #: the document's node JSON (read only)
    parents: np.ndarray  #: (N,) parent node of each node, −1 for roots
    joint_nodes: np.ndarray  #: (J,) the node of each skeleton joint (see :func:`node_hierarchy`)
    _rest_local: np.ndarray = field(init=False, repr=False)
    _moved: np.ndarray = field(init=False, repr=False)
    _trs: tuple[np.ndarray, ...] = field(init=False, repr=False)
    _slots: tuple[tuple[Channel, int, int], ...] = field(init=False, repr=False)

    def __post_init__(self) -> None:
        # Each frame recomposes only the driven nodes, all at once: the others' local
        # transforms and the driven nodes' undriven properties are read here, once.
        rest = np.stack([node_matrix(n, f"nodes[{i}]", self.path) for i, n in enumerate(self.nodes)])
        moved = sorted({c.node for c in self.channels if c.path != "weights"})
        trs = [node_trs(self.nodes[n], f"nodes[{n}]", self.path) for n in moved]
        slot = {n: k for k, n in enumerate(moved)}
        which = {"translation": 0, "rotation": 1, "scale": 2}
        object.__setattr__(self, "_rest_local", rest)
        object.__setattr__(self, "_moved", np.array(moved, dtype=np.int64))
        object.__setattr__(
            self, "_trs", tuple(np.array([x[k] for x in trs]).reshape(len(moved), w) for k, w in enumerate((3, 4, 3)))
        )
        object.__setattr__(
            self, "_slots", tuple((c, which[c.path], slot[c.node]) for c in self.channels if c.path != "weights")
        )

    @property
    def duration(self) -> float:
        """The last key time over the clip's channels (0 for a clip that drives nothing)."""
        return max((c.duration for c in self.channels), default=0.0)

    def _time(self, t: float) -> float:
        t = float(t)
        if not math.isfinite(t):
            raise InputError(f"{self.path}: clip {self.name!r}: time must be a finite number of seconds, got {t}")
        return t

    def sample(self, t: float) -> dict[int, dict[str, list[float]]]:
        """The values the clip gives its nodes at time ``t``: ``{node: {path: value}}``.

        Parameters
        ----------
        t : float
            Seconds.

        Returns
        -------
        dict
            For each driven node, its driven properties as lists of floats (glTF JSON values).
        """
        t = self._time(t)
        out: dict[int, dict[str, list[float]]] = {}
        for c in self.channels:
            out.setdefault(c.node, {})[c.path] = [float(x) for x in c.at(t)]
        return out

    def local_matrices(self, t: float) -> np.ndarray:
        """(N, 4, 4) every node's local transform at time ``t``."""
        t = self._time(t)
        out = self._rest_local.copy()
        if len(self._moved):
            trs = [a.copy() for a in self._trs]
            for channel, k, row in self._slots:
                trs[k][row] = channel.at(t)
            out[self._moved] = trs_matrices(*trs)
        return out

    def world_matrices(self, t: float) -> np.ndarray:
        """(N, 4, 4) every node's world transform at time ``t``."""
        local = self.local_matrices(t)
        world = np.empty_like(local)
        done = np.zeros(len(local), dtype=bool)
        for n in range(len(local)):
            up = []
            j = n
            while j != -1 and not done[j]:  # the forest is checked: this ends
                up.append(j)
                j = int(self.parents[j])
            above = np.eye(4) if j == -1 else world[j]
            for k in reversed(up):
                above = above @ local[k]
                world[k], done[k] = above, True
        return world

    def pose(self, skeleton: Skeleton, t: float) -> np.ndarray:
        """(J, 4, 4) world transforms of the skeleton's joints at time ``t``.

        Parameters
        ----------
        skeleton : Skeleton
            The skeleton of the character loaded from the clip's document.
        t : float
            Seconds.

        Returns
        -------
        numpy.ndarray
            (J, 4, 4), in the skeleton's joint order.
        """
        if len(skeleton) != len(self.joint_nodes):
            have = len(self.joint_nodes)
            raise InputError(f"{self.path}: clip {self.name!r} poses {have} joints, the skeleton has {len(skeleton)}")
        return self.world_matrices(t)[self.joint_nodes]


def _array(x: Any, where: str, path: str) -> list:
    if not isinstance(x, list):
        raise GLTFError(f"{where} must be an array, got {type(x).__name__}", path)
    return x


def _object(x: Any, where: str, path: str) -> dict:
    if not isinstance(x, dict):
        raise GLTFError(f"{where} must be an object, got {'null' if x is None else type(x).__name__}", path)
    return x


def _read(doc: Document, index: Any, where: str) -> np.ndarray:
    """The accessor as float64; the accessor reader's errors say which field referred to it."""
    try:
        return np.asarray(doc.accessor(index, where), dtype=np.float64)
    except GLTFError as exc:
        said = str(exc).removeprefix(f"{exc.path}: ") if exc.path else str(exc)
        if said.startswith(where):
            raise
        raise GLTFError(f"{where}: {said}", doc.path) from None


def _accessor_kind(doc: Document, index: Any, where: str) -> tuple[Any, Any, bool]:
    acc = doc.item("accessors", index, where)
    return acc.get("type"), acc.get("componentType"), bool(acc.get("normalized", False))


def _times(doc: Document, smp: dict, where: str) -> np.ndarray:
    w = f"{where}.input"
    if "input" not in smp:
        raise GLTFError(f"{w} is missing", doc.path)
    kind, ctype, _ = _accessor_kind(doc, smp["input"], w)
    if kind != "SCALAR" or ctype != _FLOAT:
        raise GLTFError(f"{w} must be a float SCALAR accessor, got {kind} of componentType {ctype}", doc.path)
    times = _read(doc, smp["input"], w).reshape(-1)
    if not np.all(np.isfinite(times)):
        raise GLTFError(f"{w} holds non-finite times", doc.path)
    if times[0] < 0:
        raise GLTFError(f"{w} starts at a negative time ({times[0]:g} s)", doc.path)
    if len(times) > 1 and np.any(np.diff(times) <= 0):
        k = int(np.argmax(np.diff(times) <= 0)) + 1
        raise GLTFError(
            f"{w} times must be strictly increasing (key {k} at {times[k]:g} s after {times[k - 1]:g} s)", doc.path
        )
    return times


def _targets_of(doc: Document, node: dict, where: str) -> int:
    """How many morph targets the node's mesh has (what a weights channel drives)."""
    if "mesh" not in node:
        raise GLTFError(f"{where} drives the weights of a node without a mesh", doc.path)
    prims = doc.item("meshes", node["mesh"], where).get("primitives")
    first = prims[0] if isinstance(prims, list) and prims and isinstance(prims[0], dict) else {}
    targets = first.get("targets")
    if not isinstance(targets, list) or not targets:
        raise GLTFError(f"{where} drives the weights of meshes[{node['mesh']}], which has no morph targets", doc.path)
    return len(targets)


def _values(doc: Document, smp: dict, where: str, path: str, n_keys: int, width: int, interp: str) -> np.ndarray:
    w = f"{where}.output"
    if "output" not in smp:
        raise GLTFError(f"{w} is missing", doc.path)
    kind, ctype, normalized = _accessor_kind(doc, smp["output"], w)
    float_ok = ctype == _FLOAT or (path in ("rotation", "weights") and normalized and ctype in _NORMALIZED)
    if kind != _TYPES[path] or not float_ok:
        raise GLTFError(
            f"{w} must be a {_TYPES[path]} float accessor for {path}, got {kind} of componentType {ctype}", doc.path
        )
    values = _read(doc, smp["output"], w)
    per_key = 3 if interp == "CUBICSPLINE" else 1
    want = n_keys * per_key * (width if path == "weights" else 1)
    if len(values) != want:
        what = f"{n_keys} keys" + (" × 3 (CUBICSPLINE)" if per_key == 3 else "")
        what += f" × {width} morph targets" if path == "weights" else ""
        raise GLTFError(f"{w} has {len(values)} values but the input's {what} need {want}", doc.path)
    if not np.all(np.isfinite(values)):
        raise GLTFError(f"{w} holds non-finite values", doc.path)
    n = width if path == "weights" else PATHS[path]
    values = values.reshape(n_keys, 3, n) if per_key == 3 else values.reshape(n_keys, n)
    if path == "rotation":
        keys = values[:, 1] if per_key == 3 else values
        zero = np.linalg.norm(keys, axis=-1) <= 1e-12
        if zero.any():
            raise GLTFError(f"{w} key {int(np.argmax(zero))} is a zero quaternion (no rotation)", doc.path)
    return values


def _clip(doc: Document, a: int, parents: np.ndarray, joints: np.ndarray) -> Clip:
    where = f"animations[{a}]"
    anim = doc.item("animations", a, where)
    samplers = _array(anim.get("samplers", []), f"{where}.samplers", doc.path)
    channels = _array(anim.get("channels", []), f"{where}.channels", doc.path)
    nodes = doc.items("nodes")
    times: dict[int, np.ndarray] = {}
    for k, raw in enumerate(samplers):
        sw = f"{where}.samplers[{k}]"
        smp = _object(raw, sw, doc.path)
        interp = smp.get("interpolation", "LINEAR")
        if interp not in INTERPOLATIONS:
            raise GLTFError(f"{sw}.interpolation {interp!r} is not one of {', '.join(INTERPOLATIONS)}", doc.path)
        times[k] = _times(doc, smp, sw)
    out: list[Channel] = []
    driven: dict[tuple[int, str], int] = {}
    for ci, ch in enumerate(channels):
        cw = f"{where}.channels[{ci}]"
        ch = _object(ch, cw, doc.path)
        target = _object(ch.get("target"), f"{cw}.target", doc.path)
        si: Any = ch.get("sampler")
        if isinstance(si, bool) or not isinstance(si, int) or not 0 <= si < len(samplers):
            raise GLTFError(f"{cw}.sampler {si!r} is not one of the animation's {len(samplers)} samplers", doc.path)
        if "node" not in target:
            continue  # an extension's channel (KHR_animation_pointer): no node property moves
        node_i, path = target["node"], target.get("path")
        node = doc.item("nodes", node_i, f"{cw}.target.node")
        if path not in PATHS:
            raise GLTFError(f"{cw}.target.path {path!r} is not one of {', '.join(PATHS)}", doc.path)
        if path != "weights" and "matrix" in node:
            raise GLTFError(
                f"{cw}.target.node: nodes[{node_i}] is given by a matrix; an animated node must use "
                "translation/rotation/scale",
                doc.path,
            )
        if (node_i, path) in driven:
            raise GLTFError(
                f"{cw}.target drives nodes[{node_i}].{path}, which channels[{driven[node_i, path]}] already drives",
                doc.path,
            )
        driven[node_i, path] = ci
        width = _targets_of(doc, node, f"{cw}.target") if path == "weights" else PATHS[path]
        smp = samplers[si]
        interp = smp.get("interpolation", "LINEAR")
        values = _values(doc, smp, f"{where}.samplers[{si}]", path, len(times[si]), width, interp)
        out.append(Channel(int(node_i), path, times[si], values, interp))
    name = anim.get("name")
    return Clip(
        name if isinstance(name, str) and name else f"animation_{a}",
        a,
        tuple(out),
        doc.path,
        tuple(nodes),
        parents,
        joints,
    )


def clips(doc: Document) -> tuple[Clip, ...]:
    """Every animation of the document as a validated :class:`Clip`, in file order.

    Parameters
    ----------
    doc : Document
        A parsed glTF file (:func:`rigkit.gltf.container.read_document`).

    Returns
    -------
    tuple of Clip
        Empty when the file has no animation. An unnamed animation is called
        ``animation_<index>``.

    Raises
    ------
    GLTFError
        One line naming the file and the field at fault (see the module's list).

    Examples
    --------
    >>> from pathlib import Path
    >>> doc = Document({"asset": {"version": "2.0"}, "nodes": [{}],
    ...                 "animations": [{"samplers": {}, "channels": []}]}, [], "bad.gltf", Path("."), 0)
    >>> clips(doc)
    Traceback (most recent call last):
    ...
    rigkit.errors.GLTFError: bad.gltf: animations[0].samplers must be an array, got dict
    """
    anims = doc.items("animations")
    if not anims:
        return ()
    parents, joints = node_hierarchy(doc)
    return tuple(_clip(doc, a, parents, joints) for a in range(len(anims)))


def clip_named(all_clips: tuple[Clip, ...], name: str | int, path: str) -> Clip:
    """The clip called ``name`` (or at index ``name``), or an InputError listing the clips.

    Examples
    --------
    >>> clip_named((), "Walk", "fox.glb")
    Traceback (most recent call last):
    ...
    rigkit.errors.InputError: fox.glb: no animation clip 'Walk' (the file has none)
    """
    if isinstance(name, int) and not isinstance(name, bool) and 0 <= name < len(all_clips):
        return all_clips[name]
    for c in all_clips:
        if c.name == name:
            return c
    have = ", ".join(repr(c.name) for c in all_clips) or "none"
    raise InputError(f"{path}: no animation clip {name!r} (the file has {have})")


__all__ = ["INTERPOLATIONS", "PATHS", "Channel", "Clip", "clip_named", "clips", "sample"]
