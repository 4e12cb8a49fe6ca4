"""Small test meshes, clean and dirty, shared by the mesh / Laplacian / harmonic tests."""

from __future__ import annotations

import numpy as np
import trimesh


def icosphere(subdivisions: int = 3) -> tuple[np.ndarray, np.ndarray]:
    m = trimesh.creation.icosphere(subdivisions=subdivisions)
    return np.array(m.vertices, dtype=np.float64), np.array(m.faces, dtype=np.int64)


def grid(nx: int = 12, ny: int = 9, *, shear: float = 0.0, stretch: float = 1.0):
    """Open (nx × ny)-vertex grid in the plane z = 0, split along one diagonal.

    ``shear`` moves row y by ``shear * y`` in x; with shear ≥ 1 half of the triangles are
    obtuse (negative cotangent weights), the case where mean-value and cotangent differ.
    """
    x, y = np.meshgrid(np.arange(nx, dtype=float), np.arange(ny, dtype=float), indexing="xy")
    v = np.stack([stretch * (x + shear * y), y, np.zeros_like(x)], axis=-1).reshape(-1, 3)
    idx = np.arange(nx * ny).reshape(ny, nx)
    a, b, c, d = idx[:-1, :-1], idx[:-1, 1:], idx[1:, :-1], idx[1:, 1:]
    f = np.concatenate([np.stack([a, b, d], -1).reshape(-1, 3), np.stack([a, d, c], -1).reshape(-1, 3)])
    return v / max(nx, ny), f


def wavy_grid(nx: int = 14, ny: int = 10):
    """A non-planar open surface with many obtuse triangles."""
    v, f = grid(nx, ny, shear=1.5, stretch=1.3)
    v = v.copy()
    v[:, 2] = 0.2 * np.sin(4 * v[:, 0]) * np.cos(3 * v[:, 1])
    return v, f


def obtuse_fraction(v: np.ndarray, f: np.ndarray) -> float:
    p = v[f]
    e = p[:, [2, 0, 1]] - p[:, [1, 2, 0]]
    l2 = np.einsum("fci,fci->fc", e, e)
    return float(np.mean(2 * l2.max(axis=1) > l2.sum(axis=1)))


def split_seam(v: np.ndarray, f: np.ndarray):
    """Duplicate the vertices of every face with centroid x > 0, as a UV seam would.

    Returns (vertices, faces, copy_of) where ``copy_of[i]`` is the original vertex that
    vertex ``i`` duplicates (identity for the first len(v)).
    """
    side = v[f].mean(axis=1)[:, 0] > 0
    used = np.unique(f[side])
    new_index = np.arange(len(v))
    new_index[used] = len(v) + np.arange(len(used))
    f2 = f.copy()
    f2[side] = new_index[f[side]]
    copy_of = np.concatenate([np.arange(len(v)), used])
    # compact away originals that only the duplicated side used
    keep = np.bincount(f2.reshape(-1), minlength=len(copy_of)) > 0
    remap = np.cumsum(keep) - 1
    return v[copy_of[keep]], remap[f2], copy_of[keep]


def poles(v: np.ndarray, z: float = 0.8) -> list[np.ndarray]:
    """Two handle sets: the caps above +z and below −z."""
    return [np.flatnonzero(v[:, 2] > z), np.flatnonzero(v[:, 2] < -z)]


def igl_bc(handles: list[np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """libigl's (b, bc) for one-hot handle columns."""
    b = np.concatenate(handles)
    bc = np.zeros((len(b), len(handles)))
    start = 0
    for k, h in enumerate(handles):
        bc[start : start + len(h), k] = 1.0
        start += len(h)
    return b.astype(np.int64), bc
