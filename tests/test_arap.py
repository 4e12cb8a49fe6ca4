"""skins.arap and skins.horn: ARAP surface modelling with Horn rotors, against libigl."""

import importlib.util
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import trimesh
from hypothesis import given
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays
from scipy.spatial.transform import Rotation

from rigkit import InputError, MeshError, Motor
from skins.arap import ARAPDeformer, ARAPResult
from skins.horn import horn_matrix, optimal_quaternions, optimal_rotations
from support.tooling import require_module

ROOT = Path(__file__).resolve().parents[1]
SAMPLE = ROOT / "samples" / "arap_bar.py"
_spec = importlib.util.spec_from_file_location("arap_bar_sample", SAMPLE)
bar = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(bar)


def _svd_rotations(S):
    """Independent reference: the rotation maximizing tr(R S) is the polar factor of Sᵀ."""
    u, _, vt = np.linalg.svd(np.swapaxes(S, -1, -2))
    d = np.sign(np.linalg.det(u @ vt))
    u = u.copy()
    u[..., :, 2] *= d[..., None]
    return u @ vt


def _icosphere(subdivisions=2):
    m = trimesh.creation.icosphere(subdivisions=subdivisions)
    return np.asarray(m.vertices, dtype=np.float64), np.asarray(m.faces, dtype=np.int64)


def _diag(v):
    return float(np.linalg.norm(v.max(axis=0) - v.min(axis=0)))


def _bent_bar():
    v, f = bar.bar_mesh(4.0, 1.0, segments=20, per_side=3)
    m = 12
    fixed, handle = np.arange(m), np.arange(len(v) - m, len(v))
    return v, f, fixed, handle, bar.quarter_turn(4.0)


# -- Horn's local step ------------------------------------------------------------------


def _random_covariances(n, seed, signed=True, noise=0.1):
    rng = np.random.default_rng(seed)

    R = Rotation.random(n, random_state=seed).as_matrix()
    a = rng.normal(size=(n, 7, 3))
    b = np.einsum("nij,nkj->nki", R, a) + noise * rng.normal(size=(n, 7, 3))
    w = rng.uniform(-0.4 if signed else 0.05, 1.0, size=(n, 7))
    return np.einsum("nk,nki,nkj->nij", w, a, b), R


def test_horn_rotations_match_svd_polar_factor_with_signed_weights():
    S, _ = _random_covariances(3000, seed=1)
    R = optimal_rotations(S)
    np.testing.assert_allclose(R, _svd_rotations(S), atol=1e-9)
    np.testing.assert_allclose(np.linalg.det(R), 1.0, atol=1e-12)


def test_horn_eigenvalue_is_the_attained_maximum():
    S, _ = _random_covariances(500, seed=2)
    lam = np.linalg.eigvalsh(horn_matrix(S))[:, -1]
    attained = np.einsum("nab,nba->n", optimal_rotations(S), S)
    np.testing.assert_allclose(attained, lam, rtol=1e-12, atol=1e-12)


def test_horn_recovers_exact_rotation_as_a_motor_rotor():
    S, R = _random_covariances(400, seed=3, signed=False, noise=0.0)
    q = optimal_quaternions(S)
    assert np.all(q[:, 3] >= 0)
    vec = np.random.default_rng(4).normal(size=(400, 3))
    moved = Motor.from_quaternion(q).apply_vector(vec)
    np.testing.assert_allclose(moved, np.einsum("nij,nj->ni", R, vec), atol=1e-10)


def test_horn_planar_rank_one_and_zero_covariances():
    _, R = _random_covariances(200, seed=5, signed=False, noise=0.0)
    rng = np.random.default_rng(6)
    a = rng.normal(size=(200, 6, 3))
    a[..., 2] = 0.0  # a flat one-ring: S has rank 2
    flat = np.einsum("nki,nkj->nij", a, np.einsum("nij,nkj->nki", R, a))
    np.testing.assert_allclose(optimal_rotations(flat), R, atol=1e-10)
    rank1 = np.einsum("ni,nj->nij", rng.normal(size=(50, 3)), rng.normal(size=(50, 3)))
    R1 = optimal_rotations(rank1)
    np.testing.assert_allclose(R1 @ np.swapaxes(R1, 1, 2), np.broadcast_to(np.eye(3), R1.shape), atol=1e-12)
    lam = np.linalg.eigvalsh(horn_matrix(rank1))[:, -1]
    np.testing.assert_allclose(np.einsum("nab,nba->n", R1, rank1), lam, rtol=1e-9, atol=1e-12)
    zero = optimal_quaternions(np.zeros((2, 4, 3, 3)))
    assert zero.shape == (2, 4, 4)
    np.testing.assert_array_equal(zero, np.broadcast_to([0.0, 0.0, 0.0, 1.0], zero.shape))


