"""The three animation encodings of a glTF export, as pure array work.

Frames in (the exact deformed vertices), encoded arrays and their error out; nothing here
knows the glTF document (:mod:`rigkit.gltf.export` builds it from these results).

- :func:`encode_morph`: one morph target per frame; one-hot weights play every frame exactly
  (up to float32 rounding).
- :func:`encode_pca`: K targets from a truncated SVD of the displacements, K the smallest
  meeting an error bound, weights mapped into [0, 1].
- :func:`encode_skin`: a deformer's motors as joints (quaternion + translation keys) with the
  4 largest weights per vertex.

Every ``max_error`` is the largest vertex distance (scene units) between the exact frames
and what a conformant viewer shows at the frame times, computed from the values as stored
(float32 keys, quantized weights).
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike

from rigkit import lazy
from rigkit.algebra import rigid_matrix
from rigkit.errors import ExportError
from rigkit.gltf.accessors import quantize_weights
from rigkit.gltf.skinning import compact_influences, skin_points
from rigkit.jit import kernel
from rigkit.model import Character

if TYPE_CHECKING:
    from scipy.linalg.blas import dsyrk
    from scipy.spatial.transform import Rotation
else:  # imported at first use: a start-up from the cache calls none of it (rigkit.lazy)
    dsyrk = lazy.attribute("scipy.linalg.blas", "dsyrk")
    Rotation = lazy.attribute("scipy.spatial.transform", "Rotation")

__all__ = [
    "MAX_INFLUENCES",
    "Compressed",
    "MorphEncoding",
    "MovedRows",
    "SkinEncoding",
    "SkinFrames",
    "all_finite",
    "check_frames",
    "compress_displacements",
    "encode_morph",
    "encode_pca",
    "encode_skin",
    "motion_matrices",
    "skin_frames",
    "target_bytes",
]

MAX_INFLUENCES = 4


@dataclass(frozen=True)
class SkinFrames:
    """Input of the ``skin`` encoding: per-frame joint motions and per-vertex weights.

    quaternions (F, J, 4) xyzw, translations (F, J, 3): each joint's rigid motion per frame
    (rotate, then translate). weights (V, J) non-negative. rest_quaternions /
    rest_translations (J, ...) : the joints' rest motions (identity when the frames hold
    motors relative to the rest pose, as rigkit's deformers use).

    Examples
    --------
    >>> s = SkinFrames(np.tile([0.0, 0, 0, 1], (2, 1, 1)), np.zeros((2, 1, 3)), np.ones((4, 1)))
    >>> s.quaternions.shape, s.rest_quaternions is None
    ((2, 1, 4), True)
    """

    quaternions: np.ndarray
    translations: np.ndarray
    weights: np.ndarray
    rest_quaternions: np.ndarray | None = None
    rest_translations: np.ndarray | None = None
    names: tuple[str, ...] | None = None

    @classmethod
    def from_motors(cls, motors: Any, weights: Any, rest: Any = None, names: Any = None) -> SkinFrames:
        """From a :class:`rigkit.Motor` of shape (F, J), optional rest motors (J,).

        Examples
        --------
        >>> from rigkit.algebra import Motor
        >>> s = SkinFrames.from_motors(Motor.identity((2, 3)), np.ones((5, 3)))
        >>> s.quaternions.shape, s.translations.shape
        ((2, 3, 4), (2, 3, 3))
        """
        q, t = np.asarray(motors.as_quaternion()), np.asarray(motors.translation)
        rq = rt = None
        if rest is not None:
            rq, rt = np.asarray(rest.as_quaternion()), np.asarray(rest.translation)
        return cls(q, t, weights, rq, rt, None if names is None else tuple(names))


@dataclass(frozen=True)
class MorphEncoding:
    """Morph targets of an animation: ``shown_k = base + Σ_t weights[k, t] · targets[t]``.

    base, base_normals (V, 3) float64; targets, normal_targets (K, V, 3) float32 deltas, or
    None when ``moved`` holds them; weights (F, K) float32 in [0, 1] (the animation's keys
    at the frame times); names one per target; max_error from the stored values; notes for
    the user; moved: the vertices each target moves (position or normal delta not zero) with
    their deltas, packed (:class:`MovedRows`), or None. :func:`encode_morph` gives ``moved``
    only: a frame's target moves a few limbs, and its (V, 3) rows would be mostly zeros.

    Examples
    --------
    >>> c = Character(vertices=np.eye(3), faces=np.array([[0, 1, 2]]))
    >>> e = encode_morph(c, c.vertices[None] + 1.0, c.normals[None])
    >>> e.names, e.targets, e.moved.positions[0].tolist()
    (('frame0',), None, [1.0, 1.0, 1.0])
    """

    base: np.ndarray
    base_normals: np.ndarray
    targets: np.ndarray | None
    normal_targets: np.ndarray | None
    weights: np.ndarray
    names: tuple[str, ...]
    max_error: float
    notes: tuple[str, ...] = field(default=())
    moved: MovedRows | None = None


@dataclass(frozen=True)
class MovedRows:
    """The rows each morph target moves, with their deltas, packed target after target.

    Target k's are ``rows[starts[k]:starts[k + 1]]`` (ascending vertex indices) and the same
    slices of ``positions`` and ``normals`` (N, 3) float32: what a sparse accessor stores, in
    place, so an export slices them instead of gathering the rows out of the (K, V, 3) targets.

    Examples
    --------
    >>> c = Character(vertices=np.eye(3), faces=np.array([[0, 1, 2]]))
    >>> pos = np.stack([c.vertices, c.vertices + [0.0, 0.0, 0.5] * np.eye(3)[:, :1]])
    >>> m = encode_morph(c, pos, np.stack([c.normals] * 2)).moved
    >>> m.starts.tolist(), m.rows.tolist(), m.positions[:, 2].tolist()
    ([0, 0, 1], [0], [0.5])
    """

    starts: np.ndarray
    rows: np.ndarray
    positions: np.ndarray
    normals: np.ndarray

    def values(self, k: int) -> tuple[np.ndarray, np.ndarray]:
        """Target k's position and normal deltas (R_k, 3) at its rows (views, no copy).

        Examples
        --------
        >>> m = MovedRows(np.array([0, 1]), np.array([2]), np.ones((1, 3), np.float32), np.zeros((1, 3), np.float32))
        >>> m.values(0)[0].tolist()
        [[1.0, 1.0, 1.0]]
        """
        a, b = self.starts[k], self.starts[k + 1]
        return self.positions[a:b], self.normals[a:b]

    def dense(self, k: int, n_vertices: int) -> tuple[np.ndarray, np.ndarray]:
        """Target k's position and normal deltas (V, 3) float32, zero on the rows it does not move.

        Examples
        --------
        >>> m = MovedRows(np.array([0, 1]), np.array([2]), np.ones((1, 3), np.float32), np.zeros((1, 3), np.float32))
        >>> m.dense(0, 3)[0][:, 0].tolist()
        [0.0, 0.0, 1.0]
        """
        rows = self.rows[self.starts[k] : self.starts[k + 1]]
        out = np.zeros((n_vertices, 3), np.float32), np.zeros((n_vertices, 3), np.float32)
        for d, v in zip(out, self.values(k), strict=True):
            d[rows] = v
        return out


@dataclass(frozen=True)
class SkinEncoding:
    """Joints animated by rotation/translation keys and a 4-influence skin.

    joints (V, 4) int and weights (V, 4) float64 (rows sum to one): the influences;
    rest_quaternions (J, 4) / rest_translations (J, 3) float64: the joints' rest nodes;
    quaternions (F, J, 4) / translations (F, J, 3) float32: the keys (unit quaternions,
    consecutive keys in the same hemisphere); names one per joint; max_error from the stored
    values; notes for the user.

    Examples
    --------
    >>> c = Character(vertices=np.eye(3), faces=np.array([[0, 1, 2]]))
    >>> q = np.array([[[0.0, 0, 0, 1]], [[0.0, 0, 0, -1]]])  # the same rotation, flipped sign
    >>> e = encode_skin(c, np.stack([c.vertices] * 2), skin_frames(((q, np.zeros((2, 1, 3))), np.ones((3, 1))), 2, 3))
    >>> e.quaternions[:, 0, 3].tolist()  # kept on one hemisphere
    [1.0, 1.0]
    """

    joints: np.ndarray
    weights: np.ndarray
    rest_quaternions: np.ndarray
    rest_translations: np.ndarray
    quaternions: np.ndarray
    translations: np.ndarray
    names: tuple[str, ...]
    max_error: float
    notes: tuple[str, ...] = field(default=())


def as_float32(a: ArrayLike) -> np.ndarray:
    """``a`` as a C-contiguous float32 array (the stored glTF precision)."""
    return np.ascontiguousarray(a, dtype=np.float32)


def motion_matrices(quaternions: np.ndarray, translations: np.ndarray) -> np.ndarray:
    """4×4 matrices (..., 4, 4) of rotations by quaternions (..., 4) xyzw, then translations (..., 3).

    Examples
    --------
    >>> motion_matrices(np.array([0.0, 0.0, 0.0, 1.0]), np.array([1.0, 2.0, 3.0]))[:3, 3].tolist()
    [1.0, 2.0, 3.0]
    """
    q = np.asarray(quaternions, dtype=np.float64)
    r = Rotation.from_quat(q.reshape(-1, 4)).as_matrix().reshape(*q.shape[:-1], 3, 3)
    return rigid_matrix(r, translations)


def all_finite(a: np.ndarray) -> bool:
    """Whether every value of the float array ``a`` is finite, read in one pass without a temporary.

    A NaN or an infinity makes the sum NaN or infinite, so a finite sum proves them all
    finite; only a sum that overflows (values near the float limit) needs the per-value test.
    The frames of a bake are hundreds of megabytes: ``np.isfinite(a).all()`` makes a boolean
    array as long as them first.

    Examples
    --------
    >>> all_finite(np.array([1.0, 2.0])), all_finite(np.array([1.0, np.nan])), all_finite(np.array([1e308, 1e308]))
    (True, False, True)
    """
    with np.errstate(over="ignore", invalid="ignore"):  # an overflow or inf − inf is an answer here
        total = np.sum(a)
    return bool(np.isfinite(total)) or bool(np.all(np.isfinite(a)))


def check_frames(
    c: Character, times: Any, positions: Any, path: str | os.PathLike | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """Frame times (F,) and positions (F, V, 3) as float64, or ExportError naming what is wrong.

    Times must be ≥ 0 and strictly increasing also after rounding to float32 (how they are
    stored).

    Examples
    --------
    >>> c = Character(vertices=np.eye(3), faces=np.array([[0, 1, 2]]))
    >>> t, pos = check_frames(c, [0.0, 0.5], np.stack([np.eye(3)] * 2))
    >>> t.tolist(), pos.shape
    ([0.0, 0.5], (2, 3, 3))
    """
    t = np.asarray(times, dtype=np.float64)
    pos = np.asarray(positions, dtype=np.float64)
    if t.ndim != 1 or len(t) == 0:
        raise ExportError(f"times must be a non-empty 1-D array, got shape {t.shape}", path)
    if pos.shape != (len(t), c.n_vertices, 3):
        raise ExportError(f"positions must have shape ({len(t)}, {c.n_vertices}, 3), got {pos.shape}", path)
    if not np.all(np.isfinite(t)) or not all_finite(pos):
        raise ExportError("times and positions must be finite", path)
    t32 = as_float32(t)
    if t32[0] < 0 or np.any(np.diff(t32) <= 0):
        raise ExportError("times must be ≥ 0 and strictly increasing (also after rounding to float32)", path)
    return t, pos


def _morph_error(base: np.ndarray, d32: np.ndarray, w32: np.ndarray, pos: np.ndarray, *, one_hot: bool) -> float:
    """Largest vertex distance between the exact frames and what a viewer shows.

    At frame k a viewer shows base + Σ_t w_kt · delta_t from the stored float32 values
    (one-hot weights: base + delta_k).
    """
    b32 = as_float32(base).astype(np.float64)
    err = 0.0
    for k in range(len(pos)):
        if one_hot:
            shown = b32 + d32[k]
        else:
            shown = b32 + np.einsum("t,tvi->vi", w32[k].astype(np.float64), d32, dtype=np.float64)
        shown -= pos[k]
        np.square(shown, out=shown)
        err = max(err, float(np.sqrt((shown @ np.ones(3)).max())))
    return err


def encode_morph(c: Character, positions: np.ndarray, normals: np.ndarray) -> MorphEncoding:
    """One morph target per frame (POSITION and NORMAL deltas from the rest pose), one-hot weights.

    Parameters
    ----------
    c : Character
        The rest pose the deltas are taken from.
    positions, normals : (F, V, 3) float64 ndarray
        The exact frames (checked by :func:`check_frames`).

    Returns
    -------
    MorphEncoding

    Examples
    --------
    >>> c = Character(vertices=np.eye(3), faces=np.array([[0, 1, 2]]))
    >>> pos = np.stack([c.vertices, c.vertices + 0.5])
    >>> e = encode_morph(c, pos, np.stack([c.normals] * 2))
    >>> e.moved.starts.tolist(), e.weights.tolist(), e.max_error
    ([0, 0, 3], [[1.0, 0.0], [0.0, 1.0]], 0.0)
    """
    rest_normals = c.normals
    if rest_normals is None:  # Character's validation always fills normals in
        raise ExportError("the character has no normals")
    pos = np.ascontiguousarray(positions, dtype=np.float64)
    nrm = np.ascontiguousarray(normals, dtype=np.float64)
    rest = np.ascontiguousarray(c.vertices, dtype=np.float64)
    rest_n = np.ascontiguousarray(rest_normals, dtype=np.float64)
    # The arrays are numpy's, filled by the kernel: numpy asks the kernel for huge pages on
    # large arrays, which a compiled kernel's own allocations do not get (their first touch
    # then costs several times the pass itself). The packed rows get room for every vertex of
    # every frame, of which only the moved ones are written: the rest is never touched, so it
    # takes no memory (and the pass reads each frame once).
    F, V = pos.shape[:2]
    counts = np.empty(F, np.int64)
    rows, dp, dn = np.empty(F * V, np.int64), np.empty((F * V, 3), np.float32), np.empty((F * V, 3), np.float32)
    err = _morph_deltas(pos, nrm, rest, rest_n, counts, rows, dp, dn)
    starts = np.zeros(F + 1, dtype=np.int64)
    np.cumsum(counts, out=starts[1:])
    n = int(starts[-1])
    packed = MovedRows(starts, rows[:n], dp[:n], dn[:n])
    w32 = np.eye(len(pos), dtype=np.float32)
    names = tuple(f"frame{k}" for k in range(len(pos)))
    return MorphEncoding(c.vertices, rest_normals, None, None, w32, names, float(err), moved=packed)


@kernel
def _morph_deltas(
    pos: np.ndarray,
    nrm: np.ndarray,
    rest: np.ndarray,
    rest_n: np.ndarray,
    counts: np.ndarray,
    rows: np.ndarray,
    dp: np.ndarray,
    dn: np.ndarray,
) -> float:
    # One pass over the frames: the vertices each frame moves (a position or normal delta not
    # zero once rounded from float64 into the stored float32), packed frame after frame with
    # their deltas (rows, dp, dn; counts (F,) per frame: MovedRows), and the largest distance
    # between the exact frame and what a viewer shows from the stored values (rest and delta
    # in float32), returned.
    F, V = pos.shape[0], pos.shape[1]
    r32 = rest.astype(np.float32).astype(np.float64)
    worst = 0.0
    t = 0
    for k in range(F):
        first = t
        for v in range(V):
            e2 = 0.0
            hit = False
            for i in range(3):
                x = np.float32(pos[k, v, i] - rest[v, i])
                y = np.float32(nrm[k, v, i] - rest_n[v, i])
                dp[t, i] = x
                dn[t, i] = y
                hit = hit or x != 0.0 or y != 0.0
                s = r32[v, i] + np.float64(x) - pos[k, v, i]
                e2 += s * s
            if hit:  # keep the row written at t (else the next vertex overwrites it)
                rows[t] = v
                t += 1
            worst = max(worst, e2)
        counts[k] = t - first
    return np.sqrt(worst)


def encode_pca(
    c: Character, positions: np.ndarray, normals: np.ndarray, *, tolerance: float = 1e-4, max_targets: int = 8
) -> MorphEncoding:
    """K morph targets from a truncated SVD of the frames' displacements, weights in [0, 1].

    Parameters
    ----------
    c : Character
        The rest pose.
    positions, normals : (F, V, 3) float64 ndarray
        The exact frames.
    tolerance : float
        Allowed max vertex error relative to the bounding-box diagonal; K is the smallest
        meeting it (half of it, leaving the rest for float32 rounding).
    max_targets : int
        The largest K (8 is what every conformant viewer morphs at once).

    Returns
    -------
    MorphEncoding

    Raises
    ------
    ExportError
        When ``max_targets`` targets cannot meet the bound (naming how many would).

    Examples
    --------
    >>> c = Character(vertices=np.eye(3), faces=np.array([[0, 1, 2]]))
    >>> pos = c.vertices + np.linspace(0, 1, 5)[:, None, None] * [0.0, 0.0, 1.0]  # one direction
    >>> e = encode_pca(c, pos, np.stack([c.normals] * 5))
    >>> len(e.targets), e.max_error < 1e-6
    (1, True)
    """
    base, base_n, dpos, dnrm, weights, notes = _pca(c, positions, normals, tolerance, max_targets)
    d32, w32 = as_float32(dpos), as_float32(np.clip(weights, 0.0, 1.0))
    err = _morph_error(base, d32, w32, positions, one_hot=False)
    V = c.n_vertices
    moved = np.count_nonzero(np.any(positions != c.vertices, axis=2), axis=1)
    notes += size_note("pca", target_bytes(np.full(len(d32), V), V), target_bytes(moved, V))
    return MorphEncoding(
        base, base_n, d32, as_float32(dnrm), w32, tuple(f"pc{k}" for k in range(len(dpos))), err, tuple(notes)
    )


def target_bytes(rows: np.ndarray, n_vertices: int) -> int:
    """Bytes of morph targets moving ``rows[k]`` vertices each (POSITION + NORMAL float32).

    A target is stored sparse (4 index bytes + 24 value bytes a moved vertex) when that is
    smaller than dense (24 bytes a vertex); this is what an export compares encodings by.

    Examples
    --------
    >>> target_bytes(np.array([10, 1000]), 1000)
    24280
    """
    r = np.asarray(rows, dtype=np.int64)
    return int(np.minimum(28 * r, 24 * n_vertices).sum())


@dataclass(frozen=True)
class Compressed:
    """Displacements D (F, V, 3) ≈ offset + Σ_k weights[:, k] · targets[k], weights in [0, 1].

    ``offset`` (V, 3) is what every frame shares (the mean and the weights' lower ends folded
    in), ``targets`` (K, V, 3), ``weights`` (F, K); ``max_error`` the largest vertex distance
    of the residual before float32 rounding.

    Examples
    --------
    >>> d = np.linspace(0, 1, 4)[:, None, None] * np.ones((4, 2, 3))
    >>> c = compress_displacements(d, 1e-6, 8)
    >>> c.targets.shape, c.weights[:, 0].round(6).tolist(), c.max_error < 1e-12
    ((1, 2, 3), [0.0, 0.333333, 0.666667, 1.0], True)
    """

    offset: np.ndarray
    targets: np.ndarray
    weights: np.ndarray
    max_error: float


def compress_displacements(
    D: np.ndarray, bound: float, max_targets: int, *, what: str = "pca", unit: float = 0.0, extra: int = 0
) -> Compressed:
    """K targets from a truncated SVD of displacements (F, V, 3), K the smallest meeting ``bound``.

    The SVD comes from the F×F Gram matrix of the centred displacements (F ≪ 3V): its
    eigenvectors U give the frame-space singular vectors, and the kept error is measured
    on the actual residual (I − U_K U_Kᵀ) D, so the Gram matrix's squared conditioning only
    affects which K is picked, never the reported error. Half of ``bound`` is left for the
    float32 rounding of the stored values. With c_fk = lo_k + (hi_k − lo_k) w_fk the offsets
    Σ lo_k B_k fold into ``offset`` and the targets become (hi_k − lo_k) B_k.

    The residual is never formed for the whole mesh: a vertex's residual energy over all
    frames (its total energy less what the first K components capture) bounds its largest
    error from above, so only the vertices whose bound exceeds the largest error found so
    far are evaluated exactly (see :func:`_residual_max`).

    Parameters
    ----------
    D : (F, V, 3) float64 ndarray
        The displacements (overwritten: centred in place).
    bound : float
        Allowed max vertex error (scene units).
    max_targets : int
        The largest K allowed.
    what, unit : str, float
        The encoding and the length ``bound`` is relative to (the bounding-box diagonal),
        for the error message.
    extra : int
        Targets the caller stores besides these (a shared offset): they count against
        ``max_targets`` and in the message.

    Returns
    -------
    Compressed

    Raises
    ------
    ExportError
        When ``max_targets`` targets cannot meet ``bound``: one line naming the bound and
        the number of targets that would.

    Examples
    --------
    >>> rng = np.random.default_rng(0)
    >>> d = rng.normal(size=(6, 5, 3))
    >>> compress_displacements(d.copy(), 1e-9, 6).targets.shape[0] <= 6
    True
    >>> try:
    ...     compress_displacements(d.copy(), 1e-9, 2)
    ... except ExportError as e:
    ...     print(str(e).split(";")[0])
    pca: the bound 1e-09 needs 5 targets (2 reach 1.96)
    """
    if max_targets < 1 + extra:
        raise ExportError(f"max_targets must be ≥ {1 + extra}, got {max_targets}")
    limit = max_targets - extra
    F, V = D.shape[:2]
    D = D.reshape(F, 3 * V)
    mean = D.mean(axis=0)
    D -= mean
    # D Dᵀ by a symmetric rank-k update (BLAS syrk): several times faster than a general
    # product here, and only the upper triangle is needed.
    lam, U = np.linalg.eigh(dsyrk(1.0, D.T, trans=1), UPLO="U")
    lam, U = np.clip(lam[::-1], 0.0, None), np.ascontiguousarray(U[:, ::-1])  # BLAS needs positive strides
    # The residual energy Σ_{k>K} λ_k bounds the max vertex error from below by its RMS over
    # the F·V vertices, so K below that is hopeless; from there on, measure the residual.
    tail = np.concatenate([np.cumsum(lam[::-1])[::-1], [0.0]])
    half = 0.5 * bound
    K = next((k for k in range(F + 1) if np.sqrt(tail[k] / (F * V)) <= half), F)
    search = _Residuals(D, U)
    capped = None
    # The smallest K meeting half the budget (the other half stays for float32 rounding).
    # A failing K is usually told by the first few vertices evaluated, so the scan is cheap
    # until the K that passes, which is measured over every vertex that could exceed it.
    while K < F:
        if limit == K:  # past the limit, keep counting only to say how many would do
            capped = search.max_error(K)
            if capped <= half:
                break
        elif search.max_error(K, stop_above=half) <= half:
            break
        K += 1
    if limit < K:
        if capped is None:  # the energy bound alone put K past the limit
            capped = search.max_error(limit)
        rel = (lambda x: f"{x / unit:.3g} of the diagonal") if unit > 0 else (lambda x: f"{x:.3g}")
        raise ExportError(
            f"{what}: the bound {rel(bound)} needs {K + extra} targets ({max_targets} reach {rel(capped)}); "
            "raise max_targets (--max-targets) or the bound (--max-error)"
        )
    err = search.max_error(K) if capped is None else capped
    K = max(K, 1)
    C = search.basis(K)  # (3V, K): the unnormalized basis S_k v_k
    coef = U[:, :K]  # frame coefficients: D ≈ coef @ C.T
    lo, hi = coef.min(axis=0), coef.max(axis=0)
    span = np.where(hi - lo > 0, hi - lo, 1.0)
    B = C.T.reshape(K, V, 3)
    offset = mean.reshape(V, 3) + np.tensordot(lo, B, axes=(0, 0))
    return Compressed(offset, span[:, None, None] * B, (coef - lo) / span, float(err))


class _Residuals:
    """Largest vertex errors of the truncations D ≈ U_K U_Kᵀ D of centred displacements D (F, 3V).

    With C = Dᵀ U (the components' vertex parts, computed a block of columns at a time as
    K grows) and U orthonormal, a vertex's residual energy over all frames is its energy
    in D less Σ_{k<K} |C_vk|², an upper bound of its largest error at any one frame. A
    query first evaluates the residual exactly (D − U_K C_Kᵀ at their rows) at the worst
    vertices of the previous query, which usually tells a failing K at once, then at the
    vertices in decreasing order of their bound, until the bound of the next one is below
    the largest error found; when most vertices are left, at all of them in one product.
    """

    BLOCK = 16  # components computed per pass over D
    SUSPECTS = 256  # worst vertices of a query, evaluated first by the next

    def __init__(self, D: np.ndarray, U: np.ndarray) -> None:
        self.D, self.U = D, U
        n = D.shape[1]
        self.V = n // 3
        self.energy = _row_sums(np.einsum("fi,fi->i", D, D))  # no F×3V temporary
        # what rounding may hide in "energy less captured" (a relative 1e-16 per term)
        self.slack = 1e-12 * self.energy + 1e-300
        self.C = np.empty((n, 0))
        self.captured = [np.zeros(self.V)]  # captured[K]: Σ_{k<K} |C_vk|² per vertex
        self.suspects = np.zeros(0, dtype=np.int64)
        self.known: dict[int, float] = {}  # exact results by K

    def basis(self, K: int) -> np.ndarray:
        """C_K = Dᵀ U_K (3V, K)."""
        have = self.C.shape[1]
        if have < K:
            stop = min(K + self.BLOCK, self.U.shape[1])  # the next queries' columns too: one pass over D
            new = self.D.T @ self.U[:, have:stop]
            self.C = np.concatenate([self.C, new], axis=1) if have else new
            parts = _row_sums(new.T * new.T)  # (k, V): |C_vk|²
            self.captured += list(self.captured[-1] + np.cumsum(parts, axis=0))
        return self.C[:, :K]

    def _exact(self, K: int, rows: np.ndarray | None) -> np.ndarray:
        """Each vertex's (of ``rows``, or all) largest error over the frames."""
        C, UK = self.basis(K), np.ascontiguousarray(self.U[:, :K])
        if rows is not None:
            cols = (3 * rows[:, None] + np.arange(3)).ravel()
            R = self.D[:, cols] - UK @ C[cols].T  # (F, 3·rows): the residual there
            np.square(R, out=R)
            return np.sqrt(_row_sums(R).max(axis=0))
        # every vertex: a block of columns at a time, which stays in cache (3× faster than whole)
        out = np.empty(self.V)
        step = 3 * 2048
        R = np.empty((len(UK), step))
        for a in range(0, 3 * self.V, step):
            b = min(a + step, 3 * self.V)
            r = R[:, : b - a]
            np.matmul(UK, C[a:b].T, out=r)
            np.subtract(self.D[:, a:b], r, out=r)
            np.square(r, out=r)
            out[a // 3 : b // 3] = _row_sums(r).max(axis=0)
        return np.sqrt(out)

    def max_error(self, K: int, stop_above: float = np.inf) -> float:
        """The largest vertex error of the rank-K truncation, or a value > ``stop_above`` once one is found."""
        if K in self.known:
            return self.known[K]
        seen_rows, seen_err = [self.suspects], [self._exact(K, self.suspects)]
        best = float(seen_err[0].max(initial=0.0))
        if best <= stop_above:
            upper = np.sqrt(np.maximum(self.energy - self.captured[K], 0.0) + self.slack)
            order = np.argsort(-upper)
            i, chunk = 0, 64
            while i < self.V and upper[order[i]] > best and best <= stop_above:
                if i and 3 * np.count_nonzero(upper[order[i:]] > best) > self.V:  # most are left: all at once
                    seen_rows, seen_err = [np.arange(self.V)], [self._exact(K, None)]
                    best = max(best, float(seen_err[0].max()))
                    break
                rows = order[i : i + chunk]
                rows = rows[upper[rows] > best]
                seen_rows.append(rows)
                seen_err.append(self._exact(K, rows))
                best = max(best, float(seen_err[-1].max(initial=0.0)))
                i += chunk
                chunk *= 2
        rows, err = np.concatenate(seen_rows), np.concatenate(seen_err)
        top = np.argsort(-err)[: self.SUSPECTS]
        self.suspects = np.unique(rows[top])
        if best <= stop_above:  # measured over every vertex that could exceed it: exact
            self.known[K] = best
        return best


def _row_sums(a: np.ndarray) -> np.ndarray:
    """Sums of consecutive triples along the last axis: (..., 3n) → (..., n)."""
    return a[..., 0::3] + a[..., 1::3] + a[..., 2::3]


def size_note(what: str, packed: int, exact: int) -> list[str]:
    """The note a compressed encoding owes when its targets take more bytes than exact ones would.

    Examples
    --------
    >>> size_note("pca", 3_000_000, 1_000_000)[0].split(";")[0]
    'pca: its targets take 3 MB, more than one exact target per frame (morph) would take (1 MB)'
    >>> size_note("pca", 1, 2)
    []
    """
    if packed <= exact:
        return []
    return [
        f"{what}: its targets take {packed / 1e6:.3g} MB, more than one exact target per frame (morph) "
        f"would take ({exact / 1e6:.3g} MB); morph is smaller and exact"
    ]


def _pca(c: Character, pos: np.ndarray, nrm: np.ndarray, tolerance: float, max_targets: int) -> tuple:
    """Base mesh, K targets and [0, 1] weights from a truncated SVD of the displacements.

    The shared offset folds into the base mesh (:func:`compress_displacements`).
    """
    F, V = pos.shape[:2]
    diag = c.diagonal or 1.0
    comp = compress_displacements(pos - c.vertices, tolerance * diag, max_targets, unit=diag)
    W, K = comp.weights, len(comp.targets)
    base = c.vertices + comp.offset
    # Normals share the weights; fit base normals and normal targets by least squares
    # (one small pseudo-inverse of the F×(K+1) design matrix, then one product).
    X = np.concatenate([np.ones((F, 1)), W], axis=1)
    fit = np.linalg.pinv(X) @ nrm.reshape(F, 3 * V)
    base_n = fit[0].reshape(V, 3)
    nt = fit[1:].reshape(K, V, 3)
    return base, base_n, comp.targets, nt, W, []


def skin_frames(skin: Any, F: int, V: int, path: str | os.PathLike | None = None) -> SkinFrames:
    """A checked :class:`SkinFrames` from any accepted form of ``export_animation``'s ``skin``.

    ``skin`` is a SkinFrames, ``(Motor (F, J), weights (V, J))``, ``(Motor, weights, rest
    Motor (J,))`` or ``((quaternions (F, J, 4) xyzw, translations (F, J, 3)), weights)``.
    Raises ExportError for wrong shapes, non-finite values or negative weights.

    Examples
    --------
    >>> q, t = np.tile([0.0, 0, 0, 1], (2, 3, 1)), np.zeros((2, 3, 3))
    >>> skin_frames(((q, t), np.ones((4, 3))), 2, 4).names
    ('motor0', 'motor1', 'motor2')
    """
    if isinstance(skin, tuple) and len(skin) == 2 and isinstance(skin[0], tuple):
        (q, t), weights = skin  # ((quaternions xyzw, translations), weights)
        skin = SkinFrames(q, t, weights)
    if isinstance(skin, tuple) and len(skin) in (2, 3):
        motors, weights = skin[0], skin[1]
        rest = skin[2] if len(skin) == 3 else None
        try:
            skin = SkinFrames.from_motors(motors, weights, rest)
        except AttributeError:
            raise ExportError("skin=(motors, weights): motors must be a rigkit.Motor of shape (F, J)", path) from None
    if not isinstance(skin, SkinFrames):
        raise ExportError("skin must be a SkinFrames or (Motor, weights)", path)
    q = np.asarray(skin.quaternions, dtype=np.float64)
    tr = np.asarray(skin.translations, dtype=np.float64)
    w = np.asarray(skin.weights, dtype=np.float64)
    if q.ndim != 3 or q.shape[0] != F or q.shape[2] != 4:
        raise ExportError(f"skin quaternions must have shape ({F}, J, 4), got {q.shape}", path)
    J = q.shape[1]
    if tr.shape != (F, J, 3):
        raise ExportError(f"skin translations must have shape ({F}, {J}, 3), got {tr.shape}", path)
    if w.shape != (V, J):
        raise ExportError(f"skin weights must have shape ({V}, {J}), got {w.shape}", path)
    if not (np.all(np.isfinite(q)) and np.all(np.isfinite(tr)) and np.all(np.isfinite(w))):
        raise ExportError("skin motors and weights must be finite", path)
    if np.any(w < -1e-12):
        v = int(np.argwhere(w < -1e-12)[0][0])
        raise ExportError(
            f"skin weights are negative (vertex {v}: {w[v].min():.3g}); a glTF skin needs "
            "non-negative weights (the quadratic Lagrange basis cannot be exported as a skin)",
            path,
        )
    if np.any(w.sum(axis=1) <= 0):
        raise ExportError("every vertex needs a positive skin weight", path)
    rq = (
        np.tile([0.0, 0.0, 0.0, 1.0], (J, 1))
        if skin.rest_quaternions is None
        else np.asarray(skin.rest_quaternions, dtype=np.float64)
    )
    rt = np.zeros((J, 3)) if skin.rest_translations is None else np.asarray(skin.rest_translations, np.float64)
    if rq.shape != (J, 4) or rt.shape != (J, 3):
        raise ExportError(f"skin rest motions must have shapes ({J}, 4) and ({J}, 3)", path)
    names = skin.names or tuple(f"motor{j}" for j in range(J))
    if len(names) != J:
        raise ExportError(f"skin names has {len(names)} entries for {J} joints", path)
    return SkinFrames(q, tr, np.clip(w, 0.0, None), rq, rt, tuple(names))


def encode_skin(c: Character, positions: np.ndarray, s: SkinFrames) -> SkinEncoding:
    """Joint keys and a 4-influence skin for checked skin frames (see :func:`skin_frames`).

    Parameters
    ----------
    c : Character
        The rest pose (the skin's bind pose).
    positions : (F, V, 3) float64 ndarray
        The exact frames the error is measured against.
    s : SkinFrames
        Checked motions and weights.

    Returns
    -------
    SkinEncoding
        With a note when truncating to :data:`MAX_INFLUENCES` dropped weight.

    Examples
    --------
    >>> c = Character(vertices=np.eye(3), faces=np.array([[0, 1, 2]]))
    >>> q, t = np.tile([0.0, 0, 0, 1], (2, 1, 1)), np.array([[[0.0, 0, 0]], [[0.0, 0, 1]]])
    >>> e = encode_skin(c, c.vertices + t, skin_frames(((q, t), np.ones((3, 1))), 2, 3))
    >>> e.joints.shape, e.max_error
    ((3, 4), 0.0)
    """
    if s.rest_quaternions is None or s.rest_translations is None or s.names is None:
        raise ExportError("encode_skin needs checked skin frames (see skin_frames): rest motions and names are missing")
    F, J = s.quaternions.shape[:2]
    idx = np.tile(np.arange(J), (c.n_vertices, 1))
    joints, weights = compact_influences(idx, s.weights, MAX_INFLUENCES)
    dropped = float((1.0 - np.take_along_axis(s.weights / s.weights.sum(1, keepdims=True), joints, 1).sum(1)).max())
    # Keys (rest first) on one hemisphere per joint: q and −q are the same rotation, and
    # keeping consecutive keys' dot product ≥ 0 lets even component-wise interpolation
    # (some importers) take the short way. A flip at key f carries over to all later keys.
    q = np.concatenate([s.rest_quaternions[None], s.quaternions])
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    flips = np.einsum("fji,fji->fj", q[1:], q[:-1]) < 0
    q[1:] *= np.cumprod(np.where(flips, -1.0, 1.0), axis=0)[..., None]
    rest_q, q32, t32 = q[0], as_float32(q[1:]), as_float32(s.translations)
    # Error of what a viewer shows at each frame time (stored float32 motions, quantized weights).
    wq = quantize_weights(weights, np.uint16).astype(np.float64) / 65535.0
    v32 = as_float32(c.vertices).astype(np.float64)
    inv_rest = np.linalg.inv(motion_matrices(rest_q.astype(np.float32).astype(np.float64), s.rest_translations))
    mats = motion_matrices(q32.astype(np.float64), t32.astype(np.float64)) @ inv_rest
    err = 0.0
    for f in range(F):
        shown = skin_points(mats[f], joints, wq, v32)
        err = max(err, float(np.sqrt(((shown - positions[f]) ** 2).sum(axis=1)).max()))
    notes = []
    if dropped > 1e-9:
        notes.append(
            f"skin: truncating to {MAX_INFLUENCES} influences dropped up to {dropped:.3g} of a vertex's weight"
        )
    return SkinEncoding(joints, weights, rest_q, s.rest_translations, q32, t32, s.names, err, tuple(notes))
