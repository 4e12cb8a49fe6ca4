"""ik.Chain.solve: FABRIK on an unconstrained chain — invariants and degenerate cases."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import ik
from rigkit.errors import IKError


def random_chain(rng, n, *, straight=False):
    lengths = rng.uniform(0.3, 2.0, size=n)
    if straight:
        dirs = np.tile([1.0, 0.0, 0.0], (n, 1))
    else:
        dirs = rng.normal(size=(n, 3))
        dirs /= np.linalg.norm(dirs, axis=1)[:, None]
    root = rng.normal(size=3)
    return root + np.concatenate([np.zeros((1, 3)), np.cumsum(lengths[:, None] * dirs, axis=0)])


def random_pose_end(rng, chain):
    """End effector of a random pose of ``chain``: a target that is reachable by construction."""
    d = rng.normal(size=(chain.n_bones, 3))
    d /= np.linalg.norm(d, axis=1)[:, None]
    return chain.positions[0] + (chain.lengths[:, None] * d).sum(axis=0)


def assert_lengths(chain, positions):
    got = np.linalg.norm(np.diff(positions, axis=0), axis=1)
    np.testing.assert_allclose(got, chain.lengths, rtol=1e-12, atol=0)


def assert_straight_toward(chain, positions, target):
    root = chain.positions[0]
    d = (target - root) / np.linalg.norm(target - root)
    expect = root + np.concatenate([[0.0], np.cumsum(chain.lengths)])[:, None] * d
    np.testing.assert_allclose(positions, expect, atol=1e-12 * chain.length)


@settings(max_examples=60)
@given(seed=st.integers(0, 2**32 - 1), n=st.integers(1, 12))
def test_reachable_targets_are_reached_and_lengths_kept(seed, n):
    rng = np.random.default_rng(seed)
    chain = ik.Chain(random_chain(rng, n))
    target = random_pose_end(rng, chain)
    tol = 1e-6 * chain.length
    r = chain.solve(target, tolerance=tol, max_iterations=2000)
    assert_lengths(chain, r.positions)
    np.testing.assert_array_equal(r.positions[0], chain.positions[0])
    longest = chain.lengths.max()
    reach_min = max(0.0, 2 * longest - chain.length)  # the hole a long bone leaves around the root
    if np.linalg.norm(target - chain.positions[0]) >= reach_min:
        assert r.reached and r.error <= tol
    assert np.isclose(r.error, np.linalg.norm(r.positions[-1] - target))


@settings(max_examples=40)
@given(seed=st.integers(0, 2**32 - 1), n=st.integers(1, 10), far=st.floats(1.0, 5.0))
def test_unreachable_target_gives_straight_chain(seed, n, far):
    rng = np.random.default_rng(seed)
    chain = ik.Chain(random_chain(rng, n))
    d = rng.normal(size=3)
    target = chain.positions[0] + far * chain.length * d / np.linalg.norm(d)
    r = chain.solve(target)
    assert_straight_toward(chain, r.positions, target)
    assert_lengths(chain, r.positions)
    assert np.isclose(r.error, (far - 1.0) * chain.length, rtol=1e-9, atol=1e-12)
    assert r.reached == (r.error <= 1e-6 * chain.length)


def test_exactly_full_reach():
    rng = np.random.default_rng(3)
    chain = ik.Chain(random_chain(rng, 6))
    d = np.array([0.2, -0.5, 0.8]) / np.linalg.norm([0.2, -0.5, 0.8])
    target = chain.positions[0] + chain.length * d
    r = chain.solve(target)
    assert r.reached and r.error <= 1e-12 * chain.length
    assert_straight_toward(chain, r.positions, target)


@pytest.mark.parametrize("n", [2, 3, 5, 10])
@pytest.mark.parametrize("fraction", [0.0, 0.05, 0.5, 0.9, 0.97])
def test_straight_chain_with_target_on_its_line_bends(n, fraction):
    chain = ik.Chain(np.arange(n + 1)[:, None] * [[0.0, 0.0, 1.0]])
    target = np.array([0.0, 0.0, fraction * n])
    r = chain.solve(target, max_iterations=1000)
    assert r.reached, (r.error, r.iterations)
    assert_lengths(chain, r.positions)
    off_line = np.linalg.norm(r.positions[:, :2], axis=1).max()
    assert off_line > 1e-3  # it bent instead of folding along the line


def test_target_behind_the_root_on_the_line():
    chain = ik.Chain(np.arange(5)[:, None] * [[1.0, 0.0, 0.0]])
    r = chain.solve([-2.5, 0.0, 0.0], max_iterations=1000)
    assert r.reached
    assert_lengths(chain, r.positions)


def test_target_at_the_root_of_a_bent_chain():
    rng = np.random.default_rng(7)
    chain = ik.Chain(
        np.cumsum(np.vstack([np.zeros(3), np.tile([1.0, 0, 0], (6, 1)) + 0.3 * rng.normal(size=(6, 3))]), axis=0)
    )
    r = chain.solve(chain.positions[0], max_iterations=2000)
    assert r.reached
    assert_lengths(chain, r.positions)


def test_free_root_is_dragged_and_reaches():
    rng = np.random.default_rng(11)
    chain = ik.Chain(random_chain(rng, 5))
    target = chain.positions[0] + [3.0 * chain.length, 0.0, 0.0]
    r = chain.solve(target, fixed_root=False)
    assert r.reached and r.error <= 1e-12 * chain.length
    assert_lengths(chain, r.positions)
    assert not np.allclose(r.positions[0], chain.positions[0])


def test_root_argument_pins_the_root_elsewhere():
    chain = ik.Chain(np.arange(4)[:, None] * [[1.0, 0.0, 0.0]])
    r = chain.solve([10.0, 1.0, 1.0], root=[9.0, 0.0, 0.0])
    np.testing.assert_array_equal(r.positions[0], [9.0, 0.0, 0.0])
    assert r.reached


def test_warm_start_from_a_solution_needs_no_iteration():
    rng = np.random.default_rng(5)
    chain = ik.Chain(random_chain(rng, 8))
    target = random_pose_end(rng, chain) * 0.5 + 0.5 * chain.positions[0]
    r = chain.solve(target)
    again = chain.solve(target, initial=r)
    assert again.iterations == 0
    np.testing.assert_allclose(again.positions, r.positions, atol=1e-12)


def test_smooth_target_path_gives_smooth_chain():
    """Warm-started along a smooth path: joints move by a bounded multiple of the target's
    step and never jump (no flips)."""
    n = 8
    chain = ik.Chain(np.arange(n + 1)[:, None] * [[1.0, 0.0, 0.0]])
    s = np.linspace(0.0, 2 * np.pi, 400)
    path = np.stack([4.0 + 2.0 * np.cos(s), 3.0 * np.sin(s), 1.5 * np.sin(2 * s)], axis=1)
    prev = chain.solve(path[0])
    step = np.linalg.norm(np.diff(path, axis=0), axis=1).max()
    worst = 0.0
    motors_prev = prev.joint_motors()
    for t in path[1:]:
        r = chain.solve(t, initial=prev)
        assert r.reached
        worst = max(worst, np.linalg.norm(r.positions - prev.positions, axis=1).max())
        m = r.joint_motors()
        # joint frames turn smoothly: far below a flip (pi) per step of 0.05 rad of the path
        turn = (m * motors_prev.inv()).angle
        assert turn.max() < 0.6, turn
        prev, motors_prev = r, m
    assert worst <= 10 * step, (worst, step)


def test_pole_sets_the_bend_side():
    chain = ik.Chain([[0.0, 0, 0], [0, 1, 0], [0, 2, 0]])
    for pole in ([5.0, 1.0, 0.0], [0.0, 1.0, -5.0], [-3.0, 1.0, 3.0]):
        r = chain.solve([0.0, 1.2, 0.0], pole=pole)
        assert r.reached
        mid = r.positions[1]
        # the elbow sits in the half-plane of the root→target line that holds the pole
        a = np.array([0.0, 1.0, 0.0])
        off = mid - mid @ a * a
        want = np.asarray(pole) - np.asarray(pole) @ a * a
        cos = off @ want / np.linalg.norm(off) / np.linalg.norm(want)
        assert cos > 1 - 1e-6, (pole, mid)


def test_bad_input_raises_ikerror():
    chain = ik.Chain([[0.0, 0, 0], [1, 0, 0], [2, 0, 0]])
    for bad in ([np.nan, 0, 0], [np.inf, 0, 0], [0, 0], "x"):
        with pytest.raises(IKError):
            chain.solve(bad)
    with pytest.raises(IKError, match="bone 1 has zero length"):
        ik.Chain([[0.0, 0, 0], [1, 0, 0], [1, 0, 0]])
    with pytest.raises(IKError):
        ik.Chain([[0.0, 0, 0]])
    with pytest.raises(IKError):
        ik.Chain([[0.0, 0, np.nan], [1, 0, 0]])
    with pytest.raises(IKError):
        chain.solve([1, 1, 0], tolerance=-1)
    with pytest.raises(IKError):
        chain.solve([1, 1, 0], max_iterations=-3)
    with pytest.raises(IKError):
        chain.solve([1, 1, 0], initial=np.zeros((2, 3)))
    with pytest.raises(IKError):
        chain.solve([1, 1, 0], pole=[np.nan, 0, 0])
    assert issubclass(IKError, ValueError)


def test_zero_iterations_still_returns_a_valid_pose():
    chain = ik.Chain([[0.0, 0, 0], [1, 0, 0], [2, 0, 0]])
    r = chain.solve([0.5, 1.0, 0.0], max_iterations=0, initial=[[0.0, 0, 0], [0, 3, 0], [1, 3, 0]])
    assert r.iterations == 0
    assert_lengths(chain, r.positions)


# ---------------------------------------------------------------- stretchy chains
@pytest.mark.parametrize("seed", range(6))
def test_stretch_reaches_a_target_beyond_reach_up_to_the_limit(seed):
    rng = np.random.default_rng(100 + seed)
    chain = ik.Chain(random_chain(rng, 5))
    root, L = chain.positions[0], chain.length
    d = rng.normal(size=3)
    d /= np.linalg.norm(d)
    for want, cap in ((1.3, 1.5), (1.8, 1.5)):
        r = chain.solve(root + want * L * d, stretch=cap)
        s = min(want, cap)
        assert r.scale == pytest.approx(s, rel=1e-12)
        # every bone grows by the same factor, and the chain points at the target
        np.testing.assert_allclose(np.linalg.norm(np.diff(r.positions, axis=0), axis=1), s * chain.lengths, rtol=1e-12)
        assert r.reached == (want <= cap)
        assert r.error == pytest.approx((want - s) * L, abs=1e-9 * L)
        # the rotations are the rigid chain's (a dilation about the root keeps every angle)
        rigid = chain.solve(root + want * L * d)
        np.testing.assert_allclose(r.rotations(), rigid.rotations(), atol=1e-9)


def test_stretch_within_reach_is_the_rigid_solve_bit_for_bit():
    rng = np.random.default_rng(7)
    chain = ik.Chain(random_chain(rng, 6))
    t = random_pose_end(rng, chain)
    a, b = chain.solve(t), chain.solve(t, stretch=1.5)
    np.testing.assert_array_equal(a.positions, b.positions)
    assert b.scale == 1.0
    # a stretched warm start is taken back to rest length before a rigid solve
    far = chain.solve(chain.positions[0] + 1.2 * chain.length * np.array([1.0, 0.0, 0.0]), stretch=1.5)
    warm = chain.solve(t, initial=far, stretch=1.5)
    assert warm.scale == 1.0 and warm.reached
    np.testing.assert_allclose(np.linalg.norm(np.diff(warm.positions, axis=0), axis=1), chain.lengths, rtol=1e-12)


def test_stretch_keeps_joint_limits_and_the_pole():
    pts = [[0.0, 0, 0], [0, 1, 0], [0, 2, 0], [0, 3, 0]]
    chain = ik.Chain(pts, constraints={1: ik.Hinge(axis=(1, 0, 0), limits=(0.0, 2.5))})
    r = chain.solve([0.0, 0.5, 3.9], stretch=1.5, pole=[0.0, 3.0, 3.0])
    rigid = chain.solve([0.0, 0.5 / r.scale, 3.9 / r.scale], pole=[0.0, 3.0 / r.scale, 3.0 / r.scale])
    np.testing.assert_allclose(r.positions, r.scale * np.asarray(rigid.positions), atol=1e-12)


@pytest.mark.parametrize("bad", [0.5, float("nan"), float("inf"), "2"])
def test_bad_stretch_raises(bad):
    chain = ik.Chain([[0.0, 0, 0], [0, 1, 0]])
    with pytest.raises(IKError, match="stretch"):
        chain.solve([0.0, 3.0, 0.0], stretch=bad)
