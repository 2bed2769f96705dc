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

The comparison is paired: a cluster is started once (its start-up timed on its own),
then --pairs pairs of runs, each the in-process run and the cluster run one right after
the other, the order alternating from pair to pair, into fresh result directories.  On a
shared machine the load drifts over minutes; within a pair both runs see nearly the same
load, so the ratio of a pair holds where the ratio of two runs made minutes apart does not
(one after the other, such runs printed 2.81x on 2 workers, more than two workers can give,
where pairs gave 1.05x).

Prints, per pair and as the median over pairs, the speed-up (in-process wall / cluster
wall), the same with the cluster's start-up added to the cluster's time (what a user of
``cmr-kb campaign`` sees on a short campaign), and the CPU efficiency of the cluster run
(the trials' CPU inside the workers / (workers x wall): 1 when every worker computes all
the time).  The goal is a speed-up >= 1.8 on 2 workers; when it is not met, the reason is
built from the efficiency and the machine's load.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import statistics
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
    parser.add_argument("--pairs", type=int, default=2, help="pairs of in-process and cluster runs")
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    if args.pairs < 1 or args.workers < 1:
        parser.error("--pairs and --workers must be >= 1")
    os.environ["PYTHONPATH"] = os.pathsep.join(
        [str(Path(__file__).resolve().parents[1]), os.environ.get("PYTHONPATH", "")]
    )
    loaded = parse_campaign(SPEC.format(replicates=args.replicates, identify=args.identify))
    work = Path(tempfile.mkdtemp(prefix="cmr-kb-campaign-bench-"))
    load_before = os.getloadavg()[0]
    pairs = []
    failed = 0
    try:
        cluster, cluster_start, _ = _timed(lambda: local_cluster(args.workers))
        try:
            for i in range(args.pairs):

                def alone(i=i):
                    return _timed(lambda: run_campaign(loaded, work / f"alone{i}", workers=0))

                def clustered(i=i):
                    return _timed(
                        lambda: run_campaign(
                            loaded, work / f"cluster{i}", workers=args.workers, scheduler=cluster.scheduler_address
                        )
                    )

                if i % 2 == 0:
                    (a, a_wall, a_cpu), (c, c_wall, _) = alone(), clustered()
                else:
                    (c, c_wall, _), (a, a_wall, a_cpu) = clustered(), alone()
                failed += a.failed + c.failed
                pairs.append(
                    {
                        "first": "in-process" if i % 2 == 0 else "cluster",
                        "in_process_wall_s": round(a_wall, 3),
                        "in_process_cpu_s": round(a_cpu, 3),
                        "cluster_wall_s": round(c_wall, 3),
                        # Above the in-process trials' CPU: the workers slow each other down
                        # (shared caches and memory bandwidth), which no campaign code removes.
                        "cluster_trials_cpu_s": round(c.trials_cpu_s, 3),
                        "speedup": round(a_wall / c_wall, 3),
                        "speedup_with_start": round(a_wall / (c_wall + cluster_start), 3),
                        "cpu_efficiency": round(c.trials_cpu_s / (args.workers * c_wall), 3),
                    }
                )
        finally:
            cluster.close()
        reference = {r["key"]: r["result"] for r in read_results(work / "alone0")}
        agree = all(
            {r["key"]: r["result"] for r in read_results(work / f"{kind}{i}")} == reference
            for i in range(args.pairs)
            for kind in ("alone", "cluster")
        )
    finally:
        shutil.rmtree(work, ignore_errors=True)
    load_after = os.getloadavg()[0]

    def median(key):
        return round(statistics.median(p[key] for p in pairs), 3)

    speedup, efficiency = median("speedup"), median("cpu_efficiency")
    goal = 1.8
    verdict = {"goal": f"speed-up >= {goal:g} on {args.workers} workers (paired wall times)", "measured": speedup}
    verdict["met"] = speedup >= goal
    if not verdict["met"]:
        per_trial_ms = 1e3 * statistics.median(p["in_process_cpu_s"] for p in pairs) / loaded.trial_count
        causes = []
        if max(load_before, load_after) > (os.cpu_count() or 1) - 0.5:
            causes.append(
                f"the load average was {load_before:.2f} before and {load_after:.2f} after on "
                f"{os.cpu_count()} cores: the workers shared the cores with other work"
            )
        if per_trial_ms < 50:
            causes.append(f"a trial costs {per_trial_ms:.1f} ms of CPU, too little to pay for sending it to a worker")
        if not causes:
            causes.append("the trials cost more CPU inside a worker than in one process (cluster_trials_cpu_s)")
        verdict["reason"] = f"CPU efficiency {efficiency:.0%} of {args.workers} workers x wall; " + "; ".join(causes)
    result = {
        "trials": loaded.trial_count,
        "identify": args.identify,
        "workers": args.workers,
        "cluster_start_s": round(cluster_start, 3),
        "pairs": pairs,
        "speedup_median": speedup,
        "speedup_with_start_median": median("speedup_with_start"),
        "cpu_efficiency_median": efficiency,
        "goals": {"speedup": verdict},
        "results_agree": agree,
        "failed": failed,
        "cpu_count": os.cpu_count(),
        "load_average_1min": [round(load_before, 2), round(load_after, 2)],
    }
    if args.json:
        print(json.dumps(result))
    else:
        for k, v in result.items():
            print(f"{k}: {v}")
    return 0 if agree and result["failed"] == 0 else 1


if __name__ == "__main__":
    sys.exit(main())
