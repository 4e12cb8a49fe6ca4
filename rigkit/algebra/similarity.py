"""Similarity versors: a motor after a uniform dilation, V = M D (conformal transformations).

A dilator D = exp(½ ln s · e₀∧e∞) scales conformal points about the origin by s (with the
``clifford`` package's signs, e₀ = ``eo``); versors built from motors and dilators are the
similarity transformations x ↦ s R x + t. :class:`Similarity` stores a batch of them as a
:class:`~rigkit.algebra.Motor` M and a log scale σ = ln s, and acts as V X Ṽ: first the
dilation about the origin of the frame M is applied in, then the rigid motion,

    x ↦ M(s x).

Its logarithm has seven components, the motor's six bivector components followed by σ,
(e12, e31, e23, e1∞, e2∞, e3∞, e0∞). This is the chart M = exp(B), D = exp(½σ e₀∧e∞)
of the product M D (not the exponential of the sum B + ½σ e₀∞, which would mix the
dilation into the translation): it keeps the motor part exactly the motor's own, so a blend
of similarities at σ = 0 is the motor blend bit for bit, and the deformers that dilate a
vertex about its own frame's origin scale a cross-section about its centre.

Conjugating a motor by a dilator scales its translation: D M D⁻¹ keeps the rotor and scales
the dual part (components e1∞ … e123∞, linear in the translation) by s, so products stay in
closed form on the motor kernels.
"""

from __future__ import annotations

from collections.abc import Iterator
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from rigkit.algebra.motor import Motor, as_motor
from rigkit.errors import MotorError

__all__ = ["Similarity"]

#: scales outside [e^-_LOG_LIMIT, e^_LOG_LIMIT] are refused: a rig never needs them and their
#: products would overflow long before a NaN could be traced to them
_LOG_LIMIT = 50.0


