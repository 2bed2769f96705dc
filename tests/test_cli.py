"""The cmr-kb command: outputs, JSON shapes and exit codes."""

import json
import subprocess
import sys

import numpy as np
import pytest

from cmr_kb.cli import main
from cmr_kb.measure import write_packet
from cmr_kb.modal import ModalPacket
from cmr_kb.structures import modal_response, spec_for_frame
from tests.structures.reference_values import LAMBDA


def run(capsys, *argv):
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def test_kb_check_valid_from_any_directory(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    code, out, err = run(capsys, "kb", "check")
    assert code == 0 and "valid: 13 frames, 12 models, 2 levels" in out and err == ""


def test_kb_check_invalid_exits_2_with_file_line(tmp_path, capsys, beams_text):
    bad = tmp_path / "bad.toml"
    bad.write_text(beams_text.replace("\nEI = 7.875", "\nEI = -7.875"))
    before = bad.read_bytes()
    code, out, err = run(capsys, "kb", "check", str(bad))
    assert code == 2 and out == ""
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"{bad}:") and "slot 'EI'" in lines[0]
    assert bad.read_bytes() == before


def test_kb_tree_json(capsys, beams_kb):
    code, out, _ = run(capsys, "kb", "tree", "--json")
    data = json.loads(out)
    assert code == 0 and data["models_in_space"] == 12
    rows = {f["name"]: f for f in data["frames"]}
    assert set(rows["ClMass"]) >= {"name", "parent", "level", "level_of_abstraction", "candidate"}
    assert rows["ClMass"]["parent"] == "ClFree" and rows["ClMass"]["level"] == 2
    assert rows["Beam"]["candidate"] is False
    count = beams_kb.inheritance_count()
    assert data["inheritance"]["values_without_inheritance"] == count.without_inheritance


def test_kb_tree_text_reports_inheritance_savings(capsys):
    code, out, _ = run(capsys, "kb", "tree")
    assert (
        code == 0
        and "without inheritance (every model stores all its slots; the paper's Eq. 6)" in out
        and "ClMassLg" in out
    )


def test_kb_show_json_origins(capsys):
    code, out, _ = run(capsys, "kb", "show", "ClMass", "--json")
    data = json.loads(out)
    assert data["slots"]["tip_mass"] == {"value": 0.04, "from": "ClMass"}
    assert data["slots"]["left"] == {"value": "clamped", "from": "ClFree"}
    assert data["slots"]["EI"]["from"] == "Beam"
    assert data["defaults"]["right"] == "free"
    assert (data["level"], data["level_of_abstraction"]) == (2, 0)


def test_unknown_frame_is_a_one_line_error(capsys):
    code, out, err = run(capsys, "kb", "show", "ClMas")
    assert code == 2 and err.strip() == "cmr-kb: unknown frame 'ClMas' (did you mean ClMass, ClMassLg, SMass?)"


def test_modes_json_against_analytic(tmp_path, capsys, beams_text):
    # A cantilever of 40 elements in a custom knowledge file: frequencies against lambda_n.
    path = tmp_path / "kb.toml"
    path.write_text(beams_text.replace("elements = 20", "elements = 40"))
    code, out, _ = run(capsys, "--kb", str(path), "modes", "ClFree", "--modes", "3", "--json")
    data = json.loads(out)
    expected = (np.array(LAMBDA[("clamped", "free")][:3])) ** 2 * np.sqrt(7.875 / 0.405)
    np.testing.assert_allclose(data["omega_rad_s"], expected, rtol=2e-6)
    np.testing.assert_allclose(np.array(data["freq_hz"]) * 2 * np.pi, data["omega_rad_s"])
    assert len(data["mode_shapes"]) == 3 and len(data["mode_shapes"][0]) == len(data["sensors_x"]) == 7
    assert abs(data["mode_shapes"][0][-1]) == pytest.approx(2 / np.sqrt(0.405), rel=1e-5)  # |phi(L)| = 2 / sqrt(rhoA L)


