"""Joint motors of solved poses: posed frame × inverse rest frame, by parallel transport."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

import ik
from rigkit import Motor
from rigkit.errors import IKError


def chain_and_pose(seed, n=6, **kw):
    rng = np.random.default_rng(seed)
    steps = np.tile([0.0, 1.0, 0.0], (n, 1)) + 0.4 * rng.normal(size=(n, 3))
    chain = ik.Chain(np.vstack([np.zeros(3), np.cumsum(steps, axis=0)]), **kw)
    target = rng.normal(size=3) * 0.5 * chain.length
    return chain, chain.solve(target)


@pytest.mark.parametrize("seed", range(5))
def test_motor_maps_rest_joints_onto_posed_joints(seed):
    chain, r = chain_and_pose(seed)
    q = r.joint_motors()
    assert isinstance(q, Motor) and q.shape == (len(chain),)
    np.testing.assert_allclose(q.apply(chain.positions), r.positions, atol=1e-12 * chain.length)
    # and each motor rotates the rest bone onto the posed bone
    rest_d = np.diff(chain.positions, axis=0)
    posed_d = np.diff(r.positions, axis=0)
    np.testing.assert_allclose(q[:-1].apply_vector(rest_d), posed_d, atol=1e-12 * chain.length)
    # the end effector's motor rotates like the last bone
    np.testing.assert_allclose(
        q[-1].as_quaternion() * np.sign(q[-1].as_quaternion() @ q[-2].as_quaternion()),
        q[-2].as_quaternion(),
        atol=1e-12,
    )


@pytest.mark.parametrize("seed", range(3))
@pytest.mark.parametrize("given_frames", [False, True])
def test_motor_is_posed_frame_times_inverse_rest_frame(seed, given_frames):
    frames = Rotation.random(7, random_state=seed) if given_frames else None
    chain, r = chain_and_pose(seed, frames=frames)
    np.testing.assert_allclose(r.joint_motors().apply(chain.positions), r.positions, atol=1e-12 * chain.length)
    rest = Motor.from_rotation(Rotation.from_matrix(chain.frames), chain.positions)
    posed = r.joint_frames()
    expect = posed * rest.inv()
    assert np.all(r.joint_motors().approx_equal(expect, atol=1e-12))


def test_rest_pose_gives_exact_identity():
    rng = np.random.default_rng(2)
    rest = np.cumsum(rng.normal(size=(7, 3)), axis=0)
    for frames in (None, Rotation.random(7, random_state=3)):
        chain = ik.Chain(rest, frames=frames)
        q = chain.joint_motors(chain.positions)
        np.testing.assert_array_equal(np.abs(q.as_array()), Motor.identity(7).as_array())
        # solving for the rest end effector from the rest pose keeps it, exactly
        r = chain.solve(chain.positions[-1])
        assert r.iterations == 0
        np.testing.assert_array_equal(np.abs(r.joint_motors().as_array()), Motor.identity(7).as_array())


def test_minimal_rotation_no_invented_twist():
    """Each bone's frame turns by the minimal rotation relative to its parent: the relative
    rotation's axis is perpendicular to the bone (no twist about it)."""
    chain, r = chain_and_pose(4)
    D = r.rotations()
    for i in range(1, chain.n_bones):
        rel = D[i] @ D[i - 1].T  # rotation of bone i beyond its parent's
        rotvec = Rotation.from_matrix(rel).as_rotvec()
        carried = D[i - 1] @ (chain.positions[i + 1] - chain.positions[i])
        carried /= np.linalg.norm(carried)
        assert abs(rotvec @ carried) < 1e-9


def test_batched_positions_give_batched_motors():
    n = 5
    chain = ik.Chain(np.arange(n + 1)[:, None] * [[1.0, 0.0, 0.0]])
    rng = np.random.default_rng(0)
    targets = rng.normal(size=(4, 3)) * 2
    batch = ik.solve_batch(np.broadcast_to(chain.positions, (4, n + 1, 3)), targets)
    q = chain.joint_motors(batch.positions)
    assert q.shape == (4, n + 1)
    for b in range(4):
        single = chain.solve(targets[b]).joint_motors()
        assert np.all(q[b].approx_equal(single, atol=1e-12))


def test_joint_motors_rejects_bad_positions():
    chain = ik.Chain([[0.0, 0, 0], [1, 0, 0], [2, 0, 0]])
    with pytest.raises(IKError):
        chain.joint_motors(np.zeros((2, 3)))
    with pytest.raises(IKError):
        chain.joint_motors([[0.0, 0, 0], [0, 0, 0], [1, 0, 0]])
    with pytest.raises(IKError):
        chain.joint_motors([[0.0, 0, 0], [np.nan, 0, 0], [1, 0, 0]])


def test_one_pose_rotations_equal_the_batched_formula():
    from ik import BallSocket, Chain

    rng = np.random.default_rng(11)
    rest = np.cumsum(rng.normal(size=(9, 3)), axis=0)
    chain = Chain(rest, constraints=[BallSocket(half_angles=(0.6, 0.4))] * 8)
    for _ in range(5):
        res = chain.solve(rest[0] + rng.normal(size=3) * 2.0, tolerance=1e-6)
        twist = rng.normal(size=8) * 0.3
        one = chain.rotations(res.positions, twist)
        batched = chain.rotations(res.positions[None], twist[None])[0]
        np.testing.assert_allclose(one, batched, atol=1e-14)
    np.testing.assert_array_equal(chain.rotations(rest), np.broadcast_to(np.eye(3), (9, 3, 3)))
