"""A sample rate too low for the modes J uses is said at simulate, at modal and at identify.

Issue 13, section 4: `simulate ClMass --fs 20` gave no warning, `modal` found 1 mode and
`identify` reported ClFree as a match (A* says ClMass).  ClMass's first four elastic
frequencies are 2.087, 13.60, 38.99 and 77.73 Hz (the FE model; J compares 4 modes), so
fs >= 2.56 x 77.73 = 199 Hz is needed and fs = 20 Hz measures only the first.
"""

import json

import numpy as np

from cmr_kb.cli import main
from cmr_kb.measure import make_plant, modal_analysis, sample_rate_warning, simulate_test


def test_clmass_frequencies_need_199_hz(beams_kb):
    f = make_plant(beams_kb, "ClMass").solution.omega[:4] / (2 * np.pi)
    np.testing.assert_allclose(f, [2.087, 13.60, 38.99, 77.73], rtol=1e-3)
    assert sample_rate_warning(199.0, f) is None
    assert "1 of them lie below" in sample_rate_warning(20.0, f)


def test_library_warns_at_simulate_and_modal(beams_kb):
    data = simulate_test(beams_kb, "ClMass", fs=20.0, seed=1)
    assert len(data.warnings) == 1 and "fs = 20 Hz is too low" in data.warnings[0]
    assert "use fs >= 199" in data.warnings[0]
    _, extraction = modal_analysis(data, n_modes=beams_kb.header.modes)
    assert len(extraction.modes) == 1
    assert any("1 mode(s) up to 10 Hz" in w and "fewer than the 4" in w for w in extraction.warnings)
    assert simulate_test(beams_kb, "ClMass", duration=20.0, seed=1).warnings == ()  # the default fs


def test_cli_warns_at_simulate_modal_and_identify(tmp_path, capsys):
    sim, packet = tmp_path / "sim.npz", tmp_path / "p.toml"
    assert main(["simulate", "ClMass", "--fs", "20", "-o", str(sim)]) == 0
    assert "warning: fs = 20 Hz is too low for the 4 modes J compares" in capsys.readouterr().err
    assert main(["modal", str(sim), "-o", str(packet)]) == 0
    assert "warning: 1 mode(s) up to 10 Hz" in capsys.readouterr().err
    assert main(["identify", str(packet)]) == 0
    assert "warning: 1 mode(s), fewer than the 4 J compares" in capsys.readouterr().err
    assert main(["identify", str(sim), "--json"]) == 0
    assert any("fewer than the 4" in w for w in json.loads(capsys.readouterr().out)["warnings"])