def test_modes_reports_rigid_body_modes(capsys):
    code, out, _ = run(capsys, "modes", "PinFree", "--json")
    assert json.loads(out)["rigid_body_modes"] == 1


def test_identify_json_and_searches(tmp_path, capsys, beams_kb):
    spec = spec_for_frame(beams_kb, "SMass")
    r = modal_response(spec, 4)
    packet = tmp_path / "p.json"
    write_packet(ModalPacket(r.omega * 1.03, None, spec.sensors_x, r.shapes), packet)
    for search in ("best-first", "astar", "exhaustive"):
        code, out, _ = run(capsys, "identify", str(packet), "--search", search, "--json")
        data = json.loads(out)
        assert code == 0 and data["model"] == "SMass" and data["match"] is True
        assert set(data) >= {"model", "J", "match", "evaluations", "models_in_space", "search", "trace"}
        assert data["search"] == search and data["models_in_space"] == 12
    code, out, _ = run(capsys, "identify", str(packet))
    assert "model: SMass" in out and "of 12 models evaluated" in out


def test_kb_order_text(capsys):
    code, out, _ = run(capsys, "kb", "order")
    assert code == 0 and "recovery check passed" in out and "FAILED" not in out


@pytest.mark.parametrize(
    "args,fragment",
    [
        (["identify", "missing.json"], "missing.json: packet file not found"),
        (["--kb", "nope.toml", "kb", "tree"], "nope.toml: knowledge file not found"),
        (["modes", "ClFree", "--modes", "0"], "--modes must be at least 1"),
        # The measurement commands, which must also leave no output behind.
        (["simulate", "ClFree", "--set", "EJ=3", "-o", "x.npz"], "--set: unknown slot 'EJ'"),
        (["simulate", "ClFree", "--set", "EI", "-o", "x.npz"], "expected SLOT=NUMBER"),
        (["frf", "missing.npz", "-o", "f.npz"], "missing.npz: measurement file not found"),
        (["modal", "missing.npz", "-o", "p.txt"], "a packet is .toml, .json or .uff"),
    ],
)
def test_user_errors_are_one_line_exit_2(tmp_path, monkeypatch, capsys, args, fragment):
    monkeypatch.chdir(tmp_path)
    code, out, err = run(capsys, *args)
    assert code == 2 and fragment in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "x.npz").exists()


def test_nan_packet_through_the_real_command(tmp_path):
    packet = tmp_path / "nan.json"
    packet.write_text('{"frequencies_hz": [2.0, NaN]}')
    out = subprocess.run([sys.executable, "-m", "cmr_kb", "identify", str(packet)], capture_output=True, text=True)
    assert out.returncode == 2
    assert out.stderr.strip() == f"{packet}: 'frequencies_hz[1]' is nan; values must be finite"
    assert "Traceback" not in out.stderr


@pytest.mark.parametrize(
    "old,new,fragment",
    [
        ("rhoA = 0.405", "rhoA = = 0.405", "TOML syntax error"),
        ('[frames.ClMass]\nis_a = "ClFree"', '[frames.ClMass]\nis_a = "ClFre"', "is_a names unknown frame 'ClFre'"),
        ('[frames.ClFree]\nis_a = "Beam"', '[frames.ClFree]\nis_a = "ClMass"', "is_a cycle"),
        ("\nEI = 7.875", "\nEI = -7.875", "slot 'EI': must be greater than 0"),
    ],
)
def test_malformed_knowledge_file_through_the_command(tmp_path, beams_text, old, new, fragment):
    assert old in beams_text
    path = tmp_path / "broken.toml"
    path.write_text(beams_text.replace(old, new, 1))
    before = path.read_bytes()
    out = subprocess.run(
        [sys.executable, "-m", "cmr_kb", "kb", "check", str(path)], capture_output=True, text=True, cwd=tmp_path
    )
    assert out.returncode == 2 and out.stdout == ""
    first = out.stderr.splitlines()[0]
    file_part, line_part, _ = first.split(":", 2)
    assert file_part == str(path) and line_part.isdigit() and fragment in first
    assert "Traceback" not in out.stderr
    assert path.read_bytes() == before


