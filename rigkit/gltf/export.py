"""Write characters and baked animation as glTF 2.0 (``.glb`` or ``.gltf`` + ``.bin``).

- :func:`save_character`: the rest pose, skinned when the character has a skeleton.
- :func:`export_animation`: frames of a deformed character in one of three encodings:

  ``morph``  one morph target per frame (POSITION and NORMAL deltas from the rest pose);
             the weights are one-hot at each frame time, so every frame plays exactly.
  ``pca``    K targets from a truncated SVD of the frame displacements, K the smallest
             meeting the error bound (default: max vertex error ≤ 1e-4 of the bounding-box
             diagonal), at most 8 (what every conformant viewer morphs at once).
  ``skin``   the deformer's motors as joints animated by translation/rotation channels,
             its weights truncated to the 4 largest per vertex (linear blend skinning
             approximates the log-space blend; the error is measured and reported).

Morph weights always stay in [0, 1] (Blender clamps shape keys to their first key's
range), with keyframes at the frame times. Materials, textures and UVs are kept.
"""

from __future__ import annotations

import itertools
import os
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from rigkit import lazy
from rigkit.errors import ExportError
from rigkit.gltf.accessors import BufferBuilder, quantize_weights
from rigkit.gltf.container import write_gltf
from rigkit.gltf.encodings import (
    MAX_INFLUENCES,
    MorphEncoding,
    MovedRows,
    SkinFrames,
    all_finite,
    as_float32,
    check_frames,
    encode_morph,
    encode_pca,
    encode_skin,
    motion_matrices,
    skin_frames,
)
from rigkit.gltf.load import Source
from rigkit.gltf.rewrite import export_on_source
from rigkit.gltf.skinning import compact_influences
from rigkit.jit import serial_blas
from rigkit.model import Character, unit_normals

if TYPE_CHECKING:
    from scipy.spatial.transform import Rotation
else:  # imported at first use: a start-up from the cache calls none of it (rigkit.lazy)
    Rotation = lazy.attribute("scipy.spatial.transform", "Rotation")

ARRAY_BUFFER, ELEMENT_ARRAY_BUFFER = 34962, 34963
LINEAR, REPEAT = 9729, 10497
ENCODINGS = ("morph", "pca", "skin", "skin+morph")


@dataclass(frozen=True)
class ExportReport:
    """What :func:`export_animation` wrote and how close it is to the exact frames.

    ``max_error`` is the largest vertex distance (scene units) between the exact frames
    and what a conformant viewer shows at the frame times, computed from the stored
    (float32 / quantized) values; ``relative_error`` divides it by the rest bounding-box
    diagonal.

    Examples
    --------
    >>> r = ExportReport("take.glb", "pca", 1024, 10, 2e-3, 1e-4, targets=3)
    >>> r.targets, r.joints, r.notes
    (3, 0, ())
    """

    path: str
    encoding: str
    bytes: int
    frames: int
    max_error: float
    relative_error: float
    targets: int = 0
    joints: int = 0
    notes: tuple[str, ...] = field(default=())


# --- shared geometry ---------------------------------------------------------------------


def _raw(a: np.ndarray) -> memoryview:
    """The bytes of a C-contiguous array as a flat byte view (written without a copy)."""
    return np.ascontiguousarray(a).reshape(-1).view(np.uint8).data


def _unit32(n: np.ndarray) -> np.ndarray:
    """float32 unit vectors (renormalized after rounding, for the validator's unit check)."""
    n = np.asarray(n, dtype=np.float64)
    norm = np.linalg.norm(n, axis=-1, keepdims=True)
    n = np.where(norm > 1e-12, n / np.where(norm > 1e-12, norm, 1.0), (0.0, 1.0, 0.0))
    return as_float32(n)


