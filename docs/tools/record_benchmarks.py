"""Run the benchmarks as CI runs them and record their JSON for the docs' performance page.

Run from the repository root, with cmr-kb installed (``pip install '.[test]'``):

    python docs/tools/record_benchmarks.py [NAME ...]

Each benchmark runs once, with the arguments ``.ci/run`` gives it, and its JSON is
written to ``docs/benchmarks/NAME.json`` together with the command, the date and
the machine it was measured on (cores, processor, load average, Python and the
numerical libraries' versions). The docs hook (``docs/hooks/benchmarks.py``) renders
these files; nothing in the site build runs a benchmark.
"""

from __future__ import annotations

import datetime as dt
import json
import os
import platform
import subprocess
import sys
from importlib import metadata
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
OUT = ROOT / "docs" / "benchmarks"

#: Name -> the arguments .ci/run passes (the CI-sized runs).
BENCHMARKS = {
    "search": ["benchmarks/search.py", "--branching", "4", "--depth", "5", "--fe-payloads", "12", "--json"],
    "search_real": ["benchmarks/search.py", "--real", "--json"],
    "fe": ["benchmarks/fe.py", "--json"],
    "loop": ["benchmarks/loop.py", "--json"],
    "campaign": ["benchmarks/campaign.py", "--replicates", "1", "--json"],
    "identify": ["benchmarks/identify.py", "--json"],
    "startup": ["benchmarks/startup.py", "--json"],
    "fuzz": ["benchmarks/fuzz.py", "--cases", "300", "--json"],
    "design": ["benchmarks/design.py", "--json"],
    "rules": ["benchmarks/rules.py", "--json"],
    "monitor": [
        "benchmarks/monitor.py",
        "--packets",
        "1000",
        "--repeats",
        "1",
        "--memory-packets",
        "2000,4000",
        "--json",
    ],
    "measure": ["benchmarks/measure.py", "--json"],
}


def _cpu_model() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def machine() -> dict[str, object]:
    """What the figures depend on, as this machine says it."""
    versions = {}
    for dist in ("cmr-kb", "numpy", "scipy", "networkx", "experta", "dask"):
        try:
            versions[dist] = metadata.version(dist)
        except metadata.PackageNotFoundError:
            versions[dist] = None
    return {
        "cores": os.cpu_count(),
        "processor": _cpu_model(),
        "machine": platform.machine(),
        "system": platform.system(),
        "python": platform.python_version(),
        "versions": versions,
    }


def record(name: str) -> Path:
    args = BENCHMARKS[name]
    load_before = os.getloadavg()[0]
    started = dt.datetime.now(dt.timezone.utc)
    proc = subprocess.run([sys.executable, *args], cwd=ROOT, capture_output=True, text=True, check=True)
    out = OUT / f"{name}.json"
    OUT.mkdir(parents=True, exist_ok=True)
    data = {
        "benchmark": name,
        "command": "python " + " ".join(args),
        "measured_on": {
            "date": started.strftime("%Y-%m-%d %H:%M UTC"),
            "load_average_before": round(load_before, 2),
            "load_average_after": round(os.getloadavg()[0], 2),
            **machine(),
        },
        "result": json.loads(proc.stdout),
    }
    out.write_text(json.dumps(data, indent=1) + "\n")
    return out


if __name__ == "__main__":
    for name in sys.argv[1:] or list(BENCHMARKS):
        print(record(name), flush=True)
