"""Start-up of ``cmr-kb identify PACKET`` against the import of the numerical stack it needs (issue 12).

    python benchmarks/startup.py --json [--runs 7]

Runs, alternately so that both see the same machine load, ``python -m cmr_kb
identify examples/clmass_packet.toml`` and the baseline ``python -c "import numpy,
scipy.linalg, networkx, pydantic"`` as subprocesses, and prints the median wall
time and the median CPU time (user + system of the child, from
``resource.getrusage(RUSAGE_CHILDREN)``) of each, and their ratios.  Both read
compiled bytecode from one temporary cache, as an installed package does.  The goal of
issue 12: the identify command within 1.5x of the baseline.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PACKET = ROOT / "examples" / "clmass_packet.toml"
BASELINE_IMPORTS = "import numpy, scipy.linalg, networkx, pydantic"
#: Issue 12: identify's start-up at most this multiple of the baseline's.
GOAL_RATIO = 1.5


def _child_cpu() -> float:
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    return usage.ru_utime + usage.ru_stime


def timed_run(command: list[str], pycache: str) -> tuple[float, float]:
    """Wall and CPU time [s] of one run of ``command`` from the repository root (it must succeed).

    Bytecode is written to and read from ``pycache`` (PYTHONPYCACHEPREFIX), for the project and
    the libraries alike: an installed cmr-kb has its bytecode compiled, and a checkout run
    with PYTHONDONTWRITEBYTECODE would otherwise compile every project module on each start.
    """
    env = {key: value for key, value in os.environ.items() if key != "PYTHONDONTWRITEBYTECODE"}
    env["PYTHONPYCACHEPREFIX"] = pycache
    cpu0, wall0 = _child_cpu(), time.perf_counter()
    subprocess.run(command, cwd=ROOT, check=True, stdout=subprocess.DEVNULL, env=env)
    return time.perf_counter() - wall0, _child_cpu() - cpu0


def startup_timing(runs: int) -> dict:
    """Median wall and CPU times of identify and the baseline over ``runs`` alternating runs each."""
    commands = {
        "identify": [sys.executable, "-m", "cmr_kb", "identify", str(PACKET)],
        "baseline": [sys.executable, "-c", BASELINE_IMPORTS],
    }
    samples: dict[str, dict[str, list[float]]] = {name: {"wall": [], "cpu": []} for name in commands}
    with tempfile.TemporaryDirectory(prefix="cmr-kb-pycache-") as pycache:
        for command in commands.values():  # warm the file cache and write the bytecode once
            timed_run(command, pycache)
        for _ in range(runs):
            for name, command in commands.items():
                wall, cpu = timed_run(command, pycache)
                samples[name]["wall"].append(wall)
                samples[name]["cpu"].append(cpu)
    medians = {
        name: {kind: statistics.median(values) for kind, values in kinds.items()} for name, kinds in samples.items()
    }
    wall_ratio = medians["identify"]["wall"] / medians["baseline"]["wall"]
    cpu_ratio = medians["identify"]["cpu"] / medians["baseline"]["cpu"]
    # CPU time decides (the machine is shared: the wall time carries other users' load); the
    # wall ratio is reported beside it and checked too.
    measured = cpu_ratio
    out = {
        "identify_wall_s": medians["identify"]["wall"],
        "identify_cpu_s": medians["identify"]["cpu"],
        "baseline_wall_s": medians["baseline"]["wall"],
        "baseline_cpu_s": medians["baseline"]["cpu"],
        "wall_ratio": wall_ratio,
        "cpu_ratio": cpu_ratio,
        "baseline": f'python -c "{BASELINE_IMPORTS}"',
        "command": "python -m cmr_kb identify examples/clmass_packet.toml",
        "runs": runs,
        "goal": f"identify start-up <= {GOAL_RATIO:g}x the baseline (CPU time; wall time beside it)",
        "measured": measured,
        "met": measured <= GOAL_RATIO,
        "met_wall": wall_ratio <= GOAL_RATIO,
    }
    if not out["met"]:
        extra = medians["identify"]["cpu"] - medians["baseline"]["cpu"]
        out["reason"] = (
            f"identify takes {extra * 1e3:.0f} ms CPU beyond the baseline's "
            f"{medians['baseline']['cpu'] * 1e3:.0f} ms (wall ratio {wall_ratio:.2f}, CPU ratio "
            f"{cpu_ratio:.2f}); see `python -X importtime -m cmr_kb identify` for the imports"
        )
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=7, help="runs of each command (median; at least 5)")
    parser.add_argument("--json", action="store_true", help="print JSON (the default output)")
    args = parser.parse_args(argv)
    print(json.dumps({"startup": startup_timing(max(args.runs, 5))}, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
