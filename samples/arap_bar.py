"""Bend a bar by 90° with an ARAP motor handle, the way an interactive drag does it.

The bar is an open square tube along x; its first ring is fixed and its last ring is a
motor handle. The handle motor is dragged from the identity to a quarter turn about z in a
few steps (log-space interpolation of motors); each step warm-starts ARAP from the previous
step's result, so a few iterations per step suffice. Prints one line per step and a summary.

    python samples/arap_bar.py [--steps 6] [--iterations 8]
"""

from __future__ import annotations

import argparse
import sys

import numpy as np

from rigkit import Motor
from skins.arap import ARAPDeformer


def bar_mesh(
    length: float = 4.0, width: float = 1.0, segments: int = 40, per_side: int = 5
) -> tuple[np.ndarray, np.ndarray]:
    """Open square tube (x from 0 to ``length``, cross-section ``width`` × ``width``).

    Rings of 4·``per_side`` vertices at ``segments`` + 1 stations; ring k holds vertices
    k·m … k·m + m − 1 (m = 4·``per_side``). Quads are split along alternating diagonals.
    """
    t = np.arange(per_side) / per_side
    h = width / 2
    corners = np.array([[-h, -h], [h, -h], [h, h], [-h, h]])
    ring = np.concatenate(
        [corners[k] + np.outer(t, corners[(k + 1) % 4] - corners[k]) for k in range(4)]
    )  # (m, 2) counter-clockwise in (y, z)
    m = len(ring)
    xs = np.linspace(0.0, length, segments + 1)
    vertices = np.column_stack([np.repeat(xs, m), np.tile(ring[:, 0], len(xs)), np.tile(ring[:, 1], len(xs))])
    k, j = np.meshgrid(np.arange(segments), np.arange(m), indexing="ij")
    a, b = k * m + j, k * m + (j + 1) % m
    c, d = a + m, b + m
    flip = ((k + j) % 2).astype(bool)
    t1 = np.where(flip[..., None], np.stack([a, b, d], -1), np.stack([a, b, c], -1))
    t2 = np.where(flip[..., None], np.stack([a, d, c], -1), np.stack([b, d, c], -1))
    faces = np.concatenate([t1.reshape(-1, 3), t2.reshape(-1, 3)])
    return vertices, faces


def quarter_turn(length: float) -> Motor:
    """The motor taking the bar's end ring to the end of a quarter circle of arc ``length``.

    The centreline x ↦ (r sin(x/r), r (1 − cos(x/r)), 0), r = 2·length/π, ends at (r, r, 0)
    heading +y: rotate a quarter turn about z, then translate (r, r − length, 0).
    """
    r = 2.0 * length / np.pi
    return Motor.from_rotvec([0.0, 0.0, np.pi / 2], translation=[r, r - length, 0.0])


def edge_stretch(rest: np.ndarray, posed: np.ndarray, faces: np.ndarray) -> float:
    """Largest relative change of an edge length (0 for an isometric deformation)."""
    e = np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]])
    l0 = np.linalg.norm(rest[e[:, 0]] - rest[e[:, 1]], axis=1)
    l1 = np.linalg.norm(posed[e[:, 0]] - posed[e[:, 1]], axis=1)
    return float(np.max(np.abs(l1 / l0 - 1.0)))


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=6, help="drag steps from rest to 90°")
    parser.add_argument("--iterations", type=int, default=8, help="ARAP iterations per step")
    args = parser.parse_args(argv)

    length = 4.0
    vertices, faces = bar_mesh(length)
    m = 20  # vertices per ring
    fixed = np.arange(m)
    handle = np.arange(len(vertices) - m, len(vertices))
    deformer = ARAPDeformer(vertices, faces, fixed=fixed, handles=handle)
    print(deformer)

    target = quarter_turn(length)
    result = None
    for step in range(1, args.steps + 1):
        motor = Motor.interpolate(Motor.identity(), target, step / args.steps)
        result = deformer.solve(motor, iterations=args.iterations, initial=result)
        e = result.energies
        print(
            f"step {step}: handle turned {90.0 * step / args.steps:5.1f}°, energy "
            f"{e[0]:.4g} -> {e[-1]:.4g} in {result.iterations} iterations"
        )

    assert result is not None
    posed = result.positions
    energies = result.energies
    end = posed[handle].mean(axis=0)
    print("summary:")
    print(f"  vertices {len(vertices)}, faces {len(faces)}, backend {deformer.backend}")
    print(
        f"  end-ring centre {np.round(end, 4).tolist()} (quarter circle: "
        f"{np.round(target.apply([length, 0.0, 0.0]), 4).tolist()})"
    )
    print(f"  largest edge stretch {100 * edge_stretch(vertices, posed, faces):.2f} %")
    print(f"  energy never increased: {bool(np.all(np.diff(energies) <= 1e-12 * energies[0]))}")
    print(f"  finite: {bool(np.isfinite(posed).all())}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
