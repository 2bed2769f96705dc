"""The project's own rule tests (tests/rules/*.toml), run once under pytest, and their coverage.

The files run a single time, through the ``cmr-kb rules test`` command (which
also checks the command's report); each file's test and the coverage test read
that one report.
"""

import contextlib
import io
from pathlib import Path

import pytest

from cmr_kb.cli import main
from cmr_kb.rules import RULE_NAMES
from cmr_kb.rules.scripted import run_rule_test

HERE = Path(__file__).parent
FILES = sorted(HERE.glob("*.toml"))


@pytest.fixture(scope="module")
def project_run():
    """``cmr-kb rules test`` on every project rule file: (exit code, stdout lines)."""
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        code = main(["rules", "test", *map(str, FILES)])
    return code, out.getvalue().splitlines()


@pytest.mark.parametrize("path", FILES, ids=[p.stem for p in FILES])
def test_rule_file(project_run, path):
    _, lines = project_run
    (start,) = [i for i, line in enumerate(lines) if line.startswith((f"PASS {path}: ", f"FAIL {path}: "))]
    block = [lines[start]] + [line for line in lines[start + 1 :] if line.startswith("    ")][:40]
    assert lines[start].startswith(f"PASS {path}: "), "\n".join(block)


def test_every_rule_is_fired_by_some_rule_test(project_run):
    code, lines = project_run
    assert len(RULE_NAMES) >= 16
    assert lines[-2] == "rule coverage: 0 rule(s) fired by no test"
    assert code == 0 and lines[-1] == f"{len(FILES)} passed, 0 failed"


def test_golden_trace_is_diffed(tmp_path):
    import json

    test = tmp_path / "golden_case.toml"
    test.write_text('name = "golden"\n[[packets]]\nh = 0.5\n[expect]\ngolden = "trace.json"\n')
    first = run_rule_test(test)
    assert not first.passed and "does not exist" in first.failures[0]
    (tmp_path / "trace.json").write_text(
        json.dumps({"fired": first.fired, "decisions": first.decisions}, indent=1) + "\n"
    )
    assert run_rule_test(test).passed
    (tmp_path / "trace.json").write_text(
        json.dumps({"fired": ["count_beyond_tolerance"], "decisions": ["beyond_tolerance"]}, indent=1)
    )
    failed = run_rule_test(test)
    assert not failed.passed and '-  "beyond_tolerance"' in failed.failures[0] and '+  "healthy"' in failed.failures[0]
