"""Declarative [[rules]] in a knowledge file: validation with lines, compilation, the actions,
why-not, `rules list`, and the shipped tip-support rule counted by a real monitor."""

import contextlib
import io
import json

import numpy as np
import pytest

from cmr_kb.cli import main
from cmr_kb.errors import KnowledgeFileError
from cmr_kb.kb import FACT_FIELDS, parse_knowledge
from cmr_kb.kb.rulespec import CONSUMED_AT, PERSISTENT_FACTS, fact_fields
from cmr_kb.modal import ModalPacket
from cmr_kb.rules import Monitor, import_experta
from cmr_kb.rules.declarative import engine_class_for, rule_table
from cmr_kb.rules.engine import RULE_NAMES, MonitorRules, rule_names
from cmr_kb.rules.explain import why_not
from cmr_kb.rules.facts import Changes, Controller, Packet, Request, Settings, Tracker, no_changes
from cmr_kb.structures import modal_response, spec_for_frame
from tests.conftest import MINIMAL_KNOWLEDGE

experta = import_experta()


def with_rules(block: str) -> str:
    return MINIMAL_KNOWLEDGE + "\n" + block


def problems(block: str) -> list[str]:
    with pytest.raises(KnowledgeFileError) as info:
        parse_knowledge(with_rules(block), "kb.toml")
    return [str(p) for p in info.value.problems]


# Line numbers below count from the rules block: MINIMAL_KNOWLEDGE has 21 lines, then a blank one.
FIRST = len(MINIMAL_KNOWLEDGE.splitlines()) + 2


def test_malformed_rules_are_refused_with_their_lines():
    block = """[[rules]]
name = "fast_h"
because = "h is high"
when = ["Packet.hh > 3"]
action = "alarm"
message = "high"

[[rules]]
name = "bad_action"
because = "x"
when = ["Tracker.suspect > 1"]
action = "alarm_now"

[[rules]]
name = "bad_comparison"
salience = 60
because = "x"
when = [
  "Tracker.suspect > 1",
  "Controller.model > 3",
  "Packet.status < 'ok'",
]
action = "request_probe"
"""
    found = problems(block)
    assert found == [
        f"kb.toml:{FIRST + 3}: [[rules]] #1 'fast_h': condition 'Packet.hh > 3': unknown field 'Packet.hh' "
        "(did you mean 'Packet.h'?); Packet has seq, t, h, status, reason",
        f"kb.toml:{FIRST + 11}: [[rules]] #2 'bad_action': unknown action 'alarm_now' (did you mean 'alarm'?); "
        "actions: alarm, request_identification, request_probe, hold_swap",
        f"kb.toml:{FIRST + 19}: [[rules]] #3 'bad_comparison': condition 'Controller.model > 3': "
        "'Controller.model > 3' compares a text with a number",
        f"kb.toml:{FIRST + 20}: [[rules]] #3 'bad_comparison': condition \"Packet.status < 'ok'\": "
        "'<' orders numbers only; a text is compared with == or !=",
    ]


@pytest.mark.parametrize(
    "rule, message",
    [
        ('when = ["Tracker.suspect >"]', "condition 'Tracker.suspect >': not an expression (invalid syntax)"),
        ('when = ["Trackr.suspect > 1"]', "unknown fact 'Trackr' (did you mean 'Tracker'?)"),
        ('when = ["suspect > 1"]', "'suspect' is not a fact field; name one as Fact.field"),
        ('when = ["Tracker.suspect"]', "a condition must be a comparison"),
        ('when = ["1 > 0"]', "the condition names no fact field: it is constant"),
        (
            "when = [\"Controller.model == 'ClampedX'\"]",
            "'ClampedX' is not a frame of this file (did you mean 'Clamped'?)",
        ),
        ("when = [\"Controller.model in ['Clamped', 2]\"]", "'Controller.model' is a text, compared with a list of"),
        ('when = ["Tracker.suspect > 1"]\nsalience = 2000', "salience must be a whole number in [-1000, 1000]"),
        (
            'when = ["Packet.h > 1"]\nsalience = 20',
            "salience 20 is too low to see a Packet fact: the built-in rules consume it at salience 40",
        ),
        ("when = [\"__import__('os').getpid() > 1\"]", "is not allowed in a condition"),
        ("when = []", "when must be a non-empty list of conditions"),
        ('when = ["Tracker.suspect > 1"]\ncolour = "red"', "unknown key 'colour'"),
    ],
)
def test_each_kind_of_bad_rule_is_named(rule, message):
    found = problems(f'[[rules]]\nname = "r"\nbecause = "b"\naction = "request_probe"\n{rule}\n')
    assert len(found) == 1 and message in found[0], found
    assert (
        found[0].startswith(f"kb.toml:{FIRST}:")
        or found[0].startswith(f"kb.toml:{FIRST + 4}:")
        or found[0].startswith(f"kb.toml:{FIRST + 5}:")
    )


