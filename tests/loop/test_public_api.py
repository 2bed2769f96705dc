"""cmr_kb.loop's __all__ names exist, are unique, and every public function and class is documented."""

import importlib
import inspect

import pytest

MODULES = [
    "cmr_kb.loop",
    "cmr_kb.loop.scenario",
    "cmr_kb.loop.simulation",
    "cmr_kb.loop.methods",
    "cmr_kb.loop.runner",
    "cmr_kb.loop.study",
    "cmr_kb.loop.report",
    "cmr_kb.loop.faults",
    "cmr_kb.loop.guard",
    "cmr_kb.loop.fault_cases",
    "cmr_kb.loop.verdict",
]


@pytest.mark.parametrize("name", MODULES)
def test_all_is_true_and_documented(name):
    module = importlib.import_module(name)
    assert inspect.getdoc(module)
    assert len(module.__all__) == len(set(module.__all__))
    for item in module.__all__:
        assert hasattr(module, item), f"{name}.{item}"
        obj = getattr(module, item)
        if inspect.isfunction(obj) or inspect.isclass(obj):
            assert inspect.getdoc(obj), f"{name}.{item} has no docstring"


def test_the_scenario_accepts_exactly_the_methods_the_loop_runs():
    from cmr_kb.loop import ACCEPTED_METHODS, METHODS

    assert set(METHODS) == set(ACCEPTED_METHODS) == {"cmr", "est", "fixed"}
