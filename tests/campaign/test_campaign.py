"""Campaigns: validation, seeds independent of the workers, resuming after a kill, failing trials,
the intervals of the summary against published values, and the figures against known truths."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from cmr_kb.campaign import run as campaign_module
from cmr_kb.campaign.report import poisson_rate_interval, summarize, wilson_interval
from cmr_kb.campaign.run import local_cluster, read_results, run_campaign
from cmr_kb.campaign.spec import parse_campaign
from cmr_kb.cli import main
from cmr_kb.errors import CmrKbError, InputFormatError

ROOT = Path(__file__).resolve().parents[2]

IDENTIFICATION = """\
name = "id_test"
study = "identification"
seed = 11
replicates = 2
identify = "model"

[grid]
noise = [0.0, 0.15]
frames = ["ClFree", "ClMass", "PinFree", "ClSupp"]
offset = [0.0, 0.05]
"""

FALSE_ALARM = """\
name = "fa_test"
study = "false-alarm"
seed = 3
replicates = 2

[grid]
noise = [0.0, 0.2]
frames = ["ClFree"]
tolerance = [2.0]

[false_alarm]
packets = 30
period_s = 0.5
"""


def _write(tmp_path: Path, text: str, name: str = "c.toml") -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


def _results(directory: Path) -> dict[str, dict]:
    return {r["key"]: r["result"] for r in read_results(directory)}


# --- intervals against published tables -------------------------------------------------


def test_wilson_interval_matches_the_closed_form():
    # Wilson (1927): (p + z^2/2n -+ z sqrt(p(1-p)/n + z^2/4n^2)) / (1 + z^2/n), z = 1.959964.
    z = 1.959963984540054
    for k, n in ((0, 10), (8, 10), (81, 263), (50, 50)):
        p = k / n
        centre = (p + z * z / (2 * n)) / (1 + z * z / n)
        half = z * np.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
        assert wilson_interval(k, n) == pytest.approx((centre - half, centre + half), abs=1e-12)
    # Newcombe (1998), Table I, 81/263, method 3 (Wilson): 0.2553 to 0.3662.
    assert wilson_interval(81, 263) == pytest.approx((0.2553, 0.3662), abs=1e-4)


def test_poisson_rate_interval_matches_the_exact_tables():
    # Exact 95% limits of a Poisson count (Garwood 1936; e.g. Ulm 1990, Table 1).
    assert poisson_rate_interval(0, 1.0) == pytest.approx((0.0, 3.689), abs=1e-3)
    assert poisson_rate_interval(1, 1.0) == pytest.approx((0.0253, 5.572), abs=1e-3)
    assert poisson_rate_interval(2, 1.0) == pytest.approx((0.242, 7.225), abs=1e-3)
    # A rate is the count's limits over the exposure.
    assert poisson_rate_interval(2, 4.0) == pytest.approx((0.242 / 4, 7.225 / 4), abs=1e-3)


# --- validation ---------------------------------------------------------------------------


@pytest.mark.parametrize(
    "replace, by, message, line_text",
    [
        ("noise = [0.0, 0.15]", "noise = [0.0, 1.5]", "grid.noise: 1.5 is not a fraction", "noise ="),
        (
            'frames = ["ClFree", "ClMass", "PinFree", "ClSupp"]',
            'frames = ["ClFree", "ClMas"]',
            "unknown model 'ClMas'",
            "frames =",
        ),
        ('identify = "model"', 'identify = "guess"', "'identify'", "identify ="),
        ("replicates = 2", "replicates = 0", "'replicates'", "replicates ="),
        (
            "offset = [0.0, 0.05]",
            "offset = [0.0, 0.05]\ntolerance = [2.0]",
            "grid.tolerance: not an axis",
            "tolerance =",
        ),
        ("noise = [0.0, 0.15]", "noise = [0.1, 0.1]", "listed twice", "noise ="),
        (
            'study = "identification"',
            'study = "identification"\nmetrics = ["speed"]',
            "'speed' is not a metric",
            "metrics =",
        ),
    ],
)
def test_a_bad_campaign_is_refused_at_its_line(tmp_path, replace, by, message, line_text):
    text = IDENTIFICATION.replace(replace, by)
    path = _write(tmp_path, text)
    with pytest.raises(InputFormatError) as info:
        parse_campaign(text, path)
    problem = str(info.value)
    assert message in problem
    line = next(i for i, row in enumerate(text.splitlines(), start=1) if row.startswith(line_text))
    assert f"{path}:{line}:" in problem


def test_the_command_refuses_a_bad_campaign_with_one_line_and_exit_2(tmp_path, capsys):
    path = _write(tmp_path, IDENTIFICATION.replace("noise = [0.0, 0.15]", "noise = [-0.1]"))
    assert main(["campaign", str(path), "--workers", "0", "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "grid.noise" in err[0]
    assert not (tmp_path / "out").exists()


def test_results_of_another_campaign_are_not_mixed_in(tmp_path, capsys):
    path = _write(tmp_path, FALSE_ALARM.replace("packets = 30", "packets = 2"))
    out = tmp_path / "out"
    assert main(["campaign", str(path), "--workers", "0", "--out", str(out)]) == 0
    path.write_text(FALSE_ALARM.replace("packets = 30", "packets = 3"))
    before = (out / "trials.jsonl").read_bytes()
    assert main(["campaign", str(path), "--workers", "0", "--out", str(out)]) == 2
    assert "another campaign" in capsys.readouterr().err
    assert (out / "trials.jsonl").read_bytes() == before


# --- seeds, resuming, failures ------------------------------------------------------------


def test_trial_keys_are_unique_and_the_grid_is_complete(tmp_path):
    loaded = parse_campaign(IDENTIFICATION, _write(tmp_path, IDENTIFICATION))
    keys = [t.key for t in loaded.trials()]
    assert len(keys) == len(set(keys)) == loaded.trial_count == 2 * 4 * 2 * 2


def test_two_dask_workers_give_the_results_of_one_process(tmp_path, monkeypatch):
    # The workers import cmr_kb: from the checkout when it is not installed.
    monkeypatch.setenv("PYTHONPATH", os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")]))
    loaded = parse_campaign(IDENTIFICATION, _write(tmp_path, IDENTIFICATION))
    alone = run_campaign(loaded, tmp_path / "alone", workers=0)
    spread = run_campaign(loaded, tmp_path / "dask", workers=2, batch_size=3)
    assert alone.ran == spread.ran == loaded.trial_count
    assert _results(tmp_path / "alone") == _results(tmp_path / "dask")
    workers = {r["worker"] for r in read_results(tmp_path / "dask")}
    assert os.getpid() not in workers and len(workers) == 2
    # A running cluster, by its scheduler's address (--scheduler), with other batches: the
    # campaign's own cluster, whose workers must run without Dask's profiler and with its
    # housekeeping slowed (they took 0.15 of a core per second at the defaults).
    from dask.distributed import Client

    before = {name: os.environ.get(name) for name in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS")}
    with local_cluster(1) as cluster, Client(cluster) as client:
        # The nannies' OMP_NUM_THREADS=1 stays theirs: this process keeps its own environment.
        assert {name: os.environ.get(name) for name in before} == before
        settings = client.run(
            lambda dask_worker: (
                sorted(dask_worker.periodic_callbacks),
                dask_worker.periodic_callbacks["memory_monitor"].callback_time,
                dask_worker.periodic_callbacks["tick"].callback_time,
            )
        )
        remote = run_campaign(loaded, tmp_path / "remote", scheduler=cluster.scheduler_address, batch_size=7)
    ((callbacks, memory_ms, tick_ms),) = settings.values()
    assert "profile" not in callbacks and memory_ms == 1000 and tick_ms == 1000
    assert remote.ran == loaded.trial_count
    assert _results(tmp_path / "remote") == _results(tmp_path / "alone")


def test_an_unreachable_scheduler_is_one_error(tmp_path):
    loaded = parse_campaign(FALSE_ALARM, _write(tmp_path, FALSE_ALARM))
    with pytest.raises(CmrKbError, match="--scheduler: cannot reach tcp://127.0.0.1:9"):
        run_campaign(loaded, tmp_path / "out", scheduler="tcp://127.0.0.1:9")


def test_a_killed_campaign_resumes_and_runs_no_trial_twice(tmp_path):
    spec = FALSE_ALARM.replace("replicates = 2", "replicates = 12")
    path = _write(tmp_path, spec)
    out = tmp_path / "out"
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")])}
    command = [sys.executable, "-m", "cmr_kb", "campaign", str(path), "--workers", "0", "--out", str(out)]
    proc = subprocess.Popen(command, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    results = out / "trials.jsonl"
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline:
        if results.exists() and results.read_bytes().count(b"\n") >= 4:
            break
        time.sleep(0.05)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    held = results.read_bytes().count(b"\n")
    assert 4 <= held < 24, "the kill came too late to test resuming"
    with open(results, "ab") as fh:  # a write the kill tore in half
        fh.write(b'{"key": "noise=0.2|tolerance=2.0|frames=ClFree|rep=11", "coord')
    done = subprocess.run(command + ["--json"], env=env, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    summary = json.loads(done.stdout)
    assert summary["skipped"] == held and summary["ran"] == 24 - held and summary["recorded"] == 24
    keys = [json.loads(line)["key"] for line in results.read_text().splitlines()]
    assert len(keys) == len(set(keys)) == 24
    fresh = run_campaign(parse_campaign(spec, path), tmp_path / "fresh", workers=0)
    assert fresh.ran == 24
    assert _results(out) == _results(tmp_path / "fresh")


def test_a_trial_that_raises_is_recorded_and_the_campaign_goes_on(tmp_path, monkeypatch):
    real = campaign_module._STUDIES["identification"]

    def flaky(ctx, payload, trial, rng):
        if trial.replicate == 1 and trial.value("frames") == "ClMass":
            raise ValueError("sensor cable unplugged")
        return real(ctx, payload, trial, rng)

    monkeypatch.setitem(campaign_module._STUDIES, "identification", flaky)
    loaded = parse_campaign(IDENTIFICATION, _write(tmp_path, IDENTIFICATION))
    run = run_campaign(loaded, tmp_path / "out", workers=0)
    failed = [r for r in run.records if r["error"]]
    assert run.complete and len(failed) == run.failed == 4
    assert all(r["error"] == "ValueError: sensor cable unplugged" and r["result"] is None for r in failed)
    rows = summarize(loaded, run.records)
    assert sum(r.failed for r in rows) == 4
    # Failed trials are done: a rerun runs nothing.
    assert run_campaign(loaded, tmp_path / "out", workers=0).ran == 0


def test_without_dask_the_command_says_how_to_install_it(tmp_path, monkeypatch, capsys):
    monkeypatch.setitem(sys.modules, "dask.distributed", None)
    path = _write(tmp_path, FALSE_ALARM)
    assert main(["campaign", str(path), "--workers", "2", "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert "pip install '.[campaign]' in a checkout" in err and "'cmr-kb[campaign]'" in err and "--workers 0" in err


# --- figures against known truths ---------------------------------------------------------


def test_exact_data_identify_every_form_and_raise_no_alarm(tmp_path):
    loaded = parse_campaign(IDENTIFICATION, _write(tmp_path, IDENTIFICATION))
    run = run_campaign(loaded, tmp_path / "id", workers=0)
    exact = [
        r for r in summarize(loaded, run.records) if r.conditions["noise"] == 0.0 and r.conditions["offset"] == 0.0
    ]
    assert len(exact) == 4 and all(r.figures["accuracy"] == 1.0 for r in exact)
    fa = parse_campaign(FALSE_ALARM, _write(tmp_path, FALSE_ALARM, "fa.toml"))
    rows = summarize(fa, run_campaign(fa, tmp_path / "fa", workers=0).records)
    quiet = next(r for r in rows if r.conditions["noise"] == 0.0)
    # 2 trials x 30 packets x 0.5 s = 30 s monitored; exact data: h = 0, no alarm.
    assert quiet.figures["hours"] == pytest.approx(30 / 3600)
    assert quiet.figures["alarms"] == 0 and quiet.figures["beyond_tolerance"] == 0
    assert quiet.figures["alarms_per_hour_high"] == pytest.approx(3.689 * 3600 / 30, rel=1e-3)


def test_parameter_errors_are_measured_against_the_plant_drawn(tmp_path):
    text = """\
