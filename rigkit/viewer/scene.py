"""GPU side of the preview: buffers, vertex arrays and the draw calls (needs a GL context).

Every upload goes from numpy straight into the mapped GL buffer (``np.frombuffer`` on the
mapped pointer; float64 → float32 conversion happens in that one copy), never element by
element in Python. What does not change is uploaded once: faces, UVs, the texture, the
ground grid; the heat-map scalars only when the shown field changes; positions and
normals only when the pose changes.
"""

from __future__ import annotations

import ctypes
from typing import Any, overload

import numpy as np
from numpy.typing import DTypeLike
from pyglet import gl
from pyglet.graphics.shader import Shader, ShaderException, ShaderProgram

from rigkit.errors import InputError, ViewerError
from rigkit.viewer import shaders
from rigkit.viewer.overlay import (
    BACKGROUND,
    JOINT,
    JOINT_SIZE,
    MATERIAL,
    TARGET,
    TARGET_ACTIVE,
    TARGET_SIZE,
    WIRE,
    contact_shadow,
    cull_side,
    grid_lines,
    ground_extent,
    key_frames,
    overlay_lines,
)

# Mesh fragment shader modes.
MODE_MATERIAL, MODE_TEXTURE, MODE_HEAT, MODE_FLAT = 0, 1, 2, 3


class Buffer:
    """One GL buffer object written from numpy through its mapped memory."""

    def __init__(self, dtype: DTypeLike = np.float32, usage: int = gl.GL_DYNAMIC_DRAW) -> None:
        ident = gl.GLuint()
        gl.glGenBuffers(1, ctypes.byref(ident))
        self.id = ident.value
        self.dtype = np.dtype(dtype)
        self.usage = usage
        self.capacity = 0
        self.count = 0  # elements of dtype last written

    def write(self, data: np.ndarray) -> None:
        """Replace the contents with ``data`` (any shape, converted to ``dtype`` on the copy)."""
        data = np.asarray(data)
        nbytes = data.size * self.dtype.itemsize
        # The copy-write binding point leaves the array and element bindings alone.
        gl.glBindBuffer(gl.GL_COPY_WRITE_BUFFER, self.id)
        if nbytes > self.capacity or self.capacity == 0:
            gl.glBufferData(gl.GL_COPY_WRITE_BUFFER, max(nbytes, 4), None, self.usage)
            self.capacity = max(nbytes, 4)
        self.count = data.size
        if nbytes:
            ptr = gl.glMapBufferRange(
                gl.GL_COPY_WRITE_BUFFER, 0, nbytes, gl.GL_MAP_WRITE_BIT | gl.GL_MAP_INVALIDATE_BUFFER_BIT
            )
            if not ptr:
                raise ViewerError("could not map a vertex buffer for writing")
            try:
                # Typing gaps: pyglet declares glMapBufferRange's result a pointer, but ctypes
                # hands back the address as an int; numpy's stubs (before Python 3.12) do not
                # take a ctypes array as a buffer, though it is one.
                mapped = (ctypes.c_char * nbytes).from_address(ptr)  # type: ignore[arg-type]
                np.frombuffer(mapped, dtype=self.dtype).reshape(data.shape)[...] = data  # type: ignore[call-overload]
            finally:
                gl.glUnmapBuffer(gl.GL_COPY_WRITE_BUFFER)
        gl.glBindBuffer(gl.GL_COPY_WRITE_BUFFER, 0)

    def delete(self) -> None:
        """Free the GL buffer (once; later calls do nothing)."""
        if self.id:
            gl.glDeleteBuffers(1, ctypes.byref(gl.GLuint(self.id)))
            self.id = 0


class VertexArray:
    """A vertex array object whose attributes are float buffers at fixed locations."""

    def __init__(self, attributes: dict[int, tuple[Buffer, int]], indices: Buffer | None = None):
        ident = gl.GLuint()
        gl.glGenVertexArrays(1, ctypes.byref(ident))
        self.id = ident.value
        gl.glBindVertexArray(self.id)
        for location, (buffer, components) in attributes.items():
            gl.glBindBuffer(gl.GL_ARRAY_BUFFER, buffer.id)
            gl.glEnableVertexAttribArray(location)
            gl.glVertexAttribPointer(location, components, gl.GL_FLOAT, gl.GL_FALSE, 0, 0)
        if indices is not None:
            gl.glBindBuffer(gl.GL_ELEMENT_ARRAY_BUFFER, indices.id)
        gl.glBindVertexArray(0)
        gl.glBindBuffer(gl.GL_ARRAY_BUFFER, 0)

    def bind(self) -> None:
        """Make this the current vertex array object."""
        gl.glBindVertexArray(self.id)

    def delete(self) -> None:
        """Free the GL vertex array (once; later calls do nothing)."""
        if self.id:
            gl.glDeleteVertexArrays(1, ctypes.byref(gl.GLuint(self.id)))
            self.id = 0


