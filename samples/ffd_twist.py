"""Twist a bar by 90° with CGA free-form deformation and with classic FFD (paper §V, Fig. 7).

The top layer of a 2×2×n lattice is rotated a quarter turn about the bar's axis. CGA-FFD
blends the lattice motors, so every cross-section turns rigidly; classic FFD moves the
control points to the same places and interpolates positions, so the bar's middle shrinks.
Prints the cross-section distortion of both (max relative change of pairwise distances).

    python samples/ffd_twist.py [--layers 3] [--n 10]
"""

from __future__ import annotations

import argparse

import numpy as np

from rigkit import Motor
from skins import FreeFormDeformer


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--layers", type=int, default=3, help="lattice layers along the bar")
    ap.add_argument("--n", type=int, default=10, help="points per cross-section side")
    args = ap.parse_args(argv)
    s = np.linspace(-0.5, 0.5, args.n)
    zs = np.linspace(0, 4, 4 * args.n)
    x, y, z = np.meshgrid(s, s, zs, indexing="ij")
    p = np.stack([x.ravel(), y.ravel(), z.ravel()], axis=1)
    ffd = FreeFormDeformer(p, (2, 2, args.layers))
    rotvec = np.zeros((2, 2, args.layers, 3))
    rotvec[:, :, -1, 2] = np.pi / 2
    motors = Motor.from_rotvec(rotvec)
    cga = ffd.pose(motors)
    classic = ffd.pose_classic(ffd.control_points(motors))
    print(f"bar: {len(p)} points, lattice {ffd.shape}, top layer turned 90°")
    print(f"{'z':>6} {'CGA-FFD':>10} {'classic':>10}   (cross-section distortion)")
    worst = [0.0, 0.0]
    for zz in zs[:: max(1, len(zs) // 8)]:
        sel = np.isclose(p[:, 2], zz)
        d0 = np.linalg.norm(p[sel][:, None] - p[sel][None], axis=-1)
        row = []
        for k, q in enumerate((cga, classic)):
            d1 = np.linalg.norm(q[sel][:, None] - q[sel][None], axis=-1)
            row.append(np.abs(d1 - d0).max() / d0.max())
            worst[k] = max(worst[k], row[-1])
        print(f"{zz:6.2f} {row[0]:10.2e} {row[1]:10.2e}")
    print(f"worst distortion: CGA-FFD {worst[0]:.2e}, classic FFD {worst[1]:.2e}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
