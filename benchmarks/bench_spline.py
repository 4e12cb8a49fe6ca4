"""Spline-path deformation (skins.spline_path) against compiled linear blend skinning, same run.

Mesh: a tube of 100,000 vertices (20,000 with ``--quick``), λ = height, bound to 8 cubic
B-spline key motors and posed by a forward-kinematics chain of turns. Reference: compiled
4-influence float64 linear blend skinning (`benchmarks.references.lbs`: per vertex gather four
joint 3×4 matrices, weighted sum, apply) on the same mesh, with the joints being the 8 keys
and each vertex's four non-zero cubic B-spline weights as its skin weights. Ours: one frame of
``SplinePathDeformer.pose`` (tabulated fast path, float64, the table rebuilt from the key
motors every frame; frames cycle through a 16-pose animation), timed in alternation with the
reference (best of rounds), and its largest error over the animation against the exact
per-vertex exp(Σ W log D), as a fraction of the bounding-box diagonal (goal ≤ 1e-6). The
speed goal (ratio ≤ 1.5) is for 100,000 vertices; at the quick size the per-frame table (a few
thousand exps, independent of the mesh size) weighs more and the ratio is only reported.
"""

from __future__ import annotations

import itertools
import runpy
from pathlib import Path

import numpy as np

from benchmarks._util import best_interleaved, best_time, record
from benchmarks.references import influences, joint_matrices, lbs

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


def run(quick: bool) -> list[dict]:
    from skins.spline_path import SplinePathDeformer

    n = 20_000 if quick else 100_000
    repeat = 5 if quick else 15
    vertices, lam, basis, rest, poses = _problem(n)
    posed = poses[-1]
    n = len(vertices)
    diag = float(np.linalg.norm(vertices.max(0) - vertices.min(0)))

    # LBS reference: the 4 non-zero cubic B-spline weights of each vertex, the keys as joints
    joints, w4 = influences(basis(lam), 4)
    mats = joint_matrices(posed * rest.inv())
    out = np.empty_like(vertices)

    def lbs4():
        return lbs(vertices, joints, w4, mats, out)

    records = []
    for mode in ("keys", "path"):
        d = SplinePathDeformer.bind(vertices, lam, rest, basis, mode=mode)
        for p in poses:  # one pass: the grid settles to the animation's accuracy needs
            d.pose(p)
        frame = itertools.cycle(poses)  # a new pose every frame: the table is rebuilt each time
        # the machine is shared: alternate reference and ours so both see the same load
        t_fast, t_lbs = best_interleaved(lambda: d.pose(next(frame)), lbs4, repeat)
        t_exact, t_lbs_x = best_interleaved(lambda: d.pose(posed, exact=True), lbs4, max(3, repeat // 3))
        err = max(float(np.linalg.norm(d.pose(p) - d.pose(p, exact=True), axis=1).max()) for p in poses) / diag
        root, logs = d.key_logs(posed)
        t_table = best_time(lambda: d._build_table(root, logs), repeat=repeat)
        tag = f"spline path {mode}, {n:,} vertices, 8 cubic keys"
        records.append(
            record(
                f"{tag}: fast frame",
                t_fast,
                "s",
                reference="compiled LBS float64 4 infl.",
                reference_value=t_lbs,
                goal=None if quick else 1.5,
                grid_nodes=len(d.grid),
                error_over_diag=err,
                bound_over_diag=d.last_error_bound / diag,
            )
        )
        records.append(
            record(f"{tag}: fast error / bbox diag", err, "", reference="1e-6 of diag", reference_value=1e-6, goal=1.0)
        )
        records.append(
            record(
                f"{tag}: exact frame", t_exact, "s", reference="compiled LBS float64 4 infl.", reference_value=t_lbs_x
            )
        )
        records.append(record(f"{tag}: table build ({len(d.grid)} nodes, part of the frame)", t_table, "s"))
    return records


if __name__ == "__main__":
    for r in run(quick=False):
        print(r)
