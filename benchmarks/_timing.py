"""Timing helper shared by the benchmark scripts."""

import statistics
import time


def best_time(fn, repeats: int):
    """The least wall time of ``repeats`` calls of ``fn`` [s], and the last result."""
    times, out = [], None
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    return min(times), out


def cpu_median(fn, repeats: int):
    """Median process CPU time of ``repeats`` calls [s] (CPU, not wall: the machine is shared),
    and the last result."""
    times, out = [], None
    for _ in range(repeats):
        t0 = time.process_time()
        out = fn()
        times.append(time.process_time() - t0)
    return statistics.median(times), out
