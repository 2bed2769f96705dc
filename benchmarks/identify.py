"""Time of one full identification cycle (Corollary 3) on the shipped knowledge file.

    python benchmarks/identify.py --json
    python benchmarks/identify.py --study --trials 3 --fs-factor 8 --json

Default: a measured-looking packet (a ClMass plant meshed 4x finer, with 10%
multiplicative noise on frequencies and shapes, a priori EI 25% high and
rhoA 20% low) goes through model identification, the competing forms at their
own stiffness scale, and parameter identification until form and parameters
settle.  Prints the wall and CPU time of one cycle run and the share of CPU
time spent in the analytic sensitivities.

``--scaling`` times parameter identification (ClMass, EI and rhoA free, a
priori 25% high and 20% low, a packet of the same mesh with 10% noise) on the
shipped file meshed with 20 to 160 elements, and the identification cycle at
160 elements; CPU seconds, medians of rounds that alternate the meshes.  It
prints the exponent of the CPU time in the element count (least squares on
the logarithms) against the goal of at most 1.3, and the cycle's CPU against
2 s.  With ``--baseline DIR`` the same runs alternate, in subprocesses, with
the source tree DIR, and the fitted parameters are compared.

``--study`` runs the accuracy study of issue 8 instead (every shipped family
through the measurement path: simulate, FRF, modal extraction; sensor noise;
a priori EI and rhoA within +-30%) and prints the shares of the goals met.
"""

from __future__ import annotations

import argparse
import json
import math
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


GOAL_EXPONENT = 1.3
GOAL_CYCLE_CPU = 2.0
SCALING_ELEMENTS = (20, 40, 80, 160)


def _meshed_knowledge(elements: int):
    import tempfile

    text = default_knowledge_path().read_text()
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / f"beams_{elements}.toml"
        path.write_text(text.replace("elements = 20", f"elements = {elements}", 1))
        return load_knowledge(path)


def scaling_sample(elements: int, cycle: bool) -> dict:
    """One timed parameter identification (and cycle) at a mesh, in the tree on sys.path."""
    from cmr_kb.identify import identify_parameters
    from cmr_kb.structures import clear_response_cache

    kb = _meshed_knowledge(elements)
    r = modal_response(spec_for_frame(kb, "ClMass"), 4)
    packet = ModalPacket.from_response(r.omega, r.shapes, r.sensors_x).with_noise(0.10, np.random.default_rng(0))
    prior = {"EI": 7.875 * 1.25, "rhoA": 0.405 * 0.8}
    clear_response_cache()
    t0 = time.process_time()
    fit = identify_parameters(kb, "ClMass", packet, prior=prior)
    out = {
        "elements": elements,
        "cpu_seconds": time.process_time() - t0,
        "sensitivity_cpu_seconds": fit.sensitivity_seconds,
        "evaluations": fit.evaluations,
        "parameters": {k: fit.parameters[k] for k in fit.free},
        "J": fit.J,
    }
    if cycle:
        clear_response_cache()
        t0 = time.process_time()
        result = identify_cycle(kb, packet, prior=prior)
        out["cycle_cpu_seconds"] = time.process_time() - t0
        out["cycle_sensitivity_cpu_seconds"] = result.sensitivity_seconds
        out["cycle_model"] = result.model
        out["cycle_J"] = result.J
        from cmr_kb.identify.sensitivity import modal_sensitivities
        from cmr_kb.structures.modal import solve_modes

        spec = spec_for_frame(kb, "ClMass")
        n = kb.header.modes + kb.header.pairing_slack
        for name, fn in (
            ("solve_modes_ms", lambda: solve_modes(spec, n)),
            ("sensitivity_call_ms", lambda: modal_sensitivities(spec, ["EI", "rhoA", "tip_mass"], n)),
        ):
            times = []
            for _ in range(9):
                t0 = time.process_time()
                fn()
                times.append(time.process_time() - t0)
            out[name] = 1e3 * float(np.median(times))
    return out


def _sample_in(tree: Path | None, elements: int, cycle: bool) -> dict:
    if tree is None:
        from cmr_kb.threads import single_blas_thread

        with single_blas_thread():
            return scaling_sample(elements, cycle)
    import os
    import subprocess

    # One BLAS thread in both trees: the dense solves of the baseline are at their fastest
    # there (two threads under load cost it up to 40x of CPU at 40-80 elements, measured).
    env = dict(os.environ, OPENBLAS_NUM_THREADS="1", OMP_NUM_THREADS="1", MKL_NUM_THREADS="1")
    code = (
        # cmr_kb is imported from the tree before this script, whose first lines put its own
        # checkout on sys.path: the package then stays the tree's.
        f"import json, sys; sys.path.insert(0, {str(tree)!r}); import cmr_kb; "
        f"assert cmr_kb.__file__.startswith({str(tree)!r}), cmr_kb.__file__; "
        f"sys.path.insert(1, {str(Path(__file__).resolve().parent)!r}); "
        f"import identify; print(json.dumps(identify.scaling_sample({elements}, {cycle})))"
    )
    done = subprocess.run([sys.executable, "-c", code], cwd=tree, env=env, capture_output=True, text=True, check=True)
    return json.loads(done.stdout.strip().splitlines()[-1])