name = "par_test"
study = "parameters"
seed = 5
replicates = 2
[grid]
noise = [0.0]
frames = ["ClFree"]
offset = [0.25]
"""
    loaded = parse_campaign(text, _write(tmp_path, text))
    run = run_campaign(loaded, tmp_path / "out", workers=0)
    from cmr_kb.campaign.run import _plant_overrides, trial_rng
    from cmr_kb.structures import spec_for_frame

    nominal = spec_for_frame(loaded.kb, "ClFree")
    records = {r["key"]: r for r in run.records}
    for trial in loaded.trials():
        record = records[trial.key]
        drawn = _plant_overrides(loaded.kb, "ClFree", 0.25, trial_rng(5, trial))
        # The plant really is off nominal (the prior), by up to 25%:
        assert 0 < abs(drawn["EI"] / nominal.EI - 1) <= 0.25
        # and noise-free mass-normalized modes give EI and rhoA back to well within 0.1%.
        assert record["result"]["correct"]
        assert abs(record["result"]["EI_error_pct"]) < 0.1 and abs(record["result"]["rhoA_error_pct"]) < 0.1


def test_the_command_pools_by_an_axis_and_writes_the_report(tmp_path, capsys):
    path = _write(tmp_path, IDENTIFICATION)
    report = tmp_path / "report"
    assert (
        main(
            [
                "campaign",
                str(path),
                "--workers",
                "0",
                "--out",
                str(tmp_path / "out"),
                "--by",
                "noise",
                "--report",
                str(report),
                "--json",
            ]
        )
        == 0
    )
    summary = json.loads(capsys.readouterr().out)
    # Pooled over 4 plants x 2 offsets x 2 replicates per noise level.
    assert [(r["noise"], r["trials"]) for r in summary["summary"]] == [(0.0, 16), (0.15, 16)]
    text = (report / "report.md").read_text()
    assert "## Every plant pooled" in text and "| 0.15 | ClMass |" in text
    assert (report / "accuracy.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert main(["campaign", str(path), "--workers", "0", "--out", str(tmp_path / "out"), "--by", "speed"]) == 2
    assert "--by" in capsys.readouterr().err


def test_the_knowledge_is_parsed_once_per_process_not_per_trial(tmp_path, monkeypatch):
    calls = []
    real = campaign_module.parse_knowledge
    monkeypatch.setattr(campaign_module, "parse_knowledge", lambda *a, **k: calls.append(a) or real(*a, **k))
    monkeypatch.setattr(campaign_module, "_CONTEXTS", {})
    loaded = parse_campaign(FALSE_ALARM, _write(tmp_path, FALSE_ALARM))
    run = run_campaign(loaded, tmp_path / "out", workers=0, batch_size=1)
    assert run.ran == 4 and len(calls) == 1


# --- modes per packet and sensor sets -----------------------------------------------------

MODES_AND_SENSORS = IDENTIFICATION.replace(
    'frames = ["ClFree", "ClMass", "PinFree", "ClSupp"]', 'frames = ["ClFree", "ClMass"]'
).replace("offset = [0.0, 0.05]", 'modes = [1, 4]\nsensors = [[0.4], [0.25, 0.55, 0.85]]\nsearch = ["astar"]')


def test_packets_carry_the_modes_and_sensors_of_their_grid_point(tmp_path):
    from cmr_kb.campaign.run import _measured_packet

    loaded = parse_campaign(MODES_AND_SENSORS, _write(tmp_path, MODES_AND_SENSORS))
    assert loaded.axes[-2:] == ("modes", "sensors")
    assert loaded.trial_count == 2 * 2 * 2 * 2 * 2
    packet, normalized = _measured_packet(loaded.kb, "ClFree", {}, 0.0, "packets", np.random.default_rng(0), 1, [0.4])
    # The cantilever's first mode (Euler-Bernoulli, beta L = 1.875104), unit modal mass:
    # phi(x) = (cosh bx - cos bx - s (sinh bx - sin bx)) / sqrt(rhoA L), s = (cosh bL + cos bL) / (sinh bL + sin bL).
    # 20 cubic Hermite elements put the first frequency within 1e-7 and the shape within 1e-5
    # of the continuum: 1e-4 relative is the tolerance.
    EI, rhoA, L, bL = 7.875, 0.405, 1.0, 1.8751040687
    b = bL / L
    s = (np.cosh(bL) + np.cos(bL)) / (np.sinh(bL) + np.sin(bL))
    phi = (np.cosh(b * 0.4) - np.cos(b * 0.4) - s * (np.sinh(b * 0.4) - np.sin(b * 0.4))) / np.sqrt(rhoA * L)
    assert normalized and packet.sensors_x == (0.4,) and packet.omega.shape == (1,)
    assert packet.omega[0] == pytest.approx(b**2 * np.sqrt(EI / rhoA), rel=1e-4)
    assert abs(packet.shapes[0, 0]) == pytest.approx(phi, rel=1e-4)
    run = run_campaign(loaded, tmp_path / "ms", workers=0)
    for record in run.records:
        assert record["result"]["modes"] == record["coordinates"]["modes"]
    # A* finds the least J, and exact data give the true form J = 0: it identifies each form
    # whatever the modes and sensors (one mode at one sensor still tells a payload from none,
    # the first frequencies differ by 15 %).  Best-first need not: on 4 modes at x = 0.4 m alone
    # it ends on SprgFree for ClMass (J = 0.14), the tree is not well ordered for that packet.
    exact = [r for r in summarize(loaded, run.records) if r.conditions["noise"] == 0.0]
    assert len(exact) == 2 * 2 * 2 and all(r.figures["accuracy"] == 1.0 for r in exact)


def test_a_campaign_without_the_new_axes_keeps_its_trials():
    loaded = parse_campaign(IDENTIFICATION)
    assert loaded.axes == ("noise", "frames", "offset", "search", "source")
    first = next(loaded.trials())
    assert first.key == "noise=0.0|frames=ClFree|offset=0.0|search=best-first|source=packets|rep=0"
    assert first.spawn_key == (0, 0, 0, 0, 0, 0)


@pytest.mark.parametrize(
    "grid, message",
    [
        ("sensors = [[0.4, 1.2]]", "grid.sensors[0]: x = 1.2 m is outside ClFree's beam [0, 1] m"),
        ("sensors = [[0.4, 0.4]]", "grid.sensors[0]: a position is listed twice"),
        ("sensors = [[0.4], [0.4]]", "grid.sensors: a value is listed twice"),
        ("modes = [0]", "grid.modes.0"),
        ("modes = [2, 2]", "grid.modes: a value is listed twice"),
    ],
)
def test_bad_modes_and_sensors_are_refused_at_their_line(tmp_path, grid, message):
    text = IDENTIFICATION.replace("offset = [0.0, 0.05]", f"offset = [0.0, 0.05]\n{grid}")
    path = _write(tmp_path, text)
    with pytest.raises(InputFormatError) as info:
        parse_campaign(text, path)
    line = next(i for i, row in enumerate(text.splitlines(), start=1) if row.startswith(grid.split(" ")[0]))
    assert message in str(info.value) and f"{path}:{line}:" in str(info.value)


def test_modes_and_sensors_are_not_axes_of_a_false_alarm_study(tmp_path):
    text = FALSE_ALARM.replace("tolerance = [2.0]", "tolerance = [2.0]\nmodes = [1]")
    with pytest.raises(InputFormatError, match="grid.modes: not an axis of the false-alarm study"):
        parse_campaign(text, _write(tmp_path, text))


# --- study campaigns: the claims on random plants -----------------------------------------

STUDY = f"""\
name = "study_test"
study = "study"
scenario = "{(ROOT / "tests" / "loop" / "short.toml").as_posix()}"
seed = 5
replicates = 2

