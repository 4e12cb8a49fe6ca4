"""glTF 2.0 characters in, baked animation out.

- :func:`load_character`: a ``.glb``/``.gltf`` file → :class:`rigkit.model.Character`
  (world-space rest pose, skin).
- :func:`save_character`: a Character → a rest-pose ``.glb``/``.gltf`` (skinned when it
  has a skeleton).
- :func:`export_animation`: baked frames → ``morph``, ``pca`` or ``skin`` encoded animation.

The data model itself (Character, Material, Skeleton, PrimitiveRange) lives in
:mod:`rigkit.model`; it is re-exported here for the code that reads it as glTF's.
"""

from __future__ import annotations

from rigkit.gltf.export import ExportReport, export_animation, save_character
from rigkit.gltf.load import DEFAULT_LIMITS, Limits, load_character
from rigkit.model import Character, Material, PrimitiveRange, Skeleton

__all__ = [
    "DEFAULT_LIMITS",
    "Character",
    "ExportReport",
    "Limits",
    "Material",
    "PrimitiveRange",
    "Skeleton",
    "export_animation",
    "load_character",
    "save_character",
]
