"""Small 3×3 matrices in bulk: inverses by the adjugate, in compiled loops.

A vertex's blended skin matrix per frame, a triangle's frame: many 3×3 inverses at once,
where a batched LAPACK call costs more in its setup than in its arithmetic.
"""

from __future__ import annotations

import numpy as np

from rigkit.jit import kernel

__all__ = ["inverse3", "inverse3_into"]


def inverse3(a: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Inverses of (N, 3, 3) matrices by the adjugate, and their determinants.

    Many small matrices at once (a vertex's blended skin matrix per frame): one compiled
    pass, far faster than a batched LAPACK call. A singular matrix gives a determinant of 0
    and an inverse of zeros (the caller decides).

    Examples
    --------
    >>> inv, det = inverse3(np.diag([2.0, 4.0, 0.5])[None])
    >>> np.diag(inv[0]).tolist(), det.tolist()
    ([0.5, 0.25, 2.0], [4.0])
    """
    return _inverse3(np.ascontiguousarray(a, dtype=np.float64).reshape(-1, 3, 3))


@kernel
def inverse3_into(x: np.ndarray, inv: np.ndarray) -> float:
    """The inverse of ``x[:3, :3]`` into ``inv`` (left as it was when singular); returns the determinant.

    A kernel, for compiled loops that invert one small matrix at a time.

    Examples
    --------
    >>> inv = np.zeros((3, 3))
    >>> float(inverse3_into(np.diag([2.0, 4.0, 0.5]), inv)), np.diag(inv).tolist()
    (4.0, [0.5, 0.25, 2.0])
    """
    c00 = x[1, 1] * x[2, 2] - x[1, 2] * x[2, 1]
    c01 = x[1, 2] * x[2, 0] - x[1, 0] * x[2, 2]
    c02 = x[1, 0] * x[2, 1] - x[1, 1] * x[2, 0]
    d = x[0, 0] * c00 + x[0, 1] * c01 + x[0, 2] * c02
    if d == 0.0:
        return d
    inv[0, 0] = c00 / d
    inv[1, 0] = c01 / d
    inv[2, 0] = c02 / d
    inv[0, 1] = (x[0, 2] * x[2, 1] - x[0, 1] * x[2, 2]) / d
    inv[1, 1] = (x[0, 0] * x[2, 2] - x[0, 2] * x[2, 0]) / d
    inv[2, 1] = (x[0, 1] * x[2, 0] - x[0, 0] * x[2, 1]) / d
    inv[0, 2] = (x[0, 1] * x[1, 2] - x[0, 2] * x[1, 1]) / d
    inv[1, 2] = (x[0, 2] * x[1, 0] - x[0, 0] * x[1, 2]) / d
    inv[2, 2] = (x[0, 0] * x[1, 1] - x[0, 1] * x[1, 0]) / d
    return d


@kernel
def _inverse3(a: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    n = a.shape[0]
    inv = np.zeros((n, 3, 3))
    det = np.zeros(n)
    for i in range(n):
        det[i] = inverse3_into(a[i], inv[i])
    return inv, det
