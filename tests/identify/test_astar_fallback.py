"""Best-first continued by A* when it finds no model within epsilon.

The reproduction: a user adds a heavy payload frame under ClFree.  Its response lies
closer, in J, to ClSupp's branch (a heavy tip mass pins the tip, nearly) than to the
cantilever's, so best-first, which is exact only in a tree well ordered for the packet
(Eqs. 22-24), ends at ClSupp with J far above epsilon.  The reference is the exhaustive
search, which evaluates every model of R: the fallback must return its model.
"""

import json
from pathlib import Path

import numpy as np
import pytest

from cmr_kb.identify import identify_model
from cmr_kb.kb import load_knowledge
from cmr_kb.modal import ModalPacket
from cmr_kb.rules import EventLog, Monitor
from cmr_kb.structures import modal_response, spec_for_frame

BEAMS = Path(__file__).resolve().parents[2] / "knowledge" / "beams.toml"


@pytest.fixture(scope="module")
def heavy_kb(tmp_path_factory):
    text = BEAMS.read_text(encoding="utf-8")
    frame = '[frames.ClHeavy]\nis_a = "ClFree"\ndoc = "Cantilever, a 1 kg payload at the tip."\ntip_mass = 1.0\n\n'
    marker = "# ---- declarative"
    assert marker in text
    path = tmp_path_factory.mktemp("kb") / "heavy.toml"
    path.write_text(text.replace(marker, frame + marker, 1), encoding="utf-8")
    return load_knowledge(path)


def exact_packet(kb, frame):
    spec = spec_for_frame(kb, frame)
    response = modal_response(spec, kb.header.modes)
    return ModalPacket.from_response(response.omega, response.shapes, spec.sensors_x)


def test_best_first_alone_misses_the_heavy_payload(heavy_kb):
    result = identify_model(heavy_kb, exact_packet(heavy_kb, "ClHeavy"), "best-first")
    assert result.model != "ClHeavy" and not result.match and not result.fallback


def test_fallback_returns_what_the_exhaustive_search_returns(heavy_kb):
    packet = exact_packet(heavy_kb, "ClHeavy")
    reference = identify_model(heavy_kb, packet, "exhaustive")
    result = identify_model(heavy_kb, packet, "best-first", astar_fallback=True)
    assert reference.model == "ClHeavy"
    assert result.model == reference.model and result.match and result.fallback
    # J of a packet made from the model itself is zero up to the eigensolver's round-off
    # (shapes to ~1e-13 relative enter J through b (1 - MAC) with b = 60): 1e-9 is far above it.
    assert result.J == pytest.approx(reference.J, abs=1e-9)
    # Distinct models: never more than R holds, and more than best-first's alone.
    alone = identify_model(heavy_kb, packet, "best-first")
    assert alone.evaluations < result.evaluations <= heavy_kb_models(heavy_kb)
    actions = [step.action for step in result.trace]
    assert any("A* continues" in a for a in actions)
    assert result.to_dict()["fallback"] is True


def heavy_kb_models(kb):
    return identify_model(kb, exact_packet(kb, "ClMass"), "exhaustive").models_in_space


def test_fallback_changes_nothing_on_a_match(heavy_kb):
    packet = exact_packet(heavy_kb, "ClMass")
    plain = identify_model(heavy_kb, packet, "best-first")
    with_fallback = identify_model(heavy_kb, packet, "best-first", astar_fallback=True)
    assert plain.match and not with_fallback.fallback
    assert (with_fallback.model, with_fallback.evaluations) == (plain.model, plain.evaluations)


def test_the_monitor_offers_the_fallback_and_logs_it(heavy_kb):
    def identified(fallback):
        log = EventLog()
        monitor = Monitor(heavy_kb, "ClFree", log=log, astar_fallback=fallback)
        rng = np.random.default_rng(3)
        t = 0.0
        for frame, count in (("ClFree", 3), ("ClHeavy", 6)):
            source = exact_packet(heavy_kb, frame)
            for _ in range(count):
                monitor.process(source.with_noise(0.02, rng), t)
                t += 1.0
        return [e for e in log.events if e["type"] == "identification"]

    plain, continued = identified(False), identified(True)
    assert plain and not any(e["match"] for e in plain)
    assert "fallback" not in plain[0]
    assert continued and continued[0]["model"] == "ClHeavy" and continued[0]["match"]
    assert continued[0]["fallback"] is True


def test_identify_and_monitor_offer_the_fallback_on_the_command_line(heavy_kb, tmp_path, capsys):
    from cmr_kb.cli import main
    from cmr_kb.measure import write_packet

    packet = tmp_path / "heavy.toml"
    write_packet(exact_packet(heavy_kb, "ClHeavy"), packet)
    kb = str(heavy_kb.path)
    assert main(["identify", str(packet), "--kb", kb, "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["match"] is False
    assert main(["identify", str(packet), "--kb", kb, "--astar-fallback"]) == 0
    out = capsys.readouterr().out
    assert "model: ClHeavy" in out and "A* continued" in out
    assert main(["identify", str(packet), "--kb", kb, "--astar-fallback", "--search", "astar"]) == 2
    assert "--astar-fallback" in capsys.readouterr().err
    log = tmp_path / "events.jsonl"
    packets = [str(packet)] * 4
    assert main(["monitor", *packets, "--kb", kb, "--model", "ClFree", "--astar-fallback", "--log", str(log)]) == 0
    capsys.readouterr()
    events = [json.loads(line) for line in log.read_text().splitlines()]
    identified = [e for e in events if e["type"] == "identification"]
    assert identified and identified[0]["model"] == "ClHeavy" and identified[0]["fallback"] is True
