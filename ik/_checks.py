"""Input validation shared by the ik modules (errors name the argument at fault)."""

from __future__ import annotations

import numpy as np

from rigkit.errors import IKError


def as_points(x, name: str, shape: tuple) -> np.ndarray:
    """``x`` as a float64 array of ``shape`` (``-1`` entries free), finite, or IKError."""
    try:
        a = np.array(x, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise IKError(f"{name}: not a numeric array ({exc})") from None
    if a.ndim != len(shape) or any(s != -1 and s != t for s, t in zip(shape, a.shape)):
        want = "(" + ", ".join("N" if s == -1 else str(s) for s in shape) + ")"
        raise IKError(f"{name}: expected shape {want}, got {a.shape}")
    if not np.all(np.isfinite(a)):
        bad = np.argwhere(~np.isfinite(a))[0]
        raise IKError(f"{name}: non-finite value {a[tuple(bad)]} at index {tuple(int(i) for i in bad)}")
    return a


def bone_lengths(points: np.ndarray, name: str) -> np.ndarray:
    """Lengths of the bones between consecutive joints (``(..., n+1, 3)``); a bone of zero
    length (relative to the chain's size) is an IKError naming it."""
    lengths = np.linalg.norm(np.diff(points, axis=-2), axis=-1)
    scale = np.max(np.abs(points), axis=(-1, -2), keepdims=False)
    tiny = np.asarray(lengths <= 1e-12 * np.maximum(np.asarray(scale)[..., None], 1e-300))
    if np.any(tiny):
        idx = tuple(int(i) for i in np.argwhere(tiny)[0])
        raise IKError(f"{name}: bone {idx if len(idx) > 1 else idx[0]} has zero length "
                      f"(joints coincide)")
    return lengths


def positive(x, name: str) -> float:
    try:
        v = float(x)
    except (TypeError, ValueError):
        raise IKError(f"{name}: expected a number, got {x!r}") from None
    if not (np.isfinite(v) and v > 0.0):
        raise IKError(f"{name}: must be finite and > 0, got {v}")
    return v


def count(x, name: str) -> int:
    if isinstance(x, bool) or not isinstance(x, (int, np.integer)) or x < 0:
        raise IKError(f"{name}: expected a non-negative integer, got {x!r}")
    return int(x)