def _log_scale(x: ArrayLike, name: str) -> np.ndarray:
    try:
        a = np.array(x, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise MotorError(f"{name}: cannot be read as a float array ({exc})") from None
    if not np.isfinite(a).all():
        raise MotorError(f"{name}: non-finite value (NaN or inf)")
    if a.size and np.abs(a).max() > _LOG_LIMIT:
        raise MotorError(f"{name}: log scale {float(a.flat[np.argmax(np.abs(a))]):.6g} is out of range ±{_LOG_LIMIT:g}")
    return a


def _dilated(c: np.ndarray, s: np.ndarray) -> np.ndarray:
    """Components of D M D⁻¹ for motor components ``c`` (…, 8) and scales ``s`` (…)."""
    out = np.array(c, dtype=np.float64, copy=True)
    out[..., 4:8] *= s[..., None]
    return out


class Similarity:
    """A batch of similarity transformations x ↦ M(s x) (motor × dilator); immutable, float64.

    Parameters
    ----------
    motor : Motor or (..., 8) array_like
        The rigid part M.
    log_scale : array_like, optional
        σ = ln s, broadcast to the motor's batch shape; zero (no dilation) when omitted.

    Examples
    --------
    >>> v = Similarity(Motor.from_translation([1.0, 0.0, 0.0]), np.log(2.0))
    >>> v.apply([1.0, 1.0, 0.0]).tolist()
    [3.0, 2.0, 0.0]
    >>> (v * v.inv()).apply([0.5, -2.0, 3.0]).round(12).tolist()
    [0.5, -2.0, 3.0]
    >>> v.log().shape
    (7,)
    """

    __slots__ = ("_m", "_s")
    _m: Motor
    _s: np.ndarray
    __array_priority__ = 100

    def __init__(self, motor: Motor | ArrayLike, log_scale: ArrayLike | None = None) -> None:
        m = as_motor(motor)
        s = np.zeros(m.shape) if log_scale is None else _log_scale(log_scale, "log_scale")
        try:
            s = np.array(np.broadcast_to(s, m.shape), dtype=np.float64)
        except ValueError:
            raise MotorError(f"log_scale: shape {s.shape} does not broadcast to the motors' {m.shape}") from None
        s.setflags(write=False)
        self._m, self._s = m, s

    # ----------------------------------------------------------------- constructors
    @classmethod
    def identity(cls, shape: int | tuple[int, ...] = ()) -> Similarity:
        """The identity, broadcast to a batch shape.

        Parameters
        ----------
        shape : int or tuple of int, optional
            Batch shape.

        Returns
        -------
        Similarity

        Examples
        --------
        >>> Similarity.identity(2).apply([1.0, 2.0, 3.0]).tolist()
        [[1.0, 2.0, 3.0], [1.0, 2.0, 3.0]]
        """
        return cls(Motor.identity(shape))

    @classmethod
    def from_scale(cls, scale: ArrayLike) -> Similarity:
        """Pure dilations about the origin by positive factors.

        Parameters
        ----------
        scale : array_like
            Factors s > 0.

        Returns
        -------
        Similarity

        Examples
        --------
        >>> Similarity.from_scale(3.0).apply([1.0, 0.0, -1.0]).tolist()
        [3.0, 0.0, -3.0]
        """
        s = np.asarray(scale, dtype=np.float64)
        if not (np.isfinite(s).all() and (s > 0).all()):
            raise MotorError(f"scale: expected positive finite factors, got {s.ravel()[:4].tolist()}")
        return cls(Motor.identity(s.shape), np.log(s))

    @classmethod
    def exp(cls, logs: ArrayLike) -> Similarity:
        """Similarities from their seven-component logs (module docstring).

        Parameters
        ----------
        logs : (..., 7) array_like
            (e12, e31, e23, e1∞, e2∞, e3∞, e0∞): a motor's bivector and σ = ln s.

        Returns
        -------
        Similarity

        Examples
        --------
        >>> v = Similarity.exp([0.0, 0.0, 0.0, -0.5, 0.0, 0.0, np.log(2.0)])
        >>> v.apply([1.0, 0.0, 0.0]).tolist()
        [3.0, 0.0, 0.0]
        """
        b = np.asarray(logs, dtype=np.float64)
        if b.shape[-1:] != (7,):
            raise MotorError(f"similarity logs: expected shape (..., 7), got {b.shape}")
        return cls(Motor.exp(b[..., :6]), b[..., 6])

    @classmethod
    def from_matrix(cls, matrix: ArrayLike, *, atol: float = 1e-6) -> Similarity:
        """Similarities from 4×4 matrices [[s R, t], [0, 1]].

        Parameters
        ----------
        matrix : (..., 4, 4) array_like
            Homogeneous similarity matrices (a positive uniform scale times a rotation).
        atol : float, optional
            Tolerance of the rotation check (see :meth:`Motor.from_matrix`).

        Returns
        -------
        Similarity

        Examples
        --------
        >>> m = np.diag([2.0, 2.0, 2.0, 1.0]); m[:3, 3] = [1.0, 0.0, 0.0]
        >>> v = Similarity.from_matrix(m)
        >>> float(v.scale), v.apply([1.0, 1.0, 1.0]).tolist()
        (2.0, [3.0, 2.0, 2.0])
        """
        m = np.array(matrix, dtype=np.float64)
        if m.shape[-2:] != (4, 4):
            raise MotorError(f"matrix: expected shape (..., 4, 4), got {m.shape}")
        if not np.isfinite(m).all():
            raise MotorError("matrix: non-finite value (NaN or inf)")
        det = np.linalg.det(m[..., :3, :3])
        if (det <= 0).any():
            raise MotorError("matrix: not a similarity (its linear part has a non-positive determinant)")
        s = np.cbrt(det)
        m[..., :3, :3] /= s[..., None, None]
        return cls(Motor.from_matrix(m, atol=atol), np.log(s))

    # ----------------------------------------------------------------- views
    @property
    def motor(self) -> Motor:
        """The rigid part M.

        Examples
        --------
        >>> float(Similarity.from_scale(2.0).motor.angle)
        0.0
        """
        return self._m

    @property
    def log_scale(self) -> np.ndarray:
        """σ = ln s (read-only, the batch shape).

        Examples
        --------
        >>> float(Similarity.from_scale(np.e).log_scale)
        1.0
        """
        return self._s

    @property
    def scale(self) -> np.ndarray:
        """The dilation factors s (the batch shape).

        Examples
        --------
        >>> float(Similarity.from_scale(1.5).scale)
        1.5
        """
        return np.exp(self._s)

    @property
    def rigid(self) -> bool:
        """Whether every entry is a motion (σ = 0 exactly).

        Examples
        --------
        >>> Similarity.identity(3).rigid, Similarity.from_scale(2.0).rigid
        (True, False)
        """
        return not self._s.any()

    @property
    def shape(self) -> tuple[int, ...]:
        """The batch shape.

        Examples
        --------
        >>> Similarity.identity((2, 3)).shape
        (2, 3)
        """
        return self._m.shape

    def __len__(self) -> int:
        if not self.shape:
            raise TypeError("len() of a single Similarity")
        return self.shape[0]

    def __getitem__(self, index: Any) -> Similarity:
        return Similarity(self._m[index], self._s[index])

    def __iter__(self) -> Iterator[Similarity]:
        for i in range(len(self)):
            yield self[i]

    def log(self) -> np.ndarray:
        """Seven-component logs (..., 7): the motor's bivector, then σ.

        Returns
        -------
        numpy.ndarray

        Examples
        --------
        >>> v = Similarity(Motor.random(4, rng=0), [0.1, -0.2, 0.0, 0.3])
        >>> bool(Similarity.exp(v.log()).approx_equal(v).all())
        True
        """
        return np.concatenate([self._m.log(), self._s[..., None]], axis=-1)

    def as_matrix(self) -> np.ndarray:
        """4×4 matrices [[s R, t], [0, 1]] (..., 4, 4).

        Examples
        --------
        >>> Similarity.from_scale(2.0).as_matrix().diagonal().tolist()
        [2.0, 2.0, 2.0, 1.0]
        """
        m = self._m.as_matrix()
        m[..., :3, :3] *= np.exp(self._s)[..., None, None]
        return m

    # ----------------------------------------------------------------- action
    def apply(self, points: ArrayLike) -> np.ndarray:
        """Move points (..., 3): x ↦ M(s x). Rigid entries take the motor's own path.

        Parameters
        ----------
        points : (..., 3) array_like
            Points, broadcast against the batch shape.

        Returns
        -------
        numpy.ndarray

        Examples
        --------
        >>> Similarity(Motor.from_rotvec([0.0, 0.0, np.pi / 2]), np.log(2.0)).apply([1.0, 0.0, 0.0]).round(12).tolist()
        [0.0, 2.0, 0.0]
        """
        if self.rigid:
            return self._m.apply(points)
        p = np.asarray(points, dtype=np.float64)
        return self._m.apply(np.exp(self._s)[..., None] * p)

    def apply_vector(self, vectors: ArrayLike) -> np.ndarray:
        """Map free vectors (…, 3): v ↦ s R v (no translation).

        Parameters
        ----------
        vectors : (..., 3) array_like

        Returns
        -------
        numpy.ndarray

        Examples
        --------
        >>> Similarity(Motor.from_translation([5.0, 0, 0]), np.log(3.0)).apply_vector([1.0, 0, 0]).tolist()
        [3.0, 0.0, 0.0]
        """
        v = self._m.apply_vector(vectors)
        return v if self.rigid else np.exp(self._s)[..., None] * v

    def __mul__(self, other: Similarity | Motor) -> Similarity:
        """The product V₁V₂ (applies ``other`` first): M₁(D₁M₂D₁⁻¹) · D₁D₂.

        Examples
        --------
        >>> a = Similarity(Motor.random(3, rng=1), [0.2, -0.1, 0.4])
        >>> b = Similarity(Motor.random(3, rng=2), [0.3, 0.0, -0.5])
        >>> x = np.ones((3, 3))
        >>> bool(np.allclose((a * b).apply(x), a.apply(b.apply(x))))
        True
        """
        if isinstance(other, Motor):
            other = Similarity(other)
        if not isinstance(other, Similarity):
            return NotImplemented
        shape = np.broadcast_shapes(self.shape, other.shape)
        s1 = np.broadcast_to(self._s, shape)
        inner = other._m.as_array() if self.rigid else _dilated(other._m.as_array(), np.exp(s1))
        m = self._m * Motor(np.broadcast_to(inner, (*shape, 8)), normalize=False)
        return Similarity(m, s1 + other._s)

    def __rmul__(self, other: Motor) -> Similarity:
        if isinstance(other, Motor):
            return Similarity(other) * self
        return NotImplemented

    def inv(self) -> Similarity:
        """The inverse x ↦ M⁻¹(x) / s, i.e. (D⁻¹M⁻¹D) D⁻¹.

        Examples
        --------
        >>> v = Similarity(Motor.random(rng=3), 0.7)
        >>> bool(np.allclose(v.inv().apply(v.apply([1.0, 2.0, 3.0])), [1.0, 2.0, 3.0]))
        True
        """
        mi = self._m.inv()
        if self.rigid:
            return Similarity(mi)
        return Similarity(Motor(_dilated(mi.as_array(), np.exp(-self._s)), normalize=False), -self._s)

    def approx_equal(self, other: Similarity, atol: float = 1e-9) -> np.ndarray:
        """Whether two batches are the same transformations within ``atol`` (M ≡ −M).

        Examples
        --------
        >>> v = Similarity.from_scale(2.0)
        >>> bool(v.approx_equal(Similarity.from_scale(2.0 + 1e-12)))
        True
        """
        return np.asarray(self._m.approx_equal(other._m, atol=atol) & (np.abs(self._s - other._s) <= atol))

    @staticmethod
    def blend(similarities: Similarity, weights: ArrayLike) -> Similarity:
        """Blend in the seven-component logs: exp(Σ_j w_j log V_j).

        The motor part is :meth:`Motor.blend` of the motor parts and σ blends linearly, so at
        σ = 0 everywhere the result's motors are the motor blend bit for bit.

        Parameters
        ----------
        similarities : Similarity
            Shape (K,).
        weights : (..., K) array_like

        Returns
        -------
        Similarity
            Of the weights' batch shape.

        Examples
        --------
        >>> keys = Similarity(Motor.from_translation([[0.0, 0, 0], [0, 4.0, 0]]), [0.0, np.log(4.0)])
        >>> v = Similarity.blend(keys, [0.5, 0.5])
        >>> float(v.scale.round(12)), (v.motor.translation + 0.0).tolist()
        (2.0, [0.0, 2.0, 0.0])
        """
        w = np.asarray(weights, dtype=np.float64)
        m = Motor.blend(similarities._m, w)
        return Similarity(m, w @ similarities._s)

    def __repr__(self) -> str:
        if not self.shape:
            return f"Similarity({self._m!r}, scale={float(np.exp(self._s)):.6g})"
        return f"Similarity(shape={self.shape})"

    def __reduce__(self) -> tuple[Any, tuple[Motor, np.ndarray]]:
        return (Similarity, (self._m, np.array(self._s)))
