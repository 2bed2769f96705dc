"""A campaign writes only into a folder it has claimed: a results file that is not its own is
refused untouched, links are never followed, and two runs on one folder do not both run."""

from __future__ import annotations

import fcntl
import os
import subprocess
import sys
import time

from cmr_kb.campaign.run import LOCK_FILE
from cmr_kb.cli import main
from tests.campaign.test_campaign import FALSE_ALARM, ROOT, _write

SMALL = FALSE_ALARM.replace("packets = 30", "packets = 2")


def test_a_results_file_without_a_marker_is_refused_untouched(tmp_path, capsys):
    path = _write(tmp_path, SMALL)
    out = tmp_path / "out"
    out.mkdir()
    notes = b"note 1\nnote 2 (no final newline)"
    (out / "trials.jsonl").write_bytes(notes)
    assert main(["campaign", str(path), "--workers", "0", "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "campaign.json" in err[0] and "untouched" in err[0]
    assert (out / "trials.jsonl").read_bytes() == notes
    assert not (out / "campaign.json").exists()


def test_a_symlinked_results_file_is_refused_and_its_target_untouched(tmp_path, capsys):
    path = _write(tmp_path, SMALL)
    victim = tmp_path / "victim"
    victim.write_bytes(b"precious\n")
    out = tmp_path / "out2"
    out.mkdir()
    (out / "trials.jsonl").symlink_to("../victim")
    assert main(["campaign", str(path), "--workers", "0", "--out", str(out)]) == 2
    assert "symbolic link" in capsys.readouterr().err
    assert victim.read_bytes() == b"precious\n"


def test_a_symlinked_marker_or_lock_is_refused(tmp_path, capsys):
    path = _write(tmp_path, SMALL)
    victim = tmp_path / "victim"
    victim.write_bytes(b"precious\n")
    for name in ("campaign.json", LOCK_FILE):
        out = tmp_path / f"out-{name}"
        out.mkdir()
        (out / name).symlink_to("../victim")
        assert main(["campaign", str(path), "--workers", "0", "--out", str(out)]) == 2
        assert "symbolic link" in capsys.readouterr().err
        assert victim.read_bytes() == b"precious\n"


def test_a_folder_another_run_holds_is_refused(tmp_path, capsys):
    path = _write(tmp_path, SMALL)
    out = tmp_path / "out"
    out.mkdir()
    with open(out / LOCK_FILE, "w") as held:
        fcntl.flock(held, fcntl.LOCK_EX)
        assert main(["campaign", str(path), "--workers", "0", "--out", str(out)]) == 2
        assert "another campaign run" in capsys.readouterr().err
        assert sorted(p.name for p in out.iterdir()) == [LOCK_FILE]
    # Released (the holder ended): the run goes ahead.
    assert main(["campaign", str(path), "--workers", "0", "--out", str(out)]) == 0


def test_two_campaigns_on_one_folder_run_each_trial_once(tmp_path, capsys):
    spec = FALSE_ALARM.replace("replicates = 2", "replicates = 12")
    path = _write(tmp_path, spec)
    out = tmp_path / "out"
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")])}
    command = [sys.executable, "-m", "cmr_kb", "campaign", str(path), "--workers", "0", "--out", str(out)]
    first = subprocess.Popen(command, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    try:
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline and not (out / "trials.jsonl").exists():
            time.sleep(0.05)
        assert first.poll() is None, "the first run ended before the second started"
        assert main(["campaign", str(path), "--workers", "0", "--out", str(out)]) == 2
        assert "another campaign run" in capsys.readouterr().err
    finally:
        first.wait(timeout=300)
    assert first.returncode == 0
    lines = (out / "trials.jsonl").read_text().splitlines()
    assert len(lines) == 24
