"""Joint limits: every solved pose satisfies them (checked independently from the joint
motors), reachable targets inside the limits are mostly reached, and the cone is elliptical."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

import ik
from ik.frames import axis_angle, minimal_rotation
from rigkit.errors import IKError


def local_state(chain, result):
    """(local bone directions u_i, local rotations L_i) from the joint motors alone."""
    D = result.joint_motors().as_rotation().as_matrix()
    F = chain.frames
    d = np.diff(result.positions, axis=0)
    d /= np.linalg.norm(d, axis=1)[:, None]
    us, Ls = [], []
    prev = np.eye(3)
    for i in range(chain.n_bones):
        C = prev @ F[i]
        us.append(C.T @ d[i])
        Ls.append(C.T @ D[i] @ F[i])
        prev = D[i]
    return np.array(us), np.array(Ls)


def twist_about(L, axis):
    q = Rotation.from_matrix(L).as_quat()
    return float((2 * np.arctan2(q[:3] @ axis, q[3]) + np.pi) % (2 * np.pi) - np.pi)


def least_aligned_perp(u0):
    e = np.eye(3)[np.argmin(np.abs(u0))]
    e = e - (e @ u0) * u0
    return e / np.linalg.norm(e)


def check_limits(chain, result, atol=1e-9):
    us, Ls = local_state(chain, result)
    for i, c in enumerate(chain.constraints):
        u0, u, L = chain.rest_axes[i], us[i], Ls[i]
        np.testing.assert_allclose(L @ u0, u, atol=1e-9)  # the frame follows the bone
        if isinstance(c, ik.Hinge):
            h = np.asarray(c.axis) - (np.asarray(c.axis) @ u0) * u0
            h /= np.linalg.norm(h)
            assert abs(u @ h) <= atol
            angle = np.arctan2(u @ np.cross(h, u0), u @ u0)
            assert c.limits[0] - atol <= angle <= c.limits[1] + atol, (i, angle)
            np.testing.assert_allclose(L, Rotation.from_rotvec(angle * h).as_matrix(), atol=1e-9)
        elif isinstance(c, ik.BallSocket):
            if c.half_angles is not None:
                ea = least_aligned_perp(u0)
                eb = np.cross(u0, ea)
                theta = np.arccos(np.clip(u @ u0, -1, 1))
                w = u - (u @ u0) * u0
                if np.linalg.norm(w) > 1e-12:
                    w /= np.linalg.norm(w)
                    a, b = c.half_angles
                    assert (theta * (w @ ea) / a) ** 2 + (theta * (w @ eb) / b) ** 2 <= 1 + 1e-9, i
            if c.twist is not None:
                # twist of L about the bone after removing the swing
                swing = minimal_rotation(u0, u, least_aligned_perp(u0))
                tau = twist_about(swing.T @ L, u0)
                assert c.twist[0] - atol <= tau <= c.twist[1] + atol, (i, tau, c.twist)


def valid_pose_end(rng, chain, shrink=0.8):
    """End effector of a random pose inside the cone limits (a reachable target)."""
    prev, p = np.eye(3), chain.positions[0].copy()
    for i, c in enumerate(chain.constraints):
        C = prev @ chain.frames[i]
        u0 = chain.rest_axes[i]
        ea = least_aligned_perp(u0)
        eb = np.cross(u0, ea)
        a, b = c.half_angles
        r, phi = shrink * np.sqrt(rng.uniform()), rng.uniform(0, 2 * np.pi)
        x, y = r * a * np.cos(phi), r * b * np.sin(phi)
        theta = np.hypot(x, y)
        u = np.cos(theta) * u0 + np.sin(theta) * (x * ea + y * eb) / max(theta, 1e-300)
        d = C @ u
        p = p + chain.lengths[i] * d
        prev = (
            minimal_rotation(prev @ (chain.positions[i + 1] - chain.positions[i]) / chain.lengths[i], d, C @ ea) @ prev
        )
    return p


def straight(n, axis=(0.0, 1.0, 0.0)):
    return np.arange(n + 1)[:, None] * np.asarray(axis)


def test_cone_limits_hold_and_reachable_targets_are_reached():
    rng = np.random.default_rng(0)
    chain = ik.Chain(straight(5), constraints=[ik.BallSocket((0.9, 0.5))] * 5)
    reached = 0
    trials = 40
    for _ in range(trials):
        r = chain.solve(valid_pose_end(rng, chain), tolerance=1e-4, max_iterations=300)
        check_limits(chain, r)
        np.testing.assert_allclose(np.linalg.norm(np.diff(r.positions, axis=0), axis=1), 1.0, rtol=1e-12)
        reached += r.reached
    assert reached >= 0.95 * trials, reached


def test_limits_hold_for_arbitrary_targets():
    rng = np.random.default_rng(1)
    cons = [
        ik.BallSocket((1.2, 0.6), twist=(-1.0, 1.0)),
        ik.Hinge((1.0, 0.0, 0.0), (0.0, 2.5)),
        ik.TwistLimit(-0.5, 0.5),
        ik.BallSocket((0.4, 0.8)),
    ]
    chain = ik.Chain(straight(4), constraints=cons)
    for _ in range(30):
        t = rng.normal(size=3) * 3
        r = chain.solve(t, pole=rng.normal(size=3) * 4 if rng.uniform() < 0.3 else None)
        check_limits(chain, r)
        np.testing.assert_allclose(np.linalg.norm(np.diff(r.positions, axis=0), axis=1), 1.0, rtol=1e-12)


def test_cone_is_elliptical():
    """Pulled far toward e_a the bone swings by alpha; toward e_b only by beta."""
    chain = ik.Chain(straight(1), constraints=[ik.BallSocket((1.0, 0.3))])
    u0 = chain.rest_axes[0]
    ea = least_aligned_perp(u0)
    eb = np.cross(u0, ea)
    F = chain.frames[0]
    for axis, limit in ((ea, 1.0), (eb, 0.3), (-ea, 1.0), (-eb, 0.3)):
        r = chain.solve(F @ (np.cos(1.4) * u0 + np.sin(1.4) * axis) * 5.0)
        d = r.positions[1] - r.positions[0]
        assert np.isclose(np.arccos(np.clip(F.T @ d @ u0, -1, 1)), limit, atol=1e-9)


def test_hinge_uses_parent_twist_to_turn_its_plane():
    """An elbow whose rest plane does not hold the target reaches it by twisting the
    upper arm; with the twist locked it cannot."""
    free = ik.Chain(straight(2), constraints=[ik.BallSocket(twist=(-np.pi, np.pi)), ik.Hinge((1.0, 0, 0), (0.0, 2.8))])
    locked = ik.Chain(straight(2), constraints=[ik.BallSocket(twist=(0.0, 0.0)), ik.Hinge((1.0, 0, 0), (0.0, 2.8))])
    # hinge plane at rest: world y-z... pick a target off it
    target = np.array([0.9, 0.9, 0.3])
    r = free.solve(target, max_iterations=200)
    check_limits(free, r)
    assert r.reached, r.error
    assert abs(r.twist[0]) > 1e-3
    r2 = locked.solve(target, max_iterations=200)
    check_limits(locked, r2)
    np.testing.assert_array_equal(r2.twist, 0.0)


def test_unreachable_with_limits_is_as_straight_as_allowed():
    chain = ik.Chain(straight(3), constraints=[ik.BallSocket((0.3, 0.3))] * 3)
    r = chain.solve([0.0, 50.0, 1.0])
    check_limits(chain, r)
    np.testing.assert_allclose(np.diff(r.positions, axis=0) @ [0, 1, 0], 1.0, atol=1e-3)


def test_constraint_validation():
    with pytest.raises(IKError):
        ik.BallSocket((0.0, 1.0))
    with pytest.raises(IKError):
        ik.BallSocket((1.0, 4.0))
    with pytest.raises(IKError):
        ik.Hinge((0, 0, 0))
    with pytest.raises(IKError):
        ik.Hinge((1, 0, 0), (1.0, -1.0))
    with pytest.raises(IKError):
        ik.TwistLimit(0.5, np.nan)
    with pytest.raises(IKError, match="parallel"):
        ik.Chain(straight(2), constraints={1: ik.Hinge((0.0, 1.0, 0.0))})  # axis along the bone
    with pytest.raises(IKError):
        ik.Chain(straight(2), constraints=[None])
    with pytest.raises(IKError):
        ik.Chain(straight(2), constraints={5: ik.BallSocket()})
    with pytest.raises(IKError):
        ik.Chain(straight(2), constraints=["cone", None])


@settings(max_examples=40)
@given(seed=st.integers(0, 2**32 - 1), n=st.integers(2, 6))
def test_random_limits_random_frames_random_targets(seed, n):
    """Any mix of limits, any rest frames, any target: the solved pose is within every
    limit and keeps every bone length."""
    rng = np.random.default_rng(seed)
    steps = rng.normal(size=(n, 3))
    rest = np.vstack([np.zeros(3), np.cumsum(steps, axis=0)])
    frames = Rotation.random(n + 1, random_state=int(rng.integers(1 << 31)))
    cons = []
    for _i in range(n):
        kind = rng.integers(4)
        if kind == 0:
            cons.append(
                ik.BallSocket(tuple(rng.uniform(0.1, np.pi, 2)), twist=tuple(np.sort(rng.uniform(-np.pi, np.pi, 2))))
            )
        elif kind == 1:
            lo, hi = np.sort(rng.uniform(-np.pi, np.pi, 2))
            cons.append(ik.Hinge(tuple(rng.normal(size=3)), (lo, hi)))
        elif kind == 2:
            cons.append(ik.TwistLimit(*np.sort(rng.uniform(-1, 1, 2))))
        else:
            cons.append(None)
    try:
        chain = ik.Chain(rest, frames=frames, constraints=cons)
    except IKError:  # a random hinge axis along its bone
        return
    target = rng.normal(size=3) * rng.uniform(0.1, 1.5) * np.linalg.norm(steps, axis=1).sum()
    r = chain.solve(target, max_iterations=60)
    check_limits(chain, r, atol=1e-8)
    np.testing.assert_allclose(np.linalg.norm(np.diff(r.positions, axis=0), axis=1), chain.lengths, rtol=1e-12)
    assert np.all(np.isfinite(r.positions))


def test_smooth_path_with_limits_moves_smoothly():
    """Warm-started along a smooth path with cone and twist limits: every joint moves by about
    the target's step and every joint motor turns by a small angle — no flips, no jitter."""
    n = 8
    chain = ik.Chain(straight(n), constraints=[ik.BallSocket((0.6, 0.4), twist=(-0.5, 0.5))] * n)
    s = np.linspace(0.0, 2 * np.pi, 300)
    path = np.stack([2.0 * np.cos(s), 6.0 + np.sin(2 * s), 2.0 * np.sin(s)], axis=1)
    step = np.linalg.norm(np.diff(path, axis=0), axis=1).max()
    prev = chain.solve(path[0])
    motors = prev.joint_motors()
    for t in path[1:]:
        r = chain.solve(t, initial=prev, tolerance=1e-4)
        assert r.reached
        check_limits(chain, r)
        m = r.joint_motors()
        assert np.linalg.norm(r.positions - prev.positions, axis=1).max() <= 2.0 * step
        assert (m * motors.inv()).angle.max() <= 2.0 * step
        prev, motors = r, m


