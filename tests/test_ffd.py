"""skins.ffd: CGA free-form deformation against classic FFD (paper §V)."""

import numpy as np
import pytest

from rigkit import InputError, MeshError, Motor
from skins.ffd import FreeFormDeformer, bernstein, ffd_weights, lattice_coordinates


def _bar(n=12, length=4.0, width=1.0):
    """Vertices of a square bar along z, in stacked square cross-sections of n×n points."""
    s = np.linspace(-width / 2, width / 2, n)
    zs = np.linspace(0.0, length, 4 * n)
    x, y, z = np.meshgrid(s, s, zs, indexing="ij")
    return np.stack([x.ravel(), y.ravel(), z.ravel()], axis=1), zs


def test_bernstein_basis():
    t = np.linspace(0, 1, 101)
    for d in range(6):
        b = bernstein(d, t)
        assert b.shape == (101, d + 1)
        np.testing.assert_allclose(b.sum(axis=1), 1.0, atol=1e-14)
        assert (b >= 0).all()
        if d:
            np.testing.assert_allclose(b @ (np.arange(d + 1) / d), t, atol=1e-14)  # linear precision
    np.testing.assert_allclose(bernstein(3, 0.5), [1 / 8, 3 / 8, 3 / 8, 1 / 8])
    with pytest.raises(InputError):
        bernstein(-1, t)


def test_weights_partition_and_classic_formula():
    rng = np.random.default_rng(0)
    p = rng.uniform(-1, 2, size=(500, 3))
    ffd = FreeFormDeformer(p, (3, 4, 5), padding=0.1)
    w = np.asarray(ffd.weights)
    np.testing.assert_allclose(w.sum(axis=1), 1.0, atol=1e-14)
    assert (w >= 0).all()
    s = ffd.lattice_coordinates
    assert s.min() > 0 and s.max() < 1
    P0 = ffd.rest_control_points()
    np.testing.assert_allclose(w @ P0.reshape(-1, 3), p, atol=1e-12)  # linear precision: rest exact
    # classic FFD (displacement form) equals Sederberg–Parry's Σ w P for moved control points
    P = P0 + rng.normal(scale=0.3, size=P0.shape)
    np.testing.assert_allclose(ffd.pose_classic(P), w @ P.reshape(-1, 3), atol=1e-12)
    np.testing.assert_array_equal(ffd.pose(ffd.identity_lattice()), p)


def test_translation_only_cga_ffd_equals_classic():
    rng = np.random.default_rng(1)
    p = rng.uniform(-1, 1, size=(2000, 3))
    p[:100] *= 2.5  # some vertices outside the box
    ffd = FreeFormDeformer(p[100:], (4, 3, 3))
    ffd = FreeFormDeformer(p, (4, 3, 3), lower=ffd.box[0], upper=ffd.box[1])
    t = rng.normal(scale=0.5, size=(4, 3, 3, 3))
    motors = Motor.from_translation(t)
    P = ffd.rest_control_points() + t
    np.testing.assert_allclose(ffd.control_points(motors), P, atol=1e-14)
    np.testing.assert_allclose(ffd.pose(motors), ffd.pose_classic(P), rtol=0, atol=1e-13)


def _cross_section_rigidity(points, posed, zs, n):
    """Mean over cross-sections of the relative deviation of pairwise distances from rest."""
    dev = []
    for z in zs[::4]:
        sel = np.flatnonzero(np.isclose(points[:, 2], z))
        a, b = points[sel], posed[sel]
        d0 = np.linalg.norm(a[:, None] - a[None], axis=-1)
        d1 = np.linalg.norm(b[:, None] - b[None], axis=-1)
        dev.append(np.abs(d1 - d0).max() / d0.max())
    return np.array(dev)


