"""Spline-path deformer: exactness properties, the analytic bend, the fast path's bound."""

import runpy
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import RigidTransform, Rotation

from rigkit import Motor
from rigkit.errors import InputError
from rigkit.geometry.mesh import vertex_normals
from skins.bases import bezier, bspline, lagrange, linear
from skins.spline_path import SplinePathDeformer

SAMPLE = Path(__file__).resolve().parents[1] / "samples" / "spline_vs_bases.py"
tube_mesh = runpy.run_path(str(SAMPLE))["tube_mesh"]

RNG = np.random.default_rng(5)
VERTS, FACES = tube_mesh(24, 40, radius=0.1, length=1.0)
LAM = VERTS[:, 2].copy()
DIAG = float(np.linalg.norm(VERTS.max(0) - VERTS.min(0)))

BASES = [
    linear(),
    lagrange(2),
    bezier(3),
    bspline(8, 3),
    bspline(6, 2),
    bspline(degree=3, knots=[0, 0, 0, 0, 0.2, 0.25, 0.7, 1, 1, 1, 1]),
]
MODES = ["keys", "path"]


def rest_keys(basis, rng=RNG):
    """Rest key motors along the tube at the basis nodes, with random turns (not identities)."""
    z = basis.nodes
    return Motor.from_rotvec(rng.normal(size=(len(z), 3)) * 0.3, np.c_[np.zeros((len(z), 2)), z])


def fk_pose(rest, rng=RNG, bend=0.3):
    """Posed keys: each key turned about its own origin, the turns compounding down the chain."""
    out = [rest[0] * Motor.from_rotvec(rng.normal(size=3) * bend)]
    for j in range(1, len(rest)):
        local = rest[j - 1].inv() * rest[j]
        out.append(out[-1] * local * Motor.from_rotvec(rng.normal(size=3) * bend))
    return Motor.concatenate(out)


def scipy_exp_apply(logs, points):
    """exp(B) p through scipy's twist exponential (independent of rigkit's kernels)."""
    twist = -2.0 * logs[..., [2, 1, 0, 3, 4, 5]]
    return RigidTransform.from_exp_coords(twist).apply(points)


@pytest.mark.parametrize("mode", MODES)
@pytest.mark.parametrize("basis", BASES, ids=repr)
def test_rest_pose_and_global_motion_are_exact(basis, mode):
    rest = rest_keys(basis)
    d = SplinePathDeformer.bind(VERTS, LAM, rest, basis, mode=mode)
    for exact in (True, False):
        assert np.abs(d.pose(rest, exact=exact) - VERTS).max() <= 1e-12 * DIAG
        g = Motor.from_rotvec([0.4, -1.1, 2.0], [3.0, -2.0, 0.5])
        assert np.abs(d.pose(g * rest, exact=exact) - g.apply(VERTS)).max() <= 1e-10 * DIAG


@pytest.mark.parametrize("mode", MODES)
@pytest.mark.parametrize("basis", BASES, ids=repr)
def test_end_handles_move_rigidly(basis, mode):
    rest = rest_keys(basis)
    posed = fk_pose(rest, bend=0.6)
    d = SplinePathDeformer.bind(VERTS, LAM, rest, basis, mode=mode)
    first, last = LAM == 0.0, LAM == 1.0
    assert first.sum() == 24 and last.sum() == 24
    d0, d1 = posed[0] * rest[0].inv(), posed[-1] * rest[-1].inv()
    for exact in (True, False):
        p = d.pose(posed, exact=exact)
        assert np.abs(p[first] - d0.apply(VERTS[first])).max() <= 1e-12 * DIAG
        assert np.abs(p[last] - d1.apply(VERTS[last])).max() <= 1e-12 * DIAG


@pytest.mark.parametrize("basis", BASES, ids=repr)
def test_keys_mode_is_the_blend_of_relative_logs(basis):
    rest = rest_keys(basis)
    posed = fk_pose(rest)
    d = SplinePathDeformer.bind(VERTS, LAM, rest, basis)
    rel = (posed * rest.inv()).log()  # small turns: principal logs need no unwrapping
    ref = scipy_exp_apply(basis(LAM) @ rel, VERTS)
    assert np.abs(d.pose(posed, exact=True) - ref).max() <= 1e-12 * DIAG
    assert np.abs(d.vertex_motors(posed).apply(VERTS) - ref).max() <= 1e-12 * DIAG