class _Scene:
    """Builds one glTF document around a character's mesh."""

    def __init__(self, character: Character):
        self.c = character
        self.buf = BufferBuilder()
        self.gltf: dict[str, Any] = {}
        self.notes: list[str] = []
        self.prims = [p for p in character.primitives if p.face_stop > p.face_start]
        if not self.prims:
            raise ExportError("the character has no faces to export")
        self._materials()

    def add(self, kind: str, item: dict) -> int:
        """Append ``item`` to the top-level array ``kind``; its index."""
        items = self.gltf.setdefault(kind, [])
        items.append(item)
        return len(items) - 1

    def _materials(self) -> None:
        has_uv = self.c.uvs is not None
        for m in self.c.materials:
            pbr = {
                "baseColorFactor": [float(x) for x in m.base_color_factor],
                "metallicFactor": float(m.metallic_factor),
                "roughnessFactor": float(m.roughness_factor),
            }
            if m.base_color_texture is not None and has_uv:
                if "samplers" not in self.gltf:
                    self.add("samplers", {"magFilter": LINEAR, "minFilter": 9987, "wrapS": REPEAT, "wrapT": REPEAT})
                # the image's bytes exactly as they came (a JPEG stays a JPEG)
                view = self.buf.add_view(m.base_color_texture)
                image = self.add("images", {"bufferView": view, "mimeType": m.texture_mime})
                pbr["baseColorTexture"] = {"index": self.add("textures", {"sampler": 0, "source": image})}
            elif m.base_color_texture is not None:
                self.notes.append(f"material {m.name!r}: texture dropped (the character has no UVs)")
            mat = {
                "name": m.name,
                "pbrMetallicRoughness": pbr,
                "doubleSided": bool(m.double_sided),
                "alphaMode": m.alpha_mode,
            }
            if m.alpha_mode == "MASK":
                mat["alphaCutoff"] = float(m.alpha_cutoff)
            self.add("materials", mat)

    def attribute(
        self, values: np.ndarray, *, minmax: bool = False, normalized: bool = False, target: int | None = ARRAY_BUFFER
    ) -> list[int]:
        """One bufferView for all vertices, one accessor per exported primitive (its slice)."""
        values = np.ascontiguousarray(values)
        esize = values.itemsize * int(np.prod(values.shape[1:]))
        starts = np.cumsum([0] + [p.vertex_stop - p.vertex_start for p in self.prims])
        if starts[-1] == len(values) and self.prims[0].vertex_start == 0:
            rows = values  # every vertex, in order: no copy
        else:
            rows = np.concatenate([values[p.vertex_slice] for p in self.prims])
        view = self.buf.add_view(_raw(rows), target=target, stride=esize)
        return [
            self.buf.add_accessor(
                rows[a:b], view=view, byte_offset=int(a) * esize, normalized=normalized, minmax=minmax
            )
            for a, b in itertools.pairwise(starts)
        ]

    def mesh(self, positions: np.ndarray, normals: np.ndarray | None, *, skin: tuple | None = None) -> dict:
        c = self.c
        if normals is None:  # Character's validation always fills normals in
            raise ExportError("the character has no normals")
        pos = self.attribute(as_float32(positions), minmax=True)
        nrm = self.attribute(_unit32(normals))
        uv = self.attribute(as_float32(c.uvs)) if c.uvs is not None else None
        if skin is not None:
            joints, weights = skin
            wq = quantize_weights(weights, np.uint16)
            joints = np.where(wq > 0, joints, 0)  # the validator wants joint 0 on unused slots
            jt = np.uint8 if joints.max(initial=0) < 256 else np.uint16
            jacc = self.attribute(joints.astype(jt))
            wacc = self.attribute(wq, normalized=True)
        faces = np.concatenate([c.faces[p.face_slice] - p.vertex_start for p in self.prims])
        big = max(p.vertex_stop - p.vertex_start for p in self.prims) > 65535
        idx = faces.astype(np.uint32 if big else np.uint16).ravel()
        iview = self.buf.add_view(idx.tobytes(), target=ELEMENT_ARRAY_BUFFER)
        prims, off = [], 0
        for i, p in enumerate(self.prims):
            n = 3 * (p.face_stop - p.face_start)
            a = {"POSITION": pos[i], "NORMAL": nrm[i]}
            if uv is not None:
                a["TEXCOORD_0"] = uv[i]
            if skin is not None:
                a["JOINTS_0"], a["WEIGHTS_0"] = jacc[i], wacc[i]
            ia = self.buf.add_accessor(idx[off : off + n], view=iview, byte_offset=off * idx.itemsize)
            prim = {"attributes": a, "indices": ia}
            if p.material is not None:
                prim["material"] = p.material
            prims.append(prim)
            off += n
        mesh = {"name": c.name, "primitives": prims}
        self.add("meshes", mesh)
        return mesh

    def targets(
        self,
        mesh: dict,
        dpos: np.ndarray | None,
        dnrm: np.ndarray | None,
        names: tuple[str, ...],
        moved: MovedRows | None = None,
    ) -> None:
        """Morph targets: (K, V, 3) float32 position and normal deltas, or their moved rows, for every primitive.

        A target that moves few vertices is stored sparse (glTF §3.6.2.3: zeros plus a
        substitution of the moved rows, 4 index bytes + 24 value bytes per moved vertex
        instead of 24 per vertex); one that moves none needs no data at all. ``moved``
        (:class:`~rigkit.gltf.encodings.MovedRows`) gives the moved rows packed, in place of
        ``dpos`` and ``dnrm`` (None) or beside them.
        """
        per_prim: list[list[dict]] = [[] for _ in self.prims]
        V = len(self.c.vertices)
        for k in range(len(names)):
            if moved is None:
                assert dpos is not None and dnrm is not None, "targets: the deltas or their moved rows"
                dp, dn = dpos[k], dnrm[k]
                rows = np.flatnonzero(np.any(dp != 0, axis=1) | np.any(dn != 0, axis=1))
                few = 28 * len(rows) < 24 * V
                if few:
                    dp, dn = dp[rows], dn[rows]
            else:
                rows = moved.rows[moved.starts[k] : moved.starts[k + 1]]
                few = 28 * len(rows) < 24 * V
                dp, dn = moved.values(k) if few else moved.dense(k, V)
            if few:
                pa, na = self._sparse_pair(dp, dn, rows)
            else:
                pa = self.attribute(dp, minmax=True)
                na = self.attribute(dn)
            for i in range(len(self.prims)):
                per_prim[i].append({"POSITION": pa[i], "NORMAL": na[i]})
        for prim, t in zip(mesh["primitives"], per_prim, strict=True):
            prim["targets"] = t
        mesh["extras"] = {"targetNames": list(names)}

    def _sparse_pair(self, dp: np.ndarray, dn: np.ndarray, moved: np.ndarray) -> tuple[list[int], list[int]]:
        """Sparse accessors of the moved rows ``moved`` (ascending) with their deltas ``dp``, ``dn`` (R, 3)."""
        lo = np.searchsorted(moved, [p.vertex_start for p in self.prims])
        hi = np.searchsorted(moved, [p.vertex_stop for p in self.prims])
        # the moved rows of the exported primitives, packed one primitive after the other: in
        # place when the primitives follow one another (a slice, no copy), else gathered
        if np.array_equal(lo[1:], hi[:-1]):
            take: slice | np.ndarray = slice(int(lo[0]), int(hi[-1]))
        else:
            take = np.concatenate([np.arange(a, b) for a, b in zip(lo, hi, strict=True)])
        sel = moved[take]
        offsets = np.cumsum([0] + [b - a for a, b in zip(lo, hi, strict=True)])
        if len(sel):
            local = np.concatenate(
                [moved[a:b] - p.vertex_start for p, a, b in zip(self.prims, lo, hi, strict=True)]
            ).astype(np.uint32)
            iv = self.buf.add_view(_raw(local))
            values = dp[take], dn[take]
            pv = self.buf.add_view(_raw(values[0]))
            nv = self.buf.add_view(_raw(values[1]))
        pa, na = [], []
        for p, a, b in zip(self.prims, offsets[:-1], offsets[1:], strict=True):
            n = p.vertex_stop - p.vertex_start
            if b == a:  # nothing moves in this primitive: an accessor without data is all zeros
                pa.append(self.buf.add_accessor(np.zeros((1, 3), np.float32), count=n, minmax=True, sparse={}))
                na.append(self.buf.add_accessor(np.zeros((1, 3), np.float32), count=n, sparse={}))
                continue
            ind = {"bufferView": iv, "byteOffset": int(a) * 4, "componentType": 5125}
            for out, view, d in ((pa, pv, values[0]), (na, nv, values[1])):
                sp = {"count": int(b - a), "indices": ind, "values": {"bufferView": view, "byteOffset": int(a) * 12}}
                out.append(self.buf.add_accessor(d[a:b], count=n, minmax=out is pa, sparse=sp))
        return pa, na

    def node(self, **kw: Any) -> int:
        return self.add("nodes", kw)

    def finish(self, roots: list[int]) -> None:
        self.gltf["scenes"] = [{"nodes": roots}]
        self.gltf["scene"] = 0

    def write(self, path: str | os.PathLike) -> int:
        return write_gltf(path, self.gltf, self.buf)


