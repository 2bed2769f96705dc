"""Monitoring and decision-making: the done-when of the rules issue, explanations, the event log."""

import json

import numpy as np
import pytest

from cmr_kb.modal import ModalPacket
from cmr_kb.rules import EventLog, Monitor, MonitorRules, RuleLoopError, format_event, import_experta, read_events
from cmr_kb.rules.explain import why_not
from cmr_kb.rules.facts import Controller, Packet, Settings, Tracker
from cmr_kb.rules.strategy import CompleteDepthStrategy
from cmr_kb.structures import modal_response, spec_for_frame

experta = import_experta()


def packet_source(kb, frame):
    spec = spec_for_frame(kb, frame)
    r = modal_response(spec, kb.header.modes)
    return ModalPacket.from_response(r.omega, r.shapes, spec.sensors_x)


def six_rules_engine(fired):
    """Six same-salience rules on one fact; r1 declares `stop`, which cancels guarded r2."""
    namespace = {}
    for i in range(6):
        name = f"r{i}"
        if i == 2:

            def rule(self, name=name):
                fired.append(name)

            namespace[name] = experta.Rule(experta.Fact(go=True), experta.NOT(experta.Fact(stop=True)))(rule)
        elif i == 1:

            def rule(self, name=name):
                fired.append(name)
                self.declare(experta.Fact(stop=True))

            namespace[name] = experta.Rule(experta.Fact(go=True))(rule)
        else:

            def rule(self, name=name):
                fired.append(name)

            namespace[name] = experta.Rule(experta.Fact(go=True))(rule)
    return type("SixRules", (experta.KnowledgeEngine,), namespace)


def late_fires(strategy, trials=200):
    """How many of ``trials`` engines fire r2 after r1 has cancelled it."""
    count = 0
    for _ in range(trials):
        fired = []
        engine = six_rules_engine(fired)()
        if strategy is not None:
            engine.strategy = strategy()
        engine.reset()
        engine.declare(experta.Fact(go=True))
        engine.run(50)
        count += "r2" in fired and fired.index("r2") > fired.index("r1")
    return count


def test_depth_strategy_cancellation_bug():
    # Where the cancelled activation lands in its run of equal keys depends on set
    # order, which changes from engine to engine: about 7% of stock engines fire the
    # cancelled rule (none of 200 without the bug is a 5e-7 chance).
    assert late_fires(None) > 0
    assert late_fires(CompleteDepthStrategy) == 0


def test_unchanged_plant_rarely_triggers_identification(beams_kb):
    """Done-when: 10,000 packets from an unchanged plant at 10% noise lead to an
    identification for at most 0.5% of packets."""
    source = packet_source(beams_kb, "ClMass")
    rng = np.random.default_rng(0)
    monitor = Monitor(beams_kb, "ClMass")
    for i in range(10_000):
        monitor.process(source.with_noise(0.10, rng), t=float(i))
    assert monitor.identifications <= 50
    assert len(monitor.engine.facts) <= 5  # working memory does not grow


