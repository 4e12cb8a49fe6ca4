"""The compiled FABRIK (ik.fabrik) against the pure-Python solver it replaced.

``tests/support/fabrik_reference.py`` keeps the previous algorithm on float tuples; on
random chains (free, cones, hinges, twist limits, poles) the compiled passes and solves give
the same poses to 1e-12 of the chain's length, and the same iteration counts.
"""

from __future__ import annotations

import numpy as np
import pytest

import ik
from support.fabrik_reference import I3, Reference


def random_chain(rng: np.random.Generator, n: int, kinds: str) -> ik.Chain:
    """A random bent rest chain with a limit per joint drawn from ``kinds``.

    f: free, c: elliptical cone, h: hinge, t: cone with a twist range, w: twist limit only.
    """
    d = rng.normal(size=(n, 3)) * 0.3 + [0.0, 1.0, 0.0]
    d /= np.linalg.norm(d, axis=1)[:, None]
    rest = np.concatenate([[np.zeros(3)], np.cumsum(rng.uniform(0.5, 1.5, (n, 1)) * d, axis=0)])
    cons: list = []
    for _ in range(n):
        k = kinds[rng.integers(len(kinds))]
        if k == "c":
            cons.append(ik.BallSocket(tuple(rng.uniform(0.2, 1.2, 2))))
        elif k == "t":
            cons.append(ik.BallSocket(tuple(rng.uniform(0.2, 1.2, 2)), twist=(-0.6, 0.4)))
        elif k == "w":
            cons.append(ik.TwistLimit(-0.3, 0.8))
        elif k == "h":
            lo = rng.uniform(-1.5, 0.0)
            cons.append(ik.Hinge(axis=(1.0, 0.0, rng.uniform(-0.3, 0.3)), limits=(lo, lo + rng.uniform(0.5, 2.5))))
        else:
            cons.append(None)
    return ik.Chain(rest, constraints=cons)


def targets(rng: np.random.Generator, chain: ik.Chain, count: int) -> np.ndarray:
    """Targets from close to the root to beyond reach."""
    d = rng.normal(size=(count, 3))
    d /= np.linalg.norm(d, axis=1)[:, None]
    return chain.positions[0] + d * chain.length * rng.uniform(0.1, 1.2, (count, 1))


def assert_same(chain: ik.Chain, ours: ik.IKResult, ref: tuple) -> None:
    p, tw, it = ref
    np.testing.assert_allclose(ours.positions, p, rtol=0, atol=1e-12 * chain.length)
    np.testing.assert_allclose(ours.twist, tw, rtol=0, atol=1e-12)
    assert ours.iterations == it


@pytest.mark.parametrize("kinds", ["f", "c", "ch", "hf", "tch", "w", "fchtw"])
def test_solve_equals_python_reference(kinds: str) -> None:
    rng = np.random.default_rng(sum(map(ord, kinds)))
    for _ in range(6):
        chain = random_chain(rng, int(rng.integers(2, 9)), kinds)
        ref = Reference(chain)
        for t in targets(rng, chain, 5):
            assert_same(chain, chain.solve(t), ref.solve(t))


@pytest.mark.parametrize("kinds", ["f", "ch"])
def test_solve_with_pole_or_free_root_equals_python_reference(kinds: str) -> None:
    rng = np.random.default_rng(7)
    for _ in range(5):
        chain = random_chain(rng, int(rng.integers(3, 8)), kinds)
        ref = Reference(chain)
        for t in targets(rng, chain, 4):
            pole = chain.positions[0] + rng.normal(size=3) * chain.length
            assert_same(chain, chain.solve(t, pole=pole), ref.solve(t, pole=pole))
            angle = float(rng.uniform(-np.pi, np.pi))
            assert_same(chain, chain.solve(t, pole=pole, pole_angle=angle), ref.solve(t, pole=pole, pole_angle=angle))
            assert_same(chain, chain.solve(t, fixed_root=False), ref.solve(t, fixed_root=False))


def test_single_passes_equal_python_reference() -> None:
    rng = np.random.default_rng(3)
    for _ in range(20):
        chain = random_chain(rng, int(rng.integers(2, 9)), "fchtw")
        ref = Reference(chain)
        start = chain.positions + rng.normal(size=chain.positions.shape) * 0.3
        tw0 = rng.uniform(-0.5, 0.5, chain.n_bones)
        p, tw, rots = chain.forward_pass(start, chain.positions[0], tw0)
        q = [tuple(x) for x in start.tolist()]
        tw_ref = tw0.tolist()
        rots_ref = ref.forward_limited(q, tuple(chain.positions[0]), tw_ref, I3)
        np.testing.assert_allclose(p, q, rtol=0, atol=1e-12 * chain.length)
        np.testing.assert_allclose(tw, tw_ref, rtol=0, atol=1e-12)
        np.testing.assert_allclose(rots, np.array(rots_ref), rtol=0, atol=1e-12)
        target = chain.positions[0] + rng.normal(size=3)
        back = chain.backward_pass(p, target, rots)
        ref.backward_limited(q, tuple(target), rots_ref)
        np.testing.assert_allclose(back, q, rtol=0, atol=1e-12 * chain.length)
        # each pass keeps every bone's length
        np.testing.assert_allclose(np.linalg.norm(np.diff(back, axis=0), axis=1), chain.lengths, rtol=1e-12)


def test_rest_rotations_are_exactly_identity() -> None:
    rng = np.random.default_rng(5)
    chain = random_chain(rng, 6, "fchtw")
    assert np.array_equal(chain.rotations(chain.positions), np.broadcast_to(np.eye(3), (7, 3, 3)))


def test_inner_cone_shortcut_returns_what_the_projection_returns():
    """Directions inside a cone's inner cone skip the swing; the result is project's, bit for bit."""
    from ik import fabrik

    rng = np.random.default_rng(7)
    u0 = (0.0, 1.0, 0.0)
    ref = (1.0, 0.0, 0.0)
    for half in [(0.9, 0.5), (0.3, 0.3), (2.5, 1.7), (1e-3, 0.4)]:
        kind, params = np.array([fabrik.CONE]), np.array([half])
        inner = fabrik.cone_inner_bounds(kind, params)
        a = min(half)
        # swing angles around the inner half-angle, in every direction, including right on it
        theta = np.concatenate([a * (1.0 + rng.uniform(-1e-5, 1e-5, 300)), rng.uniform(0.0, np.pi, 300), [a, 0.0]])
        phi = rng.uniform(0.0, 2.0 * np.pi, len(theta))
        dirs = np.stack([np.sin(theta) * np.cos(phi), np.cos(theta), np.sin(theta) * np.sin(phi)], axis=1)
        shortcut = 0
        for u in map(tuple, dirs):
            got = fabrik._project_bounded(fabrik.CONE, half[0], half[1], inner, 0, u, u0, ref)
            assert got == fabrik.project(fabrik.CONE, half[0], half[1], u, u0, ref)
            shortcut += got == u
        assert shortcut > 0
