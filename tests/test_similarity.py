"""Similarity versors (motor × dilator): agreement with clifford and scipy, exp∘log, blends."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.spatial.transform import RigidTransform

from rigkit import Motor, MotorError
from rigkit.algebra import Similarity
from support.tooling import require_module

RNG = np.random.default_rng(2026)


def random_similarities(n: int, seed: int) -> Similarity:
    rng = np.random.default_rng(seed)
    return Similarity(Motor.random(n, translation_scale=2.0, rng=rng), rng.uniform(-0.8, 0.8, n))


def test_sandwich_with_clifford_dilator_times_motor():
    require_module("clifford")
    from clifford import g3c

    e1, e2, e3, einf, eo = g3c.e1, g3c.e2, g3c.e3, g3c.einf, g3c.eo
    basis = [1 + 0 * e1, e1 * e2, e3 * e1, e2 * e3, e1 * einf, e2 * einf, e3 * einf, e1 * e2 * e3 * einf]
    v = random_similarities(16, 1)
    x = RNG.normal(size=(16, 3)) * 3.0
    ours = v.apply(x)
    for i in range(16):
        m = sum(float(c) * b for c, b in zip(v.motor.as_array()[i], basis, strict=True))
        half = 0.5 * float(v.log_scale[i])
        # D = exp(½ ln s · e₀∧e∞) in closed form ((e₀∧e∞)² = 1)
        d = math.cosh(half) + math.sinh(half) * (eo ^ einf)
        versor = m * d
        p = versor * g3c.up(x[i, 0] * e1 + x[i, 1] * e2 + x[i, 2] * e3) * ~versor
        q = g3c.down(p)
        np.testing.assert_allclose(ours[i], [q[(1,)], q[(2,)], q[(3,)]], rtol=0, atol=1e-12)


def test_matches_scipy_rigid_transform_after_a_uniform_scale():
    v = random_similarities(32, 2)
    x = RNG.normal(size=(32, 3)) * 3.0
    rt = RigidTransform.from_matrix(v.motor.as_matrix())
    scale = np.zeros((32, 4, 4))
    scale[:, [0, 1, 2], [0, 1, 2]] = v.scale[:, None]
    scale[:, 3, 3] = 1.0
    ref = np.einsum("nij,nj->ni", rt.as_matrix() @ scale, np.concatenate([x, np.ones((32, 1))], axis=1))[:, :3]
    np.testing.assert_allclose(v.apply(x), ref, rtol=0, atol=1e-12)
    np.testing.assert_allclose(v.as_matrix(), rt.as_matrix() @ scale, rtol=0, atol=1e-12)
    back = Similarity.from_matrix(v.as_matrix())
    assert back.approx_equal(v, atol=1e-12).all()


def test_exp_of_log_is_the_identity():
    v = random_similarities(64, 3)
    logs = v.log()
    assert logs.shape == (64, 7)
    w = Similarity.exp(logs)
    assert w.approx_equal(v, atol=1e-12).all()
    x = RNG.normal(size=(64, 3))
    np.testing.assert_allclose(w.apply(x), v.apply(x), rtol=0, atol=1e-12)
    np.testing.assert_allclose(Similarity.exp(w.log()).log(), logs, rtol=0, atol=1e-12)


def test_products_and_inverses_compose_as_maps():
    a, b, c = random_similarities(8, 4), random_similarities(8, 5), random_similarities(8, 6)
    x = RNG.normal(size=(8, 3))
    np.testing.assert_allclose((a * b).apply(x), a.apply(b.apply(x)), rtol=0, atol=1e-12)
    np.testing.assert_allclose(((a * b) * c).apply(x), (a * (b * c)).apply(x), rtol=0, atol=1e-11)
    np.testing.assert_allclose((a * a.inv()).apply(x), x, rtol=0, atol=1e-12)
    np.testing.assert_allclose((a.inv() * a).log(), 0.0, atol=1e-12)
    # scales multiply; a motor on either side is a similarity of scale 1
    np.testing.assert_allclose((a * b).log_scale, a.log_scale + b.log_scale, rtol=0, atol=0)
    m = Motor.random(8, rng=7)
    np.testing.assert_allclose((m * a).apply(x), m.apply(a.apply(x)), rtol=0, atol=1e-12)
    np.testing.assert_allclose((a * m).apply(x), a.apply(m.apply(x)), rtol=0, atol=1e-12)


def test_at_scale_one_everything_is_the_motor_bit_for_bit():
    m = Motor.random(6, translation_scale=2.0, rng=8)
    v = Similarity(m)
    assert v.rigid
    x = RNG.normal(size=(6, 3))
    np.testing.assert_array_equal(v.apply(x), m.apply(x))
    np.testing.assert_array_equal(v.log()[:, :6], m.log())
    np.testing.assert_array_equal(v.log()[:, 6], 0.0)
    np.testing.assert_array_equal((v * v).motor.as_array(), (m * m).as_array())
    np.testing.assert_array_equal(v.inv().motor.as_array(), m.inv().as_array())
    w = RNG.dirichlet(np.ones(6), size=10)
    blended = Similarity.blend(v, w)
    np.testing.assert_array_equal(blended.motor.as_array(), Motor.blend(m, w).as_array())
    np.testing.assert_array_equal(blended.log_scale, 0.0)


def test_blend_of_scales_is_geometric_and_of_motors_is_the_motor_blend():
    v = random_similarities(5, 9)
    w = RNG.dirichlet(np.ones(5), size=7)
    b = Similarity.blend(v, w)
    np.testing.assert_allclose(b.scale, np.exp(w @ np.log(v.scale)), rtol=1e-14)
    assert b.motor.approx_equal(Motor.blend(v.motor, w), atol=0).all()


@pytest.mark.parametrize(
    "make",
    [
        lambda: Similarity(Motor.identity(), np.nan),
        lambda: Similarity(Motor.identity(), 1e3),
        lambda: Similarity(Motor.identity(3), [0.0, 0.1]),
        lambda: Similarity.from_scale(-1.0),
        lambda: Similarity.exp(np.zeros(6)),
        lambda: Similarity.from_matrix(np.diag([-1.0, 1.0, 1.0, 1.0])),
    ],
)
def test_bad_input_raises_motor_errors(make):
    with pytest.raises(MotorError):
        make()
