"""Packets record their driving point and shape scaling, in TOML, JSON and UFF 55, and old files still read."""

import json

import pytest

from cmr_kb.cli import main
from cmr_kb.errors import PacketError
from cmr_kb.measure import load_packet, write_packet
from cmr_kb.modal import packet_from_mapping

PACKET = {
    "frequencies_hz": [2.0, 13.0],
    "damping_ratios": [0.005, 0.005],
    "sensors_x": [0.4, 1.0],
    "mode_shapes": [[0.3, 1.5], [1.1, -0.9]],
}


@pytest.mark.parametrize("suffix", [".toml", ".json", ".uff"])
@pytest.mark.parametrize("scaling,x", [("unit_modal_mass", 0.4), ("unit_length", 0.55)])
def test_scaling_round_trips_in_every_format(tmp_path, suffix, scaling, x):
    method = "era: residues of the sensor at the driving point x = 0.4 m, per unit measured force " * 2
    packet = packet_from_mapping({**PACKET, "scaling": scaling, "driving_point_x": x, "scaling_method": method})
    path = tmp_path / f"p{suffix}"
    write_packet(packet, path)
    back = load_packet(path)
    assert back.scaling == scaling and back.driving_point_x == x and back.scaling_method == method
    assert back.mass_normalized == (scaling == "unit_modal_mass")
    assert back.shapes == pytest.approx(packet.shapes)


@pytest.mark.parametrize("suffix", [".toml", ".json", ".uff"])
def test_packets_without_the_fields_read_as_not_known(tmp_path, suffix):
    path = tmp_path / f"old{suffix}"
    write_packet(packet_from_mapping(PACKET), path)
    back = load_packet(path)
    assert back.scaling is None and back.driving_point_x is None and back.scaling_method == ""
    assert not back.mass_normalized


@pytest.mark.parametrize(
    "fields,expected",
    [
        ({"scaling": "per_kg"}, "'scaling' must be one of unit_modal_mass, unit_length"),
        ({"driving_point_x": -1.0}, "'driving_point_x' must be >= 0"),
        ({"driving_point_x": "tip"}, "'driving_point_x[0]' must be a number"),
        ({"scaling_method": 3}, "'scaling_method' must be text"),
    ],
)
def test_bad_scaling_fields_are_named(tmp_path, fields, expected):
    path = tmp_path / "bad.json"
    path.write_text(json.dumps({**PACKET, **fields}))
    with pytest.raises(PacketError, match=expected.replace("[", r"\[").replace("]", r"\]")):
        load_packet(path)
    code = main(["identify", str(path)])
    assert code == 2


def test_unit_modal_mass_needs_shapes():
    with pytest.raises(PacketError, match="needs 'mode_shapes'"):
        packet_from_mapping({"frequencies_hz": [2.0], "scaling": "unit_modal_mass"})


def _identify(capsys, path):
    code = main(["identify", str(path), "--params", "--json"])
    out, err = capsys.readouterr()
    assert code == 0, err
    return json.loads(out)


@pytest.mark.parametrize("method", ["circle", "era"])
def test_identify_params_on_the_packet_modal_wrote_equals_identify_on_its_time_data(tmp_path, capsys, method):
    data = tmp_path / "t.npz"
    assert (
        main(["simulate", "ClMass", "--duration", "20", "--sensor", "velocity", "--noise", "0.02", "-o", str(data)])
        == 0
    )
    capsys.readouterr()
    reference = None
    if method == "circle":  # identify on time data extracts with the circle method
        reference = _identify(capsys, data)
        assert reference["mass_normalized"]
    for suffix in (".toml", ".json", ".uff"):
        packet = tmp_path / f"p{suffix}"
        assert main(["modal", str(data), "-o", str(packet), "--method", method, "--json"]) == 0
        summary = json.loads(capsys.readouterr()[0])
        assert summary["scaling"] == "unit_modal_mass" and summary["driving_point_x"] == 0.4
        assert load_packet(packet).scaling == "unit_modal_mass"
        result = _identify(capsys, packet)
        assert result["mass_normalized"]
        reference = reference or result
        identifiable = {slot: row["identifiable"] for slot, row in result["params"].items()}
        assert identifiable == {slot: row["identifiable"] for slot, row in reference["params"].items()}
        assert all(identifiable.values())
        assert result["identifiability"]["rank"] == reference["identifiability"]["rank"]
        for slot, value in reference["parameters"].items():
            assert result["parameters"][slot] == pytest.approx(value, rel=0.01)
