"""Spline-path bases: partition of unity, agreement with scipy's B-splines and closed forms."""

from math import comb

import numpy as np
import pytest
from scipy.interpolate import BSpline

from rigkit.errors import InputError
from skins import bases
from skins.bases import averaging_knots, bezier, bspline, clamped_uniform_knots, greville, lagrange, linear

RNG = np.random.default_rng(7)
LAM = np.r_[0.0, np.sort(RNG.random(200)), 1.0]

ALL = [
    linear(),
    lagrange(2),
    lagrange(3),
    lagrange(5),
    bezier(2),
    bezier(3),
    bezier(6),
    bspline(2, 1),
    bspline(6, 1),
    bspline(8, 3),
    bspline(5, 2),
    bspline(12, 5),
    bspline(4, 3),
    bspline(degree=3, knots=[0, 0, 0, 0, 0.1, 0.1, 0.7, 1, 1, 1, 1]),
    bspline(degree=2, knots=[-2, -2, -2, 0, 0, 0, 3, 5, 5, 5]),  # rescaled, triple knot
    bspline(degree=3, knots=np.arange(12.0)),  # unclamped
]


@pytest.mark.parametrize("basis", ALL, ids=repr)
def test_partition_of_unity_and_shape(basis):
    w = basis(LAM)
    assert w.shape == (LAM.size, len(basis))
    assert np.abs(w.sum(axis=1) - 1.0).max() < 1e-14
    w2 = basis(LAM[:200].reshape(10, 20))
    assert w2.shape == (10, 20, len(basis))
    assert np.array_equal(w2.reshape(200, -1), w[:200])
    if basis.nonnegative:
        assert w.min() >= 0.0


@pytest.mark.parametrize("basis", ALL, ids=repr)
def test_end_interpolation(basis):
    w = basis(np.array([0.0, 1.0]))
    e = np.eye(len(basis))
    if basis.interpolates_ends:
        assert np.array_equal(w[0], e[0]) and np.allclose(w[1], e[-1], atol=1e-15)
    else:
        assert not np.allclose(w[0], e[0])


def test_quadratic_lagrange_is_the_papers_and_goes_negative():
    w = lagrange(2)(LAM)
    ref = np.stack([2 * LAM**2 - 3 * LAM + 1, -4 * LAM**2 + 4 * LAM, 2 * LAM**2 - LAM], axis=1)
    assert np.abs(w - ref).max() < 1e-14
    assert w.min() < -0.1  # the negative lobes are real, and allowed
    assert not lagrange(2).nonnegative
    assert np.allclose(lagrange(2)(lagrange(2).nodes), np.eye(3), atol=1e-15)


@pytest.mark.parametrize("d", [1, 2, 3, 5])
def test_bezier_matches_closed_form_bernstein(d):
    j = np.arange(d + 1)
    ref = np.array([comb(d, int(k)) for k in j]) * LAM[:, None] ** j * (1 - LAM[:, None]) ** (d - j)
    assert np.abs(bezier(d)(LAM) - ref).max() < 1e-14
    assert np.allclose(bezier(d).nodes, j / d)


@pytest.mark.parametrize("basis", [b for b in ALL if b.family == "bspline"], ids=repr)
def test_bspline_matches_scipy_design_matrix(basis):
    t, d = basis.knots, basis.degree
    lam = LAM[(LAM >= 0) & (LAM < 1)]  # scipy's right-open spans; λ = 1 is checked above
    ref = BSpline.design_matrix(lam, t, d, extrapolate=False).toarray()
    assert np.abs(basis(lam) - ref).max() < 1e-13


@pytest.mark.parametrize("basis", [b for b in ALL if b.family == "bspline"], ids=repr)
def test_local_support_and_greville_linear_precision(basis):
    t, d = basis.knots, basis.degree
    w = basis(LAM)
    for j in range(len(basis)):
        outside = (t[j] > LAM) | (t[j + d + 1] < LAM)
        assert np.all(w[outside, j] == 0.0)
    # Σ_j ξ_j N_j(λ) = λ: the Greville abscissae reproduce linear functions (de Boor)
    assert np.abs(w @ basis.nodes - LAM).max() < 1e-13


def test_clamped_uniform_knots_and_greville():
    t = clamped_uniform_knots(6, 3)
    assert np.allclose(t, [0, 0, 0, 0, 1 / 3, 2 / 3, 1, 1, 1, 1])
    assert np.allclose(greville(t, 3), [0, 1 / 9, 1 / 3, 2 / 3, 8 / 9, 1])
    assert np.allclose(bspline(6, 3).breakpoints, [0, 1 / 3, 2 / 3, 1])


@pytest.mark.parametrize("n", [4, 7, 12, 20])
def test_averaging_knots_satisfy_schoenberg_whitney(n):
    u = np.r_[0.0, np.cumsum(RNG.random(19) ** 3)]
    u /= u[-1]
    b = bspline(degree=3, knots=averaging_knots(u, n, 3))
    a = b(u)
    assert np.linalg.matrix_rank(a) == n
    t = b.knots
    for j in range(n):  # every function has a parameter strictly inside its support
        assert np.any((u >= t[j]) & (u <= t[j + 4]) & (a[:, j] > 0))


def test_bad_input_is_refused():
    with pytest.raises(InputError, match="lie in"):
        bspline(5)(np.array([0.5, 1.2]))
    with pytest.raises(InputError, match="NaN"):
        linear()(np.array([np.nan]))
    with pytest.raises(InputError, match="non-decreasing"):
        bspline(degree=2, knots=[0, 0, 0, 0.6, 0.4, 1, 1, 1])
    with pytest.raises(InputError, match="repeated"):
        bspline(degree=2, knots=[0, 0, 0, 0.5, 0.5, 0.5, 0.5, 1, 1, 1])
    with pytest.raises(InputError, match="empty"):
        bspline(degree=1, knots=[0, 1, 1, 1])
    with pytest.raises(InputError, match="degree"):
        bezier(0)
    with pytest.raises(InputError, match="at least 4"):
        bspline(3, 3)
    with pytest.raises(InputError, match="not n"):
        bspline(5, 2, knots=clamped_uniform_knots(6, 2))
    # rounding just outside [0, 1] (a sparse harmonic solve) is clipped, not refused
    assert np.allclose(linear()(np.array([-1e-12, 1 + 1e-12])), np.eye(2))
    assert bases._LAMBDA_SLACK < 1e-6
