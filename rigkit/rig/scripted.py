"""Target tracks for chains: the rig file's, or a scripted one for chains that have none."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from rigkit.errors import RigError
from rigkit.rig.binding import ChainBinding
from rigkit.rig.spec import ChainSpec
from rigkit.rig.track import Track

#: the scripted track's keys: offsets in units of the chain's length, along the chain back
#: toward its root, up, and to the side
_SCRIPT_TIMES = np.array([0.0, 0.8, 1.6, 2.4, 3.2, 4.0])
_SCRIPT_KEYS = np.array(
    [
        [0.0, 0.0, 0.0],
        [-0.30, 0.45, 0.15],
        [-0.25, 0.25, 0.55],
        [-0.20, 0.35, -0.55],
        [-0.45, 0.55, 0.0],
        [0.0, 0.0, 0.0],
    ]
)


def scripted_track(binding: ChainBinding, scale: float = 1.0) -> Track:
    """A 4-second track for a chain's effector: curl up, sweep to each side, settle back.

    Offsets are in units of the chain's length (times ``scale``), in the chain's own frame,
    so the track suits any limb; every key stays inside 85% of the chain's reach.

    Parameters
    ----------
    binding : ChainBinding
        The chain.
    scale : float, optional
        Scales every key's offset from the rest effector.

    Returns
    -------
    Track
        A cubic track from the rest effector and back to it.

    Examples
    --------
    >>> from rigkit.rig import Rig, RigSpec
    >>> from rigkit.shapes import skinned_tentacle
    >>> rig = Rig(skinned_tentacle(), RigSpec.single(root="t0", tip="t6", keys=4))
    >>> import numpy as np
    >>> track = scripted_track(rig.binding("chain"))
    >>> track.duration, track.interpolation, track.targets.shape
    (4.0, 'cubic', (6, 3))
    >>> reach = np.linalg.norm(track.targets - rig.binding("chain").rest_points[0], axis=1)
    >>> bool(reach.max() <= 2.0)
    True
    """
    joints = binding.rest_points
    L = binding.chain.length
    along = joints[-1] - joints[0]
    along = along / np.linalg.norm(along)
    up = np.array([0.0, 1.0, 0.0])
    up = up - (up @ along) * along
    if np.linalg.norm(up) < 1e-6:
        up = np.array([1.0, 0.0, 0.0]) - along[0] * along
    up /= np.linalg.norm(up)
    side = np.cross(along, up)
    k = _SCRIPT_KEYS * scale
    rest = binding.rest_effector
    targets = rest + L * (k[:, :1] * along + k[:, 1:2] * up + k[:, 2:3] * side)
    rel = targets - joints[0]
    dist = np.linalg.norm(rel, axis=1, keepdims=True)
    targets = joints[0] + rel * np.minimum(1.0, 0.85 * L / np.maximum(dist, 1e-12))
    targets[0] = targets[-1] = rest
    return Track(_SCRIPT_TIMES.copy(), targets, "cubic")


def default_tracks(bindings: Sequence[ChainBinding], chains: Sequence[ChainSpec] | None = None) -> dict[str, Track]:
    """Each chain's track: the rig file's when it has one, else :func:`scripted_track`.

    Parameters
    ----------
    bindings : sequence of ChainBinding
        The chains.
    chains : sequence of ChainSpec, optional
        Read the tracks from these chain specs (one per binding, in order) instead of the
        bindings' own: the takes of another rig file whose chains are bound the same way
        (``rigkit batch`` reuses one built rig for every take of a character).

    Returns
    -------
    dict of str to Track
        Each chain's track, by chain name.

    Examples
    --------
    >>> from rigkit.rig import Rig, RigSpec
    >>> from rigkit.shapes import skinned_tentacle
    >>> rig = Rig(skinned_tentacle(), RigSpec.single(root="t0", tip="t6", keys=4))
    >>> tracks = default_tracks(rig.bindings)
    >>> list(tracks), tracks["chain"].duration
    (['chain'], 4.0)
    """
    if chains is not None and len(chains) != len(bindings):
        raise RigError(f"{len(chains)} chain specs given for {len(bindings)} chains")
    out = {}
    for i, b in enumerate(bindings):
        t = (b.spec if chains is None else chains[i]).track
        where = f"chain {b.name!r} track"
        out[b.name] = t.track(b.rest_effector, where, b.rest_points[0]) if t is not None else scripted_track(b)
    return out


__all__ = ["default_tracks", "scripted_track"]
