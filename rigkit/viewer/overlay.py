"""Pure-numpy geometry of the preview.

Its palette, the overlay lines (ground grid, rig) and which faces may be culled.

Segments come as (2N, 3) endpoint arrays with (2N, 4) RGBA colors, for ``GL_LINES``.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from rigkit.geometry.mesh import weld

# The preview's palette (RGBA in [0, 1]); sizes in pixels.
BACKGROUND = (0.56, 0.59, 0.64, 1.0)  # light slate: dark skins and light clay both stand out
MATERIAL = (0.80, 0.64, 0.53, 1.0)
WIRE = (0.08, 0.08, 0.10, 0.55)
JOINT = (0.98, 0.93, 0.55, 1.0)
TARGET = (1.0, 0.45, 0.10, 1.0)
TARGET_ACTIVE = (1.0, 0.85, 0.15, 1.0)
TARGET_SIZE = 18.0  # pixels (diameter); the pick radius follows it
JOINT_SIZE = 9.0
BONE = (0.98, 0.93, 0.55, 1.0)
PATH = (0.30, 0.85, 0.95, 1.0)
AXES = ((0.95, 0.25, 0.2, 1.0), (0.3, 0.9, 0.3, 1.0), (0.3, 0.45, 1.0, 1.0))


def nice_step(length: float, cells: int = 10) -> float:
    """A grid spacing of 1, 2 or 5 × 10^k giving about ``cells`` cells over ``length``."""
    raw = max(length, 1e-9) / cells
    k = math.floor(math.log10(raw))
    for m in (1.0, 2.0, 5.0, 10.0):
        if m * 10**k >= raw:
            return m * 10**k
    return 10.0 ** (k + 1)  # pragma: no cover


def grid_lines(lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Segments (2N, 3) and colors (2N, 4) of a ground grid under the box [lo, hi] (y up)."""
    size = float(max(hi[0] - lo[0], hi[2] - lo[2], hi[1] - lo[1]))
    step = nice_step(2 * size, 12)
    half = step * math.ceil(1.2 * size / step)
    cx = step * round((lo[0] + hi[0]) / 2 / step)
    cz = step * round((lo[2] + hi[2]) / 2 / step)
    ticks = np.arange(-half, half + step / 2, step)
    y = float(lo[1])
    n = len(ticks)
    seg = np.empty((2 * n, 2, 3))
    seg[:n, 0] = np.stack([cx + ticks, np.full(n, y), np.full(n, cz - half)], 1)
    seg[:n, 1] = np.stack([cx + ticks, np.full(n, y), np.full(n, cz + half)], 1)
    seg[n:, 0] = np.stack([np.full(n, cx - half), np.full(n, y), cz + ticks], 1)
    seg[n:, 1] = np.stack([np.full(n, cx + half), np.full(n, y), cz + ticks], 1)
    colors = np.empty((2 * n, 2, 4))
    colors[:] = (0.30, 0.32, 0.37, 0.45)
    colors[np.flatnonzero(np.abs(cx + ticks) < step / 2), :] = (0.35, 0.40, 0.95, 0.8)  # the x = 0 line (along z)
    colors[n + np.flatnonzero(np.abs(cz + ticks) < step / 2), :] = (0.95, 0.35, 0.35, 0.8)  # z = 0 (along x)
    return seg.reshape(-1, 3), colors.reshape(-1, 4)


def motor_matrices(motors: Any) -> np.ndarray:
    """(K, 4, 4) rigid matrices of key motors given as a Motor or as matrices."""
    if motors is None:
        return np.zeros((0, 4, 4))
    m = np.asarray(motors.as_matrix(), float) if hasattr(motors, "as_matrix") else np.asarray(motors, float)
    return m.reshape(-1, 4, 4)


