"""Surface tangents carried through a deformation, for normal-mapped meshes.

A normal map is read in each vertex's tangent frame (tangent, bitangent = w · normal ×
tangent, normal). When a mesh deforms, that frame must turn with the surface, including
its twist about the normal, which the deformed normals alone do not say. The deformation's
own gradient does: on a triangle, the linear map that takes the rest edges e1, e2 and the
rest unit normal n to the deformed ones is F = [e1′ e2′ n′] [e1 e2 n]⁻¹ (a rotation for a
rigid motion, whatever the triangle's shape). A vertex's tangent is moved by the
area-weighted mean of its triangles' F, then made orthogonal to the deformed vertex normal
and unit (Gram–Schmidt), so a rigid motion carries it exactly and a smooth bend carries it
as the surface around it turns. The handedness w does not change.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from rigkit.algebra.matrix3 import inverse3_into
from rigkit.errors import MeshError
from rigkit.jit import kernel

__all__ = ["deformed_tangents"]


@kernel
def _unit_normal_column(m: np.ndarray) -> float:
    # m[:, 2] = unit(m[:, 0] × m[:, 1]); the cross product's length (0: left as is)
    nx = m[1, 0] * m[2, 1] - m[2, 0] * m[1, 1]
    ny = m[2, 0] * m[0, 1] - m[0, 0] * m[2, 1]
    nz = m[0, 0] * m[1, 1] - m[1, 0] * m[0, 1]
    s = np.sqrt(nx * nx + ny * ny + nz * nz)
    if s > 0.0:
        m[0, 2] = nx / s
        m[1, 2] = ny / s
        m[2, 2] = nz / s
    return s


@kernel
def _deformed_tangents(
    rest: np.ndarray, faces: np.ndarray, posed: np.ndarray, normals: np.ndarray, tangents: np.ndarray
) -> np.ndarray:
    V = rest.shape[0]
    grad = np.zeros((V, 3, 3))  # Σ area · F over each vertex's triangles
    e = np.empty((3, 3))  # columns e1, e2, n (rest)
    d = np.empty((3, 3))  # the same, deformed
    inv = np.empty((3, 3))
    for f in range(faces.shape[0]):
        a, b, c = faces[f, 0], faces[f, 1], faces[f, 2]
        for r in range(3):
            e[r, 0] = rest[b, r] - rest[a, r]
            e[r, 1] = rest[c, r] - rest[a, r]
            d[r, 0] = posed[b, r] - posed[a, r]
            d[r, 1] = posed[c, r] - posed[a, r]
        area = _unit_normal_column(e)  # |e1 × e2|, twice the rest triangle's area
        if area == 0.0 or _unit_normal_column(d) == 0.0:
            continue  # a degenerate triangle, at rest or deformed, carries nothing
        inverse3_into(e, inv)  # det(e) = |e1 × e2| = area ≠ 0 (n is their unit cross product)
        for r in range(3):
            for q in range(3):
                g = area * (d[r, 0] * inv[0, q] + d[r, 1] * inv[1, q] + d[r, 2] * inv[2, q])
                grad[a, r, q] += g
                grad[b, r, q] += g
                grad[c, r, q] += g
    out = np.empty((V, 3))
    for v in range(V):
        tx, ty, tz = tangents[v, 0], tangents[v, 1], tangents[v, 2]
        nx, ny, nz = normals[v, 0], normals[v, 1], normals[v, 2]
        m = grad[v]
        x = m[0, 0] * tx + m[0, 1] * ty + m[0, 2] * tz
        y = m[1, 0] * tx + m[1, 1] * ty + m[1, 2] * tz
        z = m[2, 0] * tx + m[2, 1] * ty + m[2, 2] * tz
        if x * x + y * y + z * z == 0.0:  # in no triangle: the rest tangent, as the frame allows
            x, y, z = tx, ty, tz
        k = x * nx + y * ny + z * nz
        x, y, z = x - k * nx, y - k * ny, z - k * nz
        s = np.sqrt(x * x + y * y + z * z)
        if s <= 1e-12 * np.sqrt(tx * tx + ty * ty + tz * tz) or s == 0.0:
            # carried onto the normal: any unit vector across it (the frame is lost there)
            ax, ay, az = (1.0, 0.0, 0.0) if abs(nx) < 0.9 else (0.0, 1.0, 0.0)
            k = ax * nx + ay * ny + az * nz
            x, y, z = ax - k * nx, ay - k * ny, az - k * nz
            s = np.sqrt(x * x + y * y + z * z)
        out[v, 0], out[v, 1], out[v, 2] = x / s, y / s, z / s
    return out


def deformed_tangents(rest: Any, faces: Any, posed: Any, normals: Any, tangents: Any) -> np.ndarray:
    """Unit tangents of a deformed mesh: the rest tangents carried by the deformation's gradient.

    Parameters
    ----------
    rest, posed : array_like
        (V, 3) rest and deformed positions (one vertex numbering).
    faces : array_like
        (F, 3) triangles.
    normals : array_like
        (V, 3) unit normals of the deformed mesh (the tangents are made orthogonal to them).
    tangents : array_like
        (V, 3) or (V, 4) rest tangents (a fourth column, the handedness, is ignored).

    Returns
    -------
    numpy.ndarray
        (V, 3) float64 unit tangents, orthogonal to ``normals`` (module docstring). A
        vertex in no triangle keeps its rest tangent, made orthogonal to its normal; one
        whose tangent is carried onto its normal gets some unit vector across the normal.

    Raises
    ------
    MeshError
        For shapes that do not match, a face index out of range or a non-finite value.

    Examples
    --------
    A quarter turn about z carries the tangent x to y:

    >>> v = np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0]])
    >>> turn = np.array([[0.0, -1, 0], [1, 0, 0], [0, 0, 1]])
    >>> t = deformed_tangents(v, [[0, 1, 2]], v @ turn.T, np.tile([0.0, 0, 1], (3, 1)), np.tile([1.0, 0, 0, 1], (3, 1)))
    >>> np.round(t, 12).tolist()[0]
    [0.0, 1.0, 0.0]
    """
    r = np.ascontiguousarray(rest, dtype=np.float64)
    p = np.ascontiguousarray(posed, dtype=np.float64)
    n = np.ascontiguousarray(normals, dtype=np.float64)
    t = np.ascontiguousarray(np.asarray(tangents, dtype=np.float64)[..., :3])
    f = np.ascontiguousarray(faces, dtype=np.int64).reshape(-1, 3) if np.size(faces) else np.zeros((0, 3), np.int64)
    V = len(r)
    for name, a in (("rest", r), ("posed", p), ("normals", n), ("tangents", t)):
        if a.shape != (V, 3):
            raise MeshError(f"deformed_tangents: {name} must have shape ({V}, 3 or 4), got {a.shape}")
        if not np.isfinite(a).all():
            raise MeshError(f"deformed_tangents: {name} has non-finite values")
    if len(f) and (f.min() < 0 or f.max() >= V):
        raise MeshError(f"deformed_tangents: a face index is outside 0..{V - 1}")
    return _deformed_tangents(r, f, p, n, t)
