"""What a new user hits in the CLI (issue 13, section 5), and `rules why-not`."""

import json

import pytest

from cmr_kb.cli import main
from cmr_kb.measure import write_packet
from cmr_kb.modal import ModalPacket
from cmr_kb.structures import modal_response, spec_for_frame


def run(capsys, *args):
    code = main(list(args))
    out, err = capsys.readouterr()
    return code, out, err


def test_bare_command_prints_the_help(capsys):
    # pip's convention: asking for nothing shows what there is, exit 0.
    code, out, err = run(capsys)
    assert code == 0 and out.startswith("usage: cmr-kb") and "identify" in out and err == ""
    code, out, _ = run(capsys, "kb")
    assert code == 0 and out.startswith("usage: cmr-kb kb") and "order" in out


@pytest.mark.parametrize(
    "command,fragments",
    [
        (
            "simulate",
            [
                "the force signal (default: random)",
                "(default: 0)",
                "OUT.npz|.csv|.uff",
                "what the sensors measure (default: acceleration)",
            ],
        ),
        ("identify", ["how the net is searched (default: best-first)", "time data (.npz, .csv"]),
        ("frf", ["(default: H1)", ".npz, .csv or .uff"]),
        ("modal", ["(.npz, .csv or .uff)"]),
    ],
)
def test_help_shows_defaults_and_formats(capsys, command, fragments):
    with pytest.raises(SystemExit) as exit_info:
        main([command, "--help"])
    out = " ".join(capsys.readouterr().out.split())  # argparse wraps lines
    assert exit_info.value.code == 0
    for fragment in fragments:
        assert fragment in out


def test_usage_errors_are_one_line_exit_2(capsys):
    code = None
    with pytest.raises(SystemExit) as exit_info:
        main(["log", "show", "events.jsonl", "--type", "bogus"])
    code = exit_info.value.code
    err = capsys.readouterr().err
    assert code == 2 and len(err.strip().splitlines()) == 1 and "invalid choice: 'bogus'" in err


def test_kb_is_refused_where_no_knowledge_file_is_read(capsys, tmp_path):
    code, _, err = run(capsys, "--kb", str(tmp_path / "k.toml"), "frf", "x.npz", "-o", "f.npz")
    assert code == 2 and err.strip() == "cmr-kb: --kb: `frf` does not read a knowledge file"


def test_identify_reads_csv_time_data(capsys, tmp_path, beams_kb):
    data = tmp_path / "sim.csv"
    code, _, _ = run(capsys, "simulate", "ClSprg", "-o", str(data), "--seed", "2")
    assert code == 0 and data.read_text().startswith("# fs = ")
    code, out, err = run(capsys, "identify", str(data), "--json")
    assert code == 0, err
    assert json.loads(out)["model"] == "ClSprg" and json.loads(out)["match"]


def test_moment_pair_plant_says_where_its_moments_act(capsys, tmp_path):
    from pathlib import Path

    plant = Path(__file__).resolve().parents[1] / "examples" / "plant_moment_rate.toml"
    code, out, _ = run(capsys, "simulate", str(plant), "--duration", "2", "-o", str(tmp_path / "m.npz"))
    assert code == 0 and "excitation by a moment pair between x = 0.45 and 0.9 m" in out
    assert "excitation at x" not in out


def test_equation_numbers_in_output_say_what_they_are(capsys):
    code, out, _ = run(capsys, "kb", "order")
    assert code == 0 and "least separation (J between two models)" in out and "Eq. 26, for a packet" in out


def packets(kb, tmp_path):
    out = []
    for i, (frame, scale) in enumerate([("ClFree", 1.0), ("ClMass", 1.01), ("ClMass", 1.01)]):
        spec = spec_for_frame(kb, frame)
        r = modal_response(spec, 4)
        path = tmp_path / f"p{i}.json"
        write_packet(ModalPacket(r.omega * scale, None, spec.sensors_x, r.shapes), path)
        out.append(str(path))
    return out


