"""The `design` command: default r, parameter echo, --plant-set and refusals (issue 13, section 3)."""

import json

import numpy as np
import pytest

from cmr_kb.cli import main


def run(capsys, *argv):
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def test_design_echoes_parameters_and_plant_set(tmp_path, capsys):
    """Issue 13: identified EI = 3.0 must not move the plant; --plant-set does.  ClMass's first
    frequency 13.110 rad/s scales as sqrt(EI): sqrt(3 / 7.875) x 13.110 = 8.09 rad/s."""
    identified = tmp_path / "identified.json"
    identified.write_text(json.dumps({"model": "ClMass", "parameters": {"EI": 3.0}}))
    code, out, _ = run(capsys, "design", str(identified), "--r", "1", "--json")
    data = json.loads(out)
    assert code == 0 and data["settings"]["design_parameters"] == {"EI": 3.0}
    assert data["settings"]["plant_parameters"] == {}
    assert data["actual_plant_open_loop"]["eigenvalues"][0][1] == pytest.approx(13.110, rel=2e-4)
    code, out, _ = run(capsys, "design", "ClMass", "--plant-set", "EI=3.0", "--r", "1")
    assert code == 0 and "actual plant: ClMass, 80 elements; parameters: EI = 3" in out
    first = next(line for line in out.splitlines() if line.strip().startswith("1 "))
    assert float(first.split()[3].rstrip("j")) == pytest.approx(13.110 * np.sqrt(3 / 7.875), rel=2e-4)


def test_design_default_r_and_added_damping_in_text(capsys):
    code, out, _ = run(capsys, "design", "ClMass", "--damping-ratio", "0.005", "--rate-hz", "continuous")
    assert code == 0 and "r: auto: the largest r" in out and "added" in out.splitlines()[10]
    # The default is sampled (500 Hz, one-sample delay): r and the margins on the evaluation model.
    code, out, _ = run(capsys, "design", "ClMass", "--damping-ratio", "0.005")
    assert code == 0 and "sampled at 500 Hz, one-sample delay" in out and "gain margin" in out
    assert "delay margin" in out and "evaluation model (40 modes of the design mesh)" in out
    code, out, _ = run(
        capsys,
        "design",
        "ClMass",
        "--damping-ratio",
        "0.005",
        "--q",
        "inverse-eig",
        "--r",
        "1",
        "--rate-hz",
        "continuous",
    )
    assert "note: mode(s) 2, 3 (*): closed-loop damping within 10% of open loop" in out


@pytest.mark.parametrize(
    "args,fragment",
    [
        (["design", "ClMass", "--r", "1e-12"], "--r: r = 1e-12 is outside [1e-10, 1e+10]"),
        (["design", "ClMass", "--r", "lots"], "--r 'lots': expected a positive number or 'auto'"),
        (["design", "ClMass", "--plant-set", "foo=1"], "--plant-set: unknown slot 'foo'"),
        (["design", "ClMass", "--plant-set", "EI"], "--plant-set: 'EI': expected SLOT=NUMBER"),
    ],
)
def test_design_r_and_plant_set_refusals(capsys, args, fragment):
    code, out, err = run(capsys, *args)
    assert code == 2 and out == "" and fragment in err and len(err.strip().splitlines()) == 1
