"""Piecewise cubic interpolation: the natural cubic spline and PCHIP, in numpy.

The rig's cubic tracks and the binding's monotone map of the harmonic field need one
each. They are SciPy's ``CubicSpline(bc_type="natural")`` and ``PchipInterpolator``, written
here because importing ``scipy.interpolate`` (which imports scipy.spatial, scipy.optimize
and scipy.special) took about a third of a second of every start-up, more than the rest of
the first frame. The formulas are SciPy's, in its order of operations:

- both are cubic Hermite splines: the slopes at the knots, then on each interval
  ``y_i + d_i s + c1 s² + c0 s³`` (``s = x - x_i``; SciPy's ``PPoly`` coefficients and its
  sum of powers), extrapolated from the end intervals;
- PCHIP's slopes are the weighted harmonic mean of the neighbouring secants (zero where the
  data turns or is flat) and Moler's shape-preserving one-sided estimate at the ends: the
  result is SciPy's to the last bit;
- the natural spline's slopes solve the tridiagonal system with zero second derivatives at
  both ends; it is strictly diagonally dominant, so the Thomas algorithm (no pivoting) is
  stable, and the result agrees with SciPy's banded LU to rounding (1e-14 of the values'
  size between the knots, even on badly spaced ones).

Examples
--------
>>> import numpy as np
>>> x = np.array([0.0, 1.0, 2.0, 3.0])
>>> y = np.array([0.0, 1.0, 1.0, 2.0])
>>> pchip(x, y, np.array([0.5, 1.5, 3.0])).round(4).tolist()
[0.6875, 1.0, 2.0]
>>> natural_cubic(x, y, np.array([1.0, 1.5])).round(4).tolist()
[1.0, 1.0]
"""

from __future__ import annotations

import numpy as np

__all__ = ["hermite", "natural_cubic", "natural_slopes", "pchip", "pchip_slopes"]


def hermite(x: np.ndarray, y: np.ndarray, slopes: np.ndarray, xq: np.ndarray) -> np.ndarray:
    """The cubic Hermite spline through ``(x, y)`` with ``slopes`` at the knots, at ``xq``.

    Parameters
    ----------
    x : numpy.ndarray
        (N,) strictly increasing knots, N ≥ 2.
    y, slopes : numpy.ndarray
        (N, ...) values and derivatives at the knots.
    xq : numpy.ndarray
        (M,) where to evaluate; outside ``[x[0], x[-1]]`` the end polynomials extrapolate.

    Returns
    -------
    numpy.ndarray
        (M, ...) values.

    Examples
    --------
    >>> import numpy as np
    >>> hermite(np.array([0.0, 1.0]), np.array([0.0, 1.0]), np.array([1.0, 1.0]), np.array([0.25, 2.0])).tolist()
    [0.25, 2.0]
    """
    dx = np.diff(x).reshape((-1,) + (1,) * (y.ndim - 1))
    secant = np.diff(y, axis=0) / dx
    t = (slopes[:-1] + slopes[1:] - 2 * secant) / dx
    c0, c1, c2, c3 = t / dx, (secant - slopes[:-1]) / dx - t, slopes[:-1], y[:-1]
    i = np.clip(np.searchsorted(x, xq, side="right") - 1, 0, len(x) - 2)
    s = (xq - x[i]).reshape((-1,) + (1,) * (y.ndim - 1))
    # SciPy's PPoly sums the powers from the constant term up: the same order, the same bits
    z = s
    out = c3[i] + c2[i] * z
    z = z * s
    out = out + c1[i] * z
    z = z * s
    return out + c0[i] * z


