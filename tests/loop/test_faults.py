"""Faults in the loop (issue 15, section 2): every fault case of scenarios/faults/, its outcome, the table.

Each shipped fault scenario runs once (CMR only, 3-4 s of simulated time).  For every fault:
the loop's controller is checked stable on the actual plant (sampled closed-loop poles for the
gain in effect, the faulty sensors' effect included), the loop's own detection is checked
against the outcome documented in the table of docs/guides/faults.md, and the event log
written to a file is checked complete and valid JSON lines.  The table is printed (``-s``) and,
with CMR_KB_FAULT_TABLE=path, written to that file.
"""

from __future__ import annotations

import hashlib
import json
import os
from collections import Counter
from pathlib import Path

import numpy as np
import pytest

from cmr_kb.errors import InputFormatError
from cmr_kb.loop import load_scenario, parse_scenario, run_scenario
from cmr_kb.loop.fault_cases import fault_outcomes, fault_table, max_pole_magnitude
from cmr_kb.loop.scenario import scenario_path
from cmr_kb.rules import EventLog
from cmr_kb.rules.eventlog import read_events

ROOT = Path(__file__).resolve().parents[2]
SCENARIOS = sorted((ROOT / "scenarios" / "faults").glob("*.toml"))

#: The documented outcome of each fault (scenario, fault index): the start of the loop's own first
#: event about it, or None where the loop cannot see the fault in its data (docs/guides/faults.md).
EXPECTED = {
    ("actuator_saturation", 0): None,  # no force measurement: the actuator clips silently
    ("actuator_saturation_measured", 0): "actuator_limited actuator 0",  # a load cell sees it
    ("change_during_identification", 0): "beyond_tolerance",
    ("crack", 0): None,  # EI x 0.3 over 5% of the span moves h less than the tolerance
    ("free_free", 0): "beyond_tolerance",
    ("knowledge_edit", 0): "knowledge_changed, valid = True",
    ("knowledge_edit", 1): "knowledge_changed, valid = False",
    ("nan_packets", 0): "packet refused: non-finite frequencies",
    ("sensor_drift", 0): "sensor_disagree outputs 0, 1",
    ("sensor_drift", 1): "beyond_tolerance",
    ("sensor_dropout", 0): "sensor_fault output 1 dead",
    ("sensor_dropout", 1): "sensor_fault output 0 missing",
    ("sensor_dropout", 2): "sensor_fault x = 0.55 m dead",
    ("sensor_dropout", 3): "sensor_fault x = 0.85 m missing",
    ("stuck_sensor", 0): "sensor_fault output 0 stuck",
    ("stuck_sensor", 1): "sensor_fault x = 0.25 m stuck",
}

#: The sensor guard's window: 0.05 s, 10 samples at the scenarios' 200 Hz (cmr_kb.loop.guard).
GUARD_SAMPLES = 10


@pytest.fixture(scope="module")
def fault_runs(tmp_path_factory):
    shipped = ROOT / "knowledge" / "beams.toml"
    before = hashlib.sha256(shipped.read_bytes()).hexdigest()
    out = {}
    for path in SCENARIOS:
        logfile = tmp_path_factory.mktemp(path.stem) / "cmr.jsonl"
        logs: dict[str, EventLog] = {}

        def log_for(name: str) -> EventLog:
            logs[name] = EventLog(logfile, keep=None)
            return logs[name]

        run = run_scenario(load_scenario(path), log_for=log_for)
        logs["cmr"].close()
        out[path.stem] = (run, logfile)
    after = hashlib.sha256(shipped.read_bytes()).hexdigest()
    return out, before == after


@pytest.fixture(scope="module")
def outcomes(fault_runs):
    runs, _ = fault_runs
    return {stem: fault_outcomes(run) for stem, (run, _) in runs.items()}


def test_every_fault_case_has_a_scenario():
    kinds = set()
    for path in SCENARIOS:
        kinds |= {f.kind for f in load_scenario(path).scenario.fault}
    assert kinds == {
        "sensor_dropout",
        "stuck_sensor",
        "sensor_drift",
        "nan_packets",
        "actuator_saturation",
        "structural_change",
        "crack",
        "free_free",
        "knowledge_edit",
    }
    assert {(p.stem, i) for p in SCENARIOS for i in range(len(load_scenario(p).scenario.fault))} == set(EXPECTED)
    # A shipped fault case runs by name: `cmr-kb run faults/crack`.
    assert scenario_path("faults/crack") == ROOT / "scenarios" / "faults" / "crack.toml"


