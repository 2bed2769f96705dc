"""The event log after a kill or a full disk tore its last line: the complete events stay
readable, an append repairs the tail first, and a file that is not an event log (or a FIFO)
is refused unchanged."""

from __future__ import annotations

import os
import threading
from pathlib import Path

import pytest

from cmr_kb.cli import main
from cmr_kb.errors import InputFormatError
from cmr_kb.rules import EventLog, read_events
from cmr_kb.rules.eventlog import TornLogWarning
from tests.conftest import ROOT

PACKET = str(ROOT / "examples" / "clmass_packet.toml")


def _log(tmp_path: Path, events: int = 3) -> Path:
    path = tmp_path / "log.jsonl"
    with EventLog(path) as log:
        for i in range(events):
            log.write("packet", t=float(i), seq=i, status="accepted", h=1.0)
    return path


def _tear(path: Path) -> None:
    with open(path, "ab") as fh:  # what a kill or ENOSPC leaves of the next event
        fh.write(b'{"type": "packet", "t": 3.0, "se')


def test_the_complete_events_of_a_torn_log_are_read_with_a_warning(tmp_path):
    path = _log(tmp_path)
    _tear(path)
    with pytest.warns(TornLogWarning, match=r"log.jsonl:4: the last line is torn"):
        events = list(read_events(path))
    assert [e["seq"] for e in events] == [0, 1, 2]


def test_log_show_prints_the_complete_events_and_warns_in_one_line(tmp_path, capsys):
    path = _log(tmp_path)
    _tear(path)
    assert main(["log", "show", str(path)]) == 0
    captured = capsys.readouterr()
    assert captured.out.count("packet #") == 3
    assert captured.err.strip().splitlines() == [
        f"warning: {path}:4: the last line is torn (no end, not a whole event); left out"
    ]


def test_a_torn_line_inside_the_log_is_still_an_error(tmp_path):
    path = _log(tmp_path)
    text = path.read_text().splitlines(keepends=True)
    path.write_text(text[0] + '{"type": "pa\n' + "".join(text[1:]))
    with pytest.raises(InputFormatError, match=r"log.jsonl:2: not a JSON event"):
        list(read_events(path))


def test_an_append_cuts_the_torn_tail_first(tmp_path):
    path = _log(tmp_path)
    _tear(path)
    with pytest.warns(TornLogWarning, match="removed before appending"):
        log = EventLog(path)
    with log:
        log.write("packet", t=9.0, seq=9, status="accepted", h=1.0)
    assert [e["seq"] for e in read_events(path)] == [0, 1, 2, 9]


def test_a_file_that_is_not_an_event_log_is_refused_unchanged(tmp_path):
    path = tmp_path / "notes.txt"
    path.write_bytes(b"note 1\nnote 2 (no final newline)")
    with pytest.raises(InputFormatError, match="not an event log"):
        EventLog(path)
    assert path.read_bytes() == b"note 1\nnote 2 (no final newline)"


def test_monitor_refuses_a_fifo_log_at_once(tmp_path, capsys):
    fifo = tmp_path / "log.fifo"
    os.mkfifo(fifo)
    result: list[int] = []
    worker = threading.Thread(
        target=lambda: result.append(main(["monitor", PACKET, "--model", "ClMass", "--log", str(fifo)])), daemon=True
    )
    worker.start()
    worker.join(timeout=60)
    assert result == [2], "monitor blocked on a FIFO with no reader"
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "not a plain file" in err[0]


def test_why_not_reads_a_torn_log(tmp_path, capsys):
    log = tmp_path / "log.jsonl"
    assert main(["monitor", PACKET, PACKET, "--model", "ClMass", "--log", str(log)]) == 0
    _tear(log)
    capsys.readouterr()
    assert main(["rules", "why-not", "--log", str(log), "--seq", "1", "request_identification"]) == 0
    assert "warning:" in capsys.readouterr().err


def test_why_not_on_a_log_of_two_runs_says_which_run_it_explains(tmp_path, capsys):
    log = tmp_path / "log.jsonl"
    for _ in range(2):
        assert main(["monitor", PACKET, PACKET, "--model", "ClMass", "--log", str(log)]) == 0
    capsys.readouterr()
    assert main(["rules", "why-not", "--log", str(log), "--seq", "1", "request_identification"]) == 0
    err = capsys.readouterr().err.strip().splitlines()
    assert err == [
        f"warning: {log}: 2 runs were appended to this log and 2 of them have a packet #1; explained "
        "from the last of them"
    ]
