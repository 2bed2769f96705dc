"""A recorded stream of packets gives the same events, decisions and firings as recorded.

The expectation, ``monitor_stream.json`` beside this file, was recorded with

    python -m tests.rules.test_monitor_stream --record

The stream walks every path of the per-packet code: healthy packets, bad ones (NaN, too few
modes, low coherence) up to a probe request, a change of form identified, designed and
swapped, a second change deferred for the dwell time, a dead, a stuck and a missing sensor
and their recovery, a gross outlier, a stiffness drift that leads to parameter
identification, packets no model matches, and a knowledge file with a declarative
``hold_swap`` rule.  Every event of the log, the decisions each packet returns, the rules
that fired, the agenda each packet raised and the final working memory are compared:
event types and kinds, decisions, rules, models, counts, flags and texts exactly, numbers
at the tolerances derived in ``stream_tolerances`` from the conditioning of what computes
them, so that the comparison holds on any BLAS build.
"""

from __future__ import annotations

import dataclasses
import json
import math
import sys
from pathlib import Path

import numpy as np

from cmr_kb.identify.parameters import REGULARIZATION_WEIGHT
from cmr_kb.kb import load_knowledge
from cmr_kb.modal import ModalPacket
from cmr_kb.rules import EventLog, Monitor
from cmr_kb.structures import modal_response, spec_for_frame

from ..roundoff import Perturbation

HERE = Path(__file__).resolve().parent
EXPECTED = HERE / "monitor_stream.json"
BEAMS = HERE.parents[1] / "knowledge" / "beams.toml"
HOLD = HERE / "knowledge" / "hold_while_bad.toml"


def _source(kb, frame, perturb, **overrides):
    """The modes of ``frame`` as a packet, the numbers a BLAS build computes (perturbed under
    --perturb-ulps: the noisy packets, the stuck sensor's repeats included, follow from them)."""
    spec = spec_for_frame(kb, frame, overrides)
    r = modal_response(spec, kb.header.modes)
    return ModalPacket.from_response(perturb(r.omega), perturb(r.shapes), spec.sensors_x)


def _with_column(packet: ModalPacket, j: int, column) -> ModalPacket:
    shapes = np.array(packet.shapes, float)
    shapes[:, j] = column
    return ModalPacket(omega=packet.omega, shapes=shapes, sensors_x=packet.sensors_x)


def _without_sensor(packet: ModalPacket, j: int) -> ModalPacket:
    keep = [k for k in range(len(packet.sensors_x)) if k != j]
    return ModalPacket(
        omega=packet.omega,
        shapes=np.asarray(packet.shapes)[:, keep],
        sensors_x=tuple(packet.sensors_x[k] for k in keep),
    )


def shipped_stream(kb, perturb=Perturbation()):
    """(t, packet) of the shipped knowledge file's stream, 1 s apart unless said."""
    rng = np.random.default_rng(12)
    free, mass, sprg = _source(kb, "ClFree", perturb), _source(kb, "ClMass", perturb), _source(kb, "ClSprg", perturb)
    weak = _source(kb, "ClFree", perturb, EI=0.5 * 7.875)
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


def hold_stream(kb, perturb=Perturbation()):
    rng = np.random.default_rng(5)
    free, supp = _source(kb, "ClFree", perturb), _source(kb, "ClSupp", perturb)
    out, t = [], 0.0
    for packet in (
        [free.with_noise(0.10, rng) for _ in range(2)]
        + [supp.with_noise(0.10, rng) for _ in range(3)]
        + [{"frequencies_hz": [2.4]}]
        + [supp.with_noise(0.10, rng) for _ in range(4)]
    ):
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
        packets.append(
            {
                "decisions": [d.to_dict() for d in decisions],
                "fired": list(monitor.last_fired),
                "agenda": list(monitor.last_agenda),
            }
        )
    return _clean(
        {
            "events": list(log.events),
            "packets": packets,
            "memory": _memory(monitor),
            "controller": monitor.controller.model,
            "identifications": monitor.identifications,
            "swaps": monitor.swaps,
            "retunes": monitor.retunes,
            "pending": None if monitor.pending is None else monitor.pending.model,
        }
    )


