"""Modal packet files."""

import json
import math

import numpy as np
import pytest

from cmr_kb.errors import InputFileNotFoundError, PacketError
from cmr_kb.measure import load_packet, write_packet
from cmr_kb.modal import ModalPacket, packet_from_mapping


def test_hz_and_rad_s_agree_and_modes_are_sorted():
    a = packet_from_mapping(
        {
            "frequencies_hz": [10.0, 2.0],
            "sensors_x": [0.5, 1.0],
            "mode_shapes": [[1.0, 2.0], [3.0, 4.0]],
            "damping_ratios": [0.02, 0.01],
        }
    )
    np.testing.assert_allclose(a.omega, [4 * math.pi, 20 * math.pi])
    np.testing.assert_allclose(a.shapes, [[3.0, 4.0], [1.0, 2.0]])
    np.testing.assert_allclose(a.damping, [0.01, 0.02])
    b = packet_from_mapping({"frequencies_rad_s": [4 * math.pi, 20 * math.pi]})
    np.testing.assert_allclose(a.omega, b.omega)


def test_round_trip_toml_and_json(tmp_path):
    packet = ModalPacket(
        np.array([1.0, 5.0]), np.array([0.01, 0.02]), (0.5, 1.0), np.array([[1.0, 2.0], [-1.0, 0.5]]), source="test"
    )
    for suffix in (".toml", ".json"):
        path = tmp_path / f"p{suffix}"
        write_packet(packet, path)
        back = load_packet(path)
        np.testing.assert_allclose(back.omega, packet.omega, rtol=1e-15)
        np.testing.assert_allclose(back.shapes, packet.shapes)
        assert back.sensors_x == packet.sensors_x and back.source == "test"


@pytest.mark.parametrize(
    "content,suffix,expected",
    [
        ('{"frequencies_hz": [2.4, NaN, 40]}', ".json", "p.json: 'frequencies_hz[1]' is nan; values must be finite"),
        ("frequencies_hz = [2.4, -15.0]\n", ".toml", "p.toml:1: 'frequencies_hz' must be positive, got -15"),
        (
            "frequencies_hz = [2.4, 15.0]\nsensors_x = [0.5, 1.0]\nmode_shapes = [[1, 2, 3], [1, 2, 3]]\n",
            ".toml",
            "p.toml:3: 'mode_shapes' rows have 3 values but 'sensors_x' has 2",
        ),
        (
            "frequencies_hz = [2.4, 15.0]\nmode_shapes = [[1, 2]]\n",
            ".toml",
            "p.toml:2: 'mode_shapes' must hold one list per mode: 1 lists for 2 frequencies",
        ),
        ('{"frequencies_hz": [2.4, 3,]}', ".json", "p.json:1: JSON syntax error: Expecting value"),
        ("frequencies = [2.4]\n", ".toml", "p.toml:1: unknown field 'frequencies'"),
        ("damping_ratios = [0.1]\n", ".toml", "p.toml: give exactly one of 'frequencies_hz' or 'frequencies_rad_s'"),
        ("frequencies_hz = [2.0]\ndamping_ratios = [1.5]\n", ".toml", "p.toml:2: 'damping_ratios' must lie in [0, 1)"),
        ('frequencies_hz = "fast"\n', ".toml", "p.toml:1: 'frequencies_hz' must be a non-empty list of numbers"),
        ("frequencies_hz = [1.0]\n", ".csv", "p.csv: unknown packet format '.csv'"),
    ],
)
def test_bad_packets_give_one_located_line(tmp_path, monkeypatch, content, suffix, expected):
    monkeypatch.chdir(tmp_path)
    path = tmp_path / f"p{suffix}"
    path.write_text(content)
    with pytest.raises(PacketError) as info:
        load_packet(f"p{suffix}")
    message = str(info.value)
    assert "\n" not in message
    assert message.startswith(expected)


def test_missing_packet_file(tmp_path):
    with pytest.raises(InputFileNotFoundError, match="packet file not found"):
        load_packet(tmp_path / "absent.json")


def test_packet_json_matches_documented_keys(tmp_path):
    data = ModalPacket(np.array([2.0])).to_dict()
    assert list(data) == ["frequencies_hz"]
    assert json.loads(json.dumps(data)) == data
