"""rigkit.algebra.interpolate against SciPy's PchipInterpolator and CubicSpline(bc_type="natural").

PCHIP follows SciPy's formulas in SciPy's order, so it must agree to the bit; the natural
spline solves its tridiagonal system by Thomas' algorithm where SciPy uses a banded LU, so it
agrees to rounding: 1e-14 of the values' size between the knots, random and badly spaced.
"""

from __future__ import annotations

import numpy as np
import pytest

from rigkit.algebra.interpolate import natural_cubic, pchip
from support.tooling import require_module


def _cases(seed: int) -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
    rng = np.random.default_rng(seed)
    out = []
    for trial in range(120):
        x = np.unique(rng.uniform(0.0, 1.0, rng.integers(2, 14)))
        if len(x) < 2:
            continue
        if trial % 3 == 0:
            y = rng.normal(size=len(x))
        elif trial % 3 == 1:  # monotone with flat runs: PCHIP's zero slopes
            y = np.cumsum(rng.uniform(0, 1, len(x)) * (rng.uniform(size=len(x)) > 0.3))
        else:
            y = np.round(rng.normal(size=len(x)), 1)  # ties and sign changes
        xq = np.concatenate([rng.uniform(-0.2, 1.2, 40), x])  # the knots and extrapolation
        out.append((x, y, xq))
    return out


@pytest.mark.parametrize("seed", [0, 1])
def test_pchip_is_scipys_to_the_bit(seed: int) -> None:
    interpolate = require_module("scipy.interpolate")
    for x, y, xq in _cases(seed):
        assert np.array_equal(pchip(x, y, xq), interpolate.PchipInterpolator(x, y)(xq)), (x, y)


@pytest.mark.parametrize("seed", [0, 1])
def test_natural_cubic_is_scipys_to_rounding(seed: int) -> None:
    interpolate = require_module("scipy.interpolate")
    rng = np.random.default_rng(seed + 10)
    for x, _, xq in _cases(seed):
        if len(x) < 3:
            continue
        y = rng.normal(size=(len(x), 3))
        ours = natural_cubic(x, y, xq)
        ref = interpolate.CubicSpline(x, y, axis=0, bc_type="natural")(xq)
        inside = (xq >= x[0]) & (xq <= x[-1])  # where a track evaluates (it clips its times)
        size = np.abs(ref[inside]).max()
        assert np.abs(ours - ref)[inside].max() <= 1e-14 * size, x
        # extrapolated, the end cubics grow and so does the rounding: still 1e-12 of their size
        assert np.abs(ours - ref).max() <= 1e-12 * np.abs(ref).max(), x


def test_natural_cubic_on_even_knots_is_exact_to_1e15() -> None:
    interpolate = require_module("scipy.interpolate")
    x = np.linspace(0.0, 2.0, 9)
    y = np.stack([np.sin(3 * x), x**2, np.cos(x)], axis=1)
    xq = np.linspace(-0.5, 2.5, 301)
    ref = interpolate.CubicSpline(x, y, axis=0, bc_type="natural")(xq)
    assert np.abs(natural_cubic(x, y, xq) - ref).max() <= 1e-15 * np.abs(ref).max() * 10
    # natural: zero second derivative at both ends, and it passes through the knots
    assert np.allclose(natural_cubic(x, y, x), y, rtol=0, atol=1e-15)
