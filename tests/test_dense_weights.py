"""Character.dense_weights against a plain loop over every (vertex, influence) pair.

The dense matrix sums a vertex's influences per joint (a joint listed twice in a row gets
both weights), in the order the row lists them, so the result is exact to the bit.
"""

from __future__ import annotations

import numpy as np
import pytest

from rigkit.algebra import rigid_matrix
from rigkit.creature import default_character
from rigkit.model import Character, Skeleton
from rigkit.shapes import skinned_tentacle


def loop_reference(character: Character) -> np.ndarray:
    V, J = character.n_vertices, len(character.skeleton)
    out = np.zeros((V, J))
    for v in range(V):
        for j, w in zip(character.joints[v], character.weights[v], strict=True):
            out[v, j] += w
    return out


def strip(n: int, k: int, rng: np.random.Generator) -> Character:
    """A triangle strip of n vertices skinned to a 5-joint skeleton, k influences, repeats and zeros."""
    x = np.arange(n, dtype=np.float64)
    verts = np.stack([x, (x % 2), np.zeros(n)], axis=1)
    faces = np.array([[i, i + 1, i + 2] if i % 2 == 0 else [i + 1, i, i + 2] for i in range(n - 2)])
    joints = rng.integers(0, 5, (n, k))
    joints[::3, 1 % k] = joints[::3, 0]  # the same joint twice in a row
    weights = rng.random((n, k))
    weights[rng.random((n, k)) < 0.3] = 0.0
    weights[:, 0] += 1e-3  # no all-zero row: the character would renormalize it
    world = rigid_matrix(np.eye(3), np.stack([np.arange(5.0), np.zeros(5), np.zeros(5)], axis=1))
    return Character(
        vertices=verts,
        faces=faces,
        skeleton=Skeleton([f"j{i}" for i in range(5)], [-1, 0, 1, 2, 3], world),
        joints=joints,
        weights=weights,
        name="strip",
    )


@pytest.mark.parametrize("k", [1, 2, 4, 6])
def test_dense_weights_equal_the_loop_to_the_bit(k: int) -> None:
    c = strip(60, k, np.random.default_rng(k))
    w = c.dense_weights()
    assert w.shape == (60, 5) and w.dtype == np.float64
    assert np.array_equal(w, loop_reference(c))
    np.testing.assert_allclose(w.sum(axis=1), 1.0, atol=1e-12)


def test_real_skins() -> None:
    for c in (skinned_tentacle(), default_character(0.25)):
        assert np.array_equal(c.dense_weights(), loop_reference(c))
        w = c.dense_weights()
        w[0] = 7.0  # the caller's own array: the next call is not changed
        assert c.dense_weights()[0].sum() == pytest.approx(1.0)
