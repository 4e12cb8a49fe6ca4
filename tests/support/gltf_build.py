"""Small skinned glTF characters written with pygltflib, in the ways real files differ.

Everything here assembles bytes and JSON directly (no rigkit code), so the loader is
tested against files it did not write: Z-up root matrices, unnamed joints, a joint
hierarchy under a non-joint node, weights that do not sum to one, data URIs with
``application/gltf-buffer``, interleaved (strided) attributes, normalized integers,
sparse accessors, strips and fans, two JOINTS/WEIGHTS sets, external ``.bin`` files.
"""

from __future__ import annotations

import base64
import struct
import zlib
from pathlib import Path

import numpy as np
import pygltflib

F32, U8, U16, U32 = 5126, 5121, 5123, 5125


def tiny_png(w: int = 4, h: int = 4) -> bytes:
    """A valid w×h RGB PNG (a gradient), written by hand."""
    rows = b"".join(
        b"\0" + bytes((x * 50 % 256, y * 50 % 256, 128)[c] for x in range(w) for c in range(3)) for y in range(h)
    )

    def chunk(k, d):
        return struct.pack(">I", len(d)) + k + d + struct.pack(">I", zlib.crc32(k + d) & 0xFFFFFFFF)

    return (
        b"\x89PNG\r\n\x1a\n"
        + chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, 8, 2, 0, 0, 0))
        + chunk(b"IDAT", zlib.compress(rows))
        + chunk(b"IEND", b"")
    )


def tube(n_rings: int = 5, m: int = 6, length: float = 2.0, radius: float = 0.3):
    """Vertices along +Y (rings), triangle faces, per-vertex parameter s in [0, 1]."""
    s = np.repeat(np.linspace(0, 1, n_rings), m)
    th = np.tile(np.linspace(0, 2 * np.pi, m, endpoint=False), n_rings)
    v = np.stack([radius * np.cos(th), s * length, radius * np.sin(th)], axis=1)
    faces = []
    for r in range(n_rings - 1):
        for k in range(m):
            a, b = r * m + k, r * m + (k + 1) % m
            c, d = a + m, b + m
            faces += [[a, c, b], [b, c, d]]
    return v, np.array(faces), s


class _Bin:
    def __init__(self):
        self.data = bytearray()
        self.views: list[pygltflib.BufferView] = []

    def view(self, raw: bytes, stride: int | None = None) -> int:
        self.data += b"\0" * (-len(self.data) % 4)
        self.views.append(
            pygltflib.BufferView(buffer=0, byteOffset=len(self.data), byteLength=len(raw), byteStride=stride)
        )
        self.data += raw
        return len(self.views) - 1


