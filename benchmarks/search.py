"""Search cost on a regular synthetic model space and on a large finite-element one.

    python benchmarks/search.py --branching 4 --depth 5 --fe-payloads 12 --json

Builds N = n^k models (Fig. 2), takes the response of a bottom-level model with
small noise as the packet, and runs best-first, A* and exhaustive search.
Prints, per search, the model it chose, how many models it evaluated and the
wall time; and whether best-first recovers every model from its own response
(the recovery check).  In a regular tree that is well ordered (Eq. 23) best-first evaluates
at most n + (k - 1)(n - 1) models, Eq. (5).

The synthetic ladders cost microseconds per J; real models cost a finite-element
solve each.  ``--fe-payloads P`` therefore also builds a knowledge file from the
shipped one with 7 boundary configurations x P tip masses x P tip inertias
(7 + 7P + 7P^2 models, 1,099 at P = 12) and times each search in CPU seconds:
cold (every response solved anew) and warm (a second packet, as the monitor
sees it), with the ratio to best-first.

``--real`` times the three searches on finite-element knowledge files side by
side: the shipped file and the payload space above (``--fe-payloads``, 12 by
default: 1,099 models).  Cold: a freshly loaded knowledge file and no cached
response (the first identification after start-up); warm: every response solved
before (a monitor's steady state).  Per search, wall and CPU seconds (medians
over ``--packets`` packets, the same packets for each), evaluations, CPU per
evaluation, and the ratios of A* to best-first and to exhaustive, with the
issue-12 goal for A* on the large file (``goal``, ``measured``, ``met``,
``reason``).
"""

from __future__ import annotations

import argparse
import json
import re
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from cmr_kb.identify import astar, best_first, exhaustive, identify_model, regular_space
from cmr_kb.kb import DiscriminationNet, default_knowledge_path, load_knowledge
from cmr_kb.modal import ModalPacket
from cmr_kb.structures import clear_response_cache, modal_response, spec_for_frame


def run(branching: int, depth: int, seed: int, noise: float) -> dict:
    space = regular_space(branching, depth, seed=seed)
    rng = np.random.default_rng(seed)
    bottom = space.bottom_models
    truth = bottom[int(rng.integers(len(bottom)))]
    packet = space.packet(truth, noise, rng)
    out: dict = {
        "branching": branching,
        "depth": depth,
        "models": space.net.models_in_space,
        "true_model": truth,
        "best_first_bound": branching + (depth - 1) * (branching - 1),
    }
    t0 = time.perf_counter()
    out["recovers_every_model"] = space.ordering(separations=False).recovers_every_model
    out["ordering_check_seconds"] = time.perf_counter() - t0
    for key, search in (("best_first", best_first), ("astar", astar), ("exhaustive", exhaustive)):
        evaluator = space.evaluator(packet)
        t0 = time.perf_counter()
        if search is astar:
            result = astar(space.net, evaluator.J, lambda node: evaluator.lower_bound(space.net, node), space.epsilon)
        else:
            result = search(space.net, evaluator.J, space.epsilon)
        out[key] = {
            "model": result.model,
            "evaluations": result.evaluations,
            "seconds": time.perf_counter() - t0,
            "J": result.J,
        }
    return out


def fe_knowledge_file(payloads: int, folder: Path) -> Path:
    """The shipped model space with two more levels: P tip masses, then P tip inertias."""
    text = default_knowledge_path().read_text()
    head = text[: text.index("# ---- level 2")]
    head = head.replace(
        'characteristics = [["left", "right"], "tip_mass"]',
        'characteristics = [["left", "right"], "tip_mass", "tip_inertia"]',
    )
    configs = re.findall(r'\[frames\.(\w+)\]\nis_a = "Beam"', head)
    parts = [head]
    for config in configs:
        for i in range(payloads):
            parts.append(f'[frames.{config}M{i}]\nis_a = "{config}"\ntip_mass = {0.01 * (i + 1):.3f}\n')
            for j in range(payloads):
                parts.append(f'[frames.{config}M{i}J{j}]\nis_a = "{config}M{i}"\ntip_inertia = {1e-5 * (j + 1):.6f}\n')
    path = folder / f"fe_{payloads}.toml"
    path.write_text("\n".join(parts))
    return path