def _trs(m: np.ndarray) -> dict:
    """Node TRS of an affine 4×4 (rotation/scale/translation; shear is not representable)."""
    lin = m[:3, :3]
    scale = np.linalg.norm(lin, axis=0)
    if np.any(scale < 1e-12):
        raise ExportError("a joint transform is singular")
    r = lin / scale
    if np.linalg.det(r) < 0:
        scale[0], r[:, 0] = -scale[0], -r[:, 0]
    q = Rotation.from_matrix(r).as_quat()
    out = {}
    if not np.allclose(m[:3, 3], 0, atol=0):
        out["translation"] = [float(x) for x in m[:3, 3]]
    if not np.allclose(q, (0, 0, 0, 1), atol=1e-12):
        out["rotation"] = [float(x) for x in q / np.linalg.norm(q)]
    if not np.allclose(scale, 1, atol=1e-9):
        out["scale"] = [float(x) for x in scale]
    return out


def _ibm(matrices: np.ndarray) -> np.ndarray:
    inv = np.linalg.inv(matrices)
    inv[:, 3, :] = (0.0, 0.0, 0.0, 1.0)  # exactly affine, as the validator requires
    return as_float32(inv)


def _skinned_primitives(c: Character) -> list[bool]:
    """Per primitive: skinned (some vertex weighted) or static (no vertex weighted)."""
    if c.weights is None:  # no skin: every primitive is static
        return [False] * len(c.primitives)
    w = c.weights.sum(axis=1) > 0
    return [bool(w[p.vertex_slice].any()) for p in c.primitives]