def test_changes_detected_within_persistence_plus_one_and_dwell_respected(beams_kb):
    """Done-when: in a scripted sequence of form changes, each change is detected within
    persistence + 1 packets, and no swap happens inside the dwell time unless instability
    is detected."""
    settings = beams_kb.monitoring
    sequence = [("ClFree", 4), ("ClMass", 6), ("ClSupp", 2), ("Supported", 8), ("ClMassLg", 8), ("PinFree", 8)]
    log = EventLog()
    monitor = Monitor(beams_kb, "ClFree", design_options={"sensing": "disp-vel"}, log=log)
    rng = np.random.default_rng(4)
    t, changes = 0.0, []
    for frame, count in sequence:
        source = packet_source(beams_kb, frame)
        changes.append((t, frame))
        for _ in range(count):
            monitor.process(source.with_noise(0.10, rng), t)
            t += 1.0
    identified = [e for e in log.events if e["type"] == "identification"]
    requests = [e for e in log.events if e["type"] == "decision" and e["kind"] == "request_identification"]
    for (t_change, frame), (t_next, _) in zip(changes[1:], changes[2:] + [(t, None)]):
        # the first identification request after the change comes within persistence + 1 packets
        after = [r["t"] for r in requests if t_change <= r["t"] < t_next]
        if frame == "ClSupp":  # too short to be confirmed before the next change: nothing is expected
            continue
        assert after and after[0] - t_change <= settings.persistence, (frame, after)
    swaps = [e for e in log.events if e["type"] == "swap"]
    swap_decisions = [e for e in log.events if e["type"] == "decision" and e["kind"] == "swap_controller"]
    assert len(swaps) >= 4 and identified
    previous = None
    for swap, decision in zip(swaps, swap_decisions):
        if previous is not None and not decision["details"].get("instability"):
            assert swap["t"] - previous >= settings.dwell_time
        previous = swap["t"]
    assert monitor.controller.model == "PinFree"


def test_bad_packets_from_raw_mappings(beams_kb):
    monitor = Monitor(beams_kb, "ClFree")
    kinds = []
    for raw in (
        {"frequencies_hz": [2.4, float("nan")]},
        {"frequencies_hz": [2.4]},
        {"frequencies_hz": [2.4, 15.0], "coherence": 0.3},
    ):
        kinds += [d.kind for d in monitor.process(raw)]
    assert kinds == ["ignore_bad_packet", "ignore_bad_packet", "ignore_bad_packet", "request_probe"]
    assert monitor.identifications == 0
    reasons = [e["reason"] for e in monitor.log.events if e["type"] == "packet"]
    assert "nan" in reasons[0] and "fewer than 2" in reasons[1] and "coherence 0.3" in reasons[2]


def test_decisions_carry_rule_facts_bindings_and_because(beams_kb):
    monitor = Monitor(beams_kb, "ClFree")
    source = packet_source(beams_kb, "ClMass")
    d = monitor.process(source)[0]
    assert d.kind == "beyond_tolerance" and d.rule == "count_beyond_tolerance"
    assert d.because.startswith("The current model no longer matches this packet")
    assert {f["__type__"] for f in d.facts} == {"Packet", "Settings", "Tracker"}
    assert d.bindings["h"] == pytest.approx(d.details["h"]) and d.bindings["tolerance"] == beams_kb.monitoring.tolerance
    json.dumps(d.to_dict())  # serializable for the event log


def base_engine(**tracker):
    engine = MonitorRules()
    engine.reset()
    engine.declare(
        Settings(tolerance=2.0, persistence=3, hysteresis=0.2, dwell_time=5.0, outlier_bound=200.0, probe_after=3)
    )
    engine.declare(Tracker(**{"suspect": 0, "bad": 0, "outlier": 0, "identifying": False, **tracker}))
    engine.declare(Controller(model="ClFree", since=0.0))
    return engine


def test_why_not_names_the_failed_condition():
    engine = base_engine(suspect=1)
    assert why_not(engine.facts.values(), "request_identification") == [
        "h has been beyond tolerance for `persistence` packets in a row: not met, "
        "suspect >= persistence is false with suspect=1, persistence=3"
    ]
    assert why_not(engine.facts.values(), "swap_controller") == [
        "no Design fact in working memory (result of a controller design)"
    ]
    engine.declare(Packet(seq=0, t=0.0, h=3.0, status="ok", reason=""))
    reasons = why_not(engine.facts.values(), "healthy")
    assert "h is within tolerance: not met, h <= tolerance is false with h=3, tolerance=2" in reasons
    assert why_not(engine.facts.values(), "count_beyond_tolerance") == []  # it would fire
    with pytest.raises(ValueError, match="unknown rule"):
        why_not(engine.facts.values(), "no_such_rule")


