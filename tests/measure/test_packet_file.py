"""packet_from_file: one reader for every input of `identify` and the TUI's Identify tab.

The references are independent of the reader: the plant's own natural frequencies (its
eigensolution on the fine mesh), the packet as written, and the count of modes below the
measured band computed from those frequencies.
"""

import numpy as np
import pytest

from cmr_kb.errors import PacketError
from cmr_kb.kb import default_knowledge_path, load_knowledge
from cmr_kb.measure import (
    make_plant,
    mode_count_warning,
    packet_from_file,
    simulate_test,
    write_measurement,
    write_packet,
)
from cmr_kb.measure.uff import write_uff
from cmr_kb.modal import ModalPacket
from cmr_kb.structures import modal_response, spec_for_frame

KB = load_knowledge(default_knowledge_path())
NM = KB.header.modes


def _plant_hz(frame: str, n: int = NM) -> np.ndarray:
    """The first ``n`` elastic frequencies [Hz] of the plant simulate_test makes from ``frame``."""
    plant = make_plant(KB, frame)
    return np.asarray(modal_response(plant.spec, n).omega) / (2 * np.pi)


def test_a_packet_file_is_returned_as_written_with_a_warning_when_it_holds_too_few_modes(tmp_path):
    spec = spec_for_frame(KB, "ClMass")
    r = modal_response(spec, 2)
    path = tmp_path / "two.json"
    write_packet(ModalPacket.from_response(r.omega, r.shapes, r.sensors_x, [0.01, 0.01]), path)
    packet, warnings, measured = packet_from_file(path, NM)
    # JSON keeps a float's shortest repr, which reads back to the same double.
    np.testing.assert_allclose(packet.omega, r.omega, rtol=1e-12)
    assert not measured and warnings == [mode_count_warning(2, NM)]
    assert packet_from_file(path).warnings == []  # no count asked for, no count warning


@pytest.mark.parametrize("suffix", [".npz", ".uff"])
def test_time_data_gives_the_plants_frequencies_and_the_driving_point_scaling(tmp_path, suffix):
    data = simulate_test(KB, "ClFree", noise=0.0, seed=2)
    path = tmp_path / f"m{suffix}"
    write_measurement(data, path)
    packet, warnings, measured = packet_from_file(path, NM)
    assert measured and len(packet.omega) == NM and warnings == []
    np.testing.assert_allclose(packet.freq_hz, _plant_hz("ClFree"), rtol=5e-3)
    # A measured force and a sensor at the driving point: unit modal mass (see measure.extraction).
    assert packet.mass_normalized and packet.source == str(path)


def test_a_low_sample_rate_keeps_the_modes_below_nyquist_and_says_so(tmp_path):
    exact = _plant_hz("ClMass")
    fs = 2.56 * (exact[1] + exact[2]) / 2  # between the second and third mode's need
    data = simulate_test(KB, "ClMass", noise=0.0, seed=1, fs=fs)
    path = tmp_path / "slow.npz"
    write_measurement(data, path)
    packet, warnings, _ = packet_from_file(path, NM)
    below = int(np.sum(exact < fs / 2))
    assert len(packet.omega) == below < NM
    assert any(f"{below} mode(s) up to" in w and f"fewer than the {NM} J compares" in w for w in warnings)


def test_a_uff_file_is_parsed_once_whatever_it_holds(tmp_path, monkeypatch):
    import cmr_kb.measure.uff as uff

    calls = []
    read = uff.read_uff
    monkeypatch.setattr(uff, "read_uff", lambda path: calls.append(path) or read(path))
    spec = spec_for_frame(KB, "ClSprg")
    r = modal_response(spec, NM)
    modal = tmp_path / "p.uff"
    write_uff(ModalPacket.from_response(r.omega, r.shapes, r.sensors_x, [0.01] * NM), modal)
    packet, _, measured = packet_from_file(modal, NM)
    np.testing.assert_allclose(packet.omega, r.omega, rtol=1e-5)  # UFF keeps about 7 digits
    timed = tmp_path / "t.uff"
    write_measurement(simulate_test(KB, "ClFree", noise=0.0, seed=2), timed)
    assert packet_from_file(timed, NM).measured and not measured
    assert calls == [modal, timed]


def test_an_unknown_suffix_is_refused_as_a_packet_file_is(tmp_path):
    path = tmp_path / "p.txt"
    path.write_text("1 2 3")
    with pytest.raises(PacketError, match=r"unknown packet format '\.txt'"):
        packet_from_file(path, NM)
