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

from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from rigkit.algebra.motor import Motor
from rigkit.errors import InputError, MeshError
from skins.bases import bezier
from skins.weighted import MotorLike, WeightedDeformer, as_motors

__all__ = ["FreeFormDeformer", "bernstein", "ffd_weights", "lattice_coordinates"]


def bernstein(degree: int, t: ArrayLike) -> np.ndarray:
    """Bernstein basis B_i^d(t) = C(d, i) t^i (1 − t)^(d − i), i = 0..d.

    A partition of unity, non-negative on [0, 1], with linear precision Σ_i (i/d) B_i^d = t.

    Parameters
    ----------
    degree : int
        d ≥ 0.
    t : array_like
        Parameters (…) in [0, 1].

    Returns
    -------
    numpy.ndarray
        (…, d + 1).

    Examples
    --------
    >>> bernstein(2, [0.5]).tolist()
    [[0.25, 0.5, 0.25]]
    """
    if degree < 0:
        raise InputError(f"bernstein: degree must be >= 0, got {degree}")
    t = np.asarray(t, dtype=np.float64)
    if degree == 0:
        return np.ones((*t.shape, 1))
    return bezier(degree)(t)  # the spline path's Bézier basis: one implementation of B_i^d


def _box_frame(frame: MotorLike | None) -> Motor | None:
    if frame is None:
        return None
    return as_motors(frame, 1, "frame")


