"""Scripted rule tests: GIVEN facts or a packet sequence, EXPECT decisions.

A rule test is a TOML file::

    name = "a persistent change triggers identification"
    mode = "rules"              # "rules": packets carry h, only the rules run;
                                # "monitor": packets come from a frame's response,
                                # and identification and design really run
    knowledge = "default"       # or a path relative to this file
    model = "ClFree"            # the model the controller in use was designed for

    [settings]                  # overrides of the knowledge file's [monitoring]
    persistence = 3
    outside_model_space = "best"

    [[facts]]                   # facts declared before the packets (rules mode)
    type = "Tracker"            # Settings, Tracker, Controller, Identification, Design, Pending, Request,
                                # Changes, Hold
    suspect = 2

    [[packets]]                 # rules mode: h (and optionally status, reason, t)
    h = 3.0
    [[packets]]                 # monitor mode: frame, noise, seed, count, t_step
    frame = "ClMass"
    count = 5

    [expect]
    decisions = ["beyond_tolerance", "request_identification"]   # the decisions, in order
    fired = ["count_beyond_tolerance", "request_identification"] # optional: rules fired, in order
    not_fired = ["healthy"]                                       # optional
    identifications = 1                                           # optional (monitor mode)
    swaps = 1                   # optional: new gains for another form
    retunes = 0                 # optional: new gains for the form in use at new parameters
    controller = "ClMass"
    golden = "trace.json"       # optional: a golden trace of fired rules and decisions to diff

A test passes when every expectation holds.  The runner reports a diff for
each failure and which rules no test fired (rule coverage).
"""

from __future__ import annotations

import difflib
import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, ValidationError

from cmr_kb.errors import InputFormatError, Problem
from cmr_kb.inputs import parse_toml, read_input_text, validate_file_model
from cmr_kb.kb import KnowledgeBase, default_knowledge_path, load_knowledge
from cmr_kb.kb.rulespec import FACT_FIELDS
from cmr_kb.rules.declarative import engine_class_for
from cmr_kb.rules.engine import DEFAULT_STEP_LIMIT, RULE_NAMES, rule_names
from cmr_kb.rules.facts import FACT_TYPES, Controller, Drift, Packet, Tracker, initial_fields, settings_fact
from cmr_kb.rules.monitor import Monitor
from cmr_kb.structures import modal_response, spec_for_frame
from cmr_kb.toml_lines import TomlLineIndex

__all__ = ["RuleTest", "RuleTestResult", "load_rule_test", "run_rule_test", "run_rule_tests", "coverage"]


class _Closed(BaseModel):
    model_config = ConfigDict(extra="forbid")


class _Expect(_Closed):
    decisions: list[str] | None = None
    fired: list[str] | None = None
    not_fired: list[str] = Field(default_factory=list)
    identifications: int | None = None
    swaps: int | None = None
    retunes: int | None = None
    controller: str | None = None
    golden: str | None = None


class _Packet(_Closed):
    h: float | None = None
    frequency_residual: float | None = None
    status: Literal["ok", "bad"] = "ok"
    reason: str = ""
    t: float | None = None
    frame: str | None = None
    noise: float = Field(default=0.1, ge=0, lt=1)
    seed: int = 0
    count: int = Field(default=1, ge=1, le=100000)
    t_step: float = Field(default=1.0, gt=0)


class RuleTest(_Closed):
    """A parsed rule-test file (see the module docstring for the format)."""

    name: str
    mode: Literal["rules", "monitor"] = "rules"
    knowledge: str = "default"
    model: str = "ClFree"
    step_limit: int = Field(default=DEFAULT_STEP_LIMIT, ge=1)
    settings: dict[str, float | str] = Field(default_factory=dict)
    design: dict[str, Any] = Field(default_factory=dict)
    facts: list[dict[str, Any]] = Field(default_factory=list)
    packets: list[_Packet] = Field(default_factory=list)
    expect: _Expect


@dataclass
class RuleTestResult:
    """Outcome of one rule test."""

    name: str
    path: str
    passed: bool
    failures: list[str] = field(default_factory=list)
    fired: list[str] = field(default_factory=list)
    decisions: list[str] = field(default_factory=list)
    #: Every rule of the engine the test ran (the built-in ones and its knowledge file's [[rules]]).
    rules: tuple[str, ...] = RULE_NAMES


