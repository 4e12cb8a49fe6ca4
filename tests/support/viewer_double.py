"""A small stand-in rig for the viewer tests: a bent-cylinder "tentacle" on a 5-bone chain.

It has the interface the preview drives (``rigkit.rig.Rig``'s), with its own tiny FABRIK
and two-bone blend skinning, so the viewer can be tested on its own. Not a reference for
anything else.
"""

from __future__ import annotations

import json
from dataclasses import dataclass

import numpy as np

from rigkit.atomic import write_bytes_atomic
from rigkit.geometry.mesh import vertex_normals


@dataclass
class ChainPose:
    name: str
    points: np.ndarray
    target: np.ndarray
    error: float
    reached: bool
    key_motors: np.ndarray  # (K, 4, 4) relative to rest, as the rig's (the viewer accepts Motor or matrices)
    path: np.ndarray


@dataclass
class Pose:
    positions: np.ndarray
    normals: np.ndarray
    chains: tuple

    @property
    def joints(self):
        return self.chains[0].points

    @property
    def target(self):
        return self.chains[0].target

    @property
    def key_motors(self):
        return self.chains[0].key_motors

    @property
    def path(self):
        return self.chains[0].path

    @property
    def error(self):
        return self.chains[0].error


def tube(length=2.0, radius=0.16, rings=41, sides=24):
    """A closed cylinder along +Y from y=0 to y=length, tapering toward the tip."""
    y = np.linspace(0.0, length, rings)
    a = np.linspace(0.0, 2 * np.pi, sides, endpoint=False)
    r = radius * (1.0 - 0.6 * y / length)
    ring = np.stack(
        [np.cos(a)[None] * r[:, None], np.broadcast_to(y[:, None], (rings, sides)), np.sin(a)[None] * r[:, None]], -1
    ).reshape(-1, 3)
    verts = np.vstack([ring, [[0.0, 0.0, 0.0], [0.0, length, 0.0]]])
    faces = []
    i = np.arange(rings - 1)[:, None] * sides
    j = np.arange(sides)[None]
    v00, v01 = i + j, i + (j + 1) % sides
    v10, v11 = v00 + sides, v01 + sides
    faces.append(np.stack([v00, v10, v01], -1).reshape(-1, 3))
    faces.append(np.stack([v01, v10, v11], -1).reshape(-1, 3))
    bottom, top = len(ring), len(ring) + 1
    faces.append(np.stack([np.full(sides, bottom), j[0], (j[0] + 1) % sides], -1))  # outward: -y
    last = (rings - 1) * sides
    faces.append(np.stack([np.full(sides, top), last + (j[0] + 1) % sides, last + j[0]], -1))  # +y
    uvs = np.vstack(
        [np.stack([np.tile(j[0] / sides, rings), np.repeat(y / length, sides)], -1), [[0.5, 0.0], [0.5, 1.0]]]
    )
    return verts, np.vstack(faces).astype(np.int64), uvs