def test_full_reach_and_beyond_with_limits():
    chain = ik.Chain(straight(4), constraints=[ik.BallSocket((0.5, 0.5))] * 4)
    for y, reached in ((4.0, True), (4.0 - 1e-7, True), (40.0, False)):
        r = chain.solve([0.0, y, 0.0])
        assert r.reached == reached
        np.testing.assert_allclose(r.positions, straight(4), atol=1e-12)
        check_limits(chain, r)


def test_axis_angle_is_scipys_rotation_from_rotvec():
    """Rodrigues' formula against scipy's quaternion route, batched and broadcast, 0 and π included."""
    rng = np.random.default_rng(7)
    axes = rng.normal(size=(200, 3))
    axes /= np.linalg.norm(axes, axis=1, keepdims=True)
    angles = np.concatenate([[0.0, np.pi, -np.pi, 2 * np.pi, 1e-9], rng.uniform(-7.0, 7.0, 195)])
    want = Rotation.from_rotvec(axes * angles[:, None]).as_matrix()
    np.testing.assert_allclose(axis_angle(axes, angles), want, rtol=0, atol=1e-14)
    r = axis_angle(axes[0], 0.3)  # one axis, one angle
    np.testing.assert_allclose(r, Rotation.from_rotvec(0.3 * axes[0]).as_matrix(), rtol=0, atol=1e-15)
    assert r.shape == (3, 3)
    np.testing.assert_allclose(r @ r.T, np.eye(3), rtol=0, atol=1e-15)
    np.testing.assert_array_equal(axis_angle(axes, 0.0), np.broadcast_to(np.eye(3), (200, 3, 3)))


