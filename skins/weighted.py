"""Per-vertex weighted blending of motors in log space: the shape every motor deformer shares.

A vertex i with weights w_ij over K motors is moved by the motor

    M_i = exp( Σ_j w_ij log D_j ),      D_j = R_j R̃_j⁰   (posed times inverse rest motor)

applied to its rest position (the sandwich p = M_i p⁰ M̃_i). Harmonic skinning (paper §IV),
CGA free-form deformation (§V), cage harmonic coordinates (§VI) and the spline path (§III,
weights W_j(λ_i)) differ only in where the weights come from.

Blending the *relative* motors D_j, not the absolute R_j, is what makes the rest pose exactly
the identity (every D_j = 1, log 1 = 0) and a global rigid motion G exact (every D_j = G, and
Σ_j w_ij = 1 gives exp(log G) = G); see docs/architecture.md (Motors: relative blending). Rows
of the weight matrix must therefore sum to one; they are renormalized exactly at bind time.

Each log D_j is taken on the principal branch (rotation angle ≤ π, scalar part ≥ 0), so a
motor that turned more than half a turn from its rest pose blends the short way round.

Weights may be dense ``(V, K)``, a SciPy sparse matrix, or truncated to the ``k`` largest
(in magnitude) per vertex and renormalized, which is what a glTF skin (k = 4) can hold
(its k slots per vertex are blended instead of all K).
Truncation changes the deformation; `WeightedDeformer.dropped_weight` and
`WeightedDeformer.truncation_error` report by how much.

Posing runs the blend, the exponential and its application to the point (and the normal)
vertex by vertex in one compiled loop (`rigkit.algebra.screw.blend_exp_apply`: serial, no
BLAS, so a frame's time does not depend on what the other cores run). The weights are held
as each vertex's k (motor, weight) slots — all K for dense weights, the kept k when
truncated, the row's non-zeros (padded) when sparse. The arithmetic is float64; with
``dtype=np.float32`` the points and outputs are single precision (display-rate skinning).
"""

from __future__ import annotations

import sys
from collections.abc import Sequence
from typing import TYPE_CHECKING, Any, NamedTuple, TypeAlias

import numpy as np
from numpy.typing import ArrayLike, DTypeLike

from rigkit import lazy
from rigkit.algebra.motor import Motor
from rigkit.algebra.screw import blend_exp_apply
from rigkit.errors import InputError, MeshError
from rigkit.geometry.mesh import vertex_normals

if TYPE_CHECKING:
    import scipy.sparse as sp
else:  # imported at first use: a start-up from the cache calls none of it (rigkit.lazy)
    sp = lazy.module("scipy.sparse")


def _issparse(x: Any) -> bool:
    """``scipy.sparse.issparse(x)``, without importing scipy.sparse for dense input.

    A sparse matrix exists only once scipy.sparse is imported, so a start-up whose weights
    are all dense never imports it.
    """
    return "scipy.sparse" in sys.modules and bool(sp.issparse(x))


__all__ = ["MotorLike", "TruncationError", "WeightedDeformer", "as_motors", "normalize_weights", "truncate_weights"]

#: What a deformer accepts as motors: a :class:`~rigkit.algebra.motor.Motor` or its raw
#: components (…, 8), as :func:`rigkit.algebra.motor.as_motor` takes them.
MotorLike: TypeAlias = "Motor | np.ndarray | Sequence[Any]"

# A row whose weights sum to within this of 1 is a partition of unity up to rounding; it is
# renormalized exactly. Anything further off is a caller's bug and is refused.
_SUM_TOL = 1e-6

# "no such array" for the compiled loop's optional inputs and outputs
_NONE = np.empty((0, 3))


def _slots(w: Any, dtype: np.dtype) -> tuple[np.ndarray, np.ndarray]:
    """Weights as the compiled loop reads them: (joints (V, k) int32, weights (V, k)).

    Dense weights keep all K slots with joints of shape (0, K) (slot c is motor c); sparse
    ones their row's non-zeros, padded with weight 0 on motor 0 to the longest row.
    """
    if not _issparse(w):
        return np.empty((0, w.shape[1]), np.int32), np.ascontiguousarray(w, dtype=dtype)
    w = sp.csr_matrix(w)
    counts = np.diff(w.indptr)
    k = max(int(counts.max()) if counts.size else 0, 1)
    rows = np.repeat(np.arange(w.shape[0]), counts)
    cols = np.arange(w.nnz) - np.repeat(w.indptr[:-1], counts)
    joints = np.zeros((w.shape[0], k), np.int32)
    vals = np.zeros((w.shape[0], k), dtype)
    joints[rows, cols] = w.indices
    vals[rows, cols] = w.data
    return joints, vals


