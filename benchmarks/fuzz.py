"""Hostile input for every command: how many mutated inputs end in a traceback, a hang or a leaked warning.

    python benchmarks/fuzz.py --cases 5000 --json

Mutates valid inputs (knowledge files, packets, NPZ/CSV/UFF measurements, plant
files, identified-model files, rule tests, event logs: number swaps to
inf/nan/huge/negative, type swaps, deep nesting, truncation, deleted and
duplicated lines, byte flips, non-UTF-8, NPZ fields of the wrong shape or type),
sets up hostile surroundings (symbolic links planted at every name a command
writes, rule conditions that overflow a double, NPZ headers claiming huge
shapes, monitor periods whose packet times are not finite) and runs each command
in-process; a file changed through a planted link is a defect ("clobbered"). Prints cases, outcomes per command, CPU
seconds, and every defect with its input mutation and traceback.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from tests.fuzzing import campaign, summary  # noqa: E402


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cases", type=int, default=5000)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--limit", type=float, default=30.0, metavar="S", help="a case over this is a hang")
    parser.add_argument("--json", action="store_true", help="print JSON (the default output)")
    args = parser.parse_args(argv)
    t0 = time.process_time()
    outcomes = campaign(args.cases, args.seed, args.limit)
    out = summary(outcomes)
    out["cpu_seconds"] = time.process_time() - t0
    print(json.dumps(out, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
