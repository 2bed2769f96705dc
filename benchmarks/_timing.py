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


def interleaved_cpu(fns: dict, repeats: int) -> tuple[dict, dict]:
    """Median process CPU time [s] of each of ``fns`` (name -> callable) over ``repeats``
    rounds, the calls of a round one after the other in an order that rotates from round to
    round, so that every variant sees the same drift of a shared machine's load; and each
    variant's last result."""
    names = list(fns)
    times: dict = {name: [] for name in names}
    results: dict = {}
    for r in range(repeats):
        for name in names[r % len(names) :] + names[: r % len(names)]:
            t0 = time.process_time()
            results[name] = fns[name]()
            times[name].append(time.process_time() - t0)
    return {name: statistics.median(t) for name, t in times.items()}, results
