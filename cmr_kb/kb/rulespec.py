"""Declarative monitoring rules in a knowledge file: the ``[[rules]]`` tables.

A site adds monitoring rules without writing Python::

    [[rules]]
    name = "tip_support_chatter"
    salience = 25
    because = "The tip support has come and gone more than twice in a minute."
    when = ["Changes.right > 4"]
    action = "alarm"
    message = "tip support chattering: check the tip contact"

``when`` is a list of conditions, all of which must hold.  A condition is one
comparison (chains such as ``0 < Packet.h <= 5`` are allowed) between terms
made of fact fields (``Fact.field``), numbers, strings, ``true``/``false``, the
operators ``+ - * /``, ``abs(...)``, and, on the right of ``in`` / ``not in``,
a list of constants.  The facts and fields a condition may name are the
documented facts of the monitor, :data:`FACT_FIELDS` (the rules layer
declares them; this table is their one definition, so a knowledge file is
checked without the rules).  ``Changes`` has one field per slot of the file's
distinguishing characteristics and ``model``: how often that slot (the
identified model) changed between consecutive identifications within the
last ``[monitoring] change_window`` seconds.

The actions are those of the monitor's vocabulary, :data:`ACTIONS`.  The
loader checks the format and the names (one ``file:line`` problem each); the
rules layer (:mod:`cmr_kb.rules.declarative`) compiles the rules into experta
rules beside the built-in ones.
"""

from __future__ import annotations

import ast
import difflib
import math
import re
from dataclasses import dataclass
from typing import Any, Callable, Sequence

__all__ = [
    "FACT_FIELDS",
    "ACTIONS",
    "PERSISTENT_FACTS",
    "CONSUMED_AT",
    "RuleSpec",
    "Condition",
    "parse_rule_tables",
    "rule_table_lines",
    "fact_fields",
]

#: Fact -> field -> kind ("number", "flag" or "text"): what a condition may compare.
#: Request and Hold are the rules' own bookkeeping and are not offered.
FACT_FIELDS: dict[str, dict[str, str]] = {
    "Packet": {"seq": "number", "t": "number", "h": "number", "status": "text", "reason": "text"},
    "Drift": {"residual": "number", "h": "number", "t": "number"},
    "Tracker": {"suspect": "number", "bad": "number", "outlier": "number", "drifting": "number", "identifying": "flag"},
    "Controller": {"model": "model", "since": "number"},
    "Pending": {"model": "model"},
    "Settings": {
        "tolerance": "number",
        "persistence": "number",
        "hysteresis": "number",
        "dwell_time": "number",
        "outlier_bound": "number",
        "probe_after": "number",
        "frequency_tolerance": "number",
        "change_window": "number",
        "outside_model_space": "text",
    },
    "Identification": {
        "model": "model",
        "J": "number",
        "match": "flag",
        "cached": "flag",
        "t": "number",
        "differs_from_in_use": "flag",
        "differs_from_pending": "flag",
        "current_unstable": "flag",
    },
    "Design": {
        "model": "model",
        "ok": "flag",
        "stable": "flag",
        "current_unstable": "flag",
        "t": "number",
        "reason": "text",
    },
    "Changes": {"model": "number"},  # plus one number per characteristic slot, see fact_fields()
}

#: Facts that stay in working memory (the others are consumed by the rule that handles them).
PERSISTENT_FACTS = ("Settings", "Tracker", "Controller", "Changes")

#: The highest salience at which a built-in rule consumes (retracts) each transient fact: a
#: declarative rule on that fact needs a higher salience to see it.  ``tests/rules`` checks
#: these against the built-in rules.
#: (Pending is left out: it stays from one packet to the next until its swap, and a rule that
#: reads it below salience 50 only misses the packet on which it goes in.)
CONSUMED_AT: dict[str, int] = {"Packet": 40, "Drift": 19, "Identification": 14, "Design": 15}

#: action -> what it does (the monitor's vocabulary).
ACTIONS: dict[str, str] = {
    "alarm": "raise an alarm with `message` (a decision of kind 'alarm')",
    "request_identification": "request the identification cycle (as the persistence rule does), "
    "unless one is under way",
    "request_probe": "request a probing signal, unless one is requested",
    "hold_swap": "hold controller swaps while the conditions hold (designs wait as pending; a swap "
    "forced by instability is never held)",
}

_NAME = re.compile(r"^[a-z][a-z0-9_]{0,63}$")
#: A condition is one comparison: a longer text is a mistake (and a deep one would exhaust the parser).
_LONGEST_CONDITION = 500
_KEYS = ("name", "salience", "because", "when", "action", "message")
_OPS = {
    ast.Lt: "<",
    ast.LtE: "<=",
    ast.Gt: ">",
    ast.GtE: ">=",
    ast.Eq: "==",
    ast.NotEq: "!=",
    ast.In: "in",
    ast.NotIn: "not in",
}


