"""The embedded default character: a procedural fire salamander with a long tail to pose.

Everything is generated in code, deterministically (same bytes on every run), in float64:

- the body — snout, head, neck, torso and a 0.77 m tapering tail, 1.3 m in all — is one closed tube
  (a watertight genus-0 surface: one pole at the snout, one at the tail tip, no seam);
- four sprawling legs, each a closed tube with four toes (closed tubes too), sunk into
  the body: separate connected components, as in most game characters;
- UVs: along the body u runs from snout (0) to tail tip (1); around it v = |θ|/π runs
  from the dorsal midline (0) to the belly (1) on *both* sides, so the texture is
  mirrored left/right (as the animal is) and the mesh needs no UV seam. The body uses
  v ∈ [0, 0.75] of the texture, legs and toes the strip v ∈ [0.766, 0.984] (gutters
  between keep texture filtering from bleeding across regions);
- a base-colour texture (black skin with yellow blotches, grey belly, black eyes) and a
  glossy dielectric material;
- a skeleton ``root`` (pelvis) → ``spine_01..03`` → ``neck`` → ``head``, the tail chain
  ``tail_00..tail_11`` (12 joints, :data:`DEFAULT_CHAIN`) and three joints per leg;
- linear-blend skin weights: each tube ring is split between the joints whose bone
  segments it lies on, with a smoothstep ramp across every joint (at most two
  influences per vertex, a partition of unity, C¹ along the body).

Rest pose: standing on the ground (y = 0), facing +Z, the tail lying extended behind with
a gentle bend to the animal's left (+X), so that IK has to bend it.

Vertex count ≈ 33,000 · detail² (``detail=1.75`` gives about 100,000).
"""

from __future__ import annotations

import numbers
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from rigkit.algebra import rigid_matrix
from rigkit.cache import memoized
from rigkit.errors import InputError
from rigkit.geometry.mesh import vertex_normals
from rigkit.images import encode_png
from rigkit.model import Character, Material, PrimitiveRange, Skeleton

__all__ = [
    "DEFAULT_CHAIN",
    "CreatureArrays",
    "character_arrays",
    "check_detail",
    "creature_arrays",
    "default_character",
    "detail_for_vertices",
]

#: The long limb to pose: (first joint, tip joint) of the tail chain.
DEFAULT_CHAIN = ("tail_00", "tail_11")

_UP = np.array([0.0, 1.0, 0.0])
_TAIL_JOINTS = 12
_LENGTH = 1.30  # snout to tail tip along the body axis, metres
_TEX_W, _TEX_H = 1024, 512
# Texture layout (rows): body v in [0, _BODY_V), then the legs' strip [_LEG_V0, _LEG_V1].
# Gutters of _GUTTER texels replicate the edge texels of each region, and the last rows
# replicate the body's dorsal row, so that bilinear and mipmap filtering (with the
# default REPEAT wrap) never mixes regions along the belly and back midlines.
_GUTTER = 4
_BODY_V = 0.75
_LEG_V0 = _BODY_V + 2 * _GUTTER / _TEX_H
_LEG_V1 = 1.0 - 2 * _GUTTER / _TEX_H

# Body axis profile, by arc length s from the snout (metres): half-width, half-height,
# and the centre line's height above the ground and lateral offset.
_S_KNOTS = np.array([0.00, 0.04, 0.08, 0.12, 0.15, 0.20, 0.30, 0.40, 0.47, 0.55, 0.75, 0.95, 1.15, 1.30])
_HALF_W = np.array([0.032, 0.050, 0.058, 0.052, 0.042, 0.052, 0.062, 0.060, 0.051, 0.038, 0.026, 0.017, 0.009, 0.004])
_HALF_H = np.array([0.015, 0.025, 0.031, 0.033, 0.033, 0.039, 0.043, 0.043, 0.040, 0.037, 0.030, 0.020, 0.011, 0.005])
_Y = np.array([0.077, 0.083, 0.088, 0.088, 0.086, 0.082, 0.078, 0.077, 0.076, 0.070, 0.045, 0.024, 0.013, 0.006])
_X = np.array([0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.012, 0.040, 0.078, 0.115])
_SNOUT_CAP, _TIP_CAP = 0.030, 0.008

# Joint positions along the body axis (arc length from the snout).
_AXIS_JOINTS = {"head": 0.125, "neck": 0.165, "spine_03": 0.215, "spine_02": 0.30, "spine_01": 0.385, "root": 0.46}
_TAIL_START, _TAIL_END = 0.53, _LENGTH - 0.006

_EYE_S, _EYE_THETA, _EYE_R, _EYE_H = 0.058, 0.95, 0.0095, 0.0085
_MOUTH_THETA = 1.95


@dataclass(frozen=True)
class CreatureArrays:
    """The default character as plain arrays (what :func:`default_character` wraps).

    Examples
    --------
    >>> a = creature_arrays(0.25)
    >>> a.vertices.shape, a.faces.shape, a.texture.shape
    ((2402, 3), (4720, 3), (512, 1024, 3))
    >>> len(a.joint_names), a.joints.shape, a.components[0][0]
    (30, (2402, 4), 'body')
    """

    vertices: np.ndarray  # (V, 3) float64
    normals: np.ndarray  # (V, 3) float64
    uvs: np.ndarray  # (V, 2) float64, in [0, 1]
    faces: np.ndarray  # (F, 3) int64, counter-clockwise seen from outside
    components: tuple[tuple[str, int, int], ...]  # (name, vertex_start, vertex_stop)
    joint_names: tuple[str, ...]
    joint_parents: np.ndarray  # (J,) int64, -1 for the root
    joint_world: np.ndarray  # (J, 4, 4) rigid rest transforms, +Y along the bone
    joints: np.ndarray  # (V, 4) int64
    weights: np.ndarray  # (V, 4) float64, rows sum to 1
    texture: np.ndarray  # (H, W, 3) uint8 base colour


# --- smooth 1-D profiles -----------------------------------------------------------


