"""The run --json contract, the report files, and the command line."""

import json
import math

import numpy as np
import pytest
import scipy.linalg

from cmr_kb.cli import main
from cmr_kb.control import state_weight
from cmr_kb.loop import write_report
from tests.loop.conftest import SHORT, sampled_delayed_poles

CHANGE_KEYS = {
    "t",
    "true_form",
    "identified_form",
    "param_error_pct",
    "gain_error_pct",
    "cost_increase_pct",
    "stable",
    "reached",
    "diverged_at_s",
    "first_mode_damping",
    "closed_loop_poles",
    "settling_time_s",
    "control_effort",
    "swap_delay_s",
    "r",
    "target_damping",
    "gain_margin_db",
    "delay_margin_samples",
    "rolloff_rad_s",
    "energy_end_j",
    "identified_J",
    "match",
    "gain_used",
    "alarm",
    "energy_before_j",
    "energy_after_j",
}
VERDICT_KEYS = {"index", "t", "end", "true_form", "status", "metrics"}
METRIC_KEYS = {
    "metric",
    "label",
    "unit",
    "better",
    "values",
    "compared",
    "winners",
    "tie",
    "runner_up",
    "margin",
    "relative_margin_pct",
    "note",
}


def _check_contract(doc):
    assert set(doc) == {"scenario", "methods", "verdict"} and doc["scenario"] == "short"
    assert [v["t"] for v in doc["verdict"]] == [0.0, 1.5]
    for v in doc["verdict"]:
        assert set(v) == VERDICT_KEYS and set(v["status"]) == {"cmr", "est", "fixed"}
        for m in v["metrics"]:
            assert set(m) == METRIC_KEYS and set(m["values"]) == {"cmr", "est", "fixed"}
            assert m["better"] in ("lower", "higher") and m["unit"]
    assert set(doc["methods"]) == {"cmr", "est", "fixed"}
    for method in doc["methods"].values():
        assert set(method) == {"changes"}
        assert [c["t"] for c in method["changes"]] == [0.0, 1.5]
        # The plant's energy at the switch into each configuration (none into the first); a
        # payload picked up at rest takes kinetic energy out.
        first, second = method["changes"]
        assert first["energy_before_j"] is None and first["energy_after_j"] is None
        assert 0 < second["energy_after_j"] < second["energy_before_j"]
        for c in method["changes"]:
            assert set(c) == CHANGE_KEYS
            assert isinstance(c["stable"], bool) and isinstance(c["true_form"], str)
            assert set(c["control_effort"]) == {"peak", "rms"}
            assert c["settling_time_s"] is None or c["settling_time_s"] >= 0
            assert 0 < c["first_mode_damping"] < 1
            assert c["reached"] is True and c["diverged_at_s"] is None
            assert all(len(p) == 2 and p[1] >= 0 for p in c["closed_loop_poles"])
            # r = auto (the default), sampled at the controller's rate: each gain's own r, its margins.
            assert c["r"] > 0 and c["target_damping"] == 0.05
            assert c["gain_margin_db"] >= 0 and c["delay_margin_samples"] >= 0
            assert c["energy_end_j"] > 0 and isinstance(c["gain_used"], str) and c["alarm"] is None


