"""Wall time of FRF estimation and modal extraction: 3 sensors, 60 s at 1 kHz.

    python benchmarks/measure.py --json

Simulates a random-excitation test of the shipped cantilever with tip mass
(3 acceleration sensors, 10% noise), then times H1 estimation (Welch, 8
averages) and modal extraction separately, best of --repeats.

FRF estimation is timed three ways in one run (``frf_speedup``):
``csd_per_channel``, the estimator as before issue 12 (one scipy.signal.csd and
one welch call per sensor, kept here as the baseline) at the segment length
8 averages give, 2/9 of the record (13333 = 67 x 199 at 60,000 samples);
``stft_same_nperseg``, cmr_kb's one short-time FFT of all channels at that same
length (the result within 1e-9 relative of the baseline, reported); and
``stft_fast_nperseg``, at the length rounded down to prime factors 2, 3, 5
(:func:`cmr_kb.measure.fast_segment_length`, what the defaults now choose).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from dataclasses import replace

import numpy as np
import scipy.signal
from _timing import best_time

from cmr_kb.kb import default_knowledge_path, load_knowledge
from cmr_kb.measure import estimate_frf, extract_modes, fast_segment_length, simulate_test


def csd_per_channel_h1(data, nperseg):
    """H1 and coherence as estimated before issue 12: a csd and a welch call per sensor."""
    kw = dict(fs=data.fs, window="hann", nperseg=nperseg)
    _, S_ff = scipy.signal.welch(data.force, **kw)
    H, coh = [], []
    for y in data.responses:
        _, S_fy = scipy.signal.csd(data.force, y, **kw)
        _, S_yy = scipy.signal.welch(y, **kw)
        H.append(S_fy / S_ff)
        coh.append(np.abs(S_fy) ** 2 / (S_ff * S_yy))
    return np.array(H), np.array(coh)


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
    nperseg = len(data.force) * 2 // 9
    fast = fast_segment_length(nperseg)
    old_s, (H_old, _) = best_time(lambda: csd_per_channel_h1(data, nperseg), args.repeats)
    same_s, same = best_time(lambda: estimate_frf(data, nperseg=nperseg), args.repeats)
    frf_s, frf = best_time(lambda: estimate_frf(data, nperseg=fast), args.repeats)
    modal_s, extraction = best_time(lambda: extract_modes(frf, fmax=200.0), args.repeats)
    print(
        json.dumps(
            {
                "sensors": len(data.sensors_x),
                "fs": args.fs,
                "duration_s": args.duration,
                "samples": len(data.force),
                "simulate_seconds": simulate_s,
                "frf_seconds": frf_s,
                "frf_lines": len(frf.f),
                "frf": {
                    "nperseg": nperseg,
                    "fast_nperseg": fast,
                    "csd_per_channel_s": old_s,
                    "stft_same_nperseg_s": same_s,
                    "stft_fast_nperseg_s": frf_s,
                    "speedup_stft": old_s / same_s,
                    "speedup_fast_length": same_s / frf_s,
                    "speedup": old_s / frf_s,
                    "max_relative_difference_same_nperseg": float(np.max(np.abs(same.H - H_old) / np.abs(H_old))),
                },
                "modal_seconds": modal_s,
                "modes_found": len(extraction.modes),
                "frequencies_hz": [m.frequency_hz for m in extraction.modes],
            },
            indent=2,
        )
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
