"""CGA free-form deformation: a lattice of motors over a box (paper §V, eq. 6–8).

A vertex with lattice coordinates s = (s1, s2, s3) ∈ [0, 1]³ in an l×m×n lattice has weights

    w_uvk = B_u^{l-1}(s1) · B_v^{m-1}(s2) · B_k^{n-1}(s3)        (Bernstein, eq. 8)

over the lattice motors R_uvk, and moves by M = exp(Σ w_uvk log D_uvk) with D_uvk the motor
relative to the rest lattice (rest lattice = identity motors, so D = R). Classic positional
FFD (Sederberg & Parry 1986, eq. 6) moves p to Σ w_uvk P_uvk; because Bernstein polynomials
reproduce linear functions, Σ w_uvk P⁰_uvk = p for the rest lattice and this equals the
displacement form p + Σ w_uvk (P_uvk − P⁰_uvk) used here.

Translation-only CGA-FFD equals classic FFD: if every D_uvk is a pure translation by t_uvk,
log D_uvk = (0, 0, 0, −t_uvk/2) is linear in t, the blend is a pure-translation bivector, and
its exp is the translation by Σ w_uvk t_uvk: exactly the classic FFD displacement for control
points P_uvk = P⁰_uvk + t_uvk. Rotating lattice motors bends and twists the embedded mesh
rigidly where classic FFD shears and shrinks it.

Outside the box: lattice coordinates are clamped to [0, 1]³, so a vertex outside the box gets
the weights of its nearest box point and moves with that point's blended motor (or, in the
classic form, its displacement). The deformation is continuous across the box surface and
a far-away vertex moves rigidly; with the rest lattice it stays exactly where it is.
"""

from __future__ import annotations


import numpy as np

from rigkit.errors import InputError, MeshError

from skins.bases import bezier
from rigkit.algebra.motor import Motor
from skins.weighted import WeightedDeformer, as_motors

__all__ = ["bernstein", "lattice_coordinates", "ffd_weights", "FreeFormDeformer"]


def bernstein(degree: int, t) -> np.ndarray:
    """Bernstein basis B_i^d(t) = C(d, i) t^i (1 − t)^(d − i), i = 0..d; shape (..., d + 1).

    A partition of unity, non-negative on [0, 1], with linear precision Σ_i (i/d) B_i^d = t.
    """
    if degree < 0:
        raise InputError(f"bernstein: degree must be >= 0, got {degree}")
    t = np.asarray(t, dtype=np.float64)
    if degree == 0:
        return np.ones(t.shape + (1,))
    return bezier(degree)(t)  # the spline path's Bézier basis: one implementation of B_i^d


def _box_frame(frame):
    if frame is None:
        return None
    return as_motors(frame, 1, "frame")


def lattice_coordinates(points, lower, upper, frame=None) -> np.ndarray:
    """Coordinates s of ``points`` in the box [lower, upper] (box-local axes), (V, 3).

    ``frame``: a `Motor` placing the box in the world (box-local → world); the box is
    axis-aligned when None. s ∈ [0, 1]³ inside the box; not clamped.
    """
    p = np.asarray(points, dtype=np.float64)
    lo = np.asarray(lower, dtype=np.float64)
    hi = np.asarray(upper, dtype=np.float64)
    size = hi - lo
    if lo.shape != (3,) or hi.shape != (3,) or not np.all(size > 0):
        raise InputError(f"box: need lower < upper on every axis, got lower={lo}, upper={hi}")
    f = _box_frame(frame)
    if f is not None:
        p = f.inv().apply(p)
    return (p - lo) / size


def ffd_weights(coords, shape: tuple[int, int, int]) -> np.ndarray:
    """Tensor-product Bernstein weights (V, l·m·n) of lattice coordinates (V, 3), C order.

    Coordinates are clamped to [0, 1] (see the module docstring on vertices outside the box).
    """
    l, m, n = _check_shape(shape)
    s = np.clip(np.asarray(coords, dtype=np.float64), 0.0, 1.0)
    bu, bv, bk = bernstein(l - 1, s[:, 0]), bernstein(m - 1, s[:, 1]), bernstein(n - 1, s[:, 2])
    w = bu[:, :, None, None] * bv[:, None, :, None] * bk[:, None, None, :]
    return w.reshape(s.shape[0], l * m * n)


