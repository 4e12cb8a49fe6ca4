"""Offscreen pictures of a character: draw into a framebuffer object, read it back, write PNG.

Runs without a window on screen: headless EGL when no ``$DISPLAY`` is set (or
``RIGKIT_GL=egl``), otherwise a hidden window on the X display (a real one or Xvfb). The
picture is drawn at the asked size into a multisampled framebuffer object, so it does not
depend on a window or screen size.
"""

from __future__ import annotations

import ctypes
import os
from dataclasses import dataclass
from types import ModuleType
from typing import Any

import numpy as np

from rigkit.atomic import write_bytes_atomic
from rigkit.errors import InputError, ViewerError
from rigkit.geometry.mesh import vertex_normals
from rigkit.images import encode_png
from rigkit.viewer.camera import OrbitCamera
from rigkit.viewer.display import gl_advice, init_gl


@dataclass
class Snapshot:
    """What one picture shows: a mesh (V, 3)/(F, 3), optionally textured, and a rig overlay."""

    faces: np.ndarray
    positions: np.ndarray
    normals: np.ndarray | None = None
    uvs: np.ndarray | None = None
    texture: np.ndarray | None = None
    rest_positions: np.ndarray | None = None  # places the ground grid (default: positions)
    joints: np.ndarray | None = None
    key_motors: Any = None
    path: np.ndarray | None = None
    target: np.ndarray | None = None
    key_parameters: np.ndarray | None = None  # where each key sits on the path (chain parameter)

    @classmethod
    def of_rig(cls, rig: Any, pose: Any = None) -> Snapshot:
        """The rig at ``pose`` (default: its rest pose)."""
        pose = rig.reset() if pose is None else pose
        return cls(
            rig.faces,
            pose.positions,
            pose.normals,
            rig.uvs,
            rig.texture,
            rig.rest_positions,
            pose.joints,
            pose.key_motors,
            pose.path,
            pose.target,
            getattr(rig, "key_parameters", None),
        )


def parse_size(text: str) -> tuple[int, int]:
    """``"1280x720"`` → (1280, 720)."""
    try:
        w, h = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise InputError(f"--size: expected WIDTHxHEIGHT such as 1280x720, got {text!r}") from None
    if not (1 <= w <= 8192 and 1 <= h <= 8192):
        raise InputError(f"--size: {w}x{h} is outside 1..8192 pixels per side")
    return w, h


class _Framebuffer:
    """A color + depth framebuffer object of a given size, optionally multisampled."""

    def __init__(self, gl: ModuleType, width: int, height: int, samples: int) -> None:
        self.gl = gl
        self.fbo = gl.GLuint()
        gl.glGenFramebuffers(1, ctypes.byref(self.fbo))
        gl.glBindFramebuffer(gl.GL_FRAMEBUFFER, self.fbo)
        self.rbos = (gl.GLuint * 2)()
        gl.glGenRenderbuffers(2, self.rbos)
        for rbo, fmt, attachment in (
            (self.rbos[0], gl.GL_RGBA8, gl.GL_COLOR_ATTACHMENT0),
            (self.rbos[1], gl.GL_DEPTH_COMPONENT24, gl.GL_DEPTH_ATTACHMENT),
        ):
            gl.glBindRenderbuffer(gl.GL_RENDERBUFFER, rbo)
            if samples:
                gl.glRenderbufferStorageMultisample(gl.GL_RENDERBUFFER, samples, fmt, width, height)
            else:
                gl.glRenderbufferStorage(gl.GL_RENDERBUFFER, fmt, width, height)
            gl.glFramebufferRenderbuffer(gl.GL_FRAMEBUFFER, attachment, gl.GL_RENDERBUFFER, rbo)
        self.complete = gl.glCheckFramebufferStatus(gl.GL_FRAMEBUFFER) == gl.GL_FRAMEBUFFER_COMPLETE

    def delete(self) -> None:
        gl = self.gl
        gl.glBindFramebuffer(gl.GL_FRAMEBUFFER, 0)
        gl.glDeleteRenderbuffers(2, self.rbos)
        gl.glDeleteFramebuffers(1, ctypes.byref(self.fbo))


def render(
    snapshot: Snapshot,
    size: tuple[int, int] = (1280, 720),
    *,
    skeleton: bool = True,
    grid: bool | None = None,
    camera: OrbitCamera | None = None,
    samples: int = 4,
) -> np.ndarray:
    """Draw ``snapshot`` offscreen and return the picture as an (H, W, 3) uint8 array."""
    width, height = size
    headless = init_gl()
    try:
        import pyglet
        from pyglet import gl

        from rigkit.viewer import scene as _scene

        window = pyglet.window.Window(16, 16, visible=False)
    except Exception as exc:  # pyglet raises platform-specific types here
        raise ViewerError(
            f"no OpenGL context for offscreen rendering ({type(exc).__name__}: {exc}); {gl_advice(headless)}"
        ) from exc
    try:
        window.switch_to()
        rest = snapshot.positions if snapshot.rest_positions is None else snapshot.rest_positions
        sc = _scene.Scene(snapshot.faces, rest, snapshot.uvs, snapshot.texture, grid=grid)
        normals = snapshot.normals
        if normals is None:
            normals = vertex_normals(snapshot.positions, snapshot.faces)
        sc.set_mesh(snapshot.positions, normals)
        sc.set_overlay(snapshot.joints, snapshot.key_motors, snapshot.path, snapshot.key_parameters)
        sc.set_target(snapshot.target)
        if camera is None:
            camera = OrbitCamera(width, height)
            pos = np.asarray(snapshot.positions, float)
            camera.look_broadside(rest)  # the preview's view on load
            camera.frame_points(pos)  # the character as shown fills the picture
        camera.resize(width, height)

        fb = _Framebuffer(gl, width, height, samples)
        if not fb.complete:
            fb.delete()
            fb = _Framebuffer(gl, width, height, 0)
            samples = 0
        if not fb.complete:
            raise ViewerError(f"cannot create a {width}x{height} framebuffer")
        _scene.clear(width, height)
        sc.draw(camera.view_projection(), camera.eye, skeleton=skeleton)
        if samples:  # resolve the multisampled picture into a plain framebuffer to read it
            plain = _Framebuffer(gl, width, height, 0)
            gl.glBindFramebuffer(gl.GL_READ_FRAMEBUFFER, fb.fbo)
            gl.glBindFramebuffer(gl.GL_DRAW_FRAMEBUFFER, plain.fbo)
            gl.glBlitFramebuffer(0, 0, width, height, 0, 0, width, height, gl.GL_COLOR_BUFFER_BIT, gl.GL_NEAREST)
            gl.glBindFramebuffer(gl.GL_READ_FRAMEBUFFER, plain.fbo)
            image = _scene.read_pixels(width, height)
            plain.delete()
        else:
            image = _scene.read_pixels(width, height)
        fb.delete()
        sc.delete()
        return image[..., :3]
    finally:
        window.close()


def render_png(
    snapshot: Snapshot, path: str | os.PathLike, size: tuple[int, int] = (1280, 720), **kwargs: Any
) -> np.ndarray:
    """Render ``snapshot`` and write it to ``path`` as PNG (atomically); returns the image."""
    image = render(snapshot, size, **kwargs)
    write_bytes_atomic(path, encode_png(image))
    return image
