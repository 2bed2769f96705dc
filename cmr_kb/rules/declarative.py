"""Declarative rules: the ``[[rules]]`` tables of a knowledge file compiled into experta rules.

Each table (validated by :mod:`cmr_kb.kb.rulespec`) becomes one rule of a
subclass of :class:`~cmr_kb.rules.engine.MonitorRules`, beside the built-in
rules, so the monitor, ``rules list``, ``rules test`` and why-not treat it as
any other rule.  A rule's patterns bind every field its conditions read
(``Changes.right`` becomes ``Changes(right=MATCH.changes_right)``); each
condition becomes one named TEST, so why-not names the condition that fails,
as written in the file, with the values it was given.

The actions (the monitor's vocabulary):

``alarm``
    A decision of kind ``alarm`` with the rule's message and the values it read.
    It fires once per combination of facts: again when a fact it reads is
    replaced while the conditions still hold (``Changes`` is replaced only when
    a count changes; ``Tracker`` on every packet).
``request_identification``
    As the persistence rule: ``Request(kind="identify")`` and the tracker marked
    identifying; not while an identification is under way.
``request_probe``
    ``Request(kind="probe")``, unless one is requested.
``hold_swap``
    A ``Hold`` fact while the conditions hold (a companion rule ``release_<name>``
    retracts it when they stop holding); meanwhile a ready design waits as
    pending and the dwell-time swap waits.  A swap forced by instability is not held.
"""

from __future__ import annotations

import ast
import operator
import weakref
from typing import Any, Callable, Mapping

from cmr_kb.errors import KnowledgeFileError, Problem
from cmr_kb.kb import KnowledgeBase, RuleSpec
from cmr_kb.kb.rulespec import Condition
from cmr_kb.rules.engine import MonitorRules, rule_names
from cmr_kb.rules.experta_adapter import AS, MATCH, NOT, TEST, KnowledgeEngine, Rule
from cmr_kb.rules.facts import FACT_TYPES, Hold, Request

__all__ = ["engine_class_for", "compile_rules", "variable_name", "declared_rules", "rule_table"]

_COMPARE: dict[type, Callable[[Any, Any], bool]] = {
    ast.Lt: operator.lt,
    ast.LtE: operator.le,
    ast.Gt: operator.gt,
    ast.GtE: operator.ge,
    ast.Eq: operator.eq,
    ast.NotEq: operator.ne,
    ast.In: lambda a, b: a in b,
    ast.NotIn: lambda a, b: a not in b,
}
_ARITH: dict[type, Callable[[Any, Any], Any]] = {
    ast.Add: operator.add,
    ast.Sub: operator.sub,
    ast.Mult: operator.mul,
    ast.Div: operator.truediv,
}


def variable_name(fact: str, field: str) -> str:
    """The rule variable bound to ``Fact.field``: ``changes_right`` for ``Changes.right``."""
    return f"{fact.lower()}_{field}"


def _value(node: ast.AST, values: Mapping[str, Any]) -> Any:
    """Evaluate a checked condition term (the loader allowed only these node kinds)."""
    if isinstance(node, ast.Constant):
        return node.value
    if isinstance(node, ast.Name):
        return node.id in ("true", "True")
    if isinstance(node, ast.Attribute):
        return values[variable_name(node.value.id, node.attr)]  # type: ignore[attr-defined]
    if isinstance(node, ast.UnaryOp):
        operand = _value(node.operand, values)
        return -operand if isinstance(node.op, ast.USub) else operand
    if isinstance(node, ast.BinOp):
        left, right = _value(node.left, values), _value(node.right, values)
        if isinstance(node.op, ast.Div) and right == 0:
            return float("nan")  # no comparison with NaN holds
        return _ARITH[type(node.op)](left, right)
    if isinstance(node, ast.Call):
        return abs(_value(node.args[0], values))
    if isinstance(node, (ast.List, ast.Tuple)):
        return [_value(e, values) for e in node.elts]
    raise KnowledgeFileError(f"condition term {ast.unparse(node)!r} cannot be evaluated")


