"""The interactive preview window: drag IK targets, watch the chains and the mesh follow.

Importing this module imports ``pyglet.window`` (which opens a display, or EGL when
``pyglet.options['headless']`` was set before): only ``rigkit preview`` and the tests do.

The window drives any rig with the interface of ``rigkit.rig.Rig`` (``faces``, ``uvs``,
``texture``, ``rest_positions``, ``chain_names``, ``rest_targets``, ``pose(targets)``,
``deformers``, ``set_deformer``, ``fields()``, ``reset()``, ``bake``, ``export``), or plays a
baked file (:class:`~rigkit.viewer.baked.BakedTake`, no chains). Work happens only when
something changed: a new target is solved once per drawn frame however many drag events
arrived, the mesh is uploaded only after a solve, a heat-map field only when switched, and
a frame is drawn only when something on screen changed (the event loop sleeps otherwise;
it ticks at 60 Hz only while a take plays or an export runs).
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
import threading
import time
from pathlib import Path
from typing import Any

import numpy as np
import pyglet
from pyglet import gl
from pyglet.window import key, mouse

from rigkit.atomic import write_bytes_atomic
from rigkit.errors import RigError, RigkitError, ViewerError
from rigkit.images import encode_png
from rigkit.rig.spec import ENCODINGS
from rigkit.rig.track import Track
from rigkit.rig.twist import TwistSpec
from rigkit.viewer import scene as _scene
from rigkit.viewer.camera import OrbitCamera, ray_plane
from rigkit.viewer.overlay import (
    AXIS_GUIDE,
    REACH,
    TARGET,
    TARGET_ACTIVE,
    TARGET_OTHER,
    TARGET_OUT,
    TARGET_SIZE,
    cone_lines,
    field_label,
    heat_colors,
    sphere_lines,
)

HELP = """\
mouse
  drag a handle    move that chain's IK target
    hold X/Y/Z     ... along that world axis only
    hold Ctrl      ... in depth (up: away from you)
  left drag        orbit    right/shift+left: pan
  wheel            zoom
edit
  Ctrl+Z  undo     Ctrl+Shift+Z (Ctrl+Y)  redo
  Tab  next chain  T  snap target to its tip
  R  reset pose (undoable)
  S  stretch the chain on/off (beyond reach)
  V  twist +45° (Shift: −45°) on the chain
view
  F  frame pose    Shift+F  frame whole take
  1/3/7  front/side/top (numpad; Ctrl: opposite)
  D  deformer      M  heat map + colour bar
  W  wireframe     K  skeleton    J  cones, hinges
  O  reach sphere  G  ground and grid
timeline
  C  record on/off     Space  play/pause
  Left/Right  step  Home/End  start/end
  [ / ]  trim in/out here   click bar: scrub
export
  E  bake + export take (in background)
  N  encoding      B  frame rate
  P  screenshot    H/F1  help    Esc/Q  quit"""

PICK_SLACK = 4.0  # pixels beyond the handle's drawn radius that still grab it
BAR_HEIGHT = 22  # the timeline bar at the bottom, window pixels
FPS_CHOICES = (24.0, 30.0, 60.0)
TWIST_STEP = 45.0  # degrees the twist key turns the selected chain's tip
MAX_IDLE_GAP = 0.5  # seconds: a pause between drags while recording is kept at most this long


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


def trimmed(times: np.ndarray, targets: np.ndarray, t_in: float, t_out: float) -> tuple[np.ndarray, np.ndarray]:
    """The samples of a recorded take cut to [t_in, t_out] and shifted to start at 0.

    The ends are interpolated (linearly, as the take plays), so the cut take starts and
    ends exactly where the timeline showed it. ``targets`` is (T, ..., 3).
    """
    t = np.asarray(times, float)
    p = np.asarray(targets, float)
    flat = p.reshape(len(t), -1)
    inner = (t > t_in) & (t < t_out)
    keep_t = np.concatenate([[t_in], t[inner], [t_out]]) if t_out > t_in else np.array([t_in])
    ends = np.stack([np.interp([t_in, t_out], t, flat[:, k]) for k in range(flat.shape[1])], 1)
    keep_p = np.concatenate([ends[:1], flat[inner], ends[1:]]) if t_out > t_in else ends[:1]
    return keep_t - t_in, keep_p.reshape(len(keep_t), *p.shape[1:])


class _Playback:
    """The pose of a baked file at a time, with the rig interface the window needs (no chains)."""

    def __init__(self, take: Any) -> None:
        self.take = take
        first = take.snapshot(0.0)
        self.faces, self.uvs, self.texture = first.faces, first.uvs, first.texture
        self.rest_positions = take.rest
        self.chain_names: tuple[str, ...] = ()
        self.deformers: list[str] = []
        self.deformer = "baked"

    def at(self, t: float) -> Any:
        snap = self.take.snapshot(t)
        normals = snap.normals
        if normals is None:
            from rigkit.geometry.mesh import vertex_normals

            normals = vertex_normals(snap.positions, snap.faces)
        return _Frame(snap.positions, normals)

    def reset(self) -> Any:
        return self.at(0.0)


class _Frame:
    """A baked file's frame: a mesh, no chains."""

    def __init__(self, positions: np.ndarray, normals: np.ndarray) -> None:
        self.positions, self.normals, self.chains = positions, normals, ()
        self.error = 0.0


@dataclasses.dataclass(frozen=True)
class _Edit:
    """What one undo step restores: every chain's target and the chains' twist and stretch settings."""

    targets: dict[str, np.ndarray]
    twists: dict[str, TwistSpec | None]
    stretch: dict[str, Any]  # each chain's StretchSpec, or None when it is rigid

    def same_targets(self, targets: dict[str, np.ndarray]) -> bool:
        """Whether ``targets`` are this step's, exactly."""
        return self.targets.keys() == targets.keys() and all(
            np.array_equal(v, targets[k]) for k, v in self.targets.items()
        )


