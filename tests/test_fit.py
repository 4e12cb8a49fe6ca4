"""Least-squares B-spline fitting of joint motors in log space."""

import itertools

import numpy as np
import pytest
from scipy.spatial.transform import RigidTransform

from rigkit import Motor
from rigkit.errors import FitError, InputError
from skins.bases import bezier, bspline, clamped_uniform_knots, lagrange
from skins.fit import KeyFitter, chord_parameters, fit_key_motors, path_motions, unwrap_logs

RNG = np.random.default_rng(11)


def chain(n, rng, bend=0.35, length=1.0):
    """Joint motors of an FK chain: each joint turns by a random rotation about its own origin."""
    ms = [Motor.from_rotvec(rng.normal(size=3) * bend, rng.normal(size=3) * 0.1)]
    step = Motor.from_translation([0.0, 0.0, length / (n - 1)])
    for _ in range(n - 1):
        ms.append(ms[-1] * step * Motor.from_rotvec(rng.normal(size=3) * bend))
    return Motor.concatenate(ms)


def same_motion(a, b, atol):
    return np.abs(a.as_matrix() - b.as_matrix()).max() <= atol


@pytest.mark.parametrize("n", [4, 6, 11])
def test_interpolation_is_exact_when_keys_equal_joints(n):
    q = chain(n, RNG)
    for knots in ("averaging", "uniform"):
        fit = fit_key_motors(q, n, knots=knots)
        assert fit.method == "cholesky"
        assert fit.max_residual < 1e-12
        assert same_motion(fit.evaluate(fit.joint_parameters), q, 1e-12)
        # chord-length parameters: the first and last joints are at 0 and 1, where the keys are
        assert same_motion(fit.keys[[0, -1]], q[[0, -1]], 1e-12)
        assert np.allclose(fit.key_parameters, fit.basis.nodes)


def test_residual_does_not_grow_under_knot_refinement():
    # uniform cubic splines with 1, 2, 4, 8, 16 spans are nested spaces: the least-squares
    # residual can only fall (for K not nested, e.g. 6 → 7, there is no such guarantee)
    q = chain(40, RNG, bend=0.3)
    res = [fit_key_motors(q, 3 + spans).rms for spans in (1, 2, 4, 8, 16)]
    assert all(b <= a + 1e-12 for a, b in itertools.pairwise(res))
    assert res[-1] < 0.5 * res[0]


def test_recovers_keys_sampled_off_a_known_spline():
    basis = bspline(6, 3)
    keys = RNG.normal(size=(6, 6)) * 0.3
    lam = np.sort(RNG.random(30))
    q = Motor.exp(basis(lam) @ keys)
    fit = fit_key_motors(q, basis=basis, parameters=lam)
    assert np.abs(fit.key_logs - keys).max() < 1e-10
    assert fit.rms < 1e-12


def test_recovers_a_spline_that_turns_past_pi():
    # the keys' rotation grows to 2.6 rad half-angle (a 300° turn): principal joint logs wrap
    # around, and only neighbour-consistent unwrapping makes the fit exact again
    basis = bezier(3)
    axis = np.array([0.3, -0.5, 0.8]) / np.linalg.norm([0.3, -0.5, 0.8])
    half = np.array([0.1, 0.9, 1.8, 2.6])
    w = half[:, None] * axis
    keys = np.c_[-w[:, 2], -w[:, 1], -w[:, 0], RNG.normal(size=(4, 3)) * 0.2]
    lam = np.linspace(0.0, 1.0, 25)
    q = Motor.exp(basis(lam) @ keys)
    principal = q.log()
    assert np.abs(principal - basis(lam) @ keys).max() > 1.0  # the wrap really happens
    fit = fit_key_motors(q, basis=basis, parameters=lam)
    assert np.abs(fit.key_logs - keys).max() < 1e-9


