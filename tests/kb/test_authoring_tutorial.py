"""The authoring tutorial's commands, run in order as written, give what it shows.

docs/tutorials/authoring.md is what a newcomer types.  Every ``cmr-kb kb`` command of
its code blocks runs here in a fresh folder: a command marked ``# refused`` must exit 2
and leave the file byte-identical, every ``kb lint`` must end with the summary line the
tutorial prints (and exit 1 exactly when it shows errors), every other command exits 0.
The last lint is clean.
"""

import re
import shlex
from pathlib import Path

from cmr_kb.cli import main

TUTORIAL = Path(__file__).resolve().parents[2] / "docs" / "tutorials" / "authoring.md"
SUMMARY = re.compile(r"^(\d+) errors, (\d+) warnings$")


def tutorial_steps():
    """(argv, refused, the summary the tutorial prints after it or None), in order."""
    lines = [line[4:] for line in TUTORIAL.read_text(encoding="utf-8").splitlines() if line.startswith("    ")]
    steps = []
    for i, line in enumerate(lines):
        command = line.removeprefix("$ ")
        if not command.startswith("cmr-kb kb "):
            continue
        argv = shlex.split(command, comments=True)[1:]
        summary = None
        for later in lines[i + 1 :]:
            if later.removeprefix("$ ").startswith("cmr-kb "):
                break
            if SUMMARY.match(later):
                summary = later
                break
        steps.append((argv, "# refused" in command, summary))
    return steps


def test_the_tutorial_runs_as_written_and_ends_lint_clean(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    steps = tutorial_steps()
    assert len(steps) >= 10 and steps[0][0][:2] == ["kb", "new"]
    summaries = []
    for argv, refused, summary in steps:
        before = (tmp_path / "lab.toml").read_bytes() if (tmp_path / "lab.toml").exists() else None
        code = main(argv)
        out = capsys.readouterr().out.strip().splitlines()
        if refused:
            assert code == 2, argv
            assert (tmp_path / "lab.toml").read_bytes() == before, argv
        elif argv[:2] == ["kb", "lint"]:
            assert summary is not None and out[-1] == summary, (argv, out[-1:])
            assert code == (1 if int(SUMMARY.match(summary).group(1)) else 0), argv
            summaries.append(summary)
        else:
            assert code == 0, argv
    assert summaries[-1].startswith("0 errors")
