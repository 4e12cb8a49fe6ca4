"""The embedded default character's rig, and scripted tracks for chains that have none."""

from __future__ import annotations

from typing import Any

import numpy as np

from rigkit.creature import default_character
from rigkit.rig.binding import ChainBinding
from rigkit.rig.rig import Rig
from rigkit.rig.spec import ChainSpec, RigSpec, TrackSpec
from rigkit.rig.track import Track

#: the default rig's chains: (name, root, tip, keys, cone in degrees)
DEFAULT_CHAINS = (
    ("tail", "tail_00", "tail_11", 5, 30.0),
    ("neck", "neck", "head", 3, 30.0),
    ("front_leg_L", "front_leg_L_upper", "front_leg_L_foot", 4, 80.0),
    ("front_leg_R", "front_leg_R_upper", "front_leg_R_foot", 4, 80.0),
    ("hind_leg_L", "hind_leg_L_upper", "hind_leg_L_foot", 4, 80.0),
    ("hind_leg_R", "hind_leg_R_upper", "hind_leg_R_foot", 4, 80.0),
)

#: the scripted track's keys: offsets in units of the chain's length, along the chain back
#: toward its root, up, and to the side
_SCRIPT_TIMES = np.array([0.0, 0.8, 1.6, 2.4, 3.2, 4.0])
_SCRIPT_KEYS = np.array([
    [0.0, 0.0, 0.0],
    [-0.30, 0.45, 0.15],
    [-0.25, 0.25, 0.55],
    [-0.20, 0.35, -0.55],
    [-0.45, 0.55, 0.0],
    [0.0, 0.0, 0.0],
])


def scripted_track(binding: ChainBinding, scale: float = 1.0) -> Track:
    """A 4-second track for a chain's effector: curl up, sweep to each side, settle back.

    Offsets are in units of the chain's length (times ``scale``), in the chain's own frame,
    so the track suits any limb; every key stays inside 85% of the chain's reach.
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


def default_tracks(rig: Rig) -> dict[str, Track]:
    """Each chain's track: the rig file's when it has one, else :func:`scripted_track`."""
    out = {}
    for b in rig.bindings:
        t = b.spec.track
        out[b.name] = t.track(b.rest_effector, f"chain {b.name!r} track") if t is not None else scripted_track(b)
    return out


def default_track(rig: Rig) -> Track:
    """The scripted track of the rig's first chain."""
    return scripted_track(rig.bindings[0])


def default_rig(detail: float = 1.0, **changes: Any) -> Rig:
    """The rig on the embedded default character: its tail, neck and four legs.

    The tail follows :func:`scripted_track`, the head looks up and to each side, the left
    front leg lifts and steps forward; the other legs hold their rest targets.
    ``changes`` are :meth:`RigSpec.with_` settings applied to every chain (``keys``,
    ``deformer`` …) or to the rig (``fps`` …).
    """
    character = default_character(detail)
    sk = character.skeleton
    assert sk is not None
    chains = []
    for name, root, tip, keys, cone in DEFAULT_CHAINS:
        ids = sk.chain(root, tip)
        L = float(np.linalg.norm(np.diff(sk.rest_positions[ids], axis=0), axis=1).sum())
        track = None  # the tail: the scripted track
        if name.endswith("_R") or name == "hind_leg_L":
            track = TrackSpec((0.0,), ((0.0, 0.0, 0.0),), "linear")
        elif name == "front_leg_L":  # lift the foot, reach forward (+Z: the salamander faces +Z), set it down
            lift = ((0.0, 0.0, 0.0), (0.05 * L, 0.25 * L, 0.15 * L), (0.0, 0.12 * L, 0.3 * L), (0.0, 0.0, 0.0))
            track = TrackSpec((0.0, 1.2, 2.4, 4.0), lift, "cubic")
        elif name == "neck":  # look up, to the left, to the right, back
            look = ((0.0, 0.0, 0.0), (0.0, 0.3 * L, -0.05 * L), (0.3 * L, 0.1 * L, -0.05 * L),
                    (-0.3 * L, 0.1 * L, -0.05 * L), (0.0, 0.0, 0.0))
            track = TrackSpec((0.0, 0.8, 1.8, 3.0, 4.0), look, "cubic")
        chains.append(ChainSpec(name=name, root=root, tip=tip, keys=keys, cone=cone, track=track))
    spec = RigSpec(chains=tuple(chains))
    if changes:
        spec = spec.with_(**changes)
    rig = Rig(character, spec)
    return rig


__all__ = ["DEFAULT_CHAINS", "default_rig", "default_track", "default_tracks", "scripted_track"]
