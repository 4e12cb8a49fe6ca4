"""The interactive preview window: drag the IK target, watch the chain and the mesh follow.

Importing this module imports ``pyglet.window`` (which opens a display, or EGL when
``pyglet.options['headless']`` was set before): only ``rigkit preview`` and the tests do.

The window drives any rig with the interface of ``rigkit.rig.Rig`` (``faces``, ``uvs``,
``texture``, ``rest_positions``, ``target``, ``pose(target)``, ``deformers``,
``set_deformer``, ``fields()``, ``reset()``, ``bake``, ``export``). Work happens only when
something changed: a new target is solved once per drawn frame however many drag events
arrived, the mesh is uploaded only after a solve, a heat-map field only when switched.
"""

from __future__ import annotations

import json
import os
import time
from pathlib import Path
from typing import Any

import numpy as np
import pyglet
from pyglet import gl
from pyglet.window import key, mouse

from rigkit.atomic import write_bytes_atomic
from rigkit.errors import RigkitError, ViewerError
from rigkit.images import encode_png
from rigkit.rig.track import Track
from rigkit.viewer import scene as _scene
from rigkit.viewer.camera import OrbitCamera, ray_plane

HELP = """\
drag the orange handle: move the IK target
left drag: orbit   right/shift+left: pan
wheel: zoom
D  deformer     M  heat map
W  wireframe    K  skeleton
G  grid         F  frame view
R  reset pose   C  record on/off
E  bake + export recording (GLB)
P  screenshot   H  help   Esc quit"""

PICK_SLACK = 4.0  # pixels beyond the handle's drawn radius that still grab it


def _config(samples: int) -> list[gl.Config]:
    """Window configs to try, best first (MSAA is optional; depth is not)."""
    base = {
        "double_buffer": True,
        "depth_size": 24,
        "major_version": 3,
        "minor_version": 3,
        "forward_compatible": True,
        "red_size": 8,
        "green_size": 8,
        "blue_size": 8,
        "alpha_size": 8,
    }
    # pyglet.gl.Config is the platform's concrete config class at run time (XlibConfig,
    # Win32Config, ...), but its stubs resolve it to the abstract base: a typing gap.
    configs = [gl.Config(sample_buffers=1, samples=samples, **base)] if samples else []  # type: ignore[abstract]
    return [
        *configs,
        gl.Config(**base),  # type: ignore[abstract]
        gl.Config(double_buffer=True, depth_size=16, major_version=3, minor_version=3),  # type: ignore[abstract]
    ]


def software_renderer() -> bool:
    """Whether OpenGL here is a CPU rasterizer (Mesa llvmpipe/softpipe/swrast)."""
    from pyglet.gl import gl_info

    if not gl_info.have_context():
        probe = pyglet.window.Window(1, 1, visible=False)
        name = gl_info.get_renderer()
        probe.close()
    else:
        name = gl_info.get_renderer()
    return any(k in name.lower() for k in ("llvmpipe", "softpipe", "swrast", "software"))


def _unique(folder: Path, stem: str, suffix: str) -> Path:
    for n in range(1, 10000):
        p = folder / f"{stem}-{n:03d}{suffix}"
        if not p.exists():
            return p
    raise ViewerError(f"{folder}: no free file name for {stem}-NNN{suffix}")