def test_table_of_cases_and_outcomes(outcomes):
    rows = [o for stem in sorted(outcomes) for o in outcomes[stem]]
    table = fault_table(rows)
    print("\n" + table)
    if os.environ.get("CMR_KB_FAULT_TABLE"):
        Path(os.environ["CMR_KB_FAULT_TABLE"]).write_text(table, encoding="utf-8")
    assert len(table.strip().splitlines()) == 2 + len(EXPECTED)


def test_controller_stays_stable(outcomes, fault_runs):
    runs, _ = fault_runs
    for stem, rows in outcomes.items():
        run = runs[stem][0]
        for o in rows:
            assert not o.diverged, (stem, o.fault)
            assert np.all(np.isfinite(run.runs["cmr"].velocity)), stem
            assert o.final_pole <= 1.0 + 1e-9, (stem, o.final_pole)
            if o.rigid_modes or o.max_pole < 1.0:
                continue
            # The one place the loop on the actual plant is unstable without a rigid-body mode: a
            # feedback sensor stuck, inside the guard's window before it is flagged.  The stuck
            # displacement leaves the velocity column alone, |z| = 1.00017 on the design's model
            # (tests/loop/test_sensor_loss.py); from the flag on, the guard's degraded gain holds.
            assert stem == "stuck_sensor", (stem, o.fault, o.max_pole)
            stuck = run.scenario.fault[0]
            flagged = stuck.t + rows[0].delay_s
            assert stuck.t <= o.max_pole_t < flagged and rows[0].delay_s == pytest.approx(GUARD_SAMPLES * run.dt)
            assert max_pole_magnitude(run, "cmr", after=flagged)[0] < 1.0


def test_free_free_falls_back_to_rate_feedback(fault_runs, outcomes):
    run, _ = fault_runs[0]["free_free"]
    events = list(run.runs["cmr"].log.events)
    # The clamped design's displacement gain drives a rigid-body mode of the released link out of
    # the unit circle (measured, reported in the table) until the divergence watch switches the
    # feedback off; the rate-feedback fallback starts from the gain it switched off.
    off = [e for e in events if e["type"] == "feedback_off"]
    fallback = [e for e in events if e["type"] == "fallback"]
    assert outcomes["free_free"][0].max_pole > 1.0
    assert len(off) == 1 and run.scenario.fault[0].t < off[0]["t"]
    assert len(fallback) == 1 and fallback[0]["t"] > off[0]["t"] and "feedback is off" in fallback[0]["reason"]
    # From the watch on, no pole outside the unit circle: the rigid-body rotation the single
    # actuator cannot hold stays at z = 1 (marginal).
    worst, _, _, rigid = max_pole_magnitude(run, "cmr", after=off[0]["t"])
    assert rigid == 2 and worst <= 1.0 + 1e-9
    G = run.runs["cmr"].epochs[-1].G
    # Displacement column off; the velocity gain made passive (positive), at most the design's: a
    # sampled optimum's velocity term can be negative where its displacement term compensates.
    assert G[0, 0] == 0.0 and 0 < G[0, 1] <= abs(run.initial.G[0, 1])


def test_loop_detects_the_faults_itself(outcomes):
    for stem, rows in outcomes.items():
        for i, o in enumerate(rows):
            expected = EXPECTED[(stem, i)]
            if expected is None:
                assert o.detection == "not detected", (stem, i, o.detection)
            else:
                assert o.detection.startswith(expected), (stem, i, o.detection)


def test_guard_flags_feedback_sensors_after_its_window(outcomes, fault_runs):
    dt = fault_runs[0]["sensor_dropout"][0].dt
    dead, missing = outcomes["sensor_dropout"][:2]
    assert dead.delay_s == pytest.approx(GUARD_SAMPLES * dt)
    assert missing.delay_s == pytest.approx(0.0)  # a NaN sample is flagged the sample it arrives
    assert outcomes["stuck_sensor"][0].delay_s == pytest.approx(GUARD_SAMPLES * dt)
    # Both come back once the fault is over and they change again for a window.
    assert "output 1 back" in dead.actions and "output 0 back" in missing.actions


