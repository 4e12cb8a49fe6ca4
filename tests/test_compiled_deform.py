"""The compiled per-frame kernels against straightforward evaluations through rigkit.algebra.

The kernels (rigkit.algebra.screw.exp_rigid / blend_exp_apply, the spline path's table and
deform loops) are checked against building each vertex's motor with `Motor.exp` of its
blended log and applying it with `Motor.apply` / `Motor.apply_vector` — the closed-form
exponential and sandwich of rigkit.algebra.kernels, which share no code with the kernels.
"""

import numpy as np
import pytest
import scipy.sparse as sp

from rigkit import Motor
from rigkit.algebra.screw import blend_exp_apply, exp_rigid
from rigkit.geometry.mesh import vertex_normals
from rigkit.shapes import tube
from skins import HarmonicSkin, WeightedDeformer
from skins.bases import bspline
from skins.spline_path import SplinePathDeformer

NONE = np.empty((0, 3))


def _unit(n):
    return n / np.linalg.norm(n, axis=1, keepdims=True)


def _logs(rng, K, scale):
    """K random bivectors, rotation parts of |a| around ``scale`` (both polynomial and tan ranges)."""
    b = rng.normal(size=(K, 6))
    b[:, :3] *= scale / np.linalg.norm(b[:, :3], axis=1, keepdims=True) * rng.uniform(0.2, 1.0, size=(K, 1))
    return b


@pytest.mark.parametrize("theta", [0.0, 1e-12, 1e-7, 1e-3, 0.3, 1.2, np.pi / 2, 1.9, 3.0, 7.0, 1e40, 1e200])
def test_exp_rigid_is_the_motor_exponential(theta):
    """exp_rigid(B) is Motor.exp(B)'s matrix to 1e-12 on every branch (polynomial for θ ≤ π/2,
    tan of the half angle beyond, the unit axis for huge θ) and always a rotation."""
    rng = np.random.default_rng(int(theta * 1000) % 2**32)
    for _ in range(20):
        b = rng.normal(size=6)
        b[:3] *= theta / np.linalg.norm(b[:3])
        m = np.array(exp_rigid(*b)).reshape(4, 3)
        R, t = m[:3], m[3]
        np.testing.assert_allclose(R @ R.T, np.eye(3), atol=1e-14)
        assert np.linalg.det(R) > 0
        ref = Motor.exp(b).as_matrix()
        if theta < 1e100:  # beyond, both are rigid but one ulp of θ is many turns
            np.testing.assert_allclose(R, ref[:3, :3], atol=1e-12)
            np.testing.assert_allclose(t, ref[:3, 3], atol=1e-12 * max(1.0, np.abs(b[3:]).max()))
    assert exp_rigid(0.0, 0.0, 0.0, 0.0, 0.0, 0.0) == (1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0)


@pytest.mark.parametrize("scale", [0.4, 1.5, 3.0])
@pytest.mark.parametrize("layout", ["dense", "slots"])
def test_blend_exp_apply_equals_per_vertex_motor_blend(scale, layout):
    """Random weights, logs, points and normals: positions exp(Σ w log)·p and unit rotated
    normals equal the per-vertex Motor evaluation to 1e-12."""
    rng = np.random.default_rng(7)
    V, K, k = 2000, 9, 4
    logs = _logs(rng, K, scale)
    p = rng.normal(size=(V, 3)) * 3
    n = _unit(rng.normal(size=(V, 3)))
    if layout == "dense":
        w = rng.random((V, K))
        w /= w.sum(axis=1, keepdims=True)
        joints = np.empty((0, K), np.int32)
        blended = w @ logs
    else:
        joints = rng.integers(0, K, size=(V, k)).astype(np.int32)
        w = rng.random((V, k))
        w /= w.sum(axis=1, keepdims=True)
        blended = np.einsum("vc,vcj->vj", w, logs[joints])
    out_p, out_n = np.empty((V, 3)), np.empty((V, 3))
    blend_exp_apply(joints, w, logs, p, n, out_p, out_n)
    m = Motor.exp(blended)
    np.testing.assert_allclose(out_p, m.apply(p), atol=1e-12 * 3 * scale)
    np.testing.assert_allclose(out_n, _unit(m.apply_vector(n)), atol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(out_n, axis=1), 1.0, atol=1e-15)
    # outputs of shape (0, 3) are skipped; a zero normal stays zero
    only_n = np.empty((V, 3))
    n0 = n.copy()
    n0[0] = 0.0
    blend_exp_apply(joints, w, logs, NONE, n0, NONE, only_n)
    np.testing.assert_array_equal(only_n[1:], out_n[1:])
    assert only_n[0].tolist() == [0.0, 0.0, 0.0]


