"""The two rig deformers side by side on the same IK pose.

    python samples/spline_vs_harmonic.py [--png DIR]

``spline``: every vertex follows the spline path of the key motors at its own parameter
(a harmonic field λ mapped onto the chain). ``harmonic``: harmonic coordinates over one
handle per key motor, each handle moved by the path's motion at its key. Both leave the
body untouched and follow the chain; they differ between the keys, where the spline path
is smooth and the harmonic blend lets each handle band move rigidly. With ``--png`` a
picture of each pose is rendered (needs OpenGL: Mesa's EGL or a display).
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

import rigkit


def main(argv: list[str] | None = None) -> dict:
    args = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    args.add_argument("--png", metavar="DIR", help="also render each pose to DIR/<deformer>.png")
    opts = args.parse_args(argv)

    rig = rigkit.default_rig(detail=0.5)
    target = rig.rest_targets["tail"] + np.array([-0.2, 0.35, 0.25])  # curl the tail up and over
    poses = {}
    for name in rig.deformers:
        poses[name] = rig.pose({"tail": target}, deformer=name)
    a, b = poses["spline"].positions, poses["harmonic"].positions
    diff = np.linalg.norm(a - b, axis=1)
    diag = rig.character.diagonal
    for name, p in poses.items():
        # how well the deformed tail follows the solved chain: distance of each joint to
        # the nearest deformed vertex's centre line sample (the drawn path)
        off = np.min(np.linalg.norm(p.path[:, None] - p.joints[None], axis=2), axis=0).max()
        print(f"{name:9s} tip error {p.error:.1e}  path-to-joints {off / diag:.3f} of the diagonal")
    print(f"spline vs harmonic: mean {diff.mean() / diag:.4f}, max {diff.max() / diag:.4f} of the diagonal")
    if opts.png:
        from rigkit.viewer.offscreen import Snapshot, render_png

        out = Path(opts.png)
        out.mkdir(parents=True, exist_ok=True)
        for name, p in poses.items():
            rig.set_deformer(name)
            render_png(Snapshot.of_rig(rig, p), out / f"{name}.png", (960, 540))
            print(f"wrote {out / f'{name}.png'}")
    return {"mean": float(diff.mean() / diag), "max": float(diff.max() / diag)}


if __name__ == "__main__":
    main()