def test_path_mode_is_covariant_for_any_pose():
    basis = bspline(8, 3)
    rest = rest_keys(basis)
    posed = fk_pose(rest, bend=0.5)
    g = Motor.from_rotvec([2.0, 0.3, -0.7], [0.5, 4.0, -1.0])
    for mode, covariant in (("path", True), ("keys", False)):
        d = SplinePathDeformer.bind(VERTS, LAM, rest, basis, mode=mode)
        err = np.abs(d.pose(g * posed, exact=True) - g.apply(d.pose(posed, exact=True))).max()
        assert (err <= 1e-10 * DIAG) == covariant


def bend(theta, length=1.0):
    """Rotation by θ about the y-parallel line through (ρ, 0, 0), ρ = length/θ: carries the
    base frame of a z-aligned tube along the circular arc of length ``length``."""
    rho = length / theta
    c = np.array([rho, 0.0, 0.0])
    return Motor.from_translation(c) * Motor.from_rotvec([0.0, theta, 0.0]) * Motor.from_translation(-c), c


@pytest.mark.parametrize("theta", [0.7, np.pi / 2, 2.5])
def test_linear_path_bends_a_tube_along_the_circular_arc(theta):
    r1, c = bend(theta)
    rest = Motor.from_translation([[0, 0, 0], [0, 0, 1.0]])
    posed = Motor.concatenate([Motor.identity(), r1])
    d = SplinePathDeformer.bind(VERTS, LAM, rest, linear(), mode="path")
    # analytic bend: the ring at height z is dropped to z = 0 and turned by zθ about the centre
    rot = Rotation.from_rotvec(np.outer(LAM * theta, [0.0, 1.0, 0.0]))
    ref = c + rot.apply(VERTS * [1.0, 1.0, 0.0] - c)
    assert np.abs(d.pose(posed, exact=True) - ref).max() <= 1e-9 * DIAG
    fast = d.pose(posed)
    assert np.linalg.norm(fast - ref, axis=1).max() <= d.last_error_bound + 1e-12
    # the centreline is the arc of radius ρ, unstretched
    axis_pts = d.pose(posed, exact=True).reshape(41, 24, 3).mean(axis=1)
    assert np.allclose(np.linalg.norm(axis_pts - c, axis=1), 1.0 / theta, atol=1e-3)


def test_linear_keys_mode_is_the_screw_interpolation():
    # "keys" mode: D(λ) = exp(λ log D_1), one screw; every vertex moves on a helix about
    # the screw axis (a circular arc when the pitch is 0), compared with scipy's exponential
    r1, _ = bend(1.2)
    rest = Motor.from_translation([[0, 0, 0], [0, 0, 1.0]])
    posed = Motor.concatenate([Motor.identity(), r1])
    d = SplinePathDeformer.bind(VERTS, LAM, rest, linear())
    d1 = (posed[1] * rest[1].inv()).log()
    ref = scipy_exp_apply(LAM[:, None] * d1, VERTS)
    assert np.abs(d.pose(posed, exact=True) - ref).max() <= 1e-9 * DIAG
    # pitch 0 (translation ⟂ y): each vertex stays in its plane y = const at a fixed distance
    # from the screw axis, i.e. on a circular arc
    assert np.abs(ref[:, 1] - VERTS[:, 1]).max() < 1e-12
    mid = d.path(posed, np.array([0.0, 0.5, 1.0])).apply(np.tile(VERTS[100], (3, 1)))
    ctr = _circle_centre(mid[:, [0, 2]])
    traj = d.path(posed, np.linspace(0, 1, 9)).apply(np.tile(VERTS[100], (9, 1)))[:, [0, 2]]
    rad = np.linalg.norm(traj - ctr, axis=1)
    assert np.ptp(rad) < 1e-9


def _circle_centre(p):
    (x1, y1), (x2, y2), (x3, y3) = p
    a = np.array([[x2 - x1, y2 - y1], [x3 - x1, y3 - y1]])
    b = 0.5 * np.array([x2**2 - x1**2 + y2**2 - y1**2, x3**2 - x1**2 + y3**2 - y1**2])
    return np.linalg.solve(a, b)