def run_fe(payloads: int, seed: int, noise: float) -> dict:
    with tempfile.TemporaryDirectory() as folder:
        kb = load_knowledge(fe_knowledge_file(payloads, Path(folder)))
    net = DiscriminationNet.from_knowledge(kb)
    rng = np.random.default_rng(seed)
    names = kb.candidates()

    def packet() -> tuple[str, ModalPacket]:
        truth = names[int(rng.integers(len(names)))]
        sensors = tuple(kb.slot_values(truth)["sensors_x"])
        r = modal_response(spec_for_frame(kb, truth), kb.header.modes, sensors)
        return truth, ModalPacket(
            omega=r.omega * rng.uniform(1 - noise, 1 + noise, len(r.omega)),
            shapes=r.shapes * rng.uniform(1 - noise, 1 + noise, r.shapes.shape),
            sensors_x=sensors,
        )

    out: dict = {"models": net.models_in_space, "levels": len(kb.header.characteristics)}
    packets = [packet() for _ in range(2)]
    for key in ("best-first", "astar", "exhaustive"):
        clear_response_cache()
        runs = []
        for truth, p in packets:
            t0 = time.process_time()
            result = identify_model(kb, p, key, net=net)
            runs.append(
                {
                    "true_model": truth,
                    "model": result.model,
                    "evaluations": result.evaluations,
                    "cpu_seconds": time.process_time() - t0,
                }
            )
        out[key.replace("-", "_")] = {"cold": runs[0], "warm": runs[1]}
    for key in ("astar", "exhaustive"):
        for when in ("cold", "warm"):
            out[key][when]["ratio_to_best_first"] = (
                out[key][when]["cpu_seconds"] / out["best_first"][when]["cpu_seconds"]
            )
    return out


SEARCH_KEYS = ("best-first", "astar", "exhaustive")
GOAL_TO_BEST_FIRST = 3.0
GOAL_TO_EXHAUSTIVE = 0.2


def _packets(kb, count: int, seed: int, noise: float) -> list[tuple[str, ModalPacket]]:
    """Noisy responses of random models of ``kb``."""
    rng = np.random.default_rng(seed)
    names = kb.candidates()
    out = []
    for _ in range(count):
        truth = names[int(rng.integers(len(names)))]
        sensors = tuple(kb.slot_values(truth)["sensors_x"])
        r = modal_response(spec_for_frame(kb, truth), kb.header.modes, sensors)
        out.append(
            (
                truth,
                ModalPacket(
                    omega=r.omega * rng.uniform(1 - noise, 1 + noise, len(r.omega)),
                    shapes=r.shapes * rng.uniform(1 - noise, 1 + noise, r.shapes.shape),
                    sensors_x=sensors,
                ),
            )
        )
    return out


def _solves() -> int:
    """Finite-element solves so far: the misses of the response cache (models and bracket extremes)."""
    from cmr_kb.structures.modal import _cached_response

    return _cached_response.cache_info().misses


def _timed(kb, packet: ModalPacket, search: str, net: DiscriminationNet) -> dict:
    solves = _solves()
    w0, c0 = time.perf_counter(), time.process_time()
    result = identify_model(kb, packet, search, net=net)
    cpu, wall = time.process_time() - c0, time.perf_counter() - w0
    return {
        "model": result.model,
        "J": result.J,
        "evaluations": result.evaluations,
        "solves": _solves() - solves,
        "cpu": cpu,
        "wall": wall,
    }


def _summary(runs: list[dict]) -> dict:
    cpu = float(np.median([r["cpu"] for r in runs]))
    evaluations = float(np.median([r["evaluations"] for r in runs]))
    return {
        "wall_seconds": float(np.median([r["wall"] for r in runs])),
        "cpu_seconds": cpu,
        "evaluations": evaluations,
        "cpu_per_evaluation_s": cpu / evaluations,
        "evaluations_per_packet": [r["evaluations"] for r in runs],
        "solves_per_packet": [r["solves"] for r in runs],
        "models": [r["model"] for r in runs],
    }


def run_real_space(path: Path, packets: int, seed: int, noise: float) -> dict:
    """Cold and warm timings of the three searches on one knowledge file."""
    kb = load_knowledge(path)
    net = DiscriminationNet.from_knowledge(kb)
    clear_response_cache()
    sample = _packets(kb, packets, seed, noise)
    out: dict = {"file": path.name, "models": net.models_in_space, "packets": packets}
    cold: dict[str, list[dict]] = {key: [] for key in SEARCH_KEYS}
    for _, packet in sample:
        for key in SEARCH_KEYS:  # interleaved, so that load changes touch every search alike
            fresh = load_knowledge(path)
            fresh_net = DiscriminationNet.from_knowledge(fresh)
            clear_response_cache()
            cold[key].append(_timed(fresh, packet, key, fresh_net))
    # Warm: one untimed pass solves every response; then every search on every packet.
    clear_response_cache()
    for _, packet in sample:
        identify_model(kb, packet, "exhaustive", net=net)
        identify_model(kb, packet, "astar", net=net)
    warm: dict[str, list[dict]] = {key: [] for key in SEARCH_KEYS}
    for _, packet in sample:
        for key in SEARCH_KEYS:
            warm[key].append(_timed(kb, packet, key, net))
    astar_optimal = all(a["J"] == e["J"] for runs in (cold, warm) for a, e in zip(runs["astar"], runs["exhaustive"]))
    out["astar_finds_exhaustives_optimum"] = astar_optimal
    out["true_models"] = [truth for truth, _ in sample]
    for when, runs in (("cold", cold), ("warm", warm)):
        table = {key.replace("-", "_"): _summary(runs[key]) for key in SEARCH_KEYS}
        for key in ("astar", "exhaustive"):
            for unit in ("wall", "cpu"):
                table[key][f"{unit}_ratio_to_best_first"] = (
                    table[key][f"{unit}_seconds"] / table["best_first"][f"{unit}_seconds"]
                )
        for unit in ("wall", "cpu"):
            table["astar"][f"{unit}_ratio_to_exhaustive"] = (
                table["astar"][f"{unit}_seconds"] / table["exhaustive"][f"{unit}_seconds"]
            )
        out[when] = table
    return out


