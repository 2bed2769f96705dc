"""Scenario validation: one located error per problem, the same through the command line."""

import pytest

from cmr_kb.cli import main
from cmr_kb.errors import InputFormatError
from cmr_kb.loop import default_scenario_path, load_scenario, shipped_scenarios_dir
from tests.loop.conftest import SHORT

TEXT = SHORT.read_text()


def _line_of(text, needle, occurrence=1):
    seen = 0
    for number, line in enumerate(text.splitlines(), start=1):
        if needle in line:
            seen += 1
            if seen == occurrence:
                return number
    raise AssertionError(needle)


CASES = [
    # (replace, with, the text of the line the error must point at, occurrence, message part)
    ('frame = "ClMass"', 'frame = "ClMas"', 'frame = "ClMas"', 1, "unknown model 'ClMas'"),
    ("duration = 4.0", 'duration = "long"', "duration =", 1, "'duration'"),
    ('methods = ["cmr", "est", "fixed"]', 'methods = ["cmr", "tuned"]', "methods =", 1, "unknown method 'tuned'"),
    ("damping_ratio = 0.005", "dampin_ratio = 0.005", "dampin_ratio", 1, "Extra inputs are not permitted"),
    ("damping_ratio = 0.005", "damping_ratio = 1.5", "damping_ratio", 1, "less than 1"),
    ("rate_hz = 200.0", "rate_hz = -200.0", "rate_hz", 1, "greater than 0"),
    (
        "overrides = { EI = 8.505 }\n\n[controller]",
        "overrides = { EJ = 8.505 }\n\n[controller]",
        "EJ = 8.505",
        1,
        "unknown slot 'EJ'",
    ),
    ("modes_below_hz = 90.0", "modes_below_hz = 150.0", "modes_below_hz", 1, "Nyquist"),
    (
        'source = "packets"' if 'source = "packets"' in TEXT else "period_s = 0.25",
        'period_s = 0.25\nsource = "telepathy"',
        'source = "telepathy"',
        1,
        "'telepathy' is not available",
    ),
    ("t = 1.5\nframe", "t = 0.0\nframe", "t = 0.0", 2, "times must increase"),
    ("duration = 4.0", "duration = 1.0", "t = 1.5", 2, "not before the end of the run"),
    ("{ t = 2.0, x = 0.7", "{ t = 2.0, x = 1.7", "impulse =", 1, "beyond the beam length"),
    ("{ t = 2.0, x = 0.7", "{ t = 9.0, x = 0.7", "impulse =", 1, "after the end of the run"),
    ("std = 0.002 }", "std = 0.002, t_start = 2.0, t_end = 1.0 }", "random_force =", 1, "is not after t_start"),
    ("duration = 4.0", "duration = 4.0 = 5", "duration = 4.0 = 5", 1, "TOML syntax error"),
    # Overrides are slots of the knowledge format, with its types and bounds, on the one beam.
    ("overrides = { EI = 8.505 }", 'overrides = { EI = "stiff" }', 'EI = "stiff"', 1, "overrides.EI: Input should be"),
    ("overrides = { EI = 8.505 }", "overrides = { tip_mass = -0.1 }", "tip_mass = -0.1", 1, "greater than or equal"),
    ("overrides = { EI = 8.505 }", "overrides = { elements = 30 }", "elements = 30", 1, "set by [plant] elements"),
    ("overrides = { EI = 8.505 }", "overrides = { supports = [2.0] }", "supports", 1, "outside the beam"),
    (
        "overrides = { EI = 8.505 }\n\n[controller]",
        "overrides = { length = 2.0 }\n\n[controller]",
        "length = 2.0",
        1,
        "differ from the first configuration",
    ),
]


@pytest.mark.parametrize("old, new, line_text, occurrence, message", CASES)
def test_errors_name_file_and_line(tmp_path, old, new, line_text, occurrence, message):
    assert old in TEXT
    text = TEXT.replace(old, new, 1)
    path = tmp_path / "bad.toml"
    path.write_text(text)
    with pytest.raises(InputFormatError) as info:
        load_scenario(path)
    problem = info.value.problems[0]
    assert len(info.value.problems) == 1
    assert problem.file == str(path) and message in problem.message
    assert problem.line == _line_of(text, line_text, occurrence)


def test_cli_exit_2_one_line(tmp_path, capsys):
    path = tmp_path / "bad.toml"
    path.write_text(TEXT.replace('frame = "ClMass"', 'frame = "ClMas"'))
    before = path.read_bytes()
    code = main(["run", str(path), "--report", str(tmp_path / "rep")])
    out, err = capsys.readouterr()
    line = _line_of(TEXT, 'frame = "ClMass"')
    assert code == 2 and out == ""
    assert len(err.strip().splitlines()) == 1
    assert err.startswith(f"{path}:{line}: configuration.frame: unknown model 'ClMas'")
    assert path.read_bytes() == before and not (tmp_path / "rep").exists()


def test_shipped_scenarios_are_valid_from_any_directory(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    names = sorted(p.stem for p in shipped_scenarios_dir().glob("*.toml"))
    assert names == [
        "fig7_damped_set",
        "mimo_loaded_cantilever",
        "paper_outside_model_space",
        "signals_damped",
        "signals_siso",
        "siso_sequence",
    ]
    assert default_scenario_path().name == "siso_sequence.toml"
    frames = {n: [c.frame for c in load_scenario(n).scenario.configuration] for n in names}
    assert frames["siso_sequence"] == ["ClFree", "ClMass", "ClSupp", "Supported"]
    assert frames["fig7_damped_set"] == ["ClFree", "ClMass", "ClSupp", "PinFree", "SMass", "ClSprg"]
    assert frames["mimo_loaded_cantilever"] == ["ClFree", "ClMass"]
    assert frames["signals_damped"] == ["ClFree", "ClSupp"]
    # The SISO sequence measured by the loop: the same forms at the same times.
    siso, signals = load_scenario("siso_sequence").scenario, load_scenario("signals_siso").scenario
    assert frames["signals_siso"] == frames["siso_sequence"]
    assert [c.t for c in signals.configuration] == [c.t for c in siso.configuration]
    assert signals.damping_ratio == 0.005 and signals.packets.source == "signals"
    assert frames["paper_outside_model_space"] == ["ClFree", "ClMass", "ClSupp", "SFree", "SMass", "ClFree"]