def test_shapes_without_positions_must_match_the_model_sensors(tmp_path, capsys):
    packet = tmp_path / "p.toml"
    packet.write_text("frequencies_hz = [2.0, 14.0]\nmode_shapes = [[1.0, 2.0], [1.0, -1.0]]\n")
    code, _, err = run(capsys, "identify", str(packet))
    assert code == 2 and err.strip().startswith(f"{packet}: mode shapes have 2 values per mode but model")


def test_sensors_beyond_the_beam_are_refused(tmp_path, capsys):
    packet = tmp_path / "p.toml"
    packet.write_text("frequencies_hz = [2.0]\nsensors_x = [0.5, 1.5]\nmode_shapes = [[1.0, 2.0]]\n")
    code, _, err = run(capsys, "identify", str(packet))
    assert code == 2 and "beyond the beam length" in err


def test_design_json_for_the_loaded_cantilever(capsys):
    code, out, _ = run(capsys, "design", "ClMass", "--sensing", "moment-rate", "--damping-ratio", "0.005", "--json")
    data = json.loads(out)
    assert code == 0 and data["converged"] and data["actual_plant"]["stable"]
    assert np.array(data["G"]).shape == (2, 2)
    assert data["settings"]["zeta"] == 0.005 and data["settling_time_s"] > 0


def test_design_text_table_and_identified_model(tmp_path, capsys, beams_kb):
    identified = tmp_path / "identified.json"
    identified.write_text(json.dumps({"model": "ClSupp", "parameters": {"EI": 8.2}}))
    export = tmp_path / "ss.json"
    code, out, _ = run(
        capsys, "design", str(identified), "--sensing", "disp-vel", "--pairs", "1", "--export", str(export)
    )
    assert code == 0 and out.startswith("ClSupp: disp-vel, 1 pair(s)")
    assert "closed loop, actual plant" in out and "settling time to 5%" in out
    arrays = json.loads(export.read_text())
    assert np.array(arrays["closed_loop_plant"]["A"]).shape[0] > 300
    assert arrays["design_model"]["inputs"] == ["force@0.45"]


def test_identify_json_output_feeds_design(tmp_path, capsys, beams_kb):
    spec = spec_for_frame(beams_kb, "ClSprg")
    r = modal_response(spec, 4)
    packet = tmp_path / "p.json"
    write_packet(ModalPacket(r.omega, None, spec.sensors_x, r.shapes), packet)
    code, out, _ = run(capsys, "identify", str(packet), "--json")
    result = tmp_path / "result.json"
    result.write_text(out)
    code, out, _ = run(capsys, "design", str(result), "--json")
    assert code == 0 and json.loads(out)["model"] == "ClSprg"


@pytest.mark.parametrize(
    "args,fragment",
    [
        (["design", "PinFree"], "mode at s = 0+0j is not reachable from the actuators"),
        (["design", "ClFree", "--r", "-2"], "r must be a positive number"),
        (["design", "ClFree", "--pairs", "5"], "--pairs must be between 1 and 2"),
        (["design", "Nope"], "unknown frame 'Nope'"),
        (["design", "missing.json"], "missing.json: identified-model file not found"),
    ],
)
def test_design_refusals_are_one_line(tmp_path, monkeypatch, capsys, args, fragment):
    monkeypatch.chdir(tmp_path)
    code, out, err = run(capsys, *args)
    assert code == 2 and fragment in err and len(err.strip().splitlines()) == 1


def test_design_bad_identified_file(tmp_path, capsys):
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({"model": "ClFree", "parameters": {"EI": "stiff"}}))
    code, _, err = run(capsys, "design", str(bad))
    assert code == 2 and err.strip() == f"{bad}: \"parameters\": 'EI' must be a finite number, not 'stiff'"


