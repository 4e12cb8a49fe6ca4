"""Many independent unconstrained FABRIK problems in one call, vectorized over the batch.

``solve_batch(positions, targets)`` solves B chains of the same joint count at once:
``positions`` (B, n+1, 3) define each chain (its bone lengths and root) and are its
starting pose; ``targets`` (B, 3). The passes are those of :mod:`ik.fabrik` (Aristidou
& Lasenby 2011), with every arithmetic step applied to all still-unconverged chains
together: the sequential loop runs over the n joints, never over the B chains. Chains
stop individually when within tolerance or when their error stops decreasing; a target
beyond reach gives the straight chain; a straight chain whose target lies on its own line
is tilted first, as in :meth:`ik.Chain.solve`. Joint limits are not supported here —
use :class:`ik.Chain` for constrained chains; :meth:`ik.Chain.joint_motors` accepts the
batched positions this returns.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from ik.checks import as_points, bone_lengths, count, positive
from ik.fabrik import CLOSE_GATE, UNSTICK_TILT
from rigkit.errors import IKError


@dataclass(frozen=True)
class BatchResult:
    """Solved poses of :func:`solve_batch`.

    Attributes
    ----------
    positions : (B, n+1, 3) ndarray
        Posed joints of every chain.
    error : (B,) ndarray
        End-effector distances to the targets.
    iterations : (B,) ndarray
        FABRIK iterations run per chain.
    reached : (B,) ndarray of bool
        ``error <= tolerance``.

    Examples
    --------
    >>> r = solve_batch(np.zeros((2, 3, 3)) + [[0.0, 0, 0], [0, 1, 0], [0, 2, 0]], [[1.0, 1, 0], [0, 1, 1]])
    >>> r.positions.shape, r.reached.tolist()
    ((2, 3, 3), [True, True])
    """

    positions: np.ndarray
    error: np.ndarray
    iterations: np.ndarray
    reached: np.ndarray


def _norm(v: np.ndarray) -> np.ndarray:
    return np.sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2])


def _passes(
    p: np.ndarray, lengths: np.ndarray, root: np.ndarray, target: np.ndarray, rest_dirs: np.ndarray, fixed_root: bool
) -> None:
    """One backward and one forward pass on component-major arrays, in place.

    ``p`` (n+1, 3, B), ``lengths`` (n, B), ``root``/``target`` (3, B), ``rest_dirs`` (n, 3, B).
    """
    n = len(lengths)
    q = target
    p[n] = q
    for i in range(n - 1, -1, -1):
        diff = p[i] - q
        d = _norm(diff)
        zero = d == 0.0
        if zero.any():  # joint on top of its child: fall back to the chain's own bone direction
            diff[:, zero] = -rest_dirs[i][:, zero]
            d[zero] = 1.0
        q = q + diff * (lengths[i] / d)
        p[i] = q
    q = root if fixed_root else p[0].copy()
    p[0] = q
    for i in range(n):
        diff = p[i + 1] - q
        d = _norm(diff)
        zero = d == 0.0
        if zero.any():
            diff[:, zero] = rest_dirs[i][:, zero]
            d[zero] = 1.0
        q = q + diff * (lengths[i] / d)
        p[i + 1] = q


def _close_last_two(p: np.ndarray, lengths: np.ndarray, target: np.ndarray, which: np.ndarray) -> None:
    """:func:`ik.fabrik.close_last_two` on the chains flagged in ``which`` (in place)."""
    n = len(lengths)
    a, q, t = p[n - 2][:, which], p[n - 1][:, which], target[:, which]
    la, lb = lengths[n - 2][which], lengths[n - 1][which]
    u = t - a
    dist = _norm(u)
    ok = (np.abs(la - lb) < dist) & (dist < la + lb)
    u = u / np.where(dist > 0, dist, 1.0)
    x = (la * la - lb * lb + dist * dist) / (2.0 * np.where(dist > 0, dist, 1.0))
    h = np.sqrt(np.maximum(la * la - x * x, 0.0))
    w = q - a
    w = w - (w * u).sum(0) * u
    wn = _norm(w)
    ok &= wn > 1e-12 * la
    idx = np.flatnonzero(which)[ok]
    r = h[ok] / wn[ok]
    p[n - 1][:, idx] = a[:, ok] + x[ok] * u[:, ok] + r * w[:, ok]
    p[n][:, idx] = t[:, ok]


def _perpendicular(a: np.ndarray) -> np.ndarray:
    """Unit vectors (3, B) perpendicular to unit ``a``: the least aligned axis, made perpendicular."""
    e = np.eye(3)[np.argmin(np.abs(a), axis=0)].T
    w = e - (e * a).sum(0) * a
    return w / _norm(w)


def _unstick(
    p: np.ndarray, lengths: np.ndarray, total: np.ndarray, root: np.ndarray, target: np.ndarray, skip: np.ndarray
) -> None:
    """Tilt straight chains whose target lies on their own line, except those flagged in ``skip``.

    The batched form of :class:`ik.Chain`'s tilt (the same tent of bones, turned by ``UNSTICK_TILT``).
    """
    n = len(lengths)
    if n < 2:
        return
    axis = target - root
    dist = _norm(axis)
    end = p[n] - root
    first = p[1] - p[0]
    a = np.where(dist > 1e-12 * total, axis, np.where(_norm(end) > 1e-12 * total, end, first))
    a = a / _norm(a)
    rel = p - root
    off = rel - (rel * a).sum(1, keepdims=True) * a
    stuck = ~skip & (dist < total) & (np.abs(off).max(axis=(0, 1)) <= 1e-9 * total)
    if not stuck.any():
        return
    a, w = a[:, stuck], _perpendicular(a[:, stuck])
    along = np.sign((np.diff(p[:, :, stuck], axis=0) * a).sum(1))  # (n, S)
    along[along == 0] = 1.0
    side = np.where(np.arange(n) < n // 2, 1.0, -1.0)[:, None]
    dirs = np.cos(UNSTICK_TILT) * along[:, None, :] * a + (np.sin(UNSTICK_TILT) * side)[:, None, :] * w
    steps = lengths[:, None, stuck] * dirs
    p[1:, :, stuck] = root[:, stuck] + np.cumsum(steps, axis=0)


def solve_batch(
    positions: ArrayLike,
    targets: ArrayLike,
    *,
    tolerance: float | None = None,
    max_iterations: int = 100,
    fixed_root: bool = True,
) -> BatchResult:
    """Solve B independent unconstrained chains at once, vectorized over the batch.

    Parameters
    ----------
    positions : (B, n+1, 3) array_like
        Each chain's joints: they define its bone lengths and root and are its starting pose.
    targets : (B, 3) array_like
        One end-effector target per chain.
    tolerance : float, optional
        Absolute end-effector distance counted as reached; default 1e-6 × each chain's length.
    max_iterations : int, optional
        FABRIK iterations at most.
    fixed_root : bool, optional
        Pin each root at ``positions[:, 0]`` (default).

    Returns
    -------
    BatchResult
        Poses, errors, iteration counts. A zero-length bone or a non-finite value raises
        :class:`rigkit.IKError`.

    Examples
    --------
    >>> rest = np.array([[0.0, 0, 0], [0, 1, 0], [0, 2, 0], [0, 3, 0]])
    >>> targets = np.random.default_rng(0).uniform(-1.5, 1.5, size=(100, 3))
    >>> r = solve_batch(np.broadcast_to(rest, (100, 4, 3)), targets)
    >>> bool(r.reached.all()), np.allclose(np.linalg.norm(np.diff(r.positions, axis=1), axis=2), 1.0)
    (True, True)
    """
    pos = as_points(positions, "positions", (-1, -1, 3))
    tgt = as_points(targets, "targets", (len(pos), 3))
    if pos.shape[1] < 2:
        raise IKError(f"positions: chains need at least 2 joints, got {pos.shape[1]}")
    lengths3 = bone_lengths(pos, "positions")  # (B, n)
    iters = count(max_iterations, "max_iterations")
    total = lengths3.sum(axis=1)
    tol = total * 1e-6 if tolerance is None else np.full(len(pos), positive(tolerance, "tolerance"))

    p = np.ascontiguousarray(pos.transpose(1, 2, 0))  # (n+1, 3, B)
    lengths = np.ascontiguousarray(lengths3.T)  # (n, B)
    rest_dirs = np.diff(p, axis=0) / lengths[:, None, :]
    root = p[0].copy()
    target = np.ascontiguousarray(tgt.T)
    n = len(lengths)

    iterations = np.zeros(len(pos), dtype=np.int64)
    dist = _norm(target - root)
    far = np.zeros(len(pos), dtype=bool)
    if fixed_root:
        far = dist >= total - tol  # beyond reach, or straight is within tolerance
        if far.any():
            d = target[:, far] - root[:, far]
            d = np.where(dist[far] > 0, d / np.where(dist[far] > 0, dist[far], 1.0), rest_dirs[0][:, far])
            p[1:, :, far] = root[:, far] + np.cumsum(lengths[:, far], axis=0)[:, None, :] * d
        _unstick(p, lengths, total, root, target, far)
    err = _norm(p[n] - target)
    active = np.flatnonzero((err > tol) & ~far)
    for _ in range(iters):
        if active.size == 0:
            break
        sub = p[:, :, active]
        _passes(sub, lengths[:, active], root[:, active], target[:, active], rest_dirs[:, :, active], fixed_root)
        new = _norm(sub[n] - target[:, active])
        if n >= 2:
            near = (new > tol[active]) & (
                new <= CLOSE_GATE * np.minimum(lengths[n - 2, active], lengths[n - 1, active])
            )
            if near.any():
                _close_last_two(sub, lengths[:, active], target[:, active], near)
                new = _norm(sub[n] - target[:, active])
        p[:, :, active] = sub
        iterations[active] += 1
        keep = (new > tol[active]) & (new < err[active])
        err[active] = new
        active = active[keep]
    out = np.ascontiguousarray(p.transpose(2, 0, 1))
    return BatchResult(out, err, iterations, err <= tol)
