"""Why did a rule not fire?  The failed conditions of one rule, said in words.

experta's MATCH watcher logs every check the matcher makes and whether it
passed.  To answer for one rule, its conditions are replayed alone: a probe
engine holding just that rule receives copies of the facts while a handler
collects the checks that failed.  Each failed check is then said from the
rule's own text: a named test by its docstring and the expression it
returns (``h > tolerance is false with h=0.01, tolerance=0.05``), a field
test by the value it needs (``Tracker.suspect is 0; the rule needs suspect >
0``), a missing fact by what that fact stands for.

A packet is consumed by the rule that handles it, so after a packet has been
processed no packet is left in working memory.  :func:`explain_packet`
therefore judges the rules that match a packet on the working memory as the
packet arrived, and the other rules on the memory the packet left behind.
Both are :func:`memory_snapshot` records: the TUI keeps them in memory and
``cmr-kb monitor --log`` writes them as ``memory`` events, which
``cmr-kb rules why-not`` reads back.
"""

from __future__ import annotations

import ast
import inspect
import logging
import re
import sys
import textwrap
import warnings
from dataclasses import dataclass
from typing import Any, Iterable, Mapping, Sequence

from cmr_kb.errors import CmrKbError, InvalidArgumentError
from cmr_kb.rules.engine import MonitorRules, rule_names
from cmr_kb.rules.experta_adapter import MATCH_WATCHER, NOT, TEST, Fact, InitialFact, KnowledgeEngine, L, P
from cmr_kb.rules.facts import FACT_TYPES, Packet

__all__ = [
    "UnknownRuleError",
    "why_not",
    "memory_snapshot",
    "facts_from_snapshot",
    "explain_packet",
    "explain_logged_packet",
    "PacketExplanation",
    "MEMORY_EVENT",
    "packet_rules",
    "SeveralRunsWarning",
]

#: Event type of a working-memory record in an event log.
MEMORY_EVENT = "memory"


class UnknownRuleError(InvalidArgumentError):
    """A rule name that the rules do not have."""


_TEST = re.compile(r"TEST <function (\w+)[^>]*>\((\{.*\})\) == False")
_FIELD = re.compile(r"what='(\w+)', how=(.*), fact=<f-(\d+)> = False")


class _Collect(logging.Handler):
    def __init__(self) -> None:
        super().__init__(logging.DEBUG)
        self.messages: list[str] = []

    def emit(self, record: logging.LogRecord) -> None:
        self.messages.append(record.getMessage())


def _patterns(element: Any) -> Iterable[Any]:
    if isinstance(element, Fact):
        yield element
    elif isinstance(element, (tuple, list)) and not isinstance(element, NOT):
        for item in element:
            yield from _patterns(item)


def _first_sentence(doc: str | None) -> str:
    text = " ".join((doc or "").split())
    return re.split(r"\. |: ", text)[0].rstrip(".")


def _source_tree(func: Any) -> tuple[ast.AST, int] | None:
    """The parsed source lines holding ``func`` and the file line of their first line."""
    try:
        lines, start = inspect.getsourcelines(func)
    except (OSError, TypeError):
        return None
    text = "".join(lines)
    for candidate in (text, "(\n" + text.strip().lstrip("@") + "\n)"):
        try:
            return ast.parse(textwrap.dedent(candidate)), start
        except SyntaxError:
            continue
    return None


class _Rename(ast.NodeTransformer):
    def __init__(self, old: str, new: str) -> None:
        self.old, self.new = old, new

    def visit_Name(self, node: ast.Name) -> ast.Name:
        return ast.Name(self.new, node.ctx) if node.id == self.old else node


def _predicate_text(func: Any, field: str) -> str:
    """``suspect > 0`` for ``P(lambda k: k > 0)`` on field ``suspect``: the test as written in the rule."""
    if func.__name__ != "<lambda>":
        return _first_sentence(func.__doc__) or f"{func.__name__}({field})"
    tree = _module_tree(func)
    code = func.__code__
    args = list(code.co_varnames[: code.co_argcount])
    if tree is not None and len(args) == 1:
        for node in ast.walk(tree):
            if (
                isinstance(node, ast.Lambda)
                and node.lineno == code.co_firstlineno
                and [a.arg for a in node.args.args] == args
            ):
                return ast.unparse(_Rename(args[0], field).visit(node.body))
    return f"a test on {field}"


