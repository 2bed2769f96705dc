"""The monitor's per-packet cost: throughput, scaling with the model space, memory (issue 12).

    python benchmarks/monitor.py --json [--packets 3000] [--memory-packets 1000,10000,30000]

Every time is CPU time (``time.process_time``) unless its name says wall; sections
measured against each other run interleaved in one process, so their ratio holds
under a shared machine's load even when the absolute figures do not.

``throughput`` (the shipped knowledge file): ``steady``, --packets noisy packets (10%
uniform multiplicative noise, Sec. VI) of an unchanged ClMass; ``changes``, the same
number of packets from a plant whose form changes every --change-every packets
(ClFree, ClMass, ClSprg, Supported, ClMassLg, PinFree, in turn), so that the rules
identify, design and swap (``work_s`` is the part spent in identification and design).
Each reports packets per second of CPU time and the part of a packet spent inside
experta (``experta_ms_per_packet``: the Rete network's propagation of fact changes and
the agenda's update, everything the engine does besides calling our rules' bodies).

``scaling``: per-packet CPU time of two streams monitored from ClFree, on the shipped
file (12 models) and on the 1,099-model finite-element space of ``benchmarks/search.py
--fe-payloads 12`` (its generator, ``fe_knowledge_file``), the median of --repeats
interleaved runs, with the ratio: ``steady``, an unchanged ClFree (no identification, so
the model count hardly enters), and ``identifying``, a plant whose boundary configuration
changes every --change-every packets among the five configurations both spaces hold
(ClFree, ClSprg, Supported, PinFree, ClSupp), so that each change is identified by a
search of the space, designed for and swapped.  The goal is judged on ``identifying``.

``memory``: tracemalloc's current and peak size of one monitor logging to a file (the
event log streams every event to its sink and keeps a bounded window in memory).  The
window (10,000 events, about two a packet) first fills: the counts of --memory-packets
are packets *after* the window is full, so the slope between the last two (bytes per
packet) is the growth of a monitor in its steady state, and the size it gives at
1,000,000 packets is the claim measured.  Before the window is full, memory grows by the
window's events by design.  --sections runs a part.

``goals``: each goal of issue 12 with ``goal``, ``measured``, ``met`` and, when it is not
met, ``reason`` (built from the measurement).
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import tempfile
import time
import tracemalloc
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
sys.path.insert(0, str(Path(__file__).resolve().parent))

from search import fe_knowledge_file  # noqa: E402

from cmr_kb.kb import default_knowledge_path, load_knowledge  # noqa: E402
from cmr_kb.modal import ModalPacket  # noqa: E402
from cmr_kb.rules import EventLog, Monitor  # noqa: E402
from cmr_kb.structures import modal_response, spec_for_frame  # noqa: E402

CHANGES = ("ClFree", "ClMass", "ClSprg", "Supported", "ClMassLg", "PinFree")


def source(kb, frame: str) -> ModalPacket:
    """The exact packet of ``frame`` at its own sensors."""
    spec = spec_for_frame(kb, frame)
    r = modal_response(spec, kb.header.modes)
    return ModalPacket.from_response(r.omega, r.shapes, spec.sensors_x)


class ExpertaClock:
    """CPU time spent inside experta by one engine: its Rete propagation and agenda update.

    ``get_activations`` passes the fact changes since its last call through the Rete
    network; ``strategy.update_agenda`` sorts the activations it returns into the agenda.
    The engine calls both on itself (and the monitor calls them directly), so wrapping the
    instance's attributes counts every call, and nothing of the rules' own bodies.
    """

    def __init__(self, engine):
        self.seconds = 0.0
        inner_changes, inner_agenda = engine.get_activations, engine.strategy.update_agenda

        def get_activations():
            t0 = time.process_time()
            try:
                return inner_changes()
            finally:
                self.seconds += time.process_time() - t0

        def update_agenda(agenda, added, removed):
            t0 = time.process_time()
            try:
                return inner_agenda(agenda, added, removed)
            finally:
                self.seconds += time.process_time() - t0

        engine.get_activations = get_activations
        engine.strategy.update_agenda = update_agenda


def timed_monitor(monitor: Monitor) -> dict:
    """Wrap the monitor's identification and design so their CPU time is counted apart."""
    spent = {"work_s": 0.0}
    for name in ("_identify", "_identify_parameters", "_design"):
        inner = getattr(monitor, name)

        def wrapped(*args, _inner=inner, **kwargs):
            t0 = time.process_time()
            try:
                return _inner(*args, **kwargs)
            finally:
                spent["work_s"] += time.process_time() - t0

        setattr(monitor, name, wrapped)
    return spent


