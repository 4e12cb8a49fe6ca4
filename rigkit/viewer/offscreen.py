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
from typing import Any, Protocol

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
    #: every chain's (joints, key_motors, path, key_parameters) and target, when there are several
    chains: tuple[tuple[Any, Any, Any, Any], ...] = ()
    targets: np.ndarray | None = None

    @classmethod
    def of_rig(cls, rig: Any, pose: Any = None) -> Snapshot:
        """The rig at ``pose`` (default: its rest pose)."""
        pose = rig.reset() if pose is None else pose
        binding = getattr(rig, "binding", None)
        chains = tuple(
            (c.points, c.key_motors, c.path, binding(c.name).basis.nodes if binding is not None else None)
            for c in getattr(pose, "chains", ())
        )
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
            chains,
            np.array([c.target for c in pose.chains], float) if chains else None,
        )


class Take(Protocol):
    """What :func:`take_camera` and ``rigkit render`` need of a take (a baked file, a rig's tracks)."""

    duration: float
    rest: np.ndarray

    def check_time(self, t: float, what: str = "--time") -> float:
        """``t`` when it lies in the take; else an InputError."""
        ...  # pragma: no cover

    def snapshot(self, t: float | None) -> Snapshot:
        """The take at ``t`` seconds (None: its default picture)."""
        ...  # pragma: no cover


class RigTake:
    """A rig's own tracks (its rig file's, or the scripted ones) as a take.

    :meth:`snapshot` poses every chain at its track's target for that time, solved from
    rest each time, so a frame does not depend on which frames were drawn before it.
    """

    def __init__(self, rig: Any) -> None:
        self.rig = rig
        self.tracks = dict(rig.tracks())
        self.duration = max((float(t.duration) for t in self.tracks.values()), default=0.0)
        self.rest = rig.rest_positions
        self.path = "the rig's tracks"

    def check_time(self, t: float, what: str = "--time") -> float:
        """``t`` as a float when it lies in the take [0, duration]; else an InputError."""
        if not np.isfinite(t) or t < 0 or t > self.duration + 1e-9:
            raise InputError(f"{what} {t:g}: outside the take of {self.path} (0 to {self.duration:g} s)")
        return float(t)

    def snapshot(self, t: float | None) -> Snapshot:
        """The rig at its tracks' time ``t`` (None: the rest pose)."""
        if t is None:
            return Snapshot.of_rig(self.rig)
        targets = {name: track.at(t) for name, track in self.tracks.items()}
        carried = [name for name, c in zip(self.rig.chain_names, self.rig.carried, strict=True) if c]
        return Snapshot.of_rig(self.rig, self.rig.pose(targets, carried=carried))


def take_camera(
    take: Take, size: tuple[int, int], view: str | tuple[float, float] | None = None, samples: int = 16
) -> OrbitCamera:
    """One camera for a whole take: ``samples`` evenly spaced frames (and the rest shape) all in view.

    Every frame of a take drawn with it is seen from the same place, so the pictures compare
    and make a flipbook; the view is ``view`` (default broadside to the rest shape).
    """
    times = np.linspace(0.0, take.duration, samples) if take.duration > 0 else np.zeros(1)
    frames = [take.snapshot(float(t)).positions for t in times]
    camera = OrbitCamera(*size)
    camera.frame_take(take.rest, frames, view)
    return camera


def parse_frames(text: str) -> tuple[int, int, int]:
    """``--frames A:B:STEP`` (frame numbers, B included; STEP default 1) → (A, B, STEP).

    Examples
    --------
    >>> parse_frames("0:30:5"), parse_frames("3:9")
    ((0, 30, 5), (3, 9, 1))
    """
    parts = text.split(":")
    try:
        if len(parts) not in (2, 3):
            raise ValueError
        a, b = int(parts[0]), int(parts[1])
        step = int(parts[2]) if len(parts) == 3 else 1
    except ValueError:
        raise InputError(f"--frames: expected A:B or A:B:STEP frame numbers such as 0:120:10, got {text!r}") from None
    if a < 0 or b < a or step < 1:
        raise InputError(f"--frames {text}: need 0 <= A <= B and STEP >= 1")
    return a, b, step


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