def skinned_tube(
    *,
    z_up=False,
    unnamed=False,
    wrapper=False,
    weight_scale=1.0,
    mode=4,
    interleave=False,
    normalized_uv=False,
    weights_u8=False,
    two_sets=False,
    sparse=False,
    texture=True,
    n_rings=5,
    m=6,
) -> tuple[pygltflib.GLTF2, bytes, dict]:
    """A 3-joint skinned tube; returns (gltf, binary buffer, facts about the construction)."""
    v, faces, s = tube(n_rings, m)
    V = len(v)
    if z_up:  # geometry authored Z-up, turned Y-up by the root matrix (rotation -90° about X)
        v = v[:, [0, 2, 1]] * [1, -1, 1]
    normals = v.copy()
    normals[:, 1 if not z_up else 2] = 0
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    uv = np.stack([s, (np.arange(V) % m) / m], axis=1)
    # Joints at s = 0, 0.5, 1 along the axis; hat-function weights over the three.
    w3 = np.stack([np.clip(1 - 2 * s, 0, 1), 1 - np.abs(2 * s - 1), np.clip(2 * s - 1, 0, 1)], axis=1)
    j4 = np.tile([0, 1, 2, 0], (V, 1))
    w4 = np.concatenate([w3, np.zeros((V, 1))], axis=1) * weight_scale
    b = _Bin()
    acc: list[pygltflib.Accessor] = []

    def add(array, ctype, atype, *, normalized=False, minmax=False, view=None, offset=0, sparse_=None, count=None):
        if view is None and sparse_ is None:
            view = b.view(np.ascontiguousarray(array).tobytes())
        a = pygltflib.Accessor(
            bufferView=view,
            byteOffset=offset,
            componentType=ctype,
            count=count or len(array),
            type=atype,
            normalized=normalized,
            sparse=sparse_,
        )
        if minmax:
            a.min = [float(x) for x in array.reshape(len(array), -1).min(0)]
            a.max = [float(x) for x in array.reshape(len(array), -1).max(0)]
        acc.append(a)
        return len(acc) - 1

    p32, n32 = v.astype(np.float32), normals.astype(np.float32)
    attrs = pygltflib.Attributes()
    if interleave:
        inter = np.concatenate([p32, n32], axis=1)
        iv = b.view(inter.tobytes(), stride=24)
        attrs.POSITION = add(p32, F32, "VEC3", view=iv, minmax=True)
        attrs.NORMAL = add(n32, F32, "VEC3", view=iv, offset=12)
    elif sparse:
        # base positions all on the axis except a sparse substitution of the true positions
        moved = np.arange(0, V, 2)
        base = p32.copy()
        base[moved] = 0.0
        bv = b.view(base.tobytes())
        ii = b.view(moved.astype(np.uint16).tobytes())
        vv = b.view(p32[moved].tobytes())
        sp = pygltflib.Sparse(
            count=len(moved),
            indices=pygltflib.AccessorSparseIndices(bufferView=ii, componentType=U16),
            values=pygltflib.AccessorSparseValues(bufferView=vv),
        )
        attrs.POSITION = add(p32, F32, "VEC3", view=bv, minmax=True, sparse_=sp)
        attrs.NORMAL = add(n32, F32, "VEC3")
    else:
        attrs.POSITION = add(p32, F32, "VEC3", minmax=True)
        attrs.NORMAL = add(n32, F32, "VEC3")
    if normalized_uv:
        attrs.TEXCOORD_0 = add(np.round(uv * 65535).astype(np.uint16), U16, "VEC2", normalized=True)
    else:
        attrs.TEXCOORD_0 = add(uv.astype(np.float32), F32, "VEC2")
    if two_sets:  # one influence per set: (j0, w0) in set 0, the rest in set 1
        ja = np.zeros((V, 4), np.uint8)
        wa = np.zeros((V, 4), np.float32)
        jb = np.zeros((V, 4), np.uint8)
        wb = np.zeros((V, 4), np.float32)
        ja[:, 0], wa[:, 0] = 0, w4[:, 0]
        jb[:, 0], wb[:, 0] = 1, w4[:, 1]
        jb[:, 1], wb[:, 1] = 2, w4[:, 2]
        attrs.JOINTS_0, attrs.WEIGHTS_0 = add(ja, U8, "VEC4"), add(wa, F32, "VEC4")
        attrs.JOINTS_1, attrs.WEIGHTS_1 = add(jb, U8, "VEC4"), add(wb, F32, "VEC4")
    else:
        attrs.JOINTS_0 = add(j4.astype(np.uint8), U8, "VEC4")
        if weights_u8:
            q = np.floor(w4 * 255).astype(np.int64)
            q[:, 0] += 255 - q.sum(axis=1)
            attrs.WEIGHTS_0 = add(q.astype(np.uint8), U8, "VEC4", normalized=True)
        else:
            attrs.WEIGHTS_0 = add(w4.astype(np.float32), F32, "VEC4")
    if mode == 4:
        idx = faces.ravel()
    elif mode == 5:  # one strip per ring band, stitched: use a single band strip
        idx = np.array([x for k in range(m + 1) for x in ((k % m), (k % m) + m)])
    else:  # fan around vertex 0 over the first ring
        idx = np.arange(m)
    ind = add(idx.astype(np.uint16), U16, "SCALAR")
    prim = pygltflib.Primitive(attributes=attrs, indices=ind, mode=mode, material=0)

    # Joint nodes: 3-chain along the axis; rest = translations.
    axis = np.array([0, 0, 1.0]) if z_up else np.array([0, 1.0, 0])
    joint_pos = np.array([0.0, 1.0, 2.0])[:, None] * axis
    ibm = np.tile(np.eye(4), (3, 1, 1))
    ibm[:, :3, 3] = -joint_pos
    ibm_acc = add(ibm.transpose(0, 2, 1).reshape(3, 16).astype(np.float32), F32, "MAT4")
    names = [None, None, None] if unnamed else ["root", "mid", "tip"]
    nodes = [pygltflib.Node(mesh=0, skin=0, name="body")]
    j0 = len(nodes)
    nodes.append(pygltflib.Node(name=names[0], translation=list(joint_pos[0]), children=[j0 + 1]))
    nodes.append(pygltflib.Node(name=names[1], translation=list(joint_pos[1] - joint_pos[0]), children=[j0 + 2]))
    nodes.append(pygltflib.Node(name=names[2], translation=list(joint_pos[2] - joint_pos[1])))
    top = j0
    facts = {"root_matrix": np.eye(4)}
    if wrapper:  # an Armature-like non-joint parent with its own transform
        # IBMs stay the inverse of the joints' world rest: the wrapper moves the bind too.
        wrap = np.eye(4)
        wrap[:3, 3] = (0.5, 0.0, -0.25)
        nodes.append(pygltflib.Node(name="Armature", translation=[0.5, 0.0, -0.25], children=[top]))
        top = len(nodes) - 1
        ibm = np.linalg.inv(wrap @ np.linalg.inv(ibm))
        acc[ibm_acc] = pygltflib.Accessor(
            bufferView=b.view(ibm.transpose(0, 2, 1).reshape(3, 16).astype(np.float32).tobytes()),
            componentType=F32,
            count=3,
            type="MAT4",
        )
    roots = [0, top]
    if z_up:
        zm = np.array([[1, 0, 0, 0], [0, 0, 1, 0], [0, -1, 0, 0], [0, 0, 0, 1]], float)  # Z-up → Y-up
        nodes.append(pygltflib.Node(name="ZUp", matrix=[float(x) for x in zm.T.ravel()], children=[0, top]))
        roots = [len(nodes) - 1]
        facts["root_matrix"] = zm
    skin = pygltflib.Skin(joints=[j0, j0 + 1, j0 + 2], inverseBindMatrices=ibm_acc, skeleton=j0)
    images, textures, samplers = [], [], []
    pbr = pygltflib.PbrMetallicRoughness(baseColorFactor=[0.8, 0.5, 0.3, 1.0], metallicFactor=0.1, roughnessFactor=0.7)
    if texture:
        images = [pygltflib.Image(bufferView=b.view(tiny_png()), mimeType="image/png")]
        samplers = [pygltflib.Sampler()]
        textures = [pygltflib.Texture(sampler=0, source=0)]
        pbr.baseColorTexture = pygltflib.TextureInfo(index=0)
    gltf = pygltflib.GLTF2(
        asset=pygltflib.Asset(version="2.0", generator="rigkit tests"),
        scene=0,
        scenes=[pygltflib.Scene(nodes=roots)],
        nodes=nodes,
        meshes=[pygltflib.Mesh(primitives=[prim], name="tube")],
        skins=[skin],
        materials=[pygltflib.Material(name="skin", pbrMetallicRoughness=pbr, doubleSided=True)],
        images=images,
        textures=textures,
        samplers=samplers,
        accessors=acc,
        bufferViews=b.views,
    )
    data = bytes(b.data + b"\0" * (-len(b.data) % 4))
    gltf.buffers = [pygltflib.Buffer(byteLength=len(data))]
    facts.update(V=V, weights=w4, joints=j4, uv=uv, texture=tiny_png() if texture else None)
    return gltf, data, facts


