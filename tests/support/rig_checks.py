"""Measurements the rig tests assert on: edge stretch, seam copies, how well a limb's tip
follows its solved tip joint; and a character moved rigidly, for the covariance tests."""

from __future__ import annotations

import numpy as np

from rigkit.algebra import Motor
from rigkit.model import Character, Skeleton


def moved_rigidly(base: Character, g: Motor) -> Character:
    """``base`` moved by the rigid motion ``g``: its vertices and its skeleton's rest frames."""
    sk = base.skeleton
    assert sk is not None
    return Character(
        vertices=g.apply(base.vertices),
        faces=base.faces,
        uvs=base.uvs,
        materials=base.materials,
        skeleton=Skeleton(sk.names, sk.parents, g.as_matrix() @ sk.rest_world),
        joints=base.joints,
        weights=base.weights,
    )


def edges(character: Character) -> np.ndarray:
    """(E, 2) the triangle edges with a non-zero rest length."""
    f = character.faces
    e = np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]])
    e = np.unique(np.sort(e, axis=1), axis=0)
    length = np.linalg.norm(character.vertices[e[:, 0]] - character.vertices[e[:, 1]], axis=1)
    return e[length > 1e-9 * character.diagonal]


def edge_ratios(character: Character, positions: np.ndarray) -> tuple[float, float]:
    """Smallest and largest posed / rest edge length ratio."""
    e = edges(character)
    rest = np.linalg.norm(character.vertices[e[:, 0]] - character.vertices[e[:, 1]], axis=1)
    posed = np.linalg.norm(positions[e[:, 0]] - positions[e[:, 1]], axis=1)
    r = posed / rest
    return float(r.min()), float(r.max())


def seam_pairs(character: Character, tol: float = 1e-9) -> np.ndarray:
    """(P, 2) pairs of distinct vertices at the same rest position (to ``tol`` of the diagonal)."""
    key = np.round(character.vertices / (tol * character.diagonal + 1e-300)).astype(np.int64)
    _, inv, counts = np.unique(key, axis=0, return_inverse=True, return_counts=True)
    inv = inv.ravel()
    order = np.argsort(inv, kind="stable")
    groups = np.split(order, np.cumsum(counts)[:-1])
    pairs = [(g[0], j) for g in groups if len(g) > 1 for j in g[1:]]
    return np.array(pairs, dtype=np.int64).reshape(-1, 2)


def tip_lag(rig, pose, chain: int) -> float:
    """How far the vertices the chain's tip joint owns outright are from riding rigidly on the
    solved tip joint (its posed transform applied to their rest positions)."""
    b = rig.bindings[chain]
    c = rig.character
    tip = b.joint_ids[-1]
    below = [tip, *c.skeleton.descendants(tip).tolist()]
    own = c.dense_weights()[:, below].sum(axis=1)
    sel = own >= own.max() - 1e-9
    motion = pose.skeleton[tip] @ np.linalg.inv(c.skeleton.rest_world[tip])
    expected = c.vertices[sel] @ motion[:3, :3].T + motion[:3, 3]
    return float(np.linalg.norm(pose.positions[sel] - expected, axis=1).max())