def pchip_slopes(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """PCHIP's knot slopes (Fritsch–Butland's harmonic mean, Moler's end estimates).

    Parameters
    ----------
    x : numpy.ndarray
        (N,) strictly increasing knots, N ≥ 2.
    y : numpy.ndarray
        (N,) values.

    Returns
    -------
    numpy.ndarray
        (N,) slopes: zero where the data turns or is flat, so the spline never overshoots.

    Examples
    --------
    >>> import numpy as np
    >>> pchip_slopes(np.array([0.0, 1.0, 2.0]), np.array([0.0, 1.0, 0.0])).tolist()
    [2.0, 0.0, -2.0]
    """
    h = np.diff(x)
    m = np.diff(y) / h
    if len(x) == 2:
        return np.array([m[0], m[0]])
    sm = np.sign(m)
    flat_or_turning = (sm[1:] != sm[:-1]) | (m[1:] == 0) | (m[:-1] == 0)
    w1 = 2 * h[1:] + h[:-1]
    w2 = h[1:] + 2 * h[:-1]
    with np.errstate(divide="ignore", invalid="ignore"):  # the masked entries divide by zero
        whmean = (w1 / m[:-1] + w2 / m[1:]) / (w1 + w2)
    d = np.zeros_like(y)
    d[1:-1][~flat_or_turning] = 1.0 / whmean[~flat_or_turning]
    d[0] = _end_slope(h[0], h[1], m[0], m[1])
    d[-1] = _end_slope(h[-1], h[-2], m[-1], m[-2])
    return d


def _end_slope(h0: float, h1: float, m0: float, m1: float) -> float:
    """The one-sided three-point slope at an end, kept to the data's shape."""
    d = ((2 * h0 + h1) * m0 - h0 * m1) / (h0 + h1)
    if np.sign(d) != np.sign(m0):
        return 0.0
    if np.sign(m0) != np.sign(m1) and abs(d) > 3.0 * abs(m0):
        return 3.0 * m0
    return float(d)


def natural_slopes(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """The natural cubic spline's knot slopes (zero second derivative at both ends).

    Parameters
    ----------
    x : numpy.ndarray
        (N,) strictly increasing knots, N ≥ 2.
    y : numpy.ndarray
        (N, ...) values.

    Returns
    -------
    numpy.ndarray
        (N, ...) slopes.

    Examples
    --------
    >>> import numpy as np
    >>> natural_slopes(np.array([0.0, 1.0, 2.0]), np.array([0.0, 1.0, 2.0])).tolist()
    [1.0, 1.0, 1.0]
    """
    n = len(x)
    dx = np.diff(x)
    dxr = dx.reshape((-1,) + (1,) * (y.ndim - 1))
    secant = np.diff(y, axis=0) / dxr
    # the rows of SciPy's banded system: lower, diagonal, upper and the right-hand side
    lower = np.zeros(n)
    diag = np.empty(n)
    upper = np.zeros(n)
    b = np.empty_like(y, dtype=np.float64)
    diag[1:-1] = 2 * (dx[:-1] + dx[1:])
    upper[1:-1] = dx[:-1]
    lower[1:-1] = dx[1:]
    b[1:-1] = 3 * (dxr[1:] * secant[:-1] + dxr[:-1] * secant[1:])
    diag[0], upper[0], b[0] = 2 * dx[0], dx[0], 3 * (y[1] - y[0])
    diag[-1], lower[-1], b[-1] = 2 * dx[-1], dx[-1], 3 * (y[-1] - y[-2])
    # Thomas algorithm: the system is strictly diagonally dominant, so no pivoting is needed
    c = np.empty(n)
    d = np.empty_like(b)
    c[0], d[0] = upper[0] / diag[0], b[0] / diag[0]
    for i in range(1, n):
        denom = diag[i] - lower[i] * c[i - 1]
        c[i] = upper[i] / denom
        d[i] = (b[i] - lower[i] * d[i - 1]) / denom
    s = np.empty_like(b)
    s[-1] = d[-1]
    for i in range(n - 2, -1, -1):
        s[i] = d[i] - c[i] * s[i + 1]
    return s


def pchip(x: np.ndarray, y: np.ndarray, xq: np.ndarray) -> np.ndarray:
    """SciPy's ``PchipInterpolator(x, y)(xq)``: monotone where the data is.

    Parameters
    ----------
    x : numpy.ndarray
        (N,) strictly increasing knots, N ≥ 2.
    y : numpy.ndarray
        (N,) values.
    xq : numpy.ndarray
        (M,) where to evaluate (extrapolated outside the knots).

    Returns
    -------
    numpy.ndarray
        (M,) values.

    Examples
    --------
    >>> import numpy as np
    >>> pchip(np.array([0.0, 1.0, 2.0]), np.array([0.0, 1.0, 1.0]), np.array([1.5])).tolist()
    [1.0]
    """
    x, y = np.asarray(x, dtype=np.float64), np.asarray(y, dtype=np.float64)
    return hermite(x, y, pchip_slopes(x, y), np.asarray(xq, dtype=np.float64))


def natural_cubic(x: np.ndarray, y: np.ndarray, xq: np.ndarray) -> np.ndarray:
    """SciPy's ``CubicSpline(x, y, bc_type="natural")(xq)`` along the first axis of ``y``.

    Parameters
    ----------
    x : numpy.ndarray
        (N,) strictly increasing knots, N ≥ 2.
    y : numpy.ndarray
        (N, ...) values.
    xq : numpy.ndarray
        (M,) where to evaluate (extrapolated outside the knots).

    Returns
    -------
    numpy.ndarray
        (M, ...) values.

    Examples
    --------
    >>> import numpy as np
    >>> natural_cubic(np.array([0.0, 1.0, 2.0]), np.array([[0.0], [1.0], [0.0]]), np.array([0.5])).tolist()
    [[0.6875]]
    """
    x, y = np.asarray(x, dtype=np.float64), np.asarray(y, dtype=np.float64)
    return hermite(x, y, natural_slopes(x, y), np.asarray(xq, dtype=np.float64))