def _hermite(xk: np.ndarray, yk: np.ndarray, x: np.ndarray) -> np.ndarray:
    """Monotone piecewise-cubic Hermite interpolation (Fritsch–Carlson), C¹, no overshoot."""
    h = np.diff(xk)
    d = np.diff(yk) / h
    m = np.zeros_like(yk)
    m[1:-1] = np.where(
        d[:-1] * d[1:] > 0, 2.0 / (1.0 / np.where(d[:-1] == 0, 1, d[:-1]) + 1.0 / np.where(d[1:] == 0, 1, d[1:])), 0.0
    )
    m[0], m[-1] = d[0], d[-1]
    i = np.clip(np.searchsorted(xk, x, side="right") - 1, 0, len(h) - 1)
    t = (x - xk[i]) / h[i]
    t2, t3 = t * t, t * t * t
    return (
        (2 * t3 - 3 * t2 + 1) * yk[i]
        + (t3 - 2 * t2 + t) * h[i] * m[i]
        + (-2 * t3 + 3 * t2) * yk[i + 1]
        + (t3 - t2) * h[i] * m[i + 1]
    )


def _smoothstep(x: ArrayLike) -> np.ndarray:
    x = np.clip(x, 0.0, 1.0)
    return x * x * (3.0 - 2.0 * x)


def _cap(s: np.ndarray, length: float, front: float, back: float) -> np.ndarray:
    """Radius factor closing a tube with elliptic caps of the given lengths at both ends."""
    a = np.clip(s / front, 0.0, 1.0)
    b = np.clip((length - s) / back, 0.0, 1.0)
    return np.sqrt(a * (2.0 - a)) * np.sqrt(b * (2.0 - b))


def _meridian(s_fine: np.ndarray, r_fine: np.ndarray) -> np.ndarray:
    """Cumulative length of the profile curve (s, r(s)): what u measures along a tube."""
    return np.concatenate([[0.0], np.cumsum(np.hypot(np.diff(s_fine), np.diff(r_fine)))])


def _rings_by_meridian(s_fine: np.ndarray, r_fine: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray]:
    """``n`` ring parameters spaced evenly along the meridian length, and their u = length fraction."""
    ell = _meridian(s_fine, r_fine)
    u = np.arange(1, n + 1) / (n + 1)
    return np.interp(u * ell[-1], ell, s_fine), u


# --- tubes -----------------------------------------------------------------------------


def _tube_faces(n_rings: int, m: int, offset: int) -> np.ndarray:
    """Triangles of a closed tube: pole 0, ``n_rings`` rings of ``m`` vertices, last pole."""
    first, last = offset, offset + 1 + n_rings * m
    ring = lambda i: offset + 1 + i * m + np.arange(m)  # noqa: E731
    k = np.arange(m)
    tris = [np.stack([np.full(m, first), ring(0)[(k + 1) % m], ring(0)[k]], axis=1)]
    if n_rings > 1:
        i = np.arange(n_rings - 1)[:, None]
        a = offset + 1 + i * m + k
        b = offset + 1 + i * m + (k + 1) % m
        c, d = a + m, b + m
        tris.append(np.stack([a, b, d], axis=-1).reshape(-1, 3))
        tris.append(np.stack([a, d, c], axis=-1).reshape(-1, 3))
    tris.append(np.stack([np.full(m, last), ring(n_rings - 1)[k], ring(n_rings - 1)[(k + 1) % m]], axis=1))
    return np.concatenate(tris).astype(np.int64)


