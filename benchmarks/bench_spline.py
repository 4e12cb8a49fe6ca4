"""Spline-path deformation (skins.spline_path) against numpy linear blend skinning, same run.

Mesh: a tube of 100,000 vertices (20,000 with ``--quick``), λ = height, bound to 8 cubic
B-spline key motors and posed by a forward-kinematics chain of turns. Reference: 4-influence
float32 linear blend skinning in numpy on the same mesh — per vertex gather four joint 3×4
matrices, weighted sum, apply — with the joints being the 8 keys and each vertex's four
non-zero cubic B-spline weights as its skin weights (the fastest of three numpy formulations
is taken, one of them in cache-sized slabs like ours). Ours: one frame of
``SplinePathDeformer.pose`` (tabulated fast path, float64, the table rebuilt from the key
motors every frame; frames cycle through a 16-pose animation), and its largest error over
the animation against the exact per-vertex exp(Σ W log D), as a fraction of the bounding-box
diagonal (goal ≤ 1e-6). The speed goal (ratio ≤ 1) is for 100,000 vertices; at the quick
size the per-frame table (a few thousand exps, independent of the mesh size) weighs more and
the ratio is only reported.
"""

from __future__ import annotations

import itertools
import runpy
from pathlib import Path

import numpy as np

from benchmarks._util import best_interleaved, best_time, record

_SAMPLE = Path(__file__).resolve().parents[1] / "samples" / "spline_vs_bases.py"


def _problem(n_vertices: int, seed: int = 3, frames: int = 16):
    from rigkit import Motor
    from skins.bases import bspline

    tube_mesh = runpy.run_path(str(_SAMPLE))["tube_mesh"]
    around = 250
    vertices, _ = tube_mesh(around, n_vertices // around - 1, radius=0.1, length=1.0)
    lam = vertices[:, 2].copy()
    basis = bspline(8, 3)
    z = basis.nodes
    rest = Motor.from_translation(np.c_[np.zeros((8, 2)), z])
    rng = np.random.default_rng(seed)
    start, end = rng.normal(size=(2, 8, 3)) * 0.35
    poses = []
    for a in np.linspace(0.0, 1.0, frames):  # an animation: every frame a new pose
        turns = (1 - a) * start + a * end
        posed = [rest[0] * Motor.from_rotvec(turns[0])]
        for j in range(1, 8):
            posed.append(posed[-1] * (rest[j - 1].inv() * rest[j]) * Motor.from_rotvec(turns[j]))
        poses.append(Motor.concatenate(posed))
    return vertices, lam, basis, rest, poses


def _lbs(points32, idx, w32, joint_mats):
    """Three numpy LBS formulations; returns the callables (same result)."""
    n = len(points32)

    def gather_einsum():
        m = joint_mats[idx]  # (V, 4, 3, 4)
        m = np.einsum("vk,vkij->vij", w32, m)  # (V, 3, 4)
        return np.einsum("vij,vj->vi", m[:, :, :3], points32) + m[:, :, 3]

    flat = joint_mats.reshape(len(joint_mats), 12)

    def gather_sum():
        m = flat[idx[:, 0]] * w32[:, 0, None]
        for c in range(1, 4):
            m += flat[idx[:, c]] * w32[:, c, None]
        m = m.reshape(n, 3, 4)
        return np.einsum("vij,vj->vi", m[:, :, :3], points32) + m[:, :, 3]

    def gather_sum_slabs(slab=4096):
        # the same in cache-sized slabs (as our kernel does), so the reference is not handicapped
        out = np.empty((n, 3), dtype=np.float32)
        for s in range(0, n, slab):
            sl = slice(s, min(s + slab, n))
            i, wv = idx[sl], w32[sl]
            m = flat[i[:, 0]] * wv[:, 0, None]
            for c in range(1, 4):
                m += flat[i[:, c]] * wv[:, c, None]
            m = m.reshape(-1, 3, 4)
            np.einsum("vij,vj->vi", m[:, :, :3], points32[sl], out=out[sl])
            out[sl] += m[:, :, 3]
        return out

    return gather_einsum, gather_sum, gather_sum_slabs


def run(quick: bool) -> list[dict]:
    from skins.spline_path import SplinePathDeformer

    n = 20_000 if quick else 100_000
    repeat = 5 if quick else 15
    vertices, lam, basis, rest, poses = _problem(n)
    posed = poses[-1]
    n = len(vertices)
    diag = float(np.linalg.norm(vertices.max(0) - vertices.min(0)))

    # LBS reference: the 4 non-zero cubic B-spline weights of each vertex, the keys as joints
    w = basis(lam)
    idx = np.argsort(-w, axis=1, kind="stable")[:, :4]
    w4 = np.take_along_axis(w, idx, axis=1)
    w32 = (w4 / w4.sum(axis=1, keepdims=True)).astype(np.float32)
    p32 = vertices.astype(np.float32)
    joint_mats = (posed * rest.inv()).as_matrix()[:, :3, :].astype(np.float32)
    variants = _lbs(p32, idx, w32, joint_mats)
    assert all(np.allclose(variants[0](), f(), atol=1e-5) for f in variants[1:])
    lbs = min(variants, key=lambda f: best_time(f, repeat=3))

    records = []
    for mode in ("keys", "path"):
        d = SplinePathDeformer.bind(vertices, lam, rest, basis, mode=mode)
        for p in poses:  # one pass: the grid settles to the animation's accuracy needs
            d.pose(p)
        frame = itertools.cycle(poses)  # a new pose every frame: the table is rebuilt each time
        # the machine is shared: alternate reference and ours so both see the same load
        t_lbs, t_fast = best_interleaved(lbs, lambda: d.pose(next(frame)), repeat)
        t_exact = best_time(lambda: d.pose(posed, exact=True), repeat=max(3, repeat // 3))
        err = max(float(np.linalg.norm(d.pose(p) - d.pose(p, exact=True), axis=1).max()) for p in poses) / diag
        tag = f"spline path {mode}, {n:,} vertices, 8 cubic keys"
        records.append(
            record(
                f"{tag}: fast frame",
                t_fast,
                "s",
                reference="numpy LBS float32 4 infl.",
                reference_value=t_lbs,
                goal=None if quick else 1.0,
                grid_nodes=len(d.grid),
                error_over_diag=err,
                bound_over_diag=d.last_error_bound / diag,
            )
        )
        records.append(
            record(f"{tag}: fast error / bbox diag", err, "", reference="1e-6 of diag", reference_value=1e-6, goal=1.0)
        )
        records.append(
            record(f"{tag}: exact frame", t_exact, "s", reference="numpy LBS float32 4 infl.", reference_value=t_lbs)
        )
    return records


if __name__ == "__main__":
    for r in run(quick=False):
        print(r)