def _goal(space: dict) -> dict:
    """The issue-12 goal for A* on a 1,000-model file, judged on CPU time (wall time alike)."""
    verdict = {}
    for when in ("cold", "warm"):
        a = space[when]["astar"]
        bf, ex = space[when]["best_first"], space[when]["exhaustive"]
        to_bf, to_ex = a["cpu_ratio_to_best_first"], a["cpu_ratio_to_exhaustive"]
        met = to_bf <= GOAL_TO_BEST_FIRST and to_ex <= GOAL_TO_EXHAUSTIVE
        if met:
            reason = ""
        else:
            parts = []
            if to_bf > GOAL_TO_BEST_FIRST:
                parts.append(
                    f"A* asked for {a['evaluations']:.0f} models (median, per packet {a['evaluations_per_packet']}) "
                    f"against best-first's {bf['evaluations']:.0f} ({bf['evaluations_per_packet']}), models of one "
                    f"response (a tip mass on a held DOF) evaluated once; it made "
                    f"{a['solves_per_packet']} finite-element solves against best-first's "
                    f"{bf['solves_per_packet']}: best-first stops at the first model within epsilon, A* must "
                    f"bound every branch that could hold a smaller J, and a branch's exact bound solves the "
                    f"models below it (its Rayleigh bound the two extremes); per evaluation A* costs "
                    f"{a['cpu_per_evaluation_s'] * 1e3:.2f} ms against {bf['cpu_per_evaluation_s'] * 1e3:.2f} ms"
                )
            if to_ex > GOAL_TO_EXHAUSTIVE:
                parts.append(
                    f"{to_ex:.2f}x exhaustive's CPU with {a['evaluations']:.0f} of {ex['evaluations']:.0f} evaluations"
                )
            reason = "; ".join(parts)
        verdict[when] = {
            "goal": f"A* <= {GOAL_TO_BEST_FIRST:g}x best-first and <= {GOAL_TO_EXHAUSTIVE:g}x "
            f"exhaustive (CPU) on a {space['models']}-model file",
            "measured": {"to_best_first": to_bf, "to_exhaustive": to_ex},
            "met": met,
            "reason": reason,
        }
    return verdict


def run_real(payloads: int, packets: int, seed: int, noise: float) -> dict:
    out: dict = {}
    with tempfile.TemporaryDirectory() as folder:
        out["shipped"] = run_real_space(default_knowledge_path(), packets, seed, noise)
        big = run_real_space(fe_knowledge_file(payloads, Path(folder)), packets, seed, noise)
    big["goal"] = _goal(big)
    out["payloads"] = big
    return out


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--branching", type=int, default=4, help="n, children per model (default 4)")
    parser.add_argument("--depth", type=int, default=5, help="k, levels (default 5)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--noise", type=float, default=0.01, help="uniform multiplicative noise on the packet")
    parser.add_argument(
        "--fe-payloads",
        type=int,
        default=0,
        metavar="P",
        help="also time a finite-element space of 7 + 7P + 7P^2 models (default 0: skip)",
    )
    parser.add_argument(
        "--real",
        action="store_true",
        help="time the searches on finite-element files (shipped, and the payload space of "
        "--fe-payloads P, 12 if not given), cold and warm, side by side",
    )
    parser.add_argument("--packets", type=int, default=5, help="packets per space with --real (default 5)")
    parser.add_argument("--json", action="store_true", help="print JSON (the default output)")
    args = parser.parse_args(argv)
    if args.packets < 1:
        print("search.py: --packets must be >= 1", file=sys.stderr)
        return 2
    if args.branching < 2 or args.depth < 1:
        print("search.py: --branching must be >= 2 and --depth >= 1", file=sys.stderr)
        return 2
    if args.fe_payloads < 0:
        print("search.py: --fe-payloads must be >= 0", file=sys.stderr)
        return 2
    if args.real:
        out = {"real": run_real(args.fe_payloads or 12, args.packets, args.seed, max(args.noise, 0.05))}
        print(json.dumps(out, indent=2))
        return 0
    out = {"synthetic": run(args.branching, args.depth, args.seed, args.noise)}
    if args.fe_payloads:
        out["finite_element"] = run_fe(args.fe_payloads, args.seed, max(args.noise, 0.05))
    print(json.dumps(out, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