def fact_fields(characteristic_slots: Sequence[str]) -> dict[str, dict[str, str]]:
    """:data:`FACT_FIELDS` with the ``Changes`` fields of a file whose characteristics are these slots."""
    fields = {fact: dict(f) for fact, f in FACT_FIELDS.items()}
    fields["Changes"].update({slot: "number" for slot in characteristic_slots})
    return fields


@dataclass(frozen=True)
class Condition:
    """One parsed condition: its text, the expression tree, the fields it reads, its line."""

    text: str
    tree: ast.Expression
    fields: tuple[tuple[str, str], ...]
    line: int | None


@dataclass(frozen=True)
class RuleSpec:
    """One validated ``[[rules]]`` table.

    Attributes
    ----------
    name : str
        The rule name (lower case, digits, underscores).
    salience : int
        Its priority among the rules (built-in ones run from 9 to 50).
    because : str
        The because-text every decision of the rule carries.
    conditions : tuple of Condition
        All must hold.
    action : str
        One of :data:`ACTIONS`.
    message : str
        The alarm message (``alarm`` only).
    file, line : str, int
        Where the table is.
    """

    name: str
    salience: int
    because: str
    conditions: tuple[Condition, ...]
    action: str
    message: str
    file: str
    line: int | None

    @property
    def facts(self) -> tuple[str, ...]:
        """The facts the conditions read, in first-use order."""
        return tuple(dict.fromkeys(fact for c in self.conditions for fact, _ in c.fields))


def rule_table_lines(text: str) -> list[tuple[int, dict[str, int], list[str]]]:
    """Per ``[[rules]]`` table in order: its header line, the line of each key, and its body lines."""
    tables: list[tuple[int, dict[str, int], list[str]]] = []
    current: tuple[int, dict[str, int], list[str]] | None = None
    for number, line in enumerate(text.splitlines(), start=1):
        stripped = line.strip()
        if stripped.startswith("["):
            current = None
            if re.match(r"^\[\[\s*rules\s*\]\]\s*(#.*)?$", stripped):
                current = (number, {}, [])
                tables.append(current)
            continue
        if current is not None:
            current[2].append(line)
            key = re.match(r"^\s*([A-Za-z0-9_]+)\s*=", line)
            if key:
                current[1].setdefault(key.group(1), number)
    return tables


class _Problem(ValueError):
    pass


def _kind_of_constant(value: Any) -> str:
    if isinstance(value, bool):
        return "flag"
    if isinstance(value, (int, float)):
        return "number"
    return "text"


def _has_float_value(value: int | float) -> bool:
    """Whether ``value`` is a finite double (``1e999`` reads as inf, an integer of 400 digits
    has no double at all)."""
    try:
        return math.isfinite(float(value))
    except OverflowError:
        return False


def _digits(value: int | float) -> str:
    if isinstance(value, int):
        return f"of {len(str(abs(value)))} digits"
    return repr(value)