@given(arrays(np.float64, (8, 3, 3), elements=st.floats(-1e3, 1e3) | st.sampled_from([0.0, 1.0])))
def test_horn_is_optimal_for_any_covariance(S):
    R = optimal_rotations(S)
    assert np.isfinite(R).all()
    np.testing.assert_allclose(R @ np.swapaxes(R, 1, 2), np.broadcast_to(np.eye(3), R.shape), atol=1e-9)
    np.testing.assert_allclose(np.linalg.det(R), 1.0, atol=1e-9)
    # optimality is scale-free: compare on S brought to max |S_ab| ~ 1 by a power of two
    # (tr(R S) of a subnormal S would be rounded to a few multiples of 5e-324)
    Sn = np.ldexp(S, -np.frexp(np.abs(S).max(axis=(1, 2)))[1][:, None, None])
    best = np.einsum("nab,nba->n", _svd_rotations(Sn), Sn)
    got = np.einsum("nab,nba->n", R, Sn)
    assert np.all(got >= best - 1e-9 * 3.0)


def test_horn_subnormal_covariances_regression():
    """Hypothesis found all-subnormal covariances (entries ±5e-324): still rotations, the
    same as for the covariance scaled into the normal range, and optimal there."""
    signs = np.array(np.meshgrid(*[[-1.0, 0.0, 1.0]] * 9, indexing="ij")).reshape(9, -1).T
    signs = signs[np.abs(signs).sum(axis=1) > 0].reshape(-1, 3, 3)  # every nonzero sign pattern
    tiny = signs * 5e-324
    assert (np.abs(tiny[np.abs(tiny) > 0]) < np.finfo(float).tiny).all()  # truly subnormal
    R = optimal_rotations(tiny)
    assert np.isfinite(R).all()
    np.testing.assert_allclose(R @ np.swapaxes(R, 1, 2), np.broadcast_to(np.eye(3), R.shape), atol=1e-12)
    np.testing.assert_allclose(np.linalg.det(R), 1.0, atol=1e-12)
    # scaling by a power of two is exact, so the rotors are bit-identical at any scale
    np.testing.assert_array_equal(optimal_quaternions(tiny), optimal_quaternions(signs))
    np.testing.assert_array_equal(optimal_quaternions(signs * 2.0**600), optimal_quaternions(signs))
    best = np.einsum("nab,nba->n", _svd_rotations(signs), signs)
    assert np.all(np.einsum("nab,nba->n", R, signs) >= best - 1e-9)
    # a mixed one: subnormal entries beside normal ones of the smallest exponent
    mixed = np.array([[[5e-324, 0.0, 0.0], [0.0, 2.2250738585072014e-308, 0.0], [0.0, 0.0, -1e-310]]])
    Rm = optimal_rotations(mixed)
    np.testing.assert_allclose(np.linalg.det(Rm), 1.0, atol=1e-12)


def test_horn_rejects_bad_input():
    with pytest.raises(InputError):
        optimal_quaternions(np.zeros((5, 3)))
    with pytest.raises(InputError):
        optimal_quaternions(np.full((2, 3, 3), np.nan))


# -- agreement with libigl --------------------------------------------------------------


class _LibiglFloatFit(ARAPDeformer):
    """Our pipeline with libigl's own rotation fit: single-precision SVD of S / max|S|."""

    def _fit_rotations(self, cov):
        igl = require_module("igl")
        r = igl.fit_rotations(cov / np.abs(cov).max(), True)
        return r.reshape(3, self.n_vertices, 3).transpose(1, 0, 2)


class _LibiglDoubleFit(ARAPDeformer):
    """Our pipeline with libigl's double-precision polar SVD as the local step."""

    def _fit_rotations(self, cov):
        igl = require_module("igl")
        return igl.fit_rotations(cov, False).reshape(3, self.n_vertices, 3).transpose(1, 0, 2)


def _igl_arap(v, f, b, bc, initial, iterations):
    igl = require_module("igl")
    data = igl.ARAPData()
    data.energy = igl.ARAP_ENERGY_TYPE_SPOKES
    data.max_iter = iterations
    igl.arap_precomputation(v, f, 3, np.asarray(b, dtype=np.int32), data)
    return igl.arap_solve(bc, data, initial)


