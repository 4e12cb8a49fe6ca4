"""Input validation shared by the ik modules (errors name the argument at fault)."""

from __future__ import annotations

import math
from typing import SupportsFloat

import numpy as np
from numpy.typing import ArrayLike

from rigkit.errors import IKError


def as_points(x: ArrayLike, name: str, shape: tuple[int, ...]) -> np.ndarray:
    """Validate a numeric array argument: float64, the expected shape, finite.

    Parameters
    ----------
    x : array_like
        The argument.
    name : str
        Its name, for the error message.
    shape : tuple of int
        Expected shape; ``-1`` entries are free.

    Returns
    -------
    ndarray
        A float64 copy; otherwise :class:`rigkit.IKError` naming ``name``.

    Examples
    --------
    >>> as_points([[0, 0, 0], [1, 0, 0]], "positions", (-1, 3)).dtype
    dtype('float64')
    """
    if type(x) is np.ndarray and x.dtype == np.float64:
        a = x.copy()  # the per-solve case (a target, a root): a fifth of np.array's cost
    else:
        try:
            a = np.array(x, dtype=np.float64)
        except (TypeError, ValueError) as exc:
            raise IKError(f"{name}: not a numeric array ({exc})") from None
    # the exact-shape comparison first: most arguments (a target, a root) have no free axis
    if a.shape != shape and (
        a.ndim != len(shape) or any(s != -1 and s != t for s, t in zip(shape, a.shape, strict=True))
    ):
        want = "(" + ", ".join("N" if s == -1 else str(s) for s in shape) + ")"
        raise IKError(f"{name}: expected shape {want}, got {a.shape}")
    # a point's few values are checked as Python floats: a tenth of np.isfinite's cost
    finite = all(map(math.isfinite, a.ravel().tolist())) if a.size <= 16 else np.isfinite(a).all()
    if not finite:
        bad = np.argwhere(~np.isfinite(a))[0]
        raise IKError(f"{name}: non-finite value {a[tuple(bad)]} at index {tuple(int(i) for i in bad)}")
    return a


def bone_lengths(points: np.ndarray, name: str) -> np.ndarray:
    """Lengths of the bones between consecutive joints; a zero-length bone is an error.

    Parameters
    ----------
    points : (..., n+1, 3) ndarray
        Joint positions (one chain or a batch).
    name : str
        The argument's name, for the error message.

    Returns
    -------
    (..., n) ndarray
        Bone lengths; a bone of zero length (relative to the chain's size) raises
        :class:`rigkit.IKError` naming it.

    Examples
    --------
    >>> bone_lengths(np.array([[0.0, 0, 0], [3, 4, 0], [3, 4, 1]]), "positions").tolist()
    [5.0, 1.0]
    """
    lengths = np.linalg.norm(np.diff(points, axis=-2), axis=-1)
    scale = np.max(np.abs(points), axis=(-1, -2), keepdims=False)
    tiny = np.asarray(lengths <= 1e-12 * np.maximum(np.asarray(scale)[..., None], 1e-300))
    if np.any(tiny):
        idx = tuple(int(i) for i in np.argwhere(tiny)[0])
        raise IKError(f"{name}: bone {idx if len(idx) > 1 else idx[0]} has zero length (joints coincide)")
    return lengths


def positive(x: SupportsFloat | str, name: str) -> float:
    """Validate a finite positive number.

    Parameters
    ----------
    x : object
        The argument.
    name : str
        Its name, for the error message.

    Returns
    -------
    float
        ``float(x)``; otherwise :class:`rigkit.IKError`.

    Examples
    --------
    >>> positive(1e-3, "tolerance")
    0.001
    """
    try:
        v = float(x)
    except (TypeError, ValueError):
        raise IKError(f"{name}: expected a number, got {x!r}") from None
    if not (math.isfinite(v) and v > 0.0):
        raise IKError(f"{name}: must be finite and > 0, got {v}")
    return v


def count(x: object, name: str) -> int:
    """Validate a non-negative integer (booleans rejected).

    Parameters
    ----------
    x : object
        The argument.
    name : str
        Its name, for the error message.

    Returns
    -------
    int
        ``int(x)``; otherwise :class:`rigkit.IKError`.

    Examples
    --------
    >>> count(np.int64(5), "max_iterations")
    5
    """
    if isinstance(x, bool) or not isinstance(x, (int, np.integer)) or x < 0:
        raise IKError(f"{name}: expected a non-negative integer, got {x!r}")
    return int(x)
