"""Time of one full identification cycle (Corollary 3) on the shipped knowledge file.

    python benchmarks/identify.py --json
    python benchmarks/identify.py --study --trials 3 --fs-factor 8 --json

Default: a measured-looking packet (a ClMass plant meshed 4x finer, with 10%
multiplicative noise on frequencies and shapes, a priori EI 25% high and
rhoA 20% low) goes through model identification, the competing forms at their
own stiffness scale, and parameter identification until form and parameters
settle.  Prints the wall and CPU time of one cycle run and the share of CPU
time spent in the analytic sensitivities.

``--study`` runs the accuracy study of issue 8 instead (every shipped family
through the measurement path: simulate, FRF, modal extraction; sensor noise;
a priori EI and rhoA within +-30%) and prints the shares of the goals met.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
sys.path.insert(0, str(Path(__file__).resolve().parent))

from _timing import best_time  # noqa: E402

from cmr_kb.identify import identify_cycle  # noqa: E402
from cmr_kb.kb import default_knowledge_path, load_knowledge  # noqa: E402
from cmr_kb.modal import ModalPacket  # noqa: E402
from cmr_kb.structures import modal_response, spec_for_frame  # noqa: E402


def cycle_timing(repeats: int) -> dict:
    kb = load_knowledge(default_knowledge_path())
    r = modal_response(spec_for_frame(kb, "ClMass", {"elements": 80}), 4)
    packet = ModalPacket.from_response(r.omega, r.shapes, r.sensors_x).with_noise(0.10, np.random.default_rng(0))
    prior = {"EI": 7.875 * 1.25, "rhoA": 0.405 * 0.8}
    cpu0 = time.process_time()
    wall, result = best_time(lambda: identify_cycle(kb, packet, prior=prior), repeats)
    cpu = (time.process_time() - cpu0) / repeats
    return {
        "frame": "ClMass",
        "model": result.model,
        "cycles": len(result.cycles),
        "J": result.J,
        "wall_seconds": wall,
        "cpu_seconds": cpu,
        "cycle_cpu_seconds": result.seconds,
        "sensitivity_cpu_seconds": result.sensitivity_seconds,
        "sensitivity_share": result.sensitivity_seconds / result.seconds if result.seconds else None,
        "repeats": repeats,
    }


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--study", action="store_true", help="run the accuracy study instead")
    parser.add_argument("--trials", type=int, default=1, help="study: trials per family")
    parser.add_argument("--noise", type=float, default=0.10, help="study: sensor noise (fraction of RMS)")
    parser.add_argument(
        "--fs-factor",
        type=float,
        default=None,
        help="study: sample rate / 4th elastic frequency (default simulate's 2.56)",
    )
    parser.add_argument("--families", nargs="*", default=None, help="study: frames (default all)")
    parser.add_argument("--json", action="store_true", help="print JSON (the default output)")
    args = parser.parse_args(argv)
    if args.study:
        from cmr_kb.campaign.accuracy import accuracy_study, summarize_accuracy, trial_dict

        kb = load_knowledge(default_knowledge_path())
        t0 = time.perf_counter()
        trials = accuracy_study(kb, args.families, args.trials, args.noise, fs_factor=args.fs_factor)
        out = {
            "summary": summarize_accuracy(trials),
            "noise": args.noise,
            "fs_factor": args.fs_factor or 2.56,
            "wall_seconds": time.perf_counter() - t0,
            "trials": [trial_dict(t) for t in trials],
        }
    else:
        out = cycle_timing(args.repeats)
    print(json.dumps(out, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
