"""`cmr-kb identify --params / --est / --mck`: outputs, JSON, and one-line errors with exit 2."""

import json
import math
from pathlib import Path

import numpy as np
import pytest

from cmr_kb.cli import main
from cmr_kb.control import design_model
from cmr_kb.identify import load_identified
from cmr_kb.kb import default_knowledge_path, load_knowledge
from cmr_kb.measure import write_packet
from cmr_kb.modal import ModalPacket
from cmr_kb.structures import modal_response, spec_for_frame

ROOT = Path(__file__).resolve().parents[2]
LAB = ROOT / "examples" / "lab_beams.toml"
KB = load_knowledge(default_knowledge_path())


def run(capsys, *argv):
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


def packet_file(tmp_path, frame, truth, name="p.json"):
    r = modal_response(spec_for_frame(KB, frame, dict(truth, elements=80)), 4)
    path = tmp_path / name
    write_packet(ModalPacket.from_response(r.omega, r.shapes, r.sensors_x, [0.01] * 4), path)
    return path


def test_lab_trap_text_and_json(capsys):
    packet = ROOT / "examples" / "lab_freefree_packet.toml"
    code, out, _ = run(capsys, "--kb", LAB, "identify", packet)
    assert code == 0 and "model: PinnedFree" in out
    code, out, _ = run(capsys, "--kb", LAB, "identify", packet, "--params")
    assert code == 0 and "model: FreeFree" in out and "sqrt(EI/rhoA)" in out
    code, out, _ = run(capsys, "--kb", LAB, "identify", packet, "--params", "--json")
    data = json.loads(out)
    assert data["model"] == "FreeFree" and data["match"]
    assert [c["model"] for c in data["cycles"]] == ["FreeFree", "FreeFree"]
    assert {"model", "J", "params"} <= set(data["cycles"][0])
    assert data["params"]["EI"]["prior"] == 66.67 and data["params"]["EI"]["identifiable"] is False
    assert data["identifiability"]["rank"] == 1
    assert data["identifiability"]["correlated"][0][:2] == ["EI", "rhoA"]


def test_params_json_is_an_identified_model_for_design(tmp_path, capsys):
    truth = {"EI": 7.875 * 1.2, "tip_mass": 0.05}
    packet = packet_file(tmp_path, "ClMass", truth)
    code, out, _ = run(
        capsys, "identify", packet, "--params", "--json", "--prior", "rhoA=0.405", "--mck", tmp_path / "mck.npz"
    )
    assert code == 0
    data = json.loads(out)
    assert data["model"] == "ClMass"
    # Unscaled shapes: EI, rhoA and the tip mass may scale together; their ratios are fixed.
    values = {k: v["value"] for k, v in data["params"].items()}
    assert values["tip_mass"] / values["rhoA"] == pytest.approx(0.05 / 0.405, rel=0.01)
    assert values["EI"] / values["rhoA"] == pytest.approx(7.875 * 1.2 / 0.405, rel=0.01)
    assert data["params"]["tip_mass"]["identifiable"] is False
    out_file = tmp_path / "identified.json"
    out_file.write_text(out)
    identified = load_identified(out_file, KB)
    assert identified.model == "ClMass" and identified.parameters["EI"] == data["params"]["EI"]["value"]
    design = design_model(KB, identified.model, parameters=identified.parameters)
    omega_design = np.sort(np.abs(np.linalg.eigvals(design.A)))[::2][:4]
    measured = 2 * math.pi * np.array(json.loads(packet.read_text())["frequencies_hz"])
    np.testing.assert_allclose(omega_design, measured, rtol=0.02)
    with np.load(tmp_path / "mck.npz") as mck:
        assert mck["K"].shape == (4, 4) and len(mck["dofs_x"]) == 4
    assert data["mck"]["output"].endswith("mck.npz")


def test_est_stays_on_the_a_priori_form(tmp_path, capsys):
    packet = packet_file(tmp_path, "ClSupp", {})
    code, out, _ = run(capsys, "identify", packet, "--est", "--json")
    data = json.loads(out)
    assert code == 0 and data["model"] == "ClFree" and data["method"] == "EST" and not data["match"]
    code, out, _ = run(capsys, "identify", packet, "--est", "ClSupp")
    assert code == 0 and "model: ClSupp" in out and "EST on the a priori form" in out


@pytest.mark.parametrize(
    "extra, message",
    [
        (["--params", "--prior", "EI"], "--prior: 'EI': expected SLOT=NUMBER"),
        (["--params", "--prior", "left=1"], "not a numeric model slot"),
        (["--params", "--prior", "EI=-2"], "'EI' must be positive"),
        (["--est", "--prior", "tip_mass=-0.1"], "'tip_mass' cannot be negative"),
        (["--params", "--prior", "damping_ratio=1.2"], "must be in [0, 1)"),
        (["--mck", "x.npz"], "go with --params or --est"),
        (["--params", "--est"], "choose one"),
        (["--params", "--mck", "out.txt"], "written as .npz"),
        (["--est", "Nope"], "Nope"),
    ],
)
def test_bad_requests_exit_2_with_one_line(tmp_path, capsys, extra, message):
    packet = packet_file(tmp_path, "ClFree", {})
    code, out, err = run(capsys, "identify", packet, *extra)
    assert code == 2 and message in err and len(err.strip().splitlines()) == 1 and out == ""


def test_a_measurement_is_extracted_and_scaled_by_its_driving_point(tmp_path, capsys):
    from cmr_kb.measure import simulate_test, write_measurement

    data = simulate_test(KB, "ClFree", noise=0.0, seed=2)
    path = tmp_path / "m.npz"
    write_measurement(data, path)
    code, out, _ = run(capsys, "identify", path, "--params", "--json")
    result = json.loads(out)
    assert code == 0 and result["model"] == "ClFree" and result["mass_normalized"] is True
    assert result["identifiability"]["rank"] == len(result["params"])
    ratio = result["identifiability"]["combinations"]["sqrt(EI/rhoA)"]["value"]
    assert ratio == pytest.approx(math.sqrt(7.875 / 0.405), rel=0.01)