def _module_tree(func: Any) -> ast.AST | None:
    """The parsed source file of ``func`` (a lambda's own source lines are rarely a whole statement)."""
    module = inspect.getmodule(func)
    if module is None:
        return None
    try:
        return ast.parse(inspect.getsource(module))
    except (OSError, TypeError, SyntaxError):
        return None


def _test_expression(func: Any) -> str | None:
    """The expression a named test returns, as written (``h > tolerance``); a declarative
    rule's condition as the knowledge file writes it."""
    if isinstance(getattr(func, "condition", None), str):
        return func.condition
    parsed = _source_tree(func)
    if parsed is None:
        return None
    for node in ast.walk(parsed[0]):
        if isinstance(node, ast.Return) and node.value is not None:
            return ast.unparse(node.value)
    return None


def _field_need(constraint: Any, field: str) -> str:
    """What a pattern's field constraint needs, in the rule's own terms."""
    if isinstance(constraint, P):
        return _predicate_text(constraint[0], field)
    if isinstance(constraint, L):
        return f"{field} == {constraint[0]!r}"
    if isinstance(constraint, (str, int, float, bool)):
        return f"{field} == {constraint!r}"
    text = re.sub(r" at 0x[0-9a-f]+", "", str(constraint))
    return f"{field} to match {text}"


def _constraint(rule_obj: Any, fact_type: str, field: str) -> Any:
    for pattern in _patterns(rule_obj):
        if type(pattern).__name__ == fact_type and field in pattern:
            return pattern[field]
    return None


def _test_function(rule_obj: Any, name: str, engine_class: type) -> Any:
    for element in rule_obj:
        if isinstance(element, TEST) and getattr(element[0], "__name__", None) == name:
            return element[0]
    return getattr(sys.modules.get(engine_class.__module__), name, None)


def _say_test(func: Any, name: str, args: Mapping[str, Any]) -> str:
    # A declarative condition's variables are said by the fields they stand for (Changes.right=2).
    names = getattr(func, "fields", None) or {}
    values = ", ".join(f"{names.get(k, k)}={_fmt(v)}" for k, v in args.items())
    expression = _test_expression(func) if func is not None else None
    doc = _first_sentence(func.__doc__) if func is not None else ""
    check = f"{expression} is false with {values}" if expression else f"{name}({values}) is false"
    return f"{doc}: not met, {check}" if doc else f"not met: {check}"


def _fmt(value: Any) -> str:
    if isinstance(value, float):
        return f"{value:.6g}"
    return repr(value)


def why_not(facts: Iterable[Any], rule: str, engine_class: type = MonitorRules) -> list[str]:
    """Reasons ``rule`` does not fire on ``facts``, in words; empty when it would fire.

    Parameters
    ----------
    facts : iterable of experta facts
        The working memory to test against (e.g. ``engine.facts.values()``).
    rule : str
        A rule name of ``engine_class``.

    Returns
    -------
    list of str
        One sentence per unmet condition: a named test with its docstring,
        the expression it returns and the values it was given; a field test
        with the value found and the one the rule needs; a fact the rule
        needs that working memory lacks, with what that fact stands for.
    """
    _known(rule, engine_class)
    rule_obj = getattr(engine_class, rule)
    probe_class = type("WhyNot", (KnowledgeEngine,), {rule: rule_obj})
    facts = [f for f in facts if not isinstance(f, InitialFact)]
    reasons = []
    present = {type(f) for f in facts}
    for pattern in _patterns(rule_obj):
        if type(pattern) is not Fact and type(pattern) not in present:
            meaning = _first_sentence(type(pattern).__doc__)
            reasons.append(f"no {type(pattern).__name__} fact in working memory ({meaning[:1].lower() + meaning[1:]})")
    handler = _Collect()
    watcher = MATCH_WATCHER
    old_level, old_propagate = watcher.level, watcher.propagate
    watcher.addHandler(handler)
    watcher.setLevel(logging.DEBUG)
    watcher.propagate = False
    try:
        probe = probe_class()
        probe.reset()
        by_id = {}
        for f in facts:
            copy = type(f)(**{k: v for k, v in f.as_dict().items() if not str(k).startswith("__")})
            declared = probe.declare(copy)
            by_id[str(declared["__factid__"])] = declared
        added, removed = probe.get_activations()
        probe.strategy.update_agenda(probe.agenda, added, removed)
        fires = any(a.rule.__name__ == rule for a in probe.agenda.activations)
    finally:
        watcher.removeHandler(handler)
        watcher.setLevel(old_level)
        watcher.propagate = old_propagate
    if fires:
        return []
    for message in handler.messages:
        m = _TEST.search(message)
        if m:
            name = m.group(1)
            reasons.append(_say_test(_test_function(rule_obj, name, engine_class), name, ast.literal_eval(m.group(2))))
            continue
        m = _FIELD.search(message)
        if m:
            fact = by_id.get(m.group(3))
            name = type(fact).__name__ if fact is not None else "fact"
            field = m.group(1)
            value = _fmt(fact[field]) if fact is not None and field in fact else "missing"
            need = _field_need(_constraint(rule_obj, name, field), field)
            reasons.append(f"{name}.{field} is {value}; the rule needs {need}")
    reasons += _declarative_conditions(rule_obj, facts)
    if not reasons:
        reasons.append(
            "its conditions hold one by one but not together (a shared variable or a NOT(...) condition fails)"
        )
    return list(dict.fromkeys(reasons))