def lattice_coordinates(
    points: ArrayLike, lower: ArrayLike, upper: ArrayLike, frame: MotorLike | None = None
) -> np.ndarray:
    """Coordinates s of ``points`` in the box [lower, upper] (box-local axes); not clamped.

    Parameters
    ----------
    points : array_like
        (V, 3) world positions.
    lower, upper : array_like
        (3,) box corners in box-local coordinates, lower < upper.
    frame : Motor, optional
        Places the box in the world (box-local → world); axis-aligned when None.

    Returns
    -------
    numpy.ndarray
        (V, 3); inside the box s ∈ [0, 1]³.

    Examples
    --------
    >>> lattice_coordinates([[1.0, 1.0, 1.0]], [0, 0, 0], [2, 4, 1]).tolist()
    [[0.5, 0.25, 1.0]]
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


def ffd_weights(coords: ArrayLike, shape: tuple[int, int, int]) -> np.ndarray:
    """Tensor-product Bernstein weights of lattice coordinates, in C order of the lattice.

    Coordinates are clamped to [0, 1] (see the module docstring on vertices outside the box).

    Parameters
    ----------
    coords : array_like
        (V, 3) lattice coordinates.
    shape : tuple of int
        (l, m, n), each ≥ 2.

    Returns
    -------
    numpy.ndarray
        (V, l·m·n), rows summing to one.

    Examples
    --------
    >>> ffd_weights([[0.0, 0.0, 1.0]], (2, 2, 2)).tolist()
    [[0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]]
    """
    nu, nv, nk = _check_shape(shape)  # the paper's l × m × n
    s = np.clip(np.asarray(coords, dtype=np.float64), 0.0, 1.0)
    bu, bv, bk = bernstein(nu - 1, s[:, 0]), bernstein(nv - 1, s[:, 1]), bernstein(nk - 1, s[:, 2])
    w = bu[:, :, None, None] * bv[:, None, :, None] * bk[:, None, None, :]
    return w.reshape(s.shape[0], nu * nv * nk)


def _check_shape(shape: Any) -> tuple[int, int, int]:
    try:
        nu, nv, nk = (int(x) for x in shape)
    except (TypeError, ValueError):
        raise InputError(f"lattice shape: expected (l, m, n), got {shape!r}") from None
    if min(nu, nv, nk) < 2:
        raise InputError(f"lattice shape: every dimension needs at least 2 control points, got {shape}")
    return nu, nv, nk


class FreeFormDeformer(WeightedDeformer):
    """An l×m×n lattice of motors over a box; a `WeightedDeformer` with Bernstein weights.

    Lattice motors are indexed [u, v, k] in C order; `pose` takes them as a `Motor` of
    shape (l, m, n) (or flat).

    Parameters
    ----------
    points : array_like
        (V, 3) the points (mesh vertices) to deform.
    shape : tuple of int, optional
        Lattice size (l, m, n), each ≥ 2 (default 3×3×3).
    lower, upper : array_like, optional
        The box in box-local coordinates; default the points' bounds (in the box frame)
        enlarged by ``padding`` (a fraction of the extent on each side).
    frame : Motor, optional
        The box frame (box-local → world).
    padding : float, optional
    k : int, optional
        Keep the k largest weights per vertex.
    rest_normals, faces : array_like, optional
        For :meth:`pose_normals` (see :class:`~skins.weighted.WeightedDeformer`).

    Examples
    --------
    >>> p = np.array([[0.0, 0, 0], [1, 1, 1], [0.5, 0.5, 0.5]])
    >>> ffd = FreeFormDeformer(p, (2, 2, 2))
    >>> np.array_equal(ffd.pose(ffd.identity_lattice()), p)
    True
    """

    def __init__(
        self,
        points: ArrayLike,
        shape: tuple[int, int, int] = (3, 3, 3),
        *,
        lower: ArrayLike | None = None,
        upper: ArrayLike | None = None,
        frame: MotorLike | None = None,
        padding: float = 0.0,
        k: int | None = None,
        rest_normals: ArrayLike | None = None,
        faces: ArrayLike | None = None,
    ) -> None:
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
        super().__init__(p, ffd_weights(self._coords, self._shape), None, k=k, rest_normals=rest_normals, faces=faces)

    @property
    def shape(self) -> tuple[int, int, int]:
        """The lattice size (l, m, n).

        Examples
        --------
        >>> FreeFormDeformer(np.eye(3), (2, 3, 2)).shape
        (2, 3, 2)
        """
        return self._shape

    @property
    def box(self) -> tuple[np.ndarray, np.ndarray]:
        """(lower, upper) corners of the box in box-local coordinates.

        Examples
        --------
        >>> [c.tolist() for c in FreeFormDeformer(np.eye(3), (2, 2, 2)).box]
        [[0.0, 0.0, 0.0], [1.0, 1.0, 1.0]]
        """
        return self._lower, self._upper

    @property
    def frame(self) -> Motor | None:
        """The box frame (`Motor`, box-local → world), or None for an axis-aligned box.

        Examples
        --------
        >>> FreeFormDeformer(np.eye(3), (2, 2, 2)).frame is None
        True
        """
        return self._frame

    @property
    def lattice_coordinates(self) -> np.ndarray:
        """Each vertex's unclamped lattice coordinates (V, 3).

        Examples
        --------
        >>> FreeFormDeformer(np.eye(3), (2, 2, 2)).lattice_coordinates.tolist()
        [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]
        """
        return self._coords

    def rest_control_points(self) -> np.ndarray:
        """World positions P⁰_uvk of the rest lattice.

        Returns
        -------
        numpy.ndarray
            (l, m, n, 3).

        Examples
        --------
        >>> FreeFormDeformer(np.eye(3), (2, 2, 2)).rest_control_points()[1, 0, 1].tolist()
        [1.0, 0.0, 1.0]
        """
        nu, nv, nk = self._shape
        g = np.stack(
            np.meshgrid(np.linspace(0, 1, nu), np.linspace(0, 1, nv), np.linspace(0, 1, nk), indexing="ij"), axis=-1
        )
        pts = self._lower + g * (self._upper - self._lower)
        if self._frame is not None:
            pts = self._frame.apply(pts)
        return pts

    def control_points(self, motors: MotorLike) -> np.ndarray:
        """Where the lattice motors carry their rest control points: P_uvk = D_uvk(P⁰_uvk).

        The classic FFD lattice that matches a motor lattice (for `pose_classic`).

        Parameters
        ----------
        motors : Motor or array_like
            The l·m·n lattice motors.

        Returns
        -------
        numpy.ndarray
            (l, m, n, 3).

        Examples
        --------
        >>> ffd = FreeFormDeformer(np.eye(3), (2, 2, 2))
        >>> up = Motor.from_translation(np.tile([0, 0, 1.0], (8, 1)))
        >>> (ffd.control_points(up) - ffd.rest_control_points())[0, 0, 0].tolist()
        [0.0, 0.0, 1.0]
        """
        m = as_motors(motors, self.n_motors, "motors")
        return m.apply(self.rest_control_points().reshape(-1, 3)).reshape(*self._shape, 3)

    def pose_classic(self, control_points: ArrayLike) -> np.ndarray:
        """Classic positional FFD for moved control points: p + Σ w (P − P⁰).

        Parameters
        ----------
        control_points : array_like
            (l, m, n, 3) moved control points.

        Returns
        -------
        numpy.ndarray
            (V, 3) positions.

        Examples
        --------
        >>> ffd = FreeFormDeformer(np.eye(3), (2, 2, 2))
        >>> ffd.pose_classic(ffd.rest_control_points() + [0, 0, 2.0]).tolist()
        [[1.0, 0.0, 2.0], [0.0, 1.0, 2.0], [0.0, 0.0, 3.0]]
        """
        P = np.asarray(control_points, dtype=np.float64)
        if P.shape != (*self._shape, 3):
            raise InputError(f"control_points: expected shape {(*self._shape, 3)}, got {P.shape}")
        return self.displace((P - self.rest_control_points()).reshape(-1, 3))

    def identity_lattice(self) -> Motor:
        """The rest lattice: identity motors.

        Returns
        -------
        Motor
            Shape (l, m, n).

        Examples
        --------
        >>> FreeFormDeformer(np.eye(3), (2, 3, 2)).identity_lattice().shape
        (2, 3, 2)
        """
        return Motor.identity(self._shape)
