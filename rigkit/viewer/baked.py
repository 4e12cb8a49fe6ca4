"""A glTF file's animation evaluated at a time, as a picture's :class:`Snapshot`.

The clips are read and sampled by :mod:`rigkit.gltf.animation` (validated: a damaged
animation is a one-line error naming the field). The document with the sampled values
written into its nodes *is* the posed scene, which
:func:`rigkit.gltf.load.character_from_document` turns into a world-space mesh (it applies
node transforms, morph weights and skins). So this module only rewrites the nodes in memory
(no file is written) and reuses the loader for everything else.
"""

from __future__ import annotations

import dataclasses
import os

import numpy as np

from rigkit.errors import InputError
from rigkit.gltf.animation import Clip, clip_named, clips
from rigkit.gltf.container import Document, read_document
from rigkit.gltf.load import character_from_document
from rigkit.images import decode_image
from rigkit.model import Character
from rigkit.viewer.offscreen import Snapshot


def posed_json(doc: Document, t: float, animation: int = 0, *, clip: Clip | None = None) -> dict:
    """A copy of the document's JSON with ``animations[animation]`` (or ``clip``) applied at time ``t``."""
    if clip is None:
        all_clips = clips(doc)  # validates the nodes too
        if not all_clips:
            return dict(doc.json)
        clip = clip_named(all_clips, animation, doc.path)
    gl = dict(doc.json)
    gl["nodes"] = [dict(n) for n in doc.items("nodes")]  # only node values change
    for n, values in clip.sample(t).items():
        gl["nodes"][n].update(values)
    return gl


def posed_character(doc: Document, t: float, animation: int = 0) -> Character:
    """The document's character posed by ``animations[animation]`` at time ``t``.

    Its rest pose when it has no animation. The posed JSON is handed to the loader in
    memory, sharing the document's buffers; errors name the document's file.
    """
    if not np.isfinite(t):
        raise InputError(f"--time must be a finite number of seconds, got {t}")
    if not doc.items("animations"):
        return character_from_document(doc)
    return character_from_document(dataclasses.replace(doc, json=posed_json(doc, float(t), animation)))


def character_at(path: str | os.PathLike, t: float = 0.0, animation: int = 0) -> Character:
    """The file's character posed by its animation at time ``t``, as a :class:`rigkit.gltf.Character`.

    Its rest pose when it has no animation.
    """
    if not np.isfinite(t):
        raise InputError(f"--time must be a finite number of seconds, got {t}")
    return posed_character(read_document(path), t, animation)


def animation_duration(path: str | os.PathLike) -> float:
    """The duration of the file's first animation (0 without one)."""
    found = clips(read_document(path))
    return found[0].duration if found else 0.0


class BakedTake:
    """A glTF file's first animation as a take: its duration and a :class:`Snapshot` at any time.

    The document is read, its clip validated and its texture decoded once; each
    :meth:`snapshot` poses it in memory. A file without an animation is a take of length 0
    (its rest pose).
    """

    def __init__(self, path: str | os.PathLike) -> None:
        self.path = os.fspath(path)
        self.doc = read_document(path)
        found = clips(self.doc)
        self.clip: Clip | None = found[0] if found else None
        rest = character_from_document(self.doc)
        self.rest = rest.vertices  # the view depends on the rest shape, not on t
        self.duration = float(self.clip.duration) if self.clip is not None else 0.0
        self.texture = None
        if rest.materials and rest.materials[0].base_color_texture is not None:
            self.texture = decode_image(
                rest.materials[0].base_color_texture,
                where=f"{self.path}: material {rest.materials[0].name!r} base color texture",
            )
        self.faces = rest.faces
        self.uvs = rest.uvs if self.texture is not None else None

    def check_time(self, t: float, what: str = "--time") -> float:
        """``t`` as a float when it lies in the take [0, duration]; else an InputError naming the file."""
        if not np.isfinite(t) or t < 0 or t > self.duration + 1e-9:
            raise InputError(f"{what} {t:g}: outside the take of {self.path} (0 to {self.duration:g} s)")
        return float(t)

    def snapshot(self, t: float | None) -> Snapshot:
        """What the take shows at ``t`` seconds (None: 0): the mesh, textured if the file has a texture."""
        t = 0.0 if t is None else float(t)
        if not np.isfinite(t):
            raise InputError(f"--time must be a finite number of seconds, got {t}")
        if self.clip is None:
            c = character_from_document(self.doc)
        else:
            c = character_from_document(dataclasses.replace(self.doc, json=posed_json(self.doc, t, clip=self.clip)))
        rest = self.rest if self.rest.shape == c.vertices.shape else c.vertices
        return Snapshot(c.faces, c.vertices, c.normals, c.uvs if self.texture is not None else None, self.texture, rest)


def snapshot_of_file(path: str | os.PathLike, t: float = 0.0) -> Snapshot:
    """What ``rigkit render FILE --time T`` draws: the mesh at T, textured if it has one."""
    return BakedTake(path).snapshot(t)