def write(gltf: pygltflib.GLTF2, data: bytes, path: Path, *, uri: str = "glb") -> Path:
    """Write as .glb (uri='glb'), .gltf with a data URI ('data-octet', 'data-gltf-buffer') or
    .gltf with an external .bin ('external')."""
    path = Path(path)
    if uri == "glb":
        gltf.set_binary_blob(data)
        gltf.buffers[0].uri = None
        blob = b"".join(gltf.save_to_bytes())
        path.write_bytes(blob)
        return path
    if uri == "external":
        (path.with_suffix(".bin")).write_bytes(data)
        gltf.buffers[0].uri = path.with_suffix(".bin").name
    else:
        mime = "application/gltf-buffer" if uri == "data-gltf-buffer" else "application/octet-stream"
        gltf.buffers[0].uri = f"data:{mime};base64," + base64.b64encode(data).decode()
    path.write_text(gltf.gltf_to_json())
    return path


# The real third-party characters shared beside the repository (never copied into it).
SHARED_MODELS = Path(__file__).resolve().parents[2] / ".." / "shared" / "models"


def shared_model(name: str) -> Path:
    """Path of a model in ``../shared/models``; skips the test when that folder does not exist
    (fails instead under ``RIGKIT_REQUIRE_TOOLS=1``), fails when the folder lacks the file."""
    from support.tooling import missing

    if not SHARED_MODELS.is_dir():
        missing(f"shared models folder {SHARED_MODELS}")
    path = SHARED_MODELS / name
    assert path.is_file(), f"{path} is missing from the shared models folder"
    return path


