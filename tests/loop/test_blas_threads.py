"""A stable run gives the same ``run --json`` with one and with two BLAS threads.

A BLAS library reads its thread count once, when it loads, and so does the project
(cmr_kb.threads): each count runs in its own process, started with
OPENBLAS_NUM_THREADS set and the other thread variables unset.  The run is a shipped-style
scenario of three forms in 4.5 s, one with a rigid-body mode (the unlocked joint of PinFree,
whose rigid-body part of the carried-over state the stiffness does not fix), on which CMR's
loop is stable throughout, and the diverging scenario of tests/loop/diverging.toml, whose divergence must
come at the same sample.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from cmr_kb.threads import THREAD_VARIABLES
from tests.loop.conftest import DIVERGING

ROOT = Path(__file__).resolve().parents[2]

SCENARIO = """
name = "threads"
description = "MIMO disp-vel: ClFree -> ClMass -> PinFree, plant EI +8%"
knowledge = "beams.toml"
duration = 4.5
damping_ratio = 0.005
methods = ["cmr", "est"]
seed = 5

[[configuration]]
t = 0.0
frame = "ClFree"
overrides = { EI = 8.505 }

[[configuration]]
t = 1.5
frame = "ClMass"
overrides = { EI = 8.505 }

[[configuration]]
t = 3.0
frame = "PinFree"
overrides = { EI = 8.505 }

[controller]
sensing = "disp-vel"
pairs = 2
# Little authority, so that no method's run diverges (at r = auto EST and Fixed lose PinFree).
r = 1.0
design = "continuous"
initial_model = "ClFree"
rate_hz = 500.0
delay = true
latency_s = 0.25

[packets]
period_s = 0.25
noise = 0.10

[disturbance]
impulse = [{ t = 0.05, x = 0.7, amplitude = 0.01 }, { t = 1.5, x = 0.7, amplitude = 0.01 },
           { t = 3.0, x = 0.7, amplitude = 0.01 }]
random_force = [{ x = 0.7, std = 0.002 }]

[sensor_noise]
std = 1e-5
"""

#: In the child: ``cmr-kb run --json`` of each scenario, and the BLAS thread counts it ran with.
CHILD = """
import contextlib, io, json, sys
import threadpoolctl
from cmr_kb.cli import main

docs = {}
for name, path in zip(("stable", "diverging"), sys.argv[1:]):
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        # Exit status 1: a loop diverged (the diverging scenario).
        assert main(["run", path, "--json"]) == (1 if name == "diverging" else 0)
    docs[name] = json.loads(out.getvalue())
docs["threads"] = sorted({p["num_threads"] for p in threadpoolctl.threadpool_info() if p["user_api"] == "blas"})
print(json.dumps(docs))
"""

#: Compared exactly: what the loop decided and found, and the times it acted at.
EXACT = ("t", "true_form", "identified_form", "stable", "reached", "diverged_at_s", "swap_delay_s")


def _run(threads: int, *paths: Path) -> dict:
    env = {k: v for k, v in os.environ.items() if k not in THREAD_VARIABLES}
    env["OPENBLAS_NUM_THREADS"] = str(threads)
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT), env.get("PYTHONPATH", "")]).rstrip(os.pathsep)
    done = subprocess.run(
        [sys.executable, "-c", CHILD, *map(str, paths)], cwd=ROOT, env=env, capture_output=True, text=True, timeout=600
    )
    assert done.returncode == 0, done.stderr
    return json.loads(done.stdout)


def _compare(a, b, path: str, problems: list[str], cost: bool = False) -> None:
    key = path.rsplit("/", 1)[-1]
    if isinstance(a, dict):
        assert set(a) == set(b), path
        # The verdict's design-cost entry holds the same cost_increase_pct values and their margins.
        cost = cost or a.get("metric") == "design_cost"
        for k in a:
            _compare(a[k], b[k], f"{path}/{k}", problems, cost)
    elif key == "closed_loop_poles":
        assert len(a) == len(b), path
        for (ra, ia), (rb, ib) in zip(a, b):
            # A pole to 1e-6 of its own size: its real part is small beside |s|.
            if abs(complex(ra, ia) - complex(rb, ib)) > 1e-6 * abs(complex(ra, ia)):
                problems.append(f"{path}: {ra}+{ia}j and {rb}+{ib}j")
    elif isinstance(a, list):
        assert len(a) == len(b), path
        for i, (x, y) in enumerate(zip(a, b)):
            _compare(x, y, f"{path}/{i}", problems, cost)
    elif key in EXACT or not isinstance(a, float) or not isinstance(b, float):
        if a != b:
            problems.append(f"{path}: {a!r} and {b!r}")
    else:
        # cost_increase_pct = 100 (J / J* - 1) is a small difference of nearly equal costs: its
        # error is 100x the costs' relative one, so it is held to 1e-6 % absolutely (the costs to
        # 1e-8); every other number to 1e-6 of itself.
        tolerance = 1e-6 * max(abs(a), abs(b)) + (1e-6 if cost or key == "cost_increase_pct" else 0.0)
        if abs(a - b) > tolerance:
            problems.append(f"{path}: {a!r} and {b!r}")


@pytest.mark.skipif((os.cpu_count() or 1) < 2, reason="two BLAS threads need two cores")
def test_one_and_two_blas_threads_give_the_same_results(tmp_path):
    scenario = tmp_path / "threads.toml"
    scenario.write_text(SCENARIO, encoding="utf-8")
    one = _run(1, scenario, DIVERGING)
    two = _run(2, scenario, DIVERGING)
    assert one.pop("threads") == [1] and two.pop("threads") == [2]
    # CMR finds every form and its loop is stable throughout (the premise); EST's cantilever
    # gain need not hold PinFree's rigid-body mode (it does not, at r = 1), but no run diverges.
    changes = one["stable"]["methods"]["cmr"]["changes"]
    assert [c["identified_form"] for c in changes] == ["ClFree", "ClMass", "PinFree"]
    assert all(c["stable"] for c in changes)
    assert all(
        c["reached"] and c["diverged_at_s"] is None for m in one["stable"]["methods"].values() for c in m["changes"]
    )
    # The diverging run diverges, at the same sample with either count (EXACT).
    assert all(c["diverged_at_s"] is not None for c in one["diverging"]["methods"]["fixed"]["changes"][1:])
    problems: list[str] = []
    _compare(one, two, "", problems)
    assert not problems, "\n".join(problems)