# --- save_character ---------------------------------------------------------------------


def save_character(path: str | os.PathLike, character: Character) -> int:
    """Write ``character``'s rest pose as ``.glb`` or ``.gltf`` (+ ``.bin``); returns the bytes written.

    With a skeleton the file holds a skin: joint nodes with the skeleton's local rest
    transforms, inverse bind matrices ``inv(rest_world)`` (the vertices are stored in
    world rest space) and the 4 largest influences per vertex, renormalized and stored
    as normalized unsigned shorts summing exactly to one. Textures are stored byte for
    byte as the material holds them (a JPEG stays a JPEG).

    Parameters
    ----------
    path : str or os.PathLike
        The output file (written atomically; see :func:`rigkit.gltf.container.write_gltf`).
    character : Character
        What to write.

    Returns
    -------
    int
        Bytes written.

    Raises
    ------
    ExportError
        For an empty character or a bad output path; nothing is written.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> tetra = Character(vertices=np.eye(4)[:, :3], faces=np.array([[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]]))
    >>> out = pathlib.Path(tempfile.mkdtemp()) / "tetra.glb"
    >>> save_character(out, tetra) > 0, out.read_bytes()[:4]
    (True, b'glTF')
    """
    c = _check_character(character)
    if c.skeleton is None:
        sc = _Scene(c)
        sc.mesh(c.vertices, c.normals)
        sc.finish([sc.node(mesh=0, name=c.name)])
        return sc.write(path)
    if c.joints is None or c.weights is None:  # Character's validation: a skeleton comes with a skin
        raise ExportError("the character has a skeleton but no joints and weights")
    skinned = _skinned_primitives(c)
    joints, weights = compact_influences(c.joints, c.weights, MAX_INFLUENCES)
    sk = c.skeleton
    # A skinned primitive's unweighted vertices ride rigidly on the first root joint (the
    # validator requires every skinned vertex's weights to sum to one).
    loose = weights.sum(axis=1) == 0
    joints[loose, 0], weights[loose, 0] = sk.roots()[0], 1.0
    sc = _Scene(c)
    roots = []
    # Entirely static primitives go to unskinned mesh nodes; one node per run of equal kind
    # keeps the primitives' order (the loader reads nodes in scene order).
    runs: list[tuple[bool, list]] = []
    for p, s in zip(c.primitives, skinned, strict=True):
        if p.face_stop == p.face_start:
            continue
        if runs and runs[-1][0] == s:
            runs[-1][1].append(p)
        else:
            runs.append((s, [p]))
    for k, (is_skinned, prims) in enumerate(runs):
        sc.prims = prims
        name = c.name if k == 0 else f"{c.name}.{k}"
        if is_skinned:
            sc.mesh(c.vertices, c.normals, skin=(joints, weights))
            roots.append(sc.node(mesh=len(sc.gltf["meshes"]) - 1, skin=0, name=name))
        else:
            sc.mesh(c.vertices, c.normals)
            roots.append(sc.node(mesh=len(sc.gltf["meshes"]) - 1, name=name))
    local = sk.local_rest()
    base = len(sc.gltf["nodes"])
    for j, name in enumerate(sk.names):
        sc.node(name=name, **_trs(local[j]))
    for j, p in enumerate(sk.parents):
        if p >= 0:
            sc.gltf["nodes"][base + p].setdefault("children", []).append(base + j)
    jroots = [base + j for j in sk.roots()]
    if len(jroots) > 1:  # skins need a common root
        jroots = [sc.node(name="skeleton", children=jroots)]
    ibm = sc.buf.add_accessor(_ibm(sk.rest_world))
    sc.add("skins", {"joints": list(range(base, base + len(sk))), "inverseBindMatrices": ibm, "name": "skeleton"})
    sc.finish(roots + jroots)
    return sc.write(path)


