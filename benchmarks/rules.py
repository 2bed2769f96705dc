"""Packets per second through the monitor, and its false-alarm rate on an unchanged plant.

    python benchmarks/rules.py --json

Feeds --packets noisy packets (10% uniform multiplicative noise, as in Sec. VI)
of one unchanged model through the Monitor: each packet costs the monitoring
criterion h and one run of the experta rules.  Reports packets per second
(the goal is at least 500), the identifications triggered (the done-when
allows 0.5% of packets), and working-memory size at the end.  With --gaussian
the noise is Gaussian with sigma = --noise instead.
"""

from __future__ import annotations

import argparse
import json
import sys
import time

import numpy as np

from cmr_kb.kb import default_knowledge_path, load_knowledge
from cmr_kb.modal import ModalPacket
from cmr_kb.rules import Monitor
from cmr_kb.structures import modal_response, spec_for_frame


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--packets", type=int, default=5000)
    parser.add_argument("--model", default="ClMass")
    parser.add_argument("--noise", type=float, default=0.10)
    parser.add_argument("--gaussian", action="store_true")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--json", action="store_true", help="print JSON (the default output)")
    args = parser.parse_args(argv)
    kb = load_knowledge(default_knowledge_path())
    spec = spec_for_frame(kb, args.model)
    r = modal_response(spec, kb.header.modes)
    base = ModalPacket.from_response(r.omega, r.shapes, spec.sensors_x)
    rng = np.random.default_rng(args.seed)

    def noisy() -> ModalPacket:
        if not args.gaussian:
            return base.with_noise(args.noise, rng)
        omega = base.omega * (1 + args.noise * rng.standard_normal(base.omega.shape))
        shapes = base.shapes * (1 + args.noise * rng.standard_normal(base.shapes.shape))
        return ModalPacket.from_response(np.abs(omega), shapes, base.sensors_x)

    packets = [noisy() for _ in range(args.packets)]
    monitor = Monitor(kb, args.model)
    t0 = time.perf_counter()
    for i, packet in enumerate(packets):
        monitor.process(packet, t=float(i))
    seconds = time.perf_counter() - t0
    print(
        json.dumps(
            {
                "packets": args.packets,
                "model": args.model,
                "noise": args.noise,
                "distribution": "gaussian" if args.gaussian else "uniform",
                "seconds": seconds,
                "packets_per_second": args.packets / seconds,
                "goal_packets_per_second": 500,
                "identifications": monitor.identifications,
                "identification_rate": monitor.identifications / args.packets,
                "allowed_rate": 0.005,
                "working_memory_facts": len(monitor.engine.facts),
            },
            indent=2,
        )
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
