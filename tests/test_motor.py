"""Motor algebra: identities, edge cases, and agreement with clifford and scipy."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays
from scipy.spatial.transform import RigidTransform, Rotation

from rigkit import Motor, MotorError
from rigkit.algebra.motor import exp_apply
from support.tooling import require_module

RNG = np.random.default_rng(12345)


def same_motion(a: Motor, b: Motor, atol: float = 1e-12) -> bool:
    return bool(np.all(a.approx_equal(b, atol=atol)))


# ---------------------------------------------------------------- clifford oracle
@pytest.fixture(scope="module")
def cga():
    require_module("clifford")
    from clifford import g3c
    from clifford.tools.g3c import rotor_parameterisation as rp

    e1, e2, e3, einf = g3c.e1, g3c.e2, g3c.e3, g3c.einf
    basis = [1 + 0 * e1, e1 * e2, e3 * e1, e2 * e3, e1 * einf, e2 * einf, e3 * einf, e1 * e2 * e3 * einf]
    bivector_basis = basis[1:7]
    B = np.stack([b.value for b in basis], axis=1)  # (32, 8)

    class CGA:
        layout = g3c.layout
        up, down = staticmethod(g3c.up), staticmethod(g3c.down)
        ga_exp = staticmethod(rp.ga_exp)
        ga_log = staticmethod(rp.ga_log)
        general_logarithm = staticmethod(rp.general_logarithm)
        vec = staticmethod(lambda x: x[0] * e1 + x[1] * e2 + x[2] * e3)

        @staticmethod
        def motor(c):
            return sum(float(ci) * b for ci, b in zip(c, basis, strict=True))

        @staticmethod
        def bivector(b):
            return sum(float(bi) * v for bi, v in zip(b, bivector_basis, strict=True))

        @staticmethod
        def components(mv):
            sol, *_ = np.linalg.lstsq(B, mv.value, rcond=None)
            assert np.abs(B @ sol - mv.value).max() < 1e-9, "not in the motor subalgebra"
            return sol

        @staticmethod
        def euclid(mv):
            return np.array([mv[(1,)], mv[(2,)], mv[(3,)]])

        translator = staticmethod(lambda t: 1 + einf * (t[0] * e1 + t[1] * e2 + t[2] * e3) / 2)

    return CGA


def test_geometric_product_matches_clifford(cga):
    a, b = Motor.random(20, rng=1), Motor.random(20, rng=2)
    ours = (a * b).as_array()
    for i in range(20):
        ref = cga.components(cga.motor(a.as_array()[i]) * cga.motor(b.as_array()[i]))
        np.testing.assert_allclose(ours[i], ref, atol=1e-12)


def test_sandwich_on_conformal_points_matches_clifford(cga):
    m = Motor.random(20, translation_scale=3.0, rng=3)
    x = RNG.normal(size=(20, 3)) * 2
    ours = m.apply(x)
    for i in range(20):
        M = cga.motor(m.as_array()[i])
        X = M * cga.up(cga.vec(x[i])) * ~M
        np.testing.assert_allclose(ours[i], cga.euclid(cga.down(X)), atol=1e-11)


def test_reverse_is_clifford_reverse(cga):
    m = Motor.random(5, rng=4)
    for i in range(5):
        np.testing.assert_allclose(m.inv().as_array()[i], cga.components(~cga.motor(m.as_array()[i])), atol=1e-15)


def test_translator_and_rotor_conventions_match_clifford(cga):
    t = np.array([0.3, -2.0, 5.0])
    np.testing.assert_allclose(Motor.from_translation(t).as_array(), cga.components(cga.translator(t)), atol=1e-15)
    # R = exp(-θ/2 n I3): right-handed rotation by θ about n
    theta, n = 0.7, np.array([1.0, 2.0, -2.0]) / 3.0
    I3 = cga.layout.blades["e123"]
    R = np.cos(theta / 2) - np.sin(theta / 2) * cga.vec(n) * I3
    np.testing.assert_allclose(Motor.from_rotvec(theta * n).as_array(), cga.components(R), atol=1e-15)
    np.testing.assert_allclose(Motor.from_rotvec(theta * n).apply([0, 0, 0]), 0, atol=1e-15)


@pytest.mark.parametrize("kind", ["rotation", "screw", "large"])
def test_exp_matches_clifford(cga, kind):
    b = RNG.normal(size=(15, 6))
    if kind == "rotation":
        b[:, 3:] = 0
    if kind == "large":
        b *= 4.0
    ours = Motor.exp(b).as_array()
    for i in range(15):
        ref = cga.components(cga.ga_exp(cga.bivector(b[i])))
        np.testing.assert_allclose(ours[i], ref, atol=1e-11)


def test_exp_of_pure_translation_matches_clifford_translator(cga):
    t = RNG.normal(size=(10, 3))
    b = np.zeros((10, 6))
    b[:, 3:] = -t / 2
    for i in range(10):
        np.testing.assert_allclose(Motor.exp(b).as_array()[i], cga.components(cga.translator(t[i])), atol=1e-15)


def test_log_matches_clifford_where_valid(cga):
    # ga_log is valid away from angle 0 for TR rotors with positive scalar part.
    b = RNG.normal(size=(15, 6))
    b[:, :3] *= 0.5
    m = Motor.exp(b)
    ours = m.log()
    for i in range(15):
        ref_mv = cga.ga_log(cga.motor(m.as_array()[i]))
        ref = cga.components(ref_mv)[1:7]
        np.testing.assert_allclose(ours[i], ref, atol=1e-10)


def test_general_logarithm_agrees(cga):
    b = RNG.normal(size=(10, 6)) * 0.4
    m = Motor.exp(b)
    for i in range(10):
        ref = cga.components(cga.general_logarithm(cga.motor(m.as_array()[i])))[1:7]
        np.testing.assert_allclose(m.log()[i], ref, atol=1e-9)


# ---------------------------------------------------------------- scipy oracle
def test_matrices_and_composition_match_rigid_transform():
    a, b = Motor.random(50, rng=5), Motor.random(50, rng=6)
    ra, rb = a.as_rigid_transform(), b.as_rigid_transform()
    np.testing.assert_allclose(a.as_matrix(), ra.as_matrix(), atol=1e-14)
    np.testing.assert_allclose((a * b).as_matrix(), (ra * rb).as_matrix(), atol=1e-13)
    np.testing.assert_allclose((a * b).as_matrix(), a.as_matrix() @ b.as_matrix(), atol=1e-13)
    p = RNG.normal(size=(50, 3))
    np.testing.assert_allclose(a.apply(p), ra.apply(p), atol=1e-13)
    np.testing.assert_allclose(a.inv().as_matrix(), np.linalg.inv(a.as_matrix()), atol=1e-12)


def test_dual_quaternion_roundtrip_with_scipy():
    m = Motor.random(30, rng=7)
    dq = m.as_dual_quaternion()
    ref = m.as_rigid_transform().as_dual_quat()
    sign = np.sign(np.einsum("ij,ij->i", dq[:, :4], ref[:, :4]))[:, None]
    np.testing.assert_allclose(dq, sign * ref, atol=1e-13)
    assert same_motion(Motor.from_dual_quaternion(ref), m)
    assert same_motion(Motor.from_rigid_transform(RigidTransform.from_dual_quat(dq)), m)
    sf = m.as_dual_quaternion(scalar_first=True)
    assert same_motion(Motor.from_dual_quaternion(sf, scalar_first=True), m)


def test_exp_coords_agree_with_scipy_screw():
    # scipy's exp coordinates (rotvec ω, twist v) ↔ our bivector (−ω_z/2, −ω_y/2, −ω_x/2, −v/2)
    ec = RNG.normal(size=(40, 6))
    ref = RigidTransform.from_exp_coords(ec).as_matrix()
    b = np.concatenate([-ec[:, [2, 1, 0]] / 2, -ec[:, 3:] / 2], axis=1)
    np.testing.assert_allclose(Motor.exp(b).as_matrix(), ref, atol=1e-12)


def test_quaternion_translation_and_rotation_interop():
    q = Rotation.random(20, rng=8)
    t = RNG.normal(size=(20, 3))
    m = Motor.from_rotation(q, t)
    np.testing.assert_allclose(m.translation, t, atol=1e-14)
    assert np.all(m.as_quaternion()[:, 3] >= 0)
    np.testing.assert_allclose(m.as_rotation().as_matrix(), q.as_matrix(), atol=1e-14)
    assert same_motion(Motor.from_quaternion(q.as_quat(), t), m)
    assert same_motion(Motor.from_matrix(m.as_matrix()), m)
    np.testing.assert_allclose(Motor.from_rotvec(q.as_rotvec(), t).as_matrix(), m.as_matrix(), atol=1e-13)
    np.testing.assert_allclose(m.as_rotvec(), q.as_rotvec(), atol=1e-12)


# ---------------------------------------------------------------- exp / log identities
ANGLES = [0.0, 1e-12, 1e-8, 1e-4, 0.5, 2.0, np.pi - 1e-6, np.pi - 1e-9]


@pytest.mark.parametrize("angle", ANGLES)
@pytest.mark.parametrize("translate", [False, True])
def test_log_exp_identity_across_angles(angle, translate):
    axis = np.array([0.48, -0.6, 0.64])
    t = np.array([0.4, 1.5, -2.0]) if translate else np.zeros(3)
    m = Motor.from_rotvec(angle * axis, t)
    b = m.log()
    assert np.isfinite(b).all()
    assert same_motion(Motor.exp(b), m)
    np.testing.assert_allclose(Motor.exp(b).as_array(), m.aligned().as_array(), atol=1e-12)
    # log∘exp on bivectors with rotation angle < π
    np.testing.assert_allclose(Motor.exp(b).log(), b, atol=1e-12 * max(1.0, np.abs(b).max()) * 10)


def test_angle_exactly_pi_and_above():
    axis = np.array([0.0, 0.6, 0.8])
    m = Motor.from_rotvec(np.pi * axis, [1.0, 2.0, 3.0])
    assert same_motion(Motor.exp(m.log()), m, atol=1e-12)
    # rotation by 3π/2 is rotation by π/2 the other way: exp∘log gives the same motion
    big = Motor.from_rotvec(1.5 * np.pi * axis, [0.5, 0.0, -1.0])
    back = Motor.exp(big.log())
    assert same_motion(back, big, atol=1e-12)
    np.testing.assert_allclose(back.angle, 0.5 * np.pi, atol=1e-12)


def test_negated_motor_same_motion_same_log():
    m = Motor.random(20, rng=9)
    neg = Motor(-m.as_array())
    p = RNG.normal(size=(20, 3))
    np.testing.assert_allclose(neg.apply(p), m.apply(p), atol=1e-13)
    np.testing.assert_allclose(neg.log(), m.log(), atol=1e-13)


def test_large_translations():
    t = np.array([1e6, -2e6, 3e6])
    m = Motor.from_rotvec([0.1, 0.2, 0.3], t)
    assert same_motion(Motor.exp(m.log()), m, atol=1e-9)
    np.testing.assert_allclose(m.translation, t, rtol=1e-15)
    np.testing.assert_allclose(Motor.from_translation(t).log()[3:], -t / 2)


def test_pure_translation_log():
    t = RNG.normal(size=(5, 3))
    lg = Motor.from_translation(t).log()
    np.testing.assert_array_equal(lg[:, :3], 0)
    np.testing.assert_allclose(lg[:, 3:], -t / 2, atol=1e-15)


def test_identity_is_exact():
    ident = Motor.identity(4)
    np.testing.assert_array_equal(ident.log(), 0)
    np.testing.assert_array_equal(Motor.exp(np.zeros((4, 6))).as_array(), ident.as_array())
    p = RNG.normal(size=(4, 3))
    np.testing.assert_array_equal(ident.apply(p), p)


# ---------------------------------------------------------------- property tests
finite = st.floats(-10, 10, allow_nan=False)


@given(arrays(np.float64, (6,), elements=finite), arrays(np.float64, (2, 3), elements=finite))
def test_motors_preserve_distances(b, pts):
    m = Motor.exp(b)
    q = m.apply(pts)
    assert abs(np.linalg.norm(q[0] - q[1]) - np.linalg.norm(pts[0] - pts[1])) < 1e-9 * (1 + np.abs(pts).max())


@given(arrays(np.float64, (6,), elements=st.floats(-1.5, 1.5)), arrays(np.float64, (6,), elements=finite))
def test_exp_log_property(rot, trans):
    b = np.concatenate([rot[:3], trans[3:]])
    if np.linalg.norm(b[:3]) >= np.pi / 2 - 1e-6:  # half-angle < π/2 ⇔ rotation angle < π
        return
    np.testing.assert_allclose(Motor.exp(b).log(), b, atol=1e-10)


@given(arrays(np.float64, (2, 6), elements=st.floats(-3, 3)), arrays(np.float64, (3,), elements=finite))
def test_composition_matches_matrices_property(b, p):
    a, c = Motor.exp(b[0]), Motor.exp(b[1])
    np.testing.assert_allclose((a * c).as_matrix(), a.as_matrix() @ c.as_matrix(), atol=1e-12)
    np.testing.assert_allclose((a * c).apply(p), a.apply(c.apply(p)), atol=1e-10)


# ---------------------------------------------------------------- blending
def test_interpolation_endpoints_and_screw():
    a, b = Motor.random(rng=10), Motor.random(rng=11)
    assert same_motion(Motor.interpolate(a, b, 0.0), a)
    assert same_motion(Motor.interpolate(a, b, 1.0), b, atol=1e-12)
    # interpolating from identity to a screw follows the screw: halfway twice = whole
    s = Motor.exp([0.3, -0.2, 0.5, 1.0, 0.0, 2.0])
    half = Motor.interpolate(Motor.identity(), s, 0.5)
    assert same_motion(half * half, s, atol=1e-12)


def test_blend_partition_of_unity_and_rows():
    m = Motor.random(4, rng=12)
    w = RNG.random((100, 4))
    w /= w.sum(axis=1, keepdims=True)
    out = Motor.blend(m, w)
    assert out.shape == (100,)
    np.testing.assert_allclose(out.as_array(), Motor.exp(w @ m.log()).as_array())
    # a one-hot row reproduces that motor
    onehot = np.eye(4)
    for j in range(4):
        assert same_motion(Motor.blend(m, onehot[j]), m[j], atol=1e-12)
    # equal motors blend to themselves
    same = Motor.concatenate([m[0]] * 3)
    assert same_motion(Motor.blend(same, [0.2, 0.3, 0.5]), m[0], atol=1e-12)


def test_blend_uses_hemisphere_alignment():
    m = Motor.random(3, rng=13)
    flipped = Motor(m.as_array() * np.array([[1.0], [-1.0], [1.0]]))
    w = [0.3, 0.3, 0.4]
    assert same_motion(Motor.blend(flipped, w), Motor.blend(m, w), atol=1e-13)


def test_exp_apply_matches_motor_apply():
    b = RNG.normal(size=(1000, 6))
    p = RNG.normal(size=(1000, 3))
    np.testing.assert_allclose(exp_apply(b, p), Motor.exp(b).apply(p), atol=1e-14)


# ---------------------------------------------------------------- batch behaviour
def test_shapes_indexing_and_broadcasting():
    m = Motor.random((3, 4), rng=14)
    assert m.shape == (3, 4) and len(m) == 3
    assert m[1].shape == (4,) and m[1, 2].single
    assert m.reshape(12).shape == (12,)
    p = RNG.normal(size=(3, 4, 3))
    np.testing.assert_allclose(m.apply(p)[1, 2], m[1, 2].apply(p[1, 2]))
    single = Motor.random(rng=15)
    np.testing.assert_allclose(single.apply(p).reshape(-1, 3), single.apply(p.reshape(-1, 3)))
    assert (single * m).shape == (3, 4)
    assert Motor.concatenate([m[0], m[1], single]).shape == (9,)
    assert "angle=" in repr(single) and "translation=" in repr(single)
    with pytest.raises(TypeError):
        len(single)


def test_immutable():
    m = Motor.random(3, rng=16)
    with pytest.raises(ValueError):
        m._c[0, 0] = 2.0
    a = m.as_array()
    a[0, 0] = 5.0
    assert m.as_array()[0, 0] != 5.0


def test_apply_vector_is_rotation_only():
    m = Motor.from_rotvec([0, 0, np.pi / 2], [10.0, 0, 0])
    np.testing.assert_allclose(m.apply_vector([1.0, 0, 0]), [0, 1, 0], atol=1e-15)
    np.testing.assert_allclose(m.apply([1.0, 0, 0]), [10, 1, 0], atol=1e-14)


def test_normalization_removes_drift():
    m = Motor.random(rng=17)
    drifted = m
    step = Motor.from_rotvec([1e-3, 2e-3, -1e-3], [1e-3, 0, 0])
    for _ in range(2000):
        drifted = step * drifted
    n = drifted.normalized().as_array()
    r = n[[0, 1, 2, 3]]
    assert abs(r @ r - 1) < 1e-15
    q = np.array([n[0], -n[3], -n[2], -n[1]])
    assert abs(q @ n[[7, 4, 5, 6]]) < 1e-15


# ---------------------------------------------------------------- bad input
@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_non_finite_input_raises(bad):
    b = np.zeros((3, 6))
    b[1, 4] = bad
    with pytest.raises(MotorError, match="non-finite"):
        Motor.exp(b)
    with pytest.raises(MotorError, match="non-finite"):
        Motor.from_translation([0, bad, 0])
    with pytest.raises(MotorError, match="non-finite"):
        Motor.identity(2).apply([[0, 0, bad], [0, 0, 0]])
    c = Motor.identity(3).as_array()
    c[2, 0] = bad
    with pytest.raises(MotorError, match="entry 2"):
        Motor(c)


def test_raw_components_checked():
    good = Motor.random(3, rng=18).as_array()
    assert same_motion(Motor(3.0 * good), Motor(good))  # scale is normalized away
    bad = good.copy()
    bad[1, 7] += 0.5  # breaks M M̃ = 1
    with pytest.raises(MotorError, match="entry 1"):
        Motor(bad)
    with pytest.raises(MotorError, match="zero rotation"):
        Motor(np.zeros(8))
    with pytest.raises(MotorError, match="shape"):
        Motor(np.zeros(7))


def test_from_matrix_agrees_with_scipy_on_exact_and_nearly_orthonormal_blocks():
    # the compiled conversion (orthonormal to 1e-12) and scipy's nearest-rotation path (blocks
    # off by up to 1e-7, still accepted): both give scipy's rotation, and the translation column
    rot = Rotation.random(40, rng=11)
    m = np.tile(np.eye(4), (40, 1, 1))
    m[:, :3, :3] = rot.as_matrix()
    m[:, :3, 3] = RNG.normal(size=(40, 3))
    m[20:, :3, :3] += RNG.normal(size=(20, 3, 3)) * 1e-8  # these take scipy's SVD path
    got = Motor.from_matrix(m)
    want = Rotation.from_matrix(m[:, :3, :3])
    np.testing.assert_allclose(got.as_rotation().as_matrix(), want.as_matrix(), atol=1e-14)
    np.testing.assert_allclose(got.translation, m[:, :3, 3], atol=1e-14)
    assert Motor.from_matrix(np.zeros((0, 4, 4))).shape == (0,)


def test_non_rigid_matrix_raises():
    m = np.eye(4)
    m[0, 0] = 2.0
    with pytest.raises(MotorError, match="not orthonormal"):
        Motor.from_matrix(m)
    m = np.diag([1.0, 1.0, -1.0, 1.0])
    with pytest.raises(MotorError, match="mirrors"):
        Motor.from_matrix(m)
    m = np.eye(4)
    m[3, 0] = 1.0
    with pytest.raises(MotorError, match="last row"):
        Motor.from_matrix(m)


# ---------------------------------------------------------------- extreme magnitudes
# The class of tests/test_arap.py's all-subnormal covariance: inputs whose squares overflow
# (|x| ≳ 1e154) or vanish (|x| ≲ 1e-162) must not turn into NaN, zeros or spurious errors.
EXTREME = [5e-324, 1e-300, 1e-170, 1e160, 1e300]


def is_unit_motor(m: Motor) -> bool:
    c = m.as_array().reshape(-1, 8)
    rotor = np.linalg.norm(c[:, :4], axis=1)
    return bool(np.isfinite(c).all() and np.allclose(rotor, 1.0, atol=1e-14))


@pytest.mark.parametrize("scale", EXTREME)
def test_components_and_quaternions_given_up_to_any_scale(scale):
    m = Motor.random(4, rng=40)
    for got in (
        Motor(scale * m.as_array()),
        Motor.from_quaternion(scale * m.as_quaternion(), m.translation),
        Motor.from_dual_quaternion(scale * m.as_dual_quaternion()),
    ):
        assert is_unit_motor(got)
        assert same_motion(got, m, atol=1e-12) if scale > 1e-300 else is_unit_motor(got)


def test_subnormal_quaternion_is_a_direction():
    # 5e-324 has one bit of precision: the direction is (1, 0, 0, 1)/√2 exactly
    m = Motor.from_quaternion([5e-324, 0.0, 0.0, 5e-324])
    np.testing.assert_allclose(m.as_rotvec(), [np.pi / 2, 0, 0], atol=1e-15)


@pytest.mark.parametrize("scale", [1e154, 1e160, 1e200, 1e300])
def test_huge_rotation_bivectors_stay_finite_and_rigid(scale):
    """|ω| beyond ~1e154 overflows ω·ω. The angle 2|ω| is then meaningless (one ulp of |ω| is
    many turns), but the exponential must still be a unit motor that moves points rigidly,
    and for such rows the fused kernel falls back to the unfused path exactly."""
    rng = np.random.default_rng(41)
    axis = rng.normal(size=(50, 3))
    axis /= np.linalg.norm(axis, axis=1, keepdims=True)
    b = np.concatenate([axis[:, ::-1] * scale, rng.normal(size=(50, 3))], axis=1)
    b[::2] = rng.normal(size=(25, 6))  # mixed slabs: ordinary rows too
    m = Motor.exp(b)
    assert is_unit_motor(m)
    p, q = rng.normal(size=(2, 50, 3))
    moved = exp_apply(np.r_[b, b], np.r_[p, q])
    assert np.isfinite(moved).all()
    np.testing.assert_allclose(
        np.linalg.norm(moved[:50] - moved[50:], axis=1), np.linalg.norm(p - q, axis=1), atol=1e-12
    )
    np.testing.assert_allclose(np.linalg.norm(m.apply_vector(p), axis=1), np.linalg.norm(p, axis=1), atol=1e-12)
    if scale >= 1e154:
        np.testing.assert_array_equal(moved[1:50:2], m[1::2].apply(p[1::2]))
    np.testing.assert_allclose(moved[:50:2], m[::2].apply(p[::2]), atol=1e-12)


any_float = st.floats(allow_nan=False, allow_infinity=False, allow_subnormal=True)


@given(
    arrays(np.float64, (3,), elements=any_float),
    arrays(np.float64, (3,), elements=finite),
    arrays(np.float64, (2, 3), elements=finite),
)
def test_exp_of_any_finite_rotation_is_rigid(rot, trans, pts):
    """Every finite rotation bivector, from subnormal to 1e308, exponentiates to a unit motor
    that moves points rigidly, fused or not."""
    b = np.concatenate([rot, trans])
    m = Motor.exp(b)
    assert is_unit_motor(m)
    for q in (m.apply(pts), exp_apply(b, pts)):
        assert np.isfinite(q).all()
        assert abs(np.linalg.norm(q[0] - q[1]) - np.linalg.norm(pts[0] - pts[1])) < 1e-9 * (1 + np.abs(pts).max())


@given(arrays(np.float64, (4,), elements=any_float), arrays(np.float64, (8,), elements=any_float))
def test_any_nonzero_quaternion_or_components_give_a_unit_motor_or_a_clear_error(q, c):
    """Inputs given up to scale are normalized whatever their magnitude: a motor, or a
    MotorError naming the field (never NaN, never a zero 'motor')."""
    try:
        assert is_unit_motor(Motor.from_quaternion(q))
    except MotorError as exc:
        assert "quaternion" in str(exc) and not np.any(q)
    try:
        assert is_unit_motor(Motor(c))
    except MotorError as exc:
        assert "motor components" in str(exc)


def test_unit_axis_form_of_exp_agrees_where_both_apply():
    """The form `exp` switches to for |ω| ≥ 1e150 is the same exponential: on ordinary
    angles it matches the main formula."""
    from rigkit.algebra import kernels

    rng = np.random.default_rng(42)
    b = rng.normal(size=(200, 6)) * [3, 3, 3, 5, 5, 5]
    np.testing.assert_allclose(kernels._exp_huge(b), kernels.exp(b), atol=1e-13)
