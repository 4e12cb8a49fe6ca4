"""Small procedural characters for examples and tests (the default character is in :mod:`rigkit.creature`)."""

from __future__ import annotations

import numpy as np

from rigkit.algebra import rigid_matrix
from rigkit.model import Character, Material, Skeleton


def tube_faces(rings: int, sections: int) -> np.ndarray:
    """Triangles (2·(rings−1)·sections, 3) of an open tube.

    Vertex ``r·sections + k`` is ring r, section k; the triangles are counter-clockwise seen
    from outside when the rings wind positively.

    Parameters
    ----------
    rings : int
        Number of vertex rings along the tube.
    sections : int
        Number of vertices around each ring.

    Returns
    -------
    numpy.ndarray
        Vertex indices, shape (2·(rings−1)·sections, 3).

    Examples
    --------
    >>> from rigkit.shapes import tube_faces
    >>> f = tube_faces(3, 4)
    >>> f.shape, int(f.max())
    ((16, 3), 11)
    """
    i, j = np.meshgrid(np.arange(rings - 1), np.arange(sections), indexing="ij")
    a, b = i * sections + j, i * sections + (j + 1) % sections
    return np.concatenate(
        [
            np.stack([a, b, b + sections], -1).reshape(-1, 3),
            np.stack([a, b + sections, a + sections], -1).reshape(-1, 3),
        ]
    )


def tube(rings: int, sections: int, radius: float = 0.4, height: float = 4.0) -> tuple[np.ndarray, np.ndarray]:
    """An open cylinder along +z, 0 ≤ z ≤ ``height``: vertices (rings·sections, 3) and faces.

    Parameters
    ----------
    rings : int
        Number of vertex rings along z.
    sections : int
        Number of vertices around each ring.
    radius : float, optional
        Radius of the cylinder.
    height : float, optional
        Length of the cylinder along +z.

    Returns
    -------
    vertices : numpy.ndarray
        Positions, shape (rings·sections, 3).
    faces : numpy.ndarray
        Triangles, as :func:`tube_faces`.

    Examples
    --------
    >>> from rigkit.shapes import tube
    >>> v, f = tube(5, 8, radius=0.5, height=2.0)
    >>> v.shape, f.shape
    ((40, 3), (64, 3))
    >>> float(v[:, 2].max()), round(float(abs(v[:, :2]).max()), 3)
    (2.0, 0.5)
    """
    a = np.linspace(0, 2 * np.pi, sections, endpoint=False)
    z = np.linspace(0, height, rings)
    v = np.stack(
        [np.tile(radius * np.cos(a), rings), np.tile(radius * np.sin(a), rings), np.repeat(z, sections)], axis=1
    )
    return v, tube_faces(rings, sections)


def skinned_tentacle(rings: int = 48, sides: int = 16, chain_joints: int = 7, length: float = 2.0) -> Character:
    """A skinned, tapering open tube along +x.

    A ``body`` joint holds x < 0 and a chain ``t0`` … ``t{chain_joints-1}`` runs from x = 0 to
    x = ``length``; each tube vertex is weighted linearly between its two nearest chain joints
    (the body blends in near x = 0).

    Parameters
    ----------
    rings : int, optional
        Number of vertex rings along x.
    sides : int, optional
        Number of vertices around each ring.
    chain_joints : int, optional
        Number of joints in the chain ``t0`` … ``t{chain_joints-1}``.
    length : float, optional
        Length of the chain along +x.

    Returns
    -------
    Character
        The tentacle with its skeleton, skin weights, UVs and one material.

    Examples
    --------
    >>> from rigkit.shapes import skinned_tentacle
    >>> c = skinned_tentacle()
    >>> c.skeleton.names
    ('body', 't0', 't1', 't2', 't3', 't4', 't5', 't6')
    >>> c.n_vertices, c.n_faces
    (768, 1504)
    """
    x = np.linspace(-0.3 * length, length, rings)
    radius = np.interp(x, [-0.3 * length, 0.0, length], [0.175 * length, 0.15 * length, 0.04 * length])
    ang = np.linspace(0, 2 * np.pi, sides, endpoint=False)
    X, R, A = np.repeat(x, sides), np.repeat(radius, sides), np.tile(ang, rings)
    verts = np.stack([X, R * np.cos(A), R * np.sin(A)], axis=1)
    faces = tube_faces(rings, sides)
    n = int(chain_joints)
    names = ["body"] + [f"t{k}" for k in range(n)]
    offsets = np.zeros((n + 1, 3))
    offsets[0, 0] = -0.25 * length
    offsets[1:, 0] = np.linspace(0.0, length, n)
    world = rigid_matrix(np.eye(3), offsets)
    joints = np.zeros((len(verts), 2), np.int64)
    weights = np.zeros((len(verts), 2))
    body = -0.05 * length > X
    weights[body, 0] = 1.0
    s = np.clip(X[~body], 0, length) / (length / (n - 1))
    lo = np.minimum(np.floor(s).astype(int), n - 2)
    f = s - lo
    joints[~body] = np.stack([lo + 1, lo + 2], axis=1)
    weights[~body] = np.stack([1 - f, f], axis=1)
    near_body = np.flatnonzero(~body)[X[~body] < 0.025 * length]
    joints[near_body, 1] = 0  # soft transition into the body
    uvs = np.stack([(X - x[0]) / (x[-1] - x[0]), A / (2 * np.pi)], axis=1)
    return Character(
        vertices=verts,
        faces=faces,
        uvs=uvs,
        materials=(Material(name="tentacle", base_color_factor=(0.8, 0.4, 0.5, 1.0)),),
        skeleton=Skeleton(names, [-1, *range(n)], world),
        joints=joints,
        weights=weights,
        name="tentacle",
    )