class Renderer:
    """An offscreen GL context that draws snapshots of one character at one size.

    The context, the scene (faces, UVs, texture, ground) and the framebuffers are made once,
    so a sequence of frames costs one draw and one read-back each. Use as a context manager.
    """

    def __init__(
        self, first: Snapshot, size: tuple[int, int] = (1280, 720), *, grid: bool | None = None, samples: int = 4
    ) -> None:
        self.width, self.height = size
        headless = init_gl()
        try:
            import pyglet
            from pyglet import gl

            from rigkit.viewer import scene as _scene

            self._window: Any = pyglet.window.Window(16, 16, visible=False)
        except Exception as exc:  # pyglet raises platform-specific types here
            raise ViewerError(
                f"no OpenGL context for offscreen rendering ({type(exc).__name__}: {exc}); {gl_advice(headless)}"
            ) from exc
        self._gl, self._scene_module = gl, _scene
        self._window.switch_to()
        rest = first.positions if first.rest_positions is None else first.rest_positions
        self.scene = _scene.Scene(first.faces, rest, first.uvs, first.texture, grid=grid)
        self.samples = samples
        self._fb = _Framebuffer(gl, self.width, self.height, samples)
        if not self._fb.complete:
            self._fb.delete()
            self._fb = _Framebuffer(gl, self.width, self.height, 0)
            self.samples = 0
        if not self._fb.complete:
            self.close()
            raise ViewerError(f"cannot create a {self.width}x{self.height} framebuffer")
        self._plain = _Framebuffer(gl, self.width, self.height, 0) if self.samples else None

    def draw(self, snapshot: Snapshot, camera: OrbitCamera, *, skeleton: bool = True) -> np.ndarray:
        """The picture of ``snapshot`` seen by ``camera``, (H, W, 3) uint8."""
        gl, sc = self._gl, self.scene
        self._window.switch_to()
        normals = snapshot.normals
        if normals is None:
            normals = vertex_normals(snapshot.positions, snapshot.faces)
        sc.set_mesh(snapshot.positions, normals)
        sc.set_shadow(snapshot.positions)
        if snapshot.chains:  # every chain and its target
            from rigkit.viewer.overlay import TARGET, TARGET_OTHER, TARGET_SIZE

            sc.set_overlay_chains(list(snapshot.chains))
            targets = np.asarray(snapshot.targets, float).reshape(-1, 3)
            colors = np.array([TARGET] + [TARGET_OTHER] * (len(targets) - 1))
            sizes = np.array([TARGET_SIZE] + [0.8 * TARGET_SIZE] * (len(targets) - 1))
            sc.set_handles(targets, colors, sizes)
        else:
            sc.set_overlay(snapshot.joints, snapshot.key_motors, snapshot.path, snapshot.key_parameters)
            sc.set_target(snapshot.target)
        camera.resize(self.width, self.height)
        gl.glBindFramebuffer(gl.GL_FRAMEBUFFER, self._fb.fbo)
        self._scene_module.clear(self.width, self.height)
        sc.draw(camera.view_projection(), camera.eye, skeleton=skeleton)
        if self._plain is not None:  # resolve the multisampled picture into a plain framebuffer to read it
            w, h = self.width, self.height
            gl.glBindFramebuffer(gl.GL_READ_FRAMEBUFFER, self._fb.fbo)
            gl.glBindFramebuffer(gl.GL_DRAW_FRAMEBUFFER, self._plain.fbo)
            gl.glBlitFramebuffer(0, 0, w, h, 0, 0, w, h, gl.GL_COLOR_BUFFER_BIT, gl.GL_NEAREST)
            gl.glBindFramebuffer(gl.GL_READ_FRAMEBUFFER, self._plain.fbo)
        image = self._scene_module.read_pixels(self.width, self.height)
        gl.glBindFramebuffer(gl.GL_FRAMEBUFFER, 0)
        return image[..., :3]

    def close(self) -> None:
        """Free the GL objects and the hidden window (once)."""
        if self._window is None:
            return
        self._window.switch_to()
        for fb in (self._fb, self._plain):
            if fb is not None:
                fb.delete()
        self.scene.delete()
        self._window.close()
        self._window = None

    def __enter__(self) -> Renderer:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def default_camera(
    snapshot: Snapshot, size: tuple[int, int], view: str | tuple[float, float] | None = None
) -> OrbitCamera:
    """The camera a single picture gets: the view (default broadside to the rest shape) framing the shown mesh."""
    camera = OrbitCamera(*size)
    rest = snapshot.positions if snapshot.rest_positions is None else snapshot.rest_positions
    if view is None:
        camera.look_broadside(rest)  # the preview's view on load
    else:
        camera.set_view(view)
    camera.frame_points(snapshot.positions)  # the character as shown fills the picture
    return camera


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
    with Renderer(snapshot, size, grid=grid, samples=samples) as r:
        return r.draw(snapshot, camera if camera is not None else default_camera(snapshot, size), skeleton=skeleton)


def render_png(
    snapshot: Snapshot, path: str | os.PathLike, size: tuple[int, int] = (1280, 720), **kwargs: Any
) -> np.ndarray:
    """Render ``snapshot`` and write it to ``path`` as PNG (atomically); returns the image."""
    image = render(snapshot, size, **kwargs)
    write_bytes_atomic(path, encode_png(image))
    return image