def _declarative_conditions(rule_obj: Any, facts: Sequence[Any]) -> list[str]:
    """Every failed condition of a declarative rule, each judged on its own (the matcher stops
    at the first failed test of a rule, and a file's rule often has several)."""
    reasons = []
    for element in rule_obj:
        func = element[0] if isinstance(element, TEST) else None
        fields = getattr(func, "fields", None)
        if func is None or not isinstance(fields, dict):
            continue
        values = {}
        for variable, name in fields.items():
            kind, field = name.split(".", 1)
            fact = next((f for f in facts if type(f).__name__ == kind and field in f), None)
            if fact is None:
                break
            values[variable] = fact[field]
        else:
            if not func(**values):
                reasons.append(_say_test(func, func.__name__, values))
    return reasons


# -- working memory around a packet ---------------------------------------------------------
def memory_snapshot(facts: Iterable[Any]) -> list[dict[str, Any]]:
    """Working memory as plain dicts (``__type__`` names the fact class), for a log or a later why-not."""
    out = []
    for f in facts:
        if isinstance(f, InitialFact) or type(f).__name__ not in FACT_TYPES:
            continue
        data = {str(k): v for k, v in f.as_dict().items() if not str(k).startswith("__")}
        data["__type__"] = type(f).__name__
        out.append(data)
    return out


def facts_from_snapshot(snapshot: Sequence[Mapping[str, Any]]) -> list[Any]:
    """The facts of a :func:`memory_snapshot` record (an unknown fact type is an error)."""
    if not isinstance(snapshot, (list, tuple)) or not all(isinstance(d, Mapping) for d in snapshot):
        raise CmrKbError('working memory record: "facts" must be a list of facts')
    facts = []
    for data in snapshot:
        kind = data.get("__type__")
        if kind not in FACT_TYPES:
            raise CmrKbError(f"working memory record: unknown fact type {kind!r}")
        facts.append(FACT_TYPES[kind](**{k: v for k, v in data.items() if k != "__type__"}))
    return facts


def _known(rule: str, engine_class: type) -> None:
    names = rule_names(engine_class)
    if rule not in names:
        raise UnknownRuleError(f"unknown rule {rule!r}; rules: {', '.join(names)}")


def packet_rules(engine_class: type = MonitorRules) -> tuple[str, ...]:
    """The rules that match a Packet fact (they are judged on the memory as a packet arrived)."""
    return tuple(
        r for r in rule_names(engine_class) if any(isinstance(p, Packet) for p in _patterns(getattr(engine_class, r)))
    )


@dataclass(frozen=True)
class PacketExplanation:
    """Why ``rule`` did or did not fire on packet ``seq``.

    Attributes
    ----------
    rule, seq
        The rule and the packet asked about.
    fired : bool
        The rule fired while the packet was processed.
    judged_on : str
        ``"arrival"`` (the memory as the packet arrived, for rules that match a
        packet) or ``"settled"`` (the memory the packet left behind).
    reasons : list of str
        The unmet conditions in words (empty when it fired or would fire).
    """

    rule: str
    seq: int
    fired: bool
    judged_on: str
    reasons: tuple[str, ...]

    def text(self) -> str:
        """One readable paragraph."""
        if self.fired:
            return f"{self.rule} fired on packet #{self.seq}."
        when = (
            "as packet #%d arrived" % self.seq
            if self.judged_on == "arrival"
            else "after packet #%d was handled" % self.seq
        )
        if not self.reasons:
            return f"{self.rule} did not fire on packet #{self.seq}, but its conditions hold {when}."
        return f"{self.rule} did not fire on packet #{self.seq}; {when}:\n" + "\n".join(
            f"  - {r}" for r in self.reasons
        )