@pytest.mark.parametrize("mode", MODES)
@pytest.mark.parametrize("basis", BASES, ids=repr)
def test_fast_path_within_its_bound(basis, mode):
    rest = rest_keys(basis)
    d = SplinePathDeformer.bind(VERTS, LAM, rest, basis, mode=mode, cells=64)
    for bend_ in (0.2, 0.6, 1.2):
        posed = fk_pose(rest, bend=bend_)
        exact = d.pose(posed, exact=True)
        fast = d.pose(posed)
        err = np.linalg.norm(fast - exact, axis=1).max()
        assert 0.0 < d.last_error_bound <= d.tolerance  # the table served (no exact fallback)
        assert err <= d.last_error_bound
        assert d.tolerance <= 1e-6 * DIAG


def test_fast_path_refines_its_grid_and_falls_back_when_needed():
    basis = bspline(8, 3)
    rest = rest_keys(basis)
    d = SplinePathDeformer.bind(VERTS, LAM, rest, basis, cells=16)
    n0 = len(d.grid)
    posed = fk_pose(rest, bend=1.0)
    fast = d.pose(posed)
    assert len(d.grid) > n0  # refined
    assert np.linalg.norm(fast - d.pose(posed, exact=True), axis=1).max() <= d.last_error_bound
    tiny = SplinePathDeformer.bind(VERTS, LAM, rest, basis, tol=1e-15)
    assert np.array_equal(tiny.pose(posed), tiny.pose(posed, exact=True))  # exact fallback
    assert tiny.last_error_bound == 0.0
    # the grid has a node at every knot, so the path is analytic inside each cell
    assert np.all(np.isin(basis.breakpoints, d.grid))


@pytest.mark.parametrize("mode", MODES)
def test_a_grid_of_mostly_empty_cells_matches_the_exact_path(mode):
    """The tube's vertices sit on 40 rings: on a fine grid nearly every cell is empty, and the
    table is built only where the rings' cells (and their error bound) read it."""
    basis = bspline(8, 3)
    rest = rest_keys(basis)
    d = SplinePathDeformer.bind(VERTS, LAM, rest, basis, mode=mode, cells=4096)
    assert len(np.unique(LAM)) < len(d.grid) // 50
    for bend_ in (0.3, 1.0):
        posed = fk_pose(rest, bend=bend_)
        fast, exact = d.pose(posed), d.pose(posed, exact=True)
        assert np.all(np.isfinite(fast))
        assert 0.0 < d.last_error_bound <= d.tolerance
        assert np.linalg.norm(fast - exact, axis=1).max() <= d.last_error_bound
        assert d.error_bound(posed) == d.last_error_bound


def test_unwrapping_follows_a_turn_past_pi():
    # D_0 turns 170° about z, D_1 turns 190°: principal logs would blend to ~0° at λ = ½
    rest = Motor.from_translation([[0, 0, 0], [0, 0, 1.0]])
    turns = np.radians([170.0, 190.0])
    posed = Motor.from_rotvec(np.outer(turns, [0, 0, 1.0])) * rest
    d = SplinePathDeformer.bind(VERTS, LAM, rest, linear())
    mid = d.path(posed, 0.5)
    assert np.isclose(np.degrees(mid.angle), 180.0, atol=1e-9)
    p = d.pose(posed)
    ring = LAM == 0.5
    assert np.allclose(p[ring][:, :2], -VERTS[ring][:, :2], atol=1e-6)


@pytest.mark.parametrize("mode", MODES)
def test_normals(mode):
    basis = bspline(6, 3)
    rest = rest_keys(basis)
    posed = fk_pose(rest, bend=0.4)
    rest_n = vertex_normals(VERTS, FACES)
    with_faces = SplinePathDeformer.bind(VERTS, LAM, rest, basis, mode=mode, faces=FACES)
    pts = with_faces.pose(posed)
    assert np.allclose(with_faces.pose_normals(posed, pts), vertex_normals(pts, FACES))
    rotated = SplinePathDeformer.bind(VERTS, LAM, rest, basis, mode=mode, rest_normals=rest_n)
    n_exact = rotated.pose_normals(posed, exact=True)
    n_fast = rotated.pose_normals(posed)
    assert np.allclose(np.linalg.norm(n_fast, axis=1), 1.0)
    assert np.abs(n_fast - n_exact).max() < 1e-5
    # rotated normals are each vertex's motor applied to the rest normal
    assert np.allclose(n_exact, rotated.vertex_motors(posed).apply_vector(rest_n), atol=1e-12)
    # and close to the posed surface's own normals for a mild, mostly bending pose
    cos = np.sum(n_exact * vertex_normals(pts, FACES), axis=1)
    assert np.median(cos) > 0.99
    with pytest.raises(InputError, match="normals"):
        SplinePathDeformer.bind(VERTS, LAM, rest, basis).pose_normals(posed)


