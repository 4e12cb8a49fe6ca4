"""skins.weighted: log-space blending of relative motors over per-vertex weights."""

import numpy as np
import pytest
import scipy.sparse as sp
from hypothesis import given, settings
from hypothesis import strategies as st

from rigkit import InputError, MeshError, Motor
from rigkit.algebra.screw import screw_apply
from rigkit.geometry.mesh import vertex_normals
from skins import WeightedDeformer, truncate_weights


def _random_setup(seed, V=400, K=6, sparse_frac=0.0):
    rng = np.random.default_rng(seed)
    p = rng.normal(size=(V, 3))
    w = rng.random((V, K))
    if sparse_frac:
        w[rng.random((V, K)) < sparse_frac] = 0.0
        w[:, 0] += 1e-3
    w /= w.sum(axis=1, keepdims=True)
    rest = Motor.from_rotvec(rng.normal(size=(K, 3)), rng.normal(size=(K, 3)))
    rel = Motor.from_rotvec(rng.normal(size=(K, 3)) * 0.6, rng.normal(size=(K, 3)) * 0.5)
    return p, w, rest, rel * rest


def _reference_pose(p, w, rest, posed):
    """Independent evaluation through Motor objects: exp(W log D) applied by the sandwich."""
    D = posed * rest.inv()
    return Motor.exp(w @ D.log()).apply(p)


@pytest.mark.parametrize("scale", [3.0, 1.0, 0.2, 1e-3, 1e-7, 0.0])
@pytest.mark.parametrize("dtype,tol", [(np.float64, 1e-12), (np.float32, 2e-5)])
def test_screw_kernel_matches_motor_exp_apply(scale, dtype, tol):
    rng = np.random.default_rng(3)
    B = rng.normal(size=(20000, 6)) * scale
    B[:2000, :3] = 0.0  # pure translations
    p = rng.normal(size=(20000, 3))
    ref = Motor.exp(B).apply(p)  # the unfused path: exp, then the sandwich
    Bt = np.ascontiguousarray(B.T, dtype=dtype)
    got = screw_apply(lambda sl: Bt[:, sl], np.ascontiguousarray(p.T, dtype=dtype))
    assert got.dtype == dtype
    np.testing.assert_allclose(got, ref, atol=tol * max(1.0, 3 * scale))
    # a pure translation bivector (0, 0, 0, v) moves p to p − 2v exactly
    if dtype == np.float64:
        np.testing.assert_array_equal(got[:2000], p[:2000] - 2.0 * B[:2000, 3:])


@pytest.mark.parametrize("kind", ["dense", "sparse", "truncated", "float32"])
def test_rest_pose_and_global_motion_exact(kind):
    p, w, rest, _ = _random_setup(0, sparse_frac=0.5 if kind == "sparse" else 0.0)
    weights = sp.csr_matrix(w) if kind == "sparse" else w
    d = WeightedDeformer.bind(
        p, weights, rest, k=3 if kind == "truncated" else None, dtype=np.float32 if kind == "float32" else np.float64
    )
    tol = 1e-6 if kind == "float32" else 1e-13
    np.testing.assert_allclose(d.pose(rest), p, atol=tol)
    G = Motor.from_rotvec([0.4, -1.2, 2.0], [3.0, -1.0, 0.5])
    np.testing.assert_allclose(d.pose(G * rest), G.apply(p), atol=10 * tol)


def test_pose_matches_independent_blend():
    p, w, rest, posed = _random_setup(1)
    d = WeightedDeformer.bind(p, w, rest)
    np.testing.assert_allclose(d.pose(posed), _reference_pose(p, w, rest, posed), atol=1e-12)
    # sparse storage of the same weights gives the same deformation
    ds = WeightedDeformer.bind(p, sp.csr_matrix(w), rest)
    np.testing.assert_allclose(ds.pose(posed), d.pose(posed), atol=1e-12)
    # motors may come with any shape holding K of them, or as raw components
    np.testing.assert_allclose(d.pose(posed.as_array().reshape(2, 3, 8)), d.pose(posed), atol=1e-12)
    assert d.vertex_motors(posed).approx_equal(Motor.exp(w @ (posed * rest.inv()).log())).all()


