"""experta 1.9.4 imports on this Python and fires a rule (the install works)."""

import subprocess
import sys


def test_experta_imports_and_fires_a_rule():
    from cmr_kb.rules import import_experta

    experta = import_experta()

    class Engine(experta.KnowledgeEngine):
        fired: list

        @experta.Rule(experta.Fact(change="suspected"))
        def identify(self):
            self.fired.append("identify")

    engine = Engine()
    engine.fired = []
    engine.reset()
    engine.declare(experta.Fact(change="suspected"))
    engine.run()
    assert engine.fired == ["identify"]
    assert sys.modules["experta"] is experta


def test_importing_experta_leaves_root_logging_alone():
    # experta calls logging.basicConfig() at import; in a fresh interpreter the
    # shim must leave the root logger without handlers.
    code = (
        "import logging; from cmr_kb.rules import import_experta; import_experta(); "
        "print(len(logging.getLogger().handlers))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "0"


def test_importing_the_rules_leaves_collections_and_experta_as_published():
    # An application that uses experta beside cmr_kb keeps experta's checked tokens,
    # and collections gains none of the aliases that only experta's import needs.
    code = (
        "import collections, collections.abc; before = set(vars(collections)); "
        "import cmr_kb.rules, cmr_kb.rules.explain; "
        "from cmr_kb.rules import MonitorRules; MonitorRules().reset(); "
        "from experta.matchers.rete.token import Token; "
        "from experta.matchers.rete.nodes import BusNode, OrdinaryMatchNode; "
        "print(sorted(set(vars(collections)) - before), hasattr(collections, 'Mapping'), "
        "Token.__new__.__module__, Token.copy.__module__, BusNode.add.__module__, "
        "OrdinaryMatchNode._activate_left.__module__)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.split() == [
        "[]",
        "False",
        "experta.matchers.rete.token",
        "experta.matchers.rete.token",
        "experta.matchers.rete.nodes",
        "experta.matchers.rete.nodes",
    ]


def test_an_application_alias_on_collections_is_kept():
    code = (
        "import collections, collections.abc; collections.Mapping = collections.abc.Mapping; "
        "import cmr_kb.rules; print(collections.Mapping is collections.abc.Mapping)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "True"
