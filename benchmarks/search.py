"""Search cost on a regular, well-ordered synthetic model space.

    python benchmarks/search.py --branching 4 --depth 5 --json

Builds N = n^k models (Fig. 2), takes the response of a bottom-level model with
small noise as the packet, and runs best-first, A* and exhaustive search.
Prints, per search, the model it chose, how many models it evaluated and the
wall time; and whether the tree is well ordered (best-first finds every model
from its own response).  In a well-ordered regular tree best-first evaluates
at most n + (k - 1)(n - 1) models, Eq. (5).
"""

from __future__ import annotations

import argparse
import json
import sys
import time

import numpy as np

from cmr_kb.identify import astar, best_first, exhaustive, regular_space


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
    out["well_ordered"] = space.ordering(separations=False).well_ordered
    out["ordering_check_seconds"] = time.perf_counter() - t0
    for key, search in (("best_first", best_first), ("astar", astar), ("exhaustive", exhaustive)):
        evaluator = space.evaluator(packet)
        t0 = time.perf_counter()
        if search is astar:
            result = astar(space.net, evaluator.J, lambda node: evaluator.lower_bound(space.net, node), space.epsilon)
        else:
            result = search(space.net, evaluator.J, space.epsilon)
        out[key] = {"model": result.model, "evaluations": result.evaluations,
                    "seconds": time.perf_counter() - t0, "J": result.J}
    return out


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--branching", type=int, default=4, help="n, children per model (default 4)")
    parser.add_argument("--depth", type=int, default=5, help="k, levels (default 5)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--noise", type=float, default=0.01, help="uniform multiplicative noise on the packet")
    parser.add_argument("--json", action="store_true", help="print JSON (the default output)")
    args = parser.parse_args(argv)
    if args.branching < 2 or args.depth < 1:
        print("search.py: --branching must be >= 2 and --depth >= 1", file=sys.stderr)
        return 2
    print(json.dumps(run(args.branching, args.depth, args.seed, args.noise), indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
