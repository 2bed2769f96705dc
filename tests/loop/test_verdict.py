"""The verdict (who wins each metric, by how much), the retune and match wording, and the parameter
error of a wrong form, each against an independent reckoning."""

import dataclasses
import json
import math
from pathlib import Path

import numpy as np
import pytest

from cmr_kb.cli import main
from cmr_kb.loop import load_scenario, run_scenario, study
from cmr_kb.loop.report import (
    comparison_table,
    decision_lines,
    decision_summary,
    identified_cell,
    packet_log_lines,
    results_document,
)
from cmr_kb.loop.study import gain_used, parameter_error_pct
from cmr_kb.loop.verdict import TIE_RELATIVE, metrics_for, verdict_of_configuration, verdict_table
from cmr_kb.rules import EventLog
from tests.loop.conftest import SHORT

RETUNE = Path(__file__).with_name("retune.toml")

#: Where each metric's number is in a ``run --json`` change, which way is better, and the offset of
#: its relative margin and ties (the design cost is relative to J = J_ideal (1 + pct / 100)).
FROM_JSON = {
    "gain_error": (lambda c: c["gain_error_pct"], False, 0.0),
    "design_cost": (lambda c: c["cost_increase_pct"], False, 100.0),
    "damping": (lambda c: c["first_mode_damping"], True, 0.0),
    "settling": (lambda c: c["settling_time_s"], False, 0.0),
    "energy_end": (lambda c: c["energy_end_j"], False, 0.0),
    "peak_input": (lambda c: c["control_effort"]["peak"], False, 0.0),
    "rms_input": (lambda c: c["control_effort"]["rms"], False, 0.0),
}


def _expected(changes, key, dt):
    """Winners, runner-up, margin and relative margin of one metric from the JSON numbers alone."""
    read, higher, offset = FROM_JSON[key]
    resolution = dt if key == "settling" else 0.0
    # Stable loops with a number only; an unstable or diverged loop is not compared.
    values = {m: read(c) for m, c in changes.items() if c["stable"] and read(c) is not None}
    if not values:
        return [], None, None, None
    order = sorted(values, key=lambda m: -values[m] if higher else values[m])
    best = values[order[0]]

    def tie(a, b):
        return abs(a - b) <= max(resolution, TIE_RELATIVE * max(abs(a + offset), abs(b + offset)))

    winners = [m for m in order if tie(values[m], best)]
    rest = [m for m in order if m not in winners]
    if not rest:
        return winners, None, None, None
    second = values[rest[0]]
    return winners, rest[0], abs(second - best), 100 * abs(second - best) / abs(second + offset)


def test_the_verdict_is_the_winner_and_margin_of_the_json_numbers(short_study):
    doc = json.loads(json.dumps(results_document(short_study)))
    methods = list(doc["methods"])
    assert len(doc["verdict"]) == len(short_study.run.scenario.configuration)
    for i, entry in enumerate(doc["verdict"]):
        changes = {m: doc["methods"][m]["changes"][i] for m in methods}
        assert entry["t"] == changes["cmr"]["t"] and entry["true_form"] == changes["cmr"]["true_form"]
        assert [m["metric"] for m in entry["metrics"]] == list(FROM_JSON)
        for got in entry["metrics"]:
            winners, runner_up, margin, relative = _expected(changes, got["metric"], short_study.run.dt)
            assert sorted(got["winners"]) == sorted(winners), (i, got)
            assert got["runner_up"] == runner_up and got["tie"] == (len(winners) > 1)
            if margin is None:
                assert got["margin"] is None and got["relative_margin_pct"] is None
            else:
                assert got["margin"] == pytest.approx(margin, rel=1e-12)
                assert got["relative_margin_pct"] == pytest.approx(relative, rel=1e-12)
            assert got["better"] == ("higher" if got["metric"] == "damping" else "lower")
    # Before the change every method runs the initial controller: a tie on every metric with a number.
    first = doc["verdict"][0]["metrics"]
    assert all(m["tie"] and sorted(m["winners"]) == sorted(methods) for m in first if m["winners"])
    # After the payload only CMR has the gain for the true form: the least gain error.
    gain = next(m for m in doc["verdict"][1]["metrics"] if m["metric"] == "gain_error")
    assert gain["winners"] == ["cmr"] and gain["margin"] > 0