def test_design_plot(tmp_path, capsys):
    out_png = tmp_path / "response.png"
    code, _, err = run(capsys, "design", "ClMass", "--plot", str(out_png))
    assert code == 0 and out_png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert [p.name for p in tmp_path.iterdir()] == ["response.png"]  # no temporary left behind


def test_design_plot_without_matplotlib_is_a_one_line_error(tmp_path, capsys, monkeypatch):
    monkeypatch.setitem(sys.modules, "matplotlib", None)  # import fails as if not installed
    out_png = tmp_path / "response.png"
    code, _, err = run(capsys, "design", "ClFree", "--plot", str(out_png))
    assert code == 2 and "pip install 'cmr-kb[plot]'" in err and not out_png.exists()


# `cmr-kb rules test` on the project's rule files runs once, in tests/rules/test_rule_files.py.


def test_rules_test_failure_shows_a_diff_and_exits_1(tmp_path, capsys):
    bad = tmp_path / "wrong.toml"
    bad.write_text('name = "wrong on purpose"\n[[packets]]\nh = 0.5\n[expect]\ndecisions = ["beyond_tolerance"]\n')
    code, out, _ = run(capsys, "rules", "test", str(bad))
    assert code == 1 and "FAIL" in out and "-beyond_tolerance" in out and "+healthy" in out
    assert out.strip().splitlines()[-1] == "0 passed, 1 failed"
    assert "rule(s) fired by no test" in out


def test_malformed_rule_test_is_a_one_line_error(tmp_path, capsys):
    bad = tmp_path / "bad.toml"
    bad.write_text('name = "x"\n[[packets]]\nh = 0.5\n[expect]\nfired = ["no_such_rule"]\n')
    code, _, err = run(capsys, "rules", "test", str(bad))
    assert code == 2 and err.strip().startswith(f"{bad}:4: expect: unknown rule 'no_such_rule'")
    bad.write_text('name = "x"\nmystery = 1\n[expect]\n')
    code, _, err = run(capsys, "rules", "test", str(bad))
    assert code == 2 and err.strip().startswith(f"{bad}:2: 'mystery'")


def test_monitor_and_log_show(tmp_path, capsys, beams_kb):
    spec = spec_for_frame(beams_kb, "ClMass")
    r = modal_response(spec, 4)
    packet = tmp_path / "p.json"
    write_packet(ModalPacket(r.omega * 1.02, None, spec.sensors_x, r.shapes), packet)
    log = tmp_path / "events.jsonl"
    code, out, _ = run(capsys, "monitor", *[str(packet)] * 4, "--model", "ClFree", "--log", str(log), "--json")
    data = json.loads(out)
    assert code == 0 and data["controller"] == "ClMass" and data["swaps"] == 1
    kinds = [d["kind"] for d in data["decisions"]]
    assert kinds[:4] == ["beyond_tolerance", "beyond_tolerance", "beyond_tolerance", "request_identification"]
    code, out, _ = run(capsys, "log", "show", str(log), "--type", "swap")
    assert code == 0 and out.strip() == "t=    2.000s controller swap: ClFree -> ClMass (rules)"
    log.write_text(log.read_text() + "{not json\n")
    code, _, err = run(capsys, "log", "show", str(log))
    lines = log.read_text().splitlines()
    assert code == 2 and err.strip().startswith(f"{log}:{len(lines)}: not a JSON event")


def test_rules_list(capsys):
    code, out, _ = run(capsys, "rules", "list", "--json")
    rows = json.loads(out)
    assert code == 0 and {r["rule"] for r in rows} >= {"healthy", "request_identification", "defer_swap_for_dwell"}
    assert all(r["because"] for r in rows)