class TruncationError(NamedTuple):
    """Positional error of a truncated deformer against the full weights, at one pose.

    Examples
    --------
    >>> d = WeightedDeformer([[0.0, 0, 0]], [[0.5, 0.3, 0.2]], k=1)
    >>> d.truncation_error(Motor.from_translation([[0, 0, 0], [1.0, 0, 0], [0, 0, 0]])).max
    0.3
    """

    max: float
    """Largest vertex displacement between the truncated and the full deformation."""
    rms: float
    """Root mean square of the same displacements."""
    vertex: int
    """Index of the vertex with the largest error."""


def _as_weights(weights: Any, n_vertices: int | None, what: str = "weights") -> Any:
    """Validate a (V, K) weight matrix (dense or sparse) and return it as float64 (CSR if sparse)."""
    if _issparse(weights):
        w = sp.csr_matrix(weights, dtype=np.float64)
        w.sum_duplicates()
        data = w.data
    else:
        w = np.asarray(weights, dtype=np.float64)
        data = w
    if w.ndim != 2:
        raise InputError(f"{what}: expected a (V, K) matrix, got shape {w.shape}")
    if n_vertices is not None and w.shape[0] != n_vertices:
        raise InputError(f"{what}: {w.shape[0]} rows for {n_vertices} vertices")
    if w.shape[1] == 0:
        raise InputError(f"{what}: no motors (K = 0)")
    if not np.all(np.isfinite(data)):
        raise InputError(f"{what}: contains NaN or infinite values")
    return w


def normalize_weights(weights: Any) -> Any:
    """Scale each row to sum exactly to one; refuse rows that are not a partition of unity.

    Parameters
    ----------
    weights : array_like or scipy.sparse matrix
        (V, K) weights.

    Returns
    -------
    numpy.ndarray or scipy.sparse.csr_matrix
        (V, K) float64, rows summing to one.

    Raises
    ------
    InputError
        Naming the first offending vertex if a row sum differs from 1 by more than 1e-6 (a
        row of zeros, or weights meant for another mesh).

    Examples
    --------
    >>> normalize_weights([[0.2, 0.8 + 1e-9]]).sum(axis=1).round(15).tolist()
    [1.0]
    """
    w = _as_weights(weights, None)
    sums = np.asarray(w.sum(axis=1)).ravel()
    bad = np.flatnonzero(np.abs(sums - 1.0) > _SUM_TOL)
    if bad.size:
        i = int(bad[0])
        raise InputError(
            f"weights: row {i} sums to {sums[i]:.9g}, not 1 ({bad.size} rows off); motor "
            "weights must be a partition of unity"
        )
    if _issparse(w):
        return sp.csr_matrix(sp.diags(1.0 / sums) @ w)
    return w / sums[:, None]


def truncate_weights(weights: Any, k: int) -> tuple[np.ndarray, np.ndarray]:
    """Keep the ``k`` largest-magnitude weights of each row and renormalize them to sum to one.

    Rows with fewer than ``k`` non-zero weights are padded with zero weights (on a motor
    index the row does not use, where there are enough). Ties are broken by the lower motor
    index, so the result is deterministic.

    Parameters
    ----------
    weights : array_like or scipy.sparse matrix
        (V, K) weights.
    k : int
        Influences to keep per vertex, ≥ 1.

    Returns
    -------
    indices : numpy.ndarray
        (V, k) motor indices, by decreasing weight magnitude.
    values : numpy.ndarray
        (V, k) their weights, rows summing to one.

    Examples
    --------
    >>> idx, val = truncate_weights([[0.1, 0.6, 0.3]], 2)
    >>> idx.tolist(), val.round(12).tolist()
    ([[1, 2]], [[0.666666666667, 0.333333333333]])
    """
    w = _as_weights(weights, None)
    n, K = w.shape
    if not isinstance(k, (int, np.integer)) or k < 1:
        raise InputError(f"k: expected a positive integer, got {k!r}")
    k = int(k)
    if _issparse(w):
        # pad each row's non-zeros to the row's maximum count, then treat it as dense
        counts = np.diff(w.indptr)
        width = max(int(counts.max(initial=0)), k)
        cols = np.zeros((n, width), dtype=np.intp)
        vals = np.zeros((n, width))
        rows = np.repeat(np.arange(n), counts)
        pos = np.arange(w.nnz) - np.repeat(w.indptr[:-1], counts)
        cols[rows, pos] = w.indices
        vals[rows, pos] = w.data
        # padding entries point at a motor the row does not use, or motor 0 with weight 0
    else:
        cols = np.broadcast_to(np.arange(K), (n, K))
        vals = w
    kk = min(k, vals.shape[1])
    # stable sort on (-|w|, column) keeps ties deterministic
    order = np.lexsort((cols, -np.abs(vals)), axis=-1)[:, :kk]  # K >= 1: _as_weights refuses K = 0
    idx = np.ascontiguousarray(np.take_along_axis(cols, order, axis=1), dtype=np.intp)
    val = np.ascontiguousarray(np.take_along_axis(vals, order, axis=1))
    if kk < k:  # fewer motors than k: pad with zero weights on motor 0
        idx = np.concatenate([idx, np.zeros((n, k - kk), dtype=idx.dtype)], axis=1)
        val = np.concatenate([val, np.zeros((n, k - kk))], axis=1)
    _distinct_padding(idx, val, K)
    sums = val.sum(axis=1)
    bad = np.flatnonzero(np.abs(sums) < 1e-12)
    if bad.size:
        raise InputError(
            f"truncate_weights: the {k} largest weights of row {int(bad[0])} sum to zero; cannot renormalize"
        )
    return idx, val / sums[:, None]