def test_pair_check_finds_the_drift_and_raises_no_false_alarm(fault_runs, outcomes):
    runs, _ = fault_runs
    for stem, (run, _) in runs.items():
        events = [e for e in run.runs["cmr"].log.events if e["type"] in ("sensor_disagree", "sensor_agree")]
        if stem != "sensor_drift":
            assert events == [], stem  # every other case has a consistent displacement-velocity pair
            continue
        drift = run.scenario.fault[0]
        disagree, agree = events
        # The first window that ends beyond the limit and the next one: the measured ratio is the
        # displacement gain over the velocity gain, 1 / (1 + rate (t - t0)) averaged over the window.
        assert drift.t < disagree["t"] < drift.t_end and disagree["ratio"] < 1 / 1.25
        assert 1 / drift.gain(disagree["t"] - run.dt) < disagree["ratio"] < 1 / drift.gain(disagree["t"] - 0.25)
        assert agree["t"] > drift.t_end and abs(agree["ratio"] - 1) < 0.25


def test_nan_packets_never_reach_h(fault_runs):
    run, _ = fault_runs[0]["nan_packets"]
    packets = [e for e in run.runs["cmr"].log.events if e["type"] == "packet"]
    bad = [e for e in packets if 1.0 - 1e-9 <= e["t"] < 2.0 - 1e-9]
    assert len(bad) == 4 and all(e["status"] == "bad" and e["h"] == "nan" for e in bad)
    assert all(e["status"] == "ok" and isinstance(e["h"], float) for e in packets if e not in bad)
    probes = [e for e in run.runs["cmr"].log.events if e["type"] == "decision" and e["kind"] == "request_probe"]
    assert probes and probes[0]["t"] == pytest.approx(1.5)  # probe_after = 3 bad packets: 1.0, 1.25, 1.5


def test_saturated_force_stays_within_the_limit(fault_runs):
    run, _ = fault_runs[0]["actuator_saturation"]
    limit = run.scenario.fault[0].limit
    u = run.runs["cmr"].inputs
    assert float(np.nanmax(np.abs(u))) <= limit
    assert np.count_nonzero(np.isclose(np.abs(u), limit)) > 0


def test_a_load_cell_sees_the_clipping_and_changes_nothing(fault_runs):
    silent, _ = fault_runs[0]["actuator_saturation"]
    seen, _ = fault_runs[0]["actuator_saturation_measured"]
    # The check only observes: the same run, sample for sample.
    np.testing.assert_array_equal(seen.runs["cmr"].velocity, silent.runs["cmr"].velocity)
    np.testing.assert_array_equal(seen.runs["cmr"].inputs, silent.runs["cmr"].inputs)
    events = list(seen.runs["cmr"].log.events)
    limited = [e for e in events if e["type"] == "actuator_limited"]
    end = [e for e in events if e["type"] in ("actuator_recovered", "actuator_limited_end")]
    injected = next(e for e in events if e["type"] == "fault" and e.get("phase") == "end")
    # The injector's own count of samples whose command exceeded the limit, against the check's count
    # of samples applied short by more than 1%: the difference is the commands between the limit and
    # limit / 0.99, one as an episode enters saturation and one as it leaves (the command moves by
    # more than 1% of the limit per sample there: measured 2 for the one episode).
    assert limited and end
    assert 0 <= injected["saturated_samples"] - sum(e["clipped_samples"] for e in end) <= 2 * len(end)
    assert max(e["peak_commanded"] for e in end) == pytest.approx(injected["peak_commanded"])
    assert not [e for e in silent.runs["cmr"].log.events if e["type"].startswith("actuator")]


def test_actuator_check_recovers_after_its_quiet_time():
    from cmr_kb.loop.guard import ACTUATOR_QUIET_S, ActuatorCheck

    log = EventLog(None)
    rate = 100.0
    check = ActuatorCheck(1, rate, log)
    t = np.arange(300) / rate
    commanded = np.where(t < 1.0, 3.0 * np.sin(2 * np.pi * 2.0 * t), 0.5 * np.sin(2 * np.pi * 2.0 * t))
    applied = np.clip(commanded, -1.0, 1.0)
    for k in range(t.size):
        check.check(float(t[k]), commanded[k : k + 1], applied[k : k + 1])
    check.finish(float(t[-1]))
    events = list(log.events)
    assert [e["type"] for e in events] == ["actuator_limited", "actuator_recovered"]
    # By brute force: the samples with |3 sin| > 1 before 1 s, and the last of them plus the quiet time.
    clipped = np.flatnonzero(np.abs(commanded) > 1.0 / 0.99)
    assert events[1]["clipped_samples"] == clipped.size
    assert events[0]["t"] == pytest.approx(t[clipped[0]])
    assert events[1]["t"] == pytest.approx(t[clipped[-1]] + ACTUATOR_QUIET_S)
    assert events[1]["peak_commanded"] == pytest.approx(np.abs(commanded).max())