#: Fact fields the rules use as numbers, and as flags (Changes counts are numbers too).
_NUMBER_FIELDS = {
    f for fact, fields in FACT_FIELDS.items() if fact != "Changes" for f, kind in fields.items() if kind == "number"
}
_FLAG_FIELDS = {f for fields in FACT_FIELDS.values() for f, kind in fields.items() if kind == "flag"} | {"warning"}


def load_rule_test(path: str | Path) -> RuleTest:
    """Read and validate a rule-test file; errors name the file and line."""
    test, problems, _ = _read_rule_test(Path(path))
    if problems:
        raise InputFormatError(problems)
    return test


def _read_rule_test(path: Path) -> tuple[RuleTest, list[Problem], TomlLineIndex]:
    """The rule test and every problem found in it (not only the first), with its line index."""
    data, lines = parse_toml(read_input_text(path, "rule test", InputFormatError), path, InputFormatError)
    test = validate_file_model(RuleTest, data, path, lines, InputFormatError)
    problems: list[Problem] = []  # every problem of the file, not only the first

    def problem(message: str, at: tuple[Any, ...]) -> None:
        problems.append(Problem(message, path, lines.line_of(at)))

    for i, fact in enumerate(test.facts):
        if not isinstance(fact.get("type"), str) or fact["type"] not in FACT_TYPES:
            problem(f"facts[{i}]: type must be one of {', '.join(FACT_TYPES)}", ("facts",))
        for key, value in fact.items():
            # The rules compare these fields as numbers and flags; a string there would
            # reach a rule's test as a TypeError.
            number = isinstance(value, (int, float)) and not isinstance(value, bool)
            if fact.get("type") == "Changes" and key != "type" and not number:
                problem(f"facts[{i}].{key} must be a number, not {value!r}", ("facts",))
                continue
            if (key in _NUMBER_FIELDS and not number) or (key in _FLAG_FIELDS and not isinstance(value, bool)):
                kind = "a number" if key in _NUMBER_FIELDS else "true or false"
                problem(f"facts[{i}].{key} must be {kind}, not {value!r}", ("facts",))
    for i, p in enumerate(test.packets):
        if test.mode == "rules" and p.h is None and p.status == "ok":
            problem(f"packets[{i}]: a rules-mode packet needs h", ("packets",))
        if test.mode == "monitor" and p.frame is None and p.status == "ok":
            problem(f"packets[{i}]: a monitor-mode packet needs frame", ("packets",))
    return test, problems, lines


def _knowledge(test: RuleTest, path: Path) -> KnowledgeBase:
    source = default_knowledge_path() if test.knowledge == "default" else (path.parent / test.knowledge)
    kb = load_knowledge(source)
    if test.settings:
        try:
            merged = kb.monitoring.model_validate({**kb.monitoring.model_dump(), **test.settings})
        except ValidationError as exc:
            raise InputFormatError(f"settings: {exc.errors()[0]['msg']}", path) from None
        kb.monitoring = merged
    return kb


def _run_rules(test: RuleTest, kb: KnowledgeBase) -> tuple[list[str], list[str], dict[str, Any]]:
    engine = engine_class_for(kb)()
    engine.reset()
    given = {f["type"] for f in test.facts}
    if "Settings" not in given:
        engine.declare(settings_fact(kb.monitoring))
    slots = [s for group in kb.header.characteristic_groups for s in group]
    defaults = initial_fields(test.model, slots)
    for fact in test.facts:
        kind = fact["type"]
        values = {k: v for k, v in fact.items() if k != "type"}
        engine.declare(FACT_TYPES[kind](**{**defaults.get(kind, {}), **values}))
    if "Tracker" not in given:
        engine.declare(Tracker(**defaults["Tracker"]))
    if "Controller" not in given:
        engine.declare(Controller(**defaults["Controller"]))
    if "Changes" not in given:
        engine.declare(FACT_TYPES["Changes"](**defaults["Changes"]))
    engine.run(test.step_limit)
    for i, p in enumerate(test.packets):
        t = float(i) if p.t is None else p.t
        engine.declare(Packet(seq=i, t=t, h=p.h if p.h is not None else float("nan"), status=p.status, reason=p.reason))
        if p.frequency_residual is not None:
            engine.declare(Drift(residual=p.frequency_residual, h=p.h if p.h is not None else float("nan"), t=t))
        engine.run(test.step_limit)
    return [f.rule for f in engine.fired], [d.kind for d in engine.decisions], {}


