"""Bend a bar inside a cage by turning the cage's motors, without moving a cage vertex (§VI).

A box-like cage (a subdivided, slightly inflated box) encloses a bar along z. Cage harmonic
coordinates are computed on a grid; the motors of the cage vertices in the upper half are
rotated about an axis through the bar's middle, blending smoothly into the identity below.
Prints the precomputation cost, the coordinates' properties and the bend.

    python samples/cage_bend.py [--resolution 56]
"""

from __future__ import annotations

import argparse

import numpy as np
import trimesh

from rigkit import Motor
from skins import CageDeformer


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--resolution", type=int, default=56)
    args = ap.parse_args(argv)
    box = trimesh.creation.box(extents=[1.0, 1.0, 4.4]).subdivide().subdivide()
    cage_v, cage_f = np.asarray(box.vertices), np.asarray(box.faces)
    bar = trimesh.creation.box(extents=[0.6, 0.6, 4.0]).subdivide().subdivide().subdivide()
    p = np.asarray(bar.vertices)
    d = CageDeformer(p, cage_v, cage_f, resolution=args.resolution)
    lam = np.asarray(d.coordinates)
    g = d.grid
    print(f"cage: {len(cage_v)} vertices; bar: {len(p)} vertices; grid {g.shape}, h = {g.spacing:.3f}")
    print(f"precompute: {g.seconds['total']:.2f} s ({g.n_interior} interior, {g.n_boundary} boundary nodes)")
    print(
        f"coordinates: min {lam.min():.2g}, |row sum - 1| <= {np.abs(lam.sum(1) - 1).max():.2g}, "
        f"linear precision error {np.linalg.norm(lam @ cage_v - p, axis=1).max():.3f}"
    )
    # rotate about the x axis through z = 0, smoothly ramped in over the upper half
    ramp = np.clip(cage_v[:, 2] / 2.2, 0, 1)[:, None]
    pivot = Motor.from_translation([0.0, 0.0, 0.0])
    motors = pivot * Motor.from_rotvec(ramp * [np.pi / 2, 0, 0]) * pivot.inv()
    posed = d.pose(motors)
    top = np.isclose(p[:, 2], 2.0)
    print(f"bar top centre: rest {p[top].mean(0).round(3)}, posed {posed[top].mean(0).round(3)}")
    print("cage vertices moved: 0 (the bend comes from the cage motors' rotations)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
