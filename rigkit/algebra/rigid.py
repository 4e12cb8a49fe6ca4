"""Homogeneous 4×4 rigid transforms built from rotation matrices and translations.

The one place rigkit assembles ``[[R, t], [0, 1]]``: motors convert from it
(:meth:`rigkit.algebra.Motor.from_matrix`), and skeletons, frames and cameras are stored
in it.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from rigkit.errors import InputError


def rigid_matrix(rotation: ArrayLike, translation: ArrayLike | None = None) -> np.ndarray:
    """Stack rotations (..., 3, 3) and translations (..., 3) into 4×4 transforms (..., 4, 4).

    Parameters
    ----------
    rotation : (..., 3, 3) array_like
        Rotation matrices (not checked for orthonormality: callers own their frames).
    translation : (..., 3) array_like, optional
        Translations, broadcast against ``rotation``'s leading shape; zero when omitted.

    Returns
    -------
    (..., 4, 4) float64 ndarray
        ``[[R, t], [0, 0, 0, 1]]``, applied to column vectors.

    Examples
    --------
    >>> m = rigid_matrix(np.eye(3), [1.0, 2.0, 3.0])
    >>> m[:3, 3].tolist(), m[3].tolist()
    ([1.0, 2.0, 3.0], [0.0, 0.0, 0.0, 1.0])
    """
    r = np.asarray(rotation, dtype=np.float64)
    if r.shape[-2:] != (3, 3):
        raise InputError(f"rotation must have shape (..., 3, 3), got {r.shape}")
    t = np.zeros(3) if translation is None else np.asarray(translation, dtype=np.float64)
    if t.shape[-1:] != (3,):
        raise InputError(f"translation must have shape (..., 3), got {t.shape}")
    lead = np.broadcast_shapes(r.shape[:-2], t.shape[:-1])
    m = np.zeros((*lead, 4, 4))
    m[..., :3, :3] = r
    m[..., :3, 3] = t
    m[..., 3, 3] = 1.0
    return m


__all__ = ["rigid_matrix"]
