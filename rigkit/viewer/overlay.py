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
    cx, cz, half, y = ground_extent(lo, hi)
    step = nice_step(2 * float(max(hi[0] - lo[0], hi[2] - lo[2], hi[1] - lo[1])), 12)
    ticks = np.arange(-half, half + step / 2, step)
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


# The heat-map ramp: (position, RGB) stops, linear between them. The mesh shader's GLSL
# ramp is generated from these (shaders.heat_glsl) and the colour bar is drawn with
# heat_colors, so the bar shows exactly the colours on the mesh.
HEAT_STOPS = (
    (0.00, (0.19, 0.07, 0.23)),
    (0.25, (0.12, 0.56, 0.95)),
    (0.50, (0.30, 0.95, 0.45)),
    (0.75, (0.98, 0.75, 0.18)),
    (1.00, (0.74, 0.10, 0.05)),
)
SHADOW_STRENGTH = 0.55  # darkest contact shadow (fraction of the ground's light taken away)
TARGET_OUT = (0.92, 0.12, 0.16, 1.0)  # a target the chain cannot reach
TARGET_OTHER = (0.95, 0.62, 0.45, 1.0)  # the other chains' targets (not selected)
REACH = (0.95, 0.95, 1.0, 0.35)
CONE = (0.55, 0.95, 0.75, 0.7)
HINGE = (0.95, 0.55, 0.95, 0.9)
AXIS_GUIDE = {0: AXES[0], 1: AXES[1], 2: AXES[2]}


def heat_colors(t: np.ndarray) -> np.ndarray:
    """RGB (…, 3) of the heat-map ramp at ``t`` in [0, 1] (clamped), as the mesh shader draws it."""
    t = np.clip(np.asarray(t, float), 0.0, 1.0)
    xs = np.array([s for s, _ in HEAT_STOPS])
    rgb = np.array([c for _, c in HEAT_STOPS])
    return np.stack([np.interp(t, xs, rgb[:, k]) for k in range(3)], -1)


# What each heat-map field of the rig is, for the colour bar's caption.
FIELD_LABELS = {
    "lambda": "λ: harmonic chain parameter (0 fixed → 1 tip)",
    "parameter": "u: chain parameter of each vertex (0 root → 1 tip)",
    "share": "share: the chain deformer's part of each vertex (0 → 1)",
}


def field_label(name: str) -> str:
    """A readable caption for a rig field name (``harmonic_2`` → handle weight 2, ``tail.lambda`` …)."""
    chain, _, base = name.rpartition(".")
    if base in FIELD_LABELS:
        text = FIELD_LABELS[base]
    elif base.startswith("harmonic_") and base[9:].isdigit():
        text = f"harmonic weight of key {base[9:]} (0 → 1)"
    else:
        text = base
    return f"{chain}: {text}" if chain else text


def circle(center: np.ndarray, normal: np.ndarray, radius: float, n: int = 48) -> np.ndarray:
    """(2n, 3) segment endpoints of a circle of ``radius`` about ``center`` in the plane ⟂ ``normal``."""
    nrm = np.asarray(normal, float)
    nrm = nrm / max(float(np.linalg.norm(nrm)), 1e-300)
    a = np.cross(nrm, [1.0, 0.0, 0.0] if abs(nrm[0]) < 0.9 else [0.0, 1.0, 0.0])
    a /= np.linalg.norm(a)
    b = np.cross(nrm, a)
    t = np.linspace(0.0, 2 * np.pi, n + 1)
    p = np.asarray(center, float) + radius * (np.cos(t)[:, None] * a + np.sin(t)[:, None] * b)
    return np.stack([p[:-1], p[1:]], 1).reshape(-1, 3)


def sphere_lines(center: np.ndarray, radius: float, view_dir: np.ndarray | None = None) -> np.ndarray:
    """Segments of a wire sphere: three great circles, and the outline seen along ``view_dir``."""
    parts = [circle(center, e, radius) for e in np.eye(3)]
    if view_dir is not None:
        parts.append(circle(center, view_dir, radius, 96))
    return np.concatenate(parts)