def test_an_unstable_or_diverged_loop_loses_every_metric_and_its_numbers_are_not_compared(short_study):
    rows = {m: r[1] for m, r in short_study.results.items()}
    metrics = metrics_for("disp-vel", short_study.run.dt)
    # Fixed made best on every metric, but unstable: it still loses them all.
    best = dataclasses.replace(
        rows["fixed"],
        stable=False,
        gain_error_pct=0.0,
        cost_increase_pct=-50.0,
        first_mode_damping=0.9,
        settling_time_s=0.0,
        energy_end_j=0.0,
        peak_input=0.0,
        rms_input=0.0,
    )
    v = verdict_of_configuration(1, {**rows, "fixed": best}, metrics)
    assert v.status["fixed"] == "unstable"
    for mv in v.metrics:
        assert "fixed" not in mv.winners and mv.runner_up != "fixed" and mv.values["fixed"] is None
    diverged = dataclasses.replace(rows["est"], stable=False, diverged_at_s=2.0)
    v = verdict_of_configuration(1, {**rows, "fixed": best, "est": diverged}, metrics)
    assert v.status["est"] == "diverged"
    for mv in v.metrics:
        if mv.values["cmr"] is not None:  # the one stable loop wins, with no margin to give
            assert mv.winners == ("cmr",) and mv.margin is None and mv.runner_up is None
            assert "the only stable loop" in mv.note
    text = verdict_table([v])
    assert "diverged" in text and "unstable" in text
    none = verdict_of_configuration(1, {m: dataclasses.replace(r, stable=False) for m, r in rows.items()}, metrics)
    assert all(mv.winners == () and mv.note == "no stable loop" for mv in none.metrics)


def test_ties_are_within_the_stated_tolerance_and_missing_numbers_rank_last(short_study):
    rows = {m: r[1] for m, r in short_study.results.items()}
    metrics = {m.key: m for m in metrics_for("disp-vel", short_study.run.dt)}
    base = rows["cmr"].rms_input
    within = dataclasses.replace(rows["est"], rms_input=base * (1 + 0.9 * TIE_RELATIVE))
    beyond = dataclasses.replace(rows["fixed"], rms_input=base * (1 + 1.1 * TIE_RELATIVE))
    mv = verdict_of_configuration(1, {"cmr": rows["cmr"], "est": within, "fixed": beyond}, [metrics["rms_input"]])
    rms = mv.metrics[0]
    assert rms.winners == ("cmr", "est") and rms.tie and rms.runner_up == "fixed"
    assert rms.margin == pytest.approx(1.1 * TIE_RELATIVE * base)
    # Settling within one sample ties; a loop that did not settle ranks behind every number.
    t = 1.0
    rows_s = {
        "cmr": dataclasses.replace(rows["cmr"], settling_time_s=t),
        "est": dataclasses.replace(rows["est"], settling_time_s=t + 0.9 * short_study.run.dt),
        "fixed": dataclasses.replace(rows["fixed"], settling_time_s=None),
    }
    settle = verdict_of_configuration(1, rows_s, [metrics["settling"]]).metrics[0]
    assert settle.winners == ("cmr", "est") and settle.runner_up is None and "fixed: no number" in settle.note


def test_a_same_form_parameter_change_is_a_retune_not_a_swap():
    st = study(run_scenario(load_scenario(RETUNE)))
    events = st.run.runs["cmr"].log.events
    retunes = [e for e in events if e["type"] == "retune"]
    assert len(retunes) == 1 and not [e for e in events if e["type"] == "swap"]
    assert retunes[0]["model"] == "ClFree" and retunes[0]["parameters_after"]["EI"] < 7.875
    lines = decision_lines(st.run, "cmr")
    assert any("controller retune: ClFree at new parameters, EI a priori -> " in line for line in lines)
    assert not any("controller swap" in line for line in lines)
    assert any("plant changes parameters, same form ClFree (EI = 4.25)" in line for line in lines)
    assert "0 swaps, 1 retunes" in decision_summary(st.run, "cmr")
    after = st.results["cmr"][1]
    assert after.swap_delay_s is not None and after.match is True and after.identified_form == "ClFree"


def test_match_is_said_only_within_epsilon(short_study):
    """EST takes its fit of the a-priori form whatever J: logged as accepted, not as a match."""
    epsilon = short_study.run.loaded.kb.header.epsilon
    for method in ("cmr", "est"):
        for e in short_study.run.runs[method].log.events:
            if e["type"] == "identification":
                assert e["match"] == (e["J"] <= epsilon)
    est = [e for e in short_study.run.runs["est"].log.events if e["type"] == "identification"]
    assert est and all(e["J"] > epsilon and e["accepted"] and not e["match"] for e in est)
    lines = [line for line in decision_lines(short_study.run, "est") if "identified ClFree" in line]
    assert lines and all("match=False, fit taken anyway" in line for line in lines)
    row = short_study.results["est"][1]
    assert row.match is False and row.identified_J == pytest.approx(est[-1]["J"])
    assert identified_cell(row, epsilon) == f"ClFree, no match (J {row.identified_J:.3g} > {epsilon:g})"
    assert short_study.results["cmr"][1].match is True


