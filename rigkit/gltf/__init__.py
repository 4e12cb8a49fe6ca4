"""glTF 2.0 characters in, baked animation out (pygltflib underneath).

- :class:`Character`, :class:`Material`, :class:`Skeleton`, :class:`PrimitiveRange`: the data model.
- :func:`load_character`: a ``.glb``/``.gltf`` file → Character (world-space rest pose, skin).
- :func:`save_character`: a Character → a rest-pose ``.glb``/``.gltf`` (skinned when it has a skeleton).
- :func:`export_animation`: baked frames → ``morph``, ``pca`` or ``skin`` encoded animation.
"""

from __future__ import annotations

import importlib

from .character import Character, Material, PrimitiveRange, Skeleton

_LAZY = {
    "load_character": "rigkit.gltf.load",
    "save_character": "rigkit.gltf.export",
    "export_animation": "rigkit.gltf.export",
    "ExportReport": "rigkit.gltf.export",
}

__all__ = ["Character", "Material", "PrimitiveRange", "Skeleton", *_LAZY]


def __getattr__(name: str):
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module 'rigkit.gltf' has no attribute {name!r}")
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value
    return value