def knowledge():
    """The two model spaces of the streams: the shipped file, and the one with the declarative rule."""
    beams, hold = load_knowledge(BEAMS), load_knowledge(HOLD)
    # J saturates at 200 on the shipped file, its outlier bound: a lower bound lets the stream
    # reach the gross-outlier rule.
    beams = dataclasses.replace(beams, monitoring=beams.monitoring.model_copy(update={"outlier_bound": 100.0}))
    return {"shipped": beams, "hold_while_bad": hold}


def record(perturb=Perturbation()) -> dict:
    kbs = knowledge()
    return {
        "shipped": record_run(
            kbs["shipped"], "ClFree", shipped_stream(kbs["shipped"], perturb), {"sensing": "disp-vel"}
        ),
        "hold_while_bad": record_run(kbs["hold_while_bad"], "ClFree", hold_stream(kbs["hold_while_bad"], perturb)),
    }


#: The stopping tolerance of identify_parameters' least-squares fit on the relative decrease of its cost.
FIT_FTOL = 1e-12
EPS = float(np.finfo(float).eps)


def stream_tolerances(kb, run) -> tuple[float, float, float | None]:
    """(before, after, t_fit): the relative tolerance of the numbers of ``run`` (the expected
    record of one stream) before its first parameter fit and from it on, and that fit's time.

    Before: every number (h, J of a search or a design, frequency residuals) is computed
    from the model's modes, which the shifted inverse eigenproblem gives to a relative
    error of eps (w_n / w_1)^2 for mode n (its dominant eigenvalue is the first mode's).
    J's normalized frequency error e_i = w_i/w~_i - w~_i/w_i turns a relative error d of w~_i
    into 2 d, so its sum of squares over N modes moves by at most 4 d N / max|e_i| relative,
    and a shape term 1 - MAC by 2 d / sqrt(1 - MAC): below 1e3 d for packets with 10% noise
    (max|e_i| ~ 0.1, 1 - MAC ~ 1e-3); residuals near 0 move by d absolute.  A design's J is
    stationary in the gain, so its stopping tolerance enters only squared.  Hence
    eps kappa 1e3, kappa the largest (w_n / w_1)^2 of the file's models (1.9e3: 4e-10).

    After: the fit fixes sqrt(EI / rhoA), which the frequencies see; EI and rhoA apart only
    the Tikhonov term holds, a curvature of w_reg in the parameters scaled by their priors.
    Least squares cannot tell apart points whose costs differ by less than FIT_FTOL times
    the cost F = J / 2, a region reaching sqrt(2 FIT_FTOL F / w_reg) = sqrt(FIT_FTOL J / w_reg)
    along that direction: relative to a parameter, times prior / value (9e-5 for the
    stream's drift).  The numbers that follow from the fitted parameters (h, residuals, the
    redesign's J) move with them by no more than the parameters do.
    """
    kappa = max(
        float((w[-1] / w[0]) ** 2)
        for w in (modal_response(spec_for_frame(kb, frame, {}), kb.header.modes).omega for frame in kb.candidates())
    )
    before = EPS * kappa * 1e3
    fits = [e for e in run["events"] if e["type"] == "identification" and e["parameters"]]
    if not fits:
        return before, before, None
    fit = fits[0]
    prior = kb.slot_values(fit["model"])
    reach = math.sqrt(FIT_FTOL * fit["J"] / REGULARIZATION_WEIGHT)
    after = max(reach * float(prior[k]) / v for k, v in fit["parameters"].items())
    return before, max(before, after), fit["t"]