class _Checker:
    """Checks one condition's tree: names, fields and the kinds compared."""

    def __init__(self, fields: dict[str, dict[str, str]], models: Sequence[str]):
        self.fields = fields
        self.models = models
        self.used: list[tuple[str, str]] = []

    def kind(self, node: ast.AST) -> str:
        if isinstance(node, ast.Constant) and isinstance(node.value, (bool, int, float, str)):
            if (
                isinstance(node.value, (int, float))
                and not isinstance(node.value, bool)
                and not _has_float_value(node.value)
            ):
                # A fact field is a float: arithmetic with this constant overflows.
                raise _Problem(
                    f"constant {_digits(node.value)} is beyond the range of a number "
                    "(at most about 1.8e308 in magnitude)"
                )
            return _kind_of_constant(node.value)
        if isinstance(node, ast.Name):
            if node.id in ("true", "false", "True", "False"):
                return "flag"
            raise _Problem(f"'{node.id}' is not a fact field; name one as Fact.field (facts: {', '.join(self.fields)})")
        if isinstance(node, ast.Attribute) and isinstance(node.value, ast.Name):
            fact, field = node.value.id, node.attr
            if fact not in self.fields:
                close = difflib.get_close_matches(fact, list(self.fields), n=1)
                hint = f" (did you mean '{close[0]}'?)" if close else ""
                raise _Problem(f"unknown fact '{fact}'{hint}; facts: {', '.join(self.fields)}")
            if field not in self.fields[fact]:
                close = difflib.get_close_matches(field, list(self.fields[fact]), n=1)
                hint = f" (did you mean '{fact}.{close[0]}'?)" if close else ""
                raise _Problem(f"unknown field '{fact}.{field}'{hint}; {fact} has {', '.join(self.fields[fact])}")
            self.used.append((fact, field))
            kind = self.fields[fact][field]
            return "text" if kind == "model" else kind
        if isinstance(node, ast.UnaryOp) and isinstance(node.op, (ast.USub, ast.UAdd)):
            if self.kind(node.operand) != "number":
                raise _Problem(f"'{ast.unparse(node)}': a sign needs a number")
            return "number"
        if isinstance(node, ast.BinOp) and isinstance(node.op, (ast.Add, ast.Sub, ast.Mult, ast.Div)):
            if self.kind(node.left) != "number" or self.kind(node.right) != "number":
                raise _Problem(f"'{ast.unparse(node)}': arithmetic needs numbers on both sides")
            return "number"
        if (
            isinstance(node, ast.Call)
            and isinstance(node.func, ast.Name)
            and node.func.id == "abs"
            and len(node.args) == 1
            and not node.keywords
        ):
            if self.kind(node.args[0]) != "number":
                raise _Problem(f"'{ast.unparse(node)}': abs() needs a number")
            return "number"
        raise _Problem(
            f"'{ast.unparse(node)}' is not allowed in a condition (fact fields, constants, "
            f"+ - * /, abs() and comparisons only)"
        )

    def model_names(self, node: ast.AST, side: ast.AST) -> None:
        """A model compared with a constant must be a frame of the file."""
        uses_model = (
            isinstance(side, ast.Attribute)
            and isinstance(side.value, ast.Name)
            and self.fields.get(side.value.id, {}).get(side.attr) == "model"
        )
        if not uses_model:
            return
        names = [
            e.value
            for e in (node.elts if isinstance(node, (ast.List, ast.Tuple)) else [node])
            if isinstance(e, ast.Constant) and isinstance(e.value, str)
        ]
        for name in names:
            if name not in self.models:
                close = difflib.get_close_matches(name, list(self.models), n=1)
                hint = f" (did you mean '{close[0]}'?)" if close else ""
                raise _Problem(f"'{name}' is not a frame of this file{hint}")

    def comparison(self, tree: ast.Expression) -> None:
        node = tree.body
        if not isinstance(node, ast.Compare):
            raise _Problem("a condition must be a comparison (<, <=, >, >=, ==, !=, in, not in)")
        operands = [node.left, *node.comparators]
        for op, left, right in zip(node.ops, operands, operands[1:]):
            symbol = _OPS.get(type(op))
            if symbol is None:
                raise _Problem(f"operator {type(op).__name__} is not allowed")
            lk = self.kind(left)
            if symbol in ("in", "not in"):
                if (
                    not isinstance(right, (ast.List, ast.Tuple))
                    or not right.elts
                    or not all(isinstance(e, ast.Constant) for e in right.elts)
                ):
                    raise _Problem(
                        f'\'{symbol}\' needs a list of constants on its right, such as ["ClSupp", "SprgSupp"]'
                    )
                kinds = {_kind_of_constant(e.value) for e in right.elts if isinstance(e, ast.Constant)}
                if kinds != {lk}:
                    raise _Problem(
                        f"'{ast.unparse(left)}' is a {lk}, compared with a list of {' and '.join(sorted(kinds))}s"
                    )
                self.model_names(right, left)
                continue
            rk = self.kind(right)
            if lk != rk:
                raise _Problem(f"'{ast.unparse(left)} {symbol} {ast.unparse(right)}' compares a {lk} with a {rk}")
            if lk != "number" and symbol not in ("==", "!="):
                raise _Problem(f"'{symbol}' orders numbers only; a {lk} is compared with == or !=")
            self.model_names(right, left)
            self.model_names(left, right)
        if not self.used:
            raise _Problem("the condition names no fact field: it is constant")


def _condition_line(text: str, body: list[str], first_line: int, fallback: int | None) -> int | None:
    for offset, line in enumerate(body):
        if text in line:
            return first_line + 1 + offset
    return fallback


