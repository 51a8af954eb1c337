"""Timing shared by the benchmarks: medians, because the machine is noisy."""

from __future__ import annotations

import time
from collections.abc import Callable

import numpy as np


def median_seconds(fn: Callable[[], object], repeats: int, inner: int = 1, warm_up: bool = False) -> float:
    """Median over ``repeats`` of the mean time of ``inner`` back-to-back calls of ``fn``.

    ``warm_up`` calls ``fn`` once first, untimed, so imports and caches are not in the first sample.
    """
    if warm_up:
        fn()
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        for _ in range(inner):
            fn()
        times.append((time.perf_counter() - t0) / inner)
    return float(np.median(times))
