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
    with pytest.raises(IKError):
        tree.solve({1: [np.nan, 0, 0]})
    with pytest.raises(IKError):
        tree.solve({})


def test_a_tree_of_one_branch_is_its_chain_bit_for_bit():
    chain = ik.Chain([[0.0, 0, 0], [0, 1, 0], [0.2, 2, 0], [0, 3, 0.1]], constraints={1: ik.BallSocket((0.6, 0.6))})
    rng = np.random.default_rng(3)
    for _ in range(5):
        t = rng.normal(size=3)
        a = ik.Tree([chain], [None]).solve({0: t}).results[0]
        b = chain.solve(t)
        np.testing.assert_array_equal(a.positions, b.positions)
        np.testing.assert_array_equal(a.twist, b.twist)


def posed_ends(tree, rng, angle=0.35):
    """End joint of every chain after turning each bone by a random rotation (forward
    kinematics; the first bones leaving a sub-base turn with the parent's last bone, those
    leaving the root alike): targets a rigid tree reaches together."""
    from scipy.spatial.transform import Rotation

    ends, last, fan = {}, {}, {}
    order: list[int] = []
    while len(order) < len(tree.chains):  # parents first
        order += [k for k, p in enumerate(tree.parents) if k not in order and (p is None or p in order)]
    for k in order:
        c, parent = tree.chains[k], tree.parents[k]
        p = [c.positions[0] if parent is None else ends[parent]]
        prev = np.eye(3) if parent is None else last[parent]
        for i in range(c.n_bones):
            if i == 0 and parent is not None:
                d = prev  # a rigid sub-base turns with the bone ending on it
            elif i == 0 and parent in fan:
                d = fan[parent]
            else:
                d = Rotation.from_rotvec(angle * rng.normal(size=3)).as_matrix() @ prev
                if i == 0:
                    fan[parent] = d
            p.append(p[-1] + d @ (c.positions[i + 1] - c.positions[i]))
            prev = d
        ends[k], last[k] = p[-1], prev
    return ends


def test_a_spine_target_and_both_hands_are_reached_together():
    """Targets on the spine's end and on both hands, taken from one pose, are all reached: the
    spine's end goes to its own target and the arms reach from there."""
    spine = ik.Chain([[0.0, 0, 0], [0.2, 1, 0], [0, 2, 0.1]])
    # arms of a shoulder (the fan's bone) and three bones: where the spine's target puts the
    # chest (its twist is FABRIK's, not the posing's) the hands are still within reach
    left = ik.Chain([[0.0, 2, 0.1], [0.5, 2.2, 0], [1.1, 1.9, 0.3], [1.7, 1.7, 0], [2.2, 1.5, 0.1]])
    right = ik.Chain([[0.0, 2, 0.1], [-0.5, 2.2, 0], [-1.1, 1.9, 0.3], [-1.7, 1.7, 0], [-2.2, 1.5, 0.1]])
    tree = ik.Tree([spine, left, right], [None, 0, 0], rigid=True)
    rng = np.random.default_rng(1)
    checked = 0
    for _ in range(6):
        targets = posed_ends(tree, rng)
        r = tree.solve(targets, max_iterations=300)
        for k, t in targets.items():
            res = r.results[k]
            # a hand is reachable when it lies within 90% of the reach past the shoulder
            if k == 0 or np.linalg.norm(t - res.positions[1]) <= 0.9 * res.chain.lengths[1:].sum():
                assert np.linalg.norm(res.positions[-1] - t) <= 1e-3 * res.chain.length, r.errors
                checked += 1
        for res in r.results:
            np.testing.assert_allclose(
                np.linalg.norm(np.diff(res.positions, axis=0), axis=1), res.chain.lengths, rtol=1e-12
            )
    assert checked >= 10  # of 18 targets


