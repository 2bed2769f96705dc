"""Wall time of FRF estimation and modal extraction: 3 sensors, 60 s at 1 kHz.

    python benchmarks/measure.py --json

Simulates a random-excitation test of the shipped cantilever with tip mass
(3 acceleration sensors, 10% noise), then times H1 estimation (Welch, 8
averages) and modal extraction separately, best of --repeats.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from dataclasses import replace

from _timing import best_time

from cmr_kb.kb import default_knowledge_path, load_knowledge
from cmr_kb.measure import estimate_frf, extract_modes, simulate_test


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--fs", type=float, default=1000.0)
    parser.add_argument("--duration", type=float, default=60.0)
    parser.add_argument("--sensors", type=int, default=3)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--json", action="store_true", help="print JSON (the default output)")
    args = parser.parse_args(argv)
    kb = load_knowledge(default_knowledge_path())
    t0 = time.perf_counter()
    data = simulate_test(kb, "ClMass", duration=args.duration, fs=args.fs, noise=0.10, seed=1)
    simulate_s = time.perf_counter() - t0
    keep = slice(len(data.sensors_x) - args.sensors, None)
    data = replace(data, responses=data.responses[keep], sensors_x=data.sensors_x[keep])
    frf_s, frf = best_time(lambda: estimate_frf(data, nperseg=len(data.force) * 2 // 9), args.repeats)
    modal_s, extraction = best_time(lambda: extract_modes(frf, fmax=200.0), args.repeats)
    print(json.dumps({
        "sensors": len(data.sensors_x), "fs": args.fs, "duration_s": args.duration,
        "samples": len(data.force), "simulate_seconds": simulate_s,
        "frf_seconds": frf_s, "frf_lines": len(frf.f),
        "modal_seconds": modal_s, "modes_found": len(extraction.modes),
        "frequencies_hz": [m.frequency_hz for m in extraction.modes],
    }, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