def test_weights_renormalized_and_bad_weights_refused():
    p, w, rest, posed = _random_setup(2, V=50)
    d = WeightedDeformer.bind(p, w * (1 + 1e-9), rest)
    np.testing.assert_allclose(np.asarray(d.weights).sum(axis=1), 1.0, atol=1e-15)
    bad = w.copy()
    bad[7] *= 2
    with pytest.raises(InputError, match="row 7"):
        WeightedDeformer.bind(p, bad, rest)
    nan = w.copy()
    nan[3, 1] = np.nan
    with pytest.raises(InputError, match="NaN"):
        WeightedDeformer.bind(p, nan, rest)
    with pytest.raises(InputError, match="rows"):
        WeightedDeformer.bind(p[:-1], w, rest)
    with pytest.raises(InputError, match="motors"):
        WeightedDeformer.bind(p, w, rest[:3])
    d = WeightedDeformer.bind(p, w, rest)
    with pytest.raises(InputError, match="motors"):
        d.pose(posed[:2])
    with pytest.raises(MeshError):
        WeightedDeformer.bind(p[:, :2], w)
    with pytest.raises(InputError, match="dtype"):
        WeightedDeformer.bind(p, w, dtype=np.int32)


def test_truncate_weights_properties():
    rng = np.random.default_rng(4)
    w = rng.random((300, 8)) ** 3
    w[:20, 2:] = 0.0  # rows with only two motors: padding needed
    w /= w.sum(axis=1, keepdims=True)
    idx, val = truncate_weights(w, 4)
    assert idx.shape == val.shape == (300, 4)
    np.testing.assert_allclose(val.sum(axis=1), 1.0, atol=1e-15)
    assert (val >= 0).all()
    # each motor at most once per vertex (what glTF needs), kept ones are the largest
    assert all(len(set(r)) == 4 for r in idx)
    kth = np.sort(w, axis=1)[:, -4]
    assert np.take_along_axis(w, idx, axis=1)[val > 0].min() >= 0
    assert np.all(np.take_along_axis(w, idx[:, -1:], axis=1)[:, 0] >= kth - 1e-15)
    np.testing.assert_array_equal(val[:20, 2:], 0.0)
    # sparse input: identical result
    idx_s, val_s = truncate_weights(sp.csr_matrix(w), 4)
    np.testing.assert_allclose(val_s, val, atol=1e-15)
    np.testing.assert_array_equal(idx_s[val > 0], idx[val > 0])
    assert all(len(set(r)) == 4 for r in idx_s)
    with pytest.raises(InputError, match="k"):
        truncate_weights(w, 0)


def test_truncation_error_reported_and_bounded():
    p, w, rest, posed = _random_setup(5, K=8)
    w = w**4
    w /= w.sum(axis=1, keepdims=True)
    full = WeightedDeformer.bind(p, w, rest)
    errors = []
    for k in (1, 2, 4, 6, 8):
        d = WeightedDeformer.bind(p, w, rest, k=k)
        idx, _ = d.influences
        kept = np.take_along_axis(w, idx, axis=1).sum(axis=1)
        np.testing.assert_allclose(d.dropped_weight, 1 - kept, atol=1e-12)
        # the blended log moves by at most 2 · dropped · max ‖log D_j‖
        L = d.relative_logs(posed)
        dB = np.linalg.norm(d.blended_logs(posed) - full.blended_logs(posed), axis=1)
        assert np.all(dB <= 2 * d.dropped_weight * np.linalg.norm(L, axis=1).max() + 1e-12)
        err = d.truncation_error(posed)
        direct = np.linalg.norm(d.pose(posed) - full.pose(posed), axis=1)
        assert err.max == pytest.approx(direct.max(), abs=1e-12)
        assert err.vertex == int(np.argmax(direct))
        assert err.rms == pytest.approx(np.sqrt(np.mean(direct**2)), abs=1e-12)
        errors.append(err.max)
    assert errors[-1] < 1e-12 and errors[0] > 0.1
    assert errors[2] < errors[0]
    with pytest.raises(InputError, match="not truncated"):
        _ = full.influences


