"""CPU time of the default loop scenario, and of one adaptive cycle against the first-mode period.

    python benchmarks/loop.py --json

``scenario_cpu_s``: process time of ``cmr-kb run`` on the default scenario (the SISO
sequence, every method, the study), the goal being under 60 s on a 2-core machine.

``cycle_s``: CPU time of the one ``Monitor.process`` call that, after two suspicious
packets of a changed plant (the scenario's second form), identifies the new form,
designs its gain (no impulse simulation) and swaps; the median of --repeats fresh
monitors (``cycle_wall_s``: the least wall time of the same calls).  Its parts are
timed alone on that packet: ``identify_s`` (best-first model identification, as the
monitor runs it) and ``design_s`` (``design_controller`` without simulation).

``verify_actual_s``: the closing of the gain around the "actual" plant, the family
meshed 4x finer with all its modes (FE solve, the 320-state closed loop's eigenvalues
and the open loop's), which ``DesignReport`` computes on first use.  The actual plant
is a simulation's truth that a real controller never sees, so it is not part of
packet -> identify -> design: the monitor's design step no longer asks for it (it did,
for a log field, 35-47 ms of every cycle), and the loop verifies each gain on the
plant it enters instead (``actual_stable`` of its ``gain_active`` events).

``cycle_signals_s``: from a window of sensor data to a gain: one 5 s window of the
loop's own closed-loop signals (``signals_siso`` with its second form, ClMass, from
t = 0 under the initial controller: 7 velocity sensors with 5% noise, the measured
force and the controller's command at 500 Hz), OKID/ERA and the packet
(``cmr_kb.loop.signals.signal_packet``), model identification and the design; the
median of --repeats, the simulation of the window not timed.

``first_mode_period_s``: T1 = 2 pi / omega_1 of the shipped cantilever (ClFree of the
shipped knowledge file), with the ratios ``cycle_over_T1`` (goal <= 0.1) and
``cycle_signals_over_T1`` (goal <= 0.5); ``goals`` gives each with ``goal``, ``measured``,
``met`` and, when not met, a ``reason`` made from the measured parts.

The library runs a design and a modal analysis with one BLAS thread (``cmr_kb.threads``) unless
OMP_NUM_THREADS, OPENBLAS_NUM_THREADS or MKL_NUM_THREADS is set: run with
``OPENBLAS_NUM_THREADS=2`` for the default thread pool of a 2-core machine.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import statistics
import sys
import time

import numpy as np

from cmr_kb.control import design_controller
from cmr_kb.identify import identify_model
from cmr_kb.kb import DiscriminationNet
from cmr_kb.loop import default_scenario_path, load_scenario, run_scenario, study
from cmr_kb.loop.runner import design_options
from cmr_kb.modal import ModalPacket
from cmr_kb.rules import Monitor
from cmr_kb.structures import modal_response, solve_modes, spec_for_frame

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from _timing import cpu_median  # noqa: E402


def _cycle(loaded, seed: int) -> tuple[float, float, ModalPacket]:
    """CPU and wall time of the swapping Monitor.process call, and its packet."""
    s = loaded.scenario
    kb = loaded.kb
    options = design_options(s)
    G0 = design_controller(kb, s.controller.initial_model, simulate=False, **options).G
    changed = s.configuration[1]
    spec = spec_for_frame(kb, changed.frame, changed.overrides)
    r = modal_response(spec, kb.header.modes)
    exact = ModalPacket.from_response(r.omega, r.shapes, spec.sensors_x)
    rng = np.random.default_rng(seed)
    monitor = Monitor(kb, s.controller.initial_model, G=G0, design_options=options)
    t = 0.0
    while True:
        packet = exact.with_noise(s.packets.noise, rng)
        t += s.packets.period_s
        c0, t0 = time.process_time(), time.perf_counter()
        monitor.process(packet, t)
        cpu, elapsed = time.process_time() - c0, time.perf_counter() - t0
        if monitor.swaps:
            return cpu, elapsed, packet
        if t > 100:
            raise RuntimeError("the monitor never swapped")


def cycle_parts(loaded, packet: ModalPacket, repeats: int) -> dict:
    """The identification and the design of the cycle, each alone on the swapping packet."""
    kb, s = loaded.kb, loaded.scenario
    options = design_options(s)
    net = DiscriminationNet.from_knowledge(kb)
    identify_s, result = cpu_median(lambda: identify_model(kb, packet, "best-first", net=net), repeats)
    design_s, report = cpu_median(lambda: design_controller(kb, result.model, simulate=False, **options), repeats)

    def verify_actual():
        fresh = dataclasses.replace(report)  # a copy without the report's cached actual-plant figures
        return fresh.plant_loop.stable, fresh.plant_open_loop

    verify_s, (stable, _) = cpu_median(verify_actual, repeats)
    return {
        "identified": result.model,
        "identify_s": identify_s,
        "design_s": design_s,
        "verify_actual_s": verify_s,
        "actual_stable": stable,
        "plant_states": int(report.plant.A.shape[0]),
        "design_states": int(report.design.A.shape[0]),
    }


def _goal(name: str, measured: float, goal: float, parts: dict[str, float], T1: float) -> dict:
    """A goal of issue 12 as ``goal``, ``measured``, ``met`` and, when missed, the ``reason`` in numbers."""
    out = {"goal": f"{name} <= {goal:g}", "measured": round(measured, 4), "met": measured <= goal}
    if not out["met"]:
        total = sum(parts.values())
        largest = max(parts, key=parts.__getitem__)
        out["reason"] = (
            f"{name} = {measured:.3g} (T1 = {T1 * 1e3:.0f} ms); the parts: "
            + ", ".join(f"{k} {v * 1e3:.1f} ms" for k, v in parts.items())
            + f"; the largest, {largest}, is {parts[largest] / total:.0%} of them, "
            f"and alone {parts[largest] / T1:.3g} T1"
        )
    return out


def loop_window(scenario: str = "signals_siso") -> tuple:
    """One 5 s window of the loop's own signals on the scenario's second form (ClMass), under the
    initial controller: the arguments the loop hands to ``signal_packet``, and the loaded scenario."""
    import cmr_kb.loop.signals as signals_module
    from cmr_kb.loop import parse_scenario, shipped_scenarios_dir

    path = shipped_scenarios_dir() / f"{scenario}.toml"
    text = path.read_text()
    first, second = (
        text.index("[[configuration]]"),
        text.index("[[configuration]]", text.index("[[configuration]]") + 1),
    )
    third = text.index("[[configuration]]", second + 1)
    # The second form from t = 0, for one window.
    body = text[second:third].replace("t = 12.0", "t = 0.0")
    text = text[:first] + body + text[text.index("[controller]") :]
    window = parse_scenario(text.replace("duration = 48.0", "duration = 5.002"), path)
    seen = []
    original = signals_module.signal_packet
    signals_module.signal_packet = lambda *a, **k: seen.append((a, k)) or original(*a, **k)
    try:
        run_scenario(window, methods=["fixed"])
    finally:
        signals_module.signal_packet = original
    return seen[0], window


def signals_cycle(loaded, repeats: int) -> dict:
    """A 5 s window of the loop's closed-loop signals -> OKID/ERA -> packet -> identification -> design."""
    from cmr_kb.loop.signals import signal_packet

    (args, kwargs), window = loop_window()
    kb, s = loaded.kb, loaded.scenario
    options = design_options(s)
    net = DiscriminationNet.from_knowledge(kb)
    parts: dict[str, list[float]] = {"era_modal_s": [], "identify_s": [], "design_s": []}
    total = []
    model = None
    for _ in range(repeats):
        c0 = time.process_time()
        made = signal_packet(*args, **kwargs)
        c1 = time.process_time()
        if made.packet is None:
            raise RuntimeError(f"no packet from the window: {made.reason}")
        result = identify_model(kb, made.packet, "best-first", net=net)
        c2 = time.process_time()
        design_controller(kb, result.model, simulate=False, **options)
        c3 = time.process_time()
        model = result.model
        parts["era_modal_s"].append(c1 - c0)
        parts["identify_s"].append(c2 - c1)
        parts["design_s"].append(c3 - c2)
        total.append(c3 - c0)
    return {
        "cycle_signals_s": statistics.median(total),
        "samples": len(args[1]),
        "fs": args[0],
        "window_s": len(args[1]) / args[0],
        "sensors": len(args[3]),
        "true_form": window.scenario.configuration[0].frame,
        "identified": model,
        **{k: statistics.median(v) for k, v in parts.items()},
    }


