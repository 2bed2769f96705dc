"""A loop that diverges: where the simulation stops, what its results say, how the report shows it.

tests/loop/diverging.toml: the cantilever's gain at r = 0.01 holds the cantilever and not the
cantilever with a supported tip; Fixed diverges there (with the continuous design CMR and EST
do too), and the last configuration is never reached.
"""

import json

import numpy as np
import pytest

from cmr_kb.loop import UNCONTROLLED, comparison_table, format_loop_event
from cmr_kb.loop.report import report_markdown
from tests.loop.conftest import sampled_delayed_poles


def test_the_unstable_loop_stops_while_it_grows_at_its_poles_rate(diverging_study):
    run = diverging_study.run
    fixed = run.runs["fixed"]
    supported = run.forms[1]
    poles = sampled_delayed_poles(supported, fixed.epochs[0].G, run.dt)
    sigma = float(np.max(poles.real))
    # The scenario's premise: the cantilever's gain at r = 0.01 is unstable on the supported tip
    # (one pair, about +2.77 +- 822j rad/s with the continuous design).
    assert sigma > 1.0, "the cantilever's gain no longer destabilizes ClSupp: tests/loop/diverging.toml needs another r"
    t_div = fixed.diverged_at
    assert 1.0 < t_div < 4.5
    assert [e["t"] for e in fixed.log.events if e["type"] == "diverged"] == [t_div]
    # The record holds up to the divergence and nothing after it.
    kept = fixed.t <= t_div + 1e-9
    assert np.all(np.isfinite(fixed.velocity[kept])) and np.all(np.isnan(fixed.velocity[~kept]))
    # Between the knock at the change (1.0 s) and the stop, the envelope of the tip velocity
    # grows at the unstable pair's rate: least squares on log(peak) per 0.1 s window, from 1.5 s
    # when the stable modes the knock excited have died down.  5%: the largest of a window's 50
    # samples over 13 cycles of the 131 Hz mode lies within about 1% of the envelope (the sample
    # phase walks across the cycle), against a rise of 3.6 in log over the fit; measured 0.2%.
    starts = np.arange(1.5, t_div - 0.1, 0.1)
    peaks = [np.abs(fixed.velocity[(fixed.t >= a) & (fixed.t < a + 0.1)]).max() for a in starts]
    rate = np.polyfit(starts, np.log(peaks), 1)[0]
    assert rate == pytest.approx(sigma, rel=0.05)
    # It stops at about 20x the uncontrolled peak of the tip velocity (the bound is 100x on the
    # modal state), not where a 1e12 bound on the state would have let it run on to.
    free_peak = np.nanmax(np.abs(run.runs[UNCONTROLLED].velocity))
    assert 5 * free_peak < np.nanmax(np.abs(fixed.velocity)) < 1e3 * free_peak
    assert run.runs[UNCONTROLLED].diverged_at is None


def _diverged_methods(st):
    """The methods whose run diverged (Fixed's, by the scenario's premise, and with the designs
    of the continuous output-feedback also CMR's and EST's)."""
    names = [m for m in st.results if st.run.runs[m].diverged_at is not None]
    assert "fixed" in names
    return names


def test_the_configuration_it_diverged_in_and_the_later_ones_read_as_diverged(diverging_study):
    doc = diverging_study.to_dict()
    for method in _diverged_methods(diverging_study):
        rows = diverging_study.results[method]
        t_div = diverging_study.run.runs[method].diverged_at
        assert 1.0 < t_div < 4.5, method
        first, where, later = rows
        # Before: a stable loop, reported in numbers.
        assert first.stable and first.reached and first.diverged_at_s is None and not first.diverged
        assert first.peak_input > 0 and first.rms_input > 0
        # Where it diverged: not stable, and no effort or settling.
        assert where.reached and where.diverged_at_s == t_div and not where.stable
        assert where.peak_input is None and where.rms_input is None and where.settling_time_s is None
        # After: never reached.
        assert not later.reached and later.diverged_at_s == t_div and not later.stable
        assert later.peak_input is None and later.rms_input is None and later.swap_delay_s is None
        changes = doc["methods"][method]["changes"]
        assert [c["reached"] for c in changes] == [True, True, False]
        assert [c["diverged_at_s"] for c in changes] == [None, t_div, t_div]
        assert [c["stable"] for c in changes] == [True, False, False]
        for c in changes[1:]:
            assert c["control_effort"] == {"peak": None, "rms": None} and c["settling_time_s"] is None
    json.dumps(doc, allow_nan=False)


def test_the_table_the_report_and_the_log_mark_the_divergence(diverging_study):
    table = comparison_table(diverging_study).splitlines()
    header = table[0].split()
    assert "r" in header and "target" in header  # "target zeta_1"
    rows = {(line.split()[1], line.split()[2]): line for line in table[2:]}
    for method in _diverged_methods(diverging_study):
        assert "yes" in rows["ClFree", method].split() and "diverged" not in rows["ClFree", method]
        # stable, settle, energy end, peak u, rms u
        assert rows["ClSupp", method].split().count("diverged") == 5
        assert "not reached" in rows["Supported", method]
    # The verdict: a diverged or never reached loop wins nothing, and its numbers are not compared.
    from cmr_kb.loop.verdict import verdict

    for v in verdict(diverging_study)[1:]:
        for method in _diverged_methods(diverging_study):
            assert v.status[method] in ("diverged", "not reached")
            assert all(method not in mv.winners and mv.values[method] is None for mv in v.metrics)
    report = report_markdown(diverging_study, [])
    t_div = diverging_study.run.runs["fixed"].diverged_at
    assert f"fixed: diverged at t = {t_div:.4g} s on ClSupp (configuration 1)" in report
    assert "the later configuration was not reached" in report
    # Fixed never reached the switch to Supported: its energy account there reads diverged.
    assert report.count("| 4.5 | ClSupp | Supported |") == 3  # one row per method
    assert "| 4.5 | ClSupp | Supported | fixed | diverged | diverged | diverged |" in report
    event = next(e for e in diverging_study.run.runs["fixed"].log.events if e["type"] == "diverged")
    assert "the loop diverged" in format_loop_event(event) and "100 x" in format_loop_event(event)


def test_a_stable_run_is_not_marked(short_study):
    for rows in short_study.results.values():
        for r in rows:
            assert r.reached and r.diverged_at_s is None and not r.diverged
    assert all(short_study.run.runs[m].diverged_at is None for m in short_study.run.runs)


def test_the_command_line_says_when_the_loop_diverged(capsys):
    from cmr_kb.cli import main
    from tests.loop.conftest import DIVERGING

    # The divergence is the run's outcome: exit status 1.
    assert main(["run", str(DIVERGING), "--method", "fixed"]) == 1
    out = capsys.readouterr().out
    assert "the loop diverged" in out  # the decision log
    assert "fixed: diverged at t = 2.78 s on ClSupp (configuration 1)" in out
    assert "not reached" in out