def cone_lines(
    joints: np.ndarray, cone_degrees: float | None, hinges: tuple[int, ...] = ()
) -> tuple[np.ndarray, np.ndarray]:
    """Segments and colors of each joint's swing cone and hinge marks along a posed chain.

    At joint i (1 ≤ i < n) the cone opens around the direction of the bone coming into it
    (the parent bone's continuation) with half-angle ``cone_degrees``; its length is the
    next bone's. A hinge joint gets a half circle in the plane of its two bones.
    """
    j = np.asarray(joints, float).reshape(-1, 3)
    segs, cols = [], []
    if len(j) < 3:
        return np.zeros((0, 3)), np.zeros((0, 4))
    for i in range(1, len(j) - 1):
        d_in = j[i] - j[i - 1]
        d_out = j[i + 1] - j[i]
        L = float(np.linalg.norm(d_out))
        n_in = float(np.linalg.norm(d_in))
        if L < 1e-12 or n_in < 1e-12:
            continue
        axis = d_in / n_in
        if cone_degrees is not None and cone_degrees < 180:
            half = math.radians(cone_degrees)
            rim_c = j[i] + 0.6 * L * math.cos(half) * axis
            rim = circle(rim_c, axis, 0.6 * L * math.sin(half), 24)
            spokes = [j[i], rim[0], j[i], rim[12], j[i], rim[24], j[i], rim[36]]
            s = np.concatenate([rim, np.array(spokes)])
            segs.append(s)
            cols.append(np.broadcast_to(CONE, (len(s), 4)))
        if i in hinges:
            normal = np.cross(d_in, d_out)
            if np.linalg.norm(normal) < 1e-9 * L * n_in:
                normal = np.cross(axis, [0.0, 1.0, 0.0] if abs(axis[1]) < 0.9 else [1.0, 0.0, 0.0])
            s = circle(j[i], normal, 0.35 * L, 32)
            segs.append(s)
            cols.append(np.broadcast_to(HINGE, (len(s), 4)))
    if not segs:
        return np.zeros((0, 3)), np.zeros((0, 4))
    return np.concatenate(segs), np.concatenate(cols)


def ground_extent(lo: np.ndarray, hi: np.ndarray) -> tuple[float, float, float, float]:
    """(cx, cz, half, y) of the square ground under the box [lo, hi], as the grid lays it."""
    size = float(max(hi[0] - lo[0], hi[2] - lo[2], hi[1] - lo[1]))
    step = nice_step(2 * size, 12)
    half = step * math.ceil(1.2 * size / step)
    cx = step * round((lo[0] + hi[0]) / 2 / step)
    cz = step * round((lo[2] + hi[2]) / 2 / step)
    return cx, cz, half, float(lo[1])


def contact_shadow(
    positions: np.ndarray, extent: tuple[float, float, float, float], size: float, resolution: int = 128
) -> np.ndarray:
    """A soft contact shadow on the ground, (R, R) float32 darkness in [0, 1] (row = z, column = x).

    Each vertex darkens the ground cell under it by exp(-h / (0.08 size)), h its height above
    the ground: what touches the floor casts a dark core, what is lifted a faint one, so
    height reads. The footprint is the per-cell maximum (independent of mesh density), then
    blurred twice (a tight core and a wide penumbra).
    """
    from scipy.ndimage import gaussian_filter

    cx, cz, half, y0 = extent
    p = np.asarray(positions, float).reshape(-1, 3)
    h = np.maximum(p[:, 1] - y0, 0.0)
    w = np.exp(-h / (0.08 * max(size, 1e-9)))
    col = np.floor((p[:, 0] - (cx - half)) / (2 * half) * resolution).astype(np.int64)
    row = np.floor((p[:, 2] - (cz - half)) / (2 * half) * resolution).astype(np.int64)
    ok = (col >= 0) & (col < resolution) & (row >= 0) & (row < resolution) & (w > 1e-3)
    flat = np.zeros(resolution * resolution)
    np.maximum.at(flat, row[ok] * resolution + col[ok], w[ok])
    grid = flat.reshape(resolution, resolution)
    cell = 2 * half / resolution
    core = gaussian_filter(grid, max(0.01 * size / cell, 0.8))
    wide = gaussian_filter(grid, max(0.05 * size / cell, 2.0))
    shade = np.clip(0.6 * np.minimum(core * 2.0, 1.0) + 0.6 * np.minimum(wide * 2.5, 1.0), 0.0, 1.0)
    return (SHADOW_STRENGTH * shade).astype(np.float32)
