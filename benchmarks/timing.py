"""Timing helper shared by the benchmarks (run as scripts, so this folder is on sys.path)."""

from __future__ import annotations

import time
from collections.abc import Callable

import numpy as np


def median_ms(fn: Callable[[], object], repeats: int, worst: bool = False) -> float | tuple[float, float]:
    """Median milliseconds of ``repeats`` calls of ``fn`` after one warm-up call (with ``worst``, also the
    slowest call)."""
    fn()
    samples = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        samples.append(time.perf_counter() - t0)
    median = float(np.median(samples) * 1e3)
    return (median, float(np.max(samples) * 1e3)) if worst else median