def first_mode_period(kb) -> float:
    """T1 [s] of the shipped cantilever (ClFree)."""
    return float(2 * np.pi / solve_modes(spec_for_frame(kb, "ClFree"), 1).omega[0])


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", default=str(default_scenario_path()))
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--json", action="store_true", help="print JSON (the default output)")
    parser.add_argument("--no-scenario", action="store_true", help="skip the scenario run (the cycles only)")
    args = parser.parse_args(argv)
    loaded = load_scenario(args.scenario)
    out: dict = {"scenario": loaded.name}
    if not args.no_scenario:
        cpu0, wall0 = time.process_time(), time.perf_counter()
        result = study(run_scenario(loaded))
        cpu, wall = time.process_time() - cpu0, time.perf_counter() - wall0
        out.update(
            {
                "methods": list(result.results),
                "simulated_s": loaded.scenario.duration,
                "scenario_cpu_s": round(cpu, 3),
                "scenario_wall_s": round(wall, 3),
                "goal_cpu_s": 60.0,
            }
        )
    # One cycle per seed (a fresh monitor each time); a first one, not counted, pays for imports and caches.
    _cycle(loaded, 1000)
    cycles = [_cycle(loaded, seed) for seed in range(args.repeats)]
    T1 = first_mode_period(loaded.kb)
    cycle_s = statistics.median(c[0] for c in cycles)
    signals = signals_cycle(loaded, args.repeats)
    parts = cycle_parts(loaded, cycles[0][2], args.repeats)
    out.update(
        {
            "cycle_s": round(cycle_s, 4),
            "verify_actual_s": round(parts["verify_actual_s"], 4),
            "cycle_wall_s": round(min(c[1] for c in cycles), 4),
            "cycle_wall_s_max": round(max(c[1] for c in cycles), 4),
            "cycle_parts": parts,
            "cycle_signals_s": round(signals["cycle_signals_s"], 4),
            "cycle_signals_parts": signals,
            "first_mode_period_s": round(T1, 4),
            "cycle_over_T1": round(cycle_s / T1, 3),
            "goal_cycle_over_T1": 0.1,
            "cycle_signals_over_T1": round(signals["cycle_signals_s"] / T1, 3),
            "goal_cycle_signals_over_T1": 0.5,
            "goals": {
                "cycle": _goal(
                    "cycle_s / first_mode_period_s",
                    cycle_s / T1,
                    0.1,
                    {
                        "identify_s": parts["identify_s"],
                        "design_s": parts["design_s"],
                        "monitor_rest_s": max(cycle_s - parts["identify_s"] - parts["design_s"], 0.0),
                    },
                    T1,
                ),
                "cycle_signals": _goal(
                    "cycle_signals_s / first_mode_period_s",
                    signals["cycle_signals_s"] / T1,
                    0.5,
                    {k: signals[k] for k in ("era_modal_s", "identify_s", "design_s")},
                    T1,
                ),
            },
            "blas_threads_env": {
                k: v for k in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS") if (v := os.environ.get(k))
            },
        }
    )
    print(json.dumps(out, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
