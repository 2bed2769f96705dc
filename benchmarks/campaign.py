"""A campaign of identification trials in one process and on a 2-worker LocalCluster, side by side.

    python benchmarks/campaign.py --json                  # 2,016 trials (the issue-15 figure)
    python benchmarks/campaign.py --replicates 1 --json   # 168 trials, the CI-sized run

The trials: every model of the shipped knowledge file as the true plant, its EI
and rhoA drawn within +-5% of nominal (so each trial solves its own
finite-element model, as a real campaign does), packets with 0-30% noise, and
the identification cycle of Corollary 3 (model search, then parameter
identification, until both settle: CMR's identification; about 0.4 s of CPU
per trial), or with ``--identify model`` the model search alone (about 2 ms:
too little work per trial for a cluster to pay for its start-up).  The same
campaign runs with ``--workers 0`` (this process, no Dask) and on a
LocalCluster of ``--workers`` processes (one thread each), into fresh result
directories; the results must agree trial for trial (the seeds come from the
grid, not the worker).

Prints the trial count, wall and CPU seconds of each run, and the speed-up
(wall in-process / wall on the cluster) twice: with the cluster's start-up in
the cluster's time, as a user of ``cmr-kb campaign`` sees it, and without it
(``--warm``: a third run on a cluster started before the clock; otherwise the
start-up of a cluster timed on its own is taken out; a long campaign amortises it).  The goal
is a speed-up >= 1.8 on 2 workers.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from cmr_kb.campaign.run import local_cluster, read_results, run_campaign  # noqa: E402
from cmr_kb.campaign.spec import parse_campaign  # noqa: E402

SPEC = """\
name = "benchmark"
study = "identification"
seed = 15
replicates = {replicates}
identify = "{identify}"

[grid]
noise = [0.0, 0.05, 0.10, 0.15, 0.20, 0.25, 0.30]
offset = [0.05]
search = ["best-first", "astar"]
"""


def _timed(fn):
    wall0, cpu0 = time.perf_counter(), time.process_time()
    out = fn()
    return out, time.perf_counter() - wall0, time.process_time() - cpu0


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--replicates", type=int, default=12, help="trials per grid point (12: 2,016 trials)")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--identify", choices=("cycle", "model"), default="cycle")
    parser.add_argument(
        "--warm", action="store_true", help="also run on a cluster started before the clock (a third run)"
    )
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    os.environ["PYTHONPATH"] = os.pathsep.join(
        [str(Path(__file__).resolve().parents[1]), os.environ.get("PYTHONPATH", "")]
    )
    loaded = parse_campaign(SPEC.format(replicates=args.replicates, identify=args.identify))
    work = Path(tempfile.mkdtemp(prefix="cmr-kb-campaign-bench-"))
    try:
        alone, alone_wall, alone_cpu = _timed(lambda: run_campaign(loaded, work / "alone", workers=0))
        with_start, start_wall, _ = _timed(lambda: run_campaign(loaded, work / "cluster", workers=args.workers))
        cluster, cluster_start, _ = _timed(lambda: local_cluster(args.workers))
        runs = ["cluster"]
        warm_wall = None
        try:
            if args.warm:
                warm, warm_wall, _ = _timed(
                    lambda: run_campaign(
                        loaded, work / "warm", workers=args.workers, scheduler=cluster.scheduler_address
                    )
                )
                runs.append("warm")
        finally:
            cluster.close()
        agree = all(
            {r["key"]: r["result"] for r in read_results(work / name)}
            == {r["key"]: r["result"] for r in read_results(work / "alone")}
            for name in runs
        )
    finally:
        shutil.rmtree(work, ignore_errors=True)
    failed = alone.failed + with_start.failed + (warm.failed if warm_wall is not None else 0)
    result = {
        "trials": loaded.trial_count,
        "identify": args.identify,
        "workers": args.workers,
        "in_process_wall_s": round(alone_wall, 3),
        "in_process_cpu_s": round(alone_cpu, 3),
        "trials_cpu_s": round(alone.trials_cpu_s, 3),
        # The same trials' CPU inside the workers: above trials_cpu_s, the two workers slow each
        # other down (shared caches and memory bandwidth), which no campaign code can remove.
        "cluster_trials_cpu_s": round(with_start.trials_cpu_s, 3),
        "cluster_wall_s": round(start_wall, 3),
        "cluster_start_s": round(cluster_start, 3),
        "cluster_started_wall_s": None if warm_wall is None else round(warm_wall, 3),
        "speedup_with_start": round(alone_wall / start_wall, 3),
        # Without --warm: the start-up, timed on its own, taken out of the cluster's time.
        "speedup_started": round(
            alone_wall / (warm_wall if warm_wall is not None else max(1e-9, start_wall - cluster_start)), 3
        ),
        "speedup_started_measured": warm_wall is not None,
        "goal_speedup": 1.8,
        "results_agree": agree,
        "failed": failed,
        "cpu_count": os.cpu_count(),
        "load_average_1min": round(os.getloadavg()[0], 2),
    }
    if args.json:
        print(json.dumps(result))
    else:
        for k, v in result.items():
            print(f"{k}: {v}")
    return 0 if agree and result["failed"] == 0 else 1


if __name__ == "__main__":
    sys.exit(main())
