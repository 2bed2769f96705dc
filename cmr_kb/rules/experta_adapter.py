"""The one door to experta: the rule engine the monitor, its rules and the explanations use.

No other module of the project imports experta; they take its names from here. What
this module changes to make experta 1.9.4 work, and work fast, it changes only on
classes the project owns or for the duration of experta's import, so that a program
that imports cmr_kb beside its own experta code finds experta and the standard
library as published:

- experta 1.9.4 (its last release, 2019) pins frozendict==1.2, whose class statement
  reads ``collections.Mapping``; that alias left ``collections`` in Python 3.10. pip
  cannot override the pin (asking for frozendict>=2.4 beside it ends in
  ResolutionImpossible), so the aliases experta's import needs are set on
  ``collections`` for that import only and removed right after (frozendict reads
  the name once, in its class statement; experta's own test suite passes this way
  on 3.10-3.13).
- experta also calls ``logging.basicConfig()`` at import, which would attach a stderr
  handler to the root logger of whatever program imports the project; a temporary
  handler on the root logger during the import makes that call a no-op.
- experta's Rete ``Token`` asserts on each construction that its tag is a tag and,
  through a generator, that each item of its data is a Fact; every node activation
  copies the token through those checks, a fifth of the time the Rete network takes
  per monitored packet. :class:`Engine`, the base of the project's engines, builds its
  network on a root node that makes tokens of a subclass without the checks
  (:class:`UncheckedToken`) and gives the network's join nodes a subclass that
  combines tokens into the same; experta's ``Token`` and node classes are not
  touched, so other engines in the process keep its checks. Applied to the version
  it was written for.

The way out. The project uses experta as a forward-chaining engine over small working
memories; a replacement (a maintained fork, or an engine of its own) has to provide:

- facts: classes with named fields, declared, modified and retracted, each with an id
  (``Fact``, ``engine.declare``/``modify``/``retract``, ``engine.facts``);
- rules: a method decorated with its patterns and a salience (``Rule``), patterns that
  match a fact's class and fields (``Fact(field=value)``), bind a field or a whole fact
  to a name passed to the method (``MATCH.name``, ``AS.name << Fact(...)``), test
  field values with predicates (``P``, ``L``), negate a pattern (``NOT``) and call a
  test on bound names (``TEST``);
- an agenda in depth-first order by salience, then by recency of the facts
  (:class:`~cmr_kb.rules.strategy.CompleteDepthStrategy`, which corrects experta's
  removal search), run to quiescence with a step limit (``engine.run(limit)``);
- for the why-not explanations (:mod:`cmr_kb.rules.explain`): a way to match one rule
  on a given set of facts and to hear each condition's result (experta's ``MATCH``
  watcher), and the rule's patterns as data to say in words.

Then this module would map those names onto the new engine, and the rest of the
rules layer would not change.
"""

from __future__ import annotations

import collections
import collections.abc
import contextlib
import logging
import sys
from types import ModuleType
from typing import Any

__all__ = [
    "AS",
    "L",
    "MATCH",
    "MATCH_WATCHER",
    "NOT",
    "P",
    "TEST",
    "DepthStrategy",
    "Engine",
    "Fact",
    "InitialFact",
    "KnowledgeEngine",
    "Rule",
    "UncheckedToken",
    "import_experta",
    "unfreeze",
]

#: The ``collections`` names that the imports of experta and frozendict 1.2 read.
_ALIASES = ("Mapping", "MutableMapping", "Sequence", "Iterable", "Hashable", "Callable")


def import_experta() -> ModuleType:
    """Import and return the ``experta`` module (once per process), on Python >= 3.10 too.

    The ``collections`` aliases its dependency frozendict 1.2 needs are set during the
    import only, and experta's ``logging.basicConfig()`` call is made a no-op.
    """
    if "experta" in sys.modules:
        return sys.modules["experta"]
    added = [name for name in _ALIASES if not hasattr(collections, name)]
    for name in added:
        setattr(collections, name, getattr(collections.abc, name))
    root = logging.getLogger()
    guard = None
    if not root.handlers:
        guard = logging.NullHandler()
        root.addHandler(guard)
    try:
        import experta
    finally:
        if guard is not None:
            root.removeHandler(guard)
        for name in added:
            delattr(collections, name)
    return experta


# experta ships no type information: its classes are only known at run time.
_experta: Any = import_experta()

Fact: Any = _experta.Fact
KnowledgeEngine: Any = _experta.KnowledgeEngine
Rule: Any = _experta.Rule
AS: Any = _experta.AS
MATCH: Any = _experta.MATCH
NOT: Any = _experta.NOT
TEST: Any = _experta.TEST
P: Any = _experta.P
L: Any = _experta.L
InitialFact: Any = _experta.engine.InitialFact
DepthStrategy: Any = _experta.strategies.DepthStrategy
#: The logger experta reports each condition check to (the why-not explanations listen).
MATCH_WATCHER: Any = _experta.watchers.MATCH
unfreeze: Any = _experta.utils.unfreeze