def parse_rule_tables(
    raw: Any,
    text: str,
    where: str,
    characteristic_slots: Sequence[str],
    models: Sequence[str],
    problem: Callable[[str, int | None], None],
) -> list[RuleSpec]:
    """Validate the raw ``rules`` array of a knowledge file.

    Parameters
    ----------
    raw : object
        ``data["rules"]`` as tomllib read it.
    text : str
        The file's text (for the line of each table, key and condition).
    where : str
        The file, for the RuleSpec.
    characteristic_slots : sequence of str
        The file's characteristic slots (the ``Changes`` fields).
    models : sequence of str
        The file's frame names.
    problem : callable
        ``problem(message, line)`` for each problem found.

    Returns
    -------
    list of RuleSpec
        The valid rules (a rule with a problem is left out; the problem is reported).
    """
    if not isinstance(raw, list) or not all(isinstance(t, dict) for t in raw):
        problem("rules must be an array of tables: [[rules]]", None)
        return []
    positions = rule_table_lines(text)
    fields = fact_fields(characteristic_slots)
    specs: list[RuleSpec] = []
    seen: dict[str, int | None] = {}
    for i, table in enumerate(raw):
        header, keys, body = positions[i] if i < len(positions) else (None, {}, [])
        label = f"[[rules]] #{i + 1}" + (f" '{table['name']}'" if isinstance(table.get("name"), str) else "")

        def at(key: str) -> int | None:
            return keys.get(key, header)

        bad = False

        def report(message: str, key: str) -> None:
            nonlocal bad
            bad = True
            problem(f"{label}: {message}", at(key))

        for key in table:
            if key not in _KEYS:
                close = difflib.get_close_matches(key, _KEYS, n=1)
                hint = f" (did you mean '{close[0]}'?)" if close else ""
                report(f"unknown key '{key}'{hint}; a rule has {', '.join(_KEYS)}", key)
        name = table.get("name")
        if not isinstance(name, str) or not _NAME.match(name):
            report("name must be lower case letters, digits and underscores, starting with a letter", "name")
        elif name in seen:
            report(f"name '{name}' is used by another rule (line {seen[name]})", "name")
        else:
            seen[name] = header
        salience = table.get("salience", 0)
        if isinstance(salience, bool) or not isinstance(salience, int) or not -1000 <= salience <= 1000:
            report(f"salience must be a whole number in [-1000, 1000], not {salience!r}", "salience")
            salience = 0
        because = table.get("because")
        if not isinstance(because, str) or not because.strip():
            report("because must be a non-empty text: it explains every decision of the rule", "because")
        action = table.get("action")
        if action is None:
            report(f"action is missing; actions: {', '.join(ACTIONS)}", "action")
        elif action not in ACTIONS:
            close = difflib.get_close_matches(str(action), list(ACTIONS), n=1)
            hint = f" (did you mean '{close[0]}'?)" if close else ""
            report(f"unknown action {action!r}{hint}; actions: {', '.join(ACTIONS)}", "action")
        message = table.get("message", "")
        if action == "alarm" and (not isinstance(message, str) or not message.strip()):
            report("an alarm needs a message", "message" if "message" in table else "action")
        elif action != "alarm" and "message" in table:
            report(f"message is for alarms; action {action!r} takes none", "message")
        when = table.get("when")
        conditions: list[Condition] = []
        if not isinstance(when, list) or not when or not all(isinstance(c, str) for c in when):
            report('when must be a non-empty list of conditions (strings), such as ["Packet.h > 10"]', "when")
            when = []
        for text_ in when:
            line = _condition_line(text_, body, header or 0, at("when")) if header else at("when")
            shown = text_ if len(text_) <= 80 else text_[:77] + "..."
            if len(text_) > _LONGEST_CONDITION:
                bad = True
                problem(f"{label}: condition {shown!r}: longer than {_LONGEST_CONDITION} characters", line)
                continue
            try:
                tree = ast.parse(text_.strip(), mode="eval")
            except SyntaxError as exc:
                bad = True
                problem(f"{label}: condition {shown!r}: not an expression ({exc.msg})", line)
                continue
            except (RecursionError, MemoryError):
                bad = True
                problem(f"{label}: condition {shown!r}: nested too deeply", line)
                continue
            checker = _Checker(fields, models)
            try:
                checker.comparison(tree)
            except _Problem as exc:
                bad = True
                problem(f"{label}: condition {shown!r}: {exc}", line)
                continue
            except RecursionError:
                bad = True
                problem(f"{label}: condition {shown!r}: nested too deeply", line)
                continue
            conditions.append(Condition(text_.strip(), tree, tuple(dict.fromkeys(checker.used)), line))
        if bad:
            continue
        transient = [f for c in conditions for f, _ in c.fields if f not in PERSISTENT_FACTS]
        if action == "hold_swap" and transient:
            report(
                f"a hold_swap rule's conditions must read facts that persist ({', '.join(PERSISTENT_FACTS)}), "
                f"so the hold can be released; not {transient[0]}",
                "when",
            )
            continue
        low = [f for f in dict.fromkeys(transient) if salience <= CONSUMED_AT[f]]
        if low:
            report(
                f"salience {salience} is too low to see a {low[0]} fact: the built-in rules consume it "
                f"at salience {CONSUMED_AT[low[0]]}; give a salience above it",
                "salience",
            )
            continue
        specs.append(
            RuleSpec(
                name,
                salience,
                " ".join(because.split()),
                tuple(conditions),
                action,
                message if action == "alarm" else "",
                where,
                header,
            )
        )
    return specs