def _cases():
    v, f = _icosphere(2)
    rng = np.random.default_rng(0)
    handles = np.array([0, 5, 17, 40, 100])
    fixed = np.array([60, 61, 62])
    targets = v[handles] + 0.3 * rng.normal(size=(5, 3))
    noisy = v + 0.05 * rng.normal(size=v.shape)
    yield "icosphere-rest", v, f, fixed, handles, targets, v
    yield "icosphere-noisy", v, f, fixed, handles, targets, noisy
    bv, bf, bfix, bh, motor = _bent_bar()
    yield "bar-90", bv, bf, bfix, bh, motor.apply(bv[bh]), bv


@pytest.mark.parametrize("case", list(_cases()), ids=lambda c: c[0])
@pytest.mark.parametrize("iterations", [1, 4])
def test_matches_libigl_arap_spokes(case, iterations):
    _, v, f, fixed, handles, targets, initial = case
    b = np.concatenate([fixed, handles])
    bc = np.concatenate([v[fixed], targets])
    ref = _igl_arap(v, f, b, bc, initial, iterations)
    diag = _diag(v)
    # Everything but the precision of the rotation fit is libigl's algorithm: with libigl's
    # own (single-precision) fit plugged in, the positions agree to rounding.
    same_fit = _LibiglFloatFit(v, f, fixed=fixed, handles=handles)
    got = same_fit.solve(targets, iterations=iterations, initial=initial).positions
    assert np.abs(got - ref).max() <= 1e-8 * diag
    # Horn's rotors equal libigl's double-precision polar SVD, so our deformer equals
    # libigl's ARAP run in double precision ...
    ours = ARAPDeformer(v, f, fixed=fixed, handles=handles)
    pos = ours.solve(targets, iterations=iterations, initial=initial).positions
    dbl = _LibiglDoubleFit(v, f, fixed=fixed, handles=handles)
    assert np.abs(pos - dbl.solve(targets, iterations=iterations, initial=initial).positions).max() <= 1e-8 * diag
    # ... and differs from igl.arap_solve itself only by its float32 3×3 SVD (~1e-6 relative).
    assert np.abs(pos - ref).max() <= 1e-5 * diag


def _jittered_sphere():
    """An icosphere with vertices pushed around: many obtuse triangles, negative weights."""
    v, f = _icosphere(3)
    rng = np.random.default_rng(7)
    v = v * rng.uniform(0.85, 1.15, size=(len(v), 1)) + 0.012 * rng.normal(size=v.shape)
    return v, f, np.flatnonzero(v[:, 2] < -0.7), np.flatnonzero(v[:, 2] > 0.7)


_TWIST = Motor.from_rotvec([1.2, 0.3, 0.0], translation=[0.3, 0.0, 0.2])


def test_negative_cotangent_weights_stay_stable():
    v, f, fixed, handles = _jittered_sphere()
    d = ARAPDeformer(v, f, fixed=fixed, handles=handles)
    lap = d.laplacian.tocoo()
    assert (lap.data[lap.row != lap.col] < 0).sum() > 50  # plenty of negative weights
    res = d.solve(_TWIST, iterations=40)
    e = res.energies
    assert np.isfinite(res.positions).all() and len(e) == 41
    assert np.all(np.diff(e) <= 1e-12 * e[0])
    assert e[-1] < 0.5 * e[0]


def test_negative_cotangent_weights_match_libigl():
    v, f, fixed, handles = _jittered_sphere()
    b = np.concatenate([fixed, handles])
    bc = np.concatenate([v[fixed], _TWIST.apply(v[handles])])
    ref = _igl_arap(v, f, b, bc, v, 5)
    same_fit = _LibiglFloatFit(v, f, fixed=fixed, handles=handles)
    assert np.abs(same_fit.solve(_TWIST, iterations=5).positions - ref).max() <= 1e-8 * _diag(v)
    ours = ARAPDeformer(v, f, fixed=fixed, handles=handles).solve(_TWIST, iterations=5)
    dbl = _LibiglDoubleFit(v, f, fixed=fixed, handles=handles).solve(_TWIST, iterations=5)
    assert np.abs(ours.positions - dbl.positions).max() <= 1e-8 * _diag(v)
    # libigl's float32 SVD errs more on these ill-shaped one-rings (measured 2e-5 of the diagonal)
    assert np.abs(ours.positions - ref).max() <= 1e-4 * _diag(v)


