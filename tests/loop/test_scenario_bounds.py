"""Scenario values within the schema that the loop cannot run are refused at their line, with
the bound named, before anything is allocated."""

import pytest

from cmr_kb.cli import main
from cmr_kb.errors import InputFormatError
from cmr_kb.loop import load_scenario
from tests.loop.test_scenario import TEXT, _line_of

THREE = TEXT.replace(
    "[controller]", '[[configuration]]\nt = 1.501\nframe = "ClFree"\noverrides = { EI = 8.505 }\n\n[controller]', 1
)


@pytest.mark.parametrize(
    "text, line_text, occurrence, message",
    [
        (TEXT.replace("latency_s = 0.25", "latency_s = 1e308"), "latency_s", 1, "less than or equal to 3600"),
        (
            TEXT.replace("duration = 4.0", "duration = 3600")
            .replace("rate_hz = 200.0", "rate_hz = 1e5")
            .replace("modes_below_hz = 90.0", "modes_below_hz = 9000.0"),
            "duration = 3600",
            1,
            "3.6e+08 samples, more than a run may have (10,000,000",
        ),
        (
            THREE,
            "t = 1.501",
            1,
            "is not one controller sample (1/200 Hz = 0.005 s) after the configuration before it (1.5 s)",
        ),
        (TEXT.replace("t = 1.5\nframe", "t = 0.001\nframe"), "t = 0.001", 1, "is not one controller sample"),
    ],
)
def test_values_the_loop_cannot_run_are_refused_at_their_line(tmp_path, capsys, text, line_text, occurrence, message):
    path = tmp_path / "s.toml"
    path.write_text(text)
    with pytest.raises(InputFormatError) as info:
        load_scenario(path)
    assert info.value.line == _line_of(text, line_text, occurrence)
    assert message in str(info.value)
    assert main(["run", str(path)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0]