def _align(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Minimal rotation matrix taking unit a to unit b."""
    v, c = np.cross(a, b), float(np.dot(a, b))
    if c < -1 + 1e-9:  # opposite: half-turn about any perpendicular axis
        axis = np.cross(a, [1.0, 0, 0]) if abs(a[0]) < 0.9 else np.cross(a, [0, 0, 1.0])
        axis /= np.linalg.norm(axis)
        return 2 * np.outer(axis, axis) - np.eye(3)
    k = np.array([[0, -v[2], v[1]], [v[2], 0, -v[0]], [-v[1], v[0], 0]])
    return np.eye(3) + k + k @ k / (1 + c)


class TentacleRig:
    def __init__(self, bones: int = 5, length: float = 2.0, textured: bool = False, **tube_args):
        self.rest_positions, self.faces, uvs = tube(length, **tube_args)
        self.uvs = uvs if textured else None
        if textured:  # a checker texture
            c = ((np.arange(64)[:, None] // 8 + np.arange(64)[None] // 8) % 2).astype(np.uint8)
            tex = np.stack([60 + 160 * c, 120 + 60 * c, 200 - 120 * c, np.full_like(c, 255)], -1)
            self.texture = tex.astype(np.uint8)
        else:
            self.texture = None
        self.length = length
        self.seg = length / bones
        self.rest_joints = np.stack([np.zeros(bones + 1), np.linspace(0, length, bones + 1), np.zeros(bones + 1)], 1)
        self.rest_target = self.rest_joints[-1].copy()
        self.target = self.rest_target.copy()
        self.deformers = ["spline", "harmonic"]
        self.deformer = "spline"
        y = self.rest_positions[:, 1]
        s = np.clip(y / self.seg - 0.5, 0, bones - 1)
        self._b0 = np.floor(s).astype(int)
        self._b1 = np.minimum(self._b0 + 1, bones - 1)
        self._w = s - self._b0
        self.key_parameters = np.linspace(0.0, 1.0, bones + 1)  # keys at the joints
        self.pose_calls = 0
        self.exports = []
        self.chain_names = ("chain",)
        self.cone = None

    @property
    def rest_targets(self) -> dict:
        return {"chain": self.rest_target.copy()}

    def set_deformer(self, name: str) -> None:
        if name not in self.deformers:
            raise ValueError(name)
        self.deformer = name

    def fields(self) -> dict:
        lam = self.rest_positions[:, 1] / self.length
        if self.deformer == "spline":
            return {"lambda": lam}
        return {"harmonic_0": 1 - lam, "harmonic_1": lam}

    def _fabrik(self, target: np.ndarray) -> np.ndarray:
        j = self.rest_joints.copy() if not hasattr(self, "_joints") else self._joints.copy()
        root = j[0].copy()
        d = np.full(len(j) - 1, self.seg)
        if np.linalg.norm(target - root) >= d.sum():
            u = (target - root) / np.linalg.norm(target - root)
            return root + np.concatenate([[0], np.cumsum(d)])[:, None] * u
        for _ in range(50):
            j[-1] = target
            for i in range(len(j) - 2, -1, -1):
                u = j[i] - j[i + 1]
                j[i] = j[i + 1] + d[i] * u / max(np.linalg.norm(u), 1e-12)
            j[0] = root
            for i in range(len(j) - 1):
                u = j[i + 1] - j[i]
                j[i + 1] = j[i] + d[i] * u / max(np.linalg.norm(u), 1e-12)
            if np.linalg.norm(j[-1] - target) < 1e-6:
                break
        return j

    def pose(self, target=None, *, warm=None) -> Pose:
        self.pose_calls += 1
        if target is None:
            target = self.rest_target
        if isinstance(target, dict):
            target = target.get("chain", self.rest_target)
        target = np.asarray(target, float).reshape(3)
        joints = self._fabrik(target)
        self._joints = joints
        self.target = target.copy()
        up = np.array([0.0, 1.0, 0.0])
        n = len(joints) - 1
        mats = np.zeros((n + 1, 4, 4))
        mats[:, 3, 3] = 1
        for b in range(n):
            d = joints[b + 1] - joints[b]
            mats[b, :3, :3] = _align(up, d / np.linalg.norm(d))
            mats[b, :3, 3] = joints[b]
        mats[n, :3, :3] = mats[n - 1, :3, :3]
        mats[n, :3, 3] = joints[n]
        p = self.rest_positions
        w = self._w if self.deformer == "spline" else np.round(self._w)
        local0 = p - self.rest_joints[self._b0]
        local1 = p - self.rest_joints[self._b1]
        q0 = np.einsum("vij,vj->vi", mats[self._b0, :3, :3], local0) + joints[self._b0]
        q1 = np.einsum("vij,vj->vi", mats[self._b1, :3, :3], local1) + joints[self._b1]
        pos = (1 - w)[:, None] * q0 + w[:, None] * q1
        u = np.linspace(0.0, 1.0, 8 * n + 1) * n  # uniform in the chain parameter, as the rig's
        b = np.minimum(u.astype(int), n - 1)
        path = joints[b] + (u - b)[:, None] * (joints[b + 1] - joints[b])
        relative = mats.copy()  # posed frame × inverse rest frame (rest frames: identity at the joints)
        relative[:, :3, 3] = joints - np.einsum("kij,kj->ki", mats[:, :3, :3], self.rest_joints)
        error = float(np.linalg.norm(joints[-1] - target))
        chain = ChainPose("chain", joints, target.copy(), error, error < 1e-3, relative, path)
        return Pose(pos, vertex_normals(pos, self.faces), (chain,))

    def reset(self) -> Pose:
        if hasattr(self, "_joints"):
            del self._joints
        return self.pose(self.rest_target)

    def bake(self, tracks, fps=30, progress=None):
        track = tracks["chain"] if isinstance(tracks, dict) else tracks
        times, targets = track.times, track.targets
        t = np.arange(0.0, times[-1] + 1e-9, 1.0 / fps)
        samples = np.stack([np.interp(t, times, targets[:, k]) for k in range(3)], 1)
        out = []
        for i, s in enumerate(samples):
            out.append(self._pose_free(s).positions)
            if progress is not None:
                progress(i + 1, len(samples))
        self.baked_samples = samples
        return out

    def _pose_free(self, target):
        """A pose that leaves the interactive warm state alone (baking runs beside the window)."""
        saved = getattr(self, "_joints", None)
        try:
            if hasattr(self, "_joints"):
                del self._joints
            return self.pose(target)
        finally:
            if saved is not None:
                self._joints = saved

    def export(self, path, frames=None, track=None, encoding="morph"):
        report = {"frames": len(frames), "encoding": encoding, "targets": self.baked_samples.tolist()}
        write_bytes_atomic(path, json.dumps(report).encode())
        self.exports.append(str(path))
        return report
