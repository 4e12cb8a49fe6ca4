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

import os
from dataclasses import dataclass, field

import numpy as np
import pygltflib
from scipy.linalg.blas import dsyrk
from scipy.spatial.transform import Rotation

from rigkit.errors import ExportError
from rigkit.gltf.accessors import BufferBuilder, quantize_weights
from rigkit.model import Character, unit_normals
from rigkit.gltf.container import write_gltf
from rigkit.gltf.skinning import compact_influences, skin_points

ARRAY_BUFFER, ELEMENT_ARRAY_BUFFER = 34962, 34963
LINEAR, REPEAT = 9729, 10497
MAX_INFLUENCES = 4
ENCODINGS = ("morph", "pca", "skin")


@dataclass(frozen=True)
class ExportReport:
    """What :func:`export_animation` wrote and how close it is to the exact frames.

    ``max_error`` is the largest vertex distance (scene units) between the exact frames
    and what a conformant viewer shows at the frame times, computed from the stored
    (float32 / quantized) values; ``relative_error`` divides it by the rest bounding-box
    diagonal.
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


@dataclass(frozen=True)
class SkinFrames:
    """Input of the ``skin`` encoding: per-frame joint motions and per-vertex weights.

    quaternions (F, J, 4) xyzw, translations (F, J, 3): each joint's rigid motion per frame
    (rotate, then translate). weights (V, J) non-negative. rest_quaternions /
    rest_translations (J, ...) : the joints' rest motions (identity when the frames hold
    motors relative to the rest pose, as rigkit's deformers use).
    """

    quaternions: np.ndarray
    translations: np.ndarray
    weights: np.ndarray
    rest_quaternions: np.ndarray | None = None
    rest_translations: np.ndarray | None = None
    names: tuple[str, ...] | None = None

    @classmethod
    def from_motors(cls, motors, weights, rest=None, names=None) -> SkinFrames:
        """From a :class:`rigkit.Motor` of shape (F, J), optional rest motors (J,)."""
        q, t = np.asarray(motors.as_quaternion()), np.asarray(motors.translation)
        rq = rt = None
        if rest is not None:
            rq, rt = np.asarray(rest.as_quaternion()), np.asarray(rest.translation)
        return cls(q, t, weights, rq, rt, None if names is None else tuple(names))


# --- shared geometry ---------------------------------------------------------------------

def _f32(a) -> np.ndarray:
    return np.ascontiguousarray(a, dtype=np.float32)


def _raw(a: np.ndarray) -> np.ndarray:
    """The bytes of a C-contiguous array as a flat uint8 view (written without a copy)."""
    return np.ascontiguousarray(a).reshape(-1).view(np.uint8)


def _unit32(n: np.ndarray) -> np.ndarray:
    """float32 unit vectors (renormalized after rounding, for the validator's unit check)."""
    n = np.asarray(n, dtype=np.float64)
    norm = np.linalg.norm(n, axis=-1, keepdims=True)
    n = np.where(norm > 1e-12, n / np.where(norm > 1e-12, norm, 1.0), (0.0, 1.0, 0.0))
    return _f32(n)


class _Scene:
    """Builds one glTF document around a character's mesh."""

    def __init__(self, character: Character):
        self.c = character
        self.buf = BufferBuilder()
        self.gltf = pygltflib.GLTF2()
        self.notes: list[str] = []
        self.prims = [p for p in character.primitives if p.face_stop > p.face_start]
        if not self.prims:
            raise ExportError("the character has no faces to export")
        self._materials()

    def _materials(self) -> None:
        g, has_uv = self.gltf, self.c.uvs is not None
        for m in self.c.materials:
            pbr = pygltflib.PbrMetallicRoughness(
                baseColorFactor=list(m.base_color_factor), metallicFactor=m.metallic_factor,
                roughnessFactor=m.roughness_factor)
            if m.base_color_texture is not None and has_uv:
                if not g.samplers:
                    g.samplers.append(pygltflib.Sampler(magFilter=LINEAR, minFilter=9987,
                                                        wrapS=REPEAT, wrapT=REPEAT))
                view = self.buf.add_view(m.base_color_texture)
                g.images.append(pygltflib.Image(bufferView=view, mimeType=m.texture_mime, uri=None))
                g.textures.append(pygltflib.Texture(sampler=0, source=len(g.images) - 1))
                pbr.baseColorTexture = pygltflib.TextureInfo(index=len(g.textures) - 1)
            elif m.base_color_texture is not None:
                self.notes.append(f"material {m.name!r}: texture dropped (the character has no UVs)")
            g.materials.append(pygltflib.Material(
                name=m.name, pbrMetallicRoughness=pbr, doubleSided=m.double_sided,
                alphaMode=m.alpha_mode, alphaCutoff=m.alpha_cutoff if m.alpha_mode == "MASK" else None,
                emissiveFactor=None))

    def attribute(self, values: np.ndarray, *, minmax: bool = False, normalized: bool = False,
                  target: int | None = ARRAY_BUFFER) -> list[int]:
        """One bufferView for all vertices, one accessor per exported primitive (its slice)."""
        values = np.ascontiguousarray(values)
        esize = values.itemsize * int(np.prod(values.shape[1:]))
        starts = np.cumsum([0] + [p.vertex_stop - p.vertex_start for p in self.prims])
        if starts[-1] == len(values) and self.prims[0].vertex_start == 0:
            rows = values  # every vertex, in order: no copy
        else:
            rows = np.concatenate([values[p.vertex_slice] for p in self.prims])
        view = self.buf.add_view(_raw(rows), target=target, stride=esize)
        return [self.buf.add_accessor(rows[a:b], view=view, byte_offset=int(a) * esize,
                                      normalized=normalized, minmax=minmax)
                for a, b in zip(starts[:-1], starts[1:])]

    def mesh(self, positions, normals, *, skin=None, n_targets: int = 0) -> pygltflib.Mesh:
        c = self.c
        pos = self.attribute(_f32(positions), minmax=True)
        nrm = self.attribute(_unit32(normals))
        uv = self.attribute(_f32(c.uvs)) if c.uvs is not None else None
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
            a = pygltflib.Attributes(POSITION=pos[i], NORMAL=nrm[i])
            if uv is not None:
                a.TEXCOORD_0 = uv[i]
            if skin is not None:
                a.JOINTS_0, a.WEIGHTS_0 = jacc[i], wacc[i]
            ia = self.buf.add_accessor(idx[off:off + n], view=iview, byte_offset=off * idx.itemsize)
            prims.append(pygltflib.Primitive(attributes=a, indices=ia, material=p.material))
            off += n
        mesh = pygltflib.Mesh(name=c.name, primitives=prims)
        self.gltf.meshes.append(mesh)
        return mesh

    def targets(self, mesh: pygltflib.Mesh, dpos: np.ndarray, dnrm: np.ndarray, names) -> None:
        """Morph targets (K, V, 3) float32 position and normal deltas for every primitive.

        A target that moves few vertices is stored sparse (glTF §3.6.2.3: zeros plus a
        substitution of the moved rows, 4 index bytes + 24 value bytes per moved vertex
        instead of 24 per vertex); one that moves none needs no data at all.
        """
        per_prim = [[] for _ in self.prims]
        for k in range(len(dpos)):
            moved = np.flatnonzero(np.any(dpos[k] != 0, axis=1) | np.any(dnrm[k] != 0, axis=1))
            if 28 * len(moved) < 24 * len(dpos[k]):
                pa, na = self._sparse_pair(dpos[k], dnrm[k], moved)
            else:
                pa = self.attribute(dpos[k], minmax=True)
                na = self.attribute(dnrm[k])
            for i in range(len(self.prims)):
                per_prim[i].append(pygltflib.Attributes(POSITION=pa[i], NORMAL=na[i]))
        for prim, t in zip(mesh.primitives, per_prim):
            prim.targets = t
        mesh.extras = {"targetNames": list(names)}

    def _sparse_pair(self, dp: np.ndarray, dn: np.ndarray, moved: np.ndarray) -> tuple[list[int], list[int]]:
        lo = np.searchsorted(moved, [p.vertex_start for p in self.prims])
        hi = np.searchsorted(moved, [p.vertex_stop for p in self.prims])
        # the moved rows of the exported primitives, packed one primitive after the other
        sel = np.concatenate([moved[a:b] for a, b in zip(lo, hi)])
        offsets = np.cumsum([0] + [b - a for a, b in zip(lo, hi)])
        if len(sel):
            local = np.concatenate([moved[a:b] - p.vertex_start
                                    for p, a, b in zip(self.prims, lo, hi)]).astype(np.uint32)
            iv = self.buf.add_view(_raw(local))
            pv = self.buf.add_view(_raw(dp[sel]))
            nv = self.buf.add_view(_raw(dn[sel]))
        pa, na = [], []
        for p, a, b in zip(self.prims, offsets[:-1], offsets[1:]):
            n = p.vertex_stop - p.vertex_start
            if b == a:  # nothing moves in this primitive: an accessor without data is all zeros
                pa.append(self.buf.add_accessor(np.zeros((1, 3), np.float32), count=n, minmax=True,
                                                sparse={}))
                na.append(self.buf.add_accessor(np.zeros((1, 3), np.float32), count=n, sparse={}))
                continue
            ind = {"bufferView": iv, "byteOffset": int(a) * 4, "componentType": 5125}
            for out, view, d in ((pa, pv, dp), (na, nv, dn)):
                sp = {"count": int(b - a), "indices": ind, "values": {"bufferView": view, "byteOffset": int(a) * 12}}
                out.append(self.buf.add_accessor(d[sel[a:b]], count=n, minmax=out is pa, sparse=sp))
        return pa, na

    def node(self, **kw) -> int:
        self.gltf.nodes.append(pygltflib.Node(**kw))
        return len(self.gltf.nodes) - 1

    def finish(self, roots: list[int]) -> None:
        self.gltf.scenes = [pygltflib.Scene(nodes=roots)]
        self.gltf.scene = 0

    def write(self, path) -> int:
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
    return _f32(inv)


def _skinned_primitives(c: Character) -> list[bool]:
    """Per primitive: skinned (some vertex weighted) or static (no vertex weighted)."""
    w = c.weights.sum(axis=1) > 0
    return [bool(w[p.vertex_slice].any()) for p in c.primitives]


# --- save_character ---------------------------------------------------------------------

def save_character(path: str | os.PathLike, character: Character) -> int:
    """Write ``character``'s rest pose as ``.glb`` or ``.gltf`` (+ ``.bin``); returns the bytes written.

    With a skeleton the file holds a skin: joint nodes with the skeleton's local rest
    transforms, inverse bind matrices ``inv(rest_world)`` (the vertices are stored in
    world rest space) and the 4 largest influences per vertex, renormalized and stored
    as normalized unsigned shorts summing exactly to one.
    """
    c = _check_character(character)
    if c.skeleton is None:
        sc = _Scene(c)
        sc.mesh(c.vertices, c.normals)
        sc.finish([sc.node(mesh=0, name=c.name)])
        return sc.write(path)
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
    for p, s in zip(c.primitives, skinned):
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
            roots.append(sc.node(mesh=len(sc.gltf.meshes) - 1, skin=0, name=name))
        else:
            sc.mesh(c.vertices, c.normals)
            roots.append(sc.node(mesh=len(sc.gltf.meshes) - 1, name=name))
    local = sk.local_rest()
    base = len(sc.gltf.nodes)
    for j, name in enumerate(sk.names):
        sc.node(name=name, **_trs(local[j]))
    for j, p in enumerate(sk.parents):
        if p >= 0:
            sc.gltf.nodes[base + p].children.append(base + j)
    jroots = [base + j for j in sk.roots()]
    if len(jroots) > 1:  # skins need a common root
        jroots = [sc.node(name="skeleton", children=jroots)]
    ibm = sc.buf.add_accessor(_ibm(sk.rest_world))
    sc.gltf.skins.append(pygltflib.Skin(joints=list(range(base, base + len(sk))), inverseBindMatrices=ibm,
                                        name="skeleton"))
    sc.finish(roots + jroots)
    return sc.write(path)


def _check_character(character) -> Character:
    if not isinstance(character, Character):
        raise ExportError(f"expected a rigkit.gltf.Character, got {type(character).__name__}")
    if character.n_vertices == 0 or character.n_faces == 0:
        raise ExportError("the character has no geometry")
    return character


# --- export_animation -------------------------------------------------------------------

def export_animation(path: str | os.PathLike, character: Character, times, positions, normals=None, *,
                     encoding: str = "morph", name: str = "rigkit", skin: SkinFrames | tuple | None = None,
                     tolerance: float = 1e-4, max_targets: int = 8) -> ExportReport:
    """Write baked frames of ``character`` as an animated glTF file.

    times (F,) strictly increasing seconds (≥ 0); positions (F, V, 3) the exact deformed
    vertices; normals (F, V, 3) or None (computed from the faces). ``encoding`` is
    ``"morph"``, ``"pca"`` (``tolerance`` = allowed max vertex error relative to the
    bounding-box diagonal, ``max_targets`` = largest K) or ``"skin"`` (``skin`` = a
    :class:`SkinFrames`, ``(Motor (F, J), weights (V, J))``, ``(Motor, weights, rest Motor (J,))``
    or ``((quaternions (F, J, 4) xyzw, translations (F, J, 3)), weights)``; the motors are
    relative to the rest pose unless rest motors are given). Nothing is written when
    anything is refused (:class:`~rigkit.errors.ExportError`).
    """
    c = _check_character(character)
    if encoding not in ENCODINGS:
        raise ExportError(f"unknown encoding {encoding!r} (choose from {', '.join(ENCODINGS)})", path)
    t, pos = _check_frames(c, times, positions, path)
    if normals is None:
        nrm = unit_normals(pos, c.faces)
    else:
        nrm = np.asarray(normals, dtype=np.float64)
        if nrm.shape != pos.shape or not np.all(np.isfinite(nrm)):
            raise ExportError(f"normals must be finite with shape {pos.shape}, got {nrm.shape}", path)
    if encoding == "skin":
        if skin is None:
            raise ExportError("the skin encoding needs skin=SkinFrames(...) or (motors, weights)", path)
        return _export_skin(path, c, t, pos, _skin_frames(skin, len(t), c.n_vertices, path), name)
    if encoding == "morph":
        # differences in float64, rounded once into the stored float32 (no float64 temporaries)
        dpos = np.subtract(pos, c.vertices, out=np.empty(pos.shape, np.float32), casting="same_kind")
        dnrm = np.subtract(nrm, c.normals, out=np.empty(pos.shape, np.float32), casting="same_kind")
        weights = np.eye(len(t))
        base, base_n = c.vertices, c.normals
        names = [f"frame{k}" for k in range(len(t))]
        notes = []
    else:
        base, base_n, dpos, dnrm, weights, notes = _pca(c, pos, nrm, tolerance, max_targets)
        names = [f"pc{k}" for k in range(len(dpos))]
    sc = _Scene(c)
    mesh = sc.mesh(base, base_n)
    d32 = _f32(dpos)
    sc.targets(mesh, d32, _f32(dnrm), names)
    w32 = _f32(np.clip(weights, 0.0, 1.0))
    mesh.weights = [float(x) for x in w32[0]]
    node = sc.node(mesh=0, name=c.name)
    tin = sc.buf.add_accessor(_f32(t), minmax=True)
    tout = sc.buf.add_accessor(w32.reshape(-1))
    sc.gltf.animations.append(pygltflib.Animation(
        name=name, samplers=[pygltflib.AnimationSampler(input=tin, output=tout, interpolation="LINEAR")],
        channels=[pygltflib.AnimationChannel(sampler=0, target=pygltflib.AnimationChannelTarget(
            node=node, path="weights"))]))
    sc.finish([node])
    err = _morph_error(base, d32, w32, pos, one_hot=encoding == "morph")
    size = sc.write(path)
    diag = c.diagonal or 1.0
    return ExportReport(os.fspath(path), encoding, size, len(t), err, err / diag, targets=len(dpos),
                        notes=tuple(sc.notes + notes))


def _morph_error(base, d32, w32, pos, *, one_hot: bool) -> float:
    """Largest vertex distance between the exact frames and what a viewer shows at frame k,
    base + Σ_t w_kt · delta_t, from the stored float32 values (one-hot weights: base + delta_k)."""
    b32 = _f32(base).astype(np.float64)
    err = 0.0
    for k in range(len(pos)):
        if one_hot:
            shown = b32 + d32[k]
        else:
            shown = b32 + np.einsum("t,tvi->vi", w32[k].astype(np.float64), d32, dtype=np.float64)
        shown -= pos[k]
        np.square(shown, out=shown)
        err = max(err, float(np.sqrt((shown @ np.ones(3)).max())))
    return err


def _check_frames(c: Character, times, positions, path) -> tuple[np.ndarray, np.ndarray]:
    t = np.asarray(times, dtype=np.float64)
    pos = np.asarray(positions, dtype=np.float64)
    if t.ndim != 1 or len(t) == 0:
        raise ExportError(f"times must be a non-empty 1-D array, got shape {t.shape}", path)
    if pos.shape != (len(t), c.n_vertices, 3):
        raise ExportError(f"positions must have shape ({len(t)}, {c.n_vertices}, 3), got {pos.shape}", path)
    if not np.all(np.isfinite(t)) or not np.all(np.isfinite(pos)):
        raise ExportError("times and positions must be finite", path)
    t32 = _f32(t)
    if t32[0] < 0 or np.any(np.diff(t32) <= 0):
        raise ExportError("times must be ≥ 0 and strictly increasing (also after rounding to float32)", path)
    return t, pos


def _residual_max(D: np.ndarray, U: np.ndarray, F: int, V: int, R: np.ndarray) -> float:
    """Largest vertex distance of the residual (I − U Uᵀ) D, rows of D being frames (F, 3V);
    ``R`` is scratch space of D's shape (reused: fresh pages cost more than the arithmetic)."""
    if U.shape[1]:
        np.matmul(U, U.T @ D, out=R)
        np.subtract(D, R, out=R)
    else:
        R[...] = D
    np.square(R, out=R)
    return float(np.sqrt((R.reshape(F * V, 3) @ np.ones(3)).max()))  # a BLAS row sum


def _pca(c: Character, pos, nrm, tolerance: float, max_targets: int):
    """Base mesh, K targets and [0, 1] weights from a truncated SVD of the displacements.

    frame_f ≈ rest + mean + Σ_k c_fk B_k; with c_fk = lo_k + (hi_k − lo_k) w_fk the
    offsets Σ lo_k B_k fold into the base and the targets become (hi_k − lo_k) B_k.
    The SVD comes from the F×F Gram matrix of the centred displacements (F ≪ 3V): its
    eigenvectors U give the frame-space singular vectors, and the kept error is measured
    on the actual residual (I − U_K U_Kᵀ) D, so the Gram matrix's squared conditioning only
    affects which K is picked, never the reported error.
    """
    if max_targets < 1:
        raise ExportError(f"max_targets must be ≥ 1, got {max_targets}")
    F, V = pos.shape[:2]
    D = (pos - c.vertices).reshape(F, 3 * V)
    mean = D.mean(axis=0)
    D -= mean
    # D Dᵀ by a symmetric rank-k update (BLAS syrk): several times faster than a general
    # product here, and only the upper triangle is needed.
    lam, U = np.linalg.eigh(dsyrk(1.0, D.T, trans=1), UPLO="U")
    lam, U = np.clip(lam[::-1], 0.0, None), np.ascontiguousarray(U[:, ::-1])  # BLAS needs positive strides
    bound = tolerance * (c.diagonal or 1.0)
    limit = min(max_targets, F)
    # The residual energy Σ_{k>K} λ_k bounds the max vertex error from below by its RMS over
    # the F·V vertices, so K below that is hopeless; above it, measure the actual residual.
    tail = np.concatenate([np.cumsum(lam[::-1])[::-1], [0.0]])
    K = next((k for k in range(limit + 1) if np.sqrt(tail[k] / (F * V)) <= 0.5 * bound), limit)
    notes, err, scratch = [], np.inf, np.empty_like(D)
    while True:
        err = _residual_max(D, U[:, :K], F, V, scratch)
        if err <= 0.5 * bound or K >= limit:  # half the budget stays for float32 rounding
            break
        K += 1
    del scratch
    if err > 0.5 * bound:
        notes.append(f"pca: {K} targets reach max error {err:.3g} > bound {bound:.3g}")
    K = max(K, 1)
    C = D.T @ U[:, :K]                      # (3V, K): the unnormalized basis S_k v_k
    coef = U[:, :K]                         # frame coefficients: D ≈ coef @ C.T
    lo, hi = coef.min(axis=0), coef.max(axis=0)
    span = np.where(hi - lo > 0, hi - lo, 1.0)
    W = (coef - lo) / span
    B = C.T.reshape(K, V, 3)
    base = c.vertices + mean.reshape(V, 3) + np.tensordot(lo, B, axes=(0, 0))
    targets = span[:, None, None] * B
    # Normals share the weights; fit base normals and normal targets by least squares
    # (one small pseudo-inverse of the F×(K+1) design matrix, then one product).
    X = np.concatenate([np.ones((F, 1)), W], axis=1)
    fit = np.linalg.pinv(X) @ nrm.reshape(F, 3 * V)
    base_n = fit[0].reshape(V, 3)
    nt = fit[1:].reshape(K, V, 3)
    return base, base_n, targets, nt, W, notes


def _skin_frames(skin, F: int, V: int, path) -> SkinFrames:
    if isinstance(skin, tuple) and len(skin) == 2 and isinstance(skin[0], tuple):
        (q, t), weights = skin  # ((quaternions xyzw, translations), weights)
        skin = SkinFrames(q, t, weights)
    if isinstance(skin, tuple) and len(skin) in (2, 3):
        motors, weights = skin[0], skin[1]
        rest = skin[2] if len(skin) == 3 else None
        try:
            skin = SkinFrames.from_motors(motors, weights, rest)
        except AttributeError:
            raise ExportError("skin=(motors, weights): motors must be a rigkit.Motor of shape (F, J)", path) from None
    if not isinstance(skin, SkinFrames):
        raise ExportError("skin must be a SkinFrames or (Motor, weights)", path)
    q = np.asarray(skin.quaternions, dtype=np.float64)
    tr = np.asarray(skin.translations, dtype=np.float64)
    w = np.asarray(skin.weights, dtype=np.float64)
    if q.ndim != 3 or q.shape[0] != F or q.shape[2] != 4:
        raise ExportError(f"skin quaternions must have shape ({F}, J, 4), got {q.shape}", path)
    J = q.shape[1]
    if tr.shape != (F, J, 3):
        raise ExportError(f"skin translations must have shape ({F}, {J}, 3), got {tr.shape}", path)
    if w.shape != (V, J):
        raise ExportError(f"skin weights must have shape ({V}, {J}), got {w.shape}", path)
    if not (np.all(np.isfinite(q)) and np.all(np.isfinite(tr)) and np.all(np.isfinite(w))):
        raise ExportError("skin motors and weights must be finite", path)
    if np.any(w < -1e-12):
        v = int(np.argwhere(w < -1e-12)[0][0])
        raise ExportError(f"skin weights are negative (vertex {v}: {w[v].min():.3g}); a glTF skin needs "
                          "non-negative weights (the quadratic Lagrange basis cannot be exported as a skin)", path)
    if np.any(w.sum(axis=1) <= 0):
        raise ExportError("every vertex needs a positive skin weight", path)
    rq = np.tile([0.0, 0.0, 0.0, 1.0], (J, 1)) if skin.rest_quaternions is None else np.asarray(
        skin.rest_quaternions, dtype=np.float64)
    rt = np.zeros((J, 3)) if skin.rest_translations is None else np.asarray(skin.rest_translations, np.float64)
    if rq.shape != (J, 4) or rt.shape != (J, 3):
        raise ExportError(f"skin rest motions must have shapes ({J}, 4) and ({J}, 3)", path)
    names = skin.names or tuple(f"motor{j}" for j in range(J))
    if len(names) != J:
        raise ExportError(f"skin names has {len(names)} entries for {J} joints", path)
    return SkinFrames(q, tr, np.clip(w, 0.0, None), rq, rt, tuple(names))


def _hemisphere(q: np.ndarray) -> np.ndarray:
    """Unit quaternions with consecutive keys on the same hemisphere (component-wise
    interpolation between them then takes the short way)."""
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    out = q.copy()
    for f in range(1, len(q)):
        flip = np.einsum("ij,ij->i", out[f - 1], out[f]) < 0
        out[f, flip] *= -1
    return out


def _matrices(q: np.ndarray, t: np.ndarray) -> np.ndarray:
    m = np.zeros((*q.shape[:-1], 4, 4))
    m[..., :3, :3] = Rotation.from_quat(q.reshape(-1, 4)).as_matrix().reshape(*q.shape[:-1], 3, 3)
    m[..., :3, 3] = t
    m[..., 3, 3] = 1.0
    return m


def _export_skin(path, c: Character, t, pos, s: SkinFrames, name: str) -> ExportReport:
    F, J = s.quaternions.shape[:2]
    idx = np.tile(np.arange(J), (c.n_vertices, 1))
    joints, weights = compact_influences(idx, s.weights, MAX_INFLUENCES)
    dropped = float((1.0 - np.take_along_axis(s.weights / s.weights.sum(1, keepdims=True),
                                              joints, 1).sum(1)).max())
    sc = _Scene(c)
    sc.mesh(c.vertices, c.normals, skin=(joints, weights))
    mesh_node = sc.node(mesh=0, skin=0, name=c.name)
    q = _hemisphere(np.concatenate([s.rest_quaternions[None], s.quaternions]))
    rest_q, q = q[0], q[1:]
    base = len(sc.gltf.nodes)
    for j in range(J):
        sc.node(name=s.names[j], **_trs(_matrices(rest_q[j], s.rest_translations[j])))
    root = sc.node(name="motors", children=list(range(base, base + J)))
    rest_m = _matrices(rest_q, s.rest_translations)
    ibm = sc.buf.add_accessor(_ibm(rest_m))
    sc.gltf.skins.append(pygltflib.Skin(joints=list(range(base, base + J)), inverseBindMatrices=ibm,
                                        skeleton=root, name="motors"))
    q32 = _f32(q / np.linalg.norm(q, axis=-1, keepdims=True))
    t32 = _f32(s.translations)
    tin = sc.buf.add_accessor(_f32(t), minmax=True)
    samplers, channels = [], []
    for j in range(J):
        for prop, data in (("translation", t32[:, j]), ("rotation", q32[:, j])):
            out = sc.buf.add_accessor(np.ascontiguousarray(data))
            samplers.append(pygltflib.AnimationSampler(input=tin, output=out, interpolation="LINEAR"))
            channels.append(pygltflib.AnimationChannel(
                sampler=len(samplers) - 1, target=pygltflib.AnimationChannelTarget(node=base + j, path=prop)))
    sc.gltf.animations.append(pygltflib.Animation(name=name, samplers=samplers, channels=channels))
    sc.finish([mesh_node, root])
    # Error of what a viewer shows at each frame time (stored float32 motions, quantized weights).
    wq = quantize_weights(weights, np.uint16).astype(np.float64) / 65535.0
    v32 = _f32(c.vertices).astype(np.float64)
    inv_rest = np.linalg.inv(_matrices(rest_q.astype(np.float32).astype(np.float64), s.rest_translations))
    mats = _matrices(q32.astype(np.float64), t32.astype(np.float64)) @ inv_rest
    err = 0.0
    for f in range(F):
        shown = skin_points(mats[f], joints, wq, v32)
        err = max(err, float(np.sqrt(((shown - pos[f]) ** 2).sum(axis=1)).max()))
    size = sc.write(path)
    notes = list(sc.notes)
    if dropped > 1e-9:
        notes.append(f"skin: truncating to {MAX_INFLUENCES} influences dropped up to {dropped:.3g} of a vertex's weight")
    return ExportReport(os.fspath(path), "skin", size, F, err, err / (c.diagonal or 1.0), joints=J,
                        notes=tuple(notes))


__all__ = ["ExportReport", "SkinFrames", "export_animation", "save_character"]