def test_change_falls_inside_the_pending_window(fault_runs):
    run, _ = fault_runs[0]["change_during_identification"]
    events = list(run.runs["cmr"].log.events)
    swap = next(e for e in events if e["type"] == "swap")
    active = next(e for e in events if e["type"] == "gain_active")
    t_change = run.scenario.fault[0].t
    assert swap["t"] < t_change < active["t"]
    later = [e for e in events if e["type"] == "identification" and e["t"] > t_change]
    assert later and later[0]["model"] == "ClSupp" and later[0]["match"]


def test_knowledge_edit_leaves_the_loaded_knowledge_and_the_users_file(fault_runs):
    runs, untouched = fault_runs
    assert untouched
    run, _ = runs["knowledge_edit"]
    assert run.faults is not None and not run.faults.workdir.exists()  # the private copy is gone
    changed = [e for e in run.runs["cmr"].log.events if e["type"] == "knowledge_changed"]
    assert [e["valid"] for e in changed] == [True, False]
    assert all(e["loaded_sha256"] != e["new_sha256"] for e in changed)
    # The rules keep the loaded tolerance (3.0): h between 0.5 and 3 after the edit is still healthy.
    after = [e for e in run.runs["cmr"].log.events if e["type"] == "decision" and e["t"] > 1.0]
    assert after and all(e["kind"] == "healthy" for e in after)
    assert any(e["details"]["h"] > 0.5 for e in after)


def test_no_log_data_lost(fault_runs):
    for stem, (run, logfile) in fault_runs[0].items():
        log = run.runs["cmr"].log
        lines = logfile.read_text(encoding="utf-8").splitlines()
        assert all(json.loads(line)["type"] for line in lines)
        from_file = list(read_events(logfile))
        assert len(from_file) == len(lines) == log.written == len(log.events), stem
        assert Counter(e["type"] for e in from_file) == Counter(e["type"] for e in log.events), stem
        kinds = Counter(e["type"] for e in from_file)
        assert kinds["packet"] == len(run.inputs.packets), stem
        starts = [e for e in from_file if e["type"] == "fault" and e["phase"] == "start"]
        assert len(starts) == len(run.scenario.fault), stem


BASE = (ROOT / "tests" / "loop" / "short.toml").read_text(encoding="utf-8")


@pytest.mark.parametrize(
    "table, message",
    [
        ('kind = "stuck_sensor"\nt = 1.0\noutput = 2', "output = 2 but the controller measures 2 outputs"),
        ('kind = "sensor_dropout"\nt = 1.0\ntarget = "packet"\nx = 0.3', "no packet sensor at x = 0.3 m"),
        ('kind = "sensor_drift"\nt = 1.0\noutput = 1\nrate_per_s = -0.5', "reaches 0 before t = 4 s"),
        ('kind = "crack"\nt = 1.0\nt_end = 2.0\nx = 0.5\nwidth = 0.05\nei_factor = 0.3', "t_end makes no sense"),
        ('kind = "crack"\nt = 1.0\nx = 0.5\nwidth = 0.05\nei_factor = 1.5', "less than 1"),
        ('kind = "actuator_saturation"\nt = 0.0\nlimit = 0.0', "greater than 0"),
        ('kind = "nan_packets"\nt = 5.0', "not before the end of the run"),
        ('kind = "melted"\nt = 1.0', "does not match any of the expected tags"),
        ('kind = "structural_change"\nt = 2.5\nframe = "Nope"', "unknown model 'Nope'"),
    ],
)
def test_impossible_faults_are_refused_with_their_line(table, message):
    text = BASE + "\n[[fault]]\n" + table + "\n"
    header = len(BASE.splitlines()) + 2
    with pytest.raises(InputFormatError) as err:
        parse_scenario(text, Path("bad.toml"))
    assert message in str(err.value)
    line = err.value.line
    assert line is not None and header <= line <= header + len(table.splitlines())
