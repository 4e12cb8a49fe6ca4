"""Twist a bar by 90° with CGA free-form deformation and with classic FFD (paper §V, Fig. 7).

The top layer of a 2×2×n lattice is rotated a quarter turn about the bar's axis. CGA-FFD
blends the lattice motors, so every cross-section turns rigidly; classic FFD moves the
control points to the same places and interpolates positions, so the bar's middle shrinks.
Prints the cross-section distortion of both (max relative change of pairwise distances).

With ``--mesh FILE`` (OBJ, PLY, STL or OFF, read by :func:`rigkit.geometry.mesh.load_mesh`)
that mesh is twisted instead, about the z axis of its bounding box, and the distortion is
the largest relative change of an edge length.

    python samples/ffd_twist.py [--layers 3] [--n 10] [--mesh FILE]
"""

from __future__ import annotations

import argparse

import numpy as np

from rigkit import Motor
from rigkit.geometry.mesh import load_mesh
from skins import FreeFormDeformer


def _twist_motors(ffd: FreeFormDeformer) -> Motor:
    """The top layer of the lattice turned a quarter turn about the box's vertical centre line."""
    lo, hi = ffd.box
    centre = Motor.from_translation([(lo[0] + hi[0]) / 2, (lo[1] + hi[1]) / 2, 0.0])
    rotvec = np.zeros((*ffd.shape, 3))
    rotvec[:, :, -1, 2] = np.pi / 2
    return centre * Motor.from_rotvec(rotvec) * centre.inv()


def twist_file(path: str, layers: int) -> int:
    v, f = load_mesh(path)
    ffd = FreeFormDeformer(v, (2, 2, layers))
    motors = _twist_motors(ffd)
    cga = ffd.pose(motors)
    classic = ffd.pose_classic(ffd.control_points(motors))
    edges = np.unique(np.sort(f[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2), axis=1), axis=0)

    def distortion(q: np.ndarray) -> float:
        rest = np.linalg.norm(v[edges[:, 0]] - v[edges[:, 1]], axis=1)
        posed = np.linalg.norm(q[edges[:, 0]] - q[edges[:, 1]], axis=1)
        keep = rest > 0
        return float(np.max(np.abs(posed[keep] - rest[keep]) / rest[keep]))

    print(f"mesh: {path}: {len(v)} vertices, {len(f)} triangles, lattice {ffd.shape}, top layer turned 90°")
    print(f"worst edge distortion: CGA-FFD {distortion(cga):.2e}, classic FFD {distortion(classic):.2e}")
    return 0


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--layers", type=int, default=3, help="lattice layers along the bar")
    ap.add_argument("--n", type=int, default=10, help="points per cross-section side")
    ap.add_argument("--mesh", metavar="FILE", help="twist this mesh (OBJ, PLY, STL or OFF) instead of the bar")
    args = ap.parse_args(argv)
    if args.mesh:
        return twist_file(args.mesh, args.layers)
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
