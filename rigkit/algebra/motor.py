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
of all motors moves the result rigidly (DESIGN.md §1).
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from typing import Any

import numpy as np
from scipy.spatial.transform import RigidTransform, Rotation

from rigkit.algebra import kernels as K
from rigkit.algebra.screw import screw_apply
from rigkit.errors import MotorError

_TOL = 1e-6


def _as_float_array(x: Any, name: str, last: int | tuple[int, ...]) -> np.ndarray:
    try:
        a = np.asarray(x, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise MotorError(f"{name}: cannot be read as a float array ({exc})") from None
    want = (last,) if isinstance(last, int) else last
    if a.ndim < len(want) or a.shape[a.ndim - len(want):] != want:
        raise MotorError(f"{name}: expected shape (..., {', '.join(map(str, want))}), got {a.shape}")
    if not np.isfinite(a).all():
        entry = int(np.flatnonzero(~np.isfinite(a))[0]) // int(np.prod(want))
        raise MotorError(f"{name}: non-finite value (NaN or inf) in entry {entry}")
    return a


def _flat(a: np.ndarray, width: int) -> np.ndarray:
    return np.ascontiguousarray(a.reshape(-1, width))


def _rescaled(a: np.ndarray) -> np.ndarray:
    """``a`` divided by the largest magnitude of each row (last axis; zero rows kept).

    Motors and quaternions given up to scale are normalized by a norm, and the norm's
    squares overflow above ~1e154 and vanish below ~1e-162 (a subnormal quaternion would be
    rejected as zero, a huge one turned into zeros): dividing by the row's peak first puts
    every row's norm in [1, √width]."""
    peak = np.abs(a).max(axis=-1, keepdims=True) if a.size else np.ones(a.shape[:-1] + (1,))
    return a / np.where(peak > 0.0, peak, 1.0)


class Motor:
    """A batch of rigid-body motions (CGA motors); immutable, float64, any leading shape.

    Build motors with the ``from_*`` constructors, :meth:`identity` or :meth:`exp`;
    ``Motor(components)`` takes raw components (…, 8), normalizes them and rejects
    arrays that are not motors within tolerance.
    """

    __slots__ = ("_c",)
    __array_priority__ = 100  # so that `ndarray * Motor` defers to us and errors clearly

    def __init__(self, components: Any, *, normalize: bool = True):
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
                    f"motor components: entry {i} is not a rigid motion (M M̃ ≠ 1: "
                    f"rotor·dual = {ortho[i]:.3g})")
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
        """The identity motion, broadcast to ``shape``."""
        shape = (shape,) if isinstance(shape, int) else tuple(shape)
        c = np.zeros(shape + (8,))
        c[..., 0] = 1.0
        return cls._wrap(c)

    @classmethod
    def from_translation(cls, translation: Any) -> Motor:
        """Pure translations by ``translation`` (…, 3): T = 1 − ½ t∞."""
        t = _as_float_array(translation, "translation", 3)
        c = np.zeros(t.shape[:-1] + (8,))
        c[..., 0] = 1.0
        c[..., 4:7] = -0.5 * t
        return cls._wrap(c)

    @classmethod
    def from_quaternion(cls, quaternion: Any, translation: Any = None) -> Motor:
        """Rotation by unit quaternions (…, 4) in (x, y, z, w) order — scipy's and glTF's —
        followed by ``translation`` (…, 3). Quaternions are normalized; zero ones are an error."""
        q = _rescaled(_as_float_array(quaternion, "quaternion", 4))
        norm = np.linalg.norm(q, axis=-1, keepdims=True)
        if q.size and norm.min() < 1e-12:
            raise MotorError("quaternion: zero-norm quaternion")
        q = q / norm
        t = np.zeros(q.shape[:-1] + (3,)) if translation is None else _as_float_array(translation, "translation", 3)
        shape = np.broadcast_shapes(q.shape[:-1], t.shape[:-1])
        qf = _flat(np.broadcast_to(q, shape + (4,)), 4)
        tf = _flat(np.broadcast_to(t, shape + (3,)), 3)
        return cls._wrap(K.from_quaternion_translation(qf, tf).reshape(shape + (8,)))

    @classmethod
    def from_rotvec(cls, rotvec: Any, translation: Any = None) -> Motor:
        """Right-handed rotation by rotation vectors (…, 3) (radians), then ``translation``."""
        rv = _as_float_array(rotvec, "rotvec", 3)
        t = np.zeros(rv.shape) if translation is None else translation
        half = np.zeros(rv.shape[:-1] + (6,))
        half[..., 0] = -0.5 * rv[..., 2]
        half[..., 1] = -0.5 * rv[..., 1]
        half[..., 2] = -0.5 * rv[..., 0]
        rot = cls.exp(half)
        return cls.from_translation(t) * rot

    @classmethod
    def from_rotation(cls, rotation: Rotation, translation: Any = None) -> Motor:
        """From a :class:`scipy.spatial.transform.Rotation`, then ``translation``."""
        if not isinstance(rotation, Rotation):
            raise MotorError(f"rotation: expected scipy Rotation, got {type(rotation).__name__}")
        return cls.from_quaternion(rotation.as_quat(), translation)

    @classmethod
    def from_rigid_transform(cls, transform: RigidTransform) -> Motor:
        """From a :class:`scipy.spatial.transform.RigidTransform`."""
        if not isinstance(transform, RigidTransform):
            raise MotorError(f"transform: expected scipy RigidTransform, got {type(transform).__name__}")
        return cls.from_quaternion(transform.rotation.as_quat(), transform.translation)

    @classmethod
    def from_matrix(cls, matrix: Any, *, atol: float = 1e-6) -> Motor:
        """From homogeneous rigid 4×4 matrices (…, 4, 4).

        A matrix whose 3×3 block is not a rotation within ``atol`` (orthonormal, det +1)
        or whose last row is not (0, 0, 0, 1) is an error — scale, shear and mirroring
        have no motor.
        """
        m = _as_float_array(matrix, "matrix", (4, 4))
        flat = m.reshape(-1, 4, 4)
        rot = flat[:, :3, :3]
        gram = np.einsum("nki,nkj->nij", rot, rot) - np.eye(3)
        err = np.abs(gram).reshape(len(flat), -1).max(axis=1) if len(flat) else np.zeros(0)
        det = np.linalg.det(rot) if len(flat) else np.zeros(0)
        bottom = np.abs(flat[:, 3, :] - [0, 0, 0, 1]).max(axis=1) if len(flat) else np.zeros(0)
        bad = (err > atol) | (det <= 0) | (bottom > atol)
        if bad.any():
            i = int(np.argmax(bad))
            why = ("its last row is not (0, 0, 0, 1)" if bottom[i] > atol
                   else "it mirrors (det < 0)" if det[i] <= 0
                   else f"its 3×3 block is not orthonormal (|RᵀR − I| = {err[i]:.3g})")
            raise MotorError(f"matrix: entry {i} is not a rigid motion: {why}")
        q = Rotation.from_matrix(rot).as_quat()
        return cls.from_quaternion(q.reshape(m.shape[:-2] + (4,)), m[..., :3, 3])

    @classmethod
    def from_dual_quaternion(cls, dual_quaternion: Any, *, scalar_first: bool = False) -> Motor:
        """From unit dual quaternions (…, 8) in scipy's ``RigidTransform.from_dual_quat`` layout:
        real part then dual part, each (x, y, z, w) (or (w, x, y, z) with ``scalar_first``),
        with the textbook sign q_d = ½ t q_r."""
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
    def exp(cls, bivectors: Any) -> Motor:
        """Motor exponential of bivectors (…, 6) in the order (e12, e31, e23, e1∞, e2∞, e3∞).

        Closed form (a screw motion by angle 2|ω| about ω, ω = −(b23, b31, b12)); exact at
        zero and for pure translations.
        """
        b = _as_float_array(bivectors, "bivectors", 6)
        return cls._wrap(K.exp(_flat(b, 6)).reshape(b.shape[:-1] + (8,)))

    @classmethod
    def random(cls, shape: int | tuple[int, ...] = (), *, translation_scale: float = 1.0,
               rng: np.random.Generator | int | None = None) -> Motor:
        """Uniformly random rotations with normally distributed translations (for tests and demos)."""
        rng = np.random.default_rng(rng)
        shape = (shape,) if isinstance(shape, int) else tuple(shape)
        q = rng.normal(size=shape + (4,))
        return cls.from_quaternion(q, translation_scale * rng.normal(size=shape + (3,)))

    @classmethod
    def concatenate(cls, motors: Iterable[Motor]) -> Motor:
        """Join batches of motors along their first axis (single motors count as one)."""
        parts = [np.atleast_2d(m._c) if isinstance(m, Motor) else None for m in motors]
        if any(p is None for p in parts):
            raise MotorError("concatenate: every item must be a Motor")
        if not parts:
            raise MotorError("concatenate: nothing to join")
        return cls._wrap(np.concatenate(parts, axis=0))

    # ------------------------------------------------------------------ outputs
    def as_array(self) -> np.ndarray:
        """Components (…, 8) in the order (1, e12, e31, e23, e1∞, e2∞, e3∞, e123∞) (a copy)."""
        return self._c.copy()

    def as_matrix(self) -> np.ndarray:
        """Homogeneous rigid 4×4 matrices (…, 4, 4)."""
        return K.to_matrix(_flat(self._c, 8)).reshape(self.shape + (4, 4))

    def as_quaternion(self) -> np.ndarray:
        """Rotation quaternions (…, 4) in (x, y, z, w) order, w ≥ 0 (glTF's and scipy's order)."""
        q = K.quaternion(_flat(self._c, 8))
        q *= np.where(q[:, 3:4] < 0, -1.0, 1.0)
        return q.reshape(self.shape + (4,))

    @property
    def translation(self) -> np.ndarray:
        """Translation (…, 3): where the motion takes the origin."""
        return K.translation(_flat(self._c, 8)).reshape(self.shape + (3,))

    def as_rotvec(self) -> np.ndarray:
        """Rotation vectors (…, 3) of the rotation part (angle ≤ π)."""
        return Rotation.from_quat(self.as_quaternion().reshape(-1, 4)).as_rotvec().reshape(self.shape + (3,))

    def as_rotation(self) -> Rotation:
        """The rotation part as a :class:`scipy.spatial.transform.Rotation`."""
        q = self.as_quaternion()
        return Rotation.from_quat(q)

    def as_rigid_transform(self) -> RigidTransform:
        """The motion as a :class:`scipy.spatial.transform.RigidTransform`."""
        return RigidTransform.from_components(self.translation, self.as_rotation())

    def as_dual_quaternion(self, *, scalar_first: bool = False) -> np.ndarray:
        """Unit dual quaternions (…, 8) in scipy's layout: real then dual part, each (x, y, z, w)
        (or (w, x, y, z) with ``scalar_first``), textbook sign q_d = ½ t q_r, real w ≥ 0."""
        flat = _flat(self._c, 8)
        sign = np.where(flat[:, 0:1] < 0, -1.0, 1.0)
        real = K.quaternion(flat) * sign
        d = K.dual_part(flat) * sign  # (w, x, y, z), CGA sign
        dual = -np.concatenate([d[:, 1:], d[:, :1]], axis=1)
        if scalar_first:
            real = np.roll(real, 1, axis=-1)
            dual = np.roll(dual, 1, axis=-1)
        return np.concatenate([real, dual], axis=1).reshape(self.shape + (8,))

    def log(self) -> np.ndarray:
        """Logarithm: bivectors (…, 6) in the order (e12, e31, e23, e1∞, e2∞, e3∞).

        ``Motor.exp(m.log())`` is ``m`` up to sign. The motor with non-negative scalar part
        is used (rotation angle ≤ π); at exactly π the result is one of two valid logs.
        """
        return K.log(_flat(self._c, 8)).reshape(self.shape + (6,))

    # -------------------------------------------------------------- operations
    @property
    def shape(self) -> tuple[int, ...]:
        """The batch shape (without the trailing component axis)."""
        return self._c.shape[:-1]

    @property
    def ndim(self) -> int:
        return self._c.ndim - 1

    @property
    def single(self) -> bool:
        """True for a single motor (empty batch shape)."""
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
        return Motor._wrap(self._c[index + (slice(None),)])

    def __iter__(self):
        for i in range(len(self)):
            yield self[i]

    def reshape(self, *shape: Any) -> Motor:
        """The same motors with a new batch shape."""
        if len(shape) == 1 and not isinstance(shape[0], int):
            shape = tuple(shape[0])
        return Motor._wrap(self._c.reshape(tuple(shape) + (8,)))

    def _pair(self, other: Motor) -> tuple[np.ndarray, np.ndarray, tuple[int, ...]]:
        shape = np.broadcast_shapes(self.shape, other.shape)
        a = _flat(np.broadcast_to(self._c, shape + (8,)), 8)
        b = _flat(np.broadcast_to(other._c, shape + (8,)), 8)
        return a, b, shape

    def __mul__(self, other: Motor) -> Motor:
        """Composition (geometric product): ``(a * b).apply(p) == a.apply(b.apply(p))``."""
        if not isinstance(other, Motor):
            return NotImplemented
        a, b, shape = self._pair(other)
        return Motor._wrap(K.product(a, b).reshape(shape + (8,)))

    def __rmul__(self, other: Any):
        return NotImplemented

    def inv(self) -> Motor:
        """The inverse motion (the reverse M̃)."""
        return Motor._wrap(K.reverse(self._c))

    def normalized(self) -> Motor:
        """Re-project onto M M̃ = 1 (to remove drift after many compositions)."""
        return Motor._wrap(K.normalize(_flat(self._c, 8)).reshape(self._c.shape))

    def _points_and_motors(self, points: Any, name: str) -> tuple[np.ndarray, np.ndarray, tuple[int, ...]]:
        p = _as_float_array(points, name, 3)
        shape = np.broadcast_shapes(self.shape, p.shape[:-1])
        c = _flat(np.broadcast_to(self._c, shape + (8,)), 8)
        pf = _flat(np.broadcast_to(p, shape + (3,)), 3)
        return c, pf, shape

    def apply(self, points: Any) -> np.ndarray:
        """Move points (…, 3) by the motions (the sandwich M X M̃); shapes broadcast."""
        c, p, shape = self._points_and_motors(points, "points")
        return K.apply(c, p).reshape(shape + (3,))

    def apply_vector(self, vectors: Any) -> np.ndarray:
        """Rotate directions (…, 3) (normals, bone directions) by the rotation part only."""
        c, p, shape = self._points_and_motors(vectors, "vectors")
        return K.apply(c, p, rotate_only=True).reshape(shape + (3,))

    def aligned(self, reference: Motor | None = None) -> Motor:
        """The same motions with the sign of each motor chosen like ``reference``'s
        (rotor dot product ≥ 0), or with non-negative scalar part when no reference is given."""
        if reference is None:
            s = np.where(self._c[..., :1] < 0, -1.0, 1.0)
        else:
            a, b, shape = self._pair(reference)
            dot = np.einsum("ij,ij->i", a[:, :4], b[:, :4])
            s = np.where(dot < 0, -1.0, 1.0)[:, None]
            return Motor._wrap((a * s).reshape(shape + (8,)))
        return Motor._wrap(self._c * s)

    def approx_equal(self, other: Motor, atol: float = 1e-9) -> np.ndarray:
        """Whether each pair is the same motion within ``atol`` (componentwise, up to sign)."""
        a, b, shape = self._pair(other)
        same = np.abs(a - b).max(axis=1) <= atol
        flipped = np.abs(a + b).max(axis=1) <= atol
        return (same | flipped).reshape(shape)

    @property
    def angle(self) -> np.ndarray:
        """Rotation angle (…,) in [0, π]."""
        r = self._c
        s = np.sqrt(r[..., 1] ** 2 + r[..., 2] ** 2 + r[..., 3] ** 2)
        return 2.0 * np.arctan2(s, np.abs(r[..., 0]))

    # -------------------------------------------------------------- blending
    @staticmethod
    def interpolate(a: Motor, b: Motor, alpha: Any) -> Motor:
        """exp((1 − α) log a + α log b): the screw path from ``a`` (α=0) to ``b`` (α=1).

        ``alpha`` broadcasts against the motors' batch shape.
        """
        la, lb = a.log(), b.log()
        al = np.asarray(alpha, dtype=np.float64)[..., None]
        if not np.isfinite(al).all():
            raise MotorError("alpha: non-finite value")
        return Motor.exp((1.0 - al) * la + al * lb)

    @staticmethod
    def blend(motors: Motor, weights: Any) -> Motor:
        """exp(Σ_j w_j log M_j) for ``motors`` of shape (K,) and ``weights`` (…, K).

        Each motor's log is taken in the hemisphere of non-negative scalar part. The
        result has the weights' batch shape. Weights need not sum to one (they then scale
        the motion), but deformers pass a partition of unity.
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
            return (f"Motor(angle={np.degrees(ang):.6g}°, axis={np.array2string(axis, precision=4)}, "
                    f"translation={np.array2string(t, precision=6)})")
        return f"Motor(shape={self.shape})"

    def __reduce__(self):
        return (Motor._wrap, (self._c.copy(),))


def exp_apply(bivectors: Any, points: Any) -> np.ndarray:
    """Apply exp(B_i) to p_i without building Motor objects: the deformers' fast path.

    ``bivectors`` (…, 6) and ``points`` (…, 3) broadcast over their leading shapes.
    """
    b = _as_float_array(bivectors, "bivectors", 6)
    p = _as_float_array(points, "points", 3)
    shape = np.broadcast_shapes(b.shape[:-1], p.shape[:-1])
    bf = _flat(np.broadcast_to(b, shape + (6,)), 6)
    pf = _flat(np.broadcast_to(p, shape + (3,)), 3)
    # the fused kernel reads component-major slabs; row-major views of them cost no copy
    return screw_apply(lambda sl: bf[sl].T, np.ascontiguousarray(pf.T)).reshape(shape + (3,))


def as_motor(x: Motor | Sequence | np.ndarray) -> Motor:
    """Accept a Motor or raw components (…, 8)."""
    return x if isinstance(x, Motor) else Motor(x)