# -- properties -------------------------------------------------------------------------


def test_energy_never_increases_on_the_bent_bar():
    v, f, fixed, handle, motor = _bent_bar()
    res = ARAPDeformer(v, f, fixed=fixed, handles=handle).solve(motor, iterations=60)
    e = res.energies
    assert len(e) == 61 and res.iterations == 60 and not res.converged
    assert np.all(np.diff(e) <= 1e-12 * e[0])
    assert e[-1] < 0.05 * e[0]
    np.testing.assert_allclose(res.positions[handle], motor.apply(v[handle]), atol=1e-12)
    np.testing.assert_array_equal(res.positions[fixed], v[fixed])
    assert res.energy == pytest.approx(ARAPDeformer(v, f, fixed, handle).energy(res.positions))


def test_energy_is_the_spokes_energy_at_the_optimal_rotors():
    v, f, fixed, handle, motor = _bent_bar()
    d = ARAPDeformer(v, f, fixed=fixed, handles=handle)
    u = d.solve(motor, iterations=3).positions
    w = d.laplacian.tocoo()
    off = w.row != w.col
    i, j, wij = w.row[off], w.col[off], w.data[off]
    R = d.rotors(u).as_matrix()[:, :3, :3]

    def brute(R):
        d_ij = (u[i] - u[j]) - np.einsum("kab,kb->ka", R[i], v[i] - v[j])
        return float(np.sum(wij * np.einsum("ka,ka->k", d_ij, d_ij)))

    assert d.energy(u) == pytest.approx(brute(R), rel=1e-10)
    # the rotors minimize it: any other rotations give more
    jiggle = Rotation.from_rotvec(0.05 * np.random.default_rng(9).normal(size=(len(v), 3)))
    assert brute(np.einsum("kab,kbc->kac", jiggle.as_matrix(), R)) > brute(R)


def test_rest_handles_give_the_rest_mesh():
    v, f, fixed, handle, _ = _bent_bar()
    d = ARAPDeformer(v, f, fixed=fixed, handles=handle)
    res = d.solve(None, iterations=3)
    np.testing.assert_allclose(res.positions, v, atol=1e-12 * _diag(v))
    scale = 2.0 * np.sum(v * -(d.laplacian @ v))  # Σ_ij w_ij |p_i − p_j|²
    assert np.all(np.abs(res.energies) <= 1e-12 * scale)
    res = d.solve(Motor.identity(), iterations=2)
    np.testing.assert_allclose(res.positions, v, atol=1e-12 * _diag(v))


def test_rigid_motion_of_all_handles_moves_the_mesh_rigidly():
    v, f = _icosphere(2)
    groups = [np.arange(0, 6), np.arange(50, 53), np.array([120, 140])]
    d = ARAPDeformer(v, f, handles=groups)
    g = Motor.from_rotvec([0.4, -1.1, 2.0], translation=[1.0, -2.0, 0.5])
    moved = g.apply(v)
    # from the moved mesh it is a fixed point ...
    np.testing.assert_allclose(d.solve(g, iterations=3, initial=moved).positions, moved, atol=1e-11)
    rotors = d.rotors(moved)
    assert rotors.shape == (len(v),)
    np.testing.assert_allclose(
        rotors.as_matrix(),
        np.broadcast_to(g.as_matrix() * [1, 1, 1, 0], (len(v), 4, 4)) + np.diag([0, 0, 0, 1.0]),
        atol=1e-12,
    )
    # ... and from the rest mesh the iteration converges to it
    res = d.solve(Motor.concatenate([g, g, g]), iterations=300, tolerance=1e-14)
    assert np.abs(res.positions - moved).max() <= 1e-6 * _diag(v)


def test_solve_commutes_with_a_global_rigid_motion():
    v, f, fixed, handle, motor = _bent_bar()
    d = ARAPDeformer(v, f, handles=[fixed, handle])
    g = Motor.from_rotvec([0.3, 0.9, -0.4], translation=[2.0, 1.0, -1.0])
    guess = v + 0.01 * np.random.default_rng(8).normal(size=v.shape)
    a = d.solve(Motor.concatenate([Motor.identity(), motor]), iterations=4, initial=guess)
    b = d.solve(Motor.concatenate([g, g * motor]), iterations=4, initial=g.apply(guess))
    np.testing.assert_allclose(b.positions, g.apply(a.positions), atol=1e-10)
    np.testing.assert_allclose(b.energies, a.energies, rtol=1e-9)