@pytest.mark.parametrize("kind", ["dense", "truncated", "sparse"])
def test_weighted_deformer_pose_and_normals_equal_the_motor_blend(kind):
    rng = np.random.default_rng(3)
    V, K = 1500, 7
    p = rng.normal(size=(V, 3))
    nrm = _unit(rng.normal(size=(V, 3)))
    w = rng.random((V, K)) ** 4
    w[w < 0.05] = 0.0
    w[:, 0] += 1e-3
    w /= w.sum(axis=1, keepdims=True)
    rest = Motor.from_rotvec(rng.normal(size=(K, 3)) * 0.3, rng.normal(size=(K, 3)))
    posed = Motor.from_rotvec(rng.normal(size=(K, 3)), rng.normal(size=(K, 3))) * rest
    weights = sp.csr_matrix(w) if kind == "sparse" else w
    d = WeightedDeformer(p, weights, rest, k=3 if kind == "truncated" else None, rest_normals=nrm)
    wk = d.weights.toarray() if sp.issparse(d.weights) else d.weights
    m = Motor.exp(wk @ (posed * rest.inv()).log())
    pos, n = d.pose_and_normals(posed)
    np.testing.assert_allclose(pos, m.apply(p), atol=1e-12)
    np.testing.assert_allclose(n, _unit(m.apply_vector(nrm)), atol=1e-12)
    np.testing.assert_array_equal(pos, d.pose(posed))
    np.testing.assert_array_equal(n, d.pose_normals(posed))


def _tube_spline(mode):
    v, f = tube(40, 16, radius=0.3, height=4.0)
    lam = (v[:, 2] - v[:, 2].min()) / np.ptp(v[:, 2])
    basis = bspline(6, 3)
    rest = Motor.from_translation(np.c_[np.zeros((6, 2)), 4.0 * basis.nodes + v[:, 2].min()])
    rng = np.random.default_rng(11)
    posed = Motor.from_rotvec(rng.normal(size=(6, 3)) * 0.5, rng.normal(size=(6, 3)) * 0.2) * rest
    normals = vertex_normals(v, f)
    d = SplinePathDeformer(v, lam, rest, basis, mode=mode, rest_normals=normals)
    return d, v, f, normals, rest, posed


@pytest.mark.parametrize("mode", ["keys", "path"])
def test_spline_path_kernels_equal_the_motor_path(mode):
    """The compiled table's node matrices are D(λ_g) of `path` (Motor products) to 1e-12; the
    exact path is each vertex's D(λ_i) applied to its rest point and normal; the fast path
    interpolates the independent node matrices linearly, vertex by vertex."""
    d, v, _, normals, _, posed = _tube_spline(mode)
    exact, exact_n = d.pose(posed, exact=True), d.pose_normals(posed, exact=True)
    motors = d.vertex_motors(posed)
    np.testing.assert_allclose(exact, motors.apply(v), atol=1e-12)
    np.testing.assert_allclose(exact_n, _unit(motors.apply_vector(normals)), atol=1e-12)
    fast, fast_n = d.pose_and_normals(posed)
    nodes = d.grid
    mats = d.path(posed, nodes).as_matrix()[:, :3, :]  # (G, 3, 4), through Motor products
    g = np.clip(np.searchsorted(nodes, d.lam, side="right") - 1, 0, len(nodes) - 2)
    tau = (d.lam - nodes[g]) / (nodes[g + 1] - nodes[g])
    interp = (1 - tau)[:, None, None] * mats[g] + tau[:, None, None] * mats[g + 1]
    np.testing.assert_allclose(fast, np.einsum("vij,vj->vi", interp[:, :, :3], v) + interp[:, :, 3], atol=1e-12)
    n_ref = _unit(np.einsum("vij,vj->vi", interp[:, :, :3], normals))
    np.testing.assert_allclose(fast_n, n_ref, atol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(fast_n, axis=1), 1.0, atol=1e-15)
    assert np.linalg.norm(fast - exact, axis=1).max() <= d.last_error_bound + 1e-12


def test_rotated_bind_normals_are_the_face_normals_at_rest():
    """At rest, normals from rotating the bind-time normals equal normals recomputed from the
    faces of the posed mesh exactly (bitwise) and are unit length: harmonic skin and spline
    path (keys mode, whose rest table is exactly the identity)."""
    v, f = tube(30, 12, radius=0.5, height=3.0)
    rest_normals = vertex_normals(v, f)
    assert np.all(np.abs(np.linalg.norm(rest_normals, axis=1) - 1.0) <= 4.5e-16)  # 2 ulps
    handles = [np.arange(12), np.arange(len(v) - 12, len(v))]
    rest = Motor.from_translation([[0, 0, v[:, 2].min()], [0, 0, v[:, 2].max()]])
    w = HarmonicSkin(v, f, handles, rest).full_weights
    skin = WeightedDeformer(v, w, rest, rest_normals=rest_normals)
    lam = (v[:, 2] - v[:, 2].min()) / np.ptp(v[:, 2])
    spline = SplinePathDeformer(v, lam, rest, rest_normals=rest_normals)
    for d in (skin, spline):
        pos, nrm = d.pose_and_normals(rest)
        np.testing.assert_array_equal(pos, v)
        np.testing.assert_array_equal(nrm, vertex_normals(pos, f))
        np.testing.assert_array_equal(nrm, rest_normals)
