"""The project's own rule tests (tests/rules/*.toml), run under pytest, and their coverage."""

from pathlib import Path

import pytest

from cmr_kb.rules import RULE_NAMES
from cmr_kb.rules.scripted import coverage, run_rule_test, run_rule_tests

HERE = Path(__file__).parent
FILES = sorted(HERE.glob("*.toml"))


@pytest.mark.parametrize("path", FILES, ids=[p.stem for p in FILES])
def test_rule_file(path):
    result = run_rule_test(path)
    assert result.passed, "\n".join(result.failures)


def test_every_rule_is_fired_by_some_rule_test():
    assert FILES and coverage(run_rule_tests(FILES)) == []
    assert len(RULE_NAMES) >= 16


def test_golden_trace_is_diffed(tmp_path):
    import json

    test = tmp_path / "golden_case.toml"
    test.write_text('name = "golden"\n[[packets]]\nh = 0.5\n[expect]\ngolden = "trace.json"\n')
    first = run_rule_test(test)
    assert not first.passed and "does not exist" in first.failures[0]
    (tmp_path / "trace.json").write_text(json.dumps({"fired": first.fired, "decisions": first.decisions}, indent=1)
                                         + "\n")
    assert run_rule_test(test).passed
    (tmp_path / "trace.json").write_text(json.dumps({"fired": ["count_beyond_tolerance"],
                                                     "decisions": ["beyond_tolerance"]}, indent=1))
    failed = run_rule_test(test)
    assert not failed.passed and '-  "beyond_tolerance"' in failed.failures[0] and '+  "healthy"' in failed.failures[0]