def _run_monitor(test: RuleTest, kb: KnowledgeBase) -> tuple[list[str], list[str], dict[str, Any]]:
    from cmr_kb.modal import ModalPacket

    monitor = Monitor(kb, test.model, design_options=test.design, step_limit=test.step_limit)
    fired, decisions = [], []
    t = 0.0
    for p in test.packets:
        rng = np.random.default_rng(p.seed)
        for _ in range(p.count):
            if p.frame is None:
                packet: Any = {"frequencies_hz": [float("nan")]}
            else:
                spec = spec_for_frame(kb, p.frame)
                r = modal_response(spec, kb.header.modes)
                packet = ModalPacket.from_response(r.omega, r.shapes, spec.sensors_x).with_noise(p.noise, rng)
            out = monitor.process(packet, t)
            fired += monitor.last_fired
            decisions += [d.kind for d in out]
            t += p.t_step
    summary = {
        "identifications": monitor.identifications,
        "swaps": monitor.swaps,
        "retunes": monitor.retunes,
        "controller": monitor.controller.model,
    }
    return fired, decisions, summary


def run_rule_test(path: str | Path) -> RuleTestResult:
    """Run one rule-test file."""
    path = Path(path)
    test, problems, lines = _read_rule_test(path)
    kb = _knowledge(test, path)
    if test.model not in kb.frames:
        problems.insert(0, Problem(f"model: unknown frame '{test.model}'", path, lines.line_of(("model",))))
    # The rules a test may name: the built-in ones and its knowledge file's [[rules]].
    names = rule_names(engine_class_for(kb))
    for name in (test.expect.fired or []) + test.expect.not_fired:
        if name not in names:
            problems.insert(
                0,
                Problem(f"expect: unknown rule '{name}' (rules: {', '.join(names)})", path, lines.line_of(("expect",))),
            )
    if problems:
        raise InputFormatError(problems)
    run = _run_monitor if test.mode == "monitor" else _run_rules
    fired, decisions, summary = run(test, kb)
    failures: list[str] = []
    e = test.expect

    def compare(label: str, expected: list[str], actual: list[str]) -> None:
        if expected != actual:
            diff = difflib.unified_diff(expected, actual, f"expected {label}", f"actual {label}", lineterm="")
            failures.append("\n".join(diff))

    if e.decisions is not None:
        compare("decisions", e.decisions, decisions)
    if e.fired is not None:
        compare("fired rules", e.fired, fired)
    for name in e.not_fired:
        if name in fired:
            failures.append(f"rule {name} fired but should not have")
    for key in ("identifications", "swaps", "retunes", "controller"):
        want = getattr(e, key)
        if want is not None and summary.get(key) != want:
            failures.append(f"{key}: expected {want!r}, got {summary.get(key)!r}")
    if e.golden is not None:
        golden = path.parent / e.golden
        actual = json.dumps({"fired": fired, "decisions": decisions}, indent=1).splitlines()
        if not golden.exists() and not golden.is_symlink():
            failures.append(f"golden trace {golden} does not exist (write it from the actual trace to start)")
        else:
            # Not UTF-8, a directory, unreadable: an input error naming the golden file.
            text = read_input_text(golden, "golden trace", InputFormatError)
            compare("trace", text.splitlines(), actual)
    return RuleTestResult(test.name, str(path), not failures, failures, fired, decisions, names)


def run_rule_tests(paths: list[str | Path]) -> list[RuleTestResult]:
    """Run several rule-test files, in order."""
    return [run_rule_test(p) for p in paths]


def coverage(results: list[RuleTestResult]) -> list[str]:
    """The rules that no test fired: the built-in ones, and the declarative rules of the
    knowledge files the tests ran."""
    fired = {r for res in results for r in res.fired}
    every = dict.fromkeys(RULE_NAMES)
    for res in results:
        every.update(dict.fromkeys(res.rules))
    return [name for name in every if name not in fired]