def test_unwrap_logs_keeps_motions_and_first_log():
    q = chain(30, RNG, bend=0.5)
    logs = unwrap_logs(q.log())
    assert np.array_equal(logs[0], q.log()[0])
    assert same_motion(Motor.exp(logs), q, 1e-12)
    # each rotational part is the branch nearest its predecessor's (ω + kπω̂, k = ±1, ±2)
    w = -logs[:, [2, 1, 0]]
    for i in range(1, len(w)):
        wh = w[i] / np.linalg.norm(w[i])
        here = np.linalg.norm(w[i] - w[i - 1])
        assert all(here <= np.linalg.norm(w[i] + k * np.pi * wh - w[i - 1]) + 1e-12 for k in (-2, -1, 1, 2))
    # a steady turn about one axis unwraps to the cumulative angle (principal logs fold at π)
    angles = np.arange(0.0, 4 * np.pi, 0.3)
    axis = np.array([1.0, 2.0, 2.0]) / 3.0
    turn = Motor.from_rotvec(angles[:, None] * axis, [0.3, 0.0, 0.1])
    half = np.linalg.norm(unwrap_logs(turn.log())[:, :3], axis=1)
    assert np.allclose(half, angles / 2, atol=1e-12)
    assert not np.allclose(np.linalg.norm(turn.log()[:, :3], axis=1), angles / 2)
    # exp(B + kπ L̂) = ± exp(B): check against scipy's twist exponential (independent)
    twist = -2.0 * logs[:, [2, 1, 0, 3, 4, 5]]
    assert np.abs(RigidTransform.from_exp_coords(twist).as_matrix() - q.as_matrix()).max() < 1e-12
    # identity-rotation logs (undefined screw line) pass through untouched
    flat = np.zeros((3, 6))
    flat[:, 3:] = RNG.normal(size=(3, 3))
    assert np.array_equal(unwrap_logs(flat), flat)


def test_unwrap_logs_is_continuous_along_any_axis_of_a_batch():
    # three steady turns past 2π, interleaved on axis 1 of a (3, N, 6) batch: each row
    # unwraps on its own, to its cumulative angle, and the steps between neighbours stay small
    angles = np.arange(0.0, 5 * np.pi, 0.25)
    axes = RNG.normal(size=(3, 3))
    axes /= np.linalg.norm(axes, axis=1)[:, None]
    turns = [Motor.from_rotvec(angles[:, None] * a, RNG.normal(size=3)) for a in axes]
    logs = np.stack([t.log() for t in turns])  # (3, N, 6)
    out = unwrap_logs(logs, axis=1)
    for r in range(3):
        assert np.array_equal(out[r], unwrap_logs(logs[r]))
        assert np.allclose(np.linalg.norm(out[r, :, :3], axis=1), angles / 2, atol=1e-12)
        assert same_motion(Motor.exp(out[r]), turns[r], 1e-12)
    assert np.abs(np.diff(out[:, :, :3], axis=1)).max() <= 0.125 + 1e-12
    assert np.array_equal(unwrap_logs(logs[0, 0]), logs[0, 0])  # one log: nothing to unwrap


def test_ill_conditioned_knots_use_svd_and_stay_accurate():
    # three interior knots packed into [1e-4, 3e-4] with only two joints among them: full
    # rank, but cond(AᵀA) ≈ 1e11, far beyond what Cholesky of the normal equations can take
    s = 1e-4
    basis = bspline(degree=3, knots=np.r_[np.zeros(4), s, 2 * s, 3 * s, np.ones(4)])
    lam = np.sort(np.r_[np.linspace(0, 1, 40), 1.5 * s, 2.9 * s])
    keys = RNG.normal(size=(len(basis), 6)) * 0.3
    q = Motor.exp(basis(lam) @ keys)
    fit = fit_key_motors(q, basis=basis, parameters=lam)
    assert fit.method == "svd"
    assert 1e10 < fit.condition < 1e13 and fit.rank == len(basis)
    assert fit.rms < 1e-12  # data from the spline space is reproduced
    assert np.abs(fit.key_logs - keys).max() < 1e-5  # and the keys, as well as cond allows
    forced = fit_key_motors(q, basis=basis, parameters=lam, cond_limit=np.inf)
    assert forced.method == "cholesky"  # allowed when asked, and still checked for accuracy