def test_action_specific_checks():
    alarm = problems('[[rules]]\nname = "r"\nbecause = "b"\naction = "alarm"\nwhen = ["Tracker.bad > 1"]\n')
    assert alarm == [f"kb.toml:{FIRST + 3}: [[rules]] #1 'r': an alarm needs a message"]
    hold = problems(
        '[[rules]]\nname = "r"\nbecause = "b"\naction = "hold_swap"\nsalience = 60\nwhen = ["Packet.h > 1"]\n'
    )
    assert hold == [
        f"kb.toml:{FIRST + 5}: [[rules]] #1 'r': a hold_swap rule's conditions must read facts "
        "that persist (Settings, Tracker, Controller, Changes), so the hold can be released; not Packet"
    ]
    twice = problems(
        '[[rules]]\nname = "r"\nbecause = "b"\naction = "request_probe"\nwhen = ["Tracker.bad > 1"]\n'
        '[[rules]]\nname = "r"\nbecause = "b"\naction = "request_probe"\nwhen = ["Tracker.bad > 2"]\n'
    )
    assert twice == [f"kb.toml:{FIRST + 6}: [[rules]] #2 'r': name 'r' is used by another rule (line {FIRST})"]


def test_a_rule_named_as_a_built_in_rule_is_refused_when_compiled():
    kb = parse_knowledge(
        with_rules(
            '[[rules]]\nname = "healthy"\nbecause = "b"\naction = "request_probe"\nwhen = ["Tracker.bad > 1"]\n'
        ),
        "kb.toml",
    )
    with pytest.raises(KnowledgeFileError, match=f"kb.toml:{FIRST}: .*'healthy' is taken by a built-in rule"):
        engine_class_for(kb)


def test_kb_check_refuses_a_malformed_rule_with_exit_2(tmp_path):
    path = tmp_path / "kb.toml"
    path.write_text(
        with_rules('[[rules]]\nname = "r"\nbecause = "b"\naction = "page_someone"\nwhen = ["Tracker.bad > 1"]\n')
    )
    err = io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        code = main(["kb", "check", "--kb", str(path)])
    assert code == 2
    assert (
        err.getvalue().strip() == f"{path}:{FIRST + 3}: [[rules]] #1 'r': unknown action 'page_someone'; "
        "actions: alarm, request_identification, request_probe, hold_swap"
    )


# -- the vocabulary is the monitor's -----------------------------------------------------------
def test_consumed_at_matches_the_built_in_rules():
    """CONSUMED_AT (kb layer) against the built-in rules: the highest salience of a rule that
    binds (to retract) each transient fact."""
    highest: dict[str, int] = {}
    for name in RULE_NAMES:
        rule = getattr(MonitorRules, name)
        for element in rule:
            if isinstance(element, experta.Fact) and "__bind__" in element:
                kind = type(element).__name__
                highest[kind] = max(highest.get(kind, -(10**6)), rule.salience)
    assert {k: highest[k] for k in CONSUMED_AT} == CONSUMED_AT
    assert set(PERSISTENT_FACTS) <= set(FACT_FIELDS)


def test_the_monitor_declares_the_documented_fields(beams_kb):
    monitor = Monitor(beams_kb, "ClFree")
    fields = fact_fields(["left", "right", "tip_mass"])
    for fact in monitor.engine.facts.values():
        kind = type(fact).__name__
        if kind in ("Settings", "Tracker", "Controller", "Changes"):
            declared = {k for k in fact.as_dict() if not str(k).startswith("__")}
            assert declared == set(fields[kind]), kind


# -- the actions ---------------------------------------------------------------------------------
ACTIONS_BLOCK = """[[rules]]
name = "early_identification"
salience = 45
because = "A very large h on a packet of a suspect run: identify now, without waiting for persistence."
when = ["Packet.h > 3 * Settings.tolerance", "Tracker.suspect >= 1", "Packet.status == 'ok'"]
action = "request_identification"

[[rules]]
name = "probe_when_stale"
salience = 5
because = "No identification for a long time after a swap while bad packets come: probe."
when = ["Tracker.bad >= 1", "Controller.since < 0"]
action = "request_probe"
"""


