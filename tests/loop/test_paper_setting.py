"""The paper's setting in the loop: one-mode packets (``[packets] modes``) and a plant outside
the model space (the shipped scenario paper_outside_model_space)."""

from __future__ import annotations

import pytest

from cmr_kb.errors import InputFormatError
from cmr_kb.identify import identify_model
from cmr_kb.kb import shipped_knowledge_dir
from cmr_kb.loop import load_scenario, run_scenario, study
from cmr_kb.loop.scenario import parse_scenario
from cmr_kb.modal import ModalPacket
from cmr_kb.structures import spec_for_frame
from tests.loop.conftest import SHORT

PAPER = shipped_knowledge_dir() / "paper_fig4.toml"

#: short.toml on the paper's R with its one-mode packets, and a tip pressing on a 400 N/m spring
#: (ClSprg, not in that R) from t = 1.5 s instead of the payload.
OUTSIDE = (
    SHORT.read_text()
    .replace('knowledge = "beams.toml"', f'knowledge = "{PAPER.as_posix()}"')
    .replace(
        'frame = "ClMass"\noverrides = { EI = 8.505 }',
        'frame = "ClFree"\nname = "ClSprg"\noverrides = { EI = 8.505, right = "spring", right_k = 400.0 }',
    )
    .replace("noise = 0.10", "noise = 0.10\nmodes = 1")
    .replace("duration = 4.0", "duration = 5.0")
)


def test_a_packet_with_fewer_modes_than_the_monitor_accepts_is_refused_at_its_line(tmp_path):
    text = SHORT.read_text().replace("noise = 0.10", "noise = 0.10\nmodes = 1")
    path = tmp_path / "s.toml"
    path.write_text(text)
    line = next(i for i, row in enumerate(text.splitlines(), start=1) if row.startswith("modes = 1"))
    with pytest.raises(InputFormatError) as info:
        parse_scenario(text, path)
    assert str(info.value).startswith(
        f"{path}:{line}: packets.modes: 1 mode(s) per packet, fewer than the "
        "knowledge file's [monitoring] min_modes = 2"
    )


def test_the_shipped_scenario_ends_outside_the_paper_model_space():
    loaded = load_scenario("paper_outside_model_space")
    last = loaded.scenario.configuration[-1]
    assert [c.form_name for c in loaded.scenario.configuration] == [
        "ClFree",
        "ClMass",
        "ClSupp",
        "SFree",
        "SMass",
        "ClSprg",
    ]
    assert loaded.scenario.packets.modes == 1
    # A* returns the least J over R: even on exact data no model of R comes within epsilon.
    exact = ModalPacket.of_plant(spec_for_frame(loaded.kb, last.frame, last.overrides), 1)
    found = identify_model(loaded.kb, exact, "astar")
    assert not found.match and found.J > loaded.kb.header.epsilon


@pytest.fixture(scope="module")
def outside(tmp_path_factory):
    path = tmp_path_factory.mktemp("outside") / "outside.toml"
    path.write_text(OUTSIDE)
    loaded = load_scenario(path)
    run = run_scenario(loaded, methods=["cmr"])
    return loaded, run, study(run)


def test_packets_carry_the_first_mode_only(outside):
    _, run, _ = outside
    assert run.inputs.packets and {len(p.omega) for _, p in run.inputs.packets} == {1}


def test_cmr_raises_the_alarm_and_keeps_its_controller_outside_the_model_space(outside):
    loaded, run, result = outside
    log = run.runs["cmr"].log.events
    alarms = [e for e in log if e["type"] == "decision" and e.get("kind") == "outside_model_space"]
    assert alarms and all(e["t"] >= 1.5 for e in alarms)
    assert all(a.get("alarm") is True and a.get("action") == "keep" for a in (e.get("details", e) for e in alarms))
    # No other gain goes into the loop after the change: the one designed for the cantilever stays.
    assert [e.t for e in run.runs["cmr"].epochs if e.t >= 1.5] == []
    row = result.results["cmr"][1]
    assert row.true_form == "ClSprg" and row.controller_model == "ClFree"
    assert row.alarm == "outside_model_space" and row.match is False
    # The switch is logged under the configurations' names, not the frame the overrides changed.
    switch = next(e for e in log if e["type"] == "switch")
    assert (switch["from"], switch["to"]) == ("ClFree", "ClSprg")