def test_motor_handles_equal_position_handles():
    v, f = _icosphere(2)
    groups = [np.arange(0, 4), np.arange(60, 66)]
    d = ARAPDeformer(v, f, fixed=[100, 101, 102], handles=groups)
    m = Motor.from_rotvec([[0.5, 0, 0], [0, 0.2, 0.7]], translation=[[0, 0.3, 0], [0.1, 0, 0]])
    pos = np.concatenate([m[0].apply(v[groups[0]]), m[1].apply(v[groups[1]])])
    np.testing.assert_array_equal(d.handle_positions(m), pos)
    a, b = d.solve(m, iterations=3), d.solve(pos, iterations=3)
    np.testing.assert_array_equal(a.positions, b.positions)


def test_warm_start_continues_exactly_and_tolerance_stops():
    v, f, fixed, handle, motor = _bent_bar()
    d = ARAPDeformer(v, f, fixed=fixed, handles=handle)
    five = d.solve(motor, iterations=5)
    three = d.solve(motor, iterations=3)
    two_more = d.solve(motor, iterations=2, initial=three)
    np.testing.assert_allclose(two_more.positions, five.positions, atol=1e-12)
    np.testing.assert_allclose(two_more.energies, five.energies[3:], rtol=1e-12)
    # the tolerance stops a solve and reports it
    stopped = d.solve(motor, iterations=500, tolerance=1e-6)
    assert stopped.converged and stopped.iterations < 500
    assert len(stopped.energies) == stopped.iterations + 1
    e = stopped.energies
    assert e[-2] - e[-1] <= 1e-6 * e[-2] and np.all(e[:-2] - e[1:-1] > 1e-6 * e[:-2])
    # dragging: warm-started from the previous pose, 5 iterations get within 1 % of the
    # converged energy; from the rest mesh they are 40 % off
    far = d.solve(motor, iterations=300)
    nudged = Motor.from_rotvec([0, 0, 0.05]) * motor
    best = d.solve(nudged, iterations=400, initial=far).energy
    assert d.solve(nudged, iterations=5, initial=far).energy < 1.01 * best
    assert d.solve(nudged, iterations=5).energy > 1.2 * best


def test_refines_a_skinning_deformer_output():
    from skins import WeightedDeformer

    v, f, fixed, handle, motor = _bent_bar()
    d = ARAPDeformer(v, f, fixed=fixed, handles=handle)
    t = v[:, 0] / 4.0  # a two-motor spline path along the bar: the paper's linear weights
    skin = WeightedDeformer(v, np.column_stack([1.0 - t, t]))
    guess = skin.pose(Motor.concatenate([Motor.identity(), motor]))
    np.testing.assert_allclose(guess[handle], motor.apply(v[handle]), atol=1e-12)
    best = d.solve(motor, iterations=400).energy
    warm = d.solve(motor, iterations=5, initial=guess)
    cold = d.solve(motor, iterations=5)
    assert warm.energies[0] < 0.2 * cold.energies[0]
    assert warm.energy < 1.1 * best < cold.energy


def test_zero_iterations_places_the_handles_only():
    v, f, fixed, handle, motor = _bent_bar()
    d = ARAPDeformer(v, f, fixed=fixed, handles=handle)
    res = d.solve(motor, iterations=0)
    expect = v.copy()
    expect[handle] = motor.apply(v[handle])
    np.testing.assert_array_equal(res.positions, expect)
    assert res.iterations == 0 and len(res.energies) == 1


def test_scipy_backend_gives_the_same_result():
    v, f, fixed, handle, motor = _bent_bar()
    a = ARAPDeformer(v, f, fixed=fixed, handles=handle).solve(motor, iterations=5)
    d = ARAPDeformer(v, f, fixed=fixed, handles=handle, backend="scipy")
    assert d.backend == "scipy"
    np.testing.assert_allclose(d.solve(motor, iterations=5).positions, a.positions, atol=1e-10)


# -- real meshes --------------------------------------------------------------------------


