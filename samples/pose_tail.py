"""Pose the default character's tail and neck from Python and export the motion as glTF.

    python samples/pose_tail.py [OUT.glb]

The salamander's rig has six chains; its tail is a 12-joint chain (``tail_00`` →
``tail_11``). We move the tail's and the neck's IK targets, look at what one pose gives
(joint positions, fitted key motors, how far the mesh moved), then bake a short track
and write it as a morph-target animation.
"""

from __future__ import annotations

import sys

import numpy as np

import rigkit
from rigkit.rig.track import Track


def main(out: str = "pose_tail.glb") -> None:
    rig = rigkit.default_rig(detail=0.5)  # ~8k vertices: quick to build and to bake
    tip = rig.rest_targets["tail"]
    print(
        f"{rig.character.name}: {rig.character.n_vertices:,} vertices, chains {', '.join(rig.chain_names)}; "
        f"{len(rig.moved_vertices):,} vertices can move"
    )

    # One pose: lift the tail's tip and swing it to the side; nod the head (the neck is one
    # bone: its target swings about the neck's root).
    target = tip + np.array([0.15, 0.25, 0.10])
    neck = rig.binding("neck")
    nod = neck.rest_points[0] + rigkit.Motor.from_rotvec([0.25, 0.0, 0.0]).apply(
        neck.rest_effector - neck.rest_points[0]
    )
    pose = rig.pose({"tail": target, "neck": nod})
    moved = np.linalg.norm(pose.positions - rig.rest_positions, axis=1)
    still = np.setdiff1d(np.arange(len(moved)), rig.moved_vertices)
    tail = pose.chain("tail")
    print(
        f"pose: tail tip error {tail.error:.2e}, {len(tail.key_motors)} key motors, "
        f"mesh moved up to {moved.max():.3f} m, body untouched: {moved[still].max() == 0}"
    )
    print(f"last key motor of the tail: {tail.key_motors[-1]}")

    # A two-second track through three targets, baked at 15 fps and exported.
    track = Track([0.0, 1.0, 2.0], [tip, target, tip], interpolation="cubic")
    frames = rig.bake({"tail": track}, fps=15)
    report = rig.export(out, frames, encoding="morph")
    print(
        f"baked {len(frames.times)} frames ({frames.seconds_per_frame * 1e3:.1f} ms each) → {report.path} "
        f"({report.bytes / 1e6:.1f} MB, max error {report.max_error:.1e})"
    )


if __name__ == "__main__":
    main(*sys.argv[1:])