def _rmf(points: np.ndarray, normal0: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Rotation-minimizing frames (double reflection, Wang et al. 2008) along a polyline."""
    t = np.gradient(points, axis=0)
    t /= np.linalg.norm(t, axis=1, keepdims=True)
    n = np.empty_like(points)
    r = normal0 - np.dot(normal0, t[0]) * t[0]
    n[0] = r / np.linalg.norm(r)
    for i in range(len(points) - 1):
        v1 = points[i + 1] - points[i]
        c1 = v1 @ v1
        rl = n[i] - (2.0 / c1) * (v1 @ n[i]) * v1
        tl = t[i] - (2.0 / c1) * (v1 @ t[i]) * v1
        v2 = t[i + 1] - tl
        c2 = v2 @ v2
        n[i + 1] = rl - (2.0 / c2) * (v2 @ rl) * v2 if c2 > 1e-30 else rl
    return t, n, np.cross(t, n)


def _catmull_rom(ctrl: np.ndarray, samples: int) -> np.ndarray:
    """A centripetal Catmull–Rom curve through the control points, densely sampled."""
    p = np.concatenate([2 * ctrl[:1] - ctrl[1:2], ctrl, 2 * ctrl[-1:] - ctrl[-2:-1]])
    out = []
    per = max(2, samples // (len(ctrl) - 1))
    for i in range(1, len(p) - 2):
        p0, p1, p2, p3 = p[i - 1 : i + 3]
        t0 = 0.0
        t1 = t0 + np.linalg.norm(p1 - p0) ** 0.5
        t2 = t1 + np.linalg.norm(p2 - p1) ** 0.5
        t3 = t2 + np.linalg.norm(p3 - p2) ** 0.5
        t = np.linspace(t1, t2, per, endpoint=False)[:, None]
        a1 = (t1 - t) / (t1 - t0) * p0 + (t - t0) / (t1 - t0) * p1
        a2 = (t2 - t) / (t2 - t1) * p1 + (t - t1) / (t2 - t1) * p2
        a3 = (t3 - t) / (t3 - t2) * p2 + (t - t2) / (t3 - t2) * p3
        b1 = (t2 - t) / (t2 - t0) * a1 + (t - t0) / (t2 - t0) * a2
        b2 = (t3 - t) / (t3 - t1) * a2 + (t - t1) / (t3 - t1) * a3
        out.append((t2 - t) / (t2 - t1) * b1 + (t - t1) / (t2 - t1) * b2)
    out.append(ctrl[-1:])
    return np.concatenate(out)


class _Builder:
    """Accumulates tube components: vertices, UVs, faces and per-vertex skin weights."""

    def __init__(self) -> None:
        self.parts: list[tuple[str, np.ndarray, np.ndarray, np.ndarray]] = []
        self.weights: list[np.ndarray] = []
        self.n = 0

    def add(
        self,
        name: str,
        poles: np.ndarray,
        rings: np.ndarray,
        uv_poles: np.ndarray,
        uv_rings: np.ndarray,
        w_poles: np.ndarray,
        w_rings: np.ndarray,
    ) -> None:
        """``rings`` (n, m, 3), ``uv_rings`` (n, m, 2), ``w_rings`` (n, J) dense weights per ring."""
        n, m, _ = rings.shape
        verts = np.concatenate([poles[:1], rings.reshape(-1, 3), poles[1:]])
        uvs = np.concatenate([uv_poles[:1], uv_rings.reshape(-1, 2), uv_poles[1:]])
        w = np.concatenate([w_poles[:1], np.repeat(w_rings, m, axis=0), w_poles[1:]])
        faces = _tube_faces(n, m, self.n)
        self.parts.append((name, verts, uvs, faces))
        self.weights.append(w)
        self.n += len(verts)


def _ramp_weights(x: np.ndarray, bounds: np.ndarray, owners: list[int], J: int) -> np.ndarray:
    """Dense (len(x), J) weights: segment k = [bounds[k], bounds[k+1]] belongs to joint owners[k].

    Across each inner boundary the weight passes from one segment to the next by a
    smoothstep ramp of width 0.9 × the shorter neighbour, so the weights are a C¹
    partition of unity with at most two non-zero entries.
    """
    lengths = np.diff(bounds)
    inner = bounds[1:-1]
    width = 0.9 * np.minimum(lengths[:-1], lengths[1:])
    ramps = _smoothstep((x[:, None] - inner + width / 2) / width)  # (N, K-1)
    ones = np.ones((len(x), 1))
    zeros = np.zeros((len(x), 1))
    seg = np.concatenate([ones, ramps], axis=1) - np.concatenate([ramps, zeros], axis=1)
    out = np.zeros((len(x), J))
    for k, j in enumerate(owners):
        out[:, j] += seg[:, k]
    return out


# --- skeleton ----------------------------------------------------------------------------


def _frame(origin: np.ndarray, aim: np.ndarray) -> np.ndarray:
    """A rigid 4×4 transform at ``origin`` with +Y toward ``aim`` and +X to the animal's left-ish."""
    y = aim - origin
    y = y / np.linalg.norm(y)
    ref = _UP if abs(y @ _UP) < 0.9 else np.array([0.0, 0.0, 1.0])
    x = np.cross(y, ref)
    x /= np.linalg.norm(x)
    z = np.cross(x, y)
    return rigid_matrix(np.stack([x, y, z], axis=1), origin)


# --- the body ----------------------------------------------------------------------------


class _Axis:
    """The body's centre line, parametrized by arc length s from the snout."""

    def __init__(self, samples: int = 4001) -> None:
        s = np.linspace(0.0, _LENGTH, samples)
        x, y = _hermite(_S_KNOTS, _X, s), _hermite(_S_KNOTS, _Y, s)
        # z decreases from the snout so that |d(x, y, z)/ds| = 1 (s is the arc length)
        dx, dy = np.gradient(x, s), np.gradient(y, s)
        dz = -np.sqrt(np.clip(1.0 - dx * dx - dy * dy, 0.0, None))
        z = np.concatenate([[0.0], np.cumsum(0.5 * (dz[1:] + dz[:-1]) * np.diff(s))])
        self.s = s
        z -= np.interp(_AXIS_JOINTS["spine_02"], s, z)  # mid-torso at z = 0
        self.p = np.stack([x, y, z], axis=1)

    def point(self, s: ArrayLike) -> np.ndarray:
        """Centre-line points (..., 3) at arc lengths ``s``."""
        s = np.asarray(s, dtype=np.float64)
        return np.stack([np.interp(s, self.s, self.p[:, k]) for k in range(3)], axis=-1)

    def frames(self, s: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Tangent (toward the tail), dorsal and left unit vectors at ``s``."""
        h = 1e-4
        t = self.point(np.clip(s + h, 0, _LENGTH)) - self.point(np.clip(s - h, 0, _LENGTH))
        t /= np.linalg.norm(t, axis=-1, keepdims=True)
        up = _UP - (t @ _UP)[..., None] * t
        up /= np.linalg.norm(up, axis=-1, keepdims=True)
        return t, up, np.cross(t, up)


def _body_radii(s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    cap = _cap(s, _LENGTH, _SNOUT_CAP, _TIP_CAP)
    return _hermite(_S_KNOTS, _HALF_W, s) * cap, _hermite(_S_KNOTS, _HALF_H, s) * cap


def _body_offsets(s: np.ndarray, theta: np.ndarray, up: np.ndarray, left: np.ndarray) -> np.ndarray:
    """Ring offsets (n, m, 3) from the centre line.

    An elliptic section, flattened belly, costal grooves on the flanks, a mouth line,
    bulging eyes and a low crest on the tail.
    """
    rw, rh = _body_radii(s)
    S, T = s[:, None], theta[None, :]
    c, sn = np.cos(T), np.sin(T)
    # flatter belly on the torso (smooth in θ: the factor only multiplies cos θ < 0)
    torso = _smoothstep((S - 0.14) / 0.08) * (1 - _smoothstep((S - 0.50) / 0.08))
    belly = 1.0 - 0.22 * torso * 0.5 * (1 - np.tanh(4 * c))
    radial = np.ones((len(s), len(theta)))
    # costal grooves: narrow rings on the flanks of the torso
    groove = (0.5 + 0.5 * np.cos(2 * np.pi * (S - 0.215) / 0.026)) ** 8
    flank = torso * sn**2 * (1 - _smoothstep((S - 0.44) / 0.03))
    radial -= 0.035 * groove * flank
    # the mouth: a shallow groove along the lower side of the head
    head = 1 - _smoothstep((S - 0.075) / 0.03)
    radial -= 0.06 * head * np.exp(-(((np.abs(np.angle(np.exp(1j * T))) - _MOUTH_THETA) / 0.07) ** 2))
    # paired parotoid glands behind the eyes
    radial += 0.07 * np.exp(-(((S - 0.105) / 0.022) ** 2) - ((np.abs(np.angle(np.exp(1j * T))) - 1.15) / 0.35) ** 2)
    # a low dorsal crest along the tail
    tail = _smoothstep((S - 0.55) / 0.15)
    radial += 0.10 * tail * np.exp(-((np.angle(np.exp(1j * T)) / 0.16) ** 2))
    off = (rh[:, None] * c * belly * radial)[..., None] * up[:, None, :] + (rw[:, None] * sn * radial)[
        ..., None
    ] * left[:, None, :]
    # eyes: round bulges, displaced along the section's radial direction
    mean_r = 0.5 * (rw + rh)[:, None]
    d2 = (S - _EYE_S) ** 2 + (mean_r * (np.abs(np.angle(np.exp(1j * T))) - _EYE_THETA)) ** 2
    bulge = _EYE_H * np.sqrt(np.clip(1 - d2 / _EYE_R**2, 0, None)) ** 1.5
    rad = off / np.maximum(np.linalg.norm(off, axis=-1, keepdims=True), 1e-12)
    return off + bulge[..., None] * rad


# --- legs --------------------------------------------------------------------------------

# (name, parent, body s, side, elbow, wrist, toe, radii, foot half-width)
_Leg = tuple[
    str,
    str,
    float,
    int,
    tuple[float, float, float],
    tuple[float, float, float],
    tuple[float, float, float],
    tuple[float, float, float],
    float,
]

_LEGS: tuple[_Leg, ...] = (
    # name, parent joint, body s, side (+1 left), elbow (offset from the shoulder: lateral,
    # up, forward), wrist and toe tip (lateral and forward offsets, height above the
    # ground), radii at shoulder / elbow / wrist, foot half-width
    (
        "front_leg_L",
        "spine_03",
        0.225,
        +1,
        (0.052, 0.006, 0.012),
        (0.070, 0.017, 0.030),
        (0.088, 0.006, 0.066),
        (0.024, 0.018, 0.012),
        0.019,
    ),
    (
        "front_leg_R",
        "spine_03",
        0.225,
        -1,
        (0.052, 0.006, 0.012),
        (0.070, 0.017, 0.030),
        (0.088, 0.006, 0.066),
        (0.024, 0.018, 0.012),
        0.019,
    ),
    (
        "hind_leg_L",
        "root",
        0.445,
        +1,
        (0.060, 0.008, -0.012),
        (0.082, 0.018, 0.012),
        (0.108, 0.006, 0.046),
        (0.027, 0.020, 0.013),
        0.021,
    ),
    (
        "hind_leg_R",
        "root",
        0.445,
        -1,
        (0.060, 0.008, -0.012),
        (0.082, 0.018, 0.012),
        (0.108, 0.006, 0.046),
        (0.027, 0.020, 0.013),
        0.021,
    ),
)


def _leg_geometry(axis: _Axis, leg: _Leg) -> np.ndarray:
    """Control points of one leg in world space: inside-body start, shoulder, elbow, wrist, toe."""
    _name, _parent, s, side, elbow, wrist, toe, _radii, _foot = leg
    c = axis.point(s)
    rw, rh = _body_radii(np.array([s]))
    shoulder = c + np.array([side * 0.55 * rw[0], -0.35 * rh[0], 0.0])
    start = c + np.array([side * 0.15 * rw[0], -0.2 * rh[0], 0.0])
    off = lambda o: shoulder + np.array([side * o[0], o[1], o[2]])  # noqa: E731
    on_ground = lambda o: np.array([shoulder[0] + side * o[0], o[1], shoulder[2] + o[2]])  # noqa: E731
    return np.array([start, shoulder, off(elbow), on_ground(wrist), on_ground(toe)])


def _tube_along(
    ctrl: np.ndarray,
    radii_at: Callable[[np.ndarray], np.ndarray],
    flat_at: Callable[[np.ndarray], np.ndarray],
    widen_at: Callable[[np.ndarray], np.ndarray],
    m: int,
    n_rings: int,
    normal0: np.ndarray,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """A closed tube around a Catmull–Rom curve; ``*_at`` map meridian fraction → profile."""
    curve = _catmull_rom(ctrl, 400)
    seg = np.linalg.norm(np.diff(curve, axis=0), axis=1)
    arc = np.concatenate([[0.0], np.cumsum(seg)])
    L = arc[-1]
    r_fine = radii_at(arc / L)
    s_r, u = _rings_by_meridian(arc, r_fine, n_rings)
    centres = np.stack([np.interp(s_r, arc, curve[:, k]) for k in range(3)], axis=1)
    t, nrm, bin_ = _rmf(centres, normal0)
    f = s_r / L
    r = radii_at(f)
    theta = 2 * np.pi * np.arange(m) / m
    off = (r[:, None] * np.cos(theta))[..., None] * nrm[:, None] + (r[:, None] * np.sin(theta))[..., None] * bin_[
        :, None
    ]
    # flatten toward world up where the tube runs horizontally (the foot), widen sideways
    upp = _UP - (t @ _UP)[:, None] * t
    norm = np.linalg.norm(upp, axis=1, keepdims=True)
    upp = upp / np.maximum(norm, 1e-12)
    side = np.cross(t, upp)
    k_flat = flat_at(f)[:, None, None]
    k_wide = widen_at(f)[:, None, None]
    off = (
        off
        + (k_flat - 1) * np.sum(off * upp[:, None], -1, keepdims=True) * upp[:, None]
        + (k_wide - 1) * np.sum(off * side[:, None], -1, keepdims=True) * side[:, None]
    )
    rings = centres[:, None] + off
    poles = np.stack([curve[0], curve[-1]])
    v = np.minimum(theta, 2 * np.pi - theta) / np.pi
    return rings, poles, u, v, s_r, arc


def _resolution(detail: float) -> tuple[tuple[int, int], ...]:
    """(rings, vertices per ring) of the body, each leg and each toe.

    Ring sizes are even: the sections are mirror-symmetric.
    """
    return (
        (round(230 * detail), 2 * round(56 * detail)),
        (round(44 * detail), 2 * round(16 * detail)),
        (max(4, round(9 * detail)), 2 * max(3, round(5 * detail))),
    )


def _vertex_count(detail: float) -> int:
    (nb, mb), (nl, ml), (nt, mt) = _resolution(detail)
    legs = len(_LEGS)
    return (2 + nb * mb) + legs * (2 + nl * ml) + 4 * legs * (2 + nt * mt)


def _generate(detail: float) -> CreatureArrays:
    (n_body, m_body), (n_leg, m_leg), (n_toe, m_toe) = _resolution(detail)

    axis = _Axis()
    # joints: axis joints, tail chain, legs (names, parents, world transforms)
    names: list[str] = []
    parents: list[int] = []
    world: list[np.ndarray] = []

    def joint(name: str, parent: str | None, origin: np.ndarray, aim: np.ndarray) -> None:
        names.append(name)
        parents.append(-1 if parent is None else names.index(parent))
        world.append(_frame(origin, aim))

    P = lambda s: axis.point(s)  # noqa: E731
    tail_s = np.linspace(_TAIL_START, _TAIL_END, _TAIL_JOINTS)
    joint("root", None, P(_AXIS_JOINTS["root"]), P(_AXIS_JOINTS["spine_01"]))
    joint("spine_01", "root", P(_AXIS_JOINTS["spine_01"]), P(_AXIS_JOINTS["spine_02"]))
    joint("spine_02", "spine_01", P(_AXIS_JOINTS["spine_02"]), P(_AXIS_JOINTS["spine_03"]))
    joint("spine_03", "spine_02", P(_AXIS_JOINTS["spine_03"]), P(_AXIS_JOINTS["neck"]))
    joint("neck", "spine_03", P(_AXIS_JOINTS["neck"]), P(_AXIS_JOINTS["head"]))
    joint("head", "neck", P(_AXIS_JOINTS["head"]), P(0.0))
    for i, s in enumerate(tail_s):
        aim = P(tail_s[i + 1]) if i + 1 < _TAIL_JOINTS else P(_LENGTH)
        joint(f"tail_{i:02d}", "root" if i == 0 else f"tail_{i - 1:02d}", P(s), aim)
    legs = [(leg, _leg_geometry(axis, leg)) for leg in _LEGS]
    for leg, pts in legs:
        name, parent = leg[0], leg[1]
        joint(f"{name}_upper", parent, pts[1], pts[2])
        joint(f"{name}_lower", f"{name}_upper", pts[2], pts[3])
        joint(f"{name}_foot", f"{name}_lower", pts[3], pts[4])
    J = len(names)
    jindex = {n: j for j, n in enumerate(names)}

    b = _Builder()

    # ---- body tube -------------------------------------------------------------------
    s_fine = axis.s
    rw, rh = _body_radii(s_fine)
    s_r, u = _rings_by_meridian(s_fine, 0.5 * (rw + rh), n_body)
    theta = 2 * np.pi * np.arange(m_body) / m_body
    _tangent, up, left = axis.frames(s_r)
    rings = axis.point(s_r)[:, None, :] + _body_offsets(s_r, theta, up, left)
    v = np.minimum(theta, 2 * np.pi - theta) / np.pi * _BODY_V
    uv_rings = np.stack(np.broadcast_arrays(u[:, None], v[None, :]), axis=-1)
    # segments along the axis, snout → tail tip, each owned by the joint at its far end
    # from the tail (a joint owns the bone from itself toward its child)
    bounds = np.concatenate(
        [
            [
                0.0,
                _AXIS_JOINTS["head"],
                _AXIS_JOINTS["neck"],
                _AXIS_JOINTS["spine_03"],
                _AXIS_JOINTS["spine_02"],
                _AXIS_JOINTS["spine_01"],
            ],
            tail_s,
            [_LENGTH],
        ]
    )
    owners = [jindex[n] for n in ("head", "neck", "spine_03", "spine_02", "spine_01", "root")] + [
        jindex[f"tail_{i:02d}"] for i in range(_TAIL_JOINTS)
    ]
    w_body = _ramp_weights(np.concatenate([[0.0], s_r, [_LENGTH]]), bounds, owners, J)
    b.add(
        "body",
        axis.point(np.array([0.0, _LENGTH])),
        rings,
        np.array([[0.0, _BODY_V / 2], [1.0, _BODY_V / 2]]),
        uv_rings,
        w_body[[0, -1]],
        w_body[1:-1],
    )

    # ---- legs and toes ---------------------------------------------------------------
    one = lambda f: np.ones_like(f)  # noqa: E731
    for leg, pts in legs:
        name, parent, _s, _side, _e, _w, _t, radii, foot_w = leg
        seg_len = np.linalg.norm(np.diff(pts, axis=0), axis=1)
        frac = np.concatenate([[0.0], np.cumsum(seg_len)]) / seg_len.sum()
        r_sh, r_el, r_wr = radii
        rk = np.array([r_sh, r_sh, r_el, r_wr, 0.55 * r_wr])
        foot_start = frac[3]
        radii_at = lambda f, rk=rk, frac=frac: _hermite(frac, rk, f) * _cap(f, 1.0, 0.03, 0.06)  # noqa: E731
        flat_at = lambda f, fs=foot_start: 1.0 - 0.5 * _smoothstep((f - fs + 0.04) / 0.08)  # noqa: E731
        widen_at = lambda f, fs=foot_start, fw=foot_w, rw_=r_wr: 1.0 + (fw / rw_ - 1.0) * _smoothstep((f - fs) / 0.06)  # noqa: E731
        rings, poles, u, vv, s_r, arc = _tube_along(pts, radii_at, flat_at, widen_at, m_leg, n_leg, _UP)
        uv_rings = np.stack(np.broadcast_arrays(u[:, None], _LEG_V0 + (_LEG_V1 - _LEG_V0) * vv[None, :]), axis=-1)
        L = arc[-1]
        lb = frac * L
        owners = [jindex[parent], jindex[f"{name}_upper"], jindex[f"{name}_lower"], jindex[f"{name}_foot"]]
        w_leg = _ramp_weights(np.concatenate([[0.0], s_r, [L]]), lb, owners, J)
        b.add(name, poles, rings, np.array([[0.0, _LEG_V0], [1.0, _LEG_V0]]), uv_rings, w_leg[[0, -1]], w_leg[1:-1])
        # four toes fanning out from the front of the foot
        wrist, toe = pts[3], pts[4]
        fwd = toe - wrist
        fwd[1] = 0.0
        fwd /= np.linalg.norm(fwd)
        lat = np.cross(_UP, fwd)
        base = wrist + 0.6 * (toe - wrist)
        toe_len = np.array([0.022, 0.030, 0.032, 0.024]) * (1.15 if name.startswith("hind") else 1.0)
        for k, ang in enumerate(np.radians([-50.0, -18.0, 12.0, 42.0])):
            d = np.cos(ang) * fwd + np.sin(ang) * lat
            a = base + 0.35 * foot_w * d
            ctrl = np.array(
                [a - 0.4 * toe_len[k] * d, a + 0.5 * toe_len[k] * d + 0.002 * _UP, a + toe_len[k] * d - 0.001 * _UP]
            )
            ctrl[:, 1] = np.maximum(ctrl[:, 1], 0.004)
            rt = 0.0042 * (1.1 if name.startswith("hind") else 1.0)
            r_at = lambda f, rt=rt: rt * (1 - 0.35 * f) * _cap(f, 1.0, 0.12, 0.18)  # noqa: E731
            rings, poles, u, vv, s_r, arc = _tube_along(ctrl, r_at, lambda f: 0.75 * one(f), one, m_toe, n_toe, _UP)
            uv_rings = np.stack(
                np.broadcast_arrays(0.85 + 0.15 * u[:, None], _LEG_V0 + (_LEG_V1 - _LEG_V0) * vv[None, :]), axis=-1
            )
            w_toe = np.zeros((len(s_r) + 2, J))
            w_toe[:, jindex[f"{name}_foot"]] = 1.0
            b.add(
                f"{name}_toe{k}",
                poles,
                rings,
                np.array([[0.85, _LEG_V0], [1.0, _LEG_V0]]),
                uv_rings,
                w_toe[[0, -1]],
                w_toe[1:-1],
            )

    verts = np.concatenate([p[1] for p in b.parts])
    uvs = np.concatenate([p[2] for p in b.parts])
    faces = np.concatenate([p[3] for p in b.parts])
    dense = np.concatenate(b.weights)
    components, start = [], 0
    for name, pv, _uv, _f in b.parts:
        components.append((name, start, start + len(pv)))
        start += len(pv)

    # ≤ 4 influences: the four largest weights, renormalized (the ramps give at most two).
    # Weights under 1e-3 (the ends of the smoothstep ramps) are dropped: stored as
    # normalized integers they would round to zero and leave a joint used with weight 0.
    dense = np.where(dense < 1e-3, 0.0, dense)
    order = np.argsort(-dense, axis=1, kind="stable")[:, :4]
    w4 = np.take_along_axis(dense, order, axis=1)
    w4 /= w4.sum(axis=1, keepdims=True)
    j4 = np.where(w4 > 0, order, 0)

    return CreatureArrays(
        vertices=verts,
        normals=vertex_normals(verts, faces),
        uvs=np.clip(uvs, 0.0, 1.0),
        faces=faces,
        components=tuple(components),
        joint_names=tuple(names),
        joint_parents=np.array(parents, dtype=np.int64),
        joint_world=np.array(world),
        joints=j4.astype(np.int64),
        weights=w4,
        texture=_texture(),
    )


# --- texture -----------------------------------------------------------------------------


def _value_noise(rng: np.random.Generator, shape: tuple[int, int], cells: tuple[int, int]) -> np.ndarray:
    """Smooth noise in [0, 1]: random values on a coarse grid, bicubic-smoothstep upsampled."""
    grid = rng.random((cells[0] + 1, cells[1] + 1))
    y = np.linspace(0, cells[0], shape[0], endpoint=False) + 0.5 * cells[0] / shape[0]
    x = np.linspace(0, cells[1], shape[1], endpoint=False) + 0.5 * cells[1] / shape[1]
    iy, ix = np.floor(y).astype(int), np.floor(x).astype(int)
    fy, fx = _smoothstep(y - iy)[:, None], _smoothstep(x - ix)[None, :]
    g = lambda a, c: grid[np.minimum(iy + a, cells[0])][:, np.minimum(ix + c, cells[1])]  # noqa: E731
    return (g(0, 0) * (1 - fx) + g(0, 1) * fx) * (1 - fy) + (g(1, 0) * (1 - fx) + g(1, 1) * fx) * fy


def _texture() -> np.ndarray:
    """The base-colour image: black skin, yellow blotches, grey belly, black eyes."""
    rng = np.random.default_rng(20130617)
    H, W = _TEX_H, _TEX_W
    hb = round(H * _BODY_V) + _GUTTER  # body rows, with the belly gutter
    black = np.array([22.0, 20.0, 19.0])
    yellow = np.array([238.0, 178.0, 18.0])
    belly = np.array([62.0, 58.0, 56.0])
    img = np.empty((H, W, 3))

    # body: texel → (meridian s, distance from the dorsal line around the section)
    axis_s = np.linspace(0.0, _LENGTH, 4001)
    rw, rh = _body_radii(axis_s)
    ell = _meridian(axis_s, 0.5 * (rw + rh))
    u = (np.arange(W) + 0.5) / W
    s = np.interp(u * ell[-1], ell, axis_s)
    v = np.clip((np.arange(hb) + 0.5) / (H * _BODY_V), 0.0, 1.0)  # |θ| / π
    half = np.pi * 0.5 * (_hermite(_S_KNOTS, _HALF_W, s) + _hermite(_S_KNOTS, _HALF_H, s))  # (W,)
    arc = v[:, None] * half[None, :]  # metres from the dorsal line
    S = np.broadcast_to(s[None, :], arc.shape)
    wobble = _value_noise(rng, (hb, W), (12, 96))
    spots = np.zeros((hb, W))
    # blotches in two dorsolateral rows, a few on the flanks, paired glands behind the eyes
    centres = []
    for s0 in np.arange(0.17, 1.10, 0.055):
        for row, p in ((0.30, 0.95), (0.62, 0.45)):
            if rng.random() < p:
                centres.append(
                    (
                        s0 + rng.normal(0, 0.012),
                        row + rng.normal(0, 0.06),
                        0.014 + 0.01 * rng.random(),
                        0.6 + 0.8 * rng.random(),
                    )
                )
    centres += [(0.095, 0.38, 0.020, 1.9), (0.03, 0.25, 0.010, 1.2), (0.145, 0.2, 0.012, 1.0)]
    for sc, vc, rad, elong in centres:
        scale = np.interp(sc, s, half)
        rad = rad * min(1.0, scale / 0.09 + 0.25)
        lo, hi = np.searchsorted(s, sc - 3 * rad * elong), np.searchsorted(s, sc + 3 * rad * elong)
        if hi <= lo:
            continue
        d = np.hypot((S[:, lo:hi] - sc) / elong, arc[:, lo:hi] - vc * half[lo:hi][None, :]) / rad
        d = d - 0.35 * (wobble[:, lo:hi] - 0.5)
        spots[:, lo:hi] = np.maximum(spots[:, lo:hi], 1 - _smoothstep((d - 0.85) / 0.3))
    fine = _value_noise(rng, (hb, W), (48, 384))
    skin = black * (0.85 + 0.3 * fine[..., None])
    bel = _smoothstep((v - 0.72) / 0.2)[:, None, None]
    skin = skin * (1 - bel) + belly * (0.85 + 0.3 * fine[..., None]) * bel
    tip = _smoothstep((s - 1.2) / 0.1)[None, :, None]
    spot_col = yellow * (0.9 + 0.15 * fine[..., None])
    body = skin * (1 - spots[..., None]) + spot_col * spots[..., None]
    body = body * (1 - tip) + skin * tip
    # eyes and the mouth line
    eye = np.hypot(S - _EYE_S, arc - _EYE_THETA / np.pi * half[None, :])
    body = np.where((eye < 0.9 * _EYE_R)[..., None], np.array([8.0, 8.0, 10.0]), body)
    mouth = np.exp(-((((v[:, None] - _MOUTH_THETA / np.pi) * half[None, :]) / 0.0012) ** 2)) * (S < 0.09)
    body = body * (1 - 0.8 * mouth[..., None])
    img[:hb] = body

    # legs (and toes at u > 0.85): black with a yellow patch on the upper leg, grey soles
    hl = H - hb - _GUTTER
    lv = np.clip(((np.arange(hb, hb + hl) + 0.5) / H - _LEG_V0) / (_LEG_V1 - _LEG_V0), 0.0, 1.0)
    lu = (np.arange(W) + 0.5) / W
    leg_noise = _value_noise(rng, (hl, W), (8, 64))
    patch = 1 - _smoothstep(
        (np.hypot((lu[None, :] - 0.33) / 0.12, (lv[:, None] - 0.1) / 0.3) - 0.8 + 0.4 * (leg_noise - 0.5)) / 0.25
    )
    sole = _smoothstep((lv - 0.75) / 0.2)[:, None] * _smoothstep((lu - 0.6) / 0.1)[None, :]
    leg = black * (0.85 + 0.3 * leg_noise[..., None])
    leg = leg * (1 - patch[..., None]) + yellow * patch[..., None]
    leg = leg * (1 - sole[..., None]) + belly * sole[..., None]
    img[hb : hb + hl] = leg
    # gutters: replicate each region's edge rows (the dorsal midline wraps to the last rows)
    b0, l0, l1, G = hb - _GUTTER, hb + _GUTTER, H - 2 * _GUTTER, _GUTTER
    img[b0 : b0 + G] = img[b0 - 1]
    img[l0 - G : l0] = img[l0]
    img[l1 : l1 + G] = img[l1 - 1]
    img[H - G :] = img[0]
    return np.clip(np.round(img), 0, 255).astype(np.uint8)


# --- public API --------------------------------------------------------------------------


def creature_arrays(detail: float = 1.0) -> CreatureArrays:
    """Generate the default character as plain arrays (see the module docstring).

    Parameters
    ----------
    detail : float, optional
        Mesh resolution, in [0.25, 4] (vertices ≈ 33,000 · detail²).

    Returns
    -------
    CreatureArrays
        The mesh, skeleton, skin weights and texture.

    Raises
    ------
    InputError
        If ``detail`` is outside [0.25, 4].

    Examples
    --------
    >>> a = creature_arrays(detail=0.25)
    >>> a.vertices.shape, a.joint_names[0]
    ((2402, 3), 'root')
    """
    return _generate(check_detail(detail))


def check_detail(detail: float) -> float:
    """``detail`` as a float after checking it is in [0.25, 4] (cheap: call it before any work).

    Examples
    --------
    >>> check_detail(1)
    1.0
    >>> check_detail(0.1)
    Traceback (most recent call last):
    rigkit.errors.InputError: detail must be a number in [0.25, 4], got 0.1
    """
    d = float(detail) if isinstance(detail, numbers.Real) and not isinstance(detail, bool) else float("nan")
    if not np.isfinite(d) or not 0.25 <= d <= 4.0:
        raise InputError(f"detail must be a number in [0.25, 4], got {str(detail)[:40]}")
    return d


def detail_for_vertices(n_vertices: int) -> float:
    """The ``detail`` whose mesh has the vertex count closest to ``n_vertices`` (≈ 33,000 · detail²).

    Parameters
    ----------
    n_vertices : int
        The vertex count wanted (2402 … 525354).

    Returns
    -------
    float
        The detail, in [0.25, 4].

    Raises
    ------
    InputError
        If no detail gives about that many vertices.

    Examples
    --------
    >>> detail_for_vertices(2402)
    0.25
    >>> round(detail_for_vertices(33000), 2)
    1.01
    """
    n = int(n_vertices)
    lo_n, hi_n = _vertex_count(0.25), _vertex_count(4.0)
    if not lo_n <= n <= hi_n:
        raise InputError(f"the default character has {lo_n}–{hi_n} vertices, asked for {n}")
    lo, hi = 0.25, 4.0
    for _ in range(60):  # the count is monotone in detail: bisect
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if _vertex_count(mid) < n else (lo, mid)
    return min((lo, hi), key=lambda d: abs(_vertex_count(d) - n))


def default_character(detail: float = 1.0) -> Character:
    """The embedded default character (a fire salamander) as a :class:`rigkit.gltf.Character`.

    ``detail`` scales the mesh resolution (vertices ≈ 33,000 · detail²). Pose its tail with
    the chain :data:`DEFAULT_CHAIN`. Deterministic: the same detail gives the same arrays
    and texture bytes on every run.

    Parameters
    ----------
    detail : float, optional
        Mesh resolution, in [0.25, 4].

    Returns
    -------
    Character
        The textured, skinned salamander.

    Examples
    --------
    >>> c = default_character(detail=0.25)
    >>> c
    Character('salamander', 2402 vertices, 4720 faces, 1 primitives, 30 joints)
    >>> c.skeleton.names[:3], c.materials[0].texture_mime
    (('root', 'spine_01', 'spine_02'), 'image/png')
    """
    d = check_detail(detail)
    # inside a rigkit.cache scope (the default rig's) the arrays come from the disk cache
    a = memoized(character_arrays, d, check=lambda arrays: _plausible(arrays, d))
    material = Material(
        name="salamander_skin",
        base_color_texture=a["texture_png"].tobytes(),
        metallic_factor=0.0,
        roughness_factor=0.42,
    )
    skeleton = Skeleton(tuple(str(n) for n in a["joint_names"]), a["joint_parents"], a["joint_world"])
    prim = PrimitiveRange(0, len(a["vertices"]), 0, len(a["faces"]), material=0)
    return Character(
        vertices=a["vertices"],
        faces=a["faces"],
        normals=a["normals"],
        uvs=a["uvs"],
        materials=(material,),
        primitives=(prim,),
        skeleton=skeleton,
        joints=a["joints"],
        weights=a["weights"],
        name="salamander",
    )


#: the arrays of :func:`character_arrays` and their dtypes
_CHARACTER_ARRAYS = {
    "vertices": np.float64,
    "normals": np.float64,
    "uvs": np.float64,
    "faces": np.int64,
    "joint_names": np.str_,
    "joint_parents": np.int64,
    "joint_world": np.float64,
    "joints": np.int64,
    "weights": np.float64,
    "texture_png": np.uint8,
}


def character_arrays(detail: float = 1.0) -> dict[str, np.ndarray]:
    """What :func:`default_character` is made of, as named arrays (the texture PNG-encoded).

    The form the disk cache (:mod:`rigkit.cache`) stores.

    Parameters
    ----------
    detail : float, optional
        As for :func:`default_character`.

    Returns
    -------
    dict of str to numpy.ndarray
        ``vertices``, ``normals``, ``uvs``, ``faces``, ``joint_names``, ``joint_parents``,
        ``joint_world``, ``joints``, ``weights`` as in :class:`CreatureArrays`, and
        ``texture_png``: the base-colour PNG's bytes (uint8).

    Examples
    --------
    >>> a = character_arrays(0.25)
    >>> a["vertices"].shape, bytes(a["texture_png"][1:4])
    ((2402, 3), b'PNG')
    """
    a = creature_arrays(detail)
    png = np.frombuffer(encode_png(a.texture), dtype=np.uint8)
    return {
        "vertices": a.vertices,
        "normals": a.normals,
        "uvs": a.uvs,
        "faces": a.faces,
        "joint_names": np.array(a.joint_names),
        "joint_parents": a.joint_parents,
        "joint_world": a.joint_world,
        "joints": a.joints,
        "weights": a.weights,
        "texture_png": png,
    }


def _plausible(a: dict[str, np.ndarray], detail: float) -> bool:
    """Whether loaded :func:`character_arrays` have the names, dtypes and shapes ``detail`` makes."""
    if set(a) != set(_CHARACTER_ARRAYS) or any(a[k].dtype.type is not t for k, t in _CHARACTER_ARRAYS.items()):
        return False
    V, J = _vertex_count(detail), len(a["joint_names"])
    shapes = {
        "vertices": (V, 3),
        "normals": (V, 3),
        "uvs": (V, 2),
        "joints": (V, 4),
        "weights": (V, 4),
        "joint_parents": (J,),
        "joint_world": (J, 4, 4),
    }
    if any(a[k].shape != s for k, s in shapes.items()) or a["faces"].ndim != 2 or a["faces"].shape[1] != 3:
        return False
    floats = ("vertices", "normals", "uvs", "joint_world", "weights")
    return (
        all(np.isfinite(a[k]).all() for k in floats)
        and a["faces"].min() >= 0
        and a["faces"].max() < V
        and a["joints"].min() >= 0
        and a["joints"].max() < J
    )