def _holds(condition: Condition, values: Mapping[str, Any]) -> bool:
    node = condition.tree.body
    assert isinstance(node, ast.Compare)
    operands = [node.left, *node.comparators]
    try:
        return all(
            _COMPARE[type(op)](_value(a, values), _value(b, values))
            for op, a, b in zip(node.ops, operands, operands[1:])
        )
    except TypeError:
        return False  # a missing value (None) in a comparison: the condition does not hold
    except ArithmeticError:
        # A term with no number as its value (a product beyond the largest double, an
        # integer too large to be one): no comparison with it holds, as with NaN.
        return False


def _condition_test(spec: RuleSpec, number: int, condition: Condition, negate: bool = False) -> Callable[..., bool]:
    """A named test function for one condition, with the signature experta's TEST reads."""
    import inspect

    names = [variable_name(f, field) for f, field in condition.fields]

    def test(**values: Any) -> bool:
        return _holds(condition, values) != negate

    name = f"{spec.name}_when_{number}"
    test.__name__ = test.__qualname__ = name
    test.__doc__ = f"Condition {number} of rule {spec.name} ({spec.file}:{condition.line})."
    test.__signature__ = inspect.Signature(  # type: ignore[attr-defined]
        [inspect.Parameter(n, inspect.Parameter.KEYWORD_ONLY) for n in names]
    )
    # why-not says the condition as written in the file, and its fields by their fact names.
    test.condition = condition.text  # type: ignore[attr-defined]
    test.fields = {variable_name(f, field): f"{f}.{field}" for f, field in condition.fields}  # type: ignore[attr-defined]
    return test


def _all_hold_test(spec: RuleSpec) -> Callable[..., bool]:
    """The release test of a hold: not every condition holds."""
    import inspect

    names = list(dict.fromkeys(variable_name(f, field) for c in spec.conditions for f, field in c.fields))

    def test(**values: Any) -> bool:
        return not all(_holds(c, values) for c in spec.conditions)

    test.__name__ = test.__qualname__ = f"release_{spec.name}_when"
    test.__doc__ = f"Not every condition of rule {spec.name} holds any more."
    test.__signature__ = inspect.Signature(  # type: ignore[attr-defined]
        [inspect.Parameter(n, inspect.Parameter.KEYWORD_ONLY) for n in names]
    )
    test.condition = "not (" + " and ".join(c.text for c in spec.conditions) + ")"  # type: ignore[attr-defined]
    return test


def _patterns(spec: RuleSpec) -> list[Any]:
    """One pattern per fact the conditions read, binding every field they read."""
    by_fact: dict[str, dict[str, Any]] = {}
    for condition in spec.conditions:
        for fact, field in condition.fields:
            by_fact.setdefault(fact, {})[field] = getattr(MATCH, variable_name(fact, field))
    return [FACT_TYPES[fact](**fields) for fact, fields in by_fact.items()]


def _bound(values: Mapping[str, Any], spec: RuleSpec) -> dict[str, Any]:
    """The values the rule read, by their ``Fact.field`` names."""
    out = {}
    for condition in spec.conditions:
        for fact, field in condition.fields:
            out[f"{fact}.{field}"] = values.get(variable_name(fact, field))
    return out


def _action(spec: RuleSpec) -> Callable[..., None]:
    if spec.action == "alarm":

        def act(self: MonitorRules, **values: Any) -> None:
            self.decide("alarm", message=spec.message, alarm=True, values=_bound(values, spec))
    elif spec.action == "request_identification":

        def act(self: MonitorRules, **values: Any) -> None:
            self.modify(values["tracker_fact"], identifying=True)
            self.declare(Request(kind="identify", source=spec.name))
            self.decide("request_identification", values=_bound(values, spec))
    elif spec.action == "request_probe":

        def act(self: MonitorRules, **values: Any) -> None:
            self.declare(Request(kind="probe", source=spec.name))
            self.decide("request_probe", values=_bound(values, spec))
    else:  # hold_swap

        def act(self: MonitorRules, **values: Any) -> None:
            self.declare(Hold(rule=spec.name))
            self.decide("hold_swap_on", values=_bound(values, spec))

    act.__name__ = act.__qualname__ = spec.name
    act.__doc__ = spec.because
    return act


