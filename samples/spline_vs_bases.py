"""Bend a cylinder along an S-shaped path with each spline-path basis (paper Figs. 2–4).

A tube along z is bound to key motors with λ = z / length. The target is an S-curve in the
xz-plane (curvature κ(s) = κ₀ sin(2πs/L), the tube's frames carried along it). For each
basis — linear, quadratic Lagrange, cubic Bézier, cubic B-spline — and each deformer mode,
the key motors are fitted by least squares to the target sampled at 25 "joints"
(:func:`skins.fit.fit_key_motors`): in "keys" mode the relative motors D(λ) = frame(λ) ×
rest frame(λ)⁻¹ with identity rest keys, in "path" mode the absolute frames, with rest keys
fitted to the straight tube's frames. The tube is posed by :class:`skins.SplinePathDeformer`
and one line reports how closely the bent centreline and surface follow the target tube,
and how far the fast tabulated path is from the exact per-vertex exp.

    python samples/spline_vs_bases.py [--around 48] [--along 200]
"""

from __future__ import annotations

import argparse
import sys
import time

import numpy as np

from rigkit import Motor
from skins.bases import bezier, bspline, lagrange, linear
from skins.fit import fit_key_motors
from skins.spline_path import SplinePathDeformer


def tube_mesh(
    around: int = 32, along: int = 64, radius: float = 0.1, length: float = 1.0
) -> tuple[np.ndarray, np.ndarray]:
    """Open cylinder of ``around`` × (``along`` + 1) vertices on z ∈ [0, length].

    Ring k (z = k·length/along) holds vertices k·around … k·around + around − 1; each quad
    is split into two counter-clockwise triangles (outward normals).
    """
    phi = 2.0 * np.pi * np.arange(around) / around
    z = np.linspace(0.0, length, along + 1)
    vertices = np.column_stack(
        [np.tile(radius * np.cos(phi), len(z)), np.tile(radius * np.sin(phi), len(z)), np.repeat(z, around)]
    )
    k, j = np.meshgrid(np.arange(along), np.arange(around), indexing="ij")
    a, b = k * around + j, k * around + (j + 1) % around
    c, d = a + around, b + around
    faces = np.concatenate([np.stack([a, b, d], -1).reshape(-1, 3), np.stack([a, d, c], -1).reshape(-1, 3)])
    return vertices, faces


def s_curve(lam: np.ndarray, length: float = 1.0, kappa: float = 6.0) -> Motor:
    """Frames along the S-curve at arc-length fractions ``lam``: rotation by the tangent angle
    φ(s) = κ₀ L (1 − cos(2πs/L)) / 2π about y, at the curve point (integrated numerically)."""
    s = np.linspace(0.0, length, 4001)
    angle = kappa * length * (1.0 - np.cos(2.0 * np.pi * s / length)) / (2.0 * np.pi)
    ds = np.diff(s)
    mid = 0.5 * (angle[1:] + angle[:-1])
    x = np.r_[0.0, np.cumsum(np.sin(mid) * ds)]
    z = np.r_[0.0, np.cumsum(np.cos(mid) * ds)]
    at = np.asarray(lam) * length
    rot = np.c_[np.zeros_like(at), np.interp(at, s, angle), np.zeros_like(at)]
    pos = np.c_[np.interp(at, s, x), np.zeros_like(at), np.interp(at, s, z)]
    return Motor.from_rotvec(rot, pos)


def compare(around: int = 48, along: int = 200, joints: int = 25) -> list[dict]:
    """Pose the tube with every basis; one summary dict per basis."""
    vertices, faces = tube_mesh(around, along)
    lam = vertices[:, 2].copy()
    rings = np.arange(along + 1) * around  # one vertex per ring, for the centreline
    joint_lam = np.linspace(0.0, 1.0, joints)
    rest_joints = Motor.from_translation(np.c_[np.zeros((joints, 2)), joint_lam])
    relative = s_curve(joint_lam) * rest_joints.inv()  # D(λ) = posed frame × rest frame⁻¹
    target = s_curve(lam[rings])
    flat = vertices * [1.0, 1.0, 0.0]  # each vertex in its ring's rest frame
    target_surface = s_curve(lam).apply(flat)
    rows = []
    for mode in ("keys", "path"):
        for basis in (linear(), lagrange(2), bezier(3), bspline(8, 3)):
            if mode == "keys":  # identity rest keys: the posed keys are the relative ones
                fit = fit_key_motors(relative, basis=basis, parameters=joint_lam)
                rest_keys = Motor.identity(len(basis))
            else:
                fit = fit_key_motors(s_curve(joint_lam), basis=basis, parameters=joint_lam)
                rest_keys = fit_key_motors(rest_joints, basis=basis, parameters=joint_lam).keys
            rows.append(
                _pose_row(
                    vertices, faces, lam, basis, mode, fit, rest_keys, target.translation, target_surface, along, around
                )
            )
    return rows


def _pose_row(vertices, faces, lam, basis, mode, fit, rest_keys, target_centre, target_surface, along, around) -> dict:
    deformer = SplinePathDeformer.bind(vertices, lam, rest_keys, basis, mode=mode, faces=faces)
    deformer.pose(fit.keys)  # the first frame settles the grid; time the second
    t0 = time.perf_counter()
    fast = deformer.pose(fit.keys)
    t_fast = time.perf_counter() - t0
    exact = deformer.pose(fit.keys, exact=True)
    ring_centre = exact.reshape(along + 1, around, 3).mean(axis=1)
    return {
        "basis": repr(basis).removeprefix("Basis(").split(",")[0],
        "mode": mode,
        "keys": len(basis),
        "fit_rms": fit.rms,
        "centreline_error": float(np.linalg.norm(ring_centre - target_centre, axis=1).max()),
        "surface_error": float(np.linalg.norm(exact - target_surface, axis=1).max()),
        "fast_error": float(np.linalg.norm(fast - exact, axis=1).max()),
        "fast_bound": deformer.last_error_bound,
        "ms_per_frame": 1e3 * t_fast,
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--around", type=int, default=48, help="vertices per ring")
    parser.add_argument("--along", type=int, default=200, help="segments along the tube")
    args = parser.parse_args(argv)
    rows = compare(args.around, args.along)
    print(f"tube: {args.around * (args.along + 1)} vertices; target: S-curve, 25 fitted joints")
    print(
        f"{'basis':<20} {'mode':<5} {'keys':>4} {'fit rms':>9} {'centreline err':>14} {'surface err':>11} "
        f"{'fast err':>9} {'bound':>9} {'ms/frame':>8}"
    )
    for r in rows:
        print(
            f"{r['basis']:<20} {r['mode']:<5} {r['keys']:>4} {r['fit_rms']:>9.2e} "
            f"{r['centreline_error']:>14.4f} {r['surface_error']:>11.4f} {r['fast_error']:>9.1e} "
            f"{r['fast_bound']:>9.1e} {r['ms_per_frame']:>8.2f}"
        )
    best = min(rows, key=lambda r: r["centreline_error"])
    print(
        f"closest to the S-curve: {best['basis']}, {best['mode']} mode "
        f"({best['centreline_error']:.4f} of a unit length)"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