def _differences(a, b, path, rel):
    """Where ``a`` and ``b`` differ: anything but a float exactly, floats beyond ``rel``
    relative (and ``rel`` absolute: residuals and J are dimensionless, some near 0)."""
    if isinstance(a, dict) and isinstance(b, dict):
        if set(a) != set(b):
            return [f"{path}: keys {sorted(set(a) ^ set(b))}"]
        return [d for k in a for d in _differences(a[k], b[k], f"{path}.{k}", rel)]
    if isinstance(a, list) and isinstance(b, list):
        if len(a) != len(b):
            return [f"{path}: {len(a)} items against {len(b)}"]
        return [d for i, (x, y) in enumerate(zip(a, b)) for d in _differences(x, y, f"{path}[{i}]", rel)]
    if isinstance(a, float) or isinstance(b, float):
        if (
            isinstance(a, (int, float))
            and isinstance(b, (int, float))
            and not isinstance(a, bool)
            and not isinstance(b, bool)
            and (math.isclose(a, b, rel_tol=rel, abs_tol=rel) or (math.isnan(a) and math.isnan(b)))
        ):
            return []
    elif a == b and type(a) is type(b):
        return []
    return [f"{path}: {a!r} against {b!r}"]


def run_differences(kb, got, expected, times):
    """Where one stream's record differs from the expected one; ``times`` are its packets' times."""
    before, after, t_fit = stream_tolerances(kb, expected)

    def tolerance(t):
        return after if t_fit is not None and t >= t_fit else before

    problems = []
    for key in set(got) | set(expected):
        if key not in got or key not in expected:
            problems.append(f".{key}: in one record only")
        elif key == "events" and len(got[key]) == len(expected[key]):
            problems += [
                d
                for i, (x, y) in enumerate(zip(got[key], expected[key]))
                for d in _differences(x, y, f".events[{i}]", tolerance(y["t"]))
            ]
        elif key == "packets" and len(got[key]) == len(expected[key]) == len(times):
            problems += [
                d
                for i, (x, y) in enumerate(zip(got[key], expected[key]))
                for d in _differences(x, y, f".packets[{i}]", tolerance(times[i]))
            ]
        else:  # the final state, and lists whose lengths already differ
            problems += _differences(got[key], expected[key], f".{key}", after)
    return problems


def test_a_recorded_stream_gives_the_same_events_decisions_and_firings(perturb):
    expected = json.loads(EXPECTED.read_text())
    got = record(perturb)
    # The stream does reach the paths it is meant to (so the comparison means something).
    kinds = {e.get("kind") or e["type"] for e in got["shipped"]["events"]}
    assert {
        "request_probe",
        "swap",
        "defer_swap",
        "sensor_fault",
        "sensor_recovered",
        "hold_outlier",
        "request_parameter_identification",
        "outside_model_space",
    } <= kinds, kinds
    assert {"hold_swap_on", "hold_swap_off"} <= {e.get("kind") for e in got["hold_while_bad"]["events"]}
    kbs = knowledge()
    streams = {"shipped": shipped_stream(kbs["shipped"]), "hold_while_bad": hold_stream(kbs["hold_while_bad"])}
    assert set(got) == set(expected) == set(streams)
    problems = [
        f"{name}{d}"
        for name in streams
        for d in run_differences(kbs[name], got[name], expected[name], [t for t, _ in streams[name]])
    ]
    assert not problems, "\n".join(problems[:20])


def test_the_tolerances_are_those_derived():
    """The tolerances stay what the reasoning in stream_tolerances makes of this stream."""
    expected = json.loads(EXPECTED.read_text())
    kbs = knowledge()
    before, after, t_fit = stream_tolerances(kbs["shipped"], expected["shipped"])
    assert 1e-10 < before < 1e-9 and 5e-5 < after < 2e-4 and t_fit == 98.0
    assert stream_tolerances(kbs["hold_while_bad"], expected["hold_while_bad"])[2] is None


if __name__ == "__main__":
    if sys.argv[1:] == ["--record"]:
        EXPECTED.write_text(json.dumps(record(), indent=1) + "\n")
        print(f"wrote {EXPECTED}")
