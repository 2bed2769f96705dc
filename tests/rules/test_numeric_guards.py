"""Numbers the rules and the monitor cannot compute with: constants beyond a double in a rule,
arithmetic that overflows, packet times that are not finite or go back."""

import ast
import math

import pytest

from cmr_kb.cli import main
from cmr_kb.kb.rulespec import Condition
from cmr_kb.modal import ModalPacket
from cmr_kb.rules import Monitor
from cmr_kb.rules.declarative import _holds
from cmr_kb.structures import modal_response, spec_for_frame
from tests.conftest import ROOT
from tests.rules.test_declarative import FIRST, with_rules

PACKET = str(ROOT / "examples" / "clmass_packet.toml")


def _rule(condition: str) -> str:
    return f'[[rules]]\nname = "huge"\nbecause = "b"\naction = "alarm"\nmessage = "m"\nwhen = ["{condition}"]\n'


@pytest.mark.parametrize(
    "condition, shown", [("Packet.h * 1" + "0" * 400 + " > 1", "of 401 digits"), ("Packet.h > 1e999", "inf")]
)
def test_kb_check_refuses_a_constant_beyond_a_double_at_its_line(tmp_path, capsys, condition, shown):
    path = tmp_path / "kb.toml"
    path.write_text(with_rules(_rule(condition)))
    assert main(["kb", "check", "--kb", str(path)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith(f"{path}:{FIRST + 5}: [[rules]] #1 'huge'")
    assert f"constant {shown} is beyond the range of a number" in err[0]


def test_a_term_that_cannot_be_computed_does_not_hold():
    text = "Packet.h * 1" + "0" * 400 + " > 1"
    condition = Condition(text, ast.parse(text, mode="eval"), (("Packet", "h"),), 1)
    assert _holds(condition, {"packet_h": 2.0}) is False


def _packet(beams_kb):
    spec = spec_for_frame(beams_kb, "ClMass")
    r = modal_response(spec, 4)
    return ModalPacket(r.omega, None, spec.sensors_x, r.shapes)


def test_packets_whose_time_is_not_finite_or_goes_back_are_refused_with_a_reason(beams_kb):
    monitor = Monitor(beams_kb, "ClMass")
    packet = _packet(beams_kb)
    for t in [0.0, math.nan, math.inf, -5.0, 1.0, 1.0, 10**400, "soon"]:
        monitor.process(packet, t=t)
    events = [e for e in monitor.log.events if e["type"] == "packet"]
    assert [e["status"] for e in events] == ["ok", "bad", "bad", "bad", "ok", "ok", "bad", "bad"]
    reasons = [e["reason"] for e in events]
    assert "not a finite number" in reasons[1] and "not a finite number" in reasons[2]
    assert "earlier than the previous packet's (0 s)" in reasons[3]
    # A refused packet is seen at the previous time: the clock never runs back.
    assert [e["t"] for e in events] == [0.0, 0.0, 0.0, 0.0, 1.0, 1.0, 1.0, 1.0]
    assert monitor.last_time == 1.0


def test_times_running_back_raise_no_chatter_alarm(beams_kb):
    # Packets alternating between two plants at times -1e6 i once raised chatter alarms for
    # changes 4e6 s apart.
    monitor = Monitor(beams_kb, "ClMass")
    packet = _packet(beams_kb)
    kinds = []
    for i in range(12):
        kinds += [d.kind for d in monitor.process(packet, t=-1e6 * i)]
    assert "alarm" not in kinds
    assert sum(e["status"] == "bad" for e in monitor.log.events if e["type"] == "packet") == 11


def test_a_period_whose_times_overflow_is_refused(capsys):
    assert main(["monitor", PACKET, PACKET, PACKET, "--model", "ClMass", "--period", "1e308"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--period 1e+308" in err[0] and "beyond the largest number" in err[0]