def test_degenerate_triangles_and_unreferenced_vertices():
    v, f, fixed, handle, motor = _bent_bar()
    ref = ARAPDeformer(v, f, fixed=fixed, handles=handle).solve(motor, iterations=4).positions
    # a zero-area sliver on a new vertex at an edge midpoint, a face repeating an index, an
    # unreferenced vertex: none carries energy, nothing else changes and nothing is NaN
    a, b = f[0, 0], f[0, 1]
    v2 = np.vstack([v, 0.5 * (v[a] + v[b]), [9.0, 9.0, 9.0]])
    mid, loose = len(v), len(v) + 1
    f2 = np.vstack([f, [a, mid, b], [a, a, b]])
    d = ARAPDeformer(v2, f2, fixed=fixed, handles=handle)
    res = d.solve(motor, iterations=4)
    assert np.isfinite(res.positions).all() and np.isfinite(res.energies).all()
    np.testing.assert_allclose(res.positions[: len(v)], ref, atol=1e-12)
    np.testing.assert_array_equal(res.positions[[mid, loose]], v2[[mid, loose]])


def test_disconnected_part_without_handles_is_refused():
    v, f, fixed, handle, _ = _bent_bar()
    v2 = np.vstack([v, v + np.array([0.0, 5.0, 0.0])])
    f2 = np.vstack([f, f + len(v)])
    with pytest.raises(MeshError, match="no fixed or handle vertex"):
        ARAPDeformer(v2, f2, fixed=fixed, handles=handle)
    # with a handle on each part it solves, and the parts deform independently
    d = ARAPDeformer(v2, f2, fixed=np.concatenate([fixed, fixed + len(v)]), handles=[handle, handle + len(v)])
    m = bar.quarter_turn(4.0)
    res = d.solve(Motor.concatenate([m, Motor.identity()]), iterations=3)
    np.testing.assert_allclose(res.positions[len(v) :], v2[len(v) :], atol=1e-12)


def test_bad_input_is_refused_with_clear_errors():
    v, f, fixed, handle, motor = _bent_bar()
    n = len(v)
    with pytest.raises(MeshError, match="outside"):
        ARAPDeformer(v, f, fixed=[n], handles=handle)
    with pytest.raises(MeshError, match="more than once"):
        ARAPDeformer(v, f, fixed=[0, 0], handles=handle)
    with pytest.raises(MeshError, match="more than one of the fixed and handle"):
        ARAPDeformer(v, f, fixed=fixed, handles=[handle, fixed[:1]])
    with pytest.raises(MeshError, match="integers"):
        ARAPDeformer(v, f, fixed=[0.5], handles=handle)
    with pytest.raises(MeshError):
        ARAPDeformer(v, f[:, :2], fixed=fixed, handles=handle)
    d = ARAPDeformer(v, f, fixed=fixed, handles=handle)
    with pytest.raises(MeshError, match="shape"):
        d.solve(np.zeros((3, 3)))
    with pytest.raises(MeshError, match="not finite"):
        d.solve(np.full((len(handle), 3), np.nan))
    with pytest.raises(MeshError, match="one per handle group"):
        d.solve(Motor.identity(3))
    with pytest.raises(MeshError, match="initial"):
        d.solve(motor, initial=np.zeros((4, 3)))
    with pytest.raises(MeshError, match="iterations"):
        d.solve(motor, iterations=-1)
    with pytest.raises(MeshError, match="iterations"):
        d.solve(motor, iterations=2.5)
    with pytest.raises(MeshError, match="tolerance"):
        d.solve(motor, tolerance=float("nan"))
    with pytest.raises(MeshError, match="tolerance"):
        d.solve(motor, tolerance="small")
    mask = np.zeros(n, bool)
    mask[fixed] = True
    np.testing.assert_array_equal(ARAPDeformer(v, f, fixed=mask, handles=handle).fixed, fixed)
    assert isinstance(d.solve(motor, iterations=1), ARAPResult)


def test_sample_runs_and_reports():
    out = subprocess.run(
        [sys.executable, str(SAMPLE), "--steps", "3", "--iterations", "6"],
        capture_output=True,
        text=True,
        timeout=120,
        cwd=ROOT,
    )
    assert out.returncode == 0, out.stderr
    assert "summary:" in out.stdout
    assert "energy never increased: True" in out.stdout
    assert "finite: True" in out.stdout
    assert out.stdout.count("step ") == 3


def test_horn_rank_one_covariance_regression():
    # A rank-1 S has a double top eigenvalue: Newton used to step off it (f' ≈ 0 there).
    S = np.zeros((1, 3, 3))
    S[0, 0, 1], S[0, 1, 1] = 671.57458135, 2.0
    R = optimal_rotations(S)
    np.testing.assert_allclose(np.einsum("nab,nba->n", R, S), np.linalg.svd(S[0])[1].sum(), rtol=1e-12)