def _check_shape(shape) -> tuple[int, int, int]:
    try:
        l, m, n = (int(x) for x in shape)
    except (TypeError, ValueError):
        raise InputError(f"lattice shape: expected (l, m, n), got {shape!r}") from None
    if min(l, m, n) < 2:
        raise InputError(f"lattice shape: every dimension needs at least 2 control points, got {shape}")
    return l, m, n


class FreeFormDeformer(WeightedDeformer):
    """An l×m×n lattice of motors over a box; a `WeightedDeformer` with Bernstein weights.

    ``FreeFormDeformer(points, (l, m, n))`` fits the box to the points' bounds (in the box
    frame) enlarged by ``padding`` (a fraction of the extent on each side); or give ``lower``
    and ``upper`` in box-local coordinates. Lattice motors are indexed [u, v, k] in C order;
    `pose` takes them as a `Motor` of shape (l, m, n) (or flat).
    """

    def __init__(self, points, shape=(3, 3, 3), *, lower=None, upper=None, frame=None,
                 padding: float = 0.0, k: int | None = None, rest_normals=None, faces=None):
        p = np.asarray(points, dtype=np.float64)
        if p.ndim != 2 or p.shape[1] != 3 or p.shape[0] == 0:
            raise MeshError(f"points: expected a non-empty (V, 3) array, got shape {p.shape}")
        if not np.isfinite(p).all():
            raise MeshError("points: contains NaN or infinite coordinates")
        self._shape = _check_shape(shape)
        self._frame = _box_frame(frame)
        local = p if self._frame is None else self._frame.inv().apply(p)
        bmin, bmax = local.min(axis=0), local.max(axis=0)
        # a flat point set still gets a box of non-zero thickness
        ext = np.maximum(bmax - bmin, 1e-9 * max(float(np.ptp(local)), 1.0))
        lo = bmin - padding * ext if lower is None else np.asarray(lower, dtype=np.float64)
        hi = bmax + padding * ext if upper is None else np.asarray(upper, dtype=np.float64)
        if upper is None:
            hi = np.maximum(hi, lo + ext)
        self._lower, self._upper = lo, hi
        self._coords = lattice_coordinates(p, lo, hi, self._frame)
        super().__init__(p, ffd_weights(self._coords, self._shape), None, k=k,
                         rest_normals=rest_normals, faces=faces)

    @property
    def shape(self) -> tuple[int, int, int]:
        return self._shape

    @property
    def box(self) -> tuple[np.ndarray, np.ndarray]:
        """(lower, upper) corners of the box in box-local coordinates."""
        return self._lower, self._upper

    @property
    def frame(self):
        """The box frame (`Motor`, box-local → world), or None for an axis-aligned box."""
        return self._frame

    @property
    def lattice_coordinates(self) -> np.ndarray:
        """Each vertex's unclamped lattice coordinates (V, 3)."""
        return self._coords

    def rest_control_points(self) -> np.ndarray:
        """World positions P⁰_uvk of the rest lattice, shape (l, m, n, 3)."""
        l, m, n = self._shape
        g = np.stack(np.meshgrid(np.linspace(0, 1, l), np.linspace(0, 1, m),
                                 np.linspace(0, 1, n), indexing="ij"), axis=-1)
        pts = self._lower + g * (self._upper - self._lower)
        if self._frame is not None:
            pts = self._frame.apply(pts)
        return pts

    def control_points(self, motors) -> np.ndarray:
        """Where the lattice motors carry their rest control points: P_uvk = D_uvk(P⁰_uvk).

        The classic FFD lattice that matches a motor lattice (for `pose_classic`).
        """
        m = as_motors(motors, self.n_motors, "motors")
        return m.apply(self.rest_control_points().reshape(-1, 3)).reshape(*self._shape, 3)

    def pose_classic(self, control_points) -> np.ndarray:
        """Classic positional FFD for moved control points (l, m, n, 3): p + Σ w (P − P⁰)."""
        P = np.asarray(control_points, dtype=np.float64)
        if P.shape != (*self._shape, 3):
            raise InputError(f"control_points: expected shape {(*self._shape, 3)}, got {P.shape}")
        return self.displace((P - self.rest_control_points()).reshape(-1, 3))

    def identity_lattice(self):
        """The rest lattice: identity motors of shape (l, m, n)."""
        return Motor.identity(self._shape)
