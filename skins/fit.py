"""Least-squares B-spline fit of joint motors in log space (López Belón 2013, §III.C).

Given joint motors Q_0 … Q_{N−1} at parameters λ_i, find key motors R_0 … R_{K−1}
(K ≤ N) with

    log Q_i ≈ Σ_j W_j(λ_i) log R_j,   i.e.  A X ≈ L,  A_ij = W_j(λ_i),

X the (K, 6) key logs and L the (N, 6) joint logs: one linear least-squares problem with
six right-hand sides (one per bivector component e12, e31, e23, e1∞, e2∞, e3∞). It is
solved by the normal equations AᵀA X = AᵀL, factored by Cholesky when AᵀA is well
conditioned; otherwise (cond(AᵀA) above ``cond_limit``, e.g. clustered knots) by the
SVD of A itself, whose conditioning is the square root of AᵀA's. A rank-deficient A
(a key whose basis function sees no joint: the Schoenberg–Whitney condition fails)
raises :class:`~rigkit.errors.FitError` unless the minimum-norm solution is asked for.

Before fitting, the joint logs are made consistent between neighbours
(:func:`unwrap_logs`): M and −M are the same motion but have logs whose rotation angle
differs by 2π, and a chain that twists past π between its ends must not have its logs
jump back by 2π halfway.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from rigkit.algebra.motor import Motor, as_motor
from rigkit.errors import FitError, InputError
from rigkit.jit import kernel
from skins.bases import Basis, averaging_knots, bspline
from skins.weighted import MotorLike

__all__ = ["KeyFitter", "SplineFit", "chord_parameters", "fit_key_motors", "path_motions", "unwrap_logs"]


def unwrap_logs(logs: ArrayLike, axis: int = 0) -> np.ndarray:
    """Choose, for each log along ``axis``, the branch closest to its predecessor.

    A motor log B with rotational part ω = −(b23, b31, b12) (half the rotation vector,
    |ω| = θ/2) and translational part v splits into the screw axis line
    L̂ = (ω̂, v_⊥/|ω|) and the pitch (v·ω̂)ω̂; exp(B + kπL̂) = (−1)^k exp(B) is the same
    motion for every integer k (its angle grows by 2πk). Walking along ``axis``,
    k = round((ω̂·ω_prev − |ω|)/π) minimizes |ω + kπω̂ − ω_prev|. The first log is kept;
    logs with (numerically) no rotation are kept (their line is undefined).

    Parameters
    ----------
    logs : array_like
        (…, 6) bivectors (e12, e31, e23, e1∞, e2∞, e3∞).
    axis : int, optional
        The axis to walk along (default 0).

    Returns
    -------
    numpy.ndarray
        A copy with each log on its predecessor's branch; exp of every entry is unchanged
        (up to the sign of the motor).

    Examples
    --------
    A rotation about z by 0.9 π followed by one by −0.9 π (the same as 1.1 π): unwrapped,
    the second keeps turning the same way.

    >>> logs = np.zeros((2, 6))
    >>> logs[:, 0] = [-0.45 * np.pi, 0.45 * np.pi]  # e12 = −θ/2 about z
    >>> (unwrap_logs(logs)[:, 0] / np.pi).round(12).tolist()
    [-0.45, -0.55]
    """
    b = np.array(logs, dtype=np.float64)
    if b.shape[-1:] != (6,) or b.ndim < 1:
        raise InputError(f"logs must have shape (..., 6), got {b.shape}")
    b = np.ascontiguousarray(np.moveaxis(b, axis, 0))
    if b.ndim > 1 and b.size:  # a single log has no predecessor
        _unwrap(b.reshape(b.shape[0], -1, 6))
    return np.moveaxis(b, 0, axis)


@kernel
def _unwrap(b: np.ndarray) -> None:
    """:func:`unwrap_logs` in place on (N, M, 6) logs, walking along the first axis.

    Compiled: the walk is sequential in N and a frame's fit unwraps a few short runs, where
    numpy's per-call cost dominated.
    """
    for i in range(1, b.shape[0]):
        for m in range(b.shape[1]):
            w0, w1, w2 = -b[i, m, 2], -b[i, m, 1], -b[i, m, 0]
            half = math.sqrt(w0 * w0 + w1 * w1 + w2 * w2)
            if not half > 1e-12:  # no rotation: the screw line is undefined, keep the log
                continue
            h0, h1, h2 = w0 / half, w1 / half, w2 / half
            along = h0 * -b[i - 1, m, 2] + h1 * -b[i - 1, m, 1] + h2 * -b[i - 1, m, 0]
            k = np.rint((along - half) / np.pi)
            if k == 0.0:
                continue
            v0, v1, v2 = b[i, m, 3], b[i, m, 4], b[i, m, 5]
            vw = v0 * h0 + v1 * h1 + v2 * h2
            scale = k * np.pi / half
            b[i, m, 0] = -(w2 * (1.0 + scale))
            b[i, m, 1] = -(w1 * (1.0 + scale))
            b[i, m, 2] = -(w0 * (1.0 + scale))
            b[i, m, 3] = v0 + scale * (v0 - vw * h0)
            b[i, m, 4] = v1 + scale * (v1 - vw * h1)
            b[i, m, 5] = v2 + scale * (v2 - vw * h2)


def chord_parameters(points: ArrayLike, kind: str = "chord") -> np.ndarray:
    """Parameters in [0, 1] for a polyline of points.

    ``"chord"``: cumulative distance (chord length); ``"centripetal"``: cumulative square
    root of distance (Lee 1989); ``"uniform"``: i/(N−1). A polyline of zero length gets
    uniform parameters.

    Parameters
    ----------
    points : array_like
        (N, 3), N ≥ 2.
    kind : {"chord", "centripetal", "uniform"}, optional

    Returns
    -------
    numpy.ndarray
        (N,) non-decreasing, from 0 to 1.

    Examples
    --------
    >>> chord_parameters([[0, 0, 0], [1, 0, 0], [4, 0, 0]]).tolist()
    [0.0, 0.25, 1.0]
    """
    p = np.asarray(points, dtype=np.float64)
    if p.ndim != 2 or p.shape[1] != 3 or len(p) < 2:
        raise InputError(f"points must have shape (N >= 2, 3), got {p.shape}")
    uniform = np.linspace(0.0, 1.0, len(p))
    if kind == "uniform":
        return uniform
    if kind not in ("chord", "centripetal"):
        raise InputError(f"parameters must be 'chord', 'centripetal', 'uniform' or an array, got {kind!r}")
    d = np.linalg.norm(np.diff(p, axis=0), axis=1)
    if kind == "centripetal":
        d = np.sqrt(d)
    c = np.r_[0.0, np.cumsum(d)]
    if not c[-1] > 0:
        return uniform
    u = c / c[-1]
    u[-1] = 1.0
    return u


@dataclass(frozen=True, eq=False)
class SplineFit:
    """Result of :func:`fit_key_motors`: the key motors and how well they fit.

    The keys are *absolute* motors in the frame the joint motors were given in (R_j =
    exp(X_j), the spline's control motors), not motions from a rest pose; the motion of
    the path from its rest is :func:`path_motions`.

    Examples
    --------
    >>> q = Motor.from_translation(np.outer(np.linspace(0, 1, 6), [1.0, 0, 0]))
    >>> fit = fit_key_motors(q, 4)
    >>> len(fit.keys), fit.key_logs.shape, fit.max_residual < 1e-12
    (4, (4, 6), True)
    """

    keys: Motor  #: (K,) the fitted key motors R_j = exp(X_j), absolute
    key_logs: np.ndarray  #: (K, 6) their logs X (on the joints' branch; exp(X_j) = R_j)
    key_parameters: np.ndarray  #: (K,) where each key sits: the basis nodes (Greville abscissae)
    basis: Basis
    joint_parameters: np.ndarray  #: (N,) λ_i used for the joints
    joint_logs: np.ndarray  #: (N, 6) the unwrapped joint logs L that were fitted
    residual: np.ndarray  #: (N, 6) A X − L, in log space
    method: str  #: "cholesky" or "svd"
    condition: float  #: cond(AᵀA)
    rank: int  #: numerical rank of A

    @property
    def rms(self) -> float:
        """Root mean square of the per-joint log residual norms.

        Examples
        --------
        >>> q = Motor.from_translation(np.outer(np.linspace(0, 1, 6) ** 2, [1.0, 0, 0]))
        >>> fit_key_motors(q, 2, degree=1).rms > 0
        True
        """
        return float(np.sqrt(np.mean(np.sum(self.residual**2, axis=1))))

    @property
    def max_residual(self) -> float:
        """Largest per-joint log residual norm.

        Examples
        --------
        >>> q = Motor.from_translation(np.outer(np.linspace(0, 1, 6), [1.0, 0, 0]))
        >>> fit_key_motors(q, 3).max_residual < 1e-12
        True
        """
        return float(np.max(np.linalg.norm(self.residual, axis=1)))

    def evaluate_logs(self, lam: ArrayLike) -> np.ndarray:
        """The fitted path's logs Σ_j W_j(λ) X_j at parameters ``lam``.

        Parameters
        ----------
        lam : array_like
            Parameters (…) in [0, 1].

        Returns
        -------
        numpy.ndarray
            (…, 6) bivectors.

        Examples
        --------
        >>> q = Motor.from_translation(np.outer(np.linspace(0, 1, 6), [1.0, 0, 0]))
        >>> fit_key_motors(q, 3).evaluate_logs([0.0, 1.0]).shape
        (2, 6)
        """
        return self.basis(lam) @ self.key_logs

    def evaluate(self, lam: ArrayLike) -> Motor:
        """The fitted path S(λ) = exp(Σ_j W_j(λ) X_j) at parameters ``lam``.

        Parameters
        ----------
        lam : array_like
            Parameters (…) in [0, 1].

        Returns
        -------
        Motor
            (…) motors.

        Examples
        --------
        >>> q = Motor.from_translation(np.outer(np.linspace(0, 1, 6), [1.0, 0, 0]))
        >>> (np.round(fit_key_motors(q, 3).evaluate([0.5]).translation, 12) + 0.0).tolist()
        [[0.5, 0.0, 0.0]]
        """
        return Motor.exp(self.evaluate_logs(lam))


def path_motions(
    basis: Basis,
    base: Motor | None,
    key_logs: ArrayLike,
    rest_key_logs: ArrayLike,
    u: ArrayLike,
    twist: ArrayLike | None = None,
) -> Motor:
    """The spline path's motion from rest at parameters u: S(u) S̃⁰(u).

    S(u) = B exp(Σ_j N_j(u) X_j) is the path of key logs X (a fit's ``key_logs``, relative
    to the base frame B) and S⁰ the same path of the rest key logs X⁰. A point bound to
    the rest path at u moves by this motion; at rest it is the identity. A ``twist`` turns
    the path's frame about its own +Y axis by θ(u) = θ₀ + (θ₁ − θ₀) u: S(u) Ry(θ(u)) S̃⁰(u),
    as :class:`skins.spline_path.SplinePathDeformer` does.

    Parameters
    ----------
    basis : Basis
        The K weight functions N_j.
    base : Motor or None
        The frame B the logs are relative to (None: the identity).
    key_logs : array_like
        (…, K, 6) posed key logs X; leading axes are poses.
    rest_key_logs : array_like
        (K, 6) rest key logs X⁰.
    u : array_like
        (U,) parameters in [0, 1].
    twist : array_like, optional
        (…, 2) radians (θ₀, θ₁) at u = 0 and u = 1, one pair per pose.

    Returns
    -------
    Motor
        (…, U) motions.

    Examples
    --------
    >>> from skins.bases import bspline
    >>> basis = bspline(3, 2)
    >>> rest = np.zeros((3, 6))
    >>> moved = rest.copy()
    >>> moved[:, 3] = -0.5  # every key translated by 1 along x: log T(t) = −t/2 on e1∞
    >>> m = path_motions(basis, None, moved, rest, [0.0, 0.5, 1.0])
    >>> (np.round(m.translation, 12) + 0.0).tolist()
    [[1.0, 0.0, 0.0], [1.0, 0.0, 0.0], [1.0, 0.0, 0.0]]
    """
    if not isinstance(basis, Basis):
        raise InputError(f"basis must be a skins.bases.Basis, got {type(basis).__name__}")
    k = len(basis)
    x = np.asarray(key_logs, dtype=np.float64)
    x0 = np.asarray(rest_key_logs, dtype=np.float64)
    if x.ndim < 2 or x.shape[-2:] != (k, 6) or not np.isfinite(x).all():
        raise InputError(f"key_logs: expected finite logs of shape (..., {k}, 6), got {x.shape}")
    if x0.shape != (k, 6) or not np.isfinite(x0).all():
        raise InputError(f"rest_key_logs: expected finite logs of shape ({k}, 6), got {x0.shape}")
    uu = np.asarray(u, dtype=np.float64).reshape(-1)
    w = basis(uu)  # (U, K)
    s = Motor.exp(w @ x)
    if twist is not None:
        tw = np.asarray(twist, dtype=np.float64)
        if tw.shape != (*x.shape[:-2], 2) or not np.isfinite(tw).all():
            raise InputError(f"twist: expected finite angles of shape {(*x.shape[:-2], 2)}, got {tw.shape}")
        theta = tw[..., :1] + (tw[..., 1:] - tw[..., :1]) * uu  # (…, U)
        s = s * Motor.from_rotvec(theta[..., None] * np.array([0.0, 1.0, 0.0]))
    s0 = Motor.exp(w @ x0)
    if base is not None:
        b = as_motor(base)
        s, s0 = b * s, b * s0
    return s * s0.inv()


def fit_key_motors(
    joint_motors: MotorLike,
    n_keys: int | None = None,
    *,
    degree: int = 3,
    basis: Basis | None = None,
    parameters: str | ArrayLike = "chord",
    knots: str = "uniform",
    cond_limit: float = 1e8,
    rcond: float = 1e-12,
    rank_deficient: str = "raise",
    fixed: Mapping[int, MotorLike] | None = None,
) -> SplineFit:
    """Fit K key motors to N joint motors by linear least squares in log space.

    To fit many poses of one chain (interactive posing), build a :class:`KeyFitter` once.

    Parameters
    ----------
    joint_motors : Motor or array_like
        (N,) motors or components (N, 8), in chain order.
    n_keys : int, optional
        K, 2 ≤ K ≤ N (default N: interpolation). Ignored when ``basis`` is given.
    degree : int, optional
        B-spline degree (default cubic), lowered to K − 1 when K is small.
    basis : Basis, optional
        Any :class:`~skins.bases.Basis` to fit with instead of a B-spline.
    parameters : str or array_like, optional
        ``"chord"`` (default, from the joints' positions), ``"centripetal"``,
        ``"uniform"`` or an array (N,) of λ_i in [0, 1].
    knots : {"uniform", "averaging"}, optional
        Clamped uniform, or adapted to the parameters (Piegl & Tiller §9.2: always a
        full-rank fit).
    cond_limit : float, optional
        Largest cond(AᵀA) solved by Cholesky; beyond it, SVD of A.
    rcond : float, optional
        Singular values of A below ``rcond · s_max`` count as zero (rank).
    rank_deficient : {"raise", "minimum_norm"}, optional
        Accept the minimum-norm solution of a rank-deficient problem (reported in ``rank``)
        instead of raising :class:`FitError`.
    fixed : mapping of int to Motor, optional
        Keys held at given motors; the others are fitted to what remains,
        min |A_free X_free − (L − A_fixed X_fixed)|. With a clamped basis, holding key 0 at
        the identity keeps S(0) exactly the identity (a limb's attachment to a body that
        does not move).

    Returns
    -------
    SplineFit
        The keys (absolute motors), their logs and the fit's diagnostics.

    Examples
    --------
    >>> q = Motor.from_rotvec(np.outer(np.linspace(0, 1, 7), [0, 0, 0.5]))
    >>> fit = fit_key_motors(q, 4)
    >>> fit.method, fit.rank, fit.max_residual < 1e-12
    ('cholesky', 4, True)
    """
    q = as_motor(joint_motors)
    if q.ndim != 1 or len(q) < 2:
        raise InputError(f"joint_motors must be a batch of N >= 2 motors, got shape {q.shape}")
    n = len(q)
    lam = _joint_parameters(q, parameters)
    if basis is None:
        k = n if n_keys is None else int(n_keys)
        if not 2 <= k <= n:
            raise InputError(f"n_keys must be between 2 and the number of joints ({n}), got {n_keys}")
        d = min(int(degree), k - 1)
        if knots == "uniform":
            basis = bspline(k, d)
        elif knots == "averaging":
            basis = bspline(degree=d, knots=averaging_knots(lam, k, d))
        else:
            raise InputError(f"knots must be 'uniform' or 'averaging', got {knots!r}")
    return KeyFitter(basis, lam, fixed=fixed, cond_limit=cond_limit, rcond=rcond, rank_deficient=rank_deficient).fit(q)


class KeyFitter:
    """The key-motor fit for a fixed basis and parameters, factorized once.

    The least-squares key-motor fit of :func:`fit_key_motors` for a fixed basis, joint
    parameters and set of held keys, factorized once and applied to many poses.

    The matrix A_ij = W_j(λ_i) depends only on the basis and the parameters, so its
    factorization (Cholesky of AᵀA, or the SVD of A when ill-conditioned) is reused.

    Parameters
    ----------
    basis : Basis
        The K weight functions.
    parameters : array_like
        (N,) joint parameters λ_i in [0, 1].
    fixed : mapping of int to Motor, optional
        Keys held at given motors (see :func:`fit_key_motors`).
    cond_limit, rcond, rank_deficient
        As for :func:`fit_key_motors`.

    Examples
    --------
    >>> from skins.bases import bspline
    >>> fitter = KeyFitter(bspline(3, 2), np.linspace(0, 1, 5), fixed={0: Motor.identity()})
    >>> q = Motor.from_translation(np.outer(np.linspace(0, 1, 5), [0, 1.0, 0]))
    >>> float(np.abs(fitter.fit(q).key_logs[0]).max())
    0.0
    """

    def __init__(
        self,
        basis: Basis,
        parameters: ArrayLike,
        *,
        fixed: Mapping[int, MotorLike] | None = None,
        cond_limit: float = 1e8,
        rcond: float = 1e-12,
        rank_deficient: str = "raise",
    ) -> None:
        if not isinstance(basis, Basis):
            raise InputError(f"basis must be a skins.bases.Basis, got {type(basis).__name__}")
        if rank_deficient not in ("raise", "minimum_norm"):
            raise InputError(f"rank_deficient must be 'raise' or 'minimum_norm', got {rank_deficient!r}")
        lam = np.asarray(parameters, dtype=np.float64).reshape(-1)
        if lam.size < 2 or not np.all(np.isfinite(lam)) or lam.min() < 0 or lam.max() > 1:
            raise InputError("parameters must be at least two finite values in [0, 1]")
        n = lam.size
        if len(basis) > n and rank_deficient == "raise":
            raise FitError(f"{len(basis)} key motors cannot be fitted to {n} joints (need K <= N)")
        self.basis, self.parameters = basis, lam
        self._nodes = basis.nodes  # the Greville abscissae, computed once (each access recomputes them)
        self._nodes.setflags(write=False)
        self._a = basis(lam)  # (N, K)
        self._fixed = {}
        free = np.ones(len(basis), dtype=bool)
        for j, m in (fixed or {}).items():
            if not 0 <= int(j) < len(basis):
                raise InputError(f"fixed key index {j} is outside 0..{len(basis) - 1}")
            self._fixed[int(j)] = as_motor(m).log()
            free[int(j)] = False
        if not free.any():
            raise InputError("fixed holds every key; nothing is left to fit")
        self._free = free
        self._solver = _LeastSquares(self._a[:, free], cond_limit, rcond, rank_deficient)
        # the compiled fit's view of the held keys: their indices, default logs and, for each,
        # the joint nearest to where it sits (whose branch its log takes)
        self._held_keys = np.array(sorted(self._fixed), dtype=np.int64)
        self._held_row = {int(j): r for r, j in enumerate(self._held_keys)}
        self._fixed_logs = np.array([self._fixed[int(j)] for j in self._held_keys], dtype=np.float64).reshape(-1, 6)
        self._near = np.array([int(np.argmin(np.abs(lam - self._nodes[j]))) for j in self._held_keys], dtype=np.int64)
        self._free_keys = np.flatnonzero(free).astype(np.int64)

    def fit(self, joint_motors: MotorLike, *, fixed: Mapping[int, MotorLike] | None = None) -> SplineFit:
        """Key motors for joint motors at this fitter's parameters.

        Parameters
        ----------
        joint_motors : Motor or array_like
            (N,) motors, one per parameter.
        fixed : mapping of int to Motor, optional
            This call's values for keys held at construction (the same indices): a key
            held at a pose-dependent motion, such as a limb's tip frame.

        Returns
        -------
        SplineFit

        Examples
        --------
        >>> from skins.bases import linear
        >>> fitter = KeyFitter(linear(), [0.0, 0.5, 1.0], fixed={1: Motor.identity()})
        >>> q = Motor.from_translation([[0, 0, 0], [0, 0, 1.0], [0, 0, 2.0]])
        >>> (np.round(fitter.fit(q).keys.translation, 12) + 0.0).tolist()
        [[0.0, 0.0, 0.4], [0.0, 0.0, 0.0]]
        >>> held = fitter.fit(q, fixed={1: Motor.from_translation([0, 0, 2.0])})
        >>> (np.round(held.keys.translation, 12) + 0.0).tolist()
        [[0.0, 0.0, 0.0], [0.0, 0.0, 2.0]]
        """
        q = as_motor(joint_motors)
        if q.shape != (self.parameters.size,):
            raise InputError(f"joint_motors: expected {self.parameters.size} motors, got shape {q.shape}")
        held = None if fixed is None else {j: as_motor(m).log() for j, m in fixed.items()}
        x, logs, resid, _ = self.fit_logs(q.log(), held)
        s = self._solver
        return SplineFit(
            Motor.exp(x), x, self._nodes, self.basis, self.parameters, logs, resid, s.method, s.cond, s.rank
        )

    def fit_logs(
        self, joint_logs: ArrayLike, fixed: Mapping[int, ArrayLike] | None = None
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
        """:meth:`fit` on the joint motors' logs, without building motors (a rig's per-frame fit).

        Parameters
        ----------
        joint_logs : array_like
            (N, 6) logs of the joint motors, one per parameter (any branch: they are unwrapped).
        fixed : mapping of int to array_like, optional
            This call's logs (6,) for keys held at construction (see :meth:`fit`).

        Returns
        -------
        key_logs : numpy.ndarray
            (K, 6) the fitted key logs X.
        joint_logs : numpy.ndarray
            (N, 6) the unwrapped joint logs L that were fitted.
        residual : numpy.ndarray
            (N, 6) A X − L.
        max_residual : float
            The largest row norm of ``residual`` (:attr:`SplineFit.max_residual`).

        Examples
        --------
        >>> from skins.bases import linear
        >>> fitter = KeyFitter(linear(), [0.0, 0.5, 1.0], fixed={1: Motor.identity()})
        >>> logs = Motor.from_translation([[0, 0, 0], [0, 0, 1.0], [0, 0, 2.0]]).log()
        >>> x, _, _, _ = fitter.fit_logs(logs, {1: Motor.from_translation([0, 0, 2.0]).log()})
        >>> (x[:, 5] + 0.0).tolist()
        [0.0, -1.0]
        """
        logs = np.array(joint_logs, dtype=np.float64, order="C")
        if logs.shape != (self.parameters.size, 6):
            raise InputError(f"joint_logs: expected logs of shape ({self.parameters.size}, 6), got {logs.shape}")
        held = self._fixed_logs
        if fixed:
            held = held.copy()
            for j, lg in fixed.items():
                row = self._held_row.get(int(j))
                if row is None:
                    raise InputError(
                        f"fixed: keys {sorted(set(map(int, fixed)) - set(self._fixed))} were not held when "
                        f"the fitter was built (held: {sorted(self._fixed)})"
                    )
                held[row] = lg
        s = self._solver
        x, resid, status, worst, scale, largest = _fit_keys(
            logs, held, self._held_keys, self._near, self._free_keys, self._a, s.factor, s.pinv, s.s0
        )
        if status == _BAD_INPUT:
            raise InputError("joint_logs and fixed: the logs must be finite (NaN or inf given)")
        if status == _BAD_SOLVE:
            raise FitError(f"the least-squares solve ({s.method}) produced non-finite key logs")
        # optimality: the residual must be orthogonal to the columns of A (measured in the kernel)
        if worst > 1e-8 * scale:
            raise FitError(
                f"the least-squares solve ({s.method}, cond(AᵀA)={s.cond:.3g}) is not "
                f"accurate: normal-equation residual {worst:.3g}"
            )
        return x, logs, resid, largest


#: :func:`_fit_keys`'s status: a log given is not finite / the solve gave a non-finite key
_BAD_INPUT, _BAD_SOLVE = 1, 2


@kernel
def _fit_keys(
    logs: np.ndarray,
    held: np.ndarray,
    held_keys: np.ndarray,
    near: np.ndarray,
    free_keys: np.ndarray,
    a: np.ndarray,
    factor: np.ndarray,
    pinv: np.ndarray,
    s0: float,
) -> tuple[np.ndarray, np.ndarray, int, float, float, float]:
    """The whole fit of :meth:`KeyFitter.fit_logs`, compiled: a frame fits a few short chains.

    Unwraps ``logs`` in place, puts each held key on the branch of the joint nearest to it,
    solves min |A_free X_free − (L − A_held X_held)| (Cholesky factor ``factor`` of AᵀA, or
    the pseudo-inverse ``pinv`` when ``factor`` is empty) and returns X, the residual A X − L,
    a status (0, or :data:`_BAD_INPUT` / :data:`_BAD_SOLVE`), the normal-equation residual
    max |A_freeᵀ (A_free X_free − rhs)| with its scale, and the largest residual row norm.
    """
    n, k = a.shape
    x = np.zeros((k, 6))
    resid = np.zeros((n, 6))
    if not (np.all(np.isfinite(logs)) and np.all(np.isfinite(held))):
        return x, resid, _BAD_INPUT, 0.0, 1.0, 0.0
    _unwrap(logs.reshape(n, 1, 6))
    pair = np.empty((2, 1, 6))
    for h in range(held_keys.shape[0]):
        pair[0, 0] = logs[near[h]]
        pair[1, 0] = held[h]
        _unwrap(pair)
        x[held_keys[h]] = pair[1, 0]
    rhs = logs.copy()
    for h in range(held_keys.shape[0]):
        for i in range(n):
            w = a[i, held_keys[h]]
            for c in range(6):
                rhs[i, c] -= w * x[held_keys[h], c]
    f = free_keys.shape[0]
    sol = np.zeros((f, 6))
    if factor.shape[0] > 0:  # Cholesky: L Lᵀ X = A_freeᵀ rhs, two triangular solves
        for r in range(f):
            for i in range(n):
                w = a[i, free_keys[r]]
                for c in range(6):
                    sol[r, c] += w * rhs[i, c]
        for r in range(f):
            for c in range(6):
                v = sol[r, c]
                for q in range(r):
                    v -= factor[r, q] * sol[q, c]
                sol[r, c] = v / factor[r, r]
        for r in range(f - 1, -1, -1):
            for c in range(6):
                v = sol[r, c]
                for q in range(r + 1, f):
                    v -= factor[q, r] * sol[q, c]
                sol[r, c] = v / factor[r, r]
    else:
        for r in range(f):
            for i in range(n):
                w = pinv[r, i]
                for c in range(6):
                    sol[r, c] += w * rhs[i, c]
    if not np.all(np.isfinite(sol)):
        return x, resid, _BAD_SOLVE, 0.0, 1.0, 0.0
    for r in range(f):
        x[free_keys[r]] = sol[r]
    # A_free X_free − rhs = A X − L: one residual serves the optimality check and the fit's report
    largest = 0.0
    for i in range(n):
        for j in range(k):
            w = a[i, j]
            for c in range(6):
                resid[i, c] += w * x[j, c]
        row = 0.0
        for c in range(6):
            resid[i, c] -= logs[i, c]
            row += resid[i, c] * resid[i, c]
        largest = max(largest, math.sqrt(row))
    worst = 0.0
    for r in range(f):
        for c in range(6):
            g = 0.0
            for i in range(n):
                g += a[i, free_keys[r]] * resid[i, c]
            worst = max(worst, abs(g))
    big_x = 0.0
    for r in range(f):
        for c in range(6):
            big_x = max(big_x, abs(sol[r, c]))
    big_rhs = 0.0
    for i in range(n):
        for c in range(6):
            big_rhs = max(big_rhs, abs(rhs[i, c]))
    return x, resid, 0, worst, s0 * (s0 * big_x + big_rhs) + 1e-300, largest


def _joint_parameters(q: Motor, parameters: str | ArrayLike) -> np.ndarray:
    if isinstance(parameters, str):
        return chord_parameters(q.translation, parameters)
    lam = np.asarray(parameters, dtype=np.float64).reshape(-1)
    if lam.shape != (len(q),):
        raise InputError(f"parameters must have one value per joint ({len(q)}), got shape {lam.shape}")
    if not np.all(np.isfinite(lam)) or lam.min() < 0 or lam.max() > 1:
        raise InputError("parameters must be finite and lie in [0, 1]")
    return lam


class _LeastSquares:
    """Least squares for a fixed matrix, factorized once.

    min |A X − B| for a fixed A: Cholesky of AᵀA when cond(AᵀA) ≤ cond_limit, else the
    SVD of A (whose conditioning is the square root of AᵀA's). The solve itself is the
    compiled :func:`_fit_keys`, which also checks each solution against the normal equations.
    """

    def __init__(self, a: np.ndarray, cond_limit: float, rcond: float, rank_deficient: str):
        s = np.linalg.svd(a, compute_uv=False)
        self.s0 = float(s[0]) if s.size else 0.0  #: the largest singular value of A
        rank = int(np.sum(s > rcond * s[0])) if s.size and s[0] > 0 else 0
        full = rank == a.shape[1]
        self.rank = rank
        self.cond = float(s[0] / s[-1]) ** 2 if full and s[-1] > 0 else float("inf")
        if not full and rank_deficient == "raise":
            dead = [j for j in range(a.shape[1]) if not np.any(a[:, j] != 0)]
            hint = f"; key(s) {dead} have no joint in their support" if dead else ""
            raise FitError(
                f"the fitting matrix has rank {rank} < {a.shape[1]} key motors "
                f"(Schoenberg–Whitney condition fails{hint}); use fewer keys, "
                f"knots='averaging', or rank_deficient='minimum_norm'"
            )
        factor = None
        if full and self.cond <= cond_limit:
            try:
                # numpy's LAPACK potrf, as scipy's cho_factor: importing scipy.linalg took a third of a start-up
                factor = np.linalg.cholesky(a.T @ a)
            except np.linalg.LinAlgError:
                factor = None
        #: the lower Cholesky factor L of AᵀA, or (0, 0) when the pseudo-inverse solves
        self.factor = np.zeros((0, 0)) if factor is None else np.ascontiguousarray(np.tril(factor))
        #: the pseudo-inverse of A (F, N), or (0, N) when Cholesky solves
        self.pinv = np.zeros((0, a.shape[0]))
        if factor is not None:
            self.method = "cholesky"
        else:
            self.method = "svd"
            u, sv, vt = np.linalg.svd(a, full_matrices=False)
            keep = sv > rcond * sv[0]
            self.pinv = np.ascontiguousarray((vt[keep].T / sv[keep]) @ u[:, keep].T)