def _distinct_padding(idx: np.ndarray, val: np.ndarray, K: int) -> None:
    """Give zero-weight slots motor indices the row does not use yet.

    Give zero-weight slots motor indices the row does not use yet (glTF wants each joint at
    most once per vertex). In place; a no-op where K < k makes that impossible.
    """
    k = idx.shape[1]
    rows = np.flatnonzero((val == 0.0).any(axis=1))
    if not rows.size or k > K:
        return
    used = np.zeros((rows.size, K), dtype=bool)
    live = val[rows] != 0.0
    r, c = np.nonzero(live)
    used[r, idx[rows][r, c]] = True
    free = np.argsort(used, axis=1, kind="stable")  # unused columns first, in index order
    sub_idx = idx[rows]
    slot_rank = np.cumsum(~live, axis=1) - 1  # 0, 1, ... over each row's empty slots
    fill = np.take_along_axis(free, np.maximum(slot_rank, 0), axis=1)
    idx[rows] = np.where(live, sub_idx, fill)


def as_motors(motors: MotorLike, n: int, what: str) -> Motor:
    """A Motor (or (..., 8) array) with ``n`` motors in total, flattened to shape (n,).

    The one check every deformer makes on the motors it is posed with.

    Parameters
    ----------
    motors : Motor or array_like
        Any shape holding ``n`` motors, or raw components (…, 8).
    n : int
        How many motors are expected.
    what : str
        The argument's name, for the error message.

    Returns
    -------
    Motor
        Shape (n,).

    Raises
    ------
    InputError
        For another count or a wrong last axis.

    Examples
    --------
    >>> as_motors(Motor.identity((2, 3)), 6, "keys").shape
    (6,)
    """
    arr = motors.as_array() if isinstance(motors, Motor) else np.asarray(motors, dtype=np.float64)
    if arr.shape[-1:] != (8,) or arr.size != 8 * n:
        raise InputError(f"{what}: expected {n} motors (shape (..., 8) with {n} motors), got shape {arr.shape}")
    if isinstance(motors, Motor):  # already valid: reshaping needs no second validation
        return motors if motors.shape == (n,) else motors.reshape(n)
    return Motor(arr.reshape(n, 8))