def test_normals_rotated_or_recomputed():
    import trimesh

    mesh = trimesh.creation.icosphere(subdivisions=2)
    v, f = np.asarray(mesh.vertices), np.asarray(mesh.faces)
    rng = np.random.default_rng(6)
    K = 3
    w = rng.random((len(v), K))
    w /= w.sum(axis=1, keepdims=True)
    posed = Motor.from_rotvec(rng.normal(size=(K, 3)), rng.normal(size=(K, 3)))
    d = WeightedDeformer.bind(v, w, rest_normals=mesh.vertex_normals)
    expect = d.vertex_motors(posed).apply_vector(mesh.vertex_normals)
    np.testing.assert_allclose(d.pose_normals(posed), expect / np.linalg.norm(expect, axis=1)[:, None], atol=1e-12)
    dn = WeightedDeformer.bind(v, w, faces=f)
    np.testing.assert_allclose(dn.pose_normals(posed), vertex_normals(dn.pose(posed), f), atol=1e-12)
    with pytest.raises(InputError, match="normals"):
        WeightedDeformer.bind(v, w).pose_normals(posed)


def test_bind_copies_and_freezes_its_inputs():
    p, w, rest, posed = _random_setup(9, V=30)
    d = WeightedDeformer.bind(p, w, rest)
    assert p.flags.writeable  # the caller's array is untouched
    before = d.pose(posed)
    p += 1.0
    np.testing.assert_array_equal(d.pose(posed), before)
    with pytest.raises(ValueError):
        d.rest_points[0, 0] = 5.0


def test_displace_is_linear_blend():
    p, w, rest, _ = _random_setup(7)
    d = WeightedDeformer.bind(p, w, rest)
    disp = np.random.default_rng(0).normal(size=(w.shape[1], 3))
    np.testing.assert_allclose(d.displace(disp), p + w @ disp, atol=1e-13)


@settings(max_examples=25)
@given(st.integers(0, 2**31 - 1), st.integers(1, 5))
def test_global_motion_property(seed, k):
    p, w, rest, _ = _random_setup(seed, V=40, K=5)
    G = Motor.from_rotvec(*np.random.default_rng(seed + 1).normal(size=(2, 3)) * [[2.0], [3.0]])
    d = WeightedDeformer.bind(p, w, rest, k=k)
    np.testing.assert_allclose(d.pose(G * d.rest_motors), G.apply(d.rest_points), atol=1e-9)


@pytest.mark.parametrize("dtype,tol", [(np.float64, 1e-12), (np.float32, 2e-5)])
def test_truncated_weights_match_the_full_evaluation_of_the_truncated_weights(dtype, tol):
    """Truncated weights (k slots per vertex, many or few motors) pose as the full-weight
    evaluation of the truncated matrix; so do sparse weights (padded slots)."""
    p, w, rest, posed = _random_setup(8, V=3000, K=40)
    d = WeightedDeformer.bind(p, w, rest, k=4, dtype=dtype)
    wk = d.weights.toarray()
    np.testing.assert_allclose(d.pose(posed), _reference_pose(p, wk, rest, posed), atol=tol * 10)
    small = WeightedDeformer.bind(p[:, :], w[:, :8] / w[:, :8].sum(1, keepdims=True), rest[:8], k=4)
    np.testing.assert_allclose(
        small.pose(posed[:8]), _reference_pose(p, small.weights.toarray(), rest[:8], posed[:8]), atol=1e-12
    )
    sparse = WeightedDeformer.bind(p, d.weights, rest, dtype=dtype)  # CSR, 4 non-zeros a row at most
    np.testing.assert_allclose(sparse.pose(posed), _reference_pose(p, wk, rest, posed), atol=tol * 10)