def test_rank_deficient_fit_is_refused_or_minimum_norm():
    # three knots in [0.001, 0.003] and no joint there: two functions see one joint only
    basis = bspline(degree=3, knots=np.r_[np.zeros(4), 0.001, 0.002, 0.003, np.ones(4)])
    lam = np.linspace(0, 1, 20)
    q = chain(20, RNG)
    with pytest.raises(FitError, match="rank"):
        fit_key_motors(q, basis=basis, parameters=lam)
    fit = fit_key_motors(q, basis=basis, parameters=lam, rank_deficient="minimum_norm")
    assert fit.rank < len(basis) and fit.method == "svd"
    assert np.all(np.isfinite(fit.key_logs))
    with pytest.raises(FitError, match="cannot be fitted"):
        fit_key_motors(q[:3], basis=bspline(5, 3), parameters=np.linspace(0, 1, 3))


def test_other_bases_and_defaults():
    q = chain(9, RNG)
    fit = fit_key_motors(q, basis=lagrange(2))
    assert len(fit.keys) == 3 and fit.max_residual < 1.0
    small = fit_key_motors(q, 2)  # degree lowered to 1: a single screw
    assert small.basis.degree == 1
    full = fit_key_motors(q)
    assert len(full.keys) == 9


def test_chord_parameters():
    pts = np.array([[0, 0, 0], [1, 0, 0], [1, 3, 0], [1, 3, 0]], dtype=float)
    assert np.allclose(chord_parameters(pts), [0, 0.25, 1, 1])
    assert np.allclose(chord_parameters(pts, "centripetal"), [0, 1 / (1 + 3**0.5), 1, 1])
    assert np.allclose(chord_parameters(np.zeros((4, 3))), np.linspace(0, 1, 4))
    assert np.allclose(chord_parameters(pts, "uniform"), np.linspace(0, 1, 4))
    with pytest.raises(InputError):
        chord_parameters(pts, "bogus")


def test_bad_arguments():
    q = chain(5, RNG)
    with pytest.raises(InputError, match="n_keys"):
        fit_key_motors(q, 6)
    with pytest.raises(InputError, match="one value per joint"):
        fit_key_motors(q, 3, parameters=[0, 1])
    with pytest.raises(InputError, match=r"\[0, 1\]"):
        fit_key_motors(q, 3, parameters=[0, 0.2, 0.5, 0.7, 1.5])
    with pytest.raises(InputError, match="knots"):
        fit_key_motors(q, 4, knots="random")
    with pytest.raises(InputError, match="N >= 2"):
        fit_key_motors(q[:1])
    assert clamped_uniform_knots(4, 3).size == 8


def test_fixed_keys_are_held_and_the_rest_fitted():
    basis = bspline(6, 3)
    keys = RNG.normal(size=(6, 6)) * 0.1
    keys[:, 2] -= np.linspace(0.2, 2.2, 6)  # turning up to 250° about x: past π the branch matters
    lam = np.sort(np.r_[0.0, RNG.random(28), 1.0])
    q = Motor.exp(basis(lam) @ keys)
    last = Motor(-Motor.exp(keys[5]).as_array())  # the same motion, other sign
    assert np.abs(last.log() - keys[5]).max() > 1.0  # its principal log is on the other branch
    # holding keys at their true motors leaves the others exactly recoverable
    fit = fit_key_motors(q, basis=basis, parameters=lam, fixed={0: Motor.exp(keys[0]), 5: last})
    assert np.abs(fit.key_logs - keys).max() < 1e-9 and fit.rms < 1e-12
    # holding key 0 at the identity: S(0) is exactly the identity, at a residual cost
    free = fit_key_motors(q, basis=basis, parameters=lam)
    pinned = fit_key_motors(q, basis=basis, parameters=lam, fixed={0: Motor.identity()})
    assert np.array_equal(pinned.evaluate(0.0).as_matrix(), np.eye(4))
    assert pinned.rms >= free.rms
    with pytest.raises(InputError, match="outside"):
        fit_key_motors(q, basis=basis, parameters=lam, fixed={6: Motor.identity()})
    with pytest.raises(InputError, match="every key"):
        fit_key_motors(q, basis=basis, parameters=lam, fixed={j: Motor.identity() for j in range(6)})