def test_nearly_straight_limb_aimed_at_rest_keeps_its_knee_side():
    """A limb at 99.9 % of full reach at rest, warm-started bent, aimed back at its rest
    effector: within tolerance of full reach, yet the knee returns to the side it bends to at
    rest (and the pole), not wherever a straightened start and the limits put it."""
    rest = np.array([[0.0, 0.0, 0.0], [0.0, -1.0, -0.04], [0.0, -2.0, 0.0]])  # the knee behind the line
    hinge = ik.Hinge(axis=(1.0, 0.0, 0.0), limits=(-0.2, 2.0))
    chain = ik.Chain(rest, constraints=[ik.BallSocket((1.2, 1.2)), hinge])
    pole = np.array([0.0, -1.0, -3.0])
    tol = 1e-3 * chain.length
    assert np.linalg.norm(rest[-1] - rest[0]) >= chain.length - tol  # within tolerance of full reach
    bent = chain.solve([0.0, -1.6, 0.5], pole=pole, tolerance=tol)
    assert bent.reached and bent.positions[1][2] < -0.1
    back = chain.solve(rest[-1], pole=pole, tolerance=tol, initial=bent)
    assert back.reached
    assert back.positions[1][2] < -0.02 and abs(back.positions[1][0]) < 1e-6  # behind, in the pole's plane
    check_limits(chain, back)
