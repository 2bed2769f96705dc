"""A recorded stream of packets gives the same events, decisions and firings as before the
monitor's speed-up (issue 12).

The expectation, ``monitor_stream.json`` beside this file, was recorded from main's monitor
(commit e50913c, before the per-packet path was made faster; its four design events then lost
their ``plant_stable`` key, which the monitor no longer computes, issue 12) with

    python -m tests.rules.test_monitor_stream --record

The stream walks every path of the per-packet code: healthy packets, bad ones (NaN, too few
modes, low coherence) up to a probe request, a change of form identified, designed and
swapped, a second change deferred for the dwell time, a dead, a stuck and a missing sensor
and their recovery, a gross outlier, a stiffness drift that leads to parameter
identification, packets no model matches, and a knowledge file with a declarative
``hold_swap`` rule.  Every event of the log, the decisions each packet returns, the rules
that fired, the agenda each packet raised and the final working memory are compared;
numbers to 1e-9 relative (the design's own J, computed by the control layer, to 1e-6: the
BLAS builds of the CI's floors differ there by up to 6.5e-7 on larger gains).  That holds at
the numpy and scipy the expectation was recorded with (``RECORDED_WITH``); at other versions
numbers are compared to 1e-5: at the CI's floors (numpy 2.0, scipy 1.13) the parameter fit of
the stiffness drift lands 1.13e-6 from the recorded EI (a least-squares optimum within its
tolerance), and the h and residuals after it follow; events, decisions and firings stay exact.
"""

from __future__ import annotations

import dataclasses
import json
import math
import sys
from pathlib import Path

import numpy as np

from cmr_kb.kb import load_knowledge
from cmr_kb.measure import ModalPacket
from cmr_kb.rules import EventLog, Monitor
from cmr_kb.structures import modal_response, spec_for_frame

HERE = Path(__file__).resolve().parent
EXPECTED = HERE / "monitor_stream.json"
BEAMS = HERE.parents[1] / "knowledge" / "beams.toml"
HOLD = HERE / "knowledge" / "hold_while_bad.toml"


def _source(kb, frame, **overrides):
    spec = spec_for_frame(kb, frame, overrides)
    r = modal_response(spec, kb.header.modes)
    return ModalPacket.from_response(r.omega, r.shapes, spec.sensors_x)


def _with_column(packet: ModalPacket, j: int, column) -> ModalPacket:
    shapes = np.array(packet.shapes, float)
    shapes[:, j] = column
    return ModalPacket(omega=packet.omega, shapes=shapes, sensors_x=packet.sensors_x)


def _without_sensor(packet: ModalPacket, j: int) -> ModalPacket:
    keep = [k for k in range(len(packet.sensors_x)) if k != j]
    return ModalPacket(omega=packet.omega, shapes=np.asarray(packet.shapes)[:, keep],
                       sensors_x=tuple(packet.sensors_x[k] for k in keep))


def shipped_stream(kb):
    """(t, packet) of the shipped knowledge file's stream, 1 s apart unless said."""
    rng = np.random.default_rng(12)
    free, mass, sprg = _source(kb, "ClFree"), _source(kb, "ClMass"), _source(kb, "ClSprg")
    weak = _source(kb, "ClFree", EI=0.5 * 7.875)
    out = []
    t = 0.0

    def emit(packet, dt=1.0):
        nonlocal t
        out.append((t, packet))
        t += dt

    for _ in range(4):
        emit(free.with_noise(0.10, rng))
    emit({"frequencies_hz": [2.4, float("nan")]})
    emit({"frequencies_hz": [2.4]})
    emit({"frequencies_hz": [2.4, 15.0, 40.0, 80.0], "coherence": 0.3})
    for _ in range(2):
        emit(free.with_noise(0.10, rng))
    for _ in range(6):
        emit(mass.with_noise(0.10, rng), dt=0.5)
    for _ in range(6):  # a second change within the dwell time: the design waits
        emit(sprg.with_noise(0.10, rng), dt=0.5)
    for _ in range(2):  # sensor 3 dead
        emit(_with_column(sprg.with_noise(0.10, rng), 3, 0.0))
    stuck = sprg.with_noise(0.10, rng)
    emit(stuck)
    for _ in range(2):  # sensor 5 repeats the previous packet's column exactly
        emit(_with_column(sprg.with_noise(0.10, rng), 5, np.asarray(stuck.shapes)[:, 5]))
    emit(_without_sensor(sprg.with_noise(0.10, rng), 6))
    for _ in range(2):
        emit(sprg.with_noise(0.10, rng))
    emit(ModalPacket(omega=sprg.omega * 40.0, shapes=sprg.shapes, sensors_x=sprg.sensors_x))  # gross outlier
    for _ in range(2):
        emit(sprg.with_noise(0.10, rng))
    for _ in range(4):
        emit({"frequencies_hz": [1e6, 2e6, 3e6, 4e6]}, dt=10.0)
    for _ in range(3):
        emit(free.with_noise(0.10, rng), dt=10.0)
    for _ in range(5):  # half the stiffness: the form holds, the frequencies drift
        emit(weak.with_noise(0.10, rng))
    return out


