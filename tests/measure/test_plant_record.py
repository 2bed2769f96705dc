"""The simulated plant's record travels with the data: files, FRFs, extraction, packets."""

import numpy as np
import pytest

from cmr_kb.errors import InputFormatError, PacketError
from cmr_kb.measure import (
    estimate_frf,
    load_packet,
    modal_analysis,
    read_measurement,
    simulate_test,
    write_measurement,
    write_packet,
)
from cmr_kb.modal.plant_record import PlantRecord


def test_the_record_survives_every_format(beams_kb, tmp_path):
    data = simulate_test(beams_kb, "ClMass", {"EI": 9.05625, "EI@zone3": 7.0}, duration=10.0, seed=1)
    record = data.plant
    # What was set, and the plant's effective values (the knowledge file's ClMass otherwise).
    assert record.frame == "ClMass" and record.overrides == {"EI": 9.05625, "EI@zone3": 7.0}
    assert record.values["EI"] == 9.05625 and record.values["rhoA"] == 0.405
    assert record.values["tip_mass"] == beams_kb.slot_values("ClMass")["tip_mass"]
    assert record.EI_zones == pytest.approx((1.0, 1.0, 7.0 / 9.05625)) and record.elements == 80
    for suffix in (".npz", ".csv", ".uff"):
        write_measurement(data, tmp_path / f"t{suffix}")
        assert read_measurement(tmp_path / f"t{suffix}").plant == record, suffix
    frf = estimate_frf(data)
    assert frf.plant == record
    for suffix in (".npz", ".uff"):
        write_measurement(frf, tmp_path / f"f{suffix}")
        assert read_measurement(tmp_path / f"f{suffix}").plant == record, suffix
    _, extraction = modal_analysis(data)
    packet = extraction.packet(4)
    assert packet.plant == record
    for suffix in (".json", ".toml", ".uff"):
        write_packet(packet, tmp_path / f"p{suffix}")
        assert load_packet(tmp_path / f"p{suffix}").plant == record, suffix


def test_a_uff_file_keeps_the_brief_record_when_the_full_one_does_not_fit(beams_kb, tmp_path):
    data = simulate_test(beams_kb, "ClFree", duration=5.0, seed=1)
    long = PlantRecord("ClFree", {"EI": 8.0}, {s: 1.0 / 3.0 for s in data.plant.values}, (1 / 3,) * 5, (), 40)
    assert len(long.to_json()) > 320
    write_measurement(type(data)(**{**data.__dict__, "plant": long}), tmp_path / "t.uff")
    assert read_measurement(tmp_path / "t.uff").plant == PlantRecord("ClFree", {"EI": 8.0})


def test_a_bad_record_is_refused_naming_the_field(beams_kb, tmp_path):
    data = simulate_test(beams_kb, "ClFree", duration=5.0, seed=1)
    base = dict(
        fs=data.fs,
        force=data.force,
        responses=data.responses,
        sensors_x=np.array(data.sensors_x),
        sensor_kind=np.array("acceleration"),
        excitation_x=np.array(data.excitation_x),
    )
    for text, message in [
        ('{"frame": "ClFree", "values": {"EI": "stiff"}}', "plant.values.EI must be a finite"),
        ('{"frame": ', "plant is not valid JSON"),
        ('{"overrides": {}}', "plant.frame must be a frame name"),
    ]:
        np.savez(tmp_path / "bad.npz", plant=np.array(text), **base)
        with pytest.raises(InputFormatError, match=message):
            read_measurement(tmp_path / "bad.npz")
    (tmp_path / "p.toml").write_text('frequencies_hz = [1.0]\nplant = {frame = "ClFree", colour = 3}\n')
    with pytest.raises(PacketError, match=r"p.toml:2: plant: unknown field 'colour'"):
        load_packet(tmp_path / "p.toml")
