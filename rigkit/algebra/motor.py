"""Motors: rigid-body motions in conformal geometric algebra G(4,1).

A :class:`Motor` is a batch (any leading shape) of even multivectors M with M M̃ = 1,
stored as float64 components ``(1, e12, e31, e23, e1∞, e2∞, e3∞, e123∞)``. It acts on
a point x by the sandwich X' = M X M̃ on X = o + x + ½|x|²∞.

Conventions (shared by all of rigkit; they match the ``clifford`` package):

- translator by +t: T = 1 − ½ t∞; rotor for a right-handed rotation by θ about the unit
  axis n: R = exp(−θ/2 · n I3);
- M = T R rotates first, then translates; ``a * b`` is the geometric product and
  applies ``b`` first, then ``a`` (like ``scipy`` ``Rotation`` and ``RigidTransform``);
- ``log`` returns bivectors (…, 6) in the order (e12, e31, e23, e1∞, e2∞, e3∞); a pure
  translation t has log (0, 0, 0, −t/2);
- M and −M are the same motion; ``log`` and the blends pick the representative with a
  non-negative scalar part.

Blending in log space, exp(Σ_j w_j log M_j), is the paper's interpolation of motors.
Deformers blend *relative* motors (posed × inverse rest) so that a global rigid motion
of all motors moves the result rigidly.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Iterator
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike

if TYPE_CHECKING:  # imported where used: scipy.spatial costs more than the rest of rigkit's start-up
    from scipy.spatial.transform import RigidTransform, Rotation

from rigkit.algebra import kernels as K
from rigkit.algebra.screw import screw_apply
from rigkit.errors import MotorError

_TOL = 1e-6


def _as_float_array(x: ArrayLike, name: str, last: int | tuple[int, ...]) -> np.ndarray:
    try:
        a = np.asarray(x, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise MotorError(f"{name}: cannot be read as a float array ({exc})") from None
    want = (last,) if isinstance(last, int) else last
    if a.ndim < len(want) or a.shape[a.ndim - len(want) :] != want:
        raise MotorError(f"{name}: expected shape (..., {', '.join(map(str, want))}), got {a.shape}")
    if not np.isfinite(a).all():
        entry = int(np.flatnonzero(~np.isfinite(a))[0]) // int(np.prod(want))
        raise MotorError(f"{name}: non-finite value (NaN or inf) in entry {entry}")
    return a


def _flat(a: np.ndarray, width: int) -> np.ndarray:
    return np.ascontiguousarray(a.reshape(-1, width))


def _rows(a: np.ndarray, shape: tuple[int, ...], width: int) -> np.ndarray:
    """``a`` as rows for a kernel over the broadcast ``shape``.

    A single entry stays one row (the kernels broadcast a row count of 1) and a full batch is
    not copied; only a partial broadcast is materialized.
    """
    if a.size == width and math.prod(shape) != 0:
        return np.ascontiguousarray(a.reshape(1, width))
    if a.shape[:-1] == shape:
        return _flat(a, width)
    return _flat(np.broadcast_to(a, (*shape, width)), width)


def _rescaled(a: np.ndarray) -> np.ndarray:
    """``a`` divided by the largest magnitude of each row (last axis; zero rows kept).

    Motors and quaternions given up to scale are normalized by a norm, and the norm's
    squares overflow above ~1e154 and vanish below ~1e-162 (a subnormal quaternion would be
    rejected as zero, a huge one turned into zeros): dividing by the row's peak first puts
    every row's norm in [1, √width].
    """
    peak = np.abs(a).max(axis=-1, keepdims=True) if a.size else np.ones((*a.shape[:-1], 1))
    return a / np.where(peak > 0.0, peak, 1.0)


class Motor:
    """A batch of rigid-body motions (CGA motors); immutable, float64, any leading shape.

    Build motors with the ``from_*`` constructors, :meth:`identity` or :meth:`exp`;
    ``Motor(components)`` takes raw components and normalizes them. Motors compose by
    ``*`` (the geometric product), which applies the right operand first:
    ``(a * b).apply(p) == a.apply(b.apply(p))``, as for scipy's ``RigidTransform``.

    Parameters
    ----------
    components : (..., 8) array_like or Motor
        Components in the order (1, e12, e31, e23, e1∞, e2∞, e3∞, e123∞), given up to a
        positive scale; arrays that are not motors within tolerance raise
        :class:`rigkit.MotorError`.
    normalize : bool, optional
        Project onto M M̃ = 1 after checking (default). ``False`` stores the components as given.

    Examples
    --------
    >>> a = Motor.from_rotvec([0.0, 0.0, np.pi / 2])
    >>> b = Motor.from_translation([1.0, 0.0, 0.0])
    >>> np.round((a * b).apply([0.0, 0.0, 0.0]), 12).tolist()
    [0.0, 1.0, 0.0]
    >>> np.allclose((a * b).apply([1.0, 2.0, 3.0]), a.apply(b.apply([1.0, 2.0, 3.0])))
    True
    >>> Motor.identity(4).shape
    (4,)
    """

    __slots__ = ("_c",)
    _c: np.ndarray
    __array_priority__ = 100  # so that `ndarray * Motor` defers to us and errors clearly

    def __init__(self, components: ArrayLike | Motor, *, normalize: bool = True) -> None:
        if isinstance(components, Motor):
            self._c = components._c
            return
        c = _as_float_array(components, "motor components", 8)
        if normalize:
            flat = _rescaled(_flat(c, 8))
            rot = flat[:, [0, 1, 2, 3]]
            rnorm = np.sqrt(np.einsum("ij,ij->i", rot, rot))
            if flat.shape[0] and rnorm.min() < 1e-12:
                i = int(np.argmin(rnorm))
                raise MotorError(f"motor components: entry {i} has a zero rotation part; not a motor")
            dual = flat[:, [7, 4, 5, 6]] / rnorm[:, None]
            q = np.stack([flat[:, 0], -flat[:, 3], -flat[:, 2], -flat[:, 1]], axis=-1) / rnorm[:, None]
            ortho = np.abs(np.einsum("ij,ij->i", q, dual)) / np.maximum(1.0, np.linalg.norm(dual, axis=1))
            if flat.shape[0] and ortho.max() > _TOL:
                i = int(np.argmax(ortho))
                raise MotorError(
                    f"motor components: entry {i} is not a rigid motion (M M̃ ≠ 1: rotor·dual = {ortho[i]:.3g})"
                )
            c = K.normalize(flat).reshape(c.shape)
        c = np.array(c, dtype=np.float64, copy=True)
        c.setflags(write=False)
        self._c = c

    @classmethod
    def _wrap(cls, c: np.ndarray) -> Motor:
        m = object.__new__(cls)
        c = np.asarray(c, dtype=np.float64)
        c.setflags(write=False)
        m._c = c
        return m

    # ----------------------------------------------------------------- constructors
    @classmethod
    def identity(cls, shape: int | tuple[int, ...] = ()) -> Motor:
        """The identity motion, broadcast to a batch shape.

        Parameters
        ----------
        shape : int or tuple of int, optional
            Batch shape; ``()`` (default) gives a single motor.

        Returns
        -------
        Motor
            Identity motors of that shape.

        Examples
        --------
        >>> Motor.identity(3).apply([1.0, 2.0, 3.0]).tolist()
        [[1.0, 2.0, 3.0], [1.0, 2.0, 3.0], [1.0, 2.0, 3.0]]
        """
        shape = (shape,) if isinstance(shape, int) else tuple(shape)
        c = np.zeros((*shape, 8))
        c[..., 0] = 1.0
        return cls._wrap(c)

    @classmethod
    def from_translation(cls, translation: ArrayLike) -> Motor:
        """Pure translations, T = 1 − ½ t∞.

        Parameters
        ----------
        translation : (..., 3) array_like
            Translation vectors.

        Returns
        -------
        Motor
            Motors of batch shape ``translation.shape[:-1]``.

        Examples
        --------
        >>> Motor.from_translation([1.0, 2.0, 3.0]).apply([0.0, 0.0, 1.0]).tolist()
        [1.0, 2.0, 4.0]
        """
        t = _as_float_array(translation, "translation", 3)
        c = np.zeros((*t.shape[:-1], 8))
        c[..., 0] = 1.0
        c[..., 4:7] = -0.5 * t
        return cls._wrap(c)

    @classmethod
    def from_quaternion(cls, quaternion: ArrayLike, translation: ArrayLike | None = None) -> Motor:
        """Rotations by quaternions in (x, y, z, w) order (scipy's and glTF's), then a translation.

        Parameters
        ----------
        quaternion : (..., 4) array_like
            Rotation quaternions, given up to scale (normalized here); a zero one is an error.
        translation : (..., 3) array_like, optional
            Applied after the rotation; zero when omitted. Broadcasts against ``quaternion``.

        Returns
        -------
        Motor
            Motors of the broadcast batch shape.

        Examples
        --------
        >>> m = Motor.from_quaternion([0.0, 0.0, 1.0, 1.0], translation=[0.0, 0.0, 5.0])
        >>> np.round(m.apply([1.0, 0.0, 0.0]), 12).tolist()
        [0.0, 1.0, 5.0]
        """
        q = _rescaled(_as_float_array(quaternion, "quaternion", 4))
        norm = np.linalg.norm(q, axis=-1, keepdims=True)
        if q.size and norm.min() < 1e-12:
            raise MotorError("quaternion: zero-norm quaternion")
        q = q / norm
        t = np.zeros((*q.shape[:-1], 3)) if translation is None else _as_float_array(translation, "translation", 3)
        shape = np.broadcast_shapes(q.shape[:-1], t.shape[:-1])
        qf = _flat(np.broadcast_to(q, (*shape, 4)), 4)
        tf = _flat(np.broadcast_to(t, (*shape, 3)), 3)
        return cls._wrap(K.from_quaternion_translation(qf, tf).reshape((*shape, 8)))

    @classmethod
    def from_rotvec(cls, rotvec: ArrayLike, translation: ArrayLike | None = None) -> Motor:
        """Right-handed rotations by rotation vectors (radians), then a translation.

        Parameters
        ----------
        rotvec : (..., 3) array_like
            Axis times angle.
        translation : (..., 3) array_like, optional
            Applied after the rotation; zero when omitted.

        Returns
        -------
        Motor
            Motors of the broadcast batch shape.

        Examples
        --------
        >>> m = Motor.from_rotvec([0.0, 0.0, np.pi / 2], translation=[1.0, 0.0, 0.0])
        >>> np.round(m.apply([1.0, 0.0, 0.0]), 12).tolist()
        [1.0, 1.0, 0.0]
        """
        rv = _as_float_array(rotvec, "rotvec", 3)
        t = np.zeros(rv.shape) if translation is None else translation
        half = np.zeros((*rv.shape[:-1], 6))
        half[..., 0] = -0.5 * rv[..., 2]
        half[..., 1] = -0.5 * rv[..., 1]
        half[..., 2] = -0.5 * rv[..., 0]
        rot = cls.exp(half)
        return cls.from_translation(t) * rot

    @classmethod
    def from_rotation(cls, rotation: Rotation, translation: ArrayLike | None = None) -> Motor:
        """Motors from a :class:`scipy.spatial.transform.Rotation`, then a translation.

        Parameters
        ----------
        rotation : scipy.spatial.transform.Rotation
            Single or batched rotation.
        translation : (..., 3) array_like, optional
            Applied after the rotation; zero when omitted.

        Returns
        -------
        Motor
            Motors of the rotation's (broadcast) batch shape.

        Examples
        --------
        >>> from scipy.spatial.transform import Rotation
        >>> r = Rotation.from_euler("z", 90, degrees=True)
        >>> np.allclose(Motor.from_rotation(r).apply([1.0, 0.0, 0.0]), r.apply([1.0, 0.0, 0.0]))
        True
        """
        from scipy.spatial.transform import Rotation

        if not isinstance(rotation, Rotation):
            raise MotorError(f"rotation: expected scipy Rotation, got {type(rotation).__name__}")
        return cls.from_quaternion(rotation.as_quat(), translation)

    @classmethod
    def from_rigid_transform(cls, transform: RigidTransform) -> Motor:
        """Motors from a :class:`scipy.spatial.transform.RigidTransform`.

        Parameters
        ----------
        transform : scipy.spatial.transform.RigidTransform
            Single or batched rigid transform.

        Returns
        -------
        Motor
            The same motions.

        Examples
        --------
        >>> from scipy.spatial.transform import RigidTransform
        >>> tf = RigidTransform.from_exp_coords([0.1, 0.2, 0.3, 1.0, 2.0, 3.0])
        >>> np.allclose(Motor.from_rigid_transform(tf).apply([1.0, 1.0, 1.0]), tf.apply([1.0, 1.0, 1.0]))
        True
        """
        from scipy.spatial.transform import RigidTransform

        if not isinstance(transform, RigidTransform):
            raise MotorError(f"transform: expected scipy RigidTransform, got {type(transform).__name__}")
        return cls.from_quaternion(transform.rotation.as_quat(), transform.translation)

    @classmethod
    def from_matrix(cls, matrix: ArrayLike, *, atol: float = 1e-6) -> Motor:
        """Motors from homogeneous rigid 4×4 matrices (column-vector convention).

        Parameters
        ----------
        matrix : (..., 4, 4) array_like
            ``[[R, t], [0, 0, 0, 1]]``.
        atol : float, optional
            Tolerance on RᵀR = I and on the last row. Scale, shear and mirroring have no motor
            and raise :class:`rigkit.MotorError`.

        Returns
        -------
        Motor
            Motors of batch shape ``matrix.shape[:-2]``.

        Examples
        --------
        >>> m = Motor.random(rng=0)
        >>> np.allclose(Motor.from_matrix(m.as_matrix()).as_array(), m.aligned().as_array())
        True
        """
        m = _as_float_array(matrix, "matrix", (4, 4))
        flat = np.ascontiguousarray(m.reshape(-1, 4, 4))
        c, err, det, bottom, orthogonal = K.from_rigid_matrices(flat)
        bad = (err > atol) | (det <= 0) | (bottom > atol)
        if bad.any():
            i = int(np.argmax(bad))
            why = (
                "its last row is not (0, 0, 0, 1)"
                if bottom[i] > atol
                else "it mirrors (det < 0)"
                if det[i] <= 0
                else f"its 3×3 block is not orthonormal (|RᵀR − I| = {err[i]:.3g})"
            )
            raise MotorError(f"matrix: entry {i} is not a rigid motion: {why}")
        if not orthogonal.all():  # scipy's nearest rotation first (an SVD), for the few off by rounding
            from scipy.spatial.transform import Rotation

            rows = ~orthogonal
            q = Rotation.from_matrix(flat[rows, :3, :3]).as_quat()
            c[rows] = K.from_quaternion_translation(q, np.ascontiguousarray(flat[rows, :3, 3]))
        return cls._wrap(c.reshape((*m.shape[:-2], 8)))

    @classmethod
    def from_dual_quaternion(cls, dual_quaternion: ArrayLike, *, scalar_first: bool = False) -> Motor:
        """Motors from unit dual quaternions in scipy's ``RigidTransform.from_dual_quat`` layout.

        Parameters
        ----------
        dual_quaternion : (..., 8) array_like
            Real part then dual part, each (x, y, z, w), with the textbook sign q_d = ½ t q_r.
        scalar_first : bool, optional
            Each part is (w, x, y, z) instead.

        Returns
        -------
        Motor
            Motors of batch shape ``dual_quaternion.shape[:-1]``.

        Examples
        --------
        >>> m = Motor.random(5, rng=1)
        >>> bool(Motor.from_dual_quaternion(m.as_dual_quaternion()).approx_equal(m).all())
        True
        """
        dq = _rescaled(_as_float_array(dual_quaternion, "dual quaternion", 8))
        real, dual = dq[..., :4], dq[..., 4:]
        if scalar_first:
            real = np.roll(real, -1, axis=-1)
            dual = np.roll(dual, -1, axis=-1)
        rn = np.linalg.norm(real, axis=-1, keepdims=True)
        if real.size and rn.min() < 1e-12:
            raise MotorError("dual quaternion: zero real part")
        c = np.empty(dq.shape)
        c[..., 0] = real[..., 3]
        c[..., 3] = -real[..., 0]
        c[..., 2] = -real[..., 1]
        c[..., 1] = -real[..., 2]
        # CGA dual part is the negated textbook one.
        c[..., 7] = -dual[..., 3]
        c[..., 4] = -dual[..., 0]
        c[..., 5] = -dual[..., 1]
        c[..., 6] = -dual[..., 2]
        return cls(c)

    @classmethod
    def exp(cls, bivectors: ArrayLike) -> Motor:
        """Motor exponential of bivectors.

        A closed form: the screw motion by angle 2|ω| about ω, ω = −(b23, b31, b12), exact at
        zero and for pure translations (a translation t has the bivector (0, 0, 0, −t/2)).

        Parameters
        ----------
        bivectors : (..., 6) array_like
            Components (e12, e31, e23, e1∞, e2∞, e3∞).

        Returns
        -------
        Motor
            Motors of batch shape ``bivectors.shape[:-1]``.

        Examples
        --------
        >>> Motor.exp([0.0, 0.0, 0.0, -0.5, 0.0, 0.0]).apply([0.0, 0.0, 0.0]).tolist()
        [1.0, 0.0, 0.0]
        >>> m = Motor.random(3, rng=2)
        >>> bool(Motor.exp(m.log()).approx_equal(m).all())
        True
        """
        b = _as_float_array(bivectors, "bivectors", 6)
        return cls._wrap(K.exp(_flat(b, 6)).reshape((*b.shape[:-1], 8)))

    @classmethod
    def random(
        cls,
        shape: int | tuple[int, ...] = (),
        *,
        translation_scale: float = 1.0,
        rng: np.random.Generator | int | None = None,
    ) -> Motor:
        """Uniformly random rotations with normally distributed translations (tests and demos).

        Parameters
        ----------
        shape : int or tuple of int, optional
            Batch shape; ``()`` gives one motor.
        translation_scale : float, optional
            Standard deviation of each translation component.
        rng : numpy.random.Generator or int, optional
            Generator or seed.

        Returns
        -------
        Motor
            Random motors.

        Examples
        --------
        >>> Motor.random((2, 3), rng=0).shape
        (2, 3)
        """
        rng = np.random.default_rng(rng)
        shape = (shape,) if isinstance(shape, int) else tuple(shape)
        q = rng.normal(size=(*shape, 4))
        return cls.from_quaternion(q, translation_scale * rng.normal(size=(*shape, 3)))

    @classmethod
    def concatenate(cls, motors: Iterable[Motor]) -> Motor:
        """Join batches of motors along their first axis (a single motor counts as one).

        Parameters
        ----------
        motors : iterable of Motor
            At least one.

        Returns
        -------
        Motor
            Their concatenation.

        Examples
        --------
        >>> Motor.concatenate([Motor.identity(2), Motor.identity()]).shape
        (3,)
        """
        parts = [np.atleast_2d(m._c) if isinstance(m, Motor) else None for m in motors]
        if any(p is None for p in parts):
            raise MotorError("concatenate: every item must be a Motor")
        if not parts:
            raise MotorError("concatenate: nothing to join")
        return cls._wrap(np.concatenate(parts, axis=0))

    # ------------------------------------------------------------------ outputs
    def as_array(self) -> np.ndarray:
        """The components, a writable copy.

        Returns
        -------
        (..., 8) ndarray
            Order (1, e12, e31, e23, e1∞, e2∞, e3∞, e123∞).

        Examples
        --------
        >>> Motor.identity().as_array().tolist()
        [1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
        """
        return self._c.copy()

    def as_matrix(self) -> np.ndarray:
        """Homogeneous rigid 4×4 matrices (column-vector convention).

        Returns
        -------
        (..., 4, 4) ndarray
            ``[[R, t], [0, 0, 0, 1]]``; ``a.as_matrix() @ b.as_matrix()`` is ``(a * b).as_matrix()``.

        Examples
        --------
        >>> Motor.from_translation([1.0, 2.0, 3.0]).as_matrix()[:3, 3].tolist()
        [1.0, 2.0, 3.0]
        """
        return K.to_matrix(_flat(self._c, 8)).reshape((*self.shape, 4, 4))

    def as_quaternion(self) -> np.ndarray:
        """Rotation quaternions in (x, y, z, w) order (glTF's and scipy's), with w ≥ 0.

        Returns
        -------
        (..., 4) ndarray
            Unit quaternions.

        Examples
        --------
        >>> np.round(Motor.from_rotvec([np.pi / 2, 0.0, 0.0]).as_quaternion(), 6).tolist()
        [0.707107, 0.0, 0.0, 0.707107]
        """
        q = K.quaternion(_flat(self._c, 8))
        q *= np.where(q[:, 3:4] < 0, -1.0, 1.0)
        return q.reshape((*self.shape, 4))

    @property
    def translation(self) -> np.ndarray:
        """Translation: where each motion takes the origin.

        Returns
        -------
        (..., 3) ndarray
            Translation vectors.

        Examples
        --------
        >>> np.round(Motor.from_rotvec([0.0, 0.0, 1.0], translation=[4.0, 5.0, 6.0]).translation, 12).tolist()
        [4.0, 5.0, 6.0]
        """
        return K.translation(_flat(self._c, 8)).reshape((*self.shape, 3))

    def as_rotvec(self) -> np.ndarray:
        """Rotation vectors of the rotation parts (angle in [0, π]).

        Returns
        -------
        (..., 3) ndarray
            Axis times angle, radians.

        Examples
        --------
        >>> np.round(Motor.from_rotvec([0.0, 0.3, 0.0]).as_rotvec(), 12).tolist()
        [0.0, 0.3, 0.0]
        """
        from scipy.spatial.transform import Rotation

        return Rotation.from_quat(self.as_quaternion().reshape(-1, 4)).as_rotvec().reshape((*self.shape, 3))

    def as_rotation(self) -> Rotation:
        """The rotation parts as a :class:`scipy.spatial.transform.Rotation`.

        Returns
        -------
        scipy.spatial.transform.Rotation
            Of the motors' batch shape.

        Examples
        --------
        >>> float(np.round(Motor.from_rotvec([0.0, 0.0, 0.5]).as_rotation().magnitude(), 12))
        0.5
        """
        from scipy.spatial.transform import Rotation

        q = self.as_quaternion()
        return Rotation.from_quat(q)

    def as_rigid_transform(self) -> RigidTransform:
        """The motions as a :class:`scipy.spatial.transform.RigidTransform`.

        Returns
        -------
        scipy.spatial.transform.RigidTransform
            Of the motors' batch shape.

        Examples
        --------
        >>> m = Motor.random(rng=3)
        >>> np.allclose(m.as_rigid_transform().apply([1.0, 2.0, 3.0]), m.apply([1.0, 2.0, 3.0]))
        True
        """
        from scipy.spatial.transform import RigidTransform

        return RigidTransform.from_components(self.translation, self.as_rotation())

    def as_dual_quaternion(self, *, scalar_first: bool = False) -> np.ndarray:
        """Unit dual quaternions in scipy's layout, real part with w ≥ 0.

        Parameters
        ----------
        scalar_first : bool, optional
            Each part as (w, x, y, z) instead of (x, y, z, w).

        Returns
        -------
        (..., 8) ndarray
            Real then dual part, textbook sign q_d = ½ t q_r (the CGA dual part negated).

        Examples
        --------
        >>> from scipy.spatial.transform import RigidTransform
        >>> m = Motor.random(rng=4)
        >>> tf = RigidTransform.from_dual_quat(m.as_dual_quaternion())
        >>> np.allclose(tf.apply([1.0, 0.0, 0.0]), m.apply([1.0, 0.0, 0.0]))
        True
        """
        flat = _flat(self._c, 8)
        sign = np.where(flat[:, 0:1] < 0, -1.0, 1.0)
        real = K.quaternion(flat) * sign
        d = K.dual_part(flat) * sign  # (w, x, y, z), CGA sign
        dual = -np.concatenate([d[:, 1:], d[:, :1]], axis=1)
        if scalar_first:
            real = np.roll(real, 1, axis=-1)
            dual = np.roll(dual, 1, axis=-1)
        return np.concatenate([real, dual], axis=1).reshape((*self.shape, 8))

    def log(self) -> np.ndarray:
        """Logarithm: the bivectors whose exponentials are these motors.

        The representative with non-negative scalar part is used (rotation angle ≤ π); at exactly
        π the result is one of the two valid logarithms.

        Returns
        -------
        (..., 6) ndarray
            Components (e12, e31, e23, e1∞, e2∞, e3∞).

        Examples
        --------
        >>> Motor.from_translation([2.0, 0.0, 0.0]).log().tolist()
        [0.0, 0.0, 0.0, -1.0, 0.0, 0.0]
        """
        return K.log(_flat(self._c, 8)).reshape((*self.shape, 6))

    # -------------------------------------------------------------- operations
    @property
    def shape(self) -> tuple[int, ...]:
        """The batch shape (without the component axis).

        Returns
        -------
        tuple of int
            ``()`` for a single motor.

        Examples
        --------
        >>> Motor.identity((2, 5)).shape
        (2, 5)
        """
        return self._c.shape[:-1]

    @property
    def ndim(self) -> int:
        """Number of batch dimensions.

        Returns
        -------
        int
            ``len(self.shape)``.

        Examples
        --------
        >>> Motor.identity().ndim, Motor.identity((2, 5)).ndim
        (0, 2)
        """
        return self._c.ndim - 1

    @property
    def single(self) -> bool:
        """Whether this is a single motor (empty batch shape).

        Returns
        -------
        bool
            True for ``shape == ()``.

        Examples
        --------
        >>> Motor.identity().single, Motor.identity(1).single
        (True, False)
        """
        return self._c.ndim == 1

    def __len__(self) -> int:
        if self.single:
            raise TypeError("a single Motor has no len()")
        return self._c.shape[0]

    def __getitem__(self, index: Any) -> Motor:
        if self.single:
            raise TypeError("a single Motor cannot be indexed")
        if not isinstance(index, tuple):
            index = (index,)
        if any(i is Ellipsis for i in index):
            raise TypeError("Motor indexing does not accept Ellipsis")
        return Motor._wrap(self._c[(*index, slice(None))])

    def __iter__(self) -> Iterator[Motor]:
        for i in range(len(self)):
            yield self[i]

    def reshape(self, *shape: Any) -> Motor:
        """The same motors with a new batch shape.

        Parameters
        ----------
        *shape : int or tuple of int
            The new batch shape (as for :meth:`numpy.ndarray.reshape`).

        Returns
        -------
        Motor
            A view of the same components.

        Examples
        --------
        >>> Motor.identity(6).reshape(2, 3).shape
        (2, 3)
        """
        if len(shape) == 1 and not isinstance(shape[0], int):
            shape = tuple(shape[0])
        return Motor._wrap(self._c.reshape((*tuple(shape), 8)))

    def _pair(self, other: Motor) -> tuple[np.ndarray, np.ndarray, tuple[int, ...]]:
        shape = np.broadcast_shapes(self.shape, other.shape)
        return _rows(self._c, shape, 8), _rows(other._c, shape, 8), shape

    def __mul__(self, other: Motor) -> Motor:
        """Composition (geometric product): ``(a * b).apply(p) == a.apply(b.apply(p))``.

        Parameters
        ----------
        other : Motor
            Applied first; batch shapes broadcast.

        Returns
        -------
        Motor
            The composed motions.

        Examples
        --------
        >>> a, b = Motor.random(2, rng=5)
        >>> np.allclose((a * b).apply([1.0, 2.0, 3.0]), a.apply(b.apply([1.0, 2.0, 3.0])))
        True
        """
        if not isinstance(other, Motor):
            return NotImplemented
        a, b, shape = self._pair(other)
        return Motor._wrap(K.product(a, b).reshape((*shape, 8)))

    def __rmul__(self, other: Any) -> Any:
        return NotImplemented

    def inv(self) -> Motor:
        """The inverse motions (the reverse M̃ of a unit motor).

        Returns
        -------
        Motor
            ``m.inv() * m`` is the identity.

        Examples
        --------
        >>> m = Motor.random(rng=6)
        >>> bool((m.inv() * m).approx_equal(Motor.identity()))
        True
        """
        return Motor._wrap(K.reverse(self._c))

    def normalized(self) -> Motor:
        """Re-projected onto M M̃ = 1, removing drift after many compositions.

        Returns
        -------
        Motor
            The nearest unit motors.

        Examples
        --------
        >>> m = Motor.random(rng=7)
        >>> bool(m.normalized().approx_equal(m, atol=1e-14))
        True
        """
        return Motor._wrap(K.normalize(_flat(self._c, 8)).reshape(self._c.shape))

    def _points_and_motors(self, points: ArrayLike, name: str) -> tuple[np.ndarray, np.ndarray, tuple[int, ...]]:
        p = _as_float_array(points, name, 3)
        shape = np.broadcast_shapes(self.shape, p.shape[:-1])
        return _rows(self._c, shape, 8), _rows(p, shape, 3), shape

    def apply(self, points: ArrayLike) -> np.ndarray:
        """Move points by the motions (the sandwich M X M̃).

        Parameters
        ----------
        points : (..., 3) array_like
            Points; their leading shape broadcasts against the motors' batch shape.

        Returns
        -------
        (..., 3) ndarray
            The moved points, of the broadcast shape.

        Examples
        --------
        >>> m = Motor.from_rotvec([0.0, 0.0, np.pi], translation=[0.0, 0.0, 1.0])
        >>> (np.round(m.apply([[1.0, 0.0, 0.0], [0.0, 2.0, 0.0]]), 12) + 0.0).tolist()
        [[-1.0, 0.0, 1.0], [0.0, -2.0, 1.0]]
        """
        c, p, shape = self._points_and_motors(points, "points")
        return K.apply(c, p).reshape((*shape, 3))

    def apply_vector(self, vectors: ArrayLike) -> np.ndarray:
        """Rotate directions (normals, bone directions) by the rotation parts only.

        Parameters
        ----------
        vectors : (..., 3) array_like
            Directions; broadcast like :meth:`apply`.

        Returns
        -------
        (..., 3) ndarray
            The rotated directions (translations ignored).

        Examples
        --------
        >>> m = Motor.from_rotvec([0.0, 0.0, np.pi / 2], translation=[5.0, 5.0, 5.0])
        >>> np.round(m.apply_vector([1.0, 0.0, 0.0]), 12).tolist()
        [0.0, 1.0, 0.0]
        """
        c, p, shape = self._points_and_motors(vectors, "vectors")
        return K.apply(c, p, rotate_only=True).reshape((*shape, 3))

    def aligned(self, reference: Motor | None = None) -> Motor:
        """The same motions, with each motor's sign chosen like the reference's.

        Parameters
        ----------
        reference : Motor, optional
            The sign makes each rotor's dot product with the reference's non-negative; without a
            reference the scalar part is made non-negative.

        Returns
        -------
        Motor
            ``±self`` row by row (the same motions).

        Examples
        --------
        >>> m = Motor(-Motor.random(rng=8).as_array(), normalize=False)
        >>> bool(m.aligned().as_array()[0] >= 0), bool(m.aligned().approx_equal(m))
        (True, True)
        """
        if reference is None:
            s = np.where(self._c[..., :1] < 0, -1.0, 1.0)
        else:
            a, b, shape = self._pair(reference)
            dot = np.einsum("ij,ij->i", a[:, :4], b[:, :4])
            s = np.where(dot < 0, -1.0, 1.0)[:, None]
            return Motor._wrap((a * s).reshape((*shape, 8)))
        return Motor._wrap(self._c * s)

    def approx_equal(self, other: Motor, atol: float = 1e-9) -> np.ndarray:
        """Whether each pair is the same motion within a tolerance (componentwise, up to sign).

        Parameters
        ----------
        other : Motor
            Compared motors; batch shapes broadcast.
        atol : float, optional
            Largest componentwise difference.

        Returns
        -------
        ndarray of bool
            Of the broadcast batch shape.

        Examples
        --------
        >>> m = Motor.random(rng=9)
        >>> bool(m.approx_equal(Motor(-m.as_array())))
        True
        """
        a, b, shape = self._pair(other)
        same = np.abs(a - b).max(axis=1) <= atol
        flipped = np.abs(a + b).max(axis=1) <= atol
        return (same | flipped).reshape(shape)

    @property
    def angle(self) -> np.ndarray:
        """Rotation angle of each motion.

        Returns
        -------
        (...,) ndarray
            Radians in [0, π].

        Examples
        --------
        >>> float(np.round(Motor.from_rotvec([0.0, 2.0, 0.0]).angle, 12))
        2.0
        """
        r = self._c
        s = np.sqrt(r[..., 1] ** 2 + r[..., 2] ** 2 + r[..., 3] ** 2)
        return 2.0 * np.arctan2(s, np.abs(r[..., 0]))

    # -------------------------------------------------------------- blending
    @staticmethod
    def interpolate(a: Motor, b: Motor, alpha: ArrayLike) -> Motor:
        """The screw path exp((1 − α) log a + α log b) from ``a`` (α = 0) to ``b`` (α = 1).

        Parameters
        ----------
        a, b : Motor
            End motors; batch shapes broadcast.
        alpha : array_like
            Interpolation parameters, broadcast against the motors' batch shape.

        Returns
        -------
        Motor
            The interpolated motors.

        Examples
        --------
        >>> a = Motor.identity()
        >>> b = Motor.from_translation([2.0, 0.0, 0.0])
        >>> (Motor.interpolate(a, b, 0.25).translation + 0.0).tolist()
        [0.5, 0.0, 0.0]
        """
        la, lb = a.log(), b.log()
        al = np.asarray(alpha, dtype=np.float64)[..., None]
        if not np.isfinite(al).all():
            raise MotorError("alpha: non-finite value")
        return Motor.exp((1.0 - al) * la + al * lb)

    @staticmethod
    def blend(motors: Motor, weights: ArrayLike) -> Motor:
        """Blend motors in log space: exp(Σ_j w_j log M_j).

        Each motor's log is taken in the hemisphere of non-negative scalar part. Weights need
        not sum to one (they then scale the motion); deformers pass a partition of unity.

        Parameters
        ----------
        motors : Motor
            Shape (K,).
        weights : (..., K) array_like
            Blend weights.

        Returns
        -------
        Motor
            Of the weights' batch shape ``weights.shape[:-1]``.

        Examples
        --------
        >>> keys = Motor.from_translation([[0.0, 0.0, 0.0], [0.0, 4.0, 0.0]])
        >>> (Motor.blend(keys, [[0.5, 0.5], [1.0, 0.0]]).translation + 0.0).tolist()
        [[0.0, 2.0, 0.0], [0.0, 0.0, 0.0]]
        """
        if motors.ndim != 1:
            raise MotorError(f"blend: motors must have shape (K,), got {motors.shape}")
        w = np.asarray(weights, dtype=np.float64)
        if w.shape[-1:] != (len(motors),):
            raise MotorError(f"blend: weights must have shape (..., {len(motors)}), got {w.shape}")
        if not np.isfinite(w).all():
            raise MotorError("blend: non-finite weight")
        return Motor.exp(w @ motors.log())

    # -------------------------------------------------------------- display
    def __repr__(self) -> str:
        if self.single:
            rv = self.as_rotvec()
            ang = float(np.linalg.norm(rv))
            axis = rv / ang if ang > 1e-15 else np.array([0.0, 0.0, 1.0])
            t = self.translation
            return (
                f"Motor(angle={np.degrees(ang):.6g}°, axis={np.array2string(axis, precision=4)}, "
                f"translation={np.array2string(t, precision=6)})"
            )
        return f"Motor(shape={self.shape})"

    def __reduce__(self) -> tuple[Any, tuple[np.ndarray]]:
        return (Motor._wrap, (self._c.copy(),))


def exp_apply(bivectors: ArrayLike, points: ArrayLike) -> np.ndarray:
    """Apply exp(B_i) to p_i without building motors: the deformers' fast path.

    Runs the fused kernel of :mod:`rigkit.algebra.screw`; equal to
    ``Motor.exp(bivectors).apply(points)`` to rounding.

    Parameters
    ----------
    bivectors : (..., 6) array_like
        Components (e12, e31, e23, e1∞, e2∞, e3∞).
    points : (..., 3) array_like
        Points; leading shapes broadcast against the bivectors'.

    Returns
    -------
    (..., 3) ndarray
        The moved points, of the broadcast shape.

    Examples
    --------
    >>> b = np.random.default_rng(0).normal(size=(4, 6))
    >>> np.allclose(exp_apply(b, [1.0, 2.0, 3.0]), Motor.exp(b).apply([1.0, 2.0, 3.0]))
    True
    """
    b = _as_float_array(bivectors, "bivectors", 6)
    p = _as_float_array(points, "points", 3)
    shape = np.broadcast_shapes(b.shape[:-1], p.shape[:-1])
    bf = _flat(np.broadcast_to(b, (*shape, 6)), 6)
    pf = _flat(np.broadcast_to(p, (*shape, 3)), 3)
    # the fused kernel reads component-major slabs; row-major views of them cost no copy
    return screw_apply(lambda sl: bf[sl].T, np.ascontiguousarray(pf.T)).reshape((*shape, 3))


def as_motor(x: Motor | ArrayLike) -> Motor:
    """Accept a Motor or raw components.

    Parameters
    ----------
    x : Motor or (..., 8) array_like
        A motor (returned as is) or components (normalized and checked by :class:`Motor`).

    Returns
    -------
    Motor
        The motors.

    Examples
    --------
    >>> as_motor([1.0, 0, 0, 0, 0, 0, 0, 0]).single
    True
    """
    return x if isinstance(x, Motor) else Motor(x)