def _exponent(rows: list[dict]) -> float:
    x = np.log([r["elements"] for r in rows])
    y = np.log([r["cpu_seconds"] for r in rows])
    return float(np.polyfit(x, y, 1)[0])


def scaling(rounds: int, baseline: Path | None) -> dict:
    trees: dict[str, Path | None] = {"this_tree": None}
    if baseline is not None:
        trees = {"baseline": baseline.resolve(), "this_tree": Path(__file__).resolve().parents[1]}
    samples: dict[str, dict[int, list[dict]]] = {k: {n: [] for n in SCALING_ELEMENTS} for k in trees}
    # Interleaved: every round times each mesh in each tree once, so that a change of load
    # on the shared machine touches all of them alike.
    for _ in range(rounds):
        for n in SCALING_ELEMENTS:
            for key, tree in trees.items():
                samples[key][n].append(_sample_in(tree, n, n == SCALING_ELEMENTS[-1]))
    out: dict = {}
    for key in trees:
        rows = []
        for n in SCALING_ELEMENTS:
            runs = samples[key][n]
            row = dict(runs[-1])
            row["cpu_seconds"] = float(np.median([r["cpu_seconds"] for r in runs]))
            row["sensitivity_cpu_seconds"] = float(np.median([r["sensitivity_cpu_seconds"] for r in runs]))
            if "cycle_cpu_seconds" in row:
                row["cycle_cpu_seconds"] = float(np.median([r["cycle_cpu_seconds"] for r in runs]))
            rows.append(row)
        exponent = _exponent(rows)
        cycle_cpu = rows[-1]["cycle_cpu_seconds"]
        out[key] = {
            "rows": rows,
            "exponent": exponent,
            "goals": [
                {
                    "goal": f"parameter identification CPU ~ elements^p, p <= {GOAL_EXPONENT:g} "
                    f"({SCALING_ELEMENTS[0]}-{SCALING_ELEMENTS[-1]} elements)",
                    "measured": exponent,
                    "met": exponent <= GOAL_EXPONENT,
                    "reason": ""
                    if exponent <= GOAL_EXPONENT
                    else f"CPU {rows[0]['cpu_seconds']:.3g} s at {SCALING_ELEMENTS[0]} elements, "
                    f"{rows[-1]['cpu_seconds']:.3g} s at {SCALING_ELEMENTS[-1]}, of which "
                    f"{rows[-1]['sensitivity_cpu_seconds']:.3g} s in the sensitivities",
                },
                {
                    "goal": f"identification cycle at {SCALING_ELEMENTS[-1]} elements <= {GOAL_CYCLE_CPU:g} s CPU",
                    "measured": cycle_cpu,
                    "met": cycle_cpu <= GOAL_CYCLE_CPU,
                    "reason": ""
                    if cycle_cpu <= GOAL_CYCLE_CPU
                    else f"{cycle_cpu / GOAL_CYCLE_CPU:.2f}x the goal: {rows[-1]['cycle_sensitivity_cpu_seconds']:.2f} "
                    f"of its {cycle_cpu:.2f} s are sensitivities, over the fits of every competing form at its "
                    f"own scale; one sensitivity call costs {rows[-1]['sensitivity_call_ms']:.1f} ms at "
                    f"{SCALING_ELEMENTS[-1]} elements, of which the sparse eigen-solve of its modes "
                    f"{rows[-1]['solve_modes_ms']:.1f} ms (ARPACK's shift-invert iterations) and the dense "
                    "assembly the solve keeps",
                },
            ],
        }
    if baseline is not None:
        pairs = list(zip(out["baseline"]["rows"], out["this_tree"]["rows"]))
        # EI and rhoA apart lie along the valley the data cannot see (the fit's report says so;
        # the regularization holds them): the fit may end anywhere along it, in either tree, by
        # round-off. What the data fix are J and sqrt(EI / rhoA).
        out["parameter_rel_diff"] = max(
            abs(t["parameters"][k] / b["parameters"][k] - 1) for b, t in pairs for k in b["parameters"]
        )
        out["J_rel_diff"] = max(abs(t["J"] / b["J"] - 1) for b, t in pairs)
        out["sqrt_EI_over_rhoA_rel_diff"] = max(
            abs(
                math.sqrt(t["parameters"]["EI"] / t["parameters"]["rhoA"])
                / math.sqrt(b["parameters"]["EI"] / b["parameters"]["rhoA"])
                - 1
            )
            for b, t in pairs
        )
        out["speedup_at_160"] = out["baseline"]["rows"][-1]["cpu_seconds"] / out["this_tree"]["rows"][-1]["cpu_seconds"]
    return out


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--study", action="store_true", help="run the accuracy study instead")
    parser.add_argument("--scaling", action="store_true", help="time parameter identification by mesh size")
    parser.add_argument("--rounds", type=int, default=3, help="scaling: alternating rounds (default 3)")
    parser.add_argument("--baseline", type=Path, default=None, help="scaling: another source tree to alternate with")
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
    if args.scaling:
        out = scaling(args.rounds, args.baseline)
    elif args.study:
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