def run_stream(kb, model: str, packets, warmup: int = 20) -> dict:
    """CPU time of a fresh monitor over ``packets`` (after ``warmup`` untimed ones)."""
    monitor = Monitor(kb, model)
    for i, packet in enumerate(packets[:warmup]):
        monitor.process(packet, t=float(i))
    clock = ExpertaClock(monitor.engine)
    spent = timed_monitor(monitor)
    timed = packets[warmup:]
    t0, w0 = time.process_time(), time.perf_counter()
    for i, packet in enumerate(timed, start=warmup):
        monitor.process(packet, t=float(i))
    cpu, wall = time.process_time() - t0, time.perf_counter() - w0
    n = len(timed)
    return {
        "packets": n,
        "cpu_s": cpu,
        "wall_s": wall,
        "packets_per_second": n / cpu,
        "ms_per_packet": 1e3 * cpu / n,
        "experta_ms_per_packet": 1e3 * clock.seconds / n,
        "experta_fraction": clock.seconds / cpu,
        "work_s": spent["work_s"],
        "ms_per_packet_without_work": 1e3 * (cpu - spent["work_s"]) / n,
        "identifications": monitor.identifications,
        "swaps": monitor.swaps,
    }


def throughput(kb, packets: int, change_every: int, seed: int) -> dict:
    rng = np.random.default_rng(seed)
    steady_source = source(kb, "ClMass")
    steady = [steady_source.with_noise(0.10, rng) for _ in range(packets + 20)]
    sources = [source(kb, f) for f in CHANGES]
    changing = [sources[(i // change_every) % len(sources)].with_noise(0.10, rng) for i in range(packets + 20)]
    return {
        "steady": {"model": "ClMass", **run_stream(kb, "ClMass", steady)},
        "changes": {"model": "ClFree", "change_every": change_every, **run_stream(kb, "ClFree", changing)},
    }


SHARED_CONFIGURATIONS = ("ClFree", "ClSprg", "Supported", "PinFree", "ClSupp")


def scaling(small, large, packets: int, repeats: int, seed: int, change_every: int) -> dict:
    rng = np.random.default_rng(seed)
    base = source(small, "ClFree")
    sources = [source(small, f) for f in SHARED_CONFIGURATIONS]
    streams = {
        "steady": [base.with_noise(0.10, rng) for _ in range(packets + 20)],
        "identifying": [sources[(i // change_every) % len(sources)].with_noise(0.10, rng) for i in range(packets + 20)],
    }
    out: dict = {"repeats": repeats, "change_every": change_every}
    for name, stream in streams.items():
        runs: dict[str, list[dict]] = {"small": [], "large": []}
        pair = (("small", small), ("large", large))
        for i in range(repeats):  # interleaved, so both see the same load; the order alternates
            for key, kb in pair if i % 2 == 0 else pair[::-1]:
                runs[key].append(run_stream(kb, "ClFree", stream))
        part = {}
        for key, kb in (("small", small), ("large", large)):
            part[key] = {
                "models": len(kb.candidates()),
                "ms_per_packet": statistics.median(r["ms_per_packet"] for r in runs[key]),
                "experta_ms_per_packet": statistics.median(r["experta_ms_per_packet"] for r in runs[key]),
                "identifications": runs[key][-1]["identifications"],
                "swaps": runs[key][-1]["swaps"],
                "runs_ms_per_packet": [r["ms_per_packet"] for r in runs[key]],
            }
        part["ratio"] = part["large"]["ms_per_packet"] / part["small"]["ms_per_packet"]
        out[name] = part
    return out


def memory(kb, counts: list[int], seed: int) -> dict:
    """One monitor logging to a file, its traced memory at each count of packets after its
    event window is full."""
    rng = np.random.default_rng(seed)
    base = source(kb, "ClMass")
    rows = []
    with tempfile.TemporaryDirectory() as folder:
        tracemalloc.start()
        log = EventLog(Path(folder) / "events.jsonl")
        monitor = Monitor(kb, "ClMass", log=log)
        window = log.events.maxlen
        filled = 0
        t = 0.0
        while window is not None and len(log.events) < window:
            monitor.process(base.with_noise(0.10, rng), t=t)  # made on the fly: the stream is not held
            filled += 1
            t += 1.0
        done = 0
        for n in counts:
            for _ in range(done, n):
                monitor.process(base.with_noise(0.10, rng), t=t)
                t += 1.0
            done = n
            current, peak = tracemalloc.get_traced_memory()
            rows.append(
                {
                    "packets_after_window_full": n,
                    "packets": filled + n,
                    "current_bytes": current,
                    "peak_bytes": peak,
                    "events_in_memory": len(log.events),
                    "events_written": log.written,
                    "facts_in_working_memory": len(monitor.engine.facts),
                }
            )
        tracemalloc.stop()
        log.close()
    out: dict = {"runs": rows, "window_events": window, "packets_to_fill_window": filled}
    if len(rows) >= 2:
        a, b = rows[-2], rows[-1]
        # Growth of what is held (current), not of the peak, which never falls.
        slope = (b["current_bytes"] - a["current_bytes"]) / (b["packets"] - a["packets"])
        out["slope_bytes_per_packet"] = slope
        out["current_bytes_at_1e6_packets"] = b["current_bytes"] + max(slope, 0.0) * (1_000_000 - b["packets"])
    return out


def goals(out: dict) -> dict:
    result: dict = {}
    if "throughput" in out:
        result["monitor_throughput"] = throughput_goal(out["throughput"]["steady"])
    if "scaling" in out:
        result["monitor_scaling"] = scaling_goal(out["scaling"])
    if "memory" in out and "slope_bytes_per_packet" in out["memory"]:
        result["monitor_memory"] = memory_goal(out["memory"])
    return result


def throughput_goal(steady: dict) -> dict:
    experta_floor = 1e3 / steady["experta_ms_per_packet"]
    rate = steady["packets_per_second"]
    goal = {
        "goal": ">= 1,000 packets/s (CPU) on the shipped file, unchanged plant",
        "measured": rate,
        "met": rate >= 1000,
    }
    if not goal["met"]:
        goal["reason"] = (
            f"{steady['experta_ms_per_packet']:.3f} of {steady['ms_per_packet']:.3f} ms per packet "
            f"({100 * steady['experta_fraction']:.0f}%) are spent inside experta's Rete network and agenda "
            f"(about 6 fact changes per packet: a Packet and a Drift declared and retracted, the Tracker "
            f"replaced), which alone caps the monitor at {experta_floor:.0f} packets/s on this machine; "
            f"the rest (h, sensor screening, the log) is "
            f"{steady['ms_per_packet'] - steady['experta_ms_per_packet']:.3f} ms"
        )
    return goal


def scaling_goal(scaling: dict) -> dict:
    stream = scaling["identifying"]
    ratio = stream["ratio"]
    goal = {
        "goal": "per-packet cost within 1.5x from 12 to 1,000 models, on a stream that identifies",
        "measured": ratio,
        "met": ratio <= 1.5,
        "models": [stream["small"]["models"], stream["large"]["models"]],
        "identifications": [stream["small"]["identifications"], stream["large"]["identifications"]],
    }
    if not goal["met"]:
        goal["reason"] = (
            f"{stream['large']['ms_per_packet']:.3f} ms per packet at {stream['large']['models']} "
            f"models against {stream['small']['ms_per_packet']:.3f} ms at {stream['small']['models']}, "
            f"with {stream['large']['identifications']} and {stream['small']['identifications']} "
            "identifications (each a search of the space)"
        )
    return goal


def memory_goal(mem: dict) -> dict:
    last = mem["runs"][-1]
    grows = mem["slope_bytes_per_packet"]
    bounded = mem["current_bytes_at_1e6_packets"] <= 1.1 * last["current_bytes"]
    goal = {
        "goal": "bounded memory over 1,000,000 packets (the log streams to its sink)",
        "measured": {
            "current_bytes": last["current_bytes"],
            "peak_bytes": last["peak_bytes"],
            "slope_bytes_per_packet": grows,
            "current_bytes_at_1e6_packets": mem["current_bytes_at_1e6_packets"],
        },
        "met": bounded,
    }
    if not bounded:
        goal["reason"] = (
            f"what the monitor holds grows by {grows:.1f} bytes per packet between "
            f"{mem['runs'][-2]['packets']} and {last['packets']} packets"
        )
    return goal


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--packets", type=int, default=3000, help="timed packets per stream (default 3000)")
    parser.add_argument(
        "--change-every",
        type=int,
        default=100,
        help="packets between form changes in the changing stream (default 100)",
    )
    parser.add_argument("--repeats", type=int, default=3, help="interleaved runs of the scaling pair (default 3)")
    parser.add_argument(
        "--fe-payloads",
        type=int,
        default=12,
        metavar="P",
        help="the large space: 7 + 7P + 7P^2 models (default 12: 1,099)",
    )
    parser.add_argument(
        "--memory-packets",
        default="1000,10000,30000",
        help="comma-separated packet counts for the memory runs ('' to skip)",
    )
    parser.add_argument(
        "--sections",
        default="throughput,scaling,memory",
        help="which of throughput, scaling, memory to run (default all)",
    )
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--json", action="store_true", help="print JSON (the default output)")
    args = parser.parse_args(argv)
    try:
        counts = [int(float(c)) for c in args.memory_packets.split(",") if c.strip()]
    except ValueError:
        print(f"monitor.py: --memory-packets: not a list of counts: {args.memory_packets!r}", file=sys.stderr)
        return 2
    if (
        args.packets < 1
        or args.change_every < 1
        or args.repeats < 1
        or args.fe_payloads < 1
        or any(c < 1 for c in counts)
        or counts != sorted(counts)
    ):
        print(
            "monitor.py: --packets, --change-every, --repeats, --fe-payloads must be >= 1 and "
            "--memory-packets increasing counts >= 1",
            file=sys.stderr,
        )
        return 2
    sections = {s.strip() for s in args.sections.split(",") if s.strip()}
    if not sections or sections - {"throughput", "scaling", "memory"}:
        print(f"monitor.py: --sections: throughput, scaling or memory, not {args.sections!r}", file=sys.stderr)
        return 2
    small = load_knowledge(default_knowledge_path())
    out: dict = {}
    if "throughput" in sections:
        out["throughput"] = throughput(small, args.packets, args.change_every, args.seed)
    if "scaling" in sections:
        with tempfile.TemporaryDirectory() as folder:
            large = load_knowledge(fe_knowledge_file(args.fe_payloads, Path(folder)))
        out["scaling"] = scaling(small, large, args.packets, args.repeats, args.seed, args.change_every)
    if counts and "memory" in sections:
        out["memory"] = memory(small, counts, args.seed)
    out["goals"] = goals(out)
    print(json.dumps(out, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