_Token: Any = _experta.matchers.rete.token.Token
_ReteMatcher: Any = _experta.matchers.ReteMatcher
_BusNode: Any = _experta.matchers.rete.nodes.BusNode
_OrdinaryMatchNode: Any = _experta.matchers.rete.nodes.OrdinaryMatchNode
_MATCHER: Any = _experta.watchers.MATCHER
_MATCH: Any = _experta.watchers.MATCH
_make = tuple.__new__


class UncheckedToken(_Token):
    """experta's Rete token without the assertions on every construction and copy.

    The Rete network makes every token itself, from facts the engine checked when
    they were declared, so the checks never fail there. Data handling is experta's (a
    fact or an iterable of facts becomes a set, no context an empty dict), and so is
    the copy (a new set and dict).
    """

    __slots__ = ()

    def __new__(cls, tag: Any, data: Any, context: Any = None) -> Any:
        return _make(cls, (tag, {data} if isinstance(data, Fact) else set(data), {} if context is None else context))

    def copy(self) -> Any:
        """A new token with copies of the data and context."""
        return _make(type(self), (self.tag, self.data.copy(), self.context.copy()))


class _UncheckedBusNode(_BusNode):
    """experta's root node, making :class:`UncheckedToken` tokens for the facts it is given."""

    def add(self, fact: Any) -> None:
        token = UncheckedToken.valid(fact)
        _MATCHER.debug("<BusNode> added %r", token)
        for child in self.children:
            child.callback(token)

    def remove(self, fact: Any) -> None:
        token = UncheckedToken.invalid(fact)
        _MATCHER.debug("<BusNode> added %r", token)
        for child in self.children:
            child.callback(token)


class _UncheckedMatchNode(_OrdinaryMatchNode):
    """experta's join node, combining matching tokens into an :class:`UncheckedToken`.

    The join is experta's (``OrdinaryMatchNode.__activation`` of 1.9.4), with its
    debug logging; only the class of the combined token differs.
    """

    def _join(self, token: Any, branch_memory: Any, matching_memory: Any, is_left: bool) -> None:
        if token.is_valid():
            branch_memory.append(token.to_info())
        else:
            with contextlib.suppress(ValueError):
                branch_memory.remove(token.to_info())
        for other_data, other_context in matching_memory:
            other_context = dict(other_context)
            left, right = (token.context, other_context) if is_left else (other_context, token.context)
            if self.matcher(left, right):
                _MATCH.info("%s (%s | %s) = True", "OrdinaryMatchNode", left, right)
                context = {k: v for k, v in token.context.items() if isinstance(k, str)}
                for k, v in other_context.items():
                    if not isinstance(k, tuple):
                        context[k] = v  # negated values are not needed any further
                combined = _make(UncheckedToken, (token.tag, token.data | other_data, context))
                for child in self.children:
                    child.callback(combined)
            else:
                _MATCH.debug("%s (%s | %s) = False", "OrdinaryMatchNode", left, right)

    def _activate_left(self, token: Any) -> None:
        self._join(token, self.left_memory, self.right_memory, True)

    def _activate_right(self, token: Any) -> None:
        self._join(token, self.right_memory, self.left_memory, False)


class _UncheckedReteMatcher(_ReteMatcher):
    """experta's Rete matcher, built on :class:`_UncheckedBusNode`, its joins made by
    :class:`_UncheckedMatchNode` (the network's own nodes, given the project's class)."""

    def __init__(self, engine: Any) -> None:
        # experta's own __init__ builds the network on its BusNode: skip to the Matcher's.
        super(_ReteMatcher, self).__init__(engine)
        self.root_node = _UncheckedBusNode()
        self.build_network()
        seen: set[int] = set()
        nodes = [self.root_node]
        while nodes:
            node = nodes.pop()
            if id(node) in seen:
                continue
            seen.add(id(node))
            if type(node) is _OrdinaryMatchNode:
                node.__class__ = _UncheckedMatchNode
            nodes.extend(child.node for child in node.children)


# The token layout the unchecked tokens were written for (experta 1.9.4's).
_FITS = getattr(_experta, "__version__", None) == "1.9.4" and _Token._fields == ("tag", "data", "context")


class Engine(KnowledgeEngine):
    """experta's ``KnowledgeEngine`` on the unchecked tokens: the base of the project's engines."""

    __matcher__ = _UncheckedReteMatcher if _FITS else _ReteMatcher
