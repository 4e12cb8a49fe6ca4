"""A stretchy tail beside the rigid one, and a stretchy twisted one: the same target, beyond reach.

    python samples/stretchy_tail.py [--png FILE] [--stretch 1.6] [--volume preserve]

The salamander's tail is pulled to 1.4 times its length. The rigid chain stops straight at
full reach, short of the target; with ``stretch`` its bones grow up to the limit, the tail
reaches the target and, with ``volume = "preserve"``, thins across by 1/sqrt(stretch); the
third variant is stretchy and twisted half a turn from root to tip (its skin pattern turns).
Prints, per variant, the tip's distance to the target, the tail's length and its thickness
halfway along, both relative to rest. With ``--png`` the variants are rendered side by side
from one camera (needs OpenGL: Mesa's EGL or a display).

Each variant is one entry of ``VARIANTS``: a label and a function that sets the rig up and
poses it for the target; add one there to show another kind of chain beside these.
"""

from __future__ import annotations

import argparse
from collections.abc import Callable
from pathlib import Path

import numpy as np

import rigkit
from rigkit.algebra import Motor
from rigkit.rig import Pose, Rig, StretchSpec, TwistSpec

CHAIN = "tail"
REACH = 1.4  # the target's distance from the tail's root, in tail lengths


def rigid(rig: Rig, target: np.ndarray, options: argparse.Namespace) -> Pose:
    """Today's chain: rigid bones, straight at full reach."""
    rig.set_stretch(CHAIN, None)
    return rig.pose({CHAIN: target})


def stretchy(rig: Rig, target: np.ndarray, options: argparse.Namespace) -> Pose:
    """The bones stretch toward the target, up to ``--stretch``."""
    rig.set_stretch(CHAIN, StretchSpec(max=options.stretch, volume=options.volume))
    try:
        return rig.pose({CHAIN: target})
    finally:
        rig.set_stretch(CHAIN, None)


def twisted(rig: Rig, target: np.ndarray, options: argparse.Namespace) -> Pose:
    """Stretchy and twisted half a turn from root to tip: the same length and thickness, turned."""
    rig.set_twist(CHAIN, TwistSpec(start=0.0, end=180.0))
    try:
        return stretchy(rig, target, options)
    finally:
        rig.set_twist(CHAIN, None)


#: label → how to pose it; the pictures show them left to right
VARIANTS: dict[str, Callable[[Rig, np.ndarray, argparse.Namespace], Pose]] = {
    "rigid": rigid,
    "stretchy": stretchy,
    "twisted": twisted,
}


def thickness(positions: np.ndarray, rig: Rig, u: float, axis: np.ndarray) -> float:
    """Mean distance, across ``axis``, of the tail's vertices near chain parameter ``u`` from their centre."""
    b = rig.binding(CHAIN)
    near = b.region[np.abs(b.u - u) < 0.03]
    off = positions[near] - positions[near].mean(axis=0)
    across = off - np.outer(off @ axis, axis)
    return float(np.linalg.norm(across, axis=1).mean())


def _axis(points: np.ndarray) -> np.ndarray:
    """The unit direction from a chain's root to its effector."""
    d = points[-1] - points[0]
    return d / np.linalg.norm(d)


def main(argv: list[str] | None = None) -> dict[str, dict[str, float]]:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--png", metavar="FILE", help="render the variants side by side to FILE (.png)")
    ap.add_argument("--stretch", type=float, default=1.6, help="the most the bones may stretch by (default 1.6)")
    ap.add_argument("--volume", default="preserve", choices=("preserve", "none", "bulge"), help="volume mode")
    opts = ap.parse_args(argv)

    rig = rigkit.default_rig(detail=0.5)
    b = rig.binding(CHAIN)
    root = b.rest_points[0]
    reach = rig.rest_targets[CHAIN] - root
    # straight out from the root along the rest tip's direction, lifted a little
    direction = Motor.from_rotvec([0.25, 0.0, 0.0]).apply_vector(reach / np.linalg.norm(reach))
    target = root + REACH * b.chain.length * direction
    rest_len = b.chain.length
    rest_axis = reach / np.linalg.norm(reach)
    rest_thick = thickness(rig.rest_positions, rig, 0.6, rest_axis)
    poses, report = {}, {}
    for label, pose_it in VARIANTS.items():
        p = pose_it(rig, target, opts)
        c = p.chain(CHAIN)
        length = float(np.linalg.norm(np.diff(c.points[: len(b.joint_ids)], axis=0), axis=1).sum())
        b_len = float(np.linalg.norm(np.diff(b.rest_points[: len(b.joint_ids)], axis=0), axis=1).sum())
        report[label] = {
            "miss": float(c.error / rest_len),
            "length": length / b_len,
            "thickness": thickness(p.positions, rig, 0.6, _axis(c.points)) / rest_thick,
            "stretch": float(c.scale),
        }
        r = report[label]
        print(
            f"{label:9s} stretch {r['stretch']:.3f}  tip misses the target by {r['miss']:.3f} tail lengths  "
            f"length x{r['length']:.3f}  thickness at 60% x{r['thickness']:.3f}"
        )
        poses[label] = p
    if opts.png:
        from rigkit.atomic import write_bytes_atomic
        from rigkit.images import encode_png
        from rigkit.viewer.camera import OrbitCamera
        from rigkit.viewer.offscreen import Snapshot, render

        size = (800, 600)
        camera = OrbitCamera(*size)
        camera.look_broadside(rig.rest_positions)
        camera.frame_points(np.concatenate([p.positions for p in poses.values()]))
        pictures = [render(Snapshot.of_rig(rig, p), size, camera=camera) for p in poses.values()]
        out = Path(opts.png)
        write_bytes_atomic(out, encode_png(np.concatenate(pictures, axis=1)))
        print(f"wrote {out}: {', '.join(VARIANTS)} from left to right")
    return report


if __name__ == "__main__":
    main()
