"""Target tracks: IK-target keyframes with interpolation, sampled into frame times."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from rigkit.algebra.interpolate import natural_cubic
from rigkit.errors import InputError

INTERPOLATIONS = ("linear", "step", "cubic", "swing")


@dataclass(frozen=True)
class Track:
    """Keyframes of an IK target: ``times`` (T,) strictly increasing seconds, ``targets`` (T, 3).

    ``interpolation`` is ``"linear"``, ``"step"`` (hold each key until the next),
    ``"cubic"`` (a C² natural cubic spline through the keys; smooth motion, may overshoot), or
    ``"swing"``: arcs about ``center`` (a chain's root). A swing interpolates each key's
    direction from the center and its distance separately (natural cubics, linear for two
    keys) and puts the target at that distance along the normalized direction, so keys at one
    distance keep every target on the sphere a rigid bone's tip can reach, where a cubic
    through them would cut across it. Outside the key range the first or last key is held.

    Examples
    --------
    >>> track = Track([0.0, 1.0, 2.0], [[0, 0, 0], [1, 0, 0], [1, 1, 0]])
    >>> track.duration, track.interpolation
    (2.0, 'linear')
    >>> track.at(0.5).tolist()
    [0.5, 0.0, 0.0]
    >>> Track([0.0, 1.0], [[0, 0, 0], [1, 0, 0]], "step").at([0.5, 1.5]).tolist()
    [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0]]
    >>> arc = Track([0.0, 1.0], [[1, 0, 0], [0, 1, 0]], "swing", center=[0, 0, 0])
    >>> arc.at(0.5).round(6).tolist(), float(np.linalg.norm(arc.at(0.25)))
    ([0.707107, 0.707107, 0.0], 1.0)
    """

    times: np.ndarray
    targets: np.ndarray
    interpolation: str = "linear"
    center: np.ndarray | None = None  #: (3,) the point a ``"swing"`` turns about

    def __post_init__(self) -> None:
        t = np.asarray(self.times, dtype=np.float64).reshape(-1)
        p = np.asarray(self.targets, dtype=np.float64)
        if p.ndim != 2 or p.shape[1] != 3:
            raise InputError(f"track targets must have shape (T, 3), got {p.shape}")
        if len(t) != len(p) or len(t) == 0:
            raise InputError(f"track needs one time per target (got {len(t)} times, {len(p)} targets)")
        if not (np.isfinite(t).all() and np.isfinite(p).all()):
            raise InputError("track times and targets must be finite")
        if len(t) > 1 and np.any(np.diff(t) <= 0):
            i = int(np.argmax(np.diff(t) <= 0))
            raise InputError(f"track times must be strictly increasing (times[{i + 1}] = {t[i + 1]} after {t[i]})")
        if self.interpolation not in INTERPOLATIONS:
            raise InputError(f"track interpolation must be one of {INTERPOLATIONS}, got {self.interpolation!r}")
        t.setflags(write=False)
        p = p.copy()
        p.setflags(write=False)
        object.__setattr__(self, "times", t)
        object.__setattr__(self, "targets", p)
        if self.interpolation == "swing":
            object.__setattr__(self, "center", self._swing_center(self.center))
        elif self.center is not None:
            raise InputError(f"a track center is for interpolation 'swing', not {self.interpolation!r}")

    def _swing_center(self, center: ArrayLike | None) -> np.ndarray:
        """The checked center of a swing: every key away from it, no two keys turned apart."""
        if center is None:
            raise InputError("track interpolation 'swing' needs a center (the chain's root)")
        c = np.array(center, dtype=np.float64)  # a copy: it is frozen below, the caller's is not
        if c.shape != (3,) or not np.isfinite(c).all():
            raise InputError(f"track center must be a finite point (3,), got {np.asarray(center).tolist()}")
        r = np.linalg.norm(self.targets - c, axis=1)
        if r.min() <= 1e-9 * max(float(r.max()), 1.0):
            k = int(np.argmin(r))
            raise InputError(f"swing track key {k} (at {self.times[k]} s) is at its center: it has no direction")
        # the interpolated direction is normalized: it must stay clear of zero, which keys about
        # half a turn apart would cross (then the swing would flip through the center)
        c.setflags(write=False)
        object.__setattr__(self, "center", c)
        fine = np.linspace(self.times[0], self.times[-1], 64 * len(self.times))
        length = np.linalg.norm(self._interpolate(fine, (self.targets - c) / r[:, None]), axis=1)
        if length.min() < 0.05:
            at = float(fine[int(np.argmin(length))])
            raise InputError(f"swing track turns nearly half a turn between keys near {at:.3g} s: add a key between")
        return c

    @property
    def duration(self) -> float:
        """Time of the last key (the track starts at time 0 or at its first key).

        Examples
        --------
        >>> track = Track([0.0, 1.0, 2.0], [[0, 0, 0], [1, 0, 0], [1, 1, 0]])
        >>> track.duration
        2.0
        """
        return float(self.times[-1])

    def at(self, time: ArrayLike) -> np.ndarray:
        """Target(s) at ``time`` (scalar or (F,)) → (3,) or (F, 3).

        Parameters
        ----------
        time : float or array_like
            Time(s) in seconds, scalar or (F,).

        Returns
        -------
        numpy.ndarray
            The target (3,) or targets (F, 3).

        Examples
        --------
        >>> track = Track([0.0, 1.0, 2.0], [[0, 0, 0], [1, 0, 0], [1, 1, 0]])
        >>> track.at(1.5).tolist()
        [1.0, 0.5, 0.0]
        >>> track.at([-1.0, 0.5, 9.0]).round(2).tolist()  # held outside the keys
        [[0.0, 0.0, 0.0], [0.5, 0.0, 0.0], [1.0, 1.0, 0.0]]
        """
        tq = np.asarray(time, dtype=np.float64)
        flat = np.clip(tq.reshape(-1), self.times[0], self.times[-1])
        if len(self.times) == 1:
            out = np.repeat(self.targets, len(flat), axis=0)
        elif self.interpolation == "step":
            idx = np.searchsorted(self.times, flat, side="right") - 1
            out = self.targets[np.clip(idx, 0, len(self.times) - 1)]
        elif self.interpolation == "swing":
            assert self.center is not None  # __post_init__ checked it
            arm = self.targets - self.center
            r = np.linalg.norm(arm, axis=1)
            u = self._interpolate(flat, arm / r[:, None])
            out = self.center + u * (self._interpolate(flat, r[:, None]) / np.linalg.norm(u, axis=1, keepdims=True))
        else:
            out = self._interpolate(flat, self.targets)
        return out.reshape((*tq.shape, 3))

    def _interpolate(self, t: np.ndarray, values: np.ndarray) -> np.ndarray:
        """(F, k) ``values`` (T, k) at the keys, interpolated at ``t``: natural cubic or linear."""
        if self.interpolation in ("cubic", "swing") and len(self.times) > 2:
            return natural_cubic(self.times, values, t)  # scipy's CubicSpline(bc_type="natural")
        return np.stack([np.interp(t, self.times, values[:, k]) for k in range(values.shape[1])], axis=1)

    def frame_times(self, fps: float, duration: float | None = None) -> np.ndarray:
        """Frame times 0, 1/fps, … covering ``duration`` (default: the track's), last frame included.

        Parameters
        ----------
        fps : float
            Frames per second.
        duration : float, optional
            Length in seconds (default: :attr:`duration`).

        Returns
        -------
        numpy.ndarray
            (F,) frame times in seconds.

        Examples
        --------
        >>> track = Track([0.0, 1.0, 2.0], [[0, 0, 0], [1, 0, 0], [1, 1, 0]])
        >>> track.frame_times(2).tolist()
        [0.0, 0.5, 1.0, 1.5, 2.0]
        >>> track.frame_times(4, duration=0.5).tolist()
        [0.0, 0.25, 0.5]
        """
        if not (np.isfinite(fps) and fps > 0):
            raise InputError(f"fps must be positive, got {fps}")
        duration = self.duration if duration is None else float(duration)
        if not (np.isfinite(duration) and duration >= 0):
            raise InputError(f"duration must be non-negative, got {duration}")
        n = int(np.floor(duration * fps + 1e-9)) + 1
        return np.arange(n) / float(fps)
