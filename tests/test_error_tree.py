"""One exception tree: every error the library raises on purpose derives from CmrKbError
and from the matching built-in, and no public signature names a private class."""

import inspect
import pkgutil

import pytest

import cmr_kb
from cmr_kb import errors
from cmr_kb.identify import identify_model, regular_space
from cmr_kb.kb import DiscriminationNet
from cmr_kb.rules import RuleLoopError
from cmr_kb.rules.explain import why_not


def test_every_public_error_class_hangs_under_the_root():
    classes = [getattr(errors, n) for n in errors.__all__ if inspect.isclass(getattr(errors, n))]
    exceptions = [c for c in classes if issubclass(c, BaseException)]
    assert len(exceptions) == 12
    for cls in exceptions:
        assert issubclass(cls, errors.CmrKbError), cls
    assert issubclass(errors.InvalidArgumentError, ValueError)
    assert issubclass(errors.RuleLoopError, RuntimeError)
    # The rules package re-exports the one definition; it does not define its own.
    assert RuleLoopError is errors.RuleLoopError and RuleLoopError.__module__ == "cmr_kb.errors"


@pytest.mark.parametrize(
    "call, message",
    [
        (
            lambda: DiscriminationNet({"A": None, "B": None}, {"A": 0, "B": 1}),
            "a discrimination net needs exactly one root, got 2",
        ),
        (
            lambda: DiscriminationNet({"A": None, "B": "A"}, {"A": 1, "B": 1}),
            "frame B: level 1 is not below its parent's",
        ),
        (lambda: identify_model(None, None, search="depth-first"), "unknown search 'depth-first'"),
        (lambda: regular_space(branching=1, depth=2), "branching must be >= 2 and depth >= 1"),
        (lambda: why_not([], "no_such_rule"), "unknown rule 'no_such_rule'"),
    ],
)
def test_former_plain_value_errors_are_project_errors(call, message):
    with pytest.raises(errors.InvalidArgumentError, match=message) as caught:
        call()
    assert isinstance(caught.value, ValueError) and isinstance(caught.value, errors.CmrKbError)


def _public_callables():
    for info in pkgutil.walk_packages(cmr_kb.__path__, "cmr_kb."):
        if info.name.endswith("__main__") or info.name == "cmr_kb.cli" or info.name.startswith("cmr_kb.cli."):
            continue
        module = __import__(info.name, fromlist=["_"])
        for name in getattr(module, "__all__", []):
            obj = getattr(module, name)
            if inspect.isfunction(obj):
                yield f"{info.name}.{name}", obj
            elif inspect.isclass(obj):
                for attr, member in vars(obj).items():
                    if inspect.isfunction(member) and (not attr.startswith("_") or attr == "__init__"):
                        yield f"{info.name}.{name}.{attr}", member


def test_no_public_signature_names_a_private_error_class():
    checked = 0
    for where, func in _public_callables():
        annotations = " ".join(str(a) for a in getattr(func, "__annotations__", {}).values())
        assert "_LocatedError" not in annotations, where
        checked += 1
    assert checked > 100
