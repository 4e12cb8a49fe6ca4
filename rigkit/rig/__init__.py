"""The rig: IK targets → FABRIK → key-motor fit → mesh deformer, on one character.

:class:`Rig` is the public entry point; :class:`RigSpec` (:mod:`rigkit.rig.spec`) is a
rig file's content and :class:`Track` (:mod:`rigkit.rig.track`) a target's keyframes.
"""

from rigkit.rig.rig import Frames, Pose, Rig, default_rig, default_track
from rigkit.rig.spec import RigSpec
from rigkit.rig.track import Track

__all__ = ["Frames", "Pose", "Rig", "RigSpec", "Track", "default_rig", "default_track"]
