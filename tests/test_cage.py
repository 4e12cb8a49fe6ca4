"""skins.cage: cage harmonic coordinates (Joshi et al. 2007) with motors on the cage vertices."""

import numpy as np
import pytest
import trimesh

from rigkit import MeshError, Motor
from skins.cage import CageDeformer, cage_harmonic_coordinates, grid_inside


@pytest.fixture(scope="module")
def cage():
    m = trimesh.creation.icosphere(subdivisions=2, radius=1.0)  # 162 vertices
    return np.asarray(m.vertices), np.asarray(m.faces)


@pytest.fixture(scope="module")
def points():
    rng = np.random.default_rng(0)
    p = rng.uniform(-0.8, 0.8, size=(3000, 3))
    return p[np.linalg.norm(p, axis=1) < 0.85]


def _winding_number(v, f, q):
    """Generalized winding number (van Oosterom–Strackee solid angles / 4π), independent of
    the ray-parity test."""
    a, b, c = (v[f[:, i]][None] - q[:, None] for i in range(3))
    la, lb, lc = (np.linalg.norm(x, axis=-1) for x in (a, b, c))
    det = np.einsum("qfi,qfi->qf", a, np.cross(b, c))
    den = (
        la * lb * lc
        + np.einsum("qfi,qfi->qf", a, b) * lc
        + np.einsum("qfi,qfi->qf", b, c) * la
        + np.einsum("qfi,qfi->qf", c, a) * lb
    )
    return np.arctan2(det, den).sum(axis=1) / (2 * np.pi)


def test_inside_test_matches_winding_number(cage):
    v, f = cage
    h, origin, shape = 2.6 / 14, np.full(3, -1.3), (15, 15, 15)
    inside = grid_inside(v, f, origin, h, shape).ravel()
    g = origin + h * np.stack(np.meshgrid(*[np.arange(15)] * 3, indexing="ij"), -1).reshape(-1, 3)
    wn = _winding_number(v, f, g)
    assert np.array_equal(inside, wn > 0.5)
    assert 0 < inside.sum() < inside.size


def test_inside_test_non_convex_cage():
    """A torus: rays cross the cage up to four times."""
    m = trimesh.creation.torus(major_radius=1.0, minor_radius=0.35, major_sections=24, minor_sections=12)
    v, f = np.asarray(m.vertices), np.asarray(m.faces)
    h, origin, shape = 3.0 / 20, np.full(3, -1.5 + 0.0123), (21, 21, 21)  # no node on the cage
    inside = grid_inside(v, f, origin, h, shape).ravel()
    g = origin + h * np.stack(np.meshgrid(*[np.arange(21)] * 3, indexing="ij"), -1).reshape(-1, 3)
    assert np.array_equal(inside, _winding_number(v, f, g) > 0.5)
    assert not inside[np.argmin(np.linalg.norm(g, axis=1))]  # the hole


def test_coordinates_properties(cage, points):
    v, f = cage
    lam, grid = cage_harmonic_coordinates(v, f, points, 20, return_grid=True)
    assert lam.shape == (len(points), len(v))
    assert lam.min() >= 0.0
    np.testing.assert_allclose(lam.sum(axis=1), 1.0, atol=1e-12)
    assert grid.n_interior > 0 and grid.n_boundary > 0 and grid.seconds["total"] > 0
    # the cage vertices' coordinates interpolate: a point next to cage vertex j is dominated by j
    near = 0.97 * v[:5]
    lam_near = cage_harmonic_coordinates(v, f, near, 20)
    assert np.array_equal(np.argmax(lam_near, axis=1), np.arange(5))


def test_linear_precision_to_discretization(cage, points):
    v, f = cage
    errs = []
    for res in (10, 20):
        lam = cage_harmonic_coordinates(v, f, points, res)
        h = 2.0 / res
        err = np.linalg.norm(lam @ v - points, axis=1).max()
        assert err < 0.75 * h  # linear functions reproduced up to O(h) (measured ≈ h/2)
        errs.append(err)
    assert errs[1] < 0.6 * errs[0]


def test_cage_motors_deform(cage, points):
    v, f = cage
    d = CageDeformer(points, v, f, resolution=16)
    C = len(v)
    np.testing.assert_array_equal(d.pose(Motor.identity(C)), points)
    G = Motor.from_rotvec([0.2, 0.9, -0.4], [1.0, 2.0, -3.0])
    np.testing.assert_allclose(d.pose(Motor.identity(C) * G), G.apply(points), atol=1e-12)
    # translation-only cage motors = positional harmonic coordinates (displacement form)
    t = np.random.default_rng(1).normal(scale=0.2, size=(C, 3))
    np.testing.assert_allclose(d.pose(Motor.from_translation(t)), d.pose_classic(v + t), atol=1e-12)
    # rotating the motors of the upper cage half bends the top without moving cage vertices
    rot = np.where(v[:, 2:] > 0.3, [0.0, 0.8, 0.0], 0.0)
    posed = d.pose(Motor.from_rotvec(rot))
    top, bottom = points[:, 2] > 0.6, points[:, 2] < -0.6
    assert np.abs(posed[bottom] - points[bottom]).max() < 0.1
    assert np.abs(posed[top] - points[top]).max() > 0.2


def test_bad_cage_and_outside_points(cage, points):
    v, f = cage
    with pytest.raises(MeshError, match="closed"):
        cage_harmonic_coordinates(v, f[:-1], points, 8)
    with pytest.raises(MeshError, match="outside the cage"):
        cage_harmonic_coordinates(v, f, np.array([[0.0, 0.0, 0.0], [3.0, 0.0, 0.0]]), 8)
    with pytest.raises(MeshError, match="degenerate"):
        vv = v.copy()
        vv[f[0, 1]] = vv[f[0, 0]]
        cage_harmonic_coordinates(vv, f, points, 8)