def with_tangents(src: Path, out: Path) -> Path:
    """A copy of the .glb ``src`` whose primitives with normals get a TANGENT attribute.

    The tangents are unit vectors across the normals (the normal crossed with a fixed
    axis), their handedness alternating +1 / −1 by vertex, appended to the binary chunk:
    what a normal-mapped character carries, for files that come without.
    """
    g = pygltflib.GLTF2().load(str(src))
    data = bytearray(g.binary_blob())
    done: set[int] = set()
    for mesh in g.meshes:
        for prim in mesh.primitives:
            n_at = prim.attributes.NORMAL
            if n_at is None or n_at in done or prim.attributes.TANGENT is not None:
                continue
            done.add(n_at)
            acc, view = g.accessors[n_at], g.bufferViews[g.accessors[n_at].bufferView]
            stride = view.byteStride or 12
            start = (view.byteOffset or 0) + (acc.byteOffset or 0)
            raw = np.frombuffer(bytes(data), np.uint8)[start : start + stride * acc.count].reshape(acc.count, stride)
            n = raw[:, :12].copy().view("<f4").reshape(acc.count, 3).astype(np.float64)
            axis = np.where(np.abs(n[:, :1]) < 0.9, [[1.0, 0.0, 0.0]], [[0.0, 1.0, 0.0]])
            t = np.cross(n, axis)
            t /= np.linalg.norm(t, axis=1, keepdims=True)
            hand = np.where(np.arange(acc.count) % 2 == 0, 1.0, -1.0)
            tangents = np.concatenate([t, hand[:, None]], axis=1).astype("<f4")
            while len(data) % 4:
                data.append(0)
            g.bufferViews.append(
                pygltflib.BufferView(buffer=0, byteOffset=len(data), byteLength=tangents.nbytes, target=34962)
            )
            data += tangents.tobytes()
            g.accessors.append(
                pygltflib.Accessor(bufferView=len(g.bufferViews) - 1, componentType=5126, count=acc.count, type="VEC4")
            )
            tan_at = len(g.accessors) - 1
            for m2 in g.meshes:  # every primitive sharing these normals shares the tangents
                for p2 in m2.primitives:
                    if n_at == p2.attributes.NORMAL:
                        p2.attributes.TANGENT = tan_at
    g.buffers[0].byteLength = len(data)
    return write(g, bytes(data), out)