def _program(vertex: str, fragment: str) -> ShaderProgram:
    try:
        return ShaderProgram(Shader(vertex, "vertex"), Shader(fragment, "fragment"))
    except ShaderException as exc:  # pragma: no cover - a driver without GLSL 330
        raise ViewerError(f"shader compilation failed: {exc}") from exc


def _gl_matrix(m: np.ndarray) -> tuple[float, ...]:
    return tuple(np.asarray(m, float).T.ravel())  # GL is column-major


def _texture(image: np.ndarray) -> int:
    image = np.ascontiguousarray(image)
    if image.ndim != 3 or image.shape[2] not in (3, 4) or image.dtype != np.uint8:
        raise InputError(f"texture: expected an (H, W, 3|4) uint8 image, got {image.dtype} {image.shape}")
    if image.shape[2] == 3:
        image = np.concatenate([image, np.full((*image.shape[:2], 1), 255, np.uint8)], axis=2)
    ident = gl.GLuint()
    gl.glGenTextures(1, ctypes.byref(ident))
    gl.glBindTexture(gl.GL_TEXTURE_2D, ident.value)
    gl.glPixelStorei(gl.GL_UNPACK_ALIGNMENT, 1)
    # glTF's UV origin is the image's top-left and row 0 is the top row: uploading rows in
    # file order puts row 0 at t = 0, so UVs are used as they are.
    gl.glTexImage2D(
        gl.GL_TEXTURE_2D,
        0,
        gl.GL_RGBA8,
        image.shape[1],
        image.shape[0],
        0,
        gl.GL_RGBA,
        gl.GL_UNSIGNED_BYTE,
        image.ctypes.data_as(ctypes.POINTER(gl.GLubyte)),
    )
    gl.glGenerateMipmap(gl.GL_TEXTURE_2D)
    gl.glTexParameteri(gl.GL_TEXTURE_2D, gl.GL_TEXTURE_MIN_FILTER, gl.GL_LINEAR_MIPMAP_LINEAR)
    gl.glTexParameteri(gl.GL_TEXTURE_2D, gl.GL_TEXTURE_MAG_FILTER, gl.GL_LINEAR)
    gl.glBindTexture(gl.GL_TEXTURE_2D, 0)
    return ident.value


def _shadow_texture() -> int:
    ident = gl.GLuint()
    gl.glGenTextures(1, ctypes.byref(ident))
    gl.glBindTexture(gl.GL_TEXTURE_2D, ident.value)
    for name, value in (
        (gl.GL_TEXTURE_MIN_FILTER, gl.GL_LINEAR),
        (gl.GL_TEXTURE_MAG_FILTER, gl.GL_LINEAR),
        (gl.GL_TEXTURE_WRAP_S, gl.GL_CLAMP_TO_EDGE),
        (gl.GL_TEXTURE_WRAP_T, gl.GL_CLAMP_TO_EDGE),
    ):
        gl.glTexParameteri(gl.GL_TEXTURE_2D, name, value)
    gl.glBindTexture(gl.GL_TEXTURE_2D, 0)
    return ident.value


def _upload_shadow(texture: int, darkness: np.ndarray) -> None:
    d = np.ascontiguousarray(darkness, np.float32)
    gl.glBindTexture(gl.GL_TEXTURE_2D, texture)
    gl.glPixelStorei(gl.GL_UNPACK_ALIGNMENT, 1)
    gl.glTexImage2D(
        gl.GL_TEXTURE_2D,
        0,
        gl.GL_R32F,
        d.shape[1],
        d.shape[0],
        0,
        gl.GL_RED,
        gl.GL_FLOAT,
        d.ctypes.data_as(ctypes.POINTER(gl.GLfloat)),
    )
    gl.glBindTexture(gl.GL_TEXTURE_2D, 0)