def key_frames(key_motors: Any, path: np.ndarray | None, parameters: np.ndarray | None = None) -> np.ndarray:
    """World frames (K, 4, 4) to draw key motors at.

    Each frame has its key's rotation, placed where the key sits on the posed spline path.

    The rig's key motors are relative to the rest pose (identity at rest), so their
    translations are not positions. Key j sits at chain parameter ξ_j (``parameters``; the
    Greville abscissae for B-spline keys; uniform j/(K-1) when not given); ``path`` holds
    the posed path at uniform parameters in [0, 1]. Without a path the motors' own
    translations are used.
    """
    m = motor_matrices(key_motors).copy()
    if len(m) == 0 or path is None or len(path) < 2:
        return m
    p = np.asarray(path, float)
    xi = np.linspace(0.0, 1.0, len(m)) if parameters is None else np.clip(np.asarray(parameters, float), 0, 1)
    u = np.linspace(0.0, 1.0, len(p))
    m[:, :3, 3] = np.stack([np.interp(xi, u, p[:, k]) for k in range(3)], 1)
    return m


def overlay_lines(
    joints: np.ndarray | None, key_motors: Any, path: np.ndarray | None, axis_length: float
) -> tuple[np.ndarray, np.ndarray]:
    """Segments and colors of the rig overlay: bones, key-motor axes, the spline path."""
    parts, colors = [], []
    if joints is not None and len(joints) > 1:
        j = np.asarray(joints, float)
        parts.append(np.stack([j[:-1], j[1:]], 1).reshape(-1, 3))
        colors.append(np.broadcast_to(BONE, (len(parts[-1]), 4)))
    m = motor_matrices(key_motors)
    if len(m):
        origin = m[:, :3, 3]
        axes = m[:, :3, :3].transpose(0, 2, 1)  # rows = the x, y, z axes
        seg = np.stack([np.repeat(origin[:, None], 3, 1), origin[:, None] + axis_length * axes], 2)
        parts.append(seg.reshape(-1, 3))
        rgb = np.array(AXES)
        colors.append(np.repeat(np.tile(rgb, (len(m), 1)), 2, 0))
    if path is not None and len(path) > 1:
        p = np.asarray(path, float)
        parts.append(np.stack([p[:-1], p[1:]], 1).reshape(-1, 3))
        colors.append(np.broadcast_to(PATH, (len(parts[-1]), 4)))
    if not parts:
        return np.zeros((0, 3)), np.zeros((0, 4))
    return np.concatenate(parts), np.concatenate(colors)


def cull_side(vertices: np.ndarray, faces: np.ndarray) -> str | None:
    """Which faces can be skipped when drawing.

    ``"back"`` for a closed, consistently oriented surface with outward (counter-clockwise)
    faces, ``"front"`` for one that is inside out, ``None`` when the surface has a border
    or inconsistent orientation (its inside can show, so both sides are drawn).

    Closed and consistent: after welding equal positions (UV seams split vertices), every
    directed edge (a, b) occurs once and so does its reverse (b, a). Outward: the signed
    volume Σ p0 · (p1 × p2) / 6 is positive.
    """
    w = weld(vertices, faces)
    f = np.asarray(w.faces, np.int64)
    f = f[(f[:, 0] != f[:, 1]) & (f[:, 1] != f[:, 2]) & (f[:, 2] != f[:, 0])]
    if len(f) == 0:
        return None
    a = f.reshape(-1)
    b = f[:, [1, 2, 0]].reshape(-1)
    n = len(w.vertices)
    directed = np.sort(a * n + b)
    if np.any(directed[1:] == directed[:-1]):
        return None  # an edge used twice the same way: non-manifold or flipped faces
    if not np.array_equal(directed, np.sort(b * n + a)):
        return None  # some edge has no reverse: a border
    p = np.asarray(w.vertices, float)
    volume = float(np.einsum("ij,ij->i", p[f[:, 0]], np.cross(p[f[:, 1]], p[f[:, 2]])).sum()) / 6.0
    if volume == 0.0:
        return None
    return "back" if volume > 0 else "front"
