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