def _check_character(character: object) -> Character:
    if not isinstance(character, Character):
        raise ExportError(f"expected a rigkit.gltf.Character, got {type(character).__name__}")
    if character.n_vertices == 0 or character.n_faces == 0:
        raise ExportError("the character has no geometry")
    return character


# --- export_animation -------------------------------------------------------------------


@serial_blas()  # the compressions' products: see rigkit.jit
def export_animation(
    path: str | os.PathLike,
    character: Character,
    times: Any,
    positions: Any,
    normals: Any = None,
    *,
    encoding: str = "morph",
    name: str = "rigkit",
    skin: SkinFrames | tuple | None = None,
    tolerance: float = 1e-4,
    max_targets: int = 8,
    skeleton: Any = None,
    compress: bool = False,
    quantize: bool = False,
) -> ExportReport:
    """Write baked frames of ``character`` as an animated glTF file.

    times (F,) strictly increasing seconds (≥ 0); positions (F, V, 3) the exact deformed
    vertices; normals (F, V, 3) or None (computed from the faces). ``encoding`` is
    ``"morph"``, ``"pca"`` (``tolerance`` = allowed max vertex error relative to the
    bounding-box diagonal, ``max_targets`` = largest K) or ``"skin"`` (``skin`` = a
    :class:`SkinFrames`, ``(Motor (F, J), weights (V, J))``, ``(Motor, weights, rest Motor (J,))``
    or ``((quaternions (F, J, 4) xyzw, translations (F, J, 3)), weights)``; the motors are
    relative to the rest pose unless rest motors are given). Nothing is written when
    anything is refused (:class:`~rigkit.errors.ExportError`). The encodings themselves
    are in :mod:`rigkit.gltf.encodings`.

    A character loaded from a file (``character.source``) is exported onto its own document
    (:mod:`rigkit.gltf.rewrite`): everything the file had is kept and the take is added as
    the animation ``name``. There ``skin`` animates the file's own joints from ``skeleton``
    ((F, J, 4, 4) posed world transforms of the character's skeleton), ``skin+morph`` adds
    morph-target correctives that make it exact (``compress=True``: compressed within
    ``tolerance``), and ``morph``/``pca`` are those correctives against the rest pose.
    ``quantize=True`` stores the morph position deltas as int16 in units of each target's
    largest delta over 32767 (``KHR_mesh_quantization``; the weights carry the scale, so
    they stay in [0, 1]); the reported error includes the rounding.

    Returns
    -------
    ExportReport
        The file, its size and the max vertex error of what a viewer shows at the frames.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> tetra = Character(vertices=np.eye(4)[:, :3], faces=np.array([[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]]))
    >>> out = pathlib.Path(tempfile.mkdtemp()) / "tetra.glb"
    >>> times = [0.0, 0.5, 1.0]
    >>> frames = [tetra.vertices + [0.0, 0.0, z] for z in times]
    >>> report = export_animation(out, tetra, times, frames, encoding="pca")
    >>> report.targets, report.max_error < 1e-6
    (1, True)
    """
    c = _check_character(character)
    if encoding not in ENCODINGS:
        raise ExportError(f"unknown encoding {encoding!r} (choose from {', '.join(ENCODINGS)})", path)
    t, pos = check_frames(c, times, positions, path)
    if normals is None:
        nrm = unit_normals(pos, c.faces)
    else:
        nrm = np.asarray(normals, dtype=np.float64)
        if nrm.shape != pos.shape or not all_finite(nrm):
            raise ExportError(f"normals must be finite with shape {pos.shape}, got {nrm.shape}", path)
    if _on_source(c, encoding, skeleton, skin):
        return _export_on_source(
            path, c, t, pos, nrm, encoding, name, skeleton, tolerance, max_targets, compress, quantize
        )
    if encoding == "skin+morph":
        raise ExportError("the skin+morph encoding needs a character loaded from a file, with a skeleton", path)
    if quantize:
        raise ExportError("--quantize needs a character loaded from a file (its morph targets are rewritten)", path)
    if encoding == "skin":
        if skin is None:
            raise ExportError("the skin encoding needs skin=SkinFrames(...) or (motors, weights)", path)
        return _export_skin(path, c, t, pos, skin_frames(skin, len(t), c.n_vertices, path), name)
    if encoding == "morph":
        enc = encode_morph(c, pos, nrm)
    else:
        enc = encode_pca(c, pos, nrm, tolerance=tolerance, max_targets=max_targets)
    return _export_morph(path, c, t, enc, encoding, name)