def engine_for(block, **tracker):
    kb = parse_knowledge(with_rules(block), "kb.toml")
    engine = engine_class_for(kb)()
    engine.reset()
    engine.declare(
        Settings(
            tolerance=2.0,
            persistence=3,
            hysteresis=0.2,
            dwell_time=5.0,
            outlier_bound=200.0,
            probe_after=3,
            frequency_tolerance=0.1,
            change_window=60.0,
        )
    )
    engine.declare(Tracker(**{"suspect": 0, "bad": 0, "outlier": 0, "identifying": False, "drifting": 0, **tracker}))
    engine.declare(Controller(model="Clamped", since=-1.0))
    engine.declare(no_changes(["left", "tip_mass"]))
    return kb, engine


def test_request_identification_and_probe_actions():
    kb, engine = engine_for(ACTIONS_BLOCK, suspect=1)
    engine.declare(Packet(seq=0, t=0.0, h=7.0, status="ok", reason=""))  # 7 > 3 x 2
    engine.run()
    assert [d.kind for d in engine.decisions][:2] == ["request_identification", "beyond_tolerance"]
    first = engine.decisions[0]
    assert first.rule == "early_identification" and first.because.startswith("A very large h")
    assert first.details["values"] == {
        "Packet.h": 7.0,
        "Settings.tolerance": 2.0,
        "Tracker.suspect": 1,
        "Packet.status": "ok",
    }
    # The persistence rule does not ask again while the identification is under way.
    assert "request_identification" not in [d.rule for d in engine.decisions]
    assert [f["kind"] for f in engine.facts.values() if isinstance(f, Request)] == ["identify"]

    kb, engine = engine_for(ACTIONS_BLOCK, bad=1)
    engine.run()
    assert [d.kind for d in engine.decisions] == ["request_probe"]
    engine.declare(Packet(seq=0, t=0.0, h=float("nan"), status="bad", reason="NaN"))
    engine.run()  # bad = 2: the tracker is replaced, but a probe is already requested
    assert [d.kind for d in engine.decisions] == ["request_probe", "ignore_bad_packet"]


def test_h_below_three_tolerances_does_not_identify_early():
    kb, engine = engine_for(ACTIONS_BLOCK, suspect=1)
    engine.declare(Packet(seq=0, t=0.0, h=5.9, status="ok", reason=""))
    engine.run()
    assert "early_identification" not in [d.rule for d in engine.decisions]


def test_why_not_explains_a_declarative_rule():
    kb, engine = engine_for(ACTIONS_BLOCK, suspect=0)
    engine.declare(Packet(seq=0, t=0.0, h=5.0, status="ok", reason=""))
    reasons = why_not(engine.facts.values(), "early_identification", type(engine))
    line = FIRST + 4
    assert reasons == [
        f"Condition 1 of rule early_identification (kb.toml:{line}): not met, Packet.h > 3 * Settings.tolerance "
        "is false with Packet.h=5, Settings.tolerance=2",
        f"Condition 2 of rule early_identification (kb.toml:{line}): not met, Tracker.suspect >= 1 "
        "is false with Tracker.suspect=0",
    ]
    engine.declare(Packet(seq=1, t=0.0, h=7.0, status="ok", reason=""))
    assert why_not(
        [f for f in engine.facts.values() if not (isinstance(f, Packet) and f["h"] == 5.0)],
        "probe_when_stale",
        type(engine),
    ) == [
        f"Condition 1 of rule probe_when_stale (kb.toml:{FIRST + 11}): not met, Tracker.bad >= 1 is false "
        "with Tracker.bad=0"
    ]


def test_rules_list_shows_declarative_rules_with_their_source(tmp_path):
    path = tmp_path / "kb.toml"
    path.write_text(with_rules(ACTIONS_BLOCK))
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        assert main(["rules", "list", "--kb", str(path), "--json"]) == 0
    rows = {r["rule"]: r for r in json.loads(out.getvalue())}
    assert set(RULE_NAMES) | {"early_identification", "probe_when_stale"} == set(rows)
    assert rows["early_identification"]["salience"] == 45
    assert rows["early_identification"]["source"] == f"{path}:{FIRST}"
    assert rows["healthy"]["source"] == "built-in"
    # The shipped file's rule, by default.
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        assert main(["rules", "list"]) == 0
    line = [x for x in out.getvalue().splitlines() if "tip_support_chatter" in x]
    assert len(line) == 1 and line[0].split()[0] == "30" and "beams.toml:" in line[0]


def test_rule_names_of_a_compiled_engine_keep_file_order(beams_kb):
    assert rule_names(engine_class_for(beams_kb)) == RULE_NAMES + ("tip_support_chatter",)
    assert [r["rule"] for r in rule_table()] == list(RULE_NAMES)