def compile_rules(specs: tuple[RuleSpec, ...] | list[RuleSpec]) -> dict[str, Any]:
    """The experta rules of ``specs``: rule name -> Rule (a hold_swap rule brings its release rule).

    Raises
    ------
    KnowledgeFileError
        A rule whose name is a built-in rule or an attribute of the engine, at its line.
    """
    problems = []
    rules: dict[str, Any] = {}
    for spec in specs:
        for name in (spec.name, f"release_{spec.name}") if spec.action == "hold_swap" else (spec.name,):
            if hasattr(MonitorRules, name) or hasattr(KnowledgeEngine, name):
                problems.append(
                    Problem(
                        f"[[rules]] '{spec.name}': the name '{name}' is taken by a built-in rule "
                        f"or the engine itself; choose another",
                        spec.file,
                        spec.line,
                    )
                )
    if problems:
        raise KnowledgeFileError(problems)
    for spec in specs:
        patterns: list[Any] = _patterns(spec)
        patterns += [TEST(_condition_test(spec, i + 1, c)) for i, c in enumerate(spec.conditions)]
        if spec.action == "request_identification":
            # `Tracker` may already be read by a condition: bind the fact itself as well.
            patterns.append(AS.tracker_fact << FACT_TYPES["Tracker"](identifying=False))
        elif spec.action == "request_probe":
            patterns.append(NOT(Request(kind="probe")))
        elif spec.action == "hold_swap":
            patterns.append(NOT(Hold(rule=spec.name)))
        rules[spec.name] = Rule(*patterns, salience=spec.salience)(_action(spec))
        if spec.action == "hold_swap":
            rules[f"release_{spec.name}"] = _release_rule(spec)
    return rules


def _release_rule(spec: RuleSpec) -> Any:
    name = spec.name

    def release(self: MonitorRules, **values: Any) -> None:
        self.retract(values["hold_fact"])
        self.decide("hold_swap_off", values=_bound(values, spec))

    release.__name__ = release.__qualname__ = f"release_{name}"
    release.__doc__ = f"The conditions of rule {name} no longer hold: its hold on controller swaps is released."
    return Rule(AS.hold_fact << Hold(rule=name), *_patterns(spec), TEST(_all_hold_test(spec)), salience=spec.salience)(
        release
    )


#: Compiled engine classes per loaded knowledge base (a study builds many monitors on one kb;
#: experta keeps every test function it has seen, so each class is compiled once).
_COMPILED: dict[int, type[MonitorRules]] = {}


def engine_class_for(kb: KnowledgeBase) -> type[MonitorRules]:
    """The monitor's rule engine for ``kb``: the built-in rules and the file's ``[[rules]]``."""
    if not kb.rules:
        return MonitorRules
    cached = _COMPILED.get(id(kb))
    if cached is not None and getattr(cached, "DECLARATIVE", None) == tuple(kb.rules):
        return cached
    rules = compile_rules(kb.rules)
    name = f"MonitorRules_{kb.header.name}".replace("-", "_")
    engine = type(
        name, (MonitorRules,), {**rules, "DECLARATIVE": tuple(kb.rules), "__module__": MonitorRules.__module__}
    )
    _COMPILED[id(kb)] = engine
    weakref.finalize(kb, _COMPILED.pop, id(kb), None)
    return engine


def declared_rules(engine_class: type) -> dict[str, RuleSpec]:
    """Rule name -> its RuleSpec for the declarative rules of an engine class (release rules included)."""
    out: dict[str, RuleSpec] = {}
    for spec in getattr(engine_class, "DECLARATIVE", ()):
        out[spec.name] = spec
        if spec.action == "hold_swap":
            out[f"release_{spec.name}"] = spec
    return out


def rule_table(engine_class: type = MonitorRules) -> list[dict[str, Any]]:
    """Every rule of ``engine_class`` as ``{rule, salience, because, source}``; ``source`` is
    "built-in" or the ``file:line`` of the ``[[rules]]`` table (``cmr-kb rules list``)."""
    declared = declared_rules(engine_class)
    rows = []
    for name in rule_names(engine_class):
        rule = getattr(engine_class, name)
        spec = declared.get(name)
        rows.append(
            {
                "rule": name,
                "salience": rule.salience,
                "because": " ".join((rule.__doc__ or "").split()),
                "source": "built-in" if spec is None else f"{spec.file}:{spec.line}",
            }
        )
    return rows
