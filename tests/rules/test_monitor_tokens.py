"""The project's engines make Rete tokens without experta's per-copy assertions, on classes
the project owns (cmr_kb.rules.experta_adapter).

The decisions the faster tokens lead to are compared with main's, recorded before the
change, in test_monitor_stream.py; these tests pin the properties the Rete relies on.
"""

from cmr_kb.rules import MonitorRules, import_experta
from cmr_kb.rules.experta_adapter import UncheckedToken

experta = import_experta()
from experta.matchers.rete.token import Token  # noqa: E402


def test_the_project_engine_makes_the_faster_tokens_on_the_pinned_experta():
    assert experta.__version__ == "1.9.4"
    engine = MonitorRules()
    seen = []

    def watched(callback):
        return lambda token: (seen.append(type(token)), callback(token))

    children = engine.matcher.root_node.children
    children[:] = [child._replace(callback=watched(child.callback)) for child in children]
    engine.reset()  # declares the initial fact and the rules' own
    assert seen and set(seen) == {UncheckedToken}


def test_the_joins_of_the_project_engine_make_the_faster_tokens_too():
    from experta.matchers.rete.nodes import OrdinaryMatchNode

    nodes, joins = [MonitorRules().matcher.root_node], []
    while nodes:
        node = nodes.pop()
        joins += [node] if isinstance(node, OrdinaryMatchNode) else []
        nodes.extend(child.node for child in node.children)
    assert joins and {type(node).__name__ for node in joins} == {"_UncheckedMatchNode"}


def test_a_token_holds_its_facts_as_a_set_and_copies_share_no_container():
    a, b = experta.Fact(x=1), experta.Fact(x=2)
    single = UncheckedToken.valid(a)
    assert single.data == {a} and single.context == {} and single.is_valid()
    pair = UncheckedToken.invalid([a, b], {"v": 1})
    assert pair.data == {a, b} and not pair.is_valid() and type(pair.data) is set
    copy = pair.copy()
    # A feature-tester node updates the context of its copy: the original must not see it.
    copy.context["w"] = 2
    copy.data.discard(a)
    assert pair.context == {"v": 1} and pair.data == {a, b}
    assert copy.tag is pair.tag and type(copy) is UncheckedToken
    assert pair.to_info() == Token.invalid({b, a}, {"v": 1}).to_info()
    assert isinstance(pair, Token) and pair == Token.invalid([a, b], {"v": 1})
