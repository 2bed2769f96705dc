"""why-not in words: each unmet condition from the rule's own text; a packet judged on the memory it met."""

import pytest

from cmr_kb.rules.explain import (
    UnknownRuleError,
    explain_packet,
    facts_from_snapshot,
    memory_snapshot,
    packet_rules,
    why_not,
)
from cmr_kb.rules.facts import Controller, Packet, Settings, Tracker

SETTINGS = dict(tolerance=2.0, persistence=3, hysteresis=0.2, dwell_time=5.0, outlier_bound=200.0, probe_after=3)


def memory(suspect=0, **packet):
    facts = [
        Settings(**SETTINGS),
        Tracker(suspect=suspect, bad=0, outlier=0, identifying=False),
        Controller(model="ClFree", since=0.0),
    ]
    if packet:
        facts.append(Packet(**{"seq": 0, "t": 0.0, "status": "ok", "reason": "", **packet}))
    return facts


def test_a_field_predicate_is_said_as_written_in_the_rule():
    # clear_suspicion matches Tracker(suspect=P(lambda k: k > 0)): the lambda's text, with the field's name
    reasons = why_not(memory(suspect=0, h=0.5), "clear_suspicion")
    assert reasons == ["Tracker.suspect is 0; the rule needs suspect > 0"]
    assert why_not(memory(suspect=2, h=0.5), "clear_suspicion") == []  # 0.5 <= 2 (1 - 0.2): it would fire


def test_a_named_test_is_said_by_its_docstring_and_expression():
    reasons = why_not(memory(h=2.5), "clear_suspicion")
    # h = 2.5 > 2.0 * (1 - 0.2) = 1.6: the hysteresis test fails as well as the tracker's
    assert (
        "h is within tolerance by at least the hysteresis margin: not met, "
        "h <= tolerance * (1 - hysteresis) is false with h=2.5, tolerance=2, hysteresis=0.2" in reasons
    )


def test_a_literal_field_and_a_missing_fact():
    assert why_not(memory(h=0.5), "ignore_bad_packet") == ["Packet.status is 'ok'; the rule needs status == 'bad'"]
    assert why_not(memory(h=0.5), "swap_when_dwell_elapsed") == [
        "no Pending fact in working memory (a designed controller waiting for the dwell time to pass)"
    ]


def test_unknown_rule_is_a_value_error():
    with pytest.raises(UnknownRuleError, match="unknown rule 'nope'"):
        why_not(memory(), "nope")
    assert issubclass(UnknownRuleError, ValueError)


def test_snapshots_round_trip():
    snap = memory_snapshot(memory(suspect=1, h=3.0))
    assert [d["__type__"] for d in snap] == ["Settings", "Tracker", "Controller", "Packet"]
    again = facts_from_snapshot(snap)
    assert [dict(f.as_dict()) for f in again] == [dict(f.as_dict()) for f in memory(suspect=1, h=3.0)]


def test_packet_rules_are_judged_on_arrival_the_others_on_the_settled_memory():
    assert {"healthy", "count_beyond_tolerance", "ignore_bad_packet", "swap_when_dwell_elapsed"} <= set(packet_rules())
    assert "request_identification" not in packet_rules()
    before = memory_snapshot(memory(suspect=1))
    after = memory_snapshot(memory(suspect=2))
    packet = {"type": "packet", "seq": 4, "t": 4.0, "h": 3.0, "status": "ok", "reason": ""}
    healthy = explain_packet("healthy", 4, before, packet, after, ["count_beyond_tolerance"])
    assert healthy.judged_on == "arrival" and not healthy.fired
    assert "Tracker.suspect is 1; the rule needs suspect == 0" in healthy.reasons
    ident = explain_packet("request_identification", 4, before, packet, after, ["count_beyond_tolerance"])
    assert ident.judged_on == "settled" and ident.reasons == (
        "h has been beyond tolerance for `persistence` packets in a row: not met, "
        "suspect >= persistence is false with suspect=2, persistence=3",
    )
    fired = explain_packet("count_beyond_tolerance", 4, before, packet, after, ["count_beyond_tolerance"])
    assert fired.fired and fired.text() == "count_beyond_tolerance fired on packet #4."
