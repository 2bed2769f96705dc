"""UFF files through pyuff: datasets 58, 55 and 15."""

import numpy as np
import pytest
import pyuff

from cmr_kb.cli import main
from cmr_kb.errors import InputFormatError, PacketError
from cmr_kb.measure import (
    FRFData,
    TimeData,
    estimate_frf,
    load_packet,
    make_plant,
    read_measurement,
    simulate_test,
    write_measurement,
    write_packet,
)
from cmr_kb.modal import ModalPacket


@pytest.fixture(scope="module")
def short_test(beams_kb):
    return simulate_test(beams_kb, "ClMass", duration=30.0, fs=256.0, seed=1, noise=0.05)


def test_time_data_written_by_the_project_reads_back_in_pyuff(tmp_path, short_test):
    path = tmp_path / "t.uff"
    write_measurement(short_test, path)
    sets = pyuff.UFF(str(path)).read_sets()
    d58 = [s for s in sets if s["type"] == 58]
    force = [s for s in d58 if s["ordinate_spec_data_type"] == 13]
    assert len(force) == 1 and len(d58) == 1 + len(short_test.sensors_x)
    np.testing.assert_allclose(force[0]["data"], short_test.force, rtol=1e-10, atol=1e-12)
    responses = sorted((s for s in d58 if s["ordinate_spec_data_type"] == 12), key=lambda s: s["rsp_node"])
    np.testing.assert_allclose(
        np.array([s["data"] for s in responses]),
        short_test.responses,
        rtol=1e-9,
        atol=1e-12 * np.abs(short_test.responses).max(),
    )
    nodes = [s for s in sets if s["type"] == 15][0]
    np.testing.assert_allclose(nodes["x"][: len(short_test.sensors_x)], short_test.sensors_x)
    back = read_measurement(path)
    assert isinstance(back, TimeData) and back.fs == pytest.approx(256.0)
    assert back.excitation_x == 0.4 and back.sensor_kind == "acceleration"


def test_frf_and_modal_round_trip(tmp_path, short_test):
    frf = estimate_frf(short_test, nperseg=2048)
    write_measurement(frf, tmp_path / "f.uff")
    back = read_measurement(tmp_path / "f.uff")
    assert isinstance(back, FRFData)
    np.testing.assert_allclose(back.H, frf.H, rtol=1e-9, atol=1e-12 * np.abs(frf.H).max())
    packet = ModalPacket.from_response(
        np.array([10.0, 60.0]), np.array([[1.0, 2.0], [2.0, -1.0]]), (0.5, 1.0), np.array([0.01, 0.02])
    )
    write_packet(packet, tmp_path / "m.uff")
    loaded = load_packet(tmp_path / "m.uff")
    np.testing.assert_allclose(loaded.omega, packet.omega, rtol=1e-6)
    np.testing.assert_allclose(loaded.shapes, packet.shapes, rtol=1e-6)
    np.testing.assert_allclose(loaded.damping, packet.damping, rtol=1e-6)
    with pytest.raises(PacketError, match="holds time data or FRFs"):
        load_packet(tmp_path / "f.uff")
    with pytest.raises(InputFormatError, match="holds modal data"):
        read_measurement(tmp_path / "m.uff")


def test_a_foreign_uff58_frf_file_goes_through_modal_and_identify(tmp_path, beams_kb, capsys):
    # FRFs written with pyuff's own writer, from the analytic modal sum of a fine plant.
    plant = make_plant(beams_kb, "Supported", damping_ratio=0.01)
    sol = plant.solution
    f = np.arange(0.0, 140.0, 0.005)
    w = 2 * np.pi * f
    phi_s = sol.displacement_at(list(plant.sensors_x))
    phi_a = sol.displacement_at([plant.actuator.x])[0]
    H = np.zeros((len(plant.sensors_x), len(f)), dtype=complex)
    for i, wr in enumerate(sol.omega[:12]):
        H += np.outer(phi_s[:, i] * phi_a[i], -(w**2) / (wr**2 - w**2 + 2j * 0.01 * wr * w))
    nodes = [101 + i for i in range(len(plant.sensors_x))]
    sets = [
        pyuff.prepare_15(
            node_nums=nodes,
            def_cs=[0] * len(nodes),
            disp_cs=[0] * len(nodes),
            color=[1] * len(nodes),
            x=list(plant.sensors_x),
            y=[0.0] * len(nodes),
            z=[0.0] * len(nodes),
        )
    ]
    for node, row in zip(nodes, H):
        sets.append(
            pyuff.prepare_58(
                func_type=4,
                rsp_node=node,
                rsp_dir=3,
                ref_node=103,
                ref_dir=3,
                ordinate_spec_data_type=12,
                orddenom_spec_data_type=13,
                abscissa_spec_data_type=18,
                data=row,
                x=f,
                id1="foreign",
            )
        )
    path = tmp_path / "foreign.uff"
    pyuff.UFF(str(path)).write_sets(sets, mode="overwrite")
    packet = tmp_path / "p.json"
    assert main(["modal", str(path), "-o", str(packet), "--modes", "4"]) == 0
    assert main(["identify", str(path), "--json"]) == 0
    out = capsys.readouterr().out
    assert '"model": "Supported"' in out.split("\n{")[-1] or '"model": "Supported"' in out


@pytest.mark.parametrize(
    "make,fragment",
    [
        (lambda p, src: p.write_text(src.read_text()[:2000]), "truncated UFF file"),
        (
            lambda p, src: pyuff.UFF(str(p)).write_sets(
                [pyuff.prepare_15(node_nums=[1], def_cs=[0], disp_cs=[0], color=[1], x=[0.0], y=[0.0], z=[0.0])],
                mode="overwrite",
            ),
            "no dataset 58 or 55",
        ),
    ],
)
def test_bad_uff_files_are_one_line_errors(tmp_path, short_test, capsys, make, fragment):
    good = tmp_path / "good.uff"
    write_measurement(short_test, good)
    bad = tmp_path / "bad.uff"
    make(bad, good)
    assert main(["modal", str(bad), "-o", str(tmp_path / "p.json")]) == 2
    err = capsys.readouterr().err.strip()
    assert fragment in err and len(err.splitlines()) == 1 and err.startswith(str(bad))
    assert not (tmp_path / "p.json").exists()


def test_nan_samples_in_uff_are_refused(tmp_path, short_test):
    bad = TimeData(
        short_test.fs,
        short_test.force.copy(),
        short_test.responses.copy(),
        short_test.sensors_x,
        short_test.sensor_kind,
        short_test.excitation_x,
    )
    bad.responses[2, 10] = np.nan
    path = tmp_path / "nan.uff"
    with pytest.raises(InputFormatError, match="will not write NaN"):  # pyuff would write it as 0
        write_measurement(bad, path)
    assert not path.exists()
    # A file from elsewhere with a NaN sample: replace one value of a response set in the text.
    write_measurement(short_test, path)
    lines = path.read_text().splitlines()
    heads = [i for i, line in enumerate(lines) if line.strip() == "58"]
    target = heads[2] + 12  # a data line of the second response set
    fields = lines[target].split()
    lines[target] = lines[target].replace(fields[0], "NaN".rjust(len(fields[0])), 1)
    path.write_text("\n".join(lines) + "\n")
    with pytest.raises(InputFormatError, match="NaN"):
        read_measurement(path)