# -- the shipped rule, counted by a real monitor --------------------------------------------------
def test_the_monitor_counts_tip_support_changes_and_the_shipped_rule_alarms(beams_kb):
    """ClSupp and ClFree differ in the tip condition only (right: pinned / free), so each
    identified alternation is one change of `right`; the fifth within 60 s is the first beyond
    the rule's bound of 4 (counted by hand from the packet sequence)."""

    def source(frame):
        spec = spec_for_frame(beams_kb, frame)
        r = modal_response(spec, beams_kb.header.modes)
        return ModalPacket.from_response(r.omega, r.shapes, spec.sensors_x)

    packets = {f: source(f) for f in ("ClFree", "ClSupp")}
    monitor = Monitor(beams_kb, "ClFree", design_options={"sensing": "moment-rate"})
    rng = np.random.default_rng(0)
    alarms, changes, t = [], [], 0.0
    for frame in ["ClSupp", "ClFree"] * 2 + ["ClSupp"]:
        for _ in range(4):
            out = monitor.process(packets[frame].with_noise(0.05, rng), t)
            alarms += [(t, d) for d in out if d.kind == "alarm"]
            t += 1.0
        fact = monitor._fact(Changes)
        changes.append((fact["model"], fact["right"], fact["left"], fact["tip_mass"]))
    assert monitor.identifications == 5
    assert changes == [(1, 1, 0, 0), (2, 2, 0, 0), (3, 3, 0, 0), (4, 4, 0, 0), (5, 5, 0, 0)]
    assert len(alarms) == 1
    when, alarm = alarms[0]
    assert when == 18.0 and alarm.rule == "tip_support_chatter" and alarm.details["values"] == {"Changes.right": 5}
    assert alarm.details["message"].startswith("tip support chattering")
    # 60 s later every change has left the window: the counts are back to 0.
    monitor.process(packets["ClSupp"].with_noise(0.05, rng), 18.0 + 60.0)
    fact = monitor._fact(Changes)
    assert (fact["model"], fact["right"]) == (0, 0)


def test_a_request_rule_whose_conditions_outlast_the_identification_asks_once_per_packet(beams_kb):
    """`Tracker.bad >= 1` still holds after the identification it requested (which resets the
    tracker's other counts): the monitor serves one identification per packet and logs the rest."""
    from cmr_kb.rules import EventLog

    text = (
        beams_kb.path.read_text() + '\n[[rules]]\nname = "identify_on_bad"\nsalience = 5\nbecause = "b"\n'
        'when = ["Tracker.bad >= 1"]\naction = "request_identification"\n'
    )
    kb = parse_knowledge(text, "kb.toml")
    log = EventLog()
    monitor = Monitor(kb, "ClFree", log=log)
    spec = spec_for_frame(kb, "ClFree")
    r = modal_response(spec, kb.header.modes)
    good = ModalPacket.from_response(r.omega, r.shapes, spec.sensors_x)
    monitor.process(good, 0.0)
    kinds = [d.kind for d in monitor.process({"frequencies_hz": [float("nan")]}, 1.0)]
    assert kinds.count("request_identification") == 2  # asked, identified once, asked again
    assert monitor.identifications == 1
    dropped = [e for e in log.events if e["type"] == "request_dropped"]
    assert len(dropped) == 1 and dropped[0]["source"] == "identify_on_bad"
    # The next packet clears the stale "identifying": the rule asks (and is served) once more.
    kinds = [d.kind for d in monitor.process({"frequencies_hz": [float("nan")]}, 2.0)]
    assert kinds.count("request_identification") == 2 and monitor.identifications == 2


def test_rules_why_not_on_a_monitor_log_explains_the_shipped_rule(tmp_path):
    from tests.conftest import ROOT

    log = tmp_path / "events.jsonl"
    packet = str(ROOT / "examples" / "clmass_packet.toml")
    with contextlib.redirect_stdout(io.StringIO()):
        assert main(["monitor", packet, packet, "--model", "ClMass", "--log", str(log)]) == 0
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        assert main(["rules", "why-not", "tip_support_chatter", "--log", str(log), "--seq", "1", "--json"]) == 0
    answer = json.loads(out.getvalue())
    assert answer["judged_on"] == "settled" and not answer["fired"]
    (reason,) = answer["reasons"]
    assert reason.startswith("Condition 1 of rule tip_support_chatter (") and reason.endswith(
        "not met, Changes.right > 4 is false with Changes.right=0"
    )
    err = io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        code = main(
            [
                "rules",
                "why-not",
                "tip_support_chatter",
                "--log",
                str(log),
                "--seq",
                "1",
                "--kb",
                str(ROOT / "knowledge" / "lab_beams.toml"),
            ]
        )
    assert code == 2 and "unknown rule 'tip_support_chatter'" in err.getvalue()
