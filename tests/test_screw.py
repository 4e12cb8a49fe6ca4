"""rigkit.algebra.screw: the fused exp-and-apply kernel against the unfused path (Motor.exp, then
Motor.apply: the closed-form exponential and the sandwich of rigkit.algebra.kernels), both
trigonometric routes (sin/cos and tan of the half angle) in both precisions."""

import numpy as np
import pytest

from rigkit import Motor
from rigkit.algebra import screw
from rigkit.algebra.motor import exp_apply


def unfused(B, p):
    """exp(B_i) p_i by building the motors first: independent of the fused kernel."""
    return Motor.exp(B).apply(p)


# half angles θ = |a| (rotation by 2θ): zero, tiny, the rotation by π (θ = π/2), a full turn
# (θ = π, where tan(θ/2) is huge), and beyond (logs on another branch)
THETAS = [
    0.0,
    1e-12,
    1e-9,
    1e-6,
    1e-4,
    1e-2,
    0.5,
    np.pi / 2 - 1e-7,
    np.pi / 2,
    np.pi / 2 + 1e-7,
    2.0,
    np.pi - 1e-7,
    np.pi,
    np.pi + 1e-7,
    4.0,
    2 * np.pi,
    7.0,
]
ROUTES = ["sincos", "tan"]


def _bivectors(n_per_angle=300, seed=0):
    rng = np.random.default_rng(seed)
    axis = rng.normal(size=(len(THETAS), n_per_angle, 3))
    axis /= np.linalg.norm(axis, axis=-1, keepdims=True)
    a = axis * np.array(THETAS)[:, None, None]
    v = rng.normal(size=a.shape) * 5.0
    B = np.concatenate([a[..., ::-1], v], axis=-1).reshape(-1, 6)  # (e12, e31, e23) = (a_z, a_y, a_x)
    p = rng.normal(size=(B.shape[0], 3)) * 3.0
    return B, p


def _apply(B, p, dtype, **kw):
    Bt = np.ascontiguousarray(B.T, dtype=dtype)
    return screw.screw_apply(lambda sl: Bt[:, sl], np.ascontiguousarray(p.T, dtype=dtype), **kw)


@pytest.fixture(params=ROUTES)
def route(request, monkeypatch):
    fn = {"sincos": screw._coefficients_sincos, "tan": screw._coefficients_tan}[request.param]
    for dt in (np.float32, np.float64):
        monkeypatch.setitem(screw._COEFFICIENTS, np.dtype(dt), fn)
    return request.param


@pytest.mark.parametrize("dtype,tol", [(np.float64, 1e-14), (np.float32, 2e-6)])
def test_both_routes_match_exp_apply_at_every_angle(route, dtype, tol):
    B, p = _bivectors()
    got = _apply(B, p, dtype)
    assert got.dtype == dtype and np.all(np.isfinite(got))
    ref = unfused(B, p)
    scale = np.abs(p).max() + 2 * np.abs(B[:, 3:]).max()  # |p| + |translation|
    err = np.abs(got - ref).max(axis=1).reshape(len(THETAS), -1).max(axis=1) / scale
    assert err.max() < tol, dict(zip(THETAS, err, strict=True))


def test_pure_translation_exact_and_rotation_only(route):
    rng = np.random.default_rng(1)
    v = rng.normal(size=(500, 3))
    p = rng.normal(size=(500, 3))
    B = np.concatenate([np.zeros((500, 3)), v], axis=1)
    np.testing.assert_array_equal(_apply(B, p, np.float64), p - 2.0 * v)
    # rotate_only: the rotation of exp(B), whatever the translation
    B, n = _bivectors(50, seed=2)
    rot = Motor.exp(B).apply_vector(n)
    np.testing.assert_allclose(_apply(B, n, np.float64, rotate_only=True), rot, atol=1e-13)


def test_result_independent_of_position_and_slab_boundaries():
    """Equal inputs give bit-equal outputs wherever they sit (in the first, a middle or the
    partial last slab), and a mesh of several slabs matches the unfused path."""
    B, p = _bivectors(20, seed=3)
    reps = 2 * screw.CHUNK // len(B) + 2
    Bn, pn = np.tile(B, (reps, 1))[:-7], np.tile(p, (reps, 1))[:-7]
    assert len(Bn) > 2 * screw.CHUNK and len(Bn) % screw.CHUNK
    for dtype in (np.float64, np.float32):
        got = _apply(Bn, pn, dtype)
        one = _apply(B, p, dtype)
        for r in range(reps - 1):
            np.testing.assert_array_equal(got[r * len(B) : (r + 1) * len(B)], one)
    np.testing.assert_allclose(_apply(Bn, pn, np.float64), unfused(Bn, pn), atol=1e-12)
    # the public wrapper is this kernel on row-major input
    np.testing.assert_array_equal(exp_apply(Bn, pn), _apply(Bn, pn, np.float64))


def test_slab_layout_helpers():
    rng = np.random.default_rng(4)
    L = rng.normal(size=(5, 6))
    W = rng.random((5, 40))
    rows = screw.slab_logs(L) @ W
    B = (W.T @ L).T  # blended bivectors (6, n)
    a = B[[2, 1, 0]]
    np.testing.assert_allclose(rows, np.r_[a, a[:2], 2 * B[3:]], rtol=1e-14)
    assert screw.slab_logs(L, np.float32).dtype == np.float32
    P = rng.normal(size=(3, 40))
    np.testing.assert_array_equal(screw.slab_points(P), np.r_[2 * P, 2 * P[:2]])


@pytest.mark.parametrize("dtype,scale", [(np.float64, 1e200), (np.float32, 1e16)])
def test_huge_rotations_fall_back_to_a_rigid_motion(route, dtype, scale):
    """Rows whose θ² would overflow the kernel's products (float32 reaches them at |a| ~ 1e15)
    are recomputed by the motor kernels: finite, rigid, exactly the unfused path's rotation."""
    B, p = _bivectors(10, seed=5)
    B[::3, :3] *= scale
    got = _apply(B, p, dtype, rotate_only=True)
    assert got.dtype == dtype and np.isfinite(got).all()
    np.testing.assert_allclose(np.linalg.norm(got, axis=1), np.linalg.norm(p, axis=1), rtol=1e-5)
    a = B[:, :3].astype(dtype)
    theta = np.hypot(np.hypot(a[:, 0], a[:, 1]), a[:, 2]).astype(np.float64)  # |a| without overflow
    fallback = theta > float(np.finfo(dtype).max) ** 0.375  # θ² beyond the kernel's threshold
    assert fallback.sum() >= len(B) // 5
    ref = Motor.exp(B[fallback].astype(dtype).astype(np.float64)).apply_vector(p[fallback].astype(dtype))
    np.testing.assert_allclose(got[fallback], ref.astype(dtype), rtol=1e-6, atol=1e-6)
