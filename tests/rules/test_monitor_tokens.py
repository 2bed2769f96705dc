"""experta's Rete tokens without their per-copy assertions (cmr_kb.rules.engine, issue 12).

The decisions the faster tokens lead to are compared with main's, recorded before the
change, in test_monitor_stream.py; these tests pin the properties the Rete relies on.
"""

import cmr_kb.rules.engine  # noqa: F401  (applies the faster tokens)
from cmr_kb.rules import import_experta

experta = import_experta()
from experta.matchers.rete.token import Token  # noqa: E402


def test_the_faster_tokens_are_in_use_on_the_pinned_experta():
    assert experta.__version__ == "1.9.4"
    assert Token.__new__.__module__ == "cmr_kb.rules.engine"


def test_a_token_holds_its_facts_as_a_set_and_copies_share_no_container():
    a, b = experta.Fact(x=1), experta.Fact(x=2)
    single = Token.valid(a)
    assert single.data == {a} and single.context == {} and single.is_valid()
    pair = Token.invalid([a, b], {"v": 1})
    assert pair.data == {a, b} and not pair.is_valid() and type(pair.data) is set
    copy = pair.copy()
    # A feature-tester node updates the context of its copy: the original must not see it.
    copy.context["w"] = 2
    copy.data.discard(a)
    assert pair.context == {"v": 1} and pair.data == {a, b}
    assert copy.tag is pair.tag and type(copy) is Token
    assert pair.to_info() == Token.invalid({b, a}, {"v": 1}).to_info()
