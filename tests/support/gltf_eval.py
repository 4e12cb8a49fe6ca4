"""An independent glTF 2.0 evaluator for the tests, written from the spec, not from rigkit.

It reads files with pygltflib, decodes accessors itself (tight or strided views, sparse,
normalized integers) and evaluates what a conformant viewer shows at time ``t``: node
TRS (spec §3.5), animation samplers (§3.11: STEP, LINEAR with slerp for rotations,
CUBICSPLINE Hermite), morph targets (§3.7.2) and linear blend skinning (§3.7.3). It
shares no code with ``rigkit.gltf`` on purpose: the round-trip tests compare the two.
"""

from __future__ import annotations

import base64
from pathlib import Path

import numpy as np
import pygltflib

_DT = {5120: "<i1", 5121: "<u1", 5122: "<i2", 5123: "<u2", 5125: "<u4", 5126: "<f4"}
_N = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4, "MAT4": 16}
_DIV = {5120: 127.0, 5121: 255.0, 5122: 32767.0, 5123: 65535.0}


class Scene:
    def __init__(self, path):
        path = Path(path)
        self.g = pygltflib.GLTF2().load(str(path))
        self.buffers = []
        for b in self.g.buffers:
            if b.uri is None:
                self.buffers.append(self.g.binary_blob())
            elif b.uri.startswith("data:"):
                self.buffers.append(base64.b64decode(b.uri.split(",", 1)[1]))
            else:
                self.buffers.append((path.parent / b.uri).read_bytes())
        n = len(self.g.nodes)
        self.parent = [-1] * n
        for i, node in enumerate(self.g.nodes):
            for c in node.children or []:
                self.parent[c] = i

    def accessor(self, i) -> np.ndarray:
        a = self.g.accessors[i]
        k = _N[a.type]
        dt = np.dtype(_DT[a.componentType])
        out = np.zeros((a.count, k), dtype=np.float64)
        if a.bufferView is not None:
            bv = self.g.bufferViews[a.bufferView]
            data = self.buffers[bv.buffer]
            stride = bv.byteStride or dt.itemsize * k
            start = (bv.byteOffset or 0) + (a.byteOffset or 0)
            for e in range(a.count):
                o = start + e * stride
                out[e] = np.frombuffer(data, dtype=dt, count=k, offset=o)
        if a.sparse is not None:
            s = a.sparse
            iv = self.g.bufferViews[s.indices.bufferView]
            idx = np.frombuffer(
                self.buffers[iv.buffer],
                dtype=_DT[s.indices.componentType],
                count=s.count,
                offset=(iv.byteOffset or 0) + (s.indices.byteOffset or 0),
            )
            vv = self.g.bufferViews[s.values.bufferView]
            vals = np.frombuffer(
                self.buffers[vv.buffer],
                dtype=dt,
                count=s.count * k,
                offset=(vv.byteOffset or 0) + (s.values.byteOffset or 0),
            )
            out[idx.astype(int)] = vals.reshape(s.count, k)
        if a.normalized:
            out = np.maximum(out / _DIV[a.componentType], -1.0)
        return out

    # --- animation ----------------------------------------------------------------
    def sample(self, sampler, t: float, is_rotation: bool) -> np.ndarray:
        times = self.accessor(sampler.input)[:, 0]
        vals = self.accessor(sampler.output)
        n = len(times)
        interp = sampler.interpolation or "LINEAR"
        # A cubic spline stores in-tangent, value, out-tangent per key.
        vals = vals.reshape(n, 3, -1) if interp == "CUBICSPLINE" else vals.reshape(n, -1)
        if t <= times[0]:
            return (vals[0, 1] if interp == "CUBICSPLINE" else vals[0]).copy()
        if t >= times[-1]:
            return (vals[-1, 1] if interp == "CUBICSPLINE" else vals[-1]).copy()
        k = int(np.searchsorted(times, t, side="right") - 1)
        td = times[k + 1] - times[k]
        u = (t - times[k]) / td
        if interp == "STEP":
            return vals[k].copy()
        if interp == "LINEAR":
            a, b = vals[k], vals[k + 1]
            if not is_rotation:
                return (1 - u) * a + u * b
            d = float(np.dot(a, b))
            if d < 0:
                b, d = -b, -d
            if d > 0.9995:
                r = (1 - u) * a + u * b
            else:
                th = np.arccos(d)
                r = (np.sin((1 - u) * th) * a + np.sin(u * th) * b) / np.sin(th)
            return r / np.linalg.norm(r)
        p0, m0 = vals[k, 1], td * vals[k, 2]
        p1, m1 = vals[k + 1, 1], td * vals[k + 1, 0]
        u2, u3 = u * u, u * u * u
        r = (2 * u3 - 3 * u2 + 1) * p0 + (u3 - 2 * u2 + u) * m0 + (-2 * u3 + 3 * u2) * p1 + (u3 - u2) * m1
        return r / np.linalg.norm(r) if is_rotation else r

    def pose(self, animation: int | None, t: float):
        """Per node: local TRS dict and morph weights after applying the animation at ``t``."""
        trs, weights = [], []
        for node in self.g.nodes:
            trs.append(
                {
                    "t": np.array(node.translation or [0, 0, 0], float),
                    "r": np.array(node.rotation or [0, 0, 0, 1], float),
                    "s": np.array(node.scale or [1, 1, 1], float),
                    "m": None if node.matrix is None else np.array(node.matrix, float).reshape(4, 4).T,
                }
            )
            m = self.g.meshes[node.mesh] if node.mesh is not None else None
            weights.append(
                np.array(
                    node.weights
                    if getattr(node, "weights", None)
                    else (m.weights if m is not None and m.weights else []),
                    float,
                )
            )
        if animation is not None:
            anim = self.g.animations[animation]
            for ch in anim.channels:
                v = self.sample(anim.samplers[ch.sampler], t, ch.target.path == "rotation")
                key = {"translation": "t", "rotation": "r", "scale": "s"}.get(ch.target.path)
                if key:
                    trs[ch.target.node][key] = v
                    trs[ch.target.node]["m"] = None
                else:
                    weights[ch.target.node] = v
        return trs, weights

    def world(self, trs) -> list[np.ndarray]:
        def local(d):
            if d["m"] is not None:
                return d["m"]
            x, y, z, w = d["r"] / np.linalg.norm(d["r"])
            r = np.array(
                [
                    [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                    [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                    [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
                ]
            )
            m = np.eye(4)
            m[:3, :3] = r * d["s"][None, :]
            m[:3, 3] = d["t"]
            return m

        out = [None] * len(trs)

        def get(i):
            if out[i] is None:
                p = self.parent[i]
                out[i] = (np.eye(4) if p == -1 else get(p)) @ local(trs[i])
            return out[i]

        return [get(i) for i in range(len(trs))]

    def mesh_nodes(self) -> list[int]:
        scene = self.g.scenes[self.g.scene or 0]
        order, stack = [], list(reversed(scene.nodes))
        while stack:
            n = stack.pop()
            order.append(n)
            stack.extend(reversed(self.g.nodes[n].children or []))
        return [n for n in order if self.g.nodes[n].mesh is not None]

    def positions(self, t: float = 0.0, animation: int | None = 0) -> np.ndarray:
        """World-space vertex positions of every primitive at time ``t`` (node order)."""
        return self._evaluate("POSITION", t, animation)

    def directions(self, attribute: str, t: float = 0.0, animation: int | None = 0) -> np.ndarray:
        """World-space unit NORMAL or TANGENT (its xyz) of every primitive at time ``t``.

        Morphed by the targets' displacements of that attribute (§3.7.2.2), then moved by
        the linear part of the blended joint matrix or the node's world matrix and
        normalized, as a viewer does (§3.7.3.3).
        """
        d = self._evaluate(attribute, t, animation)
        length = np.linalg.norm(d, axis=1, keepdims=True)
        return np.divide(d, length, out=np.zeros_like(d), where=length > 0)  # a zero vector stays zero

    def _evaluate(self, attribute: str, t: float, animation: int | None) -> np.ndarray:
        point = attribute == "POSITION"
        if animation is not None and not self.g.animations:
            animation = None
        trs, weights = self.pose(animation, t)
        world = self.world(trs)
        out = []
        for n in self.mesh_nodes():
            node = self.g.nodes[n]
            for prim in self.g.meshes[node.mesh].primitives:
                attrs = prim.attributes
                p = self.accessor(getattr(attrs, attribute))[:, :3]
                # Not strict: a node with no default weights has none (all zero, as glTF
                # defaults them), so its targets contribute nothing.
                for w, tgt in zip(weights[n], prim.targets or [], strict=False):
                    tp = tgt.get(attribute) if isinstance(tgt, dict) else getattr(tgt, attribute, None)
                    if w and tp is not None:
                        p = p + w * self.accessor(tp)
                h = 1.0 if point else 0.0  # a point moves with the translation, a direction does not
                if node.skin is not None:
                    skin = self.g.skins[node.skin]
                    ibm = (
                        self.accessor(skin.inverseBindMatrices).reshape(-1, 4, 4).transpose(0, 2, 1)
                        if skin.inverseBindMatrices is not None
                        else np.tile(np.eye(4), (len(skin.joints), 1, 1))
                    )
                    jm = np.stack([world[j] for j in skin.joints]) @ ibm
                    ph = np.concatenate([p, np.full((len(p), 1), h)], axis=1)
                    acc = np.zeros_like(ph)
                    s = 0
                    while getattr(attrs, f"JOINTS_{s}", None) is not None:
                        J = self.accessor(getattr(attrs, f"JOINTS_{s}")).astype(int)
                        W = self.accessor(getattr(attrs, f"WEIGHTS_{s}"))
                        for c in range(4):
                            acc += W[:, c, None] * np.einsum("vij,vj->vi", jm[J[:, c]], ph)
                        s += 1
                    p = acc[:, :3]
                else:
                    p = p @ world[n][:3, :3].T + h * world[n][:3, 3]
                out.append(p)
        return np.concatenate(out)


def unit_weight_vertices(scene: Scene, tol: float = 1e-6) -> np.ndarray:
    """Indices of the vertices whose stored skin weights sum to one within ``tol`` (every vertex of an unskinned mesh).

    Players differ on the others: three.js and rigkit's exports renormalize them, the
    evaluator and Blender apply them as stored, as the specification says.
    """
    sums = []
    for n in scene.mesh_nodes():
        for prim in scene.g.meshes[scene.g.nodes[n].mesh].primitives:
            w = prim.attributes.WEIGHTS_0
            count = scene.g.accessors[prim.attributes.POSITION].count
            sums.append(scene.accessor(w).sum(axis=1) if w is not None else np.ones(count))
    return np.flatnonzero(np.abs(np.concatenate(sums) - 1.0) < tol)