def test_path_motions_is_the_fitted_path_relative_to_the_rest_path():
    rng = np.random.default_rng(3)
    rest_q, posed_q = chain(8, rng), chain(8, rng, bend=0.6)
    basis = bspline(5, 3)
    lam = np.linspace(0.0, 1.0, 8)
    rest, posed = (fit_key_motors(q, basis=basis, parameters=lam) for q in (rest_q, posed_q))
    base = Motor.from_rotvec([0.2, -0.1, 0.4], [0.5, 0.0, -0.3])
    u = np.linspace(0.0, 1.0, 17)
    m = path_motions(basis, base, posed.key_logs, rest.key_logs, u)
    # independent: the two fitted paths, each moved into the base frame
    ref = (base * posed.evaluate(u)) * (base * rest.evaluate(u)).inv()
    assert same_motion(m, ref, 1e-12)
    np.testing.assert_allclose(posed.evaluate_logs(u), basis(u) @ posed.key_logs, atol=0)
    # at rest the motion is the identity everywhere
    assert same_motion(path_motions(basis, base, rest.key_logs, rest.key_logs, u), Motor.identity(len(u)), 1e-12)
    # a batch of poses gives one row of motions per pose
    batch = path_motions(basis, None, np.stack([posed.key_logs, rest.key_logs]), rest.key_logs, u)
    assert batch.shape == (2, len(u))
    assert same_motion(batch[0], posed.evaluate(u) * rest.evaluate(u).inv(), 1e-12)
    with pytest.raises(InputError, match="key_logs"):
        path_motions(basis, None, posed.key_logs[:3], rest.key_logs, u)


def test_keyfitter_takes_this_calls_values_for_held_keys():
    rng = np.random.default_rng(5)
    q = chain(7, rng)
    basis = bspline(4, 3)
    lam = np.linspace(0.0, 1.0, 7)
    fitter = KeyFitter(basis, lam, fixed={0: Motor.identity(), 3: Motor.identity()})
    tip = q[-1]
    held = fitter.fit(q, fixed={3: tip})
    # the same as a fitter built with that value held
    ref = KeyFitter(basis, lam, fixed={0: Motor.identity(), 3: tip}).fit(q)
    np.testing.assert_allclose(held.key_logs, ref.key_logs, atol=1e-12)
    assert same_motion(held.keys[3], tip, 1e-12)
    with pytest.raises(InputError, match=r"keys \[1\] were not held"):
        fitter.fit(q, fixed={1: tip})


@pytest.mark.parametrize("cond_limit", [1e8, 1.0])  # Cholesky, and the SVD path forced
def test_fit_logs_is_the_least_squares_solution_with_the_held_keys(cond_limit):
    """The compiled fit agrees with numpy's least squares on the free keys, and with fit()."""
    rng = np.random.default_rng(21)
    q = chain(9, rng, bend=0.6)
    basis = bspline(5, 3)
    lam = chord_parameters(q.translation)
    fitter = KeyFitter(basis, lam, fixed={0: Motor.identity(), 4: Motor.identity()}, cond_limit=cond_limit)
    tip = q[-1].log()
    x, logs, resid, largest = fitter.fit_logs(q.log(), {4: tip})
    a = basis(lam)
    held = np.zeros((5, 6))
    held[4] = unwrap_logs(np.stack([logs[-1], tip]))[1]  # the held key on its nearest joint's branch
    ref = np.linalg.lstsq(a[:, 1:4], logs - a @ held, rcond=None)[0]
    np.testing.assert_allclose(x[1:4], ref, atol=1e-11)
    assert np.array_equal(x[[0, 4]], held[[0, 4]])
    np.testing.assert_allclose(resid, a @ x - logs, atol=1e-14)
    assert largest == pytest.approx(float(np.linalg.norm(resid, axis=1).max()), rel=1e-14)
    fit = fitter.fit(q, fixed={4: q[-1]})
    assert np.array_equal(fit.key_logs, x) and fit.max_residual == pytest.approx(largest, rel=1e-14)
    assert fit.method == ("cholesky" if cond_limit > 1 else "svd")
    bad = q.log()
    bad[2, 1] = np.nan
    with pytest.raises(InputError, match="finite"):
        fitter.fit_logs(bad)
    with pytest.raises(InputError, match="shape"):
        fitter.fit_logs(bad[:3])
