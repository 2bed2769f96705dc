"""Finite-element eigen-solve cost by mesh size: dense against sparse, and identification at 160 elements.

    python benchmarks/fe.py --json
    python benchmarks/fe.py --baseline /tmp/base --json   # also time identification with another source tree

Part 1 (``solve``): for 20-160 elements, the CPU time of one modal solve of the
shipped cantilever with a 40 g tip mass (8 modes, as the models of J need:
NM + slack + 2 rigid-body places) with the dense generalized ``eigh`` and with
sparse shift-invert ``eigsh``, both with the DOF reduction by index slicing;
the dense reduction T'KT by matrix products beside the slicing; and the largest
relative difference of the frequencies between the two solvers (and from the
analytic simply supported beam, omega_n = (n pi / L)^2 sqrt(EI / rhoA)).  One
BLAS thread (as the project's small dense work runs), medians of ``--repeats``.

Part 3 (``shift``, with ``--shift``): mode 1 of the cantilever at 160, 320 and
2000 elements from the sparse solve with the shift sigma = EI / (rhoA L^4) and
without it (the choice for a held beam), CPU and the relative error against the
analytic root beta_1 L = 1.875104069 (FE error below 1e-10 there), interleaved;
and the CPU of ``simulate_plant`` on a 2000-element cantilever plant with a
moment-rate sensor (10 s of random force at 2.56 times the 4th frequency), with
the goal of at most 5 s.

Part 2 (``identify``): ``identify_model`` cold (every response solved anew) on
the shipped knowledge file meshed with 160 elements, best-first and A*, CPU
seconds, medians.  With ``--baseline DIR`` the same measurement runs, alternating,
in subprocesses on the source tree DIR (e.g. an export of the commit before the
solver choice) and on this one, and the ratio is reported against the goal
(>= 3x faster).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
GOAL_SPEEDUP = 3.0


def _median_cpu(fn, repeats: int) -> float:
    times = []
    for _ in range(repeats):
        t0 = time.process_time()
        fn()
        times.append(time.process_time() - t0)
    return float(np.median(times))


def solve_sweep(elements: list[int], repeats: int) -> list[dict]:
    from dataclasses import replace

    from cmr_kb.structures import BeamSpec
    from cmr_kb.structures.beam_fe import assemble
    from cmr_kb.structures.modal import solve_modes

    rows = []
    for ne in elements:
        spec = BeamSpec(
            length=1.0, EI=7.875, rhoA=0.405, elements=ne, left="clamped", tip_mass=0.04, sensors_x=(0.1, 0.4, 1.0)
        )
        asm = assemble(spec)
        product = replace(asm, free=None)
        row = {"elements": ne, "dofs": int(asm.K.shape[0])}
        row["reduce_slice_ms"] = 1e3 * _median_cpu(lambda: asm._reduce(asm.K), repeats)
        row["reduce_product_ms"] = 1e3 * _median_cpu(lambda: product._reduce(product.K), repeats)
        row["assemble_ms"] = 1e3 * _median_cpu(lambda: assemble(spec), repeats)
        for solver in ("dense", "sparse"):
            row[f"{solver}_ms"] = 1e3 * _median_cpu(lambda: solve_modes(spec, 8, solver), repeats)
        row["sparse_over_dense"] = row["sparse_ms"] / row["dense_ms"]
        dense, sparse = solve_modes(spec, 8, "dense"), solve_modes(spec, 8, "sparse")
        row["omega_rel_diff"] = float(np.max(np.abs(sparse.omega / dense.omega - 1)))
        ss = BeamSpec(length=1.0, EI=7.875, rhoA=0.405, elements=ne, left="pinned", right="pinned")
        exact = (np.arange(1, 5) * np.pi) ** 2 * np.sqrt(7.875 / 0.405)
        for solver in ("dense", "sparse"):
            row[f"{solver}_vs_analytic_mode1"] = float(abs(solve_modes(ss, 4, solver).omega[0] / exact[0] - 1))
        rows.append(row)
    return rows


GOAL_SIMULATE_CPU = 5.0
CANTILEVER_BETA1 = 1.875104069


def shift_rows(elements: list[int], repeats: int) -> list[dict]:
    from cmr_kb.structures import BeamSpec
    from cmr_kb.structures.beam_fe import assemble
    from cmr_kb.structures.modal import _sparse_lowest

    rows = []
    for ne in elements:
        spec = BeamSpec(length=1.0, EI=7.875, rhoA=0.405, elements=ne, left="clamped", sensors_x=(1.0,))
        asm = assemble(spec)
        Kf, Mf = asm.K_free, asm.M_free
        scale = spec.EI / spec.rhoA
        exact = CANTILEVER_BETA1**2 * np.sqrt(scale)
        times: dict[str, list[float]] = {"shifted": [], "unshifted": []}
        errors = {}
        for _ in range(repeats):  # interleaved
            for key, sigma in (("shifted", scale), ("unshifted", 0.0)):
                t0 = time.process_time()
                lam, _ = _sparse_lowest(Kf, Mf, 4, sigma)
                times[key].append(time.process_time() - t0)
                errors[key] = float(abs(np.sqrt(lam[0]) / exact - 1))
        shifted, unshifted = errors["shifted"], errors["unshifted"]
        rows.append(
            {
                "elements": ne,
                "shifted_ms": 1e3 * float(np.median(times["shifted"])),
                "unshifted_ms": 1e3 * float(np.median(times["unshifted"])),
                "shifted_mode1_error": shifted,
                "unshifted_mode1_error": unshifted,
                "error_ratio": shifted / unshifted if unshifted > 0 else None,
                "goal": "mode 1 of a held beam at least as accurate as with the shift",
                "measured": unshifted,
                "met": unshifted <= shifted,
                "reason": "" if unshifted <= shifted else f"the unshifted solve is {unshifted / shifted:.2f}x off",
            }
        )
    return rows


def simulate_row(elements: int, repeats: int) -> dict:
    from cmr_kb.kb import default_knowledge_path, load_knowledge
    from cmr_kb.measure.plant import Plant, make_plant
    from cmr_kb.measure.simulate import simulate_plant
    from cmr_kb.structures import modal_response
    from cmr_kb.structures.instruments import MomentPair, MomentRate

    kb = load_knowledge(default_knowledge_path())
    base = make_plant(kb, "ClMass", elements=elements)
    fs = 2.56 * float(modal_response(base.spec, 4).freq_hz[-1])
    force = np.random.default_rng(0).standard_normal(int(10 * fs))
    times = []
    for _ in range(repeats):
        plant = Plant(base.frame, base.spec, MomentPair(0.02, 0.1), [MomentRate(0.02, 0.1, 1.0)], {})
        t0 = time.process_time()
        simulate_plant(plant, force, fs)
        times.append(time.process_time() - t0)
    cpu = float(np.median(times))
    return {
        "elements": elements,
        "fs": fs,
        "samples": len(force),
        "cpu_seconds": cpu,
        "goal": f"simulate a {elements}-element moment-rate plant in <= {GOAL_SIMULATE_CPU:g} s CPU",
        "measured": cpu,
        "met": cpu <= GOAL_SIMULATE_CPU,
        "reason": "" if cpu <= GOAL_SIMULATE_CPU else f"{cpu / GOAL_SIMULATE_CPU:.2f}x the goal",
    }


def _fine_knowledge(folder: Path, elements: int) -> Path:
    text = (ROOT / "knowledge" / "beams.toml").read_text()
    path = folder / f"beams_{elements}.toml"
    path.write_text(text.replace("elements = 20", f"elements = {elements}", 1))
    return path


def identify_times(elements: int, repeats: int) -> dict:
    """CPU seconds of cold identifications (run in the tree on sys.path)."""
    from cmr_kb.identify import identify_model
    from cmr_kb.kb import DiscriminationNet, load_knowledge
    from cmr_kb.modal import ModalPacket
    from cmr_kb.structures import clear_response_cache, modal_response, spec_for_frame

    with tempfile.TemporaryDirectory() as folder:
        kb = load_knowledge(_fine_knowledge(Path(folder), elements))
    net = DiscriminationNet.from_knowledge(kb)
    rng = np.random.default_rng(0)
    sensors = tuple(kb.slot_values("ClMass")["sensors_x"])
    r = modal_response(spec_for_frame(kb, "ClMass"), kb.header.modes, sensors)
    packet = ModalPacket(
        omega=r.omega * rng.uniform(0.98, 1.02, len(r.omega)),
        shapes=r.shapes * rng.uniform(0.98, 1.02, r.shapes.shape),
        sensors_x=sensors,
    )
    out = {}
    for search in ("best-first", "astar"):
        times, result = [], None
        for _ in range(repeats):
            clear_response_cache()
            t0 = time.process_time()
            result = identify_model(kb, packet, search, net=net)
            times.append(time.process_time() - t0)
        out[search] = {
            "cpu_seconds": float(np.median(times)),
            "model": result.model,
            "evaluations": result.evaluations,
            "J": result.J,
        }
    return out


def _in_tree(tree: Path, elements: int, repeats: int) -> dict:
    env = dict(os.environ, PYTHONPATH=str(tree))
    code = (
        f"import json, sys; sys.path.insert(0, {str(tree)!r}); sys.path.insert(1, {str(ROOT / 'benchmarks')!r}); "
        f"import fe; print(json.dumps(fe.identify_times({elements}, {repeats})))"
    )
    done = subprocess.run([sys.executable, "-c", code], env=env, cwd=tree, capture_output=True, text=True, check=True)
    return json.loads(done.stdout.strip().splitlines()[-1])


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--elements", type=int, nargs="+", default=[20, 40, 80, 120, 160])
    parser.add_argument("--repeats", type=int, default=9)
    parser.add_argument("--identify-elements", type=int, default=160)
    parser.add_argument(
        "--baseline",
        type=Path,
        default=None,
        help="another source tree to time identification with, alternating with this one",
    )
    parser.add_argument("--rounds", type=int, default=3, help="alternating rounds with --baseline (default 3)")
    parser.add_argument("--shift", action="store_true", help="also the shift of held beams and simulate at 2000")
    parser.add_argument("--json", action="store_true", help="print JSON (the default output)")
    args = parser.parse_args(argv)
    if min(args.elements) < 2 or args.repeats < 1 or args.identify_elements < 2:
        print("fe.py: --elements and --identify-elements must be >= 2, --repeats >= 1", file=sys.stderr)
        return 2
    if args.baseline is not None and not (args.baseline / "cmr_kb").is_dir():
        print(f"fe.py: --baseline {args.baseline}: no cmr_kb package there", file=sys.stderr)
        return 2
    sys.path.insert(0, str(ROOT))
    from cmr_kb.structures.modal import SPARSE_FROM_ELEMENTS
    from cmr_kb.threads import single_blas_thread

    out: dict = {
        "machine": f"{os.cpu_count()} cores, load {os.getloadavg()[0]:.1f}",
        "sparse_from_elements": SPARSE_FROM_ELEMENTS,
    }
    with single_blas_thread():
        out["solve"] = solve_sweep(args.elements, args.repeats)
        if args.shift:
            out["shift"] = shift_rows([160, 320, 2000], max(3, args.repeats // 3))
            out["simulate"] = simulate_row(2000, 3)
    if args.baseline is None:
        out["identify"] = {
            "elements": args.identify_elements,
            "this_tree": identify_times(args.identify_elements, args.repeats),
        }
    else:
        runs: dict[str, list[dict]] = {"baseline": [], "this_tree": []}
        for _ in range(args.rounds):
            runs["baseline"].append(_in_tree(args.baseline.resolve(), args.identify_elements, args.repeats))
            runs["this_tree"].append(_in_tree(ROOT, args.identify_elements, args.repeats))
        ident: dict = {"elements": args.identify_elements, "baseline_tree": str(args.baseline)}
        for search in ("best-first", "astar"):
            base = float(np.median([r[search]["cpu_seconds"] for r in runs["baseline"]]))
            mine = float(np.median([r[search]["cpu_seconds"] for r in runs["this_tree"]]))
            same = all(b[search]["model"] == t[search]["model"] for b, t in zip(runs["baseline"], runs["this_tree"]))
            j_diff = max(
                abs(b[search]["J"] - t[search]["J"]) / max(abs(b[search]["J"]), 1e-300)
                for b, t in zip(runs["baseline"], runs["this_tree"])
            )
            speedup = base / mine
            ident[search] = {
                "baseline_cpu_seconds": base,
                "cpu_seconds": mine,
                "speedup": speedup,
                "same_model": same,
                "J_rel_diff": j_diff,
                "goal": f">= {GOAL_SPEEDUP:g}x faster than the baseline",
                "measured": speedup,
                "met": speedup >= GOAL_SPEEDUP,
                "reason": ""
                if speedup >= GOAL_SPEEDUP
                else "see solve: the reduction and eigen-solve shares left at this mesh",
            }
        out["identify"] = ident
    print(json.dumps(out, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