def explain_packet(
    rule: str,
    seq: int,
    before: Sequence[Mapping[str, Any]],
    packet: Mapping[str, Any],
    after: Sequence[Mapping[str, Any]],
    fired: Iterable[str] = (),
    engine_class: type = MonitorRules,
) -> PacketExplanation:
    """Why ``rule`` did not fire on packet ``seq``.

    Parameters
    ----------
    rule : str
        Rule name.
    seq : int
        Packet number.
    before, after : list of dict
        :func:`memory_snapshot` records: before the packet, and after it was handled.
    packet : mapping
        The packet fact as the monitor declared it (``seq``, ``t``, ``h``, ``status``, ``reason``).
    fired : iterable of str
        Rules that fired on this packet.
    engine_class : type
        The rules (``cmr_kb.rules.declarative.engine_class_for(kb)`` for a knowledge file
        with ``[[rules]]``).
    """
    _known(rule, engine_class)
    if rule in set(fired):
        return PacketExplanation(rule, seq, True, "arrival", ())
    if rule in packet_rules(engine_class):
        fields = {k: packet[k] for k in ("seq", "t", "h", "status", "reason") if k in packet}
        memory = facts_from_snapshot([d for d in before if d.get("__type__") != "Packet"]) + [Packet(**fields)]
        judged = "arrival"
    else:
        memory = facts_from_snapshot(after)
        judged = "settled"
    return PacketExplanation(rule, seq, False, judged, tuple(why_not(memory, rule, engine_class)))


class SeveralRunsWarning(UserWarning):
    """An event log holds several monitor runs with the packet number asked about."""


def explain_logged_packet(
    events: Sequence[Mapping[str, Any]], rule: str, seq: int, source: str = "the log", engine_class: type = MonitorRules
) -> PacketExplanation:
    """:func:`explain_packet` from an event log holding ``memory`` records (``cmr-kb monitor --log``).

    The memory before packet ``seq`` is the record written after packet
    ``seq - 1`` (or the initial record, ``seq = -1``); a log of several runs
    is read from the last run that has packet ``seq``, with a :class:`SeveralRunsWarning`
    saying so (the same packet number names a packet of each run).
    """
    _known(rule, engine_class)
    runs = runs_with_seq = 0
    packet = None
    before = after = None
    fired: list[str] = []
    last_memory = None
    answer: tuple[Any, Any, Any, list[str]] | None = None  # the records as the log holds them
    for event in events:
        kind = event.get("type")
        if kind == MEMORY_EVENT:
            if packet is not None and after is None and event.get("seq") == seq:
                after = event.get("facts")
                answer = (before, packet, after, list(fired))
            if event.get("seq") == -1:
                # a new run starts (logs are appended to): its packet numbers start again
                packet, after, fired = None, None, []
                runs += 1
            last_memory = event.get("facts")
        elif kind == "packet" and event.get("seq") == seq:
            packet, before, after, fired = event, last_memory, None, []
            runs_with_seq += 1
        elif kind == "decision" and packet is not None and after is None and event.get("seq") == seq:
            fired.append(str(event.get("rule")))
    if answer is None:
        if packet is None:
            raise CmrKbError(f"{source}: no packet #{seq}")
        raise CmrKbError(
            f"{source}: no working-memory records around packet #{seq}; write the log with `cmr-kb monitor --log`"
        )
    before, packet, after, fired = answer
    if runs_with_seq > 1:
        warnings.warn(
            f"{source}: {runs} runs were appended to this log and {runs_with_seq} of them have a "
            f"packet #{seq}; explained from the last of them",
            SeveralRunsWarning,
            stacklevel=2,
        )
    if before is None:
        raise CmrKbError(
            f"{source}: no working-memory record before packet #{seq}; write the log with `cmr-kb monitor --log`"
        )
    return explain_packet(rule, seq, before, packet, after, fired, engine_class)