def test_twisted_bar_cga_keeps_cross_sections_rigid():
    """Top lattice layer rotated 90° about the bar axis: CGA-FFD twists, classic FFD shrinks."""
    n = 6
    p, zs = _bar(n)
    ffd = FreeFormDeformer(p, (2, 2, 3))
    rot = np.zeros((2, 2, 3, 3))
    rot[:, :, -1] = [0.0, 0.0, np.pi / 2]
    motors = Motor.from_rotvec(rot)  # about the bar's axis (x = y = 0)
    cga = ffd.pose(motors)
    classic = ffd.pose_classic(ffd.control_points(motors))
    dev_cga = _cross_section_rigidity(p, cga, zs, n)
    dev_classic = _cross_section_rigidity(p, classic, zs, n)
    assert dev_cga.max() < 1e-12  # every cross-section moves rigidly
    assert dev_classic.max() > 0.2  # the middle shrinks (by about 1 − cos 45° of its size ·…)
    # both agree where the lattice is unmoved and the top face is turned by 90° in both
    bottom = np.isclose(p[:, 2], 0.0)
    top = np.isclose(p[:, 2], zs[-1])
    np.testing.assert_allclose(cga[bottom], p[bottom], atol=1e-12)
    np.testing.assert_allclose(cga[top], classic[top], atol=1e-12)
    # the top cross-section is rotated by exactly 90°
    np.testing.assert_allclose(cga[top], Motor.from_rotvec([0, 0, np.pi / 2]).apply(p[top]), atol=1e-12)


def test_outside_box_clamped():
    rng = np.random.default_rng(2)
    inside = rng.uniform(0, 1, size=(200, 3))
    outside = rng.uniform(-2, 3, size=(400, 3))
    outside = outside[np.any((outside < 0) | (outside > 1), axis=1)]
    p = np.concatenate([inside, outside])
    ffd = FreeFormDeformer(p, (3, 3, 3), lower=[0, 0, 0], upper=[1, 1, 1])
    motors = Motor.from_rotvec(rng.normal(scale=0.3, size=(3, 3, 3, 3)), rng.normal(scale=0.3, size=(3, 3, 3, 3)))
    # rest lattice: nothing moves, inside or out
    np.testing.assert_array_equal(ffd.pose(ffd.identity_lattice()), p)
    # an outside vertex takes the blended motor of its nearest box point (clamped coordinates)
    clamped = np.clip(p, 0, 1)
    w = ffd_weights(lattice_coordinates(clamped, [0, 0, 0], [1, 1, 1]), (3, 3, 3))
    M = Motor.blend(motors.reshape(-1), w)
    np.testing.assert_allclose(ffd.pose(motors), M.apply(p), atol=1e-12)
    # continuity across the box surface
    eps = 1e-7
    q = np.array([[0.3, 0.6, 1 - eps], [0.3, 0.6, 1 + eps]])
    pq = FreeFormDeformer(q, (3, 3, 3), lower=[0, 0, 0], upper=[1, 1, 1]).pose(motors)
    assert np.linalg.norm(pq[0] - pq[1]) < 1e-5


def test_oriented_box():
    rng = np.random.default_rng(3)
    local = rng.uniform(0, [2, 1, 3], size=(300, 3))
    frame = Motor.from_rotvec([0.3, -0.8, 1.1], [5.0, -2.0, 1.0])
    world = frame.apply(local)
    a = FreeFormDeformer(local, (3, 3, 3))
    b = FreeFormDeformer(world, (3, 3, 3), frame=frame)
    np.testing.assert_allclose(b.lattice_coordinates, a.lattice_coordinates, atol=1e-12)
    np.testing.assert_allclose(b.rest_control_points(), frame.apply(a.rest_control_points()), atol=1e-12)
    # the same lattice motion expressed in the world moves the world mesh consistently
    m = Motor.from_rotvec(rng.normal(scale=0.4, size=(27, 3)), rng.normal(scale=0.2, size=(27, 3)))
    mw = frame * m * frame.inv()
    np.testing.assert_allclose(b.pose(mw), frame.apply(a.pose(m)), atol=1e-11)


def test_bad_input():
    p = np.random.default_rng(4).normal(size=(10, 3))
    with pytest.raises(InputError, match="at least 2"):
        FreeFormDeformer(p, (1, 3, 3))
    with pytest.raises(InputError, match="lower < upper"):
        FreeFormDeformer(p, (2, 2, 2), lower=[0, 0, 0], upper=[1, 0, 1])
    ffd = FreeFormDeformer(p, (2, 2, 2))
    with pytest.raises(InputError, match="control_points"):
        ffd.pose_classic(np.zeros((2, 2, 3, 3)))
    bad = p.copy()
    bad[3, 1] = np.nan
    with pytest.raises(MeshError, match="NaN"):
        FreeFormDeformer(bad, (2, 2, 2))
    flat = p.copy()
    flat[:, 2] = 0.0
    assert np.isfinite(FreeFormDeformer(flat, (2, 2, 2)).lattice_coordinates).all()