def test_runaway_rules_stop_at_the_step_limit():
    class Runaway(MonitorRules):
        @experta.Rule(experta.AS.f << experta.Fact(n=experta.MATCH.n))
        def again(self, f, n):
            self.modify(f, n=n + 1)

    engine = Runaway()
    engine.reset()
    engine.declare(experta.Fact(n=0))
    with pytest.raises(RuleLoopError, match="did not settle within the step limit"):
        engine.run(25)


def test_event_log_is_flushed_per_line(tmp_path, beams_kb):
    path = tmp_path / "events.jsonl"
    log = EventLog(path)
    monitor = Monitor(beams_kb, "ClFree", log=log)
    monitor.process(packet_source(beams_kb, "ClFree"))
    lines = path.read_text().splitlines()  # readable before the log is closed
    assert [json.loads(line)["type"] for line in lines] == ["packet", "decision"]
    log.close()
    assert [e["type"] for e in read_events(path)] == ["packet", "decision"]


def test_the_event_log_keeps_the_latest_events_in_memory_and_every_event_in_its_file(tmp_path):
    from cmr_kb.rules import EventLog, read_events

    path = tmp_path / "events.jsonl"
    with EventLog(path, keep=5) as log:
        for seq in range(12):
            log.write("packet", seq=seq, t=float(seq), h=1.0, status="ok", reason="")
    assert [e["seq"] for e in log.events] == list(range(7, 12))
    assert log.written == 12
    assert [e["seq"] for e in read_events(path)] == list(range(12))


def run_stream(kb, monitor, stream, rng, period):
    """Feed ``stream`` ((frame, count), ...) of noisy packets ``period`` seconds apart."""
    t = 0.0
    for frame, count in stream:
        source = packet_source(kb, frame)
        for _ in range(count):
            monitor.process(source.with_noise(0.10, rng), t)
            t += period


def test_deferred_swap_is_not_reidentified_and_never_swaps_to_itself(beams_kb):
    """Issue 13, section 2: 2 cantilever packets, 4 with a tip mass, 24 with a spring-supported
    tip, 0.5 s apart, dwell time 5 s.  Before the fix ClSprg was identified 3 times and a swap
    ClSprg -> ClSprg was counted (3 swaps, 4 identifications)."""
    assert beams_kb.monitoring.dwell_time == 5.0 and beams_kb.monitoring.persistence == 3
    log = EventLog()
    monitor = Monitor(beams_kb, "ClFree", log=log)
    run_stream(beams_kb, monitor, [("ClFree", 2), ("ClMass", 4), ("ClSprg", 24)], np.random.default_rng(0), 0.5)
    identified = [e["model"] for e in log.events if e["type"] == "identification"]
    swaps = [(e["from"], e["to"], e["t"]) for e in log.events if e["type"] == "swap"]
    assert identified == ["ClMass", "ClSprg"]
    # ClMass goes in at once (the dwell has passed since the start); ClSprg, designed at
    # t = 4.0 s, waits until 5 s after the swap at t = 2.0 s.
    assert swaps == [("ClFree", "ClMass", 2.0), ("ClMass", "ClSprg", 7.0)]
    assert monitor.swaps == 2 and monitor.identifications == 2 and monitor.controller.model == "ClSprg"
    # From the packet after the ClSprg design on, h is judged against ClSprg, the model that
    # will be in use: no packet is beyond tolerance any more.
    late = [e for e in log.events if e["type"] == "packet" and e["t"] >= 4.5]
    assert late and max(e["h"] for e in late) <= beams_kb.monitoring.tolerance


