"""The embedded default character's rig."""

from __future__ import annotations

from typing import Any

import numpy as np

from ik.frames import axis_angle
from rigkit.cache import scope
from rigkit.creature import default_character
from rigkit.rig.limbs import limb_pole
from rigkit.rig.rig import Rig
from rigkit.rig.spec import ChainSpec, RigSpec, TrackSpec

#: the default rig's chains: (name, root, tip, keys, cone in degrees)
DEFAULT_CHAINS = (
    ("tail", "tail_00", "tail_11", 5, 30.0),
    ("neck", "neck", "head", 3, 30.0),
    ("front_leg_L", "front_leg_L_upper", "front_leg_L_foot", 4, 80.0),
    ("front_leg_R", "front_leg_R_upper", "front_leg_R_foot", 4, 80.0),
    ("hind_leg_L", "hind_leg_L_upper", "hind_leg_L_foot", 4, 80.0),
    ("hind_leg_R", "hind_leg_R_upper", "hind_leg_R_foot", 4, 80.0),
)


def default_rig(detail: float = 1.0, *, cache: bool | None = None, **changes: Any) -> Rig:
    """The rig on the embedded default character: its tail, neck and four legs.

    The tail follows :func:`rigkit.rig.scripted.scripted_track`, the head looks up and to each side, the left
    front leg lifts and steps forward; the other legs hold their rest targets.
    ``changes`` are :meth:`RigSpec.with_` settings applied to every chain (``keys``,
    ``deformer`` …) or to the rig (``fps`` …).

    The character's arrays and the chains' harmonic fields are the same on every start, so
    they are kept in the user's disk cache (:mod:`rigkit.cache`: keyed by their inputs and
    rigkit's code, verified on load) and loaded at the next start instead of recomputed.

    Parameters
    ----------
    detail : float, optional
        The default character's mesh detail (see :func:`rigkit.creature.default_character`).
    cache : bool, optional
        False: compute everything and write nothing to the disk cache; None (default): use
        it unless ``RIGKIT_CACHE=0`` is set.
    **changes
        :meth:`RigSpec.with_` settings for every chain or for the rig.

    Returns
    -------
    Rig
        The default character's rig.

    Examples
    --------
    >>> rig = default_rig(detail=0.25, keys=3)
    >>> rig.chain_names
    ('tail', 'neck', 'front_leg_L', 'front_leg_R', 'hind_leg_L', 'hind_leg_R')
    >>> {b.n_keys for b in rig.bindings}
    {3}
    """
    with scope(enabled=cache):
        return _build(detail, changes)


def _build(detail: float, changes: dict[str, Any]) -> Rig:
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
            track = _look_track(sk.rest_positions[ids[-1]] - sk.rest_positions[ids[0]])
        # as `rigkit init` rigs a character: the head turns with the neck, a foot stays flat,
        # a knee bends toward a pole (the way the rest pose bends it), which also fixes its
        # swivel, so that the take's last frame is its first
        extra: dict[str, Any] = {"end_site": False} if name == "neck" else {}
        if "leg" in name:
            pole, _ = limb_pole(sk.rest_positions[ids], L, np.array([0.0, 0.0, 1.0]))  # it faces +Z
            extra = {"orientation": "hold", "pole": tuple(float(x) for x in pole)}
        chains.append(ChainSpec(name=name, root=root, tip=tip, keys=keys, cone=cone, track=track, **extra))
    spec = RigSpec(chains=tuple(chains))
    if changes:
        spec = spec.with_(**changes)
    rig = Rig(character, spec)
    return rig


#: the default head's look: (time s, pitch up °, yaw to the character's left °) keys
LOOK = ((0.0, 0.0, 0.0), (0.8, 11.0, 0.0), (1.8, 3.0, 14.0), (3.0, 3.0, -14.0), (4.0, 0.0, 0.0))


def _look_track(bone: np.ndarray) -> TrackSpec:
    """The neck's track: its one bone turned through :data:`LOOK`, swung about its root.

    A one-bone chain's tip can only reach the sphere its length spans about the root: the
    keys are the bone turned, and ``"swing"`` interpolation keeps the targets between them on
    that sphere (a cubic through them would cut across it, out of the head's reach).
    """
    keys = np.radians(np.asarray(LOOK)[:, 1:])
    # +Y is up and the salamander faces +Z: pitching up turns about −X, yawing left about +Y
    turn = axis_angle([0.0, 1.0, 0.0], keys[:, 1]) @ axis_angle([-1.0, 0.0, 0.0], keys[:, 0])
    offsets = turn @ bone - bone
    times = tuple(float(k[0]) for k in LOOK)
    return TrackSpec(times, tuple(map(tuple, offsets.tolist())), "swing")


__all__ = ["DEFAULT_CHAINS", "default_rig"]
