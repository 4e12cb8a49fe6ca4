"""Orbit camera and picking math for the preview (pure numpy: testable without a display).

World frame as in glTF: right-handed, +Y up. Window coordinates as pyglet reports
them: x to the right, y up, origin at the bottom-left corner, in pixels. A point at
window coordinates (x, y) has normalized device coordinates (2x/w - 1, 2y/h - 1), so
:meth:`OrbitCamera.project` and :meth:`OrbitCamera.ray` are exact inverses.

Matrices are float64 (4, 4) acting on column vectors (``M @ p``), OpenGL clip
conventions (NDC depth in [-1, 1]); GL wants them column-major, i.e. ``M.T.ravel()``.
"""

from __future__ import annotations

import math

import numpy as np

from rigkit.algebra import rigid_matrix
from rigkit.errors import InputError

_UP = np.array([0.0, 1.0, 0.0])

#: view presets: (azimuth, elevation) in degrees
VIEWS = {
    "front": (0.0, 0.0),
    "back": (180.0, 0.0),
    "side": (90.0, 0.0),
    "right": (90.0, 0.0),
    "left": (-90.0, 0.0),
    "top": (0.0, 90.0),
    "bottom": (0.0, -90.0),
}


def parse_view(text: str) -> str | tuple[float, float]:
    """``--camera`` text: a preset name or ``AZ,EL`` degrees (``"30,15"`` → (30.0, 15.0)).

    Examples
    --------
    >>> parse_view("top"), parse_view("30,-15")
    ('top', (30.0, -15.0))
    """
    t = text.strip().lower()
    if t in VIEWS:
        return t
    try:
        az, el = (float(v) for v in t.split(","))
    except ValueError:
        raise InputError(f"--camera: expected one of {', '.join(VIEWS)} or AZ,EL degrees, got {text!r}") from None
    if not (math.isfinite(az) and math.isfinite(el) and -90 <= el <= 90):
        raise InputError(f"--camera: elevation must be within [-90, 90] degrees, got {text!r}")
    return az, el


def look_at(eye: np.ndarray, center: np.ndarray, up: np.ndarray = _UP) -> np.ndarray:
    """View matrix of a camera at ``eye`` looking at ``center`` (gluLookAt)."""
    eye = np.asarray(eye, float)
    f = np.asarray(center, float) - eye
    f /= np.linalg.norm(f)
    s = np.cross(f, up)
    if np.linalg.norm(s) < 1e-12:  # looking straight along `up`: any side vector will do
        s = np.cross(f, [0.0, 0.0, 1.0])
    s /= np.linalg.norm(s)
    u = np.cross(s, f)
    r = np.stack([s, u, -f])
    return rigid_matrix(r, -r @ eye)


def perspective(fov_y: float, aspect: float, near: float, far: float) -> np.ndarray:
    """OpenGL perspective projection (gluPerspective); ``fov_y`` in radians."""
    if not (0 < fov_y < math.pi and aspect > 0 and 0 < near < far):
        raise InputError(f"perspective: bad fov_y={fov_y}, aspect={aspect}, near={near}, far={far}")
    f = 1.0 / math.tan(fov_y / 2)
    m = np.zeros((4, 4))
    m[0, 0] = f / aspect
    m[1, 1] = f
    m[2, 2] = (far + near) / (near - far)
    m[2, 3] = 2 * far * near / (near - far)
    m[3, 2] = -1.0
    return m


def ray_plane(origin: np.ndarray, direction: np.ndarray, point: np.ndarray, normal: np.ndarray) -> np.ndarray | None:
    """Where the ray ``origin + s direction`` (s >= 0) meets the plane through ``point`` with ``normal``.

    ``None`` when the ray is parallel to the plane or points away.
    """
    denom = float(np.dot(direction, normal))
    if abs(denom) < 1e-12:
        return None
    s = float(np.dot(np.asarray(point) - origin, normal)) / denom
    if s < 0:
        return None
    return np.asarray(origin, float) + s * np.asarray(direction, float)