def test_no_model_within_epsilon_keeps_the_controller_and_raises_the_alarm(beams_kb):
    """Issue 13, section 2: a packet at 1e6 Hz matches no model (J = 200 > epsilon); before the
    fix the monitor designed for the best model, ClFree, and recorded a swap ClFree -> ClFree."""
    log = EventLog()
    monitor = Monitor(beams_kb, "ClFree", log=log)
    decisions = []
    for i in range(3):
        decisions += monitor.process({"frequencies_hz": [1e6, 2e6, 3e6, 4e6]}, t=10.0 * i)
    kept = [d for d in decisions if d.kind == "outside_model_space"]
    assert len(kept) == 1 and kept[0].details["alarm"] is True and kept[0].details["action"] == "keep"
    assert kept[0].details["J"] > beams_kb.header.epsilon
    assert [e for e in log.events if e["type"] in ("design", "swap")] == []
    assert monitor.swaps == 0 and monitor.controller.model == "ClFree"


def test_best_model_outside_the_space_is_not_swapped_in_when_already_in_use(beams_kb):
    """With ``outside_model_space = "best"`` the best model is used with a warning; when that
    model is the one in use (ClFree for a packet at 1e6 Hz) nothing new is scheduled."""
    import dataclasses

    kb = dataclasses.replace(
        beams_kb, monitoring=beams_kb.monitoring.model_copy(update={"outside_model_space": "best"})
    )
    log = EventLog()
    monitor = Monitor(kb, "ClFree", log=log)
    decisions = []
    for i in range(3):
        decisions += monitor.process({"frequencies_hz": [1e6, 2e6, 3e6, 4e6]}, t=10.0 * i)
    ident = [e for e in log.events if e["type"] == "identification"]
    assert len(ident) == 1 and not ident[0]["match"] and ident[0]["model"] == "ClFree"
    assert [d.kind for d in decisions][-1] == "model_in_use"
    assert [e for e in log.events if e["type"] in ("design", "swap")] == [] and monitor.swaps == 0


def test_a_stiffness_loss_within_the_form_triggers_parameter_identification(beams_kb):
    """Issue 8, section 5: a 50% EI loss on the cantilever leaves h = 2.0, within tolerance,
    so no model search runs; the frequency residual (sqrt(0.5) - 1 = -0.29) persists, and
    parameter identification on the form in use finds the loss within `persistence` packets.
    Reference: the plant's own EI, 0.5 x 7.875 N m^2."""
    spec = spec_for_frame(beams_kb, "ClFree", {"EI": 0.5 * 7.875})
    r = modal_response(spec, beams_kb.header.modes)
    source = ModalPacket.from_response(r.omega, r.shapes, spec.sensors_x)
    log = EventLog()
    monitor = Monitor(beams_kb, "ClFree", log=log)
    rng = np.random.default_rng(3)
    decisions = []
    for i in range(beams_kb.monitoring.persistence):
        decisions += [d.kind for d in monitor.process(source.with_noise(0.10, rng), t=10.0 + i)]
    assert "request_identification" not in decisions
    assert decisions.count("request_parameter_identification") == 1
    packets = [e for e in log.events if e["type"] == "packet"]
    assert max(e["h"] for e in packets) <= beams_kb.monitoring.tolerance
    assert np.mean([e["frequency_residual"] for e in packets]) == pytest.approx(np.sqrt(0.5) - 1, abs=0.05)
    ident = [e for e in log.events if e["type"] == "identification"]
    assert len(ident) == 1 and ident[0]["model"] == "ClFree"
    # From frequencies and unscaled shapes only sqrt(EI / rhoA) is determined; the prior holds rhoA.
    found = ident[0]["parameters"]
    assert np.sqrt(found["EI"] / found["rhoA"]) == pytest.approx(np.sqrt(0.5 * 7.875 / 0.405), rel=0.05)
    # A new gain for the form in use at new parameters: a retune, not a swap.
    assert monitor.retunes == 1 and monitor.swaps == 0 and monitor.controller.model == "ClFree"
    retune = next(e for e in log.events if e["type"] == "retune")
    assert retune["model"] == "ClFree" and retune["parameters_after"] == found
    assert not [e for e in log.events if e["type"] == "swap"]
    assert "controller retune: ClFree at new parameters, EI a priori -> " in format_event(retune)
    assert monitor.controller.parameters["EI"] == pytest.approx(found["EI"])
