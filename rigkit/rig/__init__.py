"""The rig: IK targets → FABRIK → key-motor fit → mesh deformer, per chain, on one character.

- :class:`Rig` (:mod:`rigkit.rig.rig`): builds the chains' bindings and poses frames;
  :class:`Pose` / :class:`ChainPose` are its results.
- :mod:`rigkit.rig.binding`: one chain bound to the character (joints, vertices, field, fit).
- :func:`bake` and :func:`export` (:mod:`rigkit.rig.bake`): tracks → :class:`Frames` → glTF.
- :class:`RigSpec` / :class:`ChainSpec` (:mod:`rigkit.rig.spec`): rig files; :class:`Track`;
  :class:`TwistSpec` (:mod:`rigkit.rig.twist`): a chain's twist about its tangent.
- :func:`default_rig` (:mod:`rigkit.rig.default`): the embedded character's rig.
"""

from rigkit.rig.bake import Frames, bake, export
from rigkit.rig.binding import ChainBinding, ChainDeformer
from rigkit.rig.default import default_rig
from rigkit.rig.rig import ChainPose, Pose, Rig
from rigkit.rig.rotation_track import RotationTrack
from rigkit.rig.scripted import default_tracks, scripted_track
from rigkit.rig.spec import ChainSpec, RigSpec, StretchSpec, TrackSpec, max_keys
from rigkit.rig.track import Track
from rigkit.rig.twist import TwistSpec

__all__ = [
    "ChainBinding",
    "ChainDeformer",
    "ChainPose",
    "ChainSpec",
    "Frames",
    "Pose",
    "Rig",
    "RigSpec",
    "RotationTrack",
    "StretchSpec",
    "Track",
    "TrackSpec",
    "TwistSpec",
    "bake",
    "default_rig",
    "default_tracks",
    "export",
    "max_keys",
    "scripted_track",
]
