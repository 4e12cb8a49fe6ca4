"""ik.Tree: several end effectors on chains meeting at sub-bases (centroid rule)."""

from __future__ import annotations

import numpy as np
import pytest

import ik
from rigkit.errors import IKError


def humanoid(constraints=None):
    spine = ik.Chain([[0.0, 0, 0], [0, 1, 0], [0, 2, 0], [0, 3, 0]])
    left = ik.Chain([[0.0, 3, 0], [1, 3, 0], [2, 3, 0]], constraints=constraints)
    right = ik.Chain([[0.0, 3, 0], [-1, 3, 0], [-2, 3, 0]], constraints=constraints)
    head = ik.Chain([[0.0, 3, 0], [0, 3.5, 0]])
    return ik.Tree([spine, left, right, head], parents=[None, 0, 0, 0])


def test_two_arms_reach_their_targets_and_share_the_sub_base():
    tree = humanoid()
    rng = np.random.default_rng(0)
    for _ in range(10):
        # targets from a random pose: reachable together
        lt = np.array([1.2, 2.6, 0.5]) + 0.3 * rng.normal(size=3)
        rt = np.array([-1.3, 2.9, -0.4]) + 0.3 * rng.normal(size=3)
        r = tree.solve({1: lt, 2: rt}, max_iterations=500)
        assert r.reached, r.errors
        sub = r.results[0].positions[-1]
        for k in (1, 2, 3):
            np.testing.assert_array_equal(r.results[k].positions[0], sub)
        for res in r.results:
            np.testing.assert_allclose(
                np.linalg.norm(np.diff(res.positions, axis=0), axis=1), res.chain.lengths, rtol=1e-12
            )
            np.testing.assert_allclose(res.joint_motors().apply(res.chain.positions), res.positions, atol=1e-12)
        np.testing.assert_array_equal(r.results[0].positions[0], [0, 0, 0])


def test_sub_base_goes_to_the_centroid_of_the_proposals():
    """Two arms pulled to symmetric unreachable targets: the spine leans neither way."""
    tree = humanoid()
    r = tree.solve({1: [10.0, 3.0, 0.0], 2: [-10.0, 3.0, 0.0]})
    np.testing.assert_allclose(r.results[0].positions[:, 0], 0.0, atol=1e-9)
    assert not r.reached


def test_constrained_arms_keep_their_limits_relative_to_the_spine():
    cone = ik.BallSocket((0.5, 0.5))
    tree = humanoid(constraints=[cone, cone])
    r = tree.solve({1: [0.0, 5.0, 1.0], 2: [0.5, 0.0, -1.0]})
    spine_last = r.results[0].rotations()[-1]
    for k in (1, 2):
        res = r.results[k]
        d0 = res.positions[1] - res.positions[0]
        rest = res.chain.positions[1] - res.chain.positions[0]
        carried = spine_last @ rest
        angle = np.arccos(np.clip(d0 @ carried / np.linalg.norm(d0) / np.linalg.norm(carried), -1, 1))
        assert angle <= 0.5 + 1e-9


def test_tree_validation():
    spine = ik.Chain([[0.0, 0, 0], [0, 1, 0]])
    arm = ik.Chain([[0.0, 1.5, 0], [1, 1.5, 0]])
    with pytest.raises(IKError, match="sub-base"):
        ik.Tree([spine, arm], [None, 0])
    arm = ik.Chain([[0.0, 1, 0], [1, 1, 0]])
    with pytest.raises(IKError):
        ik.Tree([spine, arm], [None, None])
    with pytest.raises(IKError):
        ik.Tree([spine, arm], [1, 0])
    tree = ik.Tree([spine, arm], [None, 0])
    with pytest.raises(IKError, match="sub-base"):
        tree.solve({0: [0, 1, 0]})
    with pytest.raises(IKError):
        tree.solve({1: [np.nan, 0, 0]})
    with pytest.raises(IKError):
        tree.solve({})