class _Lines:
    def __init__(self, mode: int = gl.GL_LINES) -> None:
        self.positions, self.colors = Buffer(), Buffer()
        self.vao = VertexArray({0: (self.positions, 3), 1: (self.colors, 4)})
        self.mode = mode
        self.count = 0

    def set(self, positions: np.ndarray, colors: np.ndarray) -> None:
        self.positions.write(positions)
        self.colors.write(colors)
        self.count = len(positions)

    def draw(self) -> None:
        if self.count:
            self.vao.bind()
            gl.glDrawArrays(self.mode, 0, self.count)


class _Points:
    def __init__(self) -> None:
        self.positions, self.colors, self.sizes = Buffer(), Buffer(), Buffer()
        self.vao = VertexArray({0: (self.positions, 3), 1: (self.colors, 4), 2: (self.sizes, 1)})
        self.count = 0

    def set(self, positions: np.ndarray, colors: np.ndarray, sizes: np.ndarray) -> None:
        self.positions.write(positions)
        self.colors.write(colors)
        self.sizes.write(sizes)
        self.count = len(positions)

    def draw(self) -> None:
        if self.count:
            self.vao.bind()
            gl.glDrawArrays(gl.GL_POINTS, 0, self.count)


class Scene:
    """The character mesh, the ground grid and the rig overlay on the GPU.

    ``faces`` (F, 3) int, ``rest_positions`` (V, 3) (bounds of the grid and the framing),
    optional ``uvs`` (V, 2) and ``texture`` (H, W, 4) uint8. Call :meth:`set_mesh` with the
    posed positions and normals, :meth:`set_overlay` with the rig's joints, key motors,
    path and target, then :meth:`draw` every frame.
    """

    def __init__(
        self,
        faces: np.ndarray,
        rest_positions: np.ndarray,
        uvs: np.ndarray | None = None,
        texture: np.ndarray | None = None,
        *,
        grid: bool | None = None,
    ):
        faces = np.asarray(faces)
        rest = np.asarray(rest_positions, float)
        if rest.ndim != 2 or rest.shape[1] != 3 or len(rest) == 0:
            raise InputError(f"scene: rest_positions must be (V, 3) with V > 0, got {rest.shape}")
        if faces.ndim != 2 or faces.shape[1] != 3 or (faces.size and (faces.min() < 0 or faces.max() >= len(rest))):
            raise InputError(f"scene: faces must be (F, 3) indices into {len(rest)} vertices")
        if not np.all(np.isfinite(rest)):
            raise InputError("scene: rest_positions hold non-finite values")
        self.vertex_count = len(rest)
        # Closed surfaces skip their hidden side: about half the rasterizer's work on Mesa.
        self.cull = {"back": gl.GL_BACK, "front": gl.GL_FRONT, None: None}[cull_side(rest, faces)]
        self.lo, self.hi = rest.min(0), rest.max(0)
        self.size = float(np.linalg.norm(self.hi - self.lo)) or 1.0

        self.mesh_program = _program(shaders.MESH_VERTEX, shaders.MESH_FRAGMENT)
        self.line_program = _program(shaders.LINE_VERTEX, shaders.LINE_FRAGMENT)
        self.point_program = _program(shaders.POINT_VERTEX, shaders.POINT_FRAGMENT)

        self.positions, self.normals = Buffer(), Buffer()
        self.uvs, self.scalars = Buffer(usage=gl.GL_STATIC_DRAW), Buffer(usage=gl.GL_STATIC_DRAW)
        self.indices = Buffer(np.uint32, usage=gl.GL_STATIC_DRAW)
        self.indices.write(faces.astype(np.uint32, copy=False))
        has_uv = uvs is not None and texture is not None
        self.uvs.write(np.asarray(uvs, float) if has_uv else np.zeros((self.vertex_count, 2)))
        self.scalars.write(np.zeros(self.vertex_count))
        self.texture = _texture(texture) if has_uv and texture is not None else 0
        self.mesh_vao = VertexArray(
            {0: (self.positions, 3), 1: (self.normals, 3), 2: (self.uvs, 2), 3: (self.scalars, 1)}, self.indices
        )
        self.set_mesh(rest, np.tile([0.0, 1.0, 0.0], (self.vertex_count, 1)))

        self.grid = _Lines()
        self.show_grid = (not has_uv) if grid is None else grid
        self.grid.set(*grid_lines(self.lo, self.hi))
        self.overlay_lines = _Lines()
        self.guides = _Lines()  # reach sphere, cones, hinges, axis guide: drawn on demand
        self.points = _Points()
        self._joints = np.zeros((0, 3))
        self._handles = np.zeros((0, 3))
        self._handle_colors = np.zeros((0, 4))
        self._handle_sizes = np.zeros(0)
        self._joint_count = 0
        self._points_dirty = False

        # The ground's contact shadow: a decal on the ground plane under the rest shape,
        # drawn only over the rectangle where it is dark (a software rasterizer pays for
        # every covered pixel).
        self.ground_program = _program(shaders.GROUND_VERTEX, shaders.GROUND_FRAGMENT)
        self.show_ground = True
        self.ground_extent = ground_extent(self.lo, self.hi)
        self.ground_positions, self.ground_uvs = Buffer(), Buffer()
        self.ground_vao = VertexArray({0: (self.ground_positions, 3), 1: (self.ground_uvs, 2)})
        self._shadow_quad = False
        self.shadow_texture = _shadow_texture()
        self.set_shadow(rest)

    # -- uploads ---------------------------------------------------------------------
    def set_mesh(self, positions: np.ndarray, normals: np.ndarray) -> None:
        """Upload posed vertex positions and normals (V, 3) each."""
        if np.shape(positions) != (self.vertex_count, 3) or np.shape(normals) != (self.vertex_count, 3):
            raise InputError(
                f"scene: positions/normals must be ({self.vertex_count}, 3), "
                f"got {np.shape(positions)} and {np.shape(normals)}"
            )
        self.positions.write(positions)
        self.normals.write(normals)

    def set_shadow(self, positions: np.ndarray | None) -> None:
        """Cast the contact shadow of ``positions`` (V, 3) on the ground (None: no shadow)."""
        if positions is None:
            self._shadow_quad = False
            return
        darkness = contact_shadow(positions, self.ground_extent, self.size)
        rows, cols = np.nonzero(darkness > 2e-3)
        self._shadow_quad = len(rows) > 0
        if not self._shadow_quad:
            return
        _upload_shadow(self.shadow_texture, darkness)
        n = darkness.shape[0]
        (u0, u1), (v0, v1) = (cols.min() / n, (cols.max() + 1) / n), (rows.min() / n, (rows.max() + 1) / n)
        cx, cz, half, y = self.ground_extent
        y -= 1e-4 * self.size  # just under the grid and the feet: no z-fighting
        uv = np.array([[u0, v0], [u1, v0], [u1, v1], [u0, v0], [u1, v1], [u0, v1]])
        xyz = np.stack([cx - half + 2 * half * uv[:, 0], np.full(6, y), cz - half + 2 * half * uv[:, 1]], 1)
        self.ground_positions.write(xyz)
        self.ground_uvs.write(uv)  # texture u follows x, v follows z (row = z in contact_shadow)

    def set_guides(self, positions: np.ndarray, colors: np.ndarray) -> None:
        """Upload extra overlay segments (2N, 3) with colors (2N, 4): reach sphere, cones, guides."""
        self.guides.set(np.asarray(positions, float).reshape(-1, 3), np.asarray(colors, float).reshape(-1, 4))

    @overload
    def set_field(self, values: np.ndarray) -> tuple[float, float]: ...

    @overload
    def set_field(self, values: None) -> None: ...

    def set_field(self, values: np.ndarray | None) -> tuple[float, float] | None:
        """Upload a per-vertex scalar field for the heat map, scaled to [0, 1] by its range.

        Returns that range (or None when ``values`` is None).
        """
        if values is None:
            return None
        v = np.asarray(values, float).reshape(-1)
        if len(v) != self.vertex_count:
            raise InputError(f"scene: field has {len(v)} values for {self.vertex_count} vertices")
        finite = np.isfinite(v)
        lo, hi = (float(v[finite].min()), float(v[finite].max())) if finite.any() else (0.0, 1.0)
        scaled = np.where(finite, (v - lo) / (hi - lo) if hi > lo else 0.5, 0.0)
        self.scalars.write(scaled)
        return lo, hi

    def set_overlay(
        self,
        joints: np.ndarray | None = None,
        key_motors: Any = None,
        path: np.ndarray | None = None,
        key_parameters: np.ndarray | None = None,
    ) -> None:
        """Upload the rig overlay: joint chain, key motors and spline path.

        The joint chain is (n+1, 3); the key motors (relative to rest) are drawn at their
        parameters on the path (:func:`~rigkit.viewer.overlay.key_frames`); the spline path
        is (S, 3).
        """
        self.set_overlay_chains([(joints, key_motors, path, key_parameters)])

    def set_overlay_chains(self, chains: list[tuple[Any, Any, Any, Any]]) -> None:
        """Upload the overlay of several chains: (joints, key_motors, path, key_parameters) each."""
        segs, cols, joints_all = [np.zeros((0, 3))], [np.zeros((0, 4))], [np.zeros((0, 3))]
        for joints, key_motors, path, key_parameters in chains:
            frames = key_frames(key_motors, path, key_parameters)
            s, c = overlay_lines(joints, frames, path, 0.08 * self.size)
            segs.append(s)
            cols.append(c)
            if joints is not None:
                joints_all.append(np.asarray(joints, float).reshape(-1, 3))
        self.overlay_lines.set(np.concatenate(segs), np.concatenate(cols))
        self._joints = np.concatenate(joints_all)
        self._points_dirty = True

    def set_target(self, target: np.ndarray | None, active: bool = False) -> None:
        """Place one IK target handle; ``active`` highlights it (hovered or dragged)."""
        if target is None:
            self.set_handles(np.zeros((0, 3)), np.zeros((0, 4)), np.zeros(0))
        else:
            size = TARGET_SIZE * (1.25 if active else 1.0)
            self.set_handles(
                np.reshape(target, (1, 3)), np.array([TARGET_ACTIVE if active else TARGET]), np.array([size])
            )

    def set_handles(self, positions: np.ndarray, colors: np.ndarray, sizes: np.ndarray) -> None:
        """Place the IK target handles (T, 3) with their colors (T, 4) and pixel sizes (T,)."""
        self._handles = np.asarray(positions, float).reshape(-1, 3)
        self._handle_colors = np.asarray(colors, float).reshape(-1, 4)
        self._handle_sizes = np.asarray(sizes, float).reshape(-1)
        self._points_dirty = True  # uploaded once at the next draw, however many changes came

    def _upload_points(self) -> None:
        n = len(self._joints)
        pos = np.vstack([self._joints, self._handles])
        colors = np.vstack([np.broadcast_to(JOINT, (n, 4)), self._handle_colors])
        sizes = np.concatenate([np.full(n, JOINT_SIZE), self._handle_sizes])
        self.points.set(pos, colors, sizes)
        self._joint_count = n
        self._points_dirty = False

    # -- drawing ---------------------------------------------------------------------
    def draw(
        self,
        view_projection: np.ndarray,
        eye: np.ndarray,
        *,
        heat: bool = False,
        wireframe: bool = False,
        skeleton: bool = True,
        mesh: bool = True,
    ) -> None:
        """Draw into the current framebuffer (the caller clears and sets the viewport)."""
        vp = _gl_matrix(view_projection)
        gl.glEnable(gl.GL_DEPTH_TEST)
        gl.glDepthFunc(gl.GL_LEQUAL)
        gl.glEnable(gl.GL_BLEND)
        gl.glBlendFunc(gl.GL_SRC_ALPHA, gl.GL_ONE_MINUS_SRC_ALPHA)
        gl.glDisable(gl.GL_CULL_FACE)

        if self.show_ground and self._shadow_quad:
            g = self.ground_program
            g.use()
            g["view_proj"] = vp
            gl.glActiveTexture(gl.GL_TEXTURE0)
            gl.glBindTexture(gl.GL_TEXTURE_2D, self.shadow_texture)
            g["shadow"] = 0
            self.ground_vao.bind()
            gl.glDepthMask(gl.GL_FALSE)  # a decal: it hides nothing drawn after it
            gl.glDrawArrays(gl.GL_TRIANGLES, 0, 6)
            gl.glDepthMask(gl.GL_TRUE)
        if self.show_grid:
            self.line_program.use()
            self.line_program["view_proj"] = vp
            self.grid.draw()

        if mesh:
            p = self.mesh_program
            p.use()
            p["view_proj"] = vp
            p["eye"] = tuple(float(c) for c in eye)
            p["color"] = MATERIAL
            p["mode"] = MODE_HEAT if heat else (MODE_TEXTURE if self.texture else MODE_MATERIAL)
            if self.texture:
                gl.glActiveTexture(gl.GL_TEXTURE0)
                gl.glBindTexture(gl.GL_TEXTURE_2D, self.texture)
                p["albedo"] = 0
            self.mesh_vao.bind()
            count = self.indices.count
            if self.cull is not None:
                gl.glEnable(gl.GL_CULL_FACE)
                gl.glCullFace(self.cull)
            if wireframe:  # push the fill back so the edges drawn next win the depth test
                gl.glEnable(gl.GL_POLYGON_OFFSET_FILL)
                gl.glPolygonOffset(1.0, 1.0)
            gl.glDrawElements(gl.GL_TRIANGLES, count, gl.GL_UNSIGNED_INT, 0)
            if wireframe:
                gl.glDisable(gl.GL_POLYGON_OFFSET_FILL)
                gl.glPolygonMode(gl.GL_FRONT_AND_BACK, gl.GL_LINE)
                p["mode"] = MODE_FLAT
                p["color"] = WIRE
                gl.glDrawElements(gl.GL_TRIANGLES, count, gl.GL_UNSIGNED_INT, 0)
                gl.glPolygonMode(gl.GL_FRONT_AND_BACK, gl.GL_FILL)
            gl.glDisable(gl.GL_CULL_FACE)

        # The rig overlay is drawn over the mesh (x-ray) so the chain is never hidden.
        if self._points_dirty:
            self._upload_points()
        gl.glDisable(gl.GL_DEPTH_TEST)
        self.line_program.use()
        self.line_program["view_proj"] = vp
        if skeleton:
            self.overlay_lines.draw()
        self.guides.draw()
        if self.points.count:
            gl.glEnable(gl.GL_PROGRAM_POINT_SIZE)
            self.point_program.use()
            self.point_program["view_proj"] = vp
            if skeleton:
                self.points.draw()
            elif len(self._handles):  # the handles stay grabbable without the skeleton
                self.points.vao.bind()
                gl.glDrawArrays(gl.GL_POINTS, self._joint_count, len(self._handles))
        gl.glBindVertexArray(0)
        gl.glUseProgram(0)
        gl.glEnable(gl.GL_DEPTH_TEST)

    def delete(self) -> None:
        """Free every GL object of the scene (buffers, vertex arrays, texture)."""
        for b in (
            self.positions,
            self.normals,
            self.uvs,
            self.scalars,
            self.indices,
            self.grid.positions,
            self.grid.colors,
            self.overlay_lines.positions,
            self.overlay_lines.colors,
            self.points.positions,
            self.points.colors,
            self.points.sizes,
            self.guides.positions,
            self.guides.colors,
            self.ground_positions,
            self.ground_uvs,
        ):
            b.delete()
        for v in (
            self.mesh_vao,
            self.grid.vao,
            self.overlay_lines.vao,
            self.points.vao,
            self.guides.vao,
            self.ground_vao,
        ):
            v.delete()
        if self.shadow_texture:
            gl.glDeleteTextures(1, ctypes.byref(gl.GLuint(self.shadow_texture)))
            self.shadow_texture = 0
        if self.texture:
            gl.glDeleteTextures(1, ctypes.byref(gl.GLuint(self.texture)))
            self.texture = 0


def read_pixels(width: int, height: int) -> np.ndarray:
    """The current read framebuffer as an (H, W, 4) uint8 image, top row first."""
    out = np.empty((height, width, 4), np.uint8)
    gl.glPixelStorei(gl.GL_PACK_ALIGNMENT, 1)
    gl.glReadPixels(
        0, 0, width, height, gl.GL_RGBA, gl.GL_UNSIGNED_BYTE, out.ctypes.data_as(ctypes.POINTER(gl.GLubyte))
    )
    return out[::-1].copy()


def clear(width: int, height: int) -> None:
    """Set the viewport to ``width`` × ``height`` and clear colour and depth."""
    gl.glViewport(0, 0, width, height)
    gl.glClearColor(*BACKGROUND)
    gl.glClear(gl.GL_COLOR_BUFFER_BIT | gl.GL_DEPTH_BUFFER_BIT)