def _on_source(c: Character, encoding: str, skeleton: Any, skin: Any) -> bool:
    """Whether the export rewrites the character's own file (see :mod:`rigkit.gltf.rewrite`).

    It does for every character loaded from a file, except a ``skin`` export given explicit
    joint motions (``skin=``) rather than the posed skeleton.
    """
    if not isinstance(c.source, Source):
        return False
    if encoding == "skin":
        return skeleton is not None and c.skeleton is not None and skin is None
    return True


def _export_on_source(
    path: str | os.PathLike,
    c: Character,
    t: np.ndarray,
    pos: np.ndarray,
    nrm: np.ndarray,
    encoding: str,
    name: str,
    skeleton: Any,
    tolerance: float,
    max_targets: int,
    compress: bool,
    quantize: bool,
) -> ExportReport:
    sk = None if skeleton is None else np.asarray(skeleton, dtype=np.float64)
    if sk is not None and not np.all(np.isfinite(sk)):
        raise ExportError("the posed skeleton must be finite", path)
    enc, size, err, targets, joints, notes = export_on_source(
        path,
        c,
        t,
        pos,
        nrm,
        encoding=encoding,
        skeleton=sk,
        name=name,
        tolerance=tolerance,
        max_targets=max_targets,
        compress=compress,
        quantize=quantize,
    )
    label = enc + ("+pca" if compress and enc == "skin+morph" else "")
    return ExportReport(
        os.fspath(path),
        label,
        size,
        len(t),
        err,
        err / (c.diagonal or 1.0),
        targets=targets,
        joints=joints,
        notes=notes,
    )