def test_arc_normals_rotate_exactly():
    r1, _ = bend(1.5)
    rest = Motor.from_translation([[0, 0, 0], [0, 0, 1.0]])
    posed = Motor.concatenate([Motor.identity(), r1])
    rest_n = VERTS * [1.0, 1.0, 0.0] / 0.1  # the tube's exact outward normals
    d = SplinePathDeformer.bind(VERTS, LAM, rest, linear(), mode="path", rest_normals=rest_n)
    ref = Rotation.from_rotvec(np.outer(LAM * 1.5, [0, 1.0, 0])).apply(rest_n)
    assert np.abs(d.pose_normals(posed, exact=True) - ref).max() < 1e-12


def test_bad_input():
    rest = rest_keys(bspline(6, 3))
    with pytest.raises(InputError, match="functions for"):
        SplinePathDeformer.bind(VERTS, LAM, rest, bspline(5, 3))
    with pytest.raises(InputError, match="one value per vertex"):
        SplinePathDeformer.bind(VERTS, LAM[:-1], rest)
    with pytest.raises(InputError, match=r"\[0, 1\]"):
        SplinePathDeformer.bind(VERTS, LAM * 2, rest)
    with pytest.raises(InputError, match="mode"):
        SplinePathDeformer.bind(VERTS, LAM, rest, mode="absolute")
    d = SplinePathDeformer.bind(VERTS, LAM, rest, mode="path")
    with pytest.raises(InputError, match="expected 6 motors"):
        d.pose(rest[:5])
    assert d.basis.degree == 3 and len(d.basis) == 6
    small = SplinePathDeformer.bind(VERTS, LAM, rest[:3])
    assert small.basis.degree == 2
    empty = SplinePathDeformer.bind(np.zeros((0, 3)), np.zeros(0), rest)
    assert empty.pose(rest).shape == (0, 3)


def test_sample_runs_and_the_bspline_follows_best(capsys):
    sample = runpy.run_path(str(SAMPLE))
    assert sample["main"](["--around", "12", "--along", "60"]) == 0
    out = capsys.readouterr().out
    assert "closest to the S-curve: cubic B-spline" in out
    rows = sample["compare"](12, 60)
    assert len(rows) == 8
    for mode in MODES:
        mine = {r["basis"]: r for r in rows if r["mode"] == mode}
        assert mine["cubic B-spline"]["centreline_error"] < 0.1 * mine["linear"]["centreline_error"]
    for r in rows:
        assert r["fast_error"] <= r["fast_bound"] + 1e-12


def test_given_logs_and_pose_and_normals():
    basis = bspline(6, 3)
    rest = Motor.identity(6)
    # a curl past a half turn: the fit's logs are on the continuous branch; pass them as given
    keys = np.zeros((6, 6))
    keys[:, 2] = -np.linspace(0.0, 2.4, 6)  # up to 275° about x
    rest_n = vertex_normals(VERTS, FACES)
    d = SplinePathDeformer.bind(VERTS, LAM, rest, basis, rest_normals=rest_n)
    ref = scipy_exp_apply(basis(LAM) @ keys, VERTS)
    assert np.abs(d.pose(logs=keys, exact=True) - ref).max() <= 1e-12 * DIAG
    assert np.linalg.norm(d.pose(logs=keys) - ref, axis=1).max() <= d.last_error_bound
    pts, nrm = d.pose_and_normals(logs=keys)
    assert np.array_equal(pts, d.pose(logs=keys))
    assert np.array_equal(nrm, d.pose_normals(logs=keys))
    # path mode: logs relative to the first key reproduce posing by the motors themselves
    dp = SplinePathDeformer.bind(VERTS, LAM, rest, basis, mode="path")
    posed = Motor.exp(keys) * rest
    _, rel = dp.key_logs(posed)
    np.testing.assert_allclose(dp.pose(posed, logs=rel, exact=True), dp.pose(posed, exact=True), atol=1e-12 * DIAG)
    with pytest.raises(InputError, match="logs"):
        dp.pose(logs=keys[:2])