class PreviewWindow(pyglet.window.Window):
    """A pyglet window showing ``rig``.

    ``out_dir`` receives screenshots and exported takes; ``state_path`` (optional) gets a
    JSON summary of the final state when the window closes; ``samples`` is the
    multisampling level (default: 4, or none on a software rasterizer).
    """

    def __init__(
        self,
        rig: Any,
        *,
        width: int = 1280,
        height: int = 720,
        visible: bool = True,
        out_dir: str | os.PathLike = ".",
        state_path: str | os.PathLike | None = None,
        caption: str = "rigkit preview",
        samples: int | None = None,
    ) -> None:
        if samples is None:  # multisampling doubles a frame's cost on a software rasterizer
            samples = 0 if software_renderer() else 4
        last = None
        for config in _config(samples):
            try:
                super().__init__(width, height, caption, resizable=True, visible=visible, config=config)
                break
            except pyglet.window.NoSuchConfigException as exc:
                last = exc
        else:
            raise ViewerError(f"no OpenGL 3.3 core context with a depth buffer: {last}")
        try:
            self._setup(rig, out_dir, state_path, height)
        except BaseException:
            self.close()  # a rig the scene refuses must not leave a window behind
            raise

    def _setup(self, rig: Any, out_dir: str | os.PathLike, state_path: str | os.PathLike | None, height: int) -> None:
        self.rig = rig
        self.out_dir = Path(out_dir)
        self.state_path = None if state_path is None else Path(state_path)

        self.scene = _scene.Scene(rig.faces, rig.rest_positions, rig.uvs, rig.texture)
        self._key_parameters = getattr(rig, "key_parameters", None)
        self.camera = OrbitCamera(*self.get_size())
        self.camera.look_broadside(rig.rest_positions)  # a long character seen from its side
        self.camera.frame_points(rig.rest_positions)  # ... filling the view

        # View state (the keys toggle these).
        self.wireframe = False
        self.skeleton = True
        self.show_help = True
        self.heat_field: str | None = None
        self.recording = False
        self.track_times: list[float] = []
        self.track_targets: list[np.ndarray] = []
        self._record_t0 = 0.0
        self.last_export: Path | None = None
        self.last_screenshot: Path | None = None

        # Interaction state.
        self._drag: str | None = None  # "target", "orbit" or "pan"
        self._plane: tuple[np.ndarray, np.ndarray] | None = None  # drag plane (point, normal)
        self._hover = False
        self._pending: np.ndarray | None = None  # target waiting to be solved at the next frame
        self._fields: dict[str, dict[str, np.ndarray]] = {}  # per deformer, computed once
        self.pose: Any = None  # the rig's current pose (duck-typed, like the rig)
        self.solves = 0

        # Timing shown on screen.
        self.frames = 0
        self._last_frame: float | None = None
        self.frame_ms = 0.0
        self.compute_ms = 0.0
        self._status_at = 0.0
        self._message = ""
        self._message_until = 0.0

        self._batch = pyglet.graphics.Batch()
        back, front = pyglet.graphics.Group(order=0), pyglet.graphics.Group(order=1)
        self._help_bg = pyglet.shapes.Rectangle(0, 0, 10, 10, color=(10, 12, 16, 170), batch=self._batch, group=back)
        self._help = pyglet.text.Label(
            HELP,
            x=14,
            y=height - 14,
            anchor_y="top",
            multiline=True,
            width=340,
            font_name="monospace",
            font_size=10,
            color=(235, 235, 240, 255),
            batch=self._batch,
            group=front,
        )
        self._status = pyglet.text.Label(
            "", x=10, y=10, font_name="monospace", font_size=10, color=(18, 20, 24, 255), batch=self._batch, group=front
        )
        self._note = pyglet.text.Label(
            "", x=10, y=28, font_name="monospace", font_size=10, color=(120, 40, 0, 255), batch=self._batch, group=front
        )
        self._show(self.rig.reset())
        self._layout_help()

    # -- rig -------------------------------------------------------------------------
    @property
    def target(self) -> np.ndarray:
        """The shown pose's IK target, (3,) float."""
        return np.asarray(self.pose.target, float)

    def _show(self, pose: Any) -> None:
        """Upload a pose: mesh, overlay, target handle."""
        self.pose = pose
        self.scene.set_mesh(pose.positions, pose.normals)
        self.scene.set_overlay(pose.joints, pose.key_motors, pose.path, self._key_parameters)
        self.scene.set_target(pose.target, self._hover or self._drag == "target")

    def solve_pending(self) -> bool:
        """Solve for the pending target (if any) and upload; True when a solve happened."""
        if self._pending is None:
            return False
        target, self._pending = self._pending, None
        t0 = time.perf_counter()
        self._show(self.rig.pose(target, warm=self.pose))  # warm start: smooth along the drag
        self.solves += 1
        self.compute_ms = 1e3 * (time.perf_counter() - t0)
        return True

    def fields(self) -> dict[str, np.ndarray]:
        """The current deformer's per-vertex scalar fields for the heat map (computed once)."""
        name = self.rig.deformer
        if name not in self._fields:
            self._fields[name] = dict(self.rig.fields())
        return self._fields[name]

    def _set_heat(self, name: str | None) -> None:
        self.heat_field = name
        if name is not None:
            lo, hi = self.scene.set_field(self.fields()[name])
            self.notify(f"heat map: {name}  [{lo:.3g}, {hi:.3g}]")
        else:
            self.notify("heat map off")

    # -- actions (the keys call these) ---------------------------------------------------
    def cycle_deformer(self) -> str:
        """Switch to the rig's next deformer, re-solve at the same target; its name."""
        names = list(self.rig.deformers)
        nxt = names[(names.index(self.rig.deformer) + 1) % len(names)]
        self.rig.set_deformer(nxt)
        self._pending = self.target
        self.solve_pending()
        if self.heat_field is not None:
            self._set_heat(self.heat_field if self.heat_field in self.fields() else None)
        self.notify(f"deformer: {nxt}")
        return nxt

    def cycle_heat(self) -> str | None:
        """Show the next heat-map field (after the last one: none); its name or None."""
        names = [None, *self.fields()]
        i = names.index(self.heat_field) if self.heat_field in names else 0
        self._set_heat(names[(i + 1) % len(names)])
        return self.heat_field

    def reset_pose(self) -> None:
        """Drop any pending target and show the rig's rest pose."""
        self._pending = None
        self._show(self.rig.reset())
        self.notify("pose reset")

    def toggle_recording(self) -> bool:
        """Start (from the current target) or stop recording the target; whether now recording."""
        self.recording = not self.recording
        if self.recording:
            self.track_times, self.track_targets = [], []
            self._record(self.target)
            self.notify("recording: drag the target, C to stop, E to export")
        else:
            self.notify(f"recorded {len(self.track_times)} samples; E bakes and exports")
        return self.recording

    def _record(self, target: np.ndarray) -> None:
        now = time.perf_counter()
        if self.track_times:  # strictly increasing times, as glTF samplers require
            now = max(now - self._record_t0, self.track_times[-1] + 1e-3)
        else:
            self._record_t0, now = now, 0.0
        self.track_times.append(now)
        self.track_targets.append(np.array(target, float))

    def export_recording(self, path: str | os.PathLike | None = None) -> Path | None:
        """Bake the recorded take and export it as GLB (default: a new file in ``out_dir``).

        Returns the file written, or None when nothing was recorded or the export failed.
        """
        if len(self.track_times) < 2:
            self.notify("nothing recorded: press C, drag the target, press C")
            return None
        self.recording = False

        track = Track(np.array(self.track_times), np.array(self.track_targets), "linear")
        path = Path(path) if path is not None else _unique(self.out_dir, "rigkit-take", ".glb")
        try:
            frames = self.rig.bake(track, fps=30)
            self.rig.export(path, frames=frames, track=track)
        except RigkitError as exc:
            self.notify(f"export failed: {exc}")
            return None
        finally:
            self._pending = self.target  # baking may move the rig; show where we were
            self.solve_pending()
        self.last_export = path
        self.notify(f"exported {path}")
        return path

    def render_image(self) -> np.ndarray:
        """Draw the scene (without the text) and return it as an (H, W, 4) uint8 image."""
        w, h = self.get_framebuffer_size()
        self._draw_scene(w, h)
        return _scene.read_pixels(w, h)

    def screenshot(self, path: str | os.PathLike | None = None) -> Path:
        """Save the scene as PNG (default: a new file in ``out_dir``); the file written."""
        path = Path(path) if path is not None else _unique(self.out_dir, "rigkit-shot", ".png")
        write_bytes_atomic(path, encode_png(self.render_image()[..., :3]))
        self.last_screenshot = path
        self.notify(f"saved {path}")
        return path

    def notify(self, text: str, seconds: float = 3.0) -> None:
        """Show ``text`` as the on-screen message for ``seconds``."""
        self._message, self._message_until = text, time.perf_counter() + seconds
        self._note.text = text

    # -- drawing -------------------------------------------------------------------------
    def _draw_scene(self, w: int, h: int) -> None:
        _scene.clear(w, h)
        self.scene.draw(
            self.camera.view_projection(),
            self.camera.eye,
            heat=self.heat_field is not None,
            wireframe=self.wireframe,
            skeleton=self.skeleton,
        )

    def on_draw(self) -> None:
        """Draw a frame: solve a pending target, the scene, then status and help text."""
        now = time.perf_counter()
        if self._last_frame is not None:  # smoothed so the numbers are readable
            dt = 1e3 * (now - self._last_frame)
            self.frame_ms = dt if self.frames < 2 else 0.9 * self.frame_ms + 0.1 * dt
        self._last_frame = now
        self.frames += 1
        self.solve_pending()
        w, h = self.get_framebuffer_size()
        self._draw_scene(w, h)
        gl.glViewport(0, 0, w, h)
        gl.glDisable(gl.GL_DEPTH_TEST)
        if now > self._status_at:  # pyglet's text layout costs milliseconds: twice a second, not per frame
            self._status_at = now + 0.5
            fps = 1e3 / self.frame_ms if self.frame_ms > 0 else 0.0
            rec = "  ● REC" if self.recording else ""
            text = (
                f"{self.frame_ms:5.1f} ms/frame  {fps:5.1f} fps  compute {self.compute_ms:5.2f} ms"
                f"  deformer {self.rig.deformer}  heat {self.heat_field or 'off'}{rec}"
            )
            if text != self._status.text:
                self._status.text = text
            if self._message and now > self._message_until:
                self._message, self._note.text = "", ""
        self._batch.draw()
        gl.glEnable(gl.GL_DEPTH_TEST)

    def _layout_help(self) -> None:
        visible = self.show_help
        self._help.visible = self._help_bg.visible = visible
        _, h = self.get_size()  # top-left corner: the default view puts the limb to the right
        self._help_bg.width = self._help.content_width + 16
        self._help_bg.height = self._help.content_height + 14
        self._help_bg.x = 6
        self._help_bg.y = h - 6 - self._help_bg.height
        self._help.x, self._help.y = self._help_bg.x + 8, h - 13

    def on_resize(self, width: int, height: int) -> None:
        """Follow a window resize: the camera's aspect and the help box's place."""
        super().on_resize(width, height)
        self.camera.resize(width, height)
        self._layout_help()

    # -- events ------------------------------------------------------------------------
    def handle_at(self, x: float, y: float) -> bool:
        """Whether window point (x, y) is on the target handle."""
        xy, depth = self.camera.project(self.target)
        if not np.all(np.isfinite(xy)) or abs(depth) > 1:
            return False
        return float(np.hypot(*(xy - (x, y)))) <= _scene.TARGET_SIZE / 2 + PICK_SLACK

    def on_mouse_press(self, x: int, y: int, button: int, modifiers: int) -> None:
        """Start a drag: the target (on its handle), an orbit (left) or a pan (other, shift+left)."""
        if button == mouse.LEFT and self.handle_at(x, y):
            self._drag = "target"
            self._plane = (self.target.copy(), self.camera.forward)
            self.scene.set_target(self.target, True)
        elif button == mouse.LEFT and not modifiers & key.MOD_SHIFT:
            self._drag = "orbit"
        elif button in (mouse.LEFT, mouse.RIGHT, mouse.MIDDLE):
            self._drag = "pan"

    def on_mouse_drag(self, x: int, y: int, dx: int, dy: int, buttons: int, modifiers: int) -> None:
        """Move the target in its drag plane, or orbit or pan the camera."""
        if self._drag == "target" and self._plane is not None:  # a target drag always has its plane
            origin, direction = self.camera.ray(x, y)
            p = ray_plane(origin, direction, *self._plane)
            if p is not None:
                self._pending = p
                if self.recording:
                    self._record(p)
        elif self._drag == "orbit":
            self.camera.orbit(dx, dy)
        elif self._drag == "pan":
            self.camera.pan(dx, dy)

    def on_mouse_release(self, x: int, y: int, button: int, modifiers: int) -> None:
        """End a drag (a target drag is solved at once)."""
        if self._drag == "target":
            self.solve_pending()
            self.scene.set_target(self.target, self.handle_at(x, y))
        self._drag, self._plane = None, None

    def on_mouse_motion(self, x: int, y: int, dx: int, dy: int) -> None:
        """Highlight the target handle while the pointer is over it."""
        hover = self.handle_at(x, y)
        if hover != self._hover:  # upload only on change
            self._hover = hover
            self.scene.set_target(self.target, hover)

    def on_mouse_scroll(self, x: int, y: int, scroll_x: float, scroll_y: float) -> None:
        """Zoom the camera."""
        self.camera.zoom(scroll_y)

    def on_key_press(self, symbol: int, modifiers: int) -> bool:
        """Run the key's action (see ``HELP``); the event is always handled."""
        if symbol in (key.ESCAPE, key.Q):
            self.close()
        elif symbol == key.D:
            self.cycle_deformer()
        elif symbol == key.M:
            self.cycle_heat()
        elif symbol == key.W:
            self.wireframe = not self.wireframe
            self.notify(f"wireframe {'on' if self.wireframe else 'off'}")
        elif symbol == key.K:
            self.skeleton = not self.skeleton
            self.notify(f"skeleton {'on' if self.skeleton else 'off'}")
        elif symbol == key.G:
            self.scene.show_grid = not self.scene.show_grid
        elif symbol == key.R:
            self.reset_pose()
        elif symbol == key.C:
            self.toggle_recording()
        elif symbol == key.E:
            self.export_recording()
        elif symbol == key.P:
            self.screenshot()
        elif symbol == key.F:
            self.camera.frame_points(self.rig.rest_positions)
        elif symbol in (key.H, key.F1):
            self.show_help = not self.show_help
            self._layout_help()
        return pyglet.event.EVENT_HANDLED  # keep pyglet's default Esc handling out of it

    def state(self) -> dict:
        """A JSON-able summary of what is shown (for scripts and the outside-in tests)."""
        pose = self.pose
        return {
            "target": self.target.tolist(),
            "handle_xy": self.camera.project(self.target)[0].tolist(),  # window pixels, y up
            "window_size": list(self.get_size()),
            "rest_target": np.asarray(self.rig.rest_target, float).tolist(),
            "end_effector": np.asarray(pose.joints, float)[-1].tolist(),
            "max_displacement": float(np.abs(np.asarray(pose.positions) - self.rig.rest_positions).max()),
            "deformer": self.rig.deformer,
            "heat_field": self.heat_field,
            "wireframe": self.wireframe,
            "skeleton": self.skeleton,
            "grid": self.scene.show_grid,
            "help": self.show_help,
            "recording": self.recording,
            "recorded_samples": len(self.track_times),
            "last_export": None if self.last_export is None else str(self.last_export),
            "last_screenshot": None if self.last_screenshot is None else str(self.last_screenshot),
            "frames": self.frames,
            "solves": self.solves,
            "camera": {
                "center": self.camera.center.tolist(),
                "distance": self.camera.distance,
                "yaw": self.camera.yaw,
                "pitch": self.camera.pitch,
            },
        }

    def close(self) -> None:
        """Close the window, keeping the final state first.

        The state is kept as ``final_state`` and written to ``state_path``, however the
        window closes (Esc, Q, the window manager).
        """
        if getattr(self, "pose", None) is not None and not hasattr(self, "final_state"):
            self.final_state = self.state()
            if self.state_path is not None:
                write_bytes_atomic(self.state_path, json.dumps(self.final_state, indent=1).encode())
        super().close()


def run(rig: Any, **kwargs: Any) -> dict:
    """Open the preview on ``rig`` and run until the window closes; returns the final state."""
    window = PreviewWindow(rig, **kwargs)
    pyglet.app.run(1 / 60)
    return getattr(window, "final_state", {})