@pytest.mark.parametrize(
    "args,name", [(["kb", "check"], "kb.toml"), (["identify"], "p.json"), (["rules", "test"], "t.toml")]
)
def test_a_directory_or_binary_file_is_a_one_line_error(tmp_path, capsys, args, name):
    folder = tmp_path / name
    folder.mkdir()
    code, _, err = run(capsys, *args, str(folder))
    assert code == 2 and "is a directory" in err and len(err.strip().splitlines()) == 1
    binary = tmp_path / ("b" + name)
    binary.write_bytes(b"\xff\xfe\x00bad")
    code, _, err = run(capsys, *args, str(binary))
    assert code == 2 and "not UTF-8 text" in err


def test_simulate_frf_modal_identify_through_the_command(tmp_path, capsys):
    t = tmp_path / "t.npz"
    code, out, _ = run(
        capsys,
        "simulate",
        "SprgSupp",
        "--set",
        "EI=8.27",
        "--damping-ratio",
        "0.01",
        "--noise",
        "0.1",
        "-o",
        str(t),
        "--json",
    )
    assert code == 0 and json.loads(out)["excitation_x"] == 0.4
    f = tmp_path / "f.npz"
    code, out, _ = run(capsys, "frf", str(t), "-o", str(f), "--nperseg", str(2**15), "--json")
    assert code == 0 and json.loads(out)["estimator"] == "H1"
    packet = tmp_path / "p.json"
    code, out, _ = run(capsys, "modal", str(t), "-o", str(packet), "--modes", "4", "--json")
    modes = json.loads(out)["modes"]
    assert code == 0 and len(modes) == 4 and all(m["mpc"] > 0.99 for m in modes)
    for source in (t, packet):
        code, out, _ = run(capsys, "identify", str(source), "--json")
        assert code == 0 and json.loads(out)["model"] == "SprgSupp"


def test_modal_plot_and_sample_rate_too_low(tmp_path, capsys):
    t = tmp_path / "t.npz"
    assert run(capsys, "simulate", "ClSupp", "--noise", "0.05", "-o", str(t))[0] == 0
    png = tmp_path / "modes.png"
    code, _, _ = run(capsys, "modal", str(t), "-o", str(tmp_path / "p.json"), "--method", "lscf", "--plot", str(png))
    assert code == 0 and png.read_bytes()[:4] == b"\x89PNG"
    code, _, err = run(capsys, "simulate", "ClSupp", "--fs", "5", "-o", str(tmp_path / "low.npz"))
    assert code == 2 and "too low for the band" in err and not (tmp_path / "low.npz").exists()


def test_a_new_minimal_knowledge_file_lints_clean_and_its_checks_print_strict_json(tmp_path, capsys, monkeypatch):
    """`kb new` writes a one-model space: lint and the recovery check must handle it (no rival,
    an infinite separation) and print JSON without Infinity or NaN, which JSON does not have."""
    monkeypatch.chdir(tmp_path)
    assert main(["kb", "new", "mine.toml"]) == 0
    capsys.readouterr()
    code, out, err = run(capsys, "kb", "lint", "--kb", "mine.toml")
    assert code == 0 and "0 errors, 0 warnings" in out and err == ""

    def refuse(name):
        raise AssertionError(f"{name} in JSON output")

    for command in (["kb", "order"], ["kb", "lint"]):
        code, out, _ = run(capsys, *command, "--kb", "mine.toml", "--json")
        doc = json.loads(out, parse_constant=refuse)
        assert code == 0 and doc["least_separation"] is None


def test_kb_takes_a_shipped_knowledge_file_by_name(capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    code, out, _ = run(capsys, "kb", "check", "--kb", "lab_beams")
    assert code == 0 and "lab_beams.toml: valid: 9 frames, 8 models" in out
    # A file of that name in the working directory is the user's, and wins.
    (tmp_path / "lab_beams").write_text("not toml [", encoding="utf-8")
    code, _, err = run(capsys, "kb", "check", "--kb", "lab_beams")
    assert code == 2 and err.startswith("lab_beams:")