class WeightedDeformer:
    """Log-space motor blending over per-vertex weights (see the module docstring).

    Build with the constructor or :meth:`bind` (the same arguments); pose with
    :meth:`pose`. Immutable after binding.

    Parameters
    ----------
    rest_points : array_like
        (V, 3) rest vertices.
    weights : array_like or scipy.sparse matrix
        (V, K), rows a partition of unity (renormalized exactly).
    rest_motors : Motor, optional
        Any shape holding K motors; identity if None.
    k : int, optional
        Keep only the k largest weights per vertex (renormalized).
    rest_normals : array_like, optional
        (V, 3), rotated by each vertex's blended motor in :meth:`pose_normals`.
    faces : array_like, optional
        If given, :meth:`pose_normals` recomputes area-weighted normals of the posed mesh
        (:func:`rigkit.geometry.mesh.vertex_normals`) instead; this is exact for the posed
        surface, while rotating rest normals ignores the local stretch of the deformation.
    dtype : numpy dtype, optional
        Precision of the rest points, weights and outputs of :meth:`pose` (float64, or float32
        for display-rate skinning: half the memory traffic, errors around 1e-7 of the mesh
        size); the blend and the motion are computed in float64 either way.

    Examples
    --------
    >>> d = WeightedDeformer([[0.0, 0, 0], [1, 0, 0], [2, 0, 0]], [[1.0, 0], [0.5, 0.5], [0, 1.0]])
    >>> (d.pose(Motor.from_translation([[0, 0, 0], [0, 2.0, 0]])) + 0.0).round(12).tolist()
    [[0.0, 0.0, 0.0], [1.0, 1.0, 0.0], [2.0, 2.0, 0.0]]
    """

    def __init__(
        self,
        rest_points: ArrayLike,
        weights: Any,
        rest_motors: MotorLike | None = None,
        *,
        k: int | None = None,
        rest_normals: ArrayLike | None = None,
        faces: ArrayLike | None = None,
        dtype: DTypeLike = np.float64,
    ) -> None:
        p = np.array(rest_points, dtype=np.float64)  # a private copy: it is frozen below
        if p.ndim != 2 or p.shape[1] != 3:
            raise MeshError(f"rest_points: expected shape (V, 3), got {p.shape}")
        if not np.all(np.isfinite(p)):
            raise MeshError("rest_points: contains NaN or infinite coordinates")
        dt = np.dtype(dtype)
        if dt not in (np.dtype(np.float64), np.dtype(np.float32)):
            raise InputError(f"dtype: expected float64 or float32, got {dt}")
        w = normalize_weights(_as_weights(weights, p.shape[0]))
        n_motors = w.shape[1]
        rest = Motor.identity((n_motors,)) if rest_motors is None else as_motors(rest_motors, n_motors, "rest_motors")
        self._dtype = dt
        self._rest_points = p
        p.setflags(write=False)
        # The compiled loop's inputs are private, writable, C-ordered copies: numba compiles
        # (and caches) one machine-code version per array type, and a read-only or strided
        # array would be another type, compiled afresh in the middle of a frame.
        self._pts = np.array(p, dtype=dt, order="C")
        self._rest_inv = rest.inv()
        self._rest_motors = rest
        self._n_motors = n_motors
        self._k = None
        self._compact = None
        self._dropped = np.zeros(p.shape[0])
        if not _issparse(w):
            w = np.array(w, dtype=np.float64, order="C")  # the master, writable (see _pts)
        self._weights = w
        # in float64 the dense master is the compiled loop's input too: no second copy
        self._full_slots = _slots(w, np.dtype(np.float64))
        self._slots = self._full_slots if dt == np.float64 else _slots(w, dt)
        if k is not None:
            idx, val = truncate_weights(w, k)
            self._k = int(k)
            self._compact = (idx, val)
            self._slots = (np.ascontiguousarray(idx, dtype=np.int32), np.ascontiguousarray(val, dtype=dt))
            # L1 mass the truncation removed from each row, before renormalizing
            if _issparse(w):
                kept = np.asarray(w[np.arange(p.shape[0])[:, None], idx].todense())
                total = np.asarray(abs(w).sum(axis=1)).ravel()
            else:
                kept = np.take_along_axis(w, idx, axis=1)
                total = np.abs(w).sum(axis=1)
            # padding slots hold unused motors (weight 0), so each kept motor counts once
            kept = np.where(val != 0.0, np.abs(kept), 0.0)
            self._dropped = np.maximum(total - kept.sum(axis=1), 0.0)
        self._faces = None
        if faces is not None:
            f = np.asarray(faces)
            if f.ndim != 2 or f.shape[1] != 3 or not np.issubdtype(f.dtype, np.integer):
                raise MeshError(f"faces: expected an integer (F, 3) array, got {f.dtype} {f.shape}")
            if f.size and (f.min() < 0 or f.max() >= p.shape[0]):
                raise MeshError(f"faces: vertex index out of range 0..{p.shape[0] - 1}")
            self._faces = f
        self._rest_normals: np.ndarray | None = None
        if rest_normals is not None:
            nrm = np.asarray(rest_normals, dtype=np.float64)
            if nrm.shape != p.shape or not np.all(np.isfinite(nrm)):
                raise MeshError(f"rest_normals: expected finite values of shape {p.shape}, got shape {nrm.shape}")
            self._rest_normals = np.array(nrm, dtype=dt, order="C")
        # compile (or load from numba's cache) the per-frame loop now, on one vertex, not in
        # the first interactive frame: a fresh process would stall it by ~1 s (cache) or many
        # seconds (first compile)
        zero = np.zeros((n_motors, 6))
        self._run(zero, rows=1)
        if self._rest_normals is not None:
            self._run(zero, normals=True, rows=1)

    @classmethod
    def bind(
        cls,
        rest_points: ArrayLike,
        weights: Any,
        rest_motors: MotorLike | None = None,
        *,
        k: int | None = None,
        rest_normals: ArrayLike | None = None,
        faces: ArrayLike | None = None,
        dtype: DTypeLike = np.float64,
    ) -> WeightedDeformer:
        """Bind rest vertices (V, 3) to K rest motors through weights (V, K).

        Parameters
        ----------
        rest_points, weights, rest_motors, k, rest_normals, faces, dtype
            As for :class:`WeightedDeformer`.

        Returns
        -------
        WeightedDeformer

        Examples
        --------
        >>> WeightedDeformer.bind(np.zeros((4, 3)), np.full((4, 2), 0.5)).n_motors
        2
        """
        return cls(rest_points, weights, rest_motors, k=k, rest_normals=rest_normals, faces=faces, dtype=dtype)

    # -- properties ---------------------------------------------------------------------
    @property
    def rest_points(self) -> np.ndarray:
        """The rest vertices (V, 3), read-only.

        Examples
        --------
        >>> d = WeightedDeformer([[0.0, 0, 0], [1, 0, 0], [2, 0, 0]], [[1.0, 0], [0.5, 0.5], [0, 1.0]])
        >>> d.rest_points.shape, d.rest_points.flags.writeable
        ((3, 3), False)
        """
        return self._rest_points

    @property
    def rest_motors(self) -> Motor:
        """The K rest motors R⁰_j, shape (K,).

        Examples
        --------
        >>> d = WeightedDeformer([[0.0, 0, 0], [1, 0, 0], [2, 0, 0]], [[1.0, 0], [0.5, 0.5], [0, 1.0]])
        >>> d.rest_motors.shape
        (2,)
        """
        return self._rest_motors

    @property
    def n_vertices(self) -> int:
        """V, the number of vertices.

        Examples
        --------
        >>> d = WeightedDeformer([[0.0, 0, 0], [1, 0, 0], [2, 0, 0]], [[1.0, 0], [0.5, 0.5], [0, 1.0]])
        >>> d.n_vertices
        3
        """
        return self._rest_points.shape[0]

    @property
    def n_motors(self) -> int:
        """K, the number of motors.

        Examples
        --------
        >>> d = WeightedDeformer([[0.0, 0, 0], [1, 0, 0], [2, 0, 0]], [[1.0, 0], [0.5, 0.5], [0, 1.0]])
        >>> d.n_motors
        2
        """
        return self._n_motors

    @property
    def dtype(self) -> np.dtype:
        """Working precision of :meth:`pose`.

        Examples
        --------
        >>> WeightedDeformer(np.zeros((1, 3)), [[1.0]], dtype=np.float32).dtype
        dtype('float32')
        """
        return self._dtype

    @property
    def k(self) -> int | None:
        """Influences kept per vertex, or None for the full weights.

        Examples
        --------
        >>> WeightedDeformer(np.zeros((1, 3)), [[0.5, 0.5]], k=1).k
        1
        """
        return self._k

    @property
    def weights(self) -> Any:
        """The weights in use as a (V, K) matrix (dense, or CSR when sparse or truncated).

        Examples
        --------
        >>> d = WeightedDeformer([[0.0, 0, 0], [1, 0, 0], [2, 0, 0]], [[1.0, 0], [0.5, 0.5], [0, 1.0]])
        >>> d.weights.tolist()
        [[1.0, 0.0], [0.5, 0.5], [0.0, 1.0]]
        """
        if self._compact is None:
            return self._weights
        idx, val = self._compact
        n = idx.shape[0]
        return sp.csr_matrix(
            (val.ravel(), idx.ravel(), np.arange(0, n * self._k + 1, self._k)), shape=(n, self._n_motors)
        )

    @property
    def influences(self) -> tuple[np.ndarray, np.ndarray]:
        """The truncated weights in compact form.

        ``(indices, values)``, each (V, k): the truncated weights in compact form (what a glTF
        skin's JOINTS_0 / WEIGHTS_0 hold for k = 4). Raises if not truncated.

        Examples
        --------
        >>> idx, val = WeightedDeformer(np.zeros((1, 3)), [[0.2, 0.8]], k=1).influences
        >>> idx.tolist(), val.tolist()
        ([[1]], [[1.0]])
        """
        if self._compact is None:
            raise InputError("influences: this deformer is not truncated; bind with k=...")
        return self._compact

    @property
    def full_weights(self) -> Any:
        """The weights as bound, before truncation (rows renormalized to sum to one).

        Examples
        --------
        >>> WeightedDeformer(np.zeros((1, 3)), [[0.2, 0.8]], k=1).full_weights.tolist()
        [[0.2, 0.8]]
        """
        return self._weights

    @property
    def dropped_weight(self) -> np.ndarray:
        """Per vertex, the L1 weight mass removed by truncation (zeros when not truncated).

        The blended log of vertex i then differs from the full one by at most
        2 · dropped_weight[i] · max_j ‖log D_j‖ (the renormalization moves as much mass as
        was dropped).

        Examples
        --------
        >>> WeightedDeformer(np.zeros((1, 3)), [[0.25, 0.75]], k=1).dropped_weight.tolist()
        [0.25]
        """
        return self._dropped

    # -- blending -----------------------------------------------------------------------
    def relative_logs(self, motors: MotorLike) -> np.ndarray:
        """Log D_j = log(R_j R̃_j⁰) of the K posed motors.

        Parameters
        ----------
        motors : Motor or array_like
            The K posed motors R_j.

        Returns
        -------
        numpy.ndarray
            (K, 6).

        Examples
        --------
        >>> d = WeightedDeformer([[0.0, 0, 0], [1, 0, 0], [2, 0, 0]], [[1.0, 0], [0.5, 0.5], [0, 1.0]])
        >>> d.relative_logs(Motor.identity((2,))).tolist() == np.zeros((2, 6)).tolist()
        True
        """
        m = as_motors(motors, self._n_motors, "motors")
        return (m * self._rest_inv).log()

    def blend_logs(self, logs: ArrayLike, *, truncated: bool = True) -> np.ndarray:
        """Blend per-motor values with the weights.

        Σ_j w_ij logs_j for per-motor values: the same linear blend serves bivectors and (for
        the classic deformers) displacements.

        Parameters
        ----------
        logs : array_like
            (K, c) per-motor values.
        truncated : bool, optional
            False uses the full weights of a truncated deformer.

        Returns
        -------
        numpy.ndarray
            (V, c) float64.

        Examples
        --------
        >>> d = WeightedDeformer([[0.0, 0, 0], [1, 0, 0], [2, 0, 0]], [[1.0, 0], [0.5, 0.5], [0, 1.0]])
        >>> d.blend_logs([[0.0], [2.0]]).tolist()
        [[0.0], [1.0], [2.0]]
        """
        L = np.asarray(logs, dtype=np.float64)
        if self._compact is not None and truncated:
            idx, val = self._compact
            out = val[:, 0, None] * L[idx[:, 0]]
            for c in range(1, idx.shape[1]):
                out += val[:, c, None] * L[idx[:, c]]
            return out
        return np.asarray(self._weights @ L)

    def _run(
        self,
        L: np.ndarray,
        points: bool = True,
        normals: bool = False,
        *,
        truncated: bool = True,
        dtype: np.dtype | None = None,
        rows: int | None = None,
        sources: np.ndarray | None = None,
    ) -> tuple[np.ndarray, np.ndarray]:
        """The compiled blend-exp-apply over all vertices (or the first ``rows``).

        ``sources`` (V, 3) are moved instead of the rest points (see :meth:`pose_and_normals`).
        Returns (positions, unit normals), either of shape (0, 3) when not asked for.
        """
        dt = self._dtype if dtype is None else dtype
        if self._compact is None or not truncated:
            joints, vals = self._full_slots if dt == np.float64 else self._slots
        else:
            joints, vals = self._slots if dt == self._dtype else (self._slots[0], self._compact[1])
        src = self._pts if dt == self._dtype else self._rest_points
        if sources is not None:
            src = np.ascontiguousarray(sources, dtype=src.dtype)
        n = self._rest_points.shape[0] if rows is None else min(rows, self._rest_points.shape[0])
        out_p = np.empty((n, 3), dt) if points else _NONE
        out_n = np.empty((n, 3), dt) if normals else _NONE
        nrm = _NONE
        if normals:
            if self._rest_normals is None:
                raise InputError("pose_normals: bind with rest_normals or faces to get normals")
            nrm = self._rest_normals[:n]
        if rows is not None:
            joints = joints[:n] if joints.shape[0] else joints
            vals, src = vals[:n], src[:n]
        blend_exp_apply(joints, vals, np.array(L, dtype=np.float64, order="C"), src, nrm, out_p, out_n)
        return out_p, out_n

    def blended_logs(self, motors: MotorLike) -> np.ndarray:
        """The bivector Σ_j w_ij log D_j of every vertex.

        Parameters
        ----------
        motors : Motor or array_like
            The K posed motors.

        Returns
        -------
        numpy.ndarray
            (V, 6) float64.

        Examples
        --------
        >>> d = WeightedDeformer([[0.0, 0, 0], [1, 0, 0], [2, 0, 0]], [[1.0, 0], [0.5, 0.5], [0, 1.0]])
        >>> d.blended_logs(Motor.from_translation([[0, 0, 0], [2.0, 0, 0]]))[:, 3].round(12).tolist()
        [0.0, -0.5, -1.0]
        """
        return self.blend_logs(self.relative_logs(motors))

    def vertex_motors(self, motors: MotorLike) -> Motor:
        """Each vertex's blended motor M_i = exp(Σ_j w_ij log D_j).

        Parameters
        ----------
        motors : Motor or array_like
            The K posed motors.

        Returns
        -------
        Motor
            Shape (V,).

        Examples
        --------
        >>> d = WeightedDeformer([[0.0, 0, 0], [1, 0, 0], [2, 0, 0]], [[1.0, 0], [0.5, 0.5], [0, 1.0]])
        >>> m = d.vertex_motors(Motor.from_translation([[0, 0, 0], [2.0, 0, 0]]))
        >>> (m.translation[:, 0].round(12) + 0.0).tolist()
        [0.0, 1.0, 2.0]
        """
        return Motor.exp(self.blended_logs(motors))

    # -- posing -------------------------------------------------------------------------
    def pose_logs(self, motors: MotorLike | None = None, logs: ArrayLike | None = None) -> np.ndarray:
        """The relative logs a pose blends: ``logs`` (K, 6) as given (checked), else log D_j of ``motors``.

        Passing logs keeps the caller's choice of branch: a motor fixes its log only up to
        a multiple of 2π of rotation, and a limb that curls past a half turn needs the
        branch that is continuous along the limb (e.g. the one a spline fit chose).

        Parameters
        ----------
        motors : Motor, optional
            The K posed motors R_j.
        logs : array_like, optional
            (K, 6) relative logs log D_j, used as they are when given.

        Returns
        -------
        numpy.ndarray
            (K, 6) float64.

        Raises
        ------
        InputError
            When neither is given, or ``logs`` has the wrong shape or is not finite.

        Examples
        --------
        >>> d = WeightedDeformer(np.zeros((1, 3)), [[0.5, 0.5]])
        >>> d.pose_logs(logs=np.zeros((2, 6))).shape
        (2, 6)
        >>> d.pose_logs(Motor.identity((2,))).tolist() == np.zeros((2, 6)).tolist()
        True
        """
        if logs is None:
            if motors is None:
                raise InputError("pass the posed motors or their relative logs (logs=...)")
            return self.relative_logs(motors)
        L = np.asarray(logs, dtype=np.float64)
        if L.shape != (self._n_motors, 6) or not np.all(np.isfinite(L)):
            raise InputError(f"logs: expected finite relative logs of shape ({self._n_motors}, 6), got {L.shape}")
        return L

    def pose(self, motors: MotorLike | None = None, *, logs: ArrayLike | None = None) -> np.ndarray:
        """Posed vertex positions for K posed motors R_j (or their relative logs log D_j).

        Parameters
        ----------
        motors : Motor or array_like, optional
            The K posed motors.
        logs : array_like, optional
            (K, 6) relative logs instead (their branch is kept, see :meth:`pose_logs`).

        Returns
        -------
        numpy.ndarray
            (V, 3) in the deformer's dtype.

        Examples
        --------
        >>> d = WeightedDeformer([[0.0, 0, 0], [1, 0, 0], [2, 0, 0]], [[1.0, 0], [0.5, 0.5], [0, 1.0]])
        >>> (d.pose(logs=[[0, 0, 0, 0, 0, 0], [0, 0, 0, 0, 0, -1.0]]) + 0.0).round(12).tolist()
        [[0.0, 0.0, 0.0], [1.0, 0.0, 1.0], [2.0, 0.0, 2.0]]
        """
        return self._run(self.pose_logs(motors, logs))[0]

    def pose_normals(
        self, motors: MotorLike | None = None, points: np.ndarray | None = None, *, logs: ArrayLike | None = None
    ) -> np.ndarray:
        """Unit normals of the posed mesh.

        With ``faces`` bound: area-weighted normals of the posed surface. Otherwise the rest
        normals rotated by each vertex's blended motor (the rotation of exp(B) depends only on
        B's rotational part).

        Parameters
        ----------
        motors : Motor or array_like, optional
            The K posed motors.
        points : numpy.ndarray, optional
            The positions :meth:`pose` gave for them, if at hand (avoids posing twice).
        logs : array_like, optional
            (K, 6) relative logs instead of ``motors``.

        Returns
        -------
        numpy.ndarray
            (V, 3).

        Examples
        --------
        >>> d = WeightedDeformer(np.zeros((2, 3)), [[1.0, 0], [0, 1.0]], rest_normals=[[0, 0, 1.0], [0, 0, 1.0]])
        >>> turn = Motor.from_rotvec([[0, 0, 0], [np.pi / 2, 0, 0]])
        >>> (d.pose_normals(turn).round(12) + 0.0).tolist()
        [[0.0, 0.0, 1.0], [0.0, -1.0, 0.0]]
        """
        if self._faces is not None:
            pts = self.pose(motors, logs=logs) if points is None else points
            return vertex_normals(np.asarray(pts, dtype=np.float64), self._faces).astype(self._dtype, copy=False)
        return self._run(self.pose_logs(motors, logs), points=False, normals=True)[1]

    def pose_and_normals(
        self, motors: MotorLike | None = None, *, logs: ArrayLike | None = None, sources: ArrayLike | None = None
    ) -> tuple[np.ndarray, np.ndarray]:
        """Positions and unit normals in one pass (a rig's per-frame call).

        As :meth:`pose` and :meth:`pose_normals`: with ``faces`` bound the normals are the
        posed surface's; otherwise each vertex's rest normal is rotated by the same blended
        motor that moves its point, in the same compiled loop (one blend and one exp per
        vertex for both).

        Parameters
        ----------
        motors : Motor or array_like, optional
            The K posed motors.
        logs : array_like, optional
            (K, 6) relative logs instead of ``motors``.
        sources : array_like, optional
            (V, 3) points to move in place of the rest points, with the same blended motors:
            e.g. the rest points dilated about their cross-sections' centres, which makes
            each vertex's motion a similarity (a stretchy chain). The rest normals are turned
            as always.

        Returns
        -------
        positions : numpy.ndarray
            (V, 3).
        normals : numpy.ndarray
            (V, 3) unit normals.

        Examples
        --------
        >>> d = WeightedDeformer(np.zeros((2, 3)), [[1.0, 0], [0, 1.0]], rest_normals=[[0, 0, 1.0], [0, 0, 1.0]])
        >>> turn = Motor.from_rotvec([[0, 0, 0], [np.pi / 2, 0, 0]])
        >>> p, n = d.pose_and_normals(turn)
        >>> (n.round(12) + 0.0).tolist() == (d.pose_normals(turn).round(12) + 0.0).tolist()
        True
        """
        L = self.pose_logs(motors, logs)
        src = None
        if sources is not None:
            src = np.asarray(sources, dtype=np.float64)
            if src.shape != self._rest_points.shape or not np.isfinite(src).all():
                raise InputError(f"sources: expected finite points of shape {self._rest_points.shape}, got {src.shape}")
        if self._faces is not None:
            p = self._run(L, sources=src)[0]
            return p, self.pose_normals(points=p)
        return self._run(L, normals=True, sources=src)

    def displace(self, displacements: ArrayLike) -> np.ndarray:
        """Classic positional deformation: p_i = p⁰_i + Σ_j w_ij d_j.

        This is the linear blend that positional FFD and cage coordinates use, in the
        displacement form that keeps the rest pose exact.

        Parameters
        ----------
        displacements : array_like
            (K, 3) one displacement per motor.

        Returns
        -------
        numpy.ndarray
            (V, 3).

        Examples
        --------
        >>> d = WeightedDeformer([[0.0, 0, 0], [1, 0, 0], [2, 0, 0]], [[1.0, 0], [0.5, 0.5], [0, 1.0]])
        >>> d.displace([[0, 0, 0], [0, 0, 4.0]]).tolist()
        [[0.0, 0.0, 0.0], [1.0, 0.0, 2.0], [2.0, 0.0, 4.0]]
        """
        d = np.asarray(displacements, dtype=np.float64)
        if d.ndim != 2 or d.shape != (self._n_motors, 3):
            raise InputError(f"displacements: expected shape ({self._n_motors}, 3), got {d.shape}")
        return self._rest_points + self.blend_logs(d)

    def truncation_error(self, motors: MotorLike) -> TruncationError:
        """How far the truncated deformation is from the full-weight one at this pose (float64).

        Parameters
        ----------
        motors : Motor or array_like
            The K posed motors.

        Returns
        -------
        TruncationError
            Largest and RMS vertex displacement, and the worst vertex.

        Examples
        --------
        >>> d = WeightedDeformer([[0.0, 0, 0], [1, 0, 0], [2, 0, 0]], [[1.0, 0], [0.5, 0.5], [0, 1.0]])
        >>> d.truncation_error(Motor.identity((2,))).max
        0.0
        """
        L = self.relative_logs(motors)
        # in float64 whatever the posing dtype (for float64 exactly what `pose` computes)
        f64 = np.dtype(np.float64)
        pa = self._run(L, dtype=f64)[0]
        pb = self._run(L, truncated=False, dtype=f64)[0]
        err = np.linalg.norm(pa - pb, axis=1)
        if not err.size:
            return TruncationError(0.0, 0.0, 0)
        i = int(np.argmax(err))
        return TruncationError(float(err[i]), float(np.sqrt(np.mean(err**2))), i)