def test_a_rigid_fan_turns_the_first_bones_as_one_body():
    spine = ik.Chain([[0.0, 0, 0], [0, 1, 0]])
    left = ik.Chain([[0.0, 1, 0], [0.5, 1.2, 0.1], [1.5, 1, 0]])
    right = ik.Chain([[0.0, 1, 0], [-0.5, 1.2, -0.1], [-1.5, 1, 0]])
    neck = ik.Chain([[0.0, 1, 0], [0, 1.5, 0.05]])
    tree = ik.Tree([spine, left, right, neck], [None, 0, 0, 0], rigid=True)
    r = tree.solve({1: [1.0, 1.8, 0.6], 2: [-1.2, 0.5, -0.4]}, max_iterations=300)
    d = r.results[1].rotations()[0]
    for k in (2, 3):
        np.testing.assert_allclose(r.results[k].rotations()[0], d, atol=1e-12)
    for k in (1, 2, 3):  # each first bone is the rest bone turned by that one rotation
        c = tree.chains[k]
        np.testing.assert_allclose(
            r.results[k].positions[1] - r.results[k].positions[0], d @ (c.positions[1] - c.positions[0]), atol=1e-12
        )
    assert not np.allclose(d, np.eye(3))
    # below the spine the branching joint turns with the spine's last bone
    np.testing.assert_allclose(d, r.results[0].rotations()[-1], atol=1e-12)
    # and without the fan the two arms turn their first bones apart
    free = ik.Tree([spine, left, right, neck], [None, 0, 0, 0]).solve({1: [1.0, 1.8, 0.6], 2: [-1.2, 0.5, -0.4]})
    assert not np.allclose(free.results[1].rotations()[0], free.results[2].rotations()[0], atol=1e-3)


def test_root_chains_meet_at_one_point_and_a_fan_refuses_a_limited_first_joint():
    a = ik.Chain([[0.0, 0, 0], [1, 0, 0], [2, 0, 0]])
    b = ik.Chain([[0.0, 0, 0], [0, 1, 0], [0, 2, 0]])
    r = ik.Tree([a, b], [None, None], rigid=True).solve({0: [1.5, 1.0, 0.0]})
    np.testing.assert_allclose(
        r.results[1].positions[1] - r.results[1].positions[0], r.results[0].rotations()[0] @ [0.0, 1.0, 0.0], atol=1e-12
    )
    far = ik.Chain([[0.0, 0.5, 0], [1, 0.5, 0]])
    with pytest.raises(IKError, match="start"):
        ik.Tree([a, far], [None, None])
    limited = ik.Chain([[0.0, 0, 0], [0, 1, 0]], constraints=[ik.BallSocket((0.5, 0.5))])
    with pytest.raises(IKError, match="rigid fan"):
        ik.Tree([a, limited], [None, None], rigid=True)


def test_a_pole_bends_a_branch_toward_it():
    """The same targets, a pole on either side: each arm's elbow ends on its pole's side."""
    spine = ik.Chain([[0.0, 0, 0], [0, 1, 0]])
    arm = ik.Chain([[0.0, 1, 0], [0.3, 1.1, 0], [1.0, 1.1, 0.05], [1.7, 1.0, 0]])
    other = ik.Chain([[0.0, 1, 0], [-0.3, 1.1, 0], [-1.0, 1.1, 0.05], [-1.7, 1.0, 0]])
    tree = ik.Tree([spine, arm, other], [None, 0, 0], rigid=True)
    targets = {1: [1.1, 1.2, 0.3], 2: [-1.2, 0.9, -0.2]}
    for side in (1.0, -1.0):
        r = tree.solve(targets, poles={1: [0.8, 1.0, 3.0 * side]}, max_iterations=300)
        assert r.errors[1] <= 1e-3 * arm.length
        p = r.results[1].positions
        line = (p[-1] - p[1]) / np.linalg.norm(p[-1] - p[1])
        elbow = p[2] - p[1] - ((p[2] - p[1]) @ line) * line
        pole = np.array([0.8, 1.0, 3.0 * side]) - p[1]
        pole -= (pole @ line) * line
        assert elbow @ pole > 0.0
    with pytest.raises(IKError, match="poles"):
        tree.solve(targets, poles={7: [0.0, 0.0, 0.0]})