def hold_stream(kb):
    rng = np.random.default_rng(5)
    free, supp = _source(kb, "ClFree"), _source(kb, "ClSupp")
    out, t = [], 0.0
    for packet in ([free.with_noise(0.10, rng) for _ in range(2)] + [supp.with_noise(0.10, rng) for _ in range(3)]
                   + [{"frequencies_hz": [2.4]}] + [supp.with_noise(0.10, rng) for _ in range(4)]):
        out.append((t, packet))
        t += 2.0
    return out


def _clean(value):
    return json.loads(json.dumps(value, default=lambda v: v.tolist() if hasattr(v, "tolist") else str(v)))


def _memory(monitor):
    facts = []
    for fact in monitor.engine.facts.values():
        data = {str(k): v for k, v in fact.as_dict().items() if not str(k).startswith("__")}
        facts.append({"type": type(fact).__name__, **data})
    return sorted((_clean(f) for f in facts), key=lambda f: json.dumps(f, sort_keys=True))


def record_run(kb, model, stream, design_options=None):
    """Everything observable of one monitor over ``stream``."""
    log = EventLog(keep=None)
    monitor = Monitor(kb, model, design_options=design_options, log=log)
    packets = []
    for t, packet in stream:
        decisions = monitor.process(packet, t)
        packets.append({"decisions": [d.to_dict() for d in decisions], "fired": list(monitor.last_fired),
                        "agenda": list(monitor.last_agenda)})
    return _clean({"events": list(log.events), "packets": packets, "memory": _memory(monitor),
                   "controller": monitor.controller.model, "identifications": monitor.identifications,
                   "swaps": monitor.swaps, "pending": None if monitor.pending is None else monitor.pending.model})


def record() -> dict:
    beams, hold = load_knowledge(BEAMS), load_knowledge(HOLD)
    # J saturates at 200 on the shipped file, its outlier bound: a lower bound lets the stream
    # reach the gross-outlier rule.
    beams = dataclasses.replace(beams, monitoring=beams.monitoring.model_copy(update={"outlier_bound": 100.0}))
    return {"shipped": record_run(beams, "ClFree", shipped_stream(beams), {"sensing": "disp-vel"}),
            "hold_while_bad": record_run(hold, "ClFree", hold_stream(hold))}


def _differences(a, b, path="", rel=1e-9):
    """Where ``a`` and ``b`` differ (numbers beyond ``rel`` relative)."""
    if isinstance(a, dict) and isinstance(b, dict):
        if set(a) != set(b):
            return [f"{path}: keys {sorted(set(a) ^ set(b))}"]
        out = []
        for k in a:
            # The design's J comes from the control layer, not the monitor (see the docstring).
            tol = 1e-6 if (k == "J" and a.get("type") == "design") else rel
            out += _differences(a[k], b[k], f"{path}.{k}", tol)
        return out
    if isinstance(a, list) and isinstance(b, list):
        if len(a) != len(b):
            return [f"{path}: {len(a)} items against {len(b)}"]
        return [d for i, (x, y) in enumerate(zip(a, b)) for d in _differences(x, y, f"{path}[{i}]", rel)]
    if isinstance(a, float) or isinstance(b, float):
        if isinstance(a, (int, float)) and isinstance(b, (int, float)) and not isinstance(a, bool) \
                and not isinstance(b, bool) and (math.isclose(a, b, rel_tol=rel, abs_tol=1e-300)
                                                 or (math.isnan(a) and math.isnan(b))):
            return []
    elif a == b:
        return []
    return [f"{path}: {a!r} against {b!r}"]


#: The versions the expectation was recorded with (/work/venv of the session that recorded it).
RECORDED_WITH = {"numpy": "2.4.6", "scipy": "1.17.1"}


def _tolerance() -> float:
    import numpy
    import scipy

    return 1e-9 if {"numpy": numpy.__version__, "scipy": scipy.__version__} == RECORDED_WITH else 1e-5


def test_a_recorded_stream_gives_the_same_events_decisions_and_firings():
    expected = json.loads(EXPECTED.read_text())
    got = record()
    # The stream does reach the paths it is meant to (so the comparison means something).
    kinds = {e.get("kind") or e["type"] for e in got["shipped"]["events"]}
    assert {"request_probe", "swap", "defer_swap", "sensor_fault", "sensor_recovered", "hold_outlier",
            "request_parameter_identification", "outside_model_space"} <= kinds, kinds
    assert {"hold_swap_on", "hold_swap_off"} <= {e.get("kind") for e in got["hold_while_bad"]["events"]}
    problems = _differences(got, expected, rel=_tolerance())
    assert not problems, "\n".join(problems[:20])


if __name__ == "__main__":
    if sys.argv[1:] == ["--record"]:
        EXPECTED.write_text(json.dumps(record(), indent=1) + "\n")
        print(f"wrote {EXPECTED}")