class PreviewWindow(pyglet.window.Window):
    """A pyglet window showing ``rig`` (or, with ``take``, playing a baked file).

    ``out_dir`` receives screenshots and exported takes; ``state_path`` (optional) gets a
    JSON summary of the final state when the window closes; ``samples`` is the
    multisampling level (default: 4, or none on a software rasterizer); ``title`` names
    the file shown in the window's title.
    """

    def __init__(
        self,
        rig: Any = None,
        *,
        take: Any = None,
        width: int = 1280,
        height: int = 720,
        visible: bool = True,
        out_dir: str | os.PathLike = ".",
        state_path: str | os.PathLike | None = None,
        caption: str = "rigkit preview",
        title: str | None = None,
        samples: int | None = None,
        encoding: str | None = None,
        fps: float = 30.0,
    ) -> None:
        if samples is None:  # multisampling doubles a frame's cost on a software rasterizer
            samples = 0 if software_renderer() else 4
        if title:
            caption = f"{caption} — {title}"
        last = None
        for config in _config(samples):
            try:
                super().__init__(width, height, caption, resizable=True, visible=visible, config=config)
                break
            except pyglet.window.NoSuchConfigException as exc:
                last = exc
        else:
            raise ViewerError(f"no OpenGL 3.3 core context with a depth buffer: {last}")
        self._draw_scheduled = False
        try:
            self._setup(rig, take, out_dir, state_path, encoding, fps)
        except BaseException:
            self.close()  # a rig the scene refuses must not leave a window behind
            raise

    # -- set-up ------------------------------------------------------------------------
    def _setup(
        self,
        rig: Any,
        take: Any,
        out_dir: str | os.PathLike,
        state_path: str | os.PathLike | None,
        encoding: str | None,
        fps: float,
    ) -> None:
        self.baked = take is not None  # playing a baked file: a mesh and a timeline, no chains
        self.rig: Any = _Playback(take) if take is not None else rig
        rig = self.rig
        self.out_dir = Path(out_dir)
        self.state_path = None if state_path is None else Path(state_path)
        self.keys = key.KeyStateHandler()
        self.push_handlers(self.keys)

        self.scene = _scene.Scene(rig.faces, rig.rest_positions, rig.uvs, rig.texture)
        self.camera = OrbitCamera(*self.get_size())
        if take is not None:  # the camera `rigkit render` uses for this take
            from rigkit.viewer.offscreen import take_camera

            w, h = self.get_size()
            self.camera = take_camera(take, (w, h))
        else:
            self.camera.look_broadside(rig.rest_positions)  # a long character seen from its side
            self.camera.frame_points(rig.rest_positions)  # ... filling the view

        # Chains and their targets.
        self.chains: tuple[str, ...] = tuple(getattr(rig, "chain_names", ()))
        self.selected = 0
        self._info = {name: self._chain_info(name) for name in self.chains}
        self.targets: dict[str, np.ndarray] = {}
        # undo steps: a target move, a drag, a reset, a twist turn or a stretch toggle
        self.undo_stack: list[_Edit] = []
        self.redo_stack: list[_Edit] = []

        # View state (the keys toggle these).
        self.wireframe = False
        self.skeleton = True
        self.show_help = True
        self.show_reach = False
        self.show_cones = False
        self.heat_field: str | None = None
        self.heat_range = (0.0, 1.0)

        # Timeline: a recorded take (times, targets per chain) or the baked file's.
        self.recording = False
        self.track_times: list[float] = []
        self.track_targets: list[dict[str, np.ndarray]] = []
        self._record_t0: float | None = None
        self._record_last = 0.0
        self.time = 0.0
        self.playing = False
        self.trim = [0.0, take.duration if take is not None else 0.0]
        self._play_from = 0.0

        # Export (in a background thread).
        self.encoding = encoding or getattr(getattr(rig, "spec", None), "encoding", None) or ENCODINGS[0]
        self.fps = float(fps)
        self.exporting = False
        self.export_progress = 0.0
        self.frames_during_export = 0
        self._export_thread: threading.Thread | None = None
        self._export_result: tuple[str, Any] | None = None
        self.last_export: Path | None = None
        self.last_screenshot: Path | None = None

        # Interaction state.
        self._drag: str | None = None  # "target", "orbit", "pan" or "scrub"
        self._plane: tuple[np.ndarray, np.ndarray] | None = None  # drag plane (point, normal)
        self._drag_start: np.ndarray | None = None
        self._drag_before: _Edit | None = None
        self._axis: int | None = None
        self._hover: int | None = None
        self._pending: dict[str, np.ndarray] | None = None  # targets waiting to be solved at the next frame
        self._fields: dict[str, dict[str, np.ndarray]] = {}  # per deformer, computed once
        self.pose: Any = None  # the rig's current pose (duck-typed, like the rig)
        self.solves = 0

        # Timing shown on screen.
        self.frames = 0
        self.frame_times: list[float] = []
        self.compute_ms = 0.0
        self._message = ""
        self._ticking = False
        self._status_at = 0.0
        self._shadow_at = 0.0
        self._shadow_dirty = False

        self._build_hud()
        first = rig.reset()
        self._show(first)
        self.targets = {c.name: np.array(c.target, float) for c in first.chains}
        self._layout()

    def _chain_info(self, name: str) -> dict:
        """What the overlay needs of a chain: its key parameters, length, cone and hinges."""
        rig = self.rig
        info: dict[str, Any] = {"key_parameters": None, "cone": None, "hinges": ()}
        binding = getattr(rig, "binding", None)
        if binding is not None:
            b = binding(name)
            info["key_parameters"] = b.basis.nodes
            info["cone"] = b.spec.cone
            sk = rig.character.skeleton
            if b.joint_ids is not None and sk is not None:
                ids = []
                for ref in b.spec.hinge:
                    j = ref if isinstance(ref, int) else list(sk.names).index(ref)
                    if j in b.joint_ids:
                        ids.append(b.joint_ids.index(j))
                info["hinges"] = tuple(ids)
        elif name == self.chains[0]:
            info["key_parameters"] = getattr(rig, "key_parameters", None)
            info["cone"] = getattr(rig, "cone", None)
        return info

    def _build_hud(self) -> None:
        self._batch = pyglet.graphics.Batch()
        back, front = pyglet.graphics.Group(order=0), pyglet.graphics.Group(order=1)
        top = pyglet.graphics.Group(order=2)
        text: dict[str, Any] = {"font_name": "monospace", "font_size": 10, "batch": self._batch, "group": front}
        self._help_bg = pyglet.shapes.Rectangle(0, 0, 10, 10, color=(10, 12, 16, 170), batch=self._batch, group=back)
        self._help = pyglet.text.Label(
            HELP, x=14, y=0, anchor_y="top", multiline=True, width=420, color=(235, 235, 240, 255), **text
        )
        self._status = pyglet.text.Label("", x=10, y=10, color=(18, 20, 24, 255), **text)
        self._note = pyglet.text.Label("", x=10, y=28, color=(120, 40, 0, 255), **text)
        # the heat map's colour bar: a gradient image, the range and what the field is
        ramp = (255 * heat_colors(np.linspace(0.0, 1.0, 256))).astype(np.uint8)
        rgba = np.concatenate([ramp, np.full((256, 1), 255, np.uint8)], 1)
        image = pyglet.image.ImageData(1, 256, "RGBA", rgba.tobytes())  # row 0 at the bottom: t = 0 low
        self._bar = pyglet.sprite.Sprite(image, batch=self._batch, group=front)
        self._bar_frame = pyglet.shapes.Rectangle(0, 0, 10, 10, color=(10, 12, 16, 170), batch=self._batch, group=back)
        self._bar_hi = pyglet.text.Label("", color=(235, 235, 240, 255), anchor_y="top", **text)
        self._bar_lo = pyglet.text.Label("", color=(235, 235, 240, 255), anchor_y="bottom", **text)
        self._bar_name = pyglet.text.Label("", color=(235, 235, 240, 255), anchor_x="right", **text)
        # the timeline: track, played part, trim marks, playhead
        self._tl_bg = pyglet.shapes.Rectangle(
            0, 0, 10, BAR_HEIGHT, color=(20, 22, 28, 200), batch=self._batch, group=back
        )
        self._tl_fill = pyglet.shapes.Rectangle(
            0, 0, 0, BAR_HEIGHT, color=(70, 110, 170, 220), batch=self._batch, group=front
        )
        self._tl_in = pyglet.shapes.Rectangle(
            0, 0, 3, BAR_HEIGHT, color=(250, 200, 60, 255), batch=self._batch, group=top
        )
        self._tl_out = pyglet.shapes.Rectangle(
            0, 0, 3, BAR_HEIGHT, color=(250, 200, 60, 255), batch=self._batch, group=top
        )
        self._tl_head = pyglet.shapes.Rectangle(
            0, 0, 2, BAR_HEIGHT + 6, color=(255, 255, 255, 255), batch=self._batch, group=top
        )
        self._tl_text = pyglet.text.Label("", color=(235, 235, 240, 255), anchor_y="center", **text)
        # the export's progress bar
        self._ex_bg = pyglet.shapes.Rectangle(0, 0, 10, 8, color=(20, 22, 28, 200), batch=self._batch, group=back)
        self._ex_fill = pyglet.shapes.Rectangle(0, 0, 0, 8, color=(90, 200, 120, 255), batch=self._batch, group=front)

    # -- redraw on demand --------------------------------------------------------------
    def invalidate(self) -> None:
        """Ask for one redraw (several requests before it happens make one frame)."""
        if not self._draw_scheduled:
            self._draw_scheduled = True
            pyglet.clock.schedule_once(self._redraw, 0.0)

    def _redraw(self, dt: float) -> None:
        self._draw_scheduled = False
        if self._context is not None:  # not closed meanwhile
            self.draw(dt)

    def _set_ticking(self) -> None:
        """Tick at 60 Hz exactly while something moves on its own (playback, an export)."""
        want = self.playing or self.exporting
        if want and not self._ticking:
            pyglet.clock.schedule_interval(self._tick, 1 / 60)
        elif not want and self._ticking:
            pyglet.clock.unschedule(self._tick)
        self._ticking = want

    def _tick(self, dt: float) -> None:
        if self.playing:
            t = self.time + dt
            hi = self.trim[1]
            if t >= hi:
                t = hi
                self.playing = False
                self.notify("end of take")
            self.seek(t)
        if self.exporting:
            self._check_export()
        self._set_ticking()
        self.invalidate()

    # -- rig -------------------------------------------------------------------------
    @property
    def target(self) -> np.ndarray:
        """The selected chain's shown IK target, (3,) float."""
        return np.asarray(self.pose.chains[self.selected].target, float)

    def _show(self, pose: Any) -> None:
        """Upload a pose: mesh, shadow, overlay, target handles."""
        self.pose = pose
        self.scene.set_mesh(pose.positions, pose.normals)
        # The soft shadow costs ~10 ms a frame: during a drag it follows 10 times a second,
        # and exactly when the drag ends.
        now = time.perf_counter()
        if self._drag == "target" and now - self._shadow_at < 0.1:
            self._shadow_dirty = True
        else:
            self.scene.set_shadow(pose.positions)
            self._shadow_at, self._shadow_dirty = now, False
        parts = []
        for c in pose.chains:
            parts.append((c.points, c.key_motors, c.path, self._info[c.name]["key_parameters"]))
        self.scene.set_overlay_chains(parts)
        self._update_handles()
        self.invalidate()

    def _out_of_reach(self, i: int) -> bool:
        c = self.pose.chains[i]
        return not bool(getattr(c, "reached", True))

    def _update_handles(self) -> None:
        """Target handles (selected: highlighted; out of reach: red) and the guides."""
        chains = self.pose.chains if self.pose is not None else ()
        n = len(chains)
        pos, colors, sizes = np.zeros((n, 3)), np.zeros((n, 4)), np.zeros(n)
        for i, c in enumerate(chains):
            pos[i] = c.target
            active = (i == self.selected and self._drag == "target") or (self._drag is None and self._hover == i)
            if self._out_of_reach(i):
                colors[i] = TARGET_OUT
            elif active:
                colors[i] = TARGET_ACTIVE
            else:
                colors[i] = TARGET if i == self.selected else TARGET_OTHER
            sizes[i] = TARGET_SIZE * (1.25 if active else 1.0 if i == self.selected else 0.8)
        self.scene.set_handles(pos, colors, sizes)
        self._update_guides()

    def reach(self, i: int) -> float:
        """How far chain ``i``'s effector can get from its root: its length, times its stretch limit."""
        c = self.pose.chains[i]
        length = float(np.linalg.norm(np.diff(np.asarray(c.points), axis=0), axis=1).sum())
        length /= float(getattr(c, "scale", 1.0))  # the bones' own length
        stretch = self.rig.stretch_of(c.name) if hasattr(self.rig, "stretch_of") else None
        return length * (1.0 if stretch is None else stretch.max)

    def _update_guides(self) -> None:
        segs, cols = [np.zeros((0, 3))], [np.zeros((0, 4))]
        chains = self.pose.chains if self.pose is not None else ()
        if chains and (self.show_reach or self._drag == "target"):
            c = chains[self.selected]
            s = sphere_lines(np.asarray(c.points)[0], self.reach(self.selected), self.camera.forward)
            segs.append(s)
            cols.append(np.broadcast_to(REACH, (len(s), 4)))
        if self.show_cones:
            for c in chains:
                info = self._info[c.name]
                s, col = cone_lines(c.points, info["cone"], info["hinges"])
                segs.append(s)
                cols.append(col)
        if self._drag == "target" and self._axis is not None and self._drag_start is not None:
            e = np.eye(3)[self._axis] * self.scene.size
            segs.append(np.array([self._drag_start - e, self._drag_start + e]))
            cols.append(np.array([AXIS_GUIDE[self._axis]] * 2))
        self.scene.set_guides(np.concatenate(segs), np.concatenate(cols))

    def solve_pending(self, *, warm: bool = True) -> bool:
        """Solve for the pending targets (if any) and upload; True when a solve happened.

        ``warm=False`` solves from rest: after a change of the chains' settings the answer may
        jump, which a warm start would only catch up with over several frames.
        """
        if self._pending is None:
            return False
        targets, self._pending = self._pending, None
        t0 = time.perf_counter()
        self._show(self.rig.pose(targets, warm=self.pose if warm else None))  # warm start: smooth along the drag
        self.solves += 1
        self.compute_ms = 1e3 * (time.perf_counter() - t0)
        return True

    def set_targets(self, targets: dict[str, np.ndarray], *, undoable: bool = True, solve: bool = True) -> None:
        """Move the IK targets (every chain's, by name) and show the pose; undoable by default."""
        if undoable:
            self._push_undo(self._edit())
        self.targets = {k: np.array(v, float) for k, v in targets.items()}
        self._pending = dict(self.targets)
        if solve:
            self.solve_pending()

    def _edit(self) -> _Edit:
        """The state an undo step returns to: the targets and every chain's twist and stretch."""
        names = self.chains if not self.baked else ()
        twists = {n: self.rig.binding(n).spec.twist for n in names} if hasattr(self.rig, "set_twist") else {}
        stretch = {n: self.rig.stretch_of(n) for n in names} if hasattr(self.rig, "set_stretch") else {}
        return _Edit({k: v.copy() for k, v in self.targets.items()}, twists, stretch)

    def _push_undo(self, edit: _Edit) -> None:
        self.undo_stack.append(edit)
        self.redo_stack.clear()

    def _changes_settings(self, edit: _Edit) -> bool:
        """Whether returning to ``edit`` changes a chain's twist or stretch."""
        now = self._edit()
        return edit.twists != now.twists or edit.stretch != now.stretch

    def _restore(self, edit: _Edit) -> None:
        """Return the rig's twists and stretch and the targets to ``edit``'s, and re-solve."""
        settings = self._changes_settings(edit)
        for name, twist in edit.twists.items():
            if self.rig.binding(name).spec.twist != twist:
                self.rig.set_twist(name, twist)
        for name, stretch in edit.stretch.items():
            if self.rig.stretch_of(name) != stretch:
                self.rig.set_stretch(name, stretch)
        self.targets = {k: np.array(v, float) for k, v in edit.targets.items()}
        self._pending = dict(self.targets)
        # settings changed under the pose: solve from rest, as a stretch toggle does
        self.solve_pending(warm=not settings)
        if settings:
            self._update_guides()  # the reach sphere follows the stretch limit

    def _step(self, undo: bool) -> bool:
        """Undo (or redo) one step; False when there is none or it must wait for an export."""
        stack, other = (self.undo_stack, self.redo_stack) if undo else (self.redo_stack, self.undo_stack)
        what = "undo" if undo else "redo"
        if not stack:
            self.notify(f"nothing to {what}")
            return False
        if self.exporting and self._changes_settings(stack[-1]):  # the bake reads the chains' settings
            self.notify(f"wait for the export to finish to {what}")
            return False
        other.append(self._edit())
        self._restore(stack.pop())
        self.notify(f"{what} ({len(stack)} more)")
        return True

    def undo(self) -> bool:
        """Go back to before the last move or setting change; False when there is nothing to undo."""
        return self._step(undo=True)

    def redo(self) -> bool:
        """Redo the last undone step; False when there is nothing to redo."""
        return self._step(undo=False)

    def snap_to_tip(self) -> None:
        """Put the selected chain's target where its tip is (after a target went out of reach)."""
        if not self.chains:
            self.notify("no chain to snap: a baked file has no targets")
            return
        c = self.pose.chains[self.selected]
        self.set_targets({**self.targets, c.name: np.asarray(c.points, float)[-1].copy()})
        self.notify(f"{c.name}: target snapped to the tip")

    def select(self, i: int) -> None:
        """Make chain ``i`` the one the keys act on."""
        if not self.chains:
            self.notify("no chains: a baked file has no targets")
            return
        self.selected = i % len(self.chains)
        self._update_handles()
        self.invalidate()
        self.notify(f"chain: {self.chains[self.selected]}")

    def fields(self) -> dict[str, np.ndarray]:
        """The current deformer's per-vertex scalar fields for the heat map (computed once)."""
        if self.baked:
            return {}
        name = self.rig.deformer
        if name not in self._fields:
            self._fields[name] = dict(self.rig.fields())
        return self._fields[name]

    def _set_heat(self, name: str | None) -> None:
        self.heat_field = name
        if name is not None:
            self.heat_range = self.scene.set_field(self.fields()[name])
            lo, hi = self.heat_range
            self.notify(f"heat map: {field_label(name)}  [{lo:.3g}, {hi:.3g}]")
        else:
            self.notify("heat map off")
        self._layout()

    # -- actions (the keys call these) ---------------------------------------------------
    def cycle_deformer(self) -> str:
        """Switch to the rig's next deformer, re-solve at the same targets; its name."""
        if self.baked or not self.rig.deformers:
            self.notify("a baked file has no deformer to switch")
            return self.rig.deformer
        if self.exporting:  # the bake in the background uses the rig's deformer: keep it
            self.notify("wait for the export to finish to switch deformer")
            return self.rig.deformer
        names = list(self.rig.deformers)
        nxt = names[(names.index(self.rig.deformer) + 1) % len(names)]
        self.rig.set_deformer(nxt)
        self._pending = dict(self.targets)
        self.solve_pending()
        if self.heat_field is not None:
            self._set_heat(self.heat_field if self.heat_field in self.fields() else None)
        self.notify(f"deformer: {nxt}")
        return nxt

    def turn_twist(self, degrees: float) -> float | None:
        """Add ``degrees`` to the selected chain's twist at its tip, re-solve; the new end angle.

        The twist runs from its start angle at the chain's root to this end angle at its tip
        (see :mod:`rigkit.rig.twist`); None when this rig or chain cannot twist.
        """
        set_twist = getattr(self.rig, "set_twist", None)
        if self.baked or set_twist is None or not self.chains:
            self.notify("this rig has no twist to change")
            return None
        if self.exporting:  # the bake in the background reads the rig's chains: keep them
            self.notify("wait for the export to finish to change the twist")
            return None
        name = self.chains[self.selected]
        now = self.rig.binding(name).spec.twist or TwistSpec()
        end = now.end + degrees
        before = self._edit()
        try:
            set_twist(name, dataclasses.replace(now, end=end))
        except RigError as exc:
            self.notify(str(exc))
            return None
        self._push_undo(before)
        self._pending = dict(self.targets)
        self.solve_pending()
        self.notify(f"twist of {name}: {now.start:g}° at the root → {end:g}° at the tip")
        return end

    def toggle_stretch(self) -> bool:
        """Turn the selected chain's stretch on or off and re-solve at the same targets; whether it is on.

        On, a target beyond reach stretches the chain's bones (the rig file's ``stretch``
        settings, else the defaults); the status line shows the chain's stretch factor.
        """
        if self.baked or not self.chains or not hasattr(self.rig, "set_stretch"):
            self.notify("this rig has no stretch to toggle")
            return False
        if self.exporting:  # the bake in the background reads the chains' settings: keep them
            self.notify("wait for the export to finish to toggle stretch")
            return self.rig.stretch_of(self.chains[self.selected]) is not None
        name = self.chains[self.selected]
        on = self.rig.stretch_of(name) is None
        before = self._edit()
        try:
            self.rig.set_stretch(name, on)
        except RigkitError as exc:
            self.notify(str(exc))
            return False
        self._push_undo(before)
        self._pending = dict(self.targets)
        self.solve_pending(warm=False)
        self._update_guides()  # the reach sphere grows to the stretch limit
        self.notify(f"stretch {'on' if on else 'off'}: chain {name}")
        return on

    def cycle_heat(self) -> str | None:
        """Show the next heat-map field (after the last one: none); its name or None."""
        if not self.fields():
            self.notify("no heat-map fields here")
            return None
        names = [None, *self.fields()]
        i = names.index(self.heat_field) if self.heat_field in names else 0
        self._set_heat(names[(i + 1) % len(names)])
        return self.heat_field

    def reset_pose(self) -> None:
        """Every target back to rest (undoable)."""
        if self.baked:
            self.seek(0.0)
            return
        self.set_targets({k: np.array(v, float) for k, v in self._rest_targets().items()})
        self.notify("pose reset (Ctrl+Z undoes)")

    def _rest_targets(self) -> dict[str, np.ndarray]:
        rest = getattr(self.rig, "rest_targets", None)
        if rest is not None:
            return dict(rest)
        return {self.chains[0]: np.asarray(self.rig.rest_target, float)}

    # -- timeline --------------------------------------------------------------------------
    @property
    def duration(self) -> float:
        """Length of the take on the timeline (recorded or baked), seconds."""
        if self.baked:
            return float(self.rig.take.duration)
        return self.track_times[-1] if self.track_times else 0.0

    def toggle_recording(self) -> bool:
        """Start or stop recording the targets; whether now recording.

        The take starts at the first drag after C, not at the key press: the wait before
        the first move is not part of it.
        """
        if self.baked:
            self.notify("a baked file plays; it cannot record")
            return False
        self.recording = not self.recording
        if self.recording:
            self.playing = False
            self.track_times, self.track_targets = [], []
            self._record_t0 = None
            self.notify("recording: drag a target (the take starts with the drag); C stops")
        else:
            self.trim = [0.0, self.duration]
            self.time = self.duration
            self.notify(f"recorded {len(self.track_times)} samples, {self.duration:.2f} s; Space plays, E exports")
        self._layout()
        return self.recording

    def _record(self, targets: dict[str, np.ndarray]) -> None:
        now = time.perf_counter()
        if self._record_t0 is None:
            self._record_t0, self._record_last = now, now
        gap = now - self._record_last
        if gap > MAX_IDLE_GAP:  # a long pause between drags is cut to MAX_IDLE_GAP
            self._record_t0 += gap - MAX_IDLE_GAP
        self._record_last = now
        t = now - self._record_t0
        if self.track_times:  # strictly increasing times, as glTF samplers require
            t = max(t, self.track_times[-1] + 1e-3)
        self.track_times.append(t)
        self.track_targets.append({k: np.array(v, float) for k, v in targets.items()})
        self.time = t

    def _recorded_tracks(self, trim: bool = True) -> dict[str, Track]:
        times = np.array(self.track_times)
        tracks = {}
        for name in self.chains:
            p = np.array([s[name] for s in self.track_targets])
            t, q = trimmed(times, p, *self.trim) if trim else (times, p)
            if len(t) == 1:
                t, q = np.array([0.0, 1e-3]), np.repeat(q, 2, 0)
            tracks[name] = Track(t, q, "linear")
        return tracks

    def seek(self, t: float) -> None:
        """Show the take at ``t`` seconds (clamped to the take)."""
        t = float(np.clip(t, 0.0, self.duration))
        self.time = t
        if self.baked:
            self._show(self.rig.at(t))
        elif len(self.track_times) >= 2:
            tracks = self._recorded_tracks(trim=False)
            self.set_targets({k: tr.at(t) for k, tr in tracks.items()}, undoable=False)
        self._layout()

    def toggle_play(self) -> bool:
        """Play the take from the playhead (from the in-point at its end); whether playing."""
        if self.duration <= 0:
            self.notify("no take: press C, drag, press C (or open a baked .glb)")
            return False
        self.playing = not self.playing
        if self.playing:
            self.recording = False
            if self.time >= self.trim[1] - 1e-9 or self.time < self.trim[0]:
                self.seek(self.trim[0])
        self.notify("playing" if self.playing else f"paused at {self.time:.2f} s")
        self._set_ticking()
        return self.playing

    def set_trim(self, end: int) -> None:
        """Trim the take's in (``end`` 0) or out (1) point to the playhead."""
        if self.duration <= 0:
            self.notify("no take to trim")
            return
        t = self.time
        if end == 0:
            self.trim[0] = min(t, self.trim[1])
        else:
            self.trim[1] = max(t, self.trim[0])
        self.notify(f"take trimmed to {self.trim[0]:.2f}–{self.trim[1]:.2f} s")
        self._layout()

    def _bar_time(self, x: float) -> float:
        w, _ = self.get_size()
        return float(np.clip((x - 10) / max(w - 20, 1), 0.0, 1.0)) * self.duration

    # -- export in the background ------------------------------------------------------------
    def export_recording(self, path: str | os.PathLike | None = None, *, wait: bool = False) -> Path | None:
        """Bake the recorded take (its trimmed part) and export it as GLB, in a background thread.

        The window keeps drawing and answering while the thread bakes (the per-frame kernels
        release the GIL); the progress bar shows how far it is. Returns the file it will
        write (None when there is nothing to export). ``wait`` joins the thread.
        """
        if self.baked:
            self.notify("this is a baked file already")
            return None
        if self.exporting:
            self.notify("an export is running")
            return None
        if len(self.track_times) < 2:
            self.notify("nothing recorded: press C, drag a target, press C")
            return None
        self.recording = False
        tracks = self._recorded_tracks()
        path = Path(path) if path is not None else _unique(self.out_dir, "rigkit-take", ".glb")
        self.exporting, self.export_progress, self.frames_during_export = True, 0.0, 0
        self._export_result = None
        encoding, fps, rig = self.encoding, self.fps, self.rig

        def work() -> None:
            try:
                frames = rig.bake(tracks, fps=fps, progress=self._progress)
                rig.export(path, frames, encoding=encoding)
                self._export_result = ("ok", path)
            except RigkitError as exc:
                self._export_result = ("error", exc)
            except Exception as exc:  # a bug must reach the user, not die silently in the thread
                self._export_result = ("error", f"{type(exc).__name__}: {exc}")

        self._export_thread = threading.Thread(target=work, name="rigkit-export", daemon=True)
        self._export_thread.start()
        self._layout()
        self.notify(f"exporting {path.name} ({encoding}, {fps:g} fps) in the background …", 60.0)
        self._set_ticking()
        if wait:
            self.finish_export()
        return path

    def finish_export(self) -> Path | None:
        """Wait for a running export to end; the file it wrote (None: none, or it failed)."""
        thread = self._export_thread
        if thread is not None:
            thread.join()
            self._check_export()
        return self.last_export

    def _progress(self, done: int, total: int) -> None:
        self.export_progress = done / max(total, 1)

    def _check_export(self) -> None:
        if self._export_thread is None or self._export_thread.is_alive():
            self._layout()
            return
        self._export_thread = None
        self.exporting = False
        result = self._export_result
        if result is not None and result[0] == "ok":
            self.last_export = Path(result[1])
            self.notify(f"exported {self.last_export}")
        elif result is not None:
            self.notify(f"export failed: {result[1]}", 10.0)
        self._layout()
        self._set_ticking()

    def cycle_encoding(self) -> str:
        """The next glTF encoding for E (the rig file's choices: auto, morph, pca, skin, skin+morph)."""
        self.encoding = (
            ENCODINGS[(ENCODINGS.index(self.encoding) + 1) % len(ENCODINGS)]
            if self.encoding in ENCODINGS
            else ENCODINGS[0]
        )
        self.notify(f"export encoding: {self.encoding}")
        return self.encoding

    def cycle_fps(self) -> float:
        """The next frame rate for E (24, 30, 60)."""
        i = FPS_CHOICES.index(self.fps) if self.fps in FPS_CHOICES else -1
        self.fps = FPS_CHOICES[(i + 1) % len(FPS_CHOICES)]
        self.notify(f"export frame rate: {self.fps:g} fps")
        return self.fps

    # -- camera ----------------------------------------------------------------------------
    def frame_pose(self) -> None:
        """Frame the mesh as it is posed now (not the rest mesh: a raised limb stays in view)."""
        self.camera.frame_points(self.pose.positions)
        self.notify("framed the pose")

    def frame_take(self) -> None:
        """Frame every frame of the take (recorded or baked), or the pose when there is none."""
        if self.baked:
            times = np.linspace(0.0, self.duration, 16)
            frames = [self.rig.take.snapshot(float(t)).positions for t in times]
        elif len(self.track_times) >= 2:
            tracks = self._recorded_tracks(trim=False)
            warm = None
            frames = []
            for t in np.linspace(0.0, self.duration, 12):
                warm = self.rig.pose({k: tr.at(t) for k, tr in tracks.items()}, warm=warm)
                frames.append(np.array(warm.positions))
        else:
            self.frame_pose()
            return
        self.camera.frame_points(np.concatenate([self.pose.positions, *frames]))
        self.notify("framed the whole take")

    def view_preset(self, name: str) -> None:
        """Look from a preset direction (front, side, top …) at the posed character."""
        self.camera.set_view(name)
        self.camera.frame_points(self.pose.positions)
        self._update_guides()
        self.notify(f"view: {name}")

    # -- pictures --------------------------------------------------------------------------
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
        self._message = text
        self._note.text = text
        pyglet.clock.unschedule(self._expire)
        pyglet.clock.schedule_once(self._expire, seconds)
        self.invalidate()

    def _expire(self, dt: float) -> None:
        self._message, self._note.text = "", ""
        self.invalidate()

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

    def status_text(self) -> str:
        """The status line: timing, the selected chain and its IK error, deformer, take."""
        draw_ms = 1e3 * self.frame_times[-1] if self.frame_times else 0.0
        parts = [f"draw {draw_ms:5.1f} ms  solve {self.compute_ms:5.2f} ms"]
        if self.chains:
            c = self.pose.chains[self.selected]
            reach = "  OUT OF REACH (T snaps)" if self._out_of_reach(self.selected) else ""
            parts.append(f"chain {c.name} [{self.selected + 1}/{len(self.chains)}]  IK error {c.error:.3g}{reach}")
            if hasattr(self.rig, "stretch_of") and self.rig.stretch_of(c.name) is not None:
                parts.append(f"stretch x{getattr(c, 'scale', 1.0):.3f}")
            parts.append(f"deformer {self.rig.deformer}")
        if self.recording:
            parts.append("● REC")
        parts.append(f"export {self.encoding} {self.fps:g} fps")
        return "   ".join(parts)

    def on_draw(self) -> None:
        """Draw a frame: solve pending targets, the scene, then the status, bars and help."""
        now = time.perf_counter()
        self.frames += 1
        if self.exporting:
            self.frames_during_export += 1
            self._ex_fill.width = 240 * self.export_progress
        self.solve_pending()
        w, h = self.get_framebuffer_size()
        self._draw_scene(w, h)
        gl.glViewport(0, 0, w, h)
        gl.glDisable(gl.GL_DEPTH_TEST)
        # pyglet's text layout costs ~10-20 ms on a loaded machine: the status line changes
        # only when its text does, and during a drag at most 4 times a second (the drag's
        # end redraws it).
        text = self.status_text()
        if text != self._status.text and (self._drag is None or now - self._status_at > 0.25):
            self._status.text = text
            self._status_at = now
        self._batch.draw()
        gl.glEnable(gl.GL_DEPTH_TEST)
        self.frame_times.append(time.perf_counter() - now)
        del self.frame_times[:-600]

    def _layout(self) -> None:
        """Place and show/hide the help box, the colour bar, the timeline and the progress bar."""
        w, h = self.get_size()
        self._help.visible = self._help_bg.visible = self.show_help
        self._help_bg.width = self._help.content_width + 16
        self._help_bg.height = self._help.content_height + 14
        self._help_bg.x = 6
        self._help_bg.y = h - 6 - self._help_bg.height
        self._help.x, self._help.y = self._help_bg.x + 8, h - 13

        heat = self.heat_field is not None
        for item in (self._bar, self._bar_frame, self._bar_hi, self._bar_lo, self._bar_name):
            item.visible = heat
        if heat:
            bh = max(min(h - 120, 260), 40)
            x, y = w - 40, (h - bh) // 2
            self._bar.update(x=x, y=y, scale_x=18, scale_y=bh / 256)
            self._bar_frame.x, self._bar_frame.y, self._bar_frame.width, self._bar_frame.height = (
                x - 3,
                y - 3,
                24,
                bh + 6,
            )
            lo, hi = self.heat_range
            self._bar_hi.text, self._bar_lo.text = f"{hi:.3g}", f"{lo:.3g}"
            self._bar_hi.x = self._bar_lo.x = x - 50
            self._bar_hi.y, self._bar_lo.y = y + bh, y
            self._bar_name.text = field_label(self.heat_field or "")
            self._bar_name.x, self._bar_name.y = w - 10, y + bh + 12

        timeline = self.duration > 0 and not self.recording
        for item in (self._tl_bg, self._tl_fill, self._tl_in, self._tl_out, self._tl_head, self._tl_text):
            item.visible = timeline
        bar_y = 46
        if timeline:
            x0, span = 10, max(w - 20, 1)
            d = self.duration

            def px(t: float) -> float:
                return x0 + span * t / d

            self._tl_bg.x, self._tl_bg.y, self._tl_bg.width = x0, bar_y, span
            self._tl_fill.x, self._tl_fill.y = px(self.trim[0]), bar_y
            self._tl_fill.width = max(px(self.time) - px(self.trim[0]), 0)
            self._tl_in.x, self._tl_in.y = px(self.trim[0]) - 1, bar_y
            self._tl_out.x, self._tl_out.y = px(self.trim[1]) - 2, bar_y
            self._tl_head.x, self._tl_head.y = px(self.time) - 1, bar_y - 3
            self._tl_text.text = f"{self.time:6.2f} / {d:.2f} s   trim {self.trim[0]:.2f}–{self.trim[1]:.2f}"
            self._tl_text.x, self._tl_text.y = x0 + 6, bar_y + BAR_HEIGHT / 2

        self._ex_bg.visible = self._ex_fill.visible = self.exporting
        if self.exporting:
            self._ex_bg.x, self._ex_bg.y, self._ex_bg.width = w - 250, h - 18, 240
            self._ex_fill.x, self._ex_fill.y = w - 250, h - 18
            self._ex_fill.width = 240 * self.export_progress
        self.invalidate()

    def on_resize(self, width: int, height: int) -> None:
        """Follow a window resize: the camera's aspect and the HUD's places."""
        super().on_resize(width, height)
        self.camera.resize(width, height)
        self._layout()

    def on_expose(self) -> None:
        """The window was uncovered: draw it again."""
        self.invalidate()

    # -- events ------------------------------------------------------------------------
    def handle_at(self, x: float, y: float) -> int | None:
        """The chain whose target handle is at window point (x, y) (the nearest), or None."""
        if self.pose is None or not self.pose.chains:
            return None
        pts = np.array([c.target for c in self.pose.chains], float)
        xy, depth = self.camera.project(pts)
        d = np.hypot(xy[:, 0] - x, xy[:, 1] - y)
        d[~np.all(np.isfinite(xy), 1) | (np.abs(depth) > 1)] = np.inf
        i = int(np.argmin(d))
        size = TARGET_SIZE * (1.0 if i == self.selected else 0.8)
        return i if d[i] <= size / 2 + PICK_SLACK else None

    def _in_timeline(self, y: float) -> bool:
        return self.duration > 0 and not self.recording and 46 <= y <= 46 + BAR_HEIGHT

    def on_mouse_press(self, x: int, y: int, button: int, modifiers: int) -> None:
        """Start a drag: a target (on its handle), the playhead (on the timeline), an orbit or a pan."""
        hit = self.handle_at(x, y) if button == mouse.LEFT else None
        if button == mouse.LEFT and self._in_timeline(y):
            self._drag = "scrub"
            self.playing = False
            self.seek(self._bar_time(x))
        elif hit is not None:
            if hit != self.selected:
                self.select(hit)
            self.playing = False  # a hand on a target stops the playback
            self._set_ticking()
            self._drag = "target"
            self._drag_start = self.target.copy()
            self._drag_before = self._edit()
            self._plane = (self.target.copy(), self.camera.forward)
            if self.recording:
                self._record(self.targets)
            self._update_handles()
        elif button == mouse.LEFT and not modifiers & key.MOD_SHIFT:
            self._drag = "orbit"
        elif button in (mouse.LEFT, mouse.RIGHT, mouse.MIDDLE):
            self._drag = "pan"

    def _held_axis(self) -> int | None:
        for i, k in enumerate((key.X, key.Y, key.Z)):
            if self.keys[k]:
                return i
        return None

    def on_mouse_drag(self, x: int, y: int, dx: int, dy: int, buttons: int, modifiers: int) -> None:
        """Move the target (in its drag plane, along a held axis, or in depth), scrub, orbit or pan."""
        if self._drag == "target" and self._plane is not None and self._drag_start is not None:
            name = self.chains[self.selected]
            current = (self._pending or self.targets)[name]
            axis = self._held_axis()
            if axis != self._axis:  # a new constraint starts from where the target is now
                self._axis = axis
                self._drag_start = current.copy()
                self._plane = (current.copy(), self.camera.forward)
            origin, direction = self.camera.ray(x, y)
            p: np.ndarray | None
            if (
                modifiers & key.MOD_CTRL
            ):  # depth: along the eye's ray through the target (it stays under the cursor), up = away
                ray = current - self.camera.eye
                depth = float(np.linalg.norm(ray))
                step = 2 * depth * math.tan(self.camera.fov_y / 2) / self.camera.height
                p = current + ray / depth * dy * step
                self._plane = (p.copy(), self.camera.forward)
            elif axis is not None:  # the point of the axis line nearest the mouse ray
                a = np.eye(3)[axis]
                w0 = self._drag_start - origin
                b, d, e = float(a @ direction), float(a @ w0), float(direction @ w0)
                denom = 1.0 - b * b
                if denom < 1e-9:  # looking along the axis: it cannot be dragged on screen
                    return
                s = (b * e - d) / denom
                p = self._drag_start + s * a
            else:
                p = ray_plane(origin, direction, *self._plane)
            if p is not None:
                self._pending = {**self.targets, name: p}
                self.targets = dict(self._pending)
                if self.recording:
                    self._record(self.targets)
                self._update_guides()
                self.invalidate()
        elif self._drag == "scrub":
            self.seek(self._bar_time(x))
        elif self._drag == "orbit":
            self.camera.orbit(dx, dy)
            self._update_guides()
            self.invalidate()
        elif self._drag == "pan":
            self.camera.pan(dx, dy)
            self.invalidate()

    def on_mouse_release(self, x: int, y: int, button: int, modifiers: int) -> None:
        """End a drag (a target drag is solved at once and becomes one undo step)."""
        was = self._drag
        self._drag, self._plane, self._axis = None, None, None
        if was == "target":
            self.solve_pending()
            if self._shadow_dirty:
                self.scene.set_shadow(self.pose.positions)
                self._shadow_dirty = False
            before = self._drag_before
            if before is not None and not before.same_targets(self.targets):
                self._push_undo(before)
            self._drag_before = None
            self._hover = self.handle_at(x, y)
            self._update_handles()
            self.invalidate()

    def on_mouse_motion(self, x: int, y: int, dx: int, dy: int) -> None:
        """Highlight a target handle while the pointer is over it."""
        hover = self.handle_at(x, y)
        if hover != self._hover:  # upload only on change
            self._hover = hover  # highlight only: a click selects
            self._update_handles()
            self.invalidate()

    def on_mouse_scroll(self, x: int, y: int, scroll_x: float, scroll_y: float) -> None:
        """Zoom the camera."""
        self.camera.zoom(scroll_y)
        self.invalidate()

    def _toggle(self, attr: str, label: str) -> None:
        setattr(self, attr, not getattr(self, attr))
        self.notify(f"{label} {'on' if getattr(self, attr) else 'off'}")

    def on_key_press(self, symbol: int, modifiers: int) -> bool:
        """Run the key's action (see ``HELP``); every key gives visible feedback."""
        ctrl, shift = bool(modifiers & key.MOD_CTRL), bool(modifiers & key.MOD_SHIFT)
        views = {
            key._1: "front",
            key.NUM_1: "front",
            key._3: "side",
            key.NUM_3: "side",
            key._7: "top",
            key.NUM_7: "top",
        }
        opposite = {"front": "back", "side": "left", "top": "bottom"}
        if symbol in (key.ESCAPE, key.Q):
            self.close()
        elif ctrl and symbol == key.Z:
            self.redo() if shift else self.undo()
        elif ctrl and symbol == key.Y:
            self.redo()
        elif symbol in views:
            self.view_preset(opposite[views[symbol]] if ctrl else views[symbol])
        elif symbol in (key.X, key.Y, key.Z):
            if self._drag != "target":
                self.notify(
                    f"hold {chr(symbol).upper()} while dragging a target to move it along {chr(symbol).upper()}"
                )
        elif symbol == key.V:
            self.turn_twist(-TWIST_STEP if shift else TWIST_STEP)
        elif symbol == key.D:
            self.cycle_deformer()
        elif symbol == key.M:
            self.cycle_heat()
        elif symbol == key.W:
            self._toggle("wireframe", "wireframe")
        elif symbol == key.K:
            self._toggle("skeleton", "skeleton")
        elif symbol == key.J:
            self._toggle("show_cones", "joint cones and hinges")
            self._update_guides()
        elif symbol == key.O:
            self._toggle("show_reach", "reach sphere")
            self._update_guides()
        elif symbol == key.G:
            on = not (self.scene.show_ground or self.scene.show_grid)
            self.scene.show_ground = self.scene.show_grid = on
            self.notify(f"ground and grid {'on' if on else 'off'}")
        elif symbol == key.R:
            self.reset_pose()
        elif symbol == key.T:
            self.snap_to_tip()
        elif symbol == key.S:
            self.toggle_stretch()
        elif symbol == key.TAB:
            self.select(self.selected + (-1 if shift else 1))
        elif symbol == key.C:
            self.toggle_recording()
        elif symbol == key.SPACE:
            self.toggle_play()
        elif symbol in (key.LEFT, key.RIGHT):
            self.playing = False
            self.seek(self.time + (1 if symbol == key.RIGHT else -1) / self.fps)
            self.notify(f"{self.time:.3f} s")
        elif symbol in (key.HOME, key.END):
            self.playing = False
            self.seek(self.trim[0] if symbol == key.HOME else self.trim[1])
            self.notify(f"{self.time:.3f} s")
        elif symbol in (key.BRACKETLEFT, key.BRACKETRIGHT):
            self.set_trim(0 if symbol == key.BRACKETLEFT else 1)
        elif symbol == key.E:
            self.export_recording()
        elif symbol == key.N:
            self.cycle_encoding()
        elif symbol == key.B:
            self.cycle_fps()
        elif symbol == key.P:
            self.screenshot()
        elif symbol == key.F:
            self.frame_take() if shift else self.frame_pose()
        elif symbol in (key.H, key.F1):
            self.show_help = not self.show_help
            self._layout()
            self.notify(f"help {'shown' if self.show_help else 'hidden (H or F1 shows it)'}")
        elif symbol not in (key.LSHIFT, key.RSHIFT, key.LCTRL, key.RCTRL, key.LALT, key.RALT):
            self.notify(f"{key.symbol_string(symbol)}: no action (H lists the keys)")
        return pyglet.event.EVENT_HANDLED  # keep pyglet's default Esc handling out of it

    def state(self) -> dict:
        """A JSON-able summary of what is shown (for scripts and the outside-in tests)."""
        pose = self.pose
        chains = pose.chains
        out = {
            "title": self.caption,
            "baked": self.baked,
            "chains": list(self.chains),
            "selected": self.chains[self.selected] if self.chains else None,
            "targets": {c.name: np.asarray(c.target, float).tolist() for c in chains},
            "errors": {c.name: float(c.error) for c in chains},
            "window_size": list(self.get_size()),
            "max_displacement": float(np.abs(np.asarray(pose.positions) - self.rig.rest_positions).max()),
            "deformer": self.rig.deformer,
            "stretch": {c.name: float(getattr(c, "scale", 1.0)) for c in chains},
            "heat_field": self.heat_field,
            "wireframe": self.wireframe,
            "skeleton": self.skeleton,
            "grid": self.scene.show_grid,
            "ground": self.scene.show_ground,
            "help": self.show_help,
            "recording": self.recording,
            "recorded_samples": len(self.track_times),
            "time": self.time,
            "duration": self.duration,
            "trim": list(self.trim),
            "undo": len(self.undo_stack),
            "redo": len(self.redo_stack),
            "encoding": self.encoding,
            "fps": self.fps,
            "exporting": self.exporting,
            "frames_during_export": self.frames_during_export,
            "last_export": None if self.last_export is None else str(self.last_export),
            "last_screenshot": None if self.last_screenshot is None else str(self.last_screenshot),
            "message": self._message,
            "frames": self.frames,
            "solves": self.solves,
            "camera": {
                "center": self.camera.center.tolist(),
                "distance": self.camera.distance,
                "yaw": self.camera.yaw,
                "pitch": self.camera.pitch,
            },
        }
        if chains:
            rest = self._rest_targets()
            out.update(
                target=self.target.tolist(),
                handle_xy=self.camera.project(self.target)[0].tolist(),  # window pixels, y up
                rest_target=np.asarray(rest[self.chains[self.selected]], float).tolist(),
                end_effector=np.asarray(chains[self.selected].points, float)[-1].tolist(),
            )
        return out

    def close(self) -> None:
        """Close the window, keeping the final state first.

        A running export is finished first (its file is written). The state is kept as
        ``final_state`` and written to ``state_path``, however the window closes (Esc, Q,
        the window manager).
        """
        if getattr(self, "_export_thread", None) is not None:
            self.finish_export()
        pyglet.clock.unschedule(self._redraw)
        pyglet.clock.unschedule(self._tick)
        pyglet.clock.unschedule(self._expire)
        if getattr(self, "pose", None) is not None and not hasattr(self, "final_state"):
            self.final_state = self.state()
            if self.state_path is not None:
                write_bytes_atomic(self.state_path, json.dumps(self.final_state, indent=1).encode())
        super().close()


def run(rig: Any = None, **kwargs: Any) -> dict:
    """Open the preview on ``rig`` (or ``take=``) and run until the window closes; returns the final state.

    The loop draws only when something changed (``invalidate``): no timer runs while the
    window is idle.
    """
    window = PreviewWindow(rig, **kwargs)
    window.invalidate()
    pyglet.app.run(None)
    return getattr(window, "final_state", {})
