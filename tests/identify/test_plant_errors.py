"""``param_errors_pct``: identified parameters against the plant a simulated measurement records.

The truth is the value the test sets (EI 15% above the knowledge file's 7.875 N m^2
for ClFree); the reported error is checked against 100 (identified / true - 1)
computed here from the reported value and that number.
"""

import json

import pytest

from cmr_kb.cli import main
from cmr_kb.identify import plant_parameter_errors, true_parameter_values
from cmr_kb.kb import default_knowledge_path, load_knowledge
from cmr_kb.modal.plant_record import PlantRecord

KB = load_knowledge(default_knowledge_path())
TRUE_EI = 7.875 * 1.15  # N m^2, knowledge/beams.toml's Beam EI, 15% up
TRUE_RHOA = 0.405  # kg/m, unchanged


@pytest.mark.parametrize("suffix", [".npz", ".uff"])  # CSV: tests/measure/test_plant_record.py
def test_identify_reports_errors_against_the_simulated_plant(tmp_path, capsys, suffix):
    data = tmp_path / f"m{suffix}"
    assert (
        main(["simulate", "ClFree", "--set", f"EI={TRUE_EI!r}", "--noise", "0.1", "--seed", "4", "-o", str(data)]) == 0
    )
    capsys.readouterr()
    assert main(["identify", str(data), "--params", "--json"]) == 0
    result = json.loads(capsys.readouterr().out)
    errors = result["param_errors_pct"]
    ei = result["params"]["EI"]["value"]
    rhoa = result["params"]["rhoA"]["value"]
    assert errors["EI"] == pytest.approx(100 * (ei / TRUE_EI - 1), rel=1e-9)
    assert errors["rhoA"] == pytest.approx(100 * (rhoa / TRUE_RHOA - 1), rel=1e-9)
    assert errors["damping_ratio"] == pytest.approx(100 * (result["params"]["damping_ratio"]["value"] / 0.01 - 1))
    # The prior was the knowledge file's (15% low); the identified EI is within 3% of the truth.
    assert result["params"]["EI"]["prior"] == pytest.approx(7.875)
    assert abs(errors["EI"]) < 3.0


def test_a_measurement_without_a_plant_reports_no_errors(tmp_path, capsys):
    from cmr_kb.measure import write_packet
    from cmr_kb.modal import ModalPacket
    from cmr_kb.structures import modal_response, spec_for_frame

    r = modal_response(spec_for_frame(KB, "ClFree", {"elements": 80}), 4)
    write_packet(ModalPacket.from_response(r.omega, r.shapes, r.sensors_x), tmp_path / "p.json")
    assert main(["identify", str(tmp_path / "p.json"), "--params", "--json"]) == 0
    assert "param_errors_pct" not in json.loads(capsys.readouterr().out)


def test_zonal_truth_is_the_plant_slot_over_the_zone():
    # A plant of 80 elements with EI 7.0 in zone 3 of 3 (elements 53-79 by their midpoints:
    # (e + 0.5) * 3 / 80 >= 2) and 9.0 elsewhere.
    record = PlantRecord(
        "ClFree", {"EI": 9.0, "EI@zone3": 7.0}, {"EI": 9.0, "rhoA": 0.4}, EI_zones=(1.0, 1.0, 7.0 / 9.0), elements=80
    )
    three = true_parameter_values(["EI@zone1", "EI@zone2", "EI@zone3"], record)
    assert three == pytest.approx({"EI@zone1": 9.0, "EI@zone2": 9.0, "EI@zone3": 7.0})
    # Identified in 2 zones: zone 2 holds elements 40-79, 13 at 9.0 and 27 at 7.0.
    two = true_parameter_values(["EI@zone1", "EI@zone2"], record)
    assert two == pytest.approx({"EI@zone1": 9.0, "EI@zone2": (13 * 9.0 + 27 * 7.0) / 40})
    # A uniform plant: every zone's truth is its EI.
    uniform = PlantRecord("ClFree", {}, {"EI": 7.875, "rhoA": 0.405})
    errors = plant_parameter_errors({"EI@zone1": 7.875 * 0.9, "EI@zone2": 7.875 * 1.02, "rhoA": 0.405}, uniform)
    assert errors == pytest.approx({"EI@zone1": -10.0, "EI@zone2": 2.0, "rhoA": 0.0})


def test_a_brief_record_takes_its_truth_from_the_knowledge_file():
    # UFF keeps frame and overrides only when the full record does not fit: rebuilt from the frame.
    brief = PlantRecord("ClMass", {"EI": 9.0})
    truth = true_parameter_values(["EI", "rhoA", "tip_mass"], brief, KB)
    assert truth == pytest.approx({"EI": 9.0, "rhoA": 0.405, "tip_mass": KB.slot_values("ClMass")["tip_mass"]})