class OrbitCamera:
    """A camera orbiting ``center`` at ``distance``.

    ``yaw`` is about +Y, ``pitch`` above the ground plane (radians). The viewport is
    ``width`` x ``height`` in window pixels.
    """

    def __init__(self, width: int = 1280, height: int = 720, *, fov_y: float = math.radians(40.0)) -> None:
        self.center = np.zeros(3)
        self.distance = 3.0
        self.yaw = math.radians(25.0)
        self.pitch = math.radians(15.0)
        self.fov_y = fov_y
        self.width, self.height = 1, 1
        self.resize(width, height)

    # -- state ---------------------------------------------------------------------
    def resize(self, width: int, height: int) -> None:
        """Set the viewport size in window pixels (at least 1 × 1)."""
        self.width, self.height = max(int(width), 1), max(int(height), 1)

    @property
    def aspect(self) -> float:
        """Viewport width over height."""
        return self.width / self.height

    @property
    def eye(self) -> np.ndarray:
        """(3,) world position of the camera."""
        cp = math.cos(self.pitch)
        offset = np.array([cp * math.sin(self.yaw), math.sin(self.pitch), cp * math.cos(self.yaw)])
        return self.center + self.distance * offset

    @property
    def forward(self) -> np.ndarray:
        """Unit viewing direction (from the eye toward the center)."""
        f = self.center - self.eye
        return f / np.linalg.norm(f)

    @property
    def up(self) -> np.ndarray:
        """Unit screen-up direction: the orbit's own up, well defined looking straight down."""
        sp = math.sin(self.pitch)
        return np.array([-sp * math.sin(self.yaw), math.cos(self.pitch), -sp * math.cos(self.yaw)])

    def view(self) -> np.ndarray:
        """(4, 4) world-to-camera matrix (looking from the eye at the center)."""
        # The orbit's up (not world +Y) keeps the top preset (pitch 90°) oriented like its
        # neighbours instead of spinning with the fallback side vector.
        return look_at(self.eye, self.center, self.up)

    def set_view(self, view: str | tuple[float, float]) -> None:
        """Turn to a preset view or to (azimuth, elevation) in degrees.

        The presets are ``"front"``, ``"back"``, ``"side"`` (= ``"right"``), ``"left"``,
        ``"top"`` and ``"bottom"``. Azimuth 0 looks from +Z (glTF's front) and 90 from +X, as
        Blender's numpad 1 and 3; elevation 90 looks straight down (numpad 7).
        """
        if isinstance(view, str):
            if view not in VIEWS:
                raise InputError(f"camera: unknown view {view!r} (choose from {', '.join(VIEWS)} or AZ,EL)")
            az, el = VIEWS[view]
        else:
            az, el = (float(v) for v in view)
        if not (math.isfinite(az) and math.isfinite(el) and -90 <= el <= 90):
            raise InputError(f"camera: elevation must be in [-90, 90] degrees, got {el}")
        self.yaw, self.pitch = math.radians(az), math.radians(el)

    def projection(self) -> np.ndarray:
        """(4, 4) perspective projection matrix for the viewport."""
        # Near/far follow the distance so depth precision holds at every zoom.
        return perspective(self.fov_y, self.aspect, self.distance * 0.01, self.distance * 100.0)

    def view_projection(self) -> np.ndarray:
        """(4, 4) world-to-clip matrix, ``projection() @ view()``."""
        return self.projection() @ self.view()

    # -- framing and motion ---------------------------------------------------------
    def frame(self, lo: np.ndarray, hi: np.ndarray, margin: float = 0.8) -> None:
        """Frame the box [lo, hi]: every corner in view (see :meth:`frame_points`)."""
        lo, hi = np.asarray(lo, float), np.asarray(hi, float)
        corners = np.array([[a, b, c] for a in (lo[0], hi[0]) for b in (lo[1], hi[1]) for c in (lo[2], hi[2])])
        self.frame_points(corners, margin)

    def frame_points(self, points: np.ndarray, margin: float = 0.8, *, max_points: int = 4096) -> None:
        """Aim at ``points`` and move to the nearest distance at which all are in view.

        All points fall within ``margin`` of the half-width and half-height; the view
        direction is kept.

        A point at (x, y) across and z toward the eye from the center is in view when
        |x| ≤ m (d − z) tan(fov_x/2) and |y| ≤ m (d − z) tan(fov_y/2), so the distance is
        the largest of z + |x| / (m tan(fov_x/2)) and z + |y| / (m tan(fov_y/2)). The
        center then moves (across the view) to the middle of the points' extent as seen
        in the view, and the distance is solved again. Large sets are subsampled evenly.
        """
        p = np.asarray(points, float).reshape(-1, 3)
        if len(p) == 0 or not np.all(np.isfinite(p)):
            raise InputError("frame: the points are empty or not finite")
        if len(p) > max_points:
            p = p[np.linspace(0, len(p) - 1, max_points).astype(int)]
        lo, hi = p.min(0), p.max(0)
        size = max(float(np.linalg.norm(hi - lo)), 1e-6)
        self.center = (lo + hi) / 2
        self.distance = 1.0
        v = self.view()[:3, :3]  # rows: right, up, backward (toward the eye)
        ty = margin * math.tan(self.fov_y / 2)
        tx = ty * self.aspect

        def distance() -> tuple[float, np.ndarray]:
            rel = (p - self.center) @ v.T
            need = np.maximum(rel[:, 2] + np.abs(rel[:, 0]) / tx, rel[:, 2] + np.abs(rel[:, 1]) / ty)
            # and clear of the points, even for a flat set seen edge-on
            return max(float(need.max()), float(rel[:, 2].max()) + 0.05 * size, 0.05 * size), rel

        for _ in range(2):  # center the points' extent in the view (tangents off the axis)
            d, rel = distance()
            depth = d - rel[:, 2]
            ax, ay = rel[:, 0] / depth, rel[:, 1] / depth
            self.center = self.center + d * np.array([(ax.max() + ax.min()) / 2, (ay.max() + ay.min()) / 2, 0.0]) @ v
        self.distance = distance()[0]

    def look_broadside(self, points: np.ndarray, angle: float = math.radians(35.0)) -> None:
        """Turn (yaw only) to see an elongated shape from its side, ``angle`` toward its front.

        The long horizontal axis a is the principal direction of the points' (x, z) spread;
        the eye goes to the side n ⟂ a, turned by ``angle`` toward the end of a that faces
        +Z (glTF's front). Seen along its length a long character is foreshortened; from
        the side it fills a wide view. Shapes without a clear long axis keep the yaw.
        """
        p = np.asarray(points, float).reshape(-1, 3)
        if len(p) > 4096:
            p = p[np.linspace(0, len(p) - 1, 4096).astype(int)]
        xz = p[:, [0, 2]] - p[:, [0, 2]].mean(0)
        evals, evecs = np.linalg.eigh(xz.T @ xz)
        if not np.all(np.isfinite(evals)) or evals[1] < 1.44 * max(evals[0], 1e-300):  # extent ratio < 1.2
            return
        ax, az = evecs[:, 1]
        if az < 0 or (az == 0 and ax < 0):
            ax, az = -ax, -az
        nx, nz = az, -ax  # perpendicular, on the +x side
        if nx < 0:
            nx, nz = -nx, -nz
        ex, ez = math.cos(angle) * nx + math.sin(angle) * ax, math.cos(angle) * nz + math.sin(angle) * az
        self.yaw = math.atan2(ex, ez)

    def frame_take(
        self, rest: np.ndarray, frames: list[np.ndarray], view: str | tuple[float, float] | None = None
    ) -> None:
        """Aim once for a whole take, every frame in view.

        The view is ``view`` (default: broadside to ``rest``); every vertex of every frame in
        ``frames`` (each (V, 3)) and of the rest shape is framed.

        One camera for the take makes its frames comparable (a flipbook does not jump).
        """
        if view is None:
            self.look_broadside(rest)
        else:
            self.set_view(view)
        pts = [np.asarray(rest, float).reshape(-1, 3)] + [np.asarray(f, float).reshape(-1, 3) for f in frames]
        per = max(4096 // len(pts), 64)  # subsample each frame evenly: same weight per frame
        self.frame_points(np.concatenate([p[np.linspace(0, len(p) - 1, min(per, len(p))).astype(int)] for p in pts]))

    def orbit(self, dx: float, dy: float, speed: float = 0.01) -> None:
        """Rotate about the center by a mouse motion of (dx, dy) pixels."""
        self.yaw -= dx * speed
        limit = math.radians(89.0)
        self.pitch = min(max(self.pitch - dy * speed, -limit), limit)

    def pixel_size(self) -> float:
        """World length of one pixel at the center's depth."""
        return 2 * self.distance * math.tan(self.fov_y / 2) / self.height

    def pan(self, dx: float, dy: float) -> None:
        """Move the center so the scene follows a mouse motion of (dx, dy) pixels."""
        v = self.view()
        right, up = v[0, :3], v[1, :3]
        self.center = self.center - self.pixel_size() * (dx * right + dy * up)

    def zoom(self, steps: float, factor: float = 0.9) -> None:
        """Move toward the center by ``factor`` per wheel step (positive = closer)."""
        self.distance = float(np.clip(self.distance * factor**steps, 1e-4, 1e6))

    # -- picking ---------------------------------------------------------------------
    def project(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Window coordinates (..., 2) and NDC depth (...) of world points (..., 3).

        Points behind the eye get NaN coordinates.
        """
        p = np.asarray(points, float)
        clip = p @ self.view_projection()[:, :3].T + self.view_projection()[:, 3]
        w = clip[..., 3]
        with np.errstate(divide="ignore", invalid="ignore"):
            ndc = clip[..., :3] / np.where(w > 1e-12, w, np.nan)[..., None]
        xy = np.stack([(ndc[..., 0] + 1) * 0.5 * self.width, (ndc[..., 1] + 1) * 0.5 * self.height], -1)
        return xy, ndc[..., 2]

    def ray(self, x: float, y: float) -> tuple[np.ndarray, np.ndarray]:
        """Ray (origin at the eye, unit direction) through window point (x, y)."""
        inv = np.linalg.inv(self.view_projection())
        ndc = np.array([2 * x / self.width - 1, 2 * y / self.height - 1, 1.0, 1.0])
        far = inv @ ndc
        origin = self.eye
        d = far[:3] / far[3] - origin
        return origin, d / np.linalg.norm(d)

    def drag_point(self, x: float, y: float, anchor: np.ndarray) -> np.ndarray | None:
        """The point under window (x, y) on the camera-facing plane through ``anchor``."""
        origin, direction = self.ray(x, y)
        return ray_plane(origin, direction, anchor, self.forward)