[plants]
spread = 0.20
"""


def _case(cmr, est, fixed):
    keys = ("stable", "cost_increase_pct", "first_mode_damping", "settling_time_s")
    return {name: dict(zip(keys, values)) for name, values in (("cmr", cmr), ("est", est), ("fixed", fixed))}


@pytest.mark.parametrize(
    "case, holds",
    [
        # stable, cost +%, zeta_1, settling [s]
        (
            _case((True, 0.1, 0.05, 1.0), (True, 5.0, 0.04, 2.0), (True, 30.0, 0.02, 3.0)),
            {"cmr_stable", "cmr_cost_below_both", "cmr_damping_at_least_fixed", "cmr_settles_faster"},
        ),
        # EST diverged: no cost, no settling (infinite); Fixed equal to CMR on damping and cost.
        (
            _case((True, 0.1, 0.05, 1.0), (False, None, -0.01, None), (True, 0.1, 0.05, 0.5)),
            {"cmr_stable", "cmr_damping_at_least_fixed", "est_or_fixed_unstable"},
        ),
        # CMR diverged too: nothing CMR claims holds, the others' instability does.
        (
            _case((False, None, None, None), (False, None, None, None), (True, 2.0, 0.01, 4.0)),
            {"est_or_fixed_unstable"},
        ),
    ],
)
def test_each_claim_is_judged_on_one_case_as_stated(case, holds):
    from cmr_kb.campaign.report import CLAIMS, claim_holds

    assert {c for c in CLAIMS if claim_holds(c, case)} == holds


@pytest.mark.parametrize(
    "replace, by, message",
    [
        ("replicates = 2", "replicates = 2\n[grid]\nnoise = [0.1]", "grid: a study campaign has no grid"),
        ("spread = 0.20", "spread = 1.0", "plants.spread"),
        ('study = "study"', 'study = "identification"', "plants: only a study campaign draws plants"),
    ],
)
def test_a_bad_study_campaign_is_refused(tmp_path, replace, by, message):
    text = STUDY.replace(replace, by)
    with pytest.raises(InputFormatError, match=message.replace("(", r"\(")):
        parse_campaign(text, _write(tmp_path, text))


def test_only_loop_and_study_campaigns_run_a_scenario(tmp_path):
    text = STUDY.replace('study = "study"', 'study = "identification"').replace("[plants]\nspread = 0.20\n", "")
    with pytest.raises(InputFormatError, match="scenario: only a loop or study campaign runs a scenario"):
        parse_campaign(text, _write(tmp_path, text))


def test_a_study_needs_all_three_methods(tmp_path):
    scenario = (
        (ROOT / "tests" / "loop" / "short.toml")
        .read_text()
        .replace('methods = ["cmr", "est", "fixed"]', 'methods = ["cmr"]')
    )
    path = _write(tmp_path, scenario, "one.toml")
    text = STUDY.replace((ROOT / "tests" / "loop" / "short.toml").as_posix(), path.as_posix())
    with pytest.raises(InputFormatError, match="a study compares CMR, EST and Fixed"):
        parse_campaign(text, _write(tmp_path, text))


def test_a_study_draws_one_beam_and_each_payload_and_summarises_the_claims(tmp_path):
    loaded = parse_campaign(STUDY, _write(tmp_path, STUDY))
    run = run_campaign(loaded, tmp_path / "study", workers=0)
    assert len(run.records) == 2 and not any(r["error"] for r in run.records)
    for record in run.records:
        result = record["result"]
        first, second = (c["overrides"] for c in result["configurations"])
        # short.toml: EI = 8.505 on both forms, rhoA and tip_mass (ClMass, 0.04 kg) from beams.toml.
        assert 0.8 <= result["EI_factor"] <= 1.2 and 0.8 <= result["rhoA_factor"] <= 1.2
        assert first["EI"] == second["EI"] == pytest.approx(8.505 * result["EI_factor"], rel=1e-12)
        assert first["rhoA"] == second["rhoA"] == pytest.approx(0.405 * result["rhoA_factor"], rel=1e-12)
        assert "tip_mass" not in first and 0.032 <= second["tip_mass"] <= 0.048
    rows = summarize(loaded, run.records)
    assert [r.conditions["configuration"] for r in rows] == ["1: ClMass", "every change"]
    for row in rows:
        cases = [r["result"]["configurations"][1] for r in run.records]
        from cmr_kb.campaign.report import claim_holds

        k = sum(claim_holds("cmr_stable", c) for c in cases)
        assert row.figures["cases"] == 2 and row.figures["cmr_stable"] == k / 2
        assert (row.figures["cmr_stable_low"], row.figures["cmr_stable_high"]) == pytest.approx(wilson_interval(k, 2))