def test_run_json_and_report(tmp_path, capsys):
    code = main(["run", str(SHORT), "--json", "--report", str(tmp_path / "rep")])
    out, err = capsys.readouterr()
    assert code == 0
    doc = json.loads(out)
    _check_contract(doc)
    assert doc["methods"]["cmr"]["changes"][1]["identified_form"] == "ClMass"
    assert doc["methods"]["fixed"]["changes"][1]["identified_form"] == "ClFree"
    assert doc["methods"]["est"]["changes"][1]["identified_form"] == "ClFree"
    assert json.loads((tmp_path / "rep" / "results.json").read_text()) == doc
    report = (tmp_path / "rep" / "report.md").read_text()
    assert "Table 2 layout" in report and "| g11 |" in report
    assert "## Decision log (cmr)" in report and "controller swap: ClFree -> ClMass" in report
    for name in (
        "parameter_errors.png",
        "gain_errors.png",
        "monitoring_h.png",
        "tip_velocity.png",
        "control_input.png",
        "plant_energy.png",
    ):
        assert (tmp_path / "rep" / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def _quadratic_cost(ideal, G, a=0.0):
    """J = tr(P X0) of the sampled design problem at the ideal design's r and rate: P = Ac' P Ac + Qc,
    solved here with scipy's discrete Lyapunov solver (the problem's matrices from the library)."""
    from cmr_kb.control.sampled import sampled_problem

    d = ideal.design
    R = ideal.settings["r"] * np.eye(d.B.shape[1])
    pr = sampled_problem(d, state_weight("energy", d.omega), R, ideal.dt, ideal.delay, a)
    Ac = pr.A - pr.B @ G @ pr.C
    GC = G @ pr.C
    Qc = pr.Q - pr.N @ GC - GC.T @ pr.N.T + GC.T @ pr.R @ GC
    P = scipy.linalg.solve_discrete_lyapunov(Ac.T, Qc)
    return float(np.trace(P @ pr.X0))


def test_run_json_cost_increase_and_poles_against_independent_computations(short_study):
    doc = short_study.to_dict()
    run = short_study.run
    dt = run.dt
    for method, rows in short_study.results.items():
        for i, (r, c) in enumerate(zip(rows, doc["methods"][method]["changes"])):
            ideal = run.ideal[i]
            # The design cost of the gain in the loop against the ideal gain's, on the true
            # form's design model (Q energy, R = r I, sampled with its delay).  The closed loop's modes are lightly damped
            # (zeta about 0.008), which costs the Lyapunov solutions a few digits: two solvers'
            # costs agree to about 1e-9 relative (measured 8e-10), so the percentage is compared
            # to 1e-6 % absolutely (near 0 it is a small difference of nearly equal costs).
            # Each gain behind its own controller's roll-off filter (pole exp(-omega_c T) from the
            # corner the JSON reports).
            a = math.exp(-c["rolloff_rad_s"] * dt) if c["rolloff_rad_s"] is not None else 0.0
            J = _quadratic_cost(ideal, r.gain, a)
            J_ideal = _quadratic_cost(ideal, ideal.G, ideal.rolloff_pole)
            assert c["cost_increase_pct"] == pytest.approx(100 * (J - J_ideal) / J_ideal, rel=1e-6, abs=1e-6)
            # The sampled loop on the actual plant, one pole per pair, up to twice the true form's
            # highest design mode (and any unstable one), sorted by |s|.  Eigenvalues of the same
            # loop built from another discretization agree to about 1e-10 relative to |s|.
            band = 2 * float(np.max(ideal.design.omega))
            poles = sampled_delayed_poles(run.forms[i], r.gain, dt, a)
            expected = sorted((p for p in poles if p.imag >= 0 and (abs(p) <= band or p.real >= 0)), key=abs)
            listed = [complex(re, im) for re, im in c["closed_loop_poles"]]
            assert len(listed) == len(expected) >= 3
            for got, want in zip(listed, expected):
                assert abs(got - want) <= 1e-8 * abs(want)
            # The first elastic mode's damping is that of the listed pole nearest its frequency.
            w1 = run.forms[i].first_elastic_omega
            nearest = min(listed, key=lambda p: abs(abs(p) - w1))
            assert c["first_mode_damping"] == pytest.approx(-nearest.real / abs(nearest), rel=1e-9)


def test_the_authority_is_that_of_the_design_in_the_loop(short_loaded):
    """With r chosen per design ("auto"), each gain carries its own r: the initial cantilever
    design's before the swap, the payload design's after (CMR), the cantilever's throughout (Fixed)."""
    from cmr_kb.control import design_controller
    from cmr_kb.loop import run_scenario, study
    from cmr_kb.loop.runner import design_options

    s = short_loaded.scenario
    auto = s.model_copy(update={"controller": s.controller.model_copy(update={"r": "auto"})})
    loaded = type(short_loaded)(auto, short_loaded.kb, None)
    st = study(run_scenario(loaded, ["cmr", "fixed"]))
    options = design_options(auto)
    initial = design_controller(short_loaded.kb, "ClFree", simulate=False, **options).settings
    found = next(e for e in st.run.runs["cmr"].log.events if e["type"] == "identification")["parameters"]
    swapped = design_controller(short_loaded.kb, "ClMass", parameters=found, simulate=False, **options).settings
    assert initial["r"] != pytest.approx(swapped["r"], rel=1e-3)  # auto chooses per model
    doc = st.to_dict()["methods"]
    assert [c["r"] for c in doc["fixed"]["changes"]] == [initial["r"], initial["r"]]
    assert [c["r"] for c in doc["cmr"]["changes"]] == [initial["r"], swapped["r"]]
    for rows in doc.values():
        assert all(c["target_damping"] == initial["target_damping"] is not None for c in rows["changes"])


def test_report_without_matplotlib_says_how_to_install(short_study, tmp_path, monkeypatch):
    import cmr_kb.plotting

    def missing(error):
        raise error("matplotlib is not installed: pip install 'cmr-kb[plot]'")

    monkeypatch.setattr(cmr_kb.plotting, "pyplot", missing)
    files = write_report(short_study, tmp_path)
    assert files.files == ["report.md", "results.json"]
    assert "pip install 'cmr-kb[plot]'" in files.note
    assert "pip install 'cmr-kb[plot]'" in (tmp_path / "report.md").read_text()
    _check_contract(json.loads((tmp_path / "results.json").read_text()))
    assert not list(tmp_path.glob("*.png")) and not list(tmp_path.glob(".*tmp*"))


@pytest.mark.parametrize(
    "argv, message",
    [
        (["run", str(SHORT), "--method", "cmr,magic"], "cmr-kb: --method: unknown method 'magic'"),
        (
            ["run", "no_such_scenario"],
            "no_such_scenario.toml: no shipped scenario 'no_such_scenario' and no such file (shipped: fig7_damped_set,",
        ),
        (["run", str(SHORT), "--seed", "-1"], "cmr-kb: --seed must be >= 0"),
        (["run", str(SHORT), "--report", str(SHORT)], "exists and is not a directory"),
    ],
)
def test_run_refuses_bad_arguments_in_one_line(argv, message, capsys):
    """Refused before anything runs."""
    code = main(argv)
    out, err = capsys.readouterr()
    assert code == 2 and out == ""
    assert len(err.strip().splitlines()) == 1 and message in err
