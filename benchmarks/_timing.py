"""Timing helper shared by the benchmark scripts."""

import time


def best_time(fn, repeats: int):
    """The least wall time of ``repeats`` calls of ``fn`` [s], and the last result."""
    times, out = [], None
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    return min(times), out
