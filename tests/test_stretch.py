"""Stretchy chains: a tube's length and cross-sections under stretch and squash, per volume mode."""

from __future__ import annotations

import numpy as np
import pytest

from rigkit import Motor
from rigkit.algebra import Similarity
from rigkit.errors import InputError
from skins.bases import bspline
from skins.fit import KeyFitter
from skins.spline_path import SplinePathDeformer
from skins.stretch import check_stretch, cross_section_log_scale

L, RADIUS, RINGS, AROUND, KEYS = 2.0, 0.3, 41, 24, 5


def tube() -> tuple[np.ndarray, np.ndarray]:
    """A straight tube along z: RINGS rings of AROUND vertices; returns (points, lam)."""
    z = np.linspace(0.0, L, RINGS)
    a = np.linspace(0.0, 2 * np.pi, AROUND, endpoint=False)
    p = np.stack([np.tile(RADIUS * np.cos(a), RINGS), np.tile(RADIUS * np.sin(a), RINGS), np.repeat(z, AROUND)], axis=1)
    return p, p[:, 2] / L


def keys(length: float) -> Motor:
    """Key frames along the z axis at the basis' Greville abscissae, for a path of this length."""
    return Motor.from_translation(np.outer(bspline(KEYS, 3).nodes * length, [0.0, 0.0, 1.0]))


def ring_areas(p: np.ndarray) -> np.ndarray:
    ring = p.reshape(RINGS, AROUND, 3)
    x, y = ring[..., 0], ring[..., 1]
    return 0.5 * np.abs((x * np.roll(y, -1, axis=1) - np.roll(x, -1, axis=1) * y).sum(axis=1))


def pose(s: float, volume: str, *, exact: bool) -> np.ndarray:
    p, lam = tube()
    d = SplinePathDeformer(p, lam, keys(L), bspline(KEYS, 3), mode="path")
    sigma = np.full(KEYS, cross_section_log_scale(np.log(s), volume))
    return d.pose(keys(s * L), exact=exact, scale_logs=sigma)


@pytest.mark.parametrize("exact", [True, False])
def test_a_tube_stretched_by_1_4_is_longer_and_thinner_in_proportion(exact):
    rest = ring_areas(tube()[0])
    q = pose(1.4, "preserve", exact=exact)
    assert q[:, 2].max() - q[:, 2].min() == pytest.approx(1.4 * L, abs=1e-6)
    np.testing.assert_allclose(ring_areas(q) / rest, 1 / 1.4, rtol=1e-3)
    # the cross-sections stay round and centred on the axis: only their radius changed
    np.testing.assert_allclose(np.hypot(q[:, 0], q[:, 1]), RADIUS / np.sqrt(1.4), rtol=1e-6)


def test_volume_none_keeps_the_cross_sections():
    rest = ring_areas(tube()[0])
    q = pose(1.4, "none", exact=False)
    assert q[:, 2].max() - q[:, 2].min() == pytest.approx(1.4 * L, abs=1e-6)
    np.testing.assert_allclose(ring_areas(q), rest, rtol=1e-6)


def test_a_squashed_tube_swells_without_its_cross_sections_crossing():
    p, _ = tube()
    q = pose(0.7, "preserve", exact=False)
    assert q[:, 2].max() - q[:, 2].min() == pytest.approx(0.7 * L, abs=1e-6)
    np.testing.assert_allclose(ring_areas(q) / ring_areas(p), 1 / 0.7, rtol=1e-3)
    ring = q.reshape(RINGS, AROUND, 3)
    # each cross-section stays planar and in order along the axis, so no two of them meet
    z = ring[..., 2]
    assert np.ptp(z, axis=1).max() < 1e-9
    assert np.diff(z[:, 0]).min() > 0.5 * 0.7 * L / (RINGS - 1)
    # and each one stays a simple convex polygon (its turn never reverses)
    e = np.roll(ring[..., :2], -1, axis=1) - ring[..., :2]
    turn = e[..., 0] * np.roll(e[..., 1], -1, axis=1) - e[..., 1] * np.roll(e[..., 0], -1, axis=1)
    assert turn.min() > 0


def test_bulge_clamps_the_swelling():
    q = pose(0.1, "bulge", exact=False)
    np.testing.assert_allclose(np.hypot(q[:, 0], q[:, 1]), 2.0 * RADIUS, rtol=1e-9)


def test_at_scale_one_the_deformer_is_the_rigid_one_bit_for_bit():
    p, lam = tube()
    d = SplinePathDeformer(
        p, lam, keys(L), bspline(KEYS, 3), mode="path", rest_normals=np.tile([1.0, 0, 0], (len(p), 1))
    )
    bent = keys(L) * Motor.from_rotvec(np.outer(np.linspace(0, 1, KEYS), [0.4, 0.1, 0.0]))
    for exact in (True, False):
        np.testing.assert_array_equal(d.pose(bent, exact=exact, scale_logs=np.zeros(KEYS)), d.pose(bent, exact=exact))
    a, b = d.pose_and_normals(bent), d.pose_and_normals(bent, scale_logs=np.zeros(KEYS))
    np.testing.assert_array_equal(a[0], b[0])
    np.testing.assert_array_equal(a[1], b[1])


def test_the_fast_path_matches_the_path_similarities():
    p, lam = tube()
    d = SplinePathDeformer(p, lam, keys(L), bspline(KEYS, 3), mode="path")
    bent = keys(1.3 * L) * Motor.from_rotvec(np.outer(np.linspace(0, 1, KEYS), [0.5, -0.2, 0.1]))
    sigma = np.linspace(0.0, -0.3, KEYS)
    v = d.path(bent, lam, scale_logs=sigma)
    assert isinstance(v, Similarity)
    np.testing.assert_allclose(d.pose(bent, scale_logs=sigma, exact=True), v.apply(p), atol=1e-12)
    np.testing.assert_allclose(d.pose(bent, scale_logs=sigma), v.apply(p), atol=d.tolerance)


def test_scale_channel_fit_holds_the_end_keys():
    fitter = KeyFitter(bspline(4, 3), np.linspace(0, 1, 9), fixed={0: Motor.identity(), 3: Motor.identity()})
    values = np.r_[0.0, np.full(8, -0.2)]
    x = fitter.fit_values(values, {0: 0.0, 3: -0.2})
    assert x[0] == 0.0 and x[3] == -0.2
    with pytest.raises(InputError, match="held keys"):
        fitter.fit_values(values, {0: 0.0})


def test_bad_stretch_settings_and_keys_mode_raise():
    with pytest.raises(InputError, match=r"stretch.volume"):
        check_stretch(1.5, "squish", 2.0)
    with pytest.raises(InputError, match=r"stretch.bulge_max"):
        check_stretch(1.5, "bulge", 0.5)
    p, lam = tube()
    d = SplinePathDeformer(p, lam, keys(L), bspline(KEYS, 3))
    with pytest.raises(InputError, match="mode"):
        d.pose(keys(L), scale_logs=np.full(KEYS, 0.1))
    with pytest.raises(InputError, match="scale_logs"):
        d.pose(keys(L), scale_logs=np.zeros(KEYS + 1))
