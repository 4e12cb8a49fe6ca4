"""Spline-path basis functions W_j(λ) on the parameter interval λ ∈ [0, 1].

A spline path of key motors R_0 … R_{n-1} is S(λ) = exp(Σ_j W_j(λ) log R_j)
(López Belón 2013, §III, eq. 1). This module holds the weights W_j: a
:class:`Basis` is a small immutable object, callable on an array of λ and
returning the ``(..., n)`` weight matrix, with the parameter where each key sits
(:attr:`Basis.nodes`) and the points where the functions stop being analytic
(:attr:`Basis.breakpoints`), which the deformer's fast path and the fit use.

Families (the paper's Figs. 2–4):

* :func:`bspline` — N_{j,d}(λ) on a knot vector t_0 ≤ … ≤ t_{n+d} by the Cox–de Boor
  recursion N_{j,0} = [t_j ≤ λ < t_{j+1}],
  N_{j,d} = (λ−t_j)/(t_{j+d}−t_j) N_{j,d−1} + (t_{j+d+1}−λ)/(t_{j+d+1}−t_{j+1}) N_{j+1,d−1};
  non-negative, supported on [t_j, t_{j+d+1}], a partition of unity on
  [t_d, t_n] (de Boor, *A Practical Guide to Splines*, ch. IX; Piegl & Tiller,
  *The NURBS Book*, A2.2). Clamped uniform knots by default.
* :func:`linear` — (1−λ, λ), the degree-1 single-span B-spline.
* :func:`bezier` — Bernstein polynomials B_{j,d}(λ) = C(d,j) λ^j (1−λ)^{d−j}, the
  single-span clamped B-spline of degree d (evaluated by the same recursion).
* :func:`lagrange` — Lagrange polynomials on equispaced nodes ξ_j = j/d,
  W_j(λ) = Π_{m≠j} (λ−ξ_m)/(ξ_j−ξ_m); degree 2 gives the paper's quadratic weights
  (2λ²−3λ+1, −4λ²+4λ, 2λ²−λ), which go negative between the nodes.

All of them sum to one for every λ (up to rounding), and all but B-splines on
unclamped knots give W(0) = e_0 and W(1) = e_{n−1} (:attr:`Basis.interpolates_ends`),
which is what makes the first and last handle move rigidly.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from rigkit.errors import InputError

__all__ = [
    "Basis",
    "averaging_knots",
    "bezier",
    "bspline",
    "check_parameters",
    "clamped_uniform_knots",
    "greville",
    "lagrange",
    "linear",
]

# λ this far outside [0, 1] is rounding (harmonic fields from a sparse solve); beyond it is an error.
_LAMBDA_SLACK = 1e-9


@dataclass(frozen=True, eq=False)
class Basis:
    """n weight functions W_j(λ), λ ∈ [0, 1]; call it on an array of λ to get ``(..., n)`` weights.

    Build one with :func:`linear`, :func:`lagrange`, :func:`bezier` or :func:`bspline`.
    ``knots`` (B-splines only) are normalized so the domain [t_d, t_n] is [0, 1].

    Examples
    --------
    >>> b = bspline(4, 2)
    >>> len(b), b([0.0, 1.0]).tolist()
    (4, [[1.0, 0.0, 0.0, 0.0], [0.0, 0.0, 0.0, 1.0]])
    """

    family: str  # "bspline" or "lagrange"
    degree: int
    n: int
    knots: np.ndarray | None = field(default=None, repr=False)
    label: str = ""

    def __call__(self, lam: ArrayLike) -> np.ndarray:
        """The weights W_j(λ) at parameters ``lam`` (…) in [0, 1], shape (…, n)."""
        lam = check_parameters(lam)
        flat = lam.reshape(-1)
        if self.family == "lagrange":
            w = _lagrange_weights(flat, self.degree)
        else:
            w = _bspline_weights(flat, self._knots(), self.degree, self.n)
        return w.reshape((*lam.shape, self.n))

    def _knots(self) -> np.ndarray:
        """The knot vector of a B-spline basis (Lagrange bases have none)."""
        if self.knots is None:
            raise InputError(f"{self!r} has no knot vector")
        return self.knots

    def __len__(self) -> int:
        return self.n

    @property
    def nodes(self) -> np.ndarray:
        """Parameter at which each key "sits".

        Parameter at which key j "sits": the Greville abscissae for B-splines
        (ξ_j = (t_{j+1}+…+t_{j+d})/d, also j/d for Bernstein), the nodes j/d for Lagrange.

        Examples
        --------
        >>> bspline(5, 3).nodes.round(12).tolist()
        [0.0, 0.166666666667, 0.5, 0.833333333333, 1.0]
        """
        if self.family == "lagrange":
            return np.linspace(0.0, 1.0, self.n)
        return greville(self._knots(), self.degree)

    @property
    def breakpoints(self) -> np.ndarray:
        """Sorted distinct λ in [0, 1] (0 and 1 included) between which every W_j is a polynomial.

        Examples
        --------
        >>> bspline(5, 3).breakpoints.tolist()
        [0.0, 0.5, 1.0]
        """
        if self.family == "lagrange":
            return np.array([0.0, 1.0])
        t = self._knots()[self.degree : self.n + 1]
        return np.unique(t)

    @property
    def interpolates_ends(self) -> bool:
        """True when W(0) = e_0 and W(1) = e_{n−1}: λ = 0 / 1 follow the first / last key exactly.

        Examples
        --------
        >>> bspline(4).interpolates_ends, bspline(knots=np.arange(8.0), degree=3).interpolates_ends
        (True, False)
        """
        if self.family == "lagrange":
            return True
        d, t = self.degree, self._knots()
        return bool(np.all(t[: d + 1] == t[0]) and np.all(t[-d - 1 :] == t[-1]))

    @property
    def nonnegative(self) -> bool:
        """True when every W_j ≥ 0 (B-splines; Lagrange of degree ≥ 2 goes negative).

        Examples
        --------
        >>> bezier(3).nonnegative, lagrange(2).nonnegative
        (True, False)
        """
        return self.family == "bspline" or self.degree <= 1

    def __repr__(self) -> str:
        return f"Basis({self.label or self.family}, degree={self.degree}, n={self.n})"


# ----------------------------------------------------------------------------- constructors


def linear() -> Basis:
    """Weights (1−λ, λ): interpolation between two key motors (paper Fig. 2).

    Returns
    -------
    Basis

    Examples
    --------
    >>> linear()([0.25]).tolist()
    [[0.75, 0.25]]
    """
    return Basis("bspline", 1, 2, clamped_uniform_knots(2, 1), "linear")


def lagrange(degree: int = 2) -> Basis:
    """Lagrange polynomials of ``degree`` on the equispaced nodes j/degree (paper Fig. 3 for 2).

    Parameters
    ----------
    degree : int, optional
        ≥ 1 (default 2); degree + 1 keys.

    Returns
    -------
    Basis

    Examples
    --------
    >>> (lagrange(2)([0.5]) + 0.0).tolist()
    [[0.0, 1.0, 0.0]]
    """
    degree = _check_degree(degree)
    return Basis("lagrange", degree, degree + 1, None, f"{_degree_name(degree)} Lagrange")


def bezier(degree: int = 3) -> Basis:
    """Bernstein polynomials of ``degree``: degree + 1 keys, one polynomial span.

    Parameters
    ----------
    degree : int, optional
        ≥ 1 (default 3).

    Returns
    -------
    Basis

    Examples
    --------
    >>> bezier(2)([0.5]).tolist()
    [[0.25, 0.5, 0.25]]
    """
    degree = _check_degree(degree)
    knots = np.r_[np.zeros(degree + 1), np.ones(degree + 1)]
    return Basis("bspline", degree, degree + 1, knots, f"{_degree_name(degree)} Bézier")


def bspline(n: int | None = None, degree: int = 3, knots: ArrayLike | None = None) -> Basis:
    """B-spline basis N_{j,degree}, j = 0..n−1.

    Parameters
    ----------
    n : int, optional
        Number of functions, for clamped uniform knots (:func:`clamped_uniform_knots`).
    degree : int, optional
        ≥ 1 (default 3).
    knots : array_like, optional
        Instead of ``n``: length n + degree + 1, non-decreasing, no knot repeated more than
        degree + 1 times, t_d < t_n; rescaled so that [t_d, t_n] becomes [0, 1].

    Returns
    -------
    Basis

    Examples
    --------
    >>> b = bspline(5, 3)
    >>> b([0.5]).round(12).tolist()
    [[0.0, 0.25, 0.5, 0.25, 0.0]]
    """
    degree = _check_degree(degree)
    if knots is None:
        if n is None:
            raise InputError("bspline: give n (number of key motors) or knots")
        knots = clamped_uniform_knots(n, degree)
    else:
        knots = _check_knots(knots, degree)
        if n is not None and n != knots.size - degree - 1:
            raise InputError(
                f"bspline: {knots.size} knots of degree {degree} give {knots.size - degree - 1} functions, not n={n}"
            )
    n = knots.size - degree - 1
    return Basis("bspline", degree, n, knots, f"{_degree_name(degree)} B-spline")


def _degree_name(degree: int) -> str:
    return {1: "linear", 2: "quadratic", 3: "cubic"}.get(degree, f"degree-{degree}")


# ----------------------------------------------------------------------------- knot vectors


def clamped_uniform_knots(n: int, degree: int) -> np.ndarray:
    """Clamped uniform knot vector on [0, 1] for n functions.

    Clamped uniform knot vector on [0, 1] for n functions: degree + 1 zeros, n − degree − 1
    equispaced interior knots, degree + 1 ones.

    Parameters
    ----------
    n : int
        Number of functions, ≥ degree + 1.
    degree : int
        ≥ 1.

    Returns
    -------
    numpy.ndarray
        (n + degree + 1,) knots.

    Examples
    --------
    >>> clamped_uniform_knots(4, 2).tolist()
    [0.0, 0.0, 0.0, 0.5, 1.0, 1.0, 1.0]
    """
    degree = _check_degree(degree)
    n = int(n)
    if n < degree + 1:
        raise InputError(f"a degree-{degree} B-spline needs at least {degree + 1} key motors, got n={n}")
    interior = np.linspace(0.0, 1.0, n - degree + 1)[1:-1]
    return np.r_[np.zeros(degree + 1), interior, np.ones(degree + 1)]


def greville(knots: ArrayLike, degree: int) -> np.ndarray:
    """Greville abscissae ξ_j = (t_{j+1} + … + t_{j+d}) / d, j = 0..n−1 (de Boor ch. XI).

    Parameters
    ----------
    knots : array_like
        (n + degree + 1,) knot vector.
    degree : int
        ≥ 1.

    Returns
    -------
    numpy.ndarray
        (n,) abscissae.

    Examples
    --------
    >>> greville([0, 0, 0, 0.5, 1, 1, 1], 2).tolist()
    [0.0, 0.25, 0.75, 1.0]
    """
    degree = _check_degree(degree)
    t = np.asarray(knots, dtype=np.float64)
    n = t.size - degree - 1
    c = np.r_[0.0, np.cumsum(t)]
    return (c[degree + 1 : degree + 1 + n] - c[1 : 1 + n]) / degree


def averaging_knots(params: ArrayLike, n: int, degree: int = 3) -> np.ndarray:
    """Clamped knots on [0, 1] adapted to data parameters u_0 ≤ … ≤ u_m (Piegl & Tiller §9.2).

    For n = m + 1 (interpolation) the interior knots are averages of ``degree``
    consecutive parameters (eq. 9.8); for n < m + 1 (approximation) they are placed so
    that every knot span holds at least one parameter (eq. 9.69). Either way the
    Schoenberg–Whitney condition holds and the fitting matrix AᵀA is non-singular.

    Parameters
    ----------
    params : array_like
        (m + 1,) non-decreasing parameters in [0, 1].
    n : int
        Number of functions, degree + 1 ≤ n ≤ m + 1.
    degree : int, optional
        ≥ 1 (default 3).

    Returns
    -------
    numpy.ndarray
        (n + degree + 1,) knots.

    Examples
    --------
    >>> averaging_knots([0.0, 0.1, 0.2, 1.0], 4, 2).round(12).tolist()
    [0.0, 0.0, 0.0, 0.15, 1.0, 1.0, 1.0]
    """
    degree = _check_degree(degree)
    u = np.asarray(params, dtype=np.float64).reshape(-1)
    m1, n = u.size, int(n)
    if n < degree + 1 or n > m1:
        raise InputError(f"averaging_knots: need degree+1={degree + 1} <= n <= {m1} parameters, got n={n}")
    if np.any(np.diff(u) < 0) or not np.all(np.isfinite(u)):
        raise InputError("averaging_knots: parameters must be finite and non-decreasing")
    lo, hi = u[0], u[-1]
    if hi <= lo:
        raise InputError("averaging_knots: parameters span an empty interval")
    u = (u - lo) / (hi - lo)
    k = n - degree - 1  # interior knots
    if n == m1:
        c = np.r_[0.0, np.cumsum(u)]
        interior = (c[1 + degree : 1 + degree + k] - c[1 : 1 + k]) / degree
    else:
        step = m1 / (n - degree)
        j = np.arange(1, k + 1)
        i = np.floor(j * step).astype(int)
        a = j * step - i
        interior = (1 - a) * u[i - 1] + a * u[i]
    return np.r_[np.zeros(degree + 1), interior, np.ones(degree + 1)]


# ----------------------------------------------------------------------------- evaluation


def _lagrange_weights(lam: np.ndarray, degree: int) -> np.ndarray:
    nodes = np.linspace(0.0, 1.0, degree + 1)
    w = np.ones((lam.size, degree + 1))
    for j in range(degree + 1):
        for m in range(degree + 1):
            if m != j:
                w[:, j] *= (lam - nodes[m]) / (nodes[j] - nodes[m])
    return w


def _bspline_weights(lam: np.ndarray, t: np.ndarray, d: int, n: int) -> np.ndarray:
    # The d+1 functions that are non-zero on λ's knot span, by the triangular Cox–de Boor
    # scheme (Piegl & Tiller A2.2) run for all λ at once, then scattered into (N, n).
    span = np.searchsorted(t, lam, side="right") - 1
    last = int(np.nonzero(t[:n] < t[n])[0][-1])  # last non-empty span: λ = 1 lands there
    span = np.where(lam >= t[n], last, np.clip(span, d, last))
    local = np.zeros((lam.size, d + 1))
    local[:, 0] = 1.0
    left = np.zeros((lam.size, d + 1))
    right = np.zeros((lam.size, d + 1))
    for j in range(1, d + 1):
        left[:, j] = lam - t[span + 1 - j]
        right[:, j] = t[span + j] - lam
        saved = np.zeros(lam.size)
        for r in range(j):
            den = right[:, r + 1] + left[:, j - r]
            with np.errstate(divide="ignore", invalid="ignore"):
                tmp = np.where(den != 0.0, local[:, r] / den, 0.0)
            local[:, r] = saved + right[:, r + 1] * tmp
            saved = left[:, j - r] * tmp
        local[:, j] = saved
    out = np.zeros((lam.size, n))
    cols = span[:, None] - d + np.arange(d + 1)
    np.put_along_axis(out, cols, local, axis=1)
    return out


# ----------------------------------------------------------------------------- validation


def _check_degree(degree: Any) -> int:
    if isinstance(degree, bool) or not isinstance(degree, (int, np.integer)) or degree < 1:
        raise InputError(f"basis degree must be an integer >= 1, got {degree!r}")
    return int(degree)


def check_parameters(lam: ArrayLike) -> np.ndarray:
    """Spline parameters λ as float64, checked to lie in [0, 1] and clipped to it.

    Values up to 1e-9 outside the interval are rounding (a harmonic field from a sparse
    solve) and are clipped; anything further out, or not finite, is an error.

    Parameters
    ----------
    lam : array_like
        Parameters of any shape.

    Returns
    -------
    numpy.ndarray
        The same shape, float64, in [0, 1].

    Raises
    ------
    InputError
        For non-numbers, NaN or infinity, or values outside [0, 1].

    Examples
    --------
    >>> check_parameters([0.0, 0.5, 1.0 + 1e-12]).tolist()
    [0.0, 0.5, 1.0]
    """
    try:
        lam = np.asarray(lam, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise InputError(f"lambda must be an array of numbers ({exc})") from None
    if not np.all(np.isfinite(lam)):
        raise InputError("lambda holds NaN or infinite values")
    if lam.size and (lam.min() < -_LAMBDA_SLACK or lam.max() > 1 + _LAMBDA_SLACK):
        raise InputError(f"lambda must lie in [0, 1], got values in [{lam.min():.6g}, {lam.max():.6g}]")
    return np.clip(lam, 0.0, 1.0)


def _check_knots(knots: ArrayLike, degree: int) -> np.ndarray:
    try:
        t = np.asarray(knots, dtype=np.float64).reshape(-1)
    except (TypeError, ValueError) as exc:
        raise InputError(f"knots must be an array of numbers ({exc})") from None
    if t.size < 2 * (degree + 1):
        raise InputError(f"a degree-{degree} knot vector needs at least {2 * degree + 2} knots, got {t.size}")
    if not np.all(np.isfinite(t)):
        raise InputError("knots hold NaN or infinite values")
    if np.any(np.diff(t) < 0):
        raise InputError(f"knots must be non-decreasing, got {t.tolist()}")
    n = t.size - degree - 1
    lo, hi = t[degree], t[n]
    if not hi > lo:
        raise InputError(f"knot domain [t_{degree}, t_{n}] = [{lo}, {hi}] is empty")
    _, counts = np.unique(t, return_counts=True)
    if counts.max() > degree + 1:
        raise InputError(f"a knot is repeated {counts.max()} times; at most degree+1={degree + 1} allowed")
    return (t - lo) / (hi - lo)
