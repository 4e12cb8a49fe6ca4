"""ik.solve_batch: many independent chains in one vectorized call."""

from __future__ import annotations

import numpy as np
import pytest

import ik
from rigkit.errors import IKError


def random_batch(rng, b, n):
    lengths = rng.uniform(0.3, 2.0, size=(b, n))
    dirs = rng.normal(size=(b, n, 3))
    dirs /= np.linalg.norm(dirs, axis=2)[..., None]
    roots = rng.normal(size=(b, 1, 3))
    pos = roots + np.concatenate([np.zeros((b, 1, 3)), np.cumsum(lengths[..., None] * dirs, axis=1)], axis=1)
    pose = rng.normal(size=(b, n, 3))
    pose /= np.linalg.norm(pose, axis=2)[..., None]
    reachable = roots[:, 0] + (lengths[..., None] * pose).sum(axis=1)
    return pos, reachable, lengths


@pytest.mark.parametrize("n", [1, 2, 7])
def test_batch_equals_single_solves(n):
    rng = np.random.default_rng(n)
    pos, targets, _ = random_batch(rng, 60, n)
    targets[::5] *= 10.0  # some out of reach
    res = ik.solve_batch(pos, targets)
    for b in range(len(pos)):
        single = ik.Chain(pos[b]).solve(targets[b], initial=pos[b])
        np.testing.assert_allclose(res.positions[b], single.positions, atol=1e-12 * single.chain.length)
        assert res.iterations[b] == single.iterations
        assert res.reached[b] == single.reached


def test_batch_invariants():
    rng = np.random.default_rng(9)
    pos, targets, lengths = random_batch(rng, 500, 6)
    res = ik.solve_batch(pos, targets, max_iterations=500)
    got = np.linalg.norm(np.diff(res.positions, axis=1), axis=2)
    np.testing.assert_allclose(got, lengths, rtol=1e-12)
    np.testing.assert_array_equal(res.positions[:, 0], pos[:, 0])
    np.testing.assert_allclose(res.error, np.linalg.norm(res.positions[:, -1] - targets, axis=1))
    longest = lengths.max(axis=1)
    hole = np.maximum(0, 2 * longest - lengths.sum(axis=1))
    fine = np.linalg.norm(targets - pos[:, 0], axis=1) >= hole
    assert res.reached[fine].mean() > 0.99


def test_batch_unreachable_and_collinear():
    n = 4
    straight = np.arange(n + 1)[:, None] * [[1.0, 0.0, 0.0]]
    pos = np.stack([straight, straight, straight])
    targets = np.array([[10.0, 1.0, 0.0], [2.0, 0.0, 0.0], [4.0, 0.0, 0.0]])
    res = ik.solve_batch(pos, targets, max_iterations=500)
    d = targets[0] / np.linalg.norm(targets[0])
    np.testing.assert_allclose(res.positions[0], np.arange(n + 1)[:, None] * d, atol=1e-12)
    assert res.reached[1] and np.abs(res.positions[1][:, 1:]).max() > 1e-3  # it bent
    assert res.reached[2] and res.error[2] <= 1e-12
    for b in range(3):  # the same tilt as the single-chain solver
        single = ik.Chain(pos[b]).solve(targets[b], max_iterations=500)
        np.testing.assert_allclose(res.positions[b], single.positions, atol=1e-12)


def test_batch_target_within_tolerance_of_full_reach_stays_straight():
    n = 4
    straight = np.arange(n + 1)[:, None] * [[1.0, 0.0, 0.0]]
    res = ik.solve_batch(straight[None], [[4.0 - 1e-7, 0.0, 0.0]], tolerance=1e-6)
    np.testing.assert_allclose(res.positions[0], straight, atol=1e-12)
    assert res.reached[0]
    huge = ik.solve_batch(straight[None], [[0.0, 0.0, 0.0]], tolerance=10.0)
    assert np.all(np.isfinite(huge.positions)) and huge.reached[0]


def test_batch_free_root():
    rng = np.random.default_rng(4)
    pos, targets, _ = random_batch(rng, 20, 3)
    res = ik.solve_batch(pos, targets * 5, fixed_root=False)
    assert res.reached.all()


def test_batch_bad_input():
    pos = np.zeros((2, 3, 3))
    pos[:, 1, 0] = 1
    pos[:, 2, 0] = 2
    with pytest.raises(IKError):
        ik.solve_batch(pos, np.zeros((3, 3)))
    bad = np.zeros((2, 3))
    bad[1, 2] = np.nan
    with pytest.raises(IKError):
        ik.solve_batch(pos, bad)
    pos2 = pos.copy()
    pos2[1, 2] = pos2[1, 1]
    with pytest.raises(IKError, match="zero length"):
        ik.solve_batch(pos2, np.zeros((2, 3)))