def _export_morph(
    path: str | os.PathLike, c: Character, t: np.ndarray, enc: MorphEncoding, encoding: str, name: str
) -> ExportReport:
    sc = _Scene(c)
    mesh = sc.mesh(enc.base, enc.base_normals)
    sc.targets(mesh, enc.targets, enc.normal_targets, enc.names, enc.moved)
    mesh["weights"] = [float(x) for x in enc.weights[0]]
    node = sc.node(mesh=0, name=c.name)
    tin = sc.buf.add_accessor(as_float32(t), minmax=True)
    tout = sc.buf.add_accessor(np.ascontiguousarray(enc.weights).reshape(-1))
    sc.add(
        "animations",
        {
            "name": name,
            "samplers": [{"input": tin, "output": tout, "interpolation": "LINEAR"}],
            "channels": [{"sampler": 0, "target": {"node": node, "path": "weights"}}],
        },
    )
    sc.finish([node])
    size = sc.write(path)
    return ExportReport(
        os.fspath(path),
        encoding,
        size,
        len(t),
        enc.max_error,
        enc.max_error / (c.diagonal or 1.0),
        targets=len(enc.names),
        notes=tuple(sc.notes) + enc.notes,
    )


def _export_skin(
    path: str | os.PathLike, c: Character, t: np.ndarray, pos: np.ndarray, s: SkinFrames, name: str
) -> ExportReport:
    enc = encode_skin(c, pos, s)
    J = len(enc.names)
    sc = _Scene(c)
    sc.mesh(c.vertices, c.normals, skin=(enc.joints, enc.weights))
    mesh_node = sc.node(mesh=0, skin=0, name=c.name)
    base = len(sc.gltf["nodes"])
    rest_m = motion_matrices(enc.rest_quaternions, enc.rest_translations)
    for j in range(J):
        sc.node(name=enc.names[j], **_trs(rest_m[j]))
    root = sc.node(name="motors", children=list(range(base, base + J)))
    ibm = sc.buf.add_accessor(_ibm(rest_m))
    sc.add(
        "skins", {"joints": list(range(base, base + J)), "inverseBindMatrices": ibm, "skeleton": root, "name": "motors"}
    )
    tin = sc.buf.add_accessor(as_float32(t), minmax=True)
    samplers, channels = [], []
    for j in range(J):
        for prop, data in (("translation", enc.translations[:, j]), ("rotation", enc.quaternions[:, j])):
            out = sc.buf.add_accessor(np.ascontiguousarray(data))
            samplers.append({"input": tin, "output": out, "interpolation": "LINEAR"})
            channels.append({"sampler": len(samplers) - 1, "target": {"node": base + j, "path": prop}})
    sc.add("animations", {"name": name, "samplers": samplers, "channels": channels})
    sc.finish([mesh_node, root])
    size = sc.write(path)
    return ExportReport(
        os.fspath(path),
        "skin",
        size,
        len(t),
        enc.max_error,
        enc.max_error / (c.diagonal or 1.0),
        joints=J,
        notes=tuple(sc.notes) + enc.notes,
    )


__all__ = ["ExportReport", "SkinFrames", "export_animation", "save_character"]
