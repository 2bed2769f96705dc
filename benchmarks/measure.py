"""CPU time of FRF estimation and modal extraction: 3 sensors, 60 s at 1 kHz.

    python benchmarks/measure.py --json

Simulates a random-excitation test of the shipped cantilever with tip mass
(3 acceleration sensors, 10% noise), then times H1 estimation (Welch, 8
averages) and modal extraction, CPU medians of --repeats rounds in which the
variants run interleaved (the order rotating), so that they see the same load.

FRF estimation is timed four ways (``frf``), at the segment length 8 averages give,
2/9 of the record (13333 = 67 x 199 at 60,000 samples), unless said otherwise:
``csd_per_channel``, one scipy.signal.csd and one welch call per sensor;
``broadcast_csd``, the strongest library call: one csd of the force against all
sensors at once (scipy broadcasts the channel axis) and one welch of all channels;
``stft_same_nperseg``, cmr_kb's one short-time FFT of all channels (within 1e-9
relative of the library's H1, reported); and ``stft_fast_nperseg``, at the length
rounded down to prime factors 2, 3, 5 (:func:`cmr_kb.measure.fast_segment_length`,
what the defaults choose).  The goal compares cmr_kb's estimator, as the defaults
run it, with the strongest library call.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from dataclasses import replace

import numpy as np
import scipy.signal
from _timing import interleaved_cpu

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


def broadcast_csd_h1(data, nperseg):
    """H1 and coherence from one csd call over every sensor and one welch call of all channels."""
    kw = dict(fs=data.fs, window="hann", nperseg=nperseg)
    _, S_fy = scipy.signal.csd(data.force[None, :], data.responses, **kw)
    _, S = scipy.signal.welch(np.vstack([data.force[None, :], data.responses]), **kw)
    S_ff, S_yy = S[0], S[1:]
    return S_fy / S_ff, np.abs(S_fy) ** 2 / (S_ff * S_yy)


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
    cpu, out = interleaved_cpu(
        {
            "csd_per_channel": lambda: csd_per_channel_h1(data, nperseg),
            "broadcast_csd": lambda: broadcast_csd_h1(data, nperseg),
            "stft_same_nperseg": lambda: estimate_frf(data, nperseg=nperseg),
            "stft_fast_nperseg": lambda: estimate_frf(data, nperseg=fast),
        },
        args.repeats,
    )
    H_lib = out["broadcast_csd"][0]
    same, frf = out["stft_same_nperseg"], out["stft_fast_nperseg"]
    modal_cpu, modal_out = interleaved_cpu({"modal": lambda: extract_modes(frf, fmax=200.0)}, args.repeats)
    extraction = modal_out["modal"]
    against = cpu["broadcast_csd"] / cpu["stft_fast_nperseg"]
    goal = {
        "goal": "estimate_frf (its default segment length) faster than the strongest library call "
        "(one broadcast scipy.signal.csd and one welch), CPU",
        "measured": round(against, 3),
        "met": against > 1.0,
    }
    if not goal["met"]:
        goal["reason"] = (
            f"{cpu['stft_fast_nperseg'] * 1e3:.1f} ms against {cpu['broadcast_csd'] * 1e3:.1f} ms; at the same "
            f"segment length {cpu['stft_same_nperseg'] * 1e3:.1f} ms"
        )
    print(
        json.dumps(
            {
                "sensors": len(data.sensors_x),
                "fs": args.fs,
                "duration_s": args.duration,
                "samples": len(data.force),
                "repeats": args.repeats,
                "simulate_wall_s": simulate_s,
                "frf_lines": len(frf.f),
                "frf": {
                    "nperseg": nperseg,
                    "fast_nperseg": fast,
                    **{f"{name}_cpu_s": value for name, value in cpu.items()},
                    "speedup_against_per_channel": cpu["csd_per_channel"] / cpu["stft_fast_nperseg"],
                    "speedup_against_broadcast": against,
                    "speedup_same_nperseg_against_broadcast": cpu["broadcast_csd"] / cpu["stft_same_nperseg"],
                    "max_relative_difference_same_nperseg": float(np.max(np.abs(same.H - H_lib) / np.abs(H_lib))),
                    "max_relative_difference_broadcast_per_channel": float(
                        np.max(np.abs(out["csd_per_channel"][0] - H_lib) / np.abs(H_lib))
                    ),
                },
                "modal_cpu_s": modal_cpu["modal"],
                "modes_found": len(extraction.modes),
                "frequencies_hz": [m.frequency_hz for m in extraction.modes],
                "goals": {"frf_against_library": goal},
            },
            indent=2,
        )
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