def test_outside_model_space_lines_name_the_alarm_and_the_gain_in_the_loop(short_study):
    run = short_study.run
    cmr = run.runs["cmr"]
    log = EventLog()
    for e in cmr.log.events:
        log.write(e["type"], **{k: v for k, v in e.items() if k != "type"})
    # After the swap (t = 2.25 s the ClMass gain is in the loop) the rules keep it and raise the alarm.
    log.write(
        "decision",
        t=3.0,
        seq=12,
        kind="outside_model_space",
        rule="keep_controller_outside_model_space",
        because="",
        facts=[],
        bindings={},
        details={"model": "ClSupp", "J": 7.5, "alarm": True, "action": "keep"},
    )
    copy = dataclasses.replace(run, runs={**run.runs, "cmr": dataclasses.replace(cmr, log=log)})
    line = decision_lines(copy, "cmr")[-1]
    assert line.startswith("t=    3.000s ALARM outside_model_space: no model within epsilon (best ClSupp, J = 7.5)")
    assert "the controller in use is kept; gain in the loop: ClMass design" in line
    assert "1 alarms" in decision_summary(copy, "cmr")
    # The gain in words: a design's own, the rate-feedback fallback from it, off.
    epoch = cmr.epochs[-1]
    assert gain_used(epoch, epoch.G) == "ClMass design"
    rate = np.zeros_like(epoch.G)
    rate[0, 1] = abs(epoch.G[0, 1])
    assert gain_used(dataclasses.replace(epoch, G=rate), rate) == "rate feedback from the ClMass gain"
    assert gain_used(dataclasses.replace(epoch, G=0 * rate), 0 * rate).startswith("off")


def test_a_wrong_form_parameter_error_counts_missing_and_extra_slots_by_hand(beams_kb):
    """Hand counts over the slots the plant or the model has: EI's own error, rhoA and L exact,
    each slot only one side has 100%."""
    e = abs(7.875 - 8.505) / 8.505  # the a-priori EI against the plant's
    # Cantilever model on the payload plant: the tip mass is missing.
    assert parameter_error_pct(beams_kb, "ClFree", {}, "ClMass", {"EI": 8.505}) == pytest.approx(100 * (e + 1) / 4)
    # Payload model on the bare cantilever: the tip mass is extra.
    assert parameter_error_pct(beams_kb, "ClMass", {}, "ClFree", {"EI": 8.505}) == pytest.approx(100 * (e + 1) / 4)
    # Spring-root model on the cantilever: two extra springs (left_k, left_kr).
    assert parameter_error_pct(beams_kb, "SprgFree", {}, "ClFree", {"EI": 8.505}) == pytest.approx(100 * (e + 2) / 5)
    # Spring-tip model on the spring-root plant: both root springs missing, the tip spring extra.
    assert parameter_error_pct(beams_kb, "ClSprg", {}, "SprgFree", {"EI": 8.505}) == pytest.approx(100 * (e + 3) / 6)
    # The right form at the right values: no error; the tip mass at half its value: 50% on that slot.
    assert parameter_error_pct(beams_kb, "ClMass", {"EI": 8.505}, "ClMass", {"EI": 8.505}) == 0.0
    assert parameter_error_pct(
        beams_kb, "ClMass", {"EI": 8.505, "tip_mass": 0.02}, "ClMass", {"EI": 8.505}
    ) == pytest.approx(100 * 0.5 / 4)


def test_run_prints_the_verdict_units_and_summary_and_the_packet_log_with_verbose(capsys):
    assert main(["run", str(SHORT)]) == 0
    out = capsys.readouterr().out
    assert "What the monitors decided:" in out and "cmr: 15 packets (0 bad)" in out
    assert "packet #" not in out
    for heading in (
        "t [s]",
        "peak u [N]",
        "rms u [N]",
        "energy end [J]",
        "gain err [% of ideal]",
        "zeta_1 [1]",
        "r [J/N^2]",
        "settle [s]",
        "gain used",
        "alarm",
    ):
        assert heading in out, heading
    assert "Verdict: per configuration and metric" in out
    assert "gain error [% of ideal]" in out and "margin [metric unit]" in out and "margin [% of runner-up]" in out
    assert "wins outright of 14 (configuration, metric) verdicts" in out
    assert out.rstrip().splitlines()[-1].startswith("CPU time")
    assert main(["run", str(SHORT), "--method", "cmr", "--verbose"]) == 0
    verbose = capsys.readouterr().out
    assert "packet #0: ok h=" in verbose and "healthy [healthy]" in verbose
    assert "cmr: 15 packets (0 bad), 1 identifications (1 matched), 1 swaps, 0 retunes, 0 alarms" in verbose


def test_the_report_has_the_verdict_and_units(short_study, tmp_path):
    from cmr_kb.loop import write_report

    write_report(short_study, tmp_path)
    report = (tmp_path / "report.md").read_text()
    assert "## Verdict" in report and "wins outright of" in report
    assert "- better: which way wins" in report and "peak u [N]" in report
    assert json.loads((tmp_path / "results.json").read_text())["verdict"]
    assert len(packet_log_lines(short_study.run, "cmr")) == len(short_study.run.runs["cmr"].log.events)
    # The energy left at the first configuration's end is what the switch carried over from.
    for method, rows in short_study.results.items():
        account = short_study.run.runs[method].energy[0]
        assert rows[0].energy_end_j == account.before and account.t == rows[1].t
        assert rows[1].energy_end_j == short_study.run.runs[method].final_energy_j
        assert math.isfinite(rows[1].energy_end_j)
    assert "energy end [J]" in comparison_table(short_study)
