"""Timing helpers shared by the benchmarks."""

from __future__ import annotations

import gc
import time
from collections.abc import Callable
from typing import Any


def best_time(fn: Callable[[], Any], *, repeat: int = 5, min_time: float = 0.0) -> float:
    """Best wall-clock time of ``fn()`` over ``repeat`` runs (the least noisy estimate)."""
    best = float("inf")
    gc.collect()
    runs = 0
    start = time.perf_counter()
    while runs < repeat or time.perf_counter() - start < min_time:
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
        runs += 1
    return best


def best_interleaved(ours: Callable[[], Any], reference: Callable[[], Any], rounds: int) -> tuple[float, float]:
    """Best times of two functions timed in alternation: (ours, reference).

    Alternating the two means that load from other processes on the machine hits both alike.
    """
    t_ours = t_ref = float("inf")
    for _ in range(rounds):
        t_ours = min(t_ours, best_time(ours, repeat=1))
        t_ref = min(t_ref, best_time(reference, repeat=1))
    return t_ours, t_ref


def record(
    name: str,
    value: float,
    unit: str,
    *,
    reference: str | None = None,
    reference_value: float | None = None,
    goal: float | None = None,
    **extra: Any,
) -> dict:
    """One benchmark result; ``ratio`` = value / reference_value when a reference was timed."""
    ratio = None if not reference_value else value / reference_value
    rec = {"name": name, "value": value, "unit": unit, "reference": reference, "ratio": ratio, "goal": goal}
    rec.update(extra)
    return rec
