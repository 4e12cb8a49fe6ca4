"""Stretch and volume: how far a stretched limb's cross-sections shrink (or a squashed one's swell).

A chain stretched by s along its length (its bones' lengths times s) dilates each
cross-section by a factor c about its centre, chosen by the chain's ``volume`` mode:

- ``"preserve"``: c = 1/√s, so the area scales by 1/s and the volume (length × area) is kept;
- ``"none"``: c = 1, the cross-sections keep their size;
- ``"bulge"``: ``"preserve"`` with c clamped to [1/bulge_max, bulge_max], so a squash does
  not swell, nor a stretch thin, without bound.

The deformers take c as a log (ln c per key, blended like the motors' logs), which is what
:func:`cross_section_log_scale` returns; at s = 1 it is exactly 0 in every mode.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike

from rigkit.errors import InputError

__all__ = ["VOLUMES", "check_stretch", "cross_section_log_scale"]

#: the volume modes, in the order the rig file documents them
VOLUMES = ("preserve", "none", "bulge")


def check_stretch(maximum: float, volume: str, bulge_max: float, where: str = "stretch") -> None:
    """Raise :class:`rigkit.errors.InputError` naming ``where`` unless the stretch settings are valid.

    Parameters
    ----------
    maximum : float
        The most the bones may stretch by, a finite number ≥ 1.
    volume : str
        One of :data:`VOLUMES`.
    bulge_max : float
        The ``"bulge"`` clamp, a finite number ≥ 1.
    where : str, optional
        The field named in the message.

    Examples
    --------
    >>> check_stretch(1.5, "preserve", 2.0)
    >>> check_stretch(0.5, "preserve", 2.0)
    Traceback (most recent call last):
    ...
    rigkit.errors.InputError: stretch.max: expected a number >= 1, got 0.5
    """
    for name, value in (("max", maximum), ("bulge_max", bulge_max)):
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) or value < 1:
            raise InputError(f"{where}.{name}: expected a number >= 1, got {value!r}")
    if volume not in VOLUMES:
        raise InputError(f"{where}.volume: expected one of {', '.join(VOLUMES)}, got {volume!r}")


def cross_section_log_scale(log_stretch: ArrayLike, volume: str = "preserve", bulge_max: float = 2.0) -> np.ndarray:
    """The log of the cross-section scale, ln c, for stretches given as ln s.

    Parameters
    ----------
    log_stretch : array_like
        ln s per sample (0 at rest; negative for a squash).
    volume : {"preserve", "none", "bulge"}, optional
        The volume mode (module docstring).
    bulge_max : float, optional
        The clamp of ``"bulge"``.

    Returns
    -------
    numpy.ndarray
        ln c, of the input's shape.

    Examples
    --------
    >>> float(np.exp(cross_section_log_scale(np.log(4.0))))          # preserve: 1/√4
    0.5
    >>> float(np.exp(cross_section_log_scale(np.log(0.01), "bulge")))  # a squash swells at most ×2
    2.0
    >>> float(cross_section_log_scale(0.7, "none"))
    0.0
    """
    check_stretch(1.0, volume, bulge_max)
    ls = np.asarray(log_stretch, dtype=np.float64)
    if not np.isfinite(ls).all():
        raise InputError("log_stretch: non-finite value (NaN or inf)")
    if volume == "none":
        return np.zeros_like(ls)
    c = -0.5 * ls
    if volume == "bulge":
        lim = math.log(bulge_max)
        c = np.clip(c, -lim, lim)
    return c + 0.0  # no negative zero at rest
