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
