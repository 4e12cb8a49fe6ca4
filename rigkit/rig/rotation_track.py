"""Tracks of rotations: a chain's tip orientation over time (``orientation = "track"``).

A rig file gives one rotation per key of the chain's ``[chain.track]``, as unit quaternions
``[x, y, z, w]`` (scalar last: the order of glTF and of
:meth:`scipy.spatial.transform.Rotation.from_quat`), in the same ``space`` as the targets:

- ``space = "offset"``: a turn applied on top of the tip joint's rest world rotation
  (``[0, 0, 0, 1]`` holds the rest orientation), R(t) = Q(t) R_rest;
- ``space = "world"``: the tip joint's world rotation itself, R(t) = Q(t).

Between keys the rotation is interpolated by slerp (constant angular speed along the
shortest arc, :class:`scipy.spatial.transform.Slerp`), or held with ``interpolation = "step"``;
outside the keys the first or last is held, as for targets.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike

from rigkit import lazy
from rigkit.errors import InputError

if TYPE_CHECKING:
    from scipy.spatial.transform import Rotation, Slerp
else:  # imported at first use: a start-up from the cache calls none of it (rigkit.lazy)
    Rotation = lazy.attribute("scipy.spatial.transform", "Rotation")
    Slerp = lazy.attribute("scipy.spatial.transform", "Slerp")


@dataclass(frozen=True, eq=False)
class RotationTrack:
    """Keyframes of a world rotation: ``times`` (T,) strictly increasing, ``rotations`` (T,).

    ``interpolation`` ``"step"`` holds each key until the next; any other value slerps. The
    world rotation at time t is ``rotations(t) · rest`` (``rest`` (3, 3), default the
    identity): offset keys turn a joint's rest rotation, kept as the exact matrix it is (a
    glTF file's rest rotations are float32, not quite orthonormal).

    Examples
    --------
    >>> from scipy.spatial.transform import Rotation
    >>> track = RotationTrack([0.0, 1.0], Rotation.from_euler("z", [[0.0], [90.0]], degrees=True))
    >>> round(float(track.at(0.5).as_euler("xyz", degrees=True)[2]), 6)
    45.0
    >>> track.matrices([0.0, 2.0]).shape
    (2, 3, 3)
    """

    times: np.ndarray
    rotations: Rotation
    interpolation: str = "linear"
    rest: np.ndarray | None = None

    def __post_init__(self) -> None:
        t = np.asarray(self.times, dtype=np.float64).reshape(-1)
        r = self.rotations
        if not isinstance(r, Rotation) or r.single:
            raise InputError("rotation track rotations must be a scipy Rotation of several (or one) rotations")
        if len(t) != len(r) or len(t) == 0:
            raise InputError(f"rotation track needs one time per rotation (got {len(t)} times, {len(r)} rotations)")
        if not np.isfinite(t).all():
            raise InputError("rotation track times must be finite")
        if len(t) > 1 and np.any(np.diff(t) <= 0):
            i = int(np.argmax(np.diff(t) <= 0))
            raise InputError(f"rotation track times must be strictly increasing (times[{i + 1}] = {t[i + 1]})")
        t.setflags(write=False)
        object.__setattr__(self, "times", t)
        if self.rest is not None:
            m = np.array(self.rest, dtype=np.float64)
            if m.shape != (3, 3) or not np.isfinite(m).all():
                raise InputError(f"rotation track rest must be a finite (3, 3) matrix, got shape {m.shape}")
            m.setflags(write=False)
            object.__setattr__(self, "rest", m)

    @classmethod
    def from_keys(
        cls,
        times: ArrayLike,
        quaternions: ArrayLike,
        *,
        space: str = "offset",
        rest: ArrayLike | None = None,
        interpolation: str = "linear",
    ) -> RotationTrack:
        """The world rotation track of rig-file keys (see the module docstring).

        Parameters
        ----------
        times : array_like
            (T,) key times in seconds.
        quaternions : array_like
            (T, 4) ``[x, y, z, w]`` keys (normalized here; a zero one is an error).
        space : str, optional
            ``"offset"`` (turns on top of ``rest``) or ``"world"``.
        rest : array_like, optional
            (3, 3) the tip joint's rest world rotation (``"offset"``; default the identity).
        interpolation : str, optional
            ``"step"`` holds each key; anything else slerps.

        Returns
        -------
        RotationTrack
            World rotations.

        Examples
        --------
        >>> import numpy as np
        >>> t = RotationTrack.from_keys([0.0, 1.0], [[0, 0, 0, 1], [0, 0, 1, 0]], rest=np.diag([1.0, -1.0, -1.0]))
        >>> t.matrices(0.0).round(12).tolist()   # offset space: the first key holds the rest rotation
        [[1.0, 0.0, 0.0], [0.0, -1.0, 0.0], [0.0, 0.0, -1.0]]
        """
        q = np.asarray(quaternions, dtype=np.float64)
        if q.ndim != 2 or q.shape[1] != 4:
            raise InputError(f"rotations must be [x, y, z, w] quaternions, shape (T, 4), got {q.shape}")
        norm = np.linalg.norm(q, axis=1)
        if not np.isfinite(q).all() or np.any(norm < 1e-12):
            i = int(np.argmax(~np.isfinite(norm) | (norm < 1e-12)))
            raise InputError(f"rotations[{i}] = {q[i].tolist()} is not a rotation (zero or not finite)")
        r = Rotation.from_quat(q / norm[:, None])
        if space not in ("offset", "world"):
            raise InputError(f"rotation track space must be 'offset' or 'world', got {space!r}")
        base = None if space == "world" or rest is None else np.asarray(rest, dtype=np.float64)
        return cls(np.asarray(times, dtype=np.float64), r, interpolation, base)

    def at(self, time: ArrayLike) -> Rotation:
        """The keys' rotation(s) at ``time`` (scalar or (F,)), before ``rest``.

        Parameters
        ----------
        time : float or array_like
            Time(s) in seconds.

        Returns
        -------
        scipy.spatial.transform.Rotation
            One rotation, or (F,) rotations.

        Examples
        --------
        >>> from scipy.spatial.transform import Rotation
        >>> track = RotationTrack([0.0, 1.0], Rotation.from_euler("x", [[0.0], [60.0]], degrees=True), "step")
        >>> round(float(track.at(0.9).magnitude()), 12), round(float(track.at(5.0).as_euler("xyz", degrees=True)[0]), 6)
        (0.0, 60.0)
        """
        tq = np.asarray(time, dtype=np.float64)
        flat = np.clip(tq.reshape(-1), self.times[0], self.times[-1])
        if len(self.times) == 1:
            out = self.rotations[np.zeros(len(flat), dtype=np.int64)]
        elif self.interpolation == "step":
            idx = np.clip(np.searchsorted(self.times, flat, side="right") - 1, 0, len(self.times) - 1)
            out = self.rotations[idx]
        else:
            out = Slerp(self.times, self.rotations)(flat)
            # Slerp rounds at the keys; a key time gives its key exactly
            exact = np.searchsorted(self.times, flat)
            hit = (exact < len(self.times)) & (self.times[np.minimum(exact, len(self.times) - 1)] == flat)
            if hit.any():
                q = out.as_quat()
                q[hit] = self.rotations[exact[hit]].as_quat()
                out = Rotation.from_quat(q)
        return out[0] if tq.ndim == 0 else out

    def matrices(self, time: ArrayLike) -> np.ndarray:
        """World rotation matrices (3, 3) or (F, 3, 3) at ``time``: ``rotations(t) · rest``.

        Parameters
        ----------
        time : float or array_like
            Time(s) in seconds.

        Returns
        -------
        numpy.ndarray
            The rotations as matrices.

        Examples
        --------
        >>> from scipy.spatial.transform import Rotation
        >>> RotationTrack([0.0], Rotation.identity(1)).matrices(3.0).tolist()
        [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]
        """
        m = self.at(time).as_matrix()
        return m if self.rest is None else m @ self.rest


__all__ = ["RotationTrack"]