def test_rules_why_not_reads_a_monitor_log(capsys, tmp_path, beams_kb):
    log = tmp_path / "events.jsonl"
    code, _, err = run(capsys, "monitor", *packets(beams_kb, tmp_path), "--model", "ClFree", "--log", str(log))
    assert code == 0, err
    events = [json.loads(line) for line in log.read_text().splitlines()]
    persistence = beams_kb.monitoring.persistence
    assert persistence == 3  # two packets beyond tolerance are one short of an identification
    # Packet #2 is the second ClMass packet: after it, two beyond tolerance in a row.
    code, out, _ = run(capsys, "rules", "why-not", "request_identification", "--log", str(log), "--seq", "2")
    assert code == 0
    assert out.splitlines() == [
        "request_identification did not fire on packet #2; after packet #2 was handled:",
        "  - h has been beyond tolerance for `persistence` packets in a row: not met, "
        "suspect >= persistence is false with suspect=2, persistence=3",
    ]
    # A packet rule is judged on the memory the packet met: h as the log has it.
    h = next(e["h"] for e in events if e["type"] == "packet" and e["seq"] == 1)
    tolerance = beams_kb.monitoring.tolerance
    assert h > tolerance
    code, out, _ = run(capsys, "rules", "why-not", "healthy", "--log", str(log), "--seq", "1", "--json")
    data = json.loads(out)
    assert code == 0 and data["judged_on"] == "arrival" and not data["fired"]
    assert f"h <= tolerance is false with h={h:.6g}, tolerance={tolerance:.6g}" in " ".join(data["reasons"])
    assert not any("no Packet fact" in r or "<function" in r for r in data["reasons"])
    code, out, _ = run(capsys, "rules", "why-not", "healthy", "--log", str(log), "--seq", "0")
    assert code == 0 and out.strip() == "healthy fired on packet #0."
    # a second run appended to the same log does not hide the first one's packet #2
    code, _, _ = run(capsys, "monitor", packets(beams_kb, tmp_path)[0], "--model", "ClFree", "--log", str(log))
    code, out, _ = run(capsys, "rules", "why-not", "request_identification", "--log", str(log), "--seq", "2")
    assert code == 0 and "suspect=2, persistence=3" in out
    code, out, _ = run(capsys, "rules", "why-not", "healthy", "--log", str(log), "--seq", "0")
    assert code == 0 and out.strip() == "healthy fired on packet #0."  # the second run's packet #0
    # the memory records stay out of `log show` unless asked for
    code, out, _ = run(capsys, "log", "show", str(log))
    assert code == 0 and "working memory" not in out
    code, out, _ = run(capsys, "log", "show", str(log), "--type", "memory")
    assert out.splitlines()[0].strip().startswith("working memory before the first packet: Settings")


@pytest.mark.parametrize(
    "lines,args,fragment",
    [
        ([], ["healthy", "--seq", "0"], "no packet #0"),
        (
            [{"type": "packet", "seq": 0, "t": 0.0, "h": 1.0, "status": "ok", "reason": ""}],
            ["healthy", "--seq", "0"],
            "no working-memory records around packet #0",
        ),
        ([], ["no_such_rule", "--seq", "0"], "unknown rule 'no_such_rule'"),
        (
            [
                {"type": "memory", "seq": -1, "facts": []},
                {"type": "packet", "seq": 0, "h": 1.0},
                {"type": "memory", "seq": 0, "facts": {"Tracker": 1}},
            ],
            ["request_identification", "--seq", "0"],
            '"facts" must be a list of facts',
        ),
    ],
)
def test_rules_why_not_refuses_what_it_cannot_answer(capsys, tmp_path, lines, args, fragment):
    log = tmp_path / "events.jsonl"
    log.write_text("".join(json.dumps(line) + "\n" for line in lines))
    code, _, err = run(capsys, "rules", "why-not", args[0], "--log", str(log), *args[1:])
    assert code == 2 and fragment in err and len(err.strip().splitlines()) == 1
