"""The import graph between the layers, on every module of cmr_kb and tui.

The layers, lowest first: the shared base (errors, user-file reading, the TOML
line index, matplotlib saving, the BLAS thread policy), kb, structures, modal,
measure, identify, control, rules, loop, campaign, then the ``cmr_kb`` package
namespace (the API a user starts from, which re-exports many layers), then the
CLI, then the TUI. :data:`MAY_IMPORT` lists, per layer, the other layers it may
import, at module level or inside a function: the tightest graph the code
satisfies, so a new kind of dependency is a decision, made here and on the
architecture page (whose table must equal it). No import cycle is allowed
anywhere.
"""

import re
import textwrap
from pathlib import Path

import pytest

from tests.layering import Layer, check_layers, module_imports

ROOT = Path(__file__).resolve().parents[1]

# The base sits under everything, so it may use only the standard library and the
# numerical stack: pydantic for validating users' files (inputs.validate_file_model),
# matplotlib for the one place that saves figures (plotting) and threadpoolctl for
# the BLAS thread policy (threads).
BASE_THIRD_PARTY = frozenset({"numpy", "scipy", "pydantic", "matplotlib", "threadpoolctl"})

LAYERS = [
    Layer(
        "base",
        (
            "cmr_kb.errors",
            "cmr_kb.inputs",
            "cmr_kb.toml_lines",
            "cmr_kb.plotting",
            "cmr_kb.threads",
            "cmr_kb.deprecation",
            "cmr_kb.lazy",
        ),
        BASE_THIRD_PARTY,
    ),
    Layer("kb", ("cmr_kb.kb",)),
    Layer("structures", ("cmr_kb.structures",)),
    Layer("modal", ("cmr_kb.modal",)),
    Layer("measure", ("cmr_kb.measure",)),
    Layer("identify", ("cmr_kb.identify",)),
    Layer("control", ("cmr_kb.control",)),
    Layer("rules", ("cmr_kb.rules",)),
    Layer("loop", ("cmr_kb.loop",)),
    # Campaigns run trials of any layer below, the loop included.
    Layer("campaign", ("cmr_kb.campaign",)),
    # Exactly the package module cmr_kb/__init__.py: longer prefixes above win for
    # every submodule, so only `import cmr_kb` / `from cmr_kb import name` lands here.
    Layer("api", ("cmr_kb",)),
    Layer("cli", ("cmr_kb.cli", "cmr_kb.__main__", "cmr_kb.tui_package")),
    # The repository's tui/ folder, under the import name the wheel gives it.
    Layer("tui", ("cmr_kb_tui",)),
]

#: Per layer, the other layers it may import (its own it always may). Every entry is
#: used by some module (the graph is the tightest the code satisfies), and every target
#: is listed before its importer in LAYERS, so lower layers never import higher ones.
MAY_IMPORT: dict[str, frozenset[str]] = {
    "base": frozenset(),
    "kb": frozenset({"base"}),
    "structures": frozenset({"base", "kb"}),
    "modal": frozenset({"base", "structures"}),
    "measure": frozenset({"base", "kb", "structures", "modal"}),
    "identify": frozenset({"base", "kb", "structures", "modal"}),
    "control": frozenset({"base", "kb", "structures"}),
    "rules": frozenset({"base", "kb", "structures", "modal", "identify", "control"}),
    "loop": frozenset({"base", "kb", "structures", "modal", "measure", "identify", "control", "rules"}),
    "campaign": frozenset({"base", "kb", "structures", "modal", "measure", "identify", "rules", "loop"}),
    "api": frozenset({"base", "kb", "structures", "modal", "measure", "identify", "control", "rules", "loop"}),
    "cli": frozenset(
        {"base", "kb", "structures", "modal", "measure", "identify", "control", "rules", "loop", "campaign", "api"}
    ),
    "tui": frozenset(
        {"base", "kb", "structures", "modal", "measure", "identify", "control", "rules", "loop", "campaign"}
    ),
}

ARCHITECTURE = ROOT / "docs" / "explanation" / "architecture.md"
TABLE_HEADING = "## What each layer may import"

# Imports outside the graph that are the point of their module, each with its reason.
ALLOWED_UPWARD = {
    ("cmr_kb.tui_package", "cmr_kb_tui"): "`cmr-kb tui` imports the app through it (installed "
    "or from a checkout); the app never imports the CLI, "
    "which the cycle check enforces",
}


def _report():
    return check_layers({"cmr_kb": ROOT / "cmr_kb", "cmr_kb_tui": ROOT / "tui"}, LAYERS, ALLOWED_UPWARD, MAY_IMPORT)


def test_every_module_of_cmr_kb_and_tui_keeps_to_its_layer_without_cycles():
    report = _report()
    assert len(report.modules) > 50 and "cmr_kb.inputs" in report.modules and "cmr_kb_tui.app" in report.modules
    assert report.problems == []


def test_the_allowed_graph_is_the_tightest_the_code_satisfies():
    # An entry no module uses would silently permit a new kind of dependency.
    used = _report().layer_edges
    allowed = {(layer, other) for layer, others in MAY_IMPORT.items() for other in others}
    assert sorted(allowed - used) == []


def test_the_allowed_graph_goes_down_the_order_of_the_layers():
    # So it has no cycle, and a layer never imports one listed above it.
    order = [layer.name for layer in LAYERS]
    assert list(MAY_IMPORT) == order
    upward = [
        (layer, other)
        for layer, others in MAY_IMPORT.items()
        for other in others
        if order.index(other) >= order.index(layer)
    ]
    assert upward == []


def _documented_graph(text: str) -> dict[str, frozenset[str]]:
    """The architecture page's table under TABLE_HEADING: ``| layer | may import |``, names in
    backticks, ``-`` for none."""
    section = text.split(TABLE_HEADING, 1)[1].split("\n## ", 1)[0]
    rows = [line for line in section.splitlines() if line.startswith("|")][2:]  # past the header and |---|
    graph = {}
    for row in rows:
        layer, targets = (cell.strip() for cell in row.strip("|").split("|")[:2])
        names = re.findall(r"`([^`]+)`", targets)
        assert names or targets == "-", row
        graph[layer.strip("`")] = frozenset(names)
    return graph


def test_the_architecture_page_draws_the_same_graph():
    assert _documented_graph(ARCHITECTURE.read_text(encoding="utf-8")) == MAY_IMPORT


def test_the_documented_table_is_read_as_written():
    text = (
        "# Page\n\n"
        + TABLE_HEADING
        + "\n\n| layer | may import |\n|---|---|\n| `a` | - |\n| `b` | `a` |\n\n## Next\n| `c` | `a` |\n"
    )
    assert _documented_graph(text) == {"a": frozenset(), "b": frozenset({"a"})}


def test_nothing_imports_the_top_level_name_tui():
    # The wheel installs tui/ as cmr_kb_tui (the name `tui` is another distribution's):
    # inside the app a module imports its siblings relatively, and no module of the
    # project or its tests names `tui`, which an installed cmr-kb does not provide.
    report = _report()
    known = set(report.modules)
    offenders = [
        module for module, path in sorted(report.modules.items()) if "tui" in module_imports(module, path, known)
    ]
    tests = ROOT / "tests"
    offenders += [
        str(path.relative_to(ROOT))
        for path in sorted(tests.rglob("*.py"))
        if "tui" in module_imports("tests." + path.stem, path, known)
    ]
    assert offenders == []


def test_each_allowed_upward_import_is_still_needed():
    # A stale entry would silently permit a future upward import.
    assert _report().allowed_used == set(ALLOWED_UPWARD)


def test_the_two_cycles_of_issue_14_are_gone():
    graph = _report().graph
    assert not graph.has_edge("cmr_kb.inputs", "cmr_kb.kb.toml_lines")
    assert graph.has_edge("cmr_kb.kb.loader", "cmr_kb.inputs")
    assert graph.has_edge("cmr_kb.measure.packet", "cmr_kb.measure.uff")
    assert not graph.has_edge("cmr_kb.measure.uff", "cmr_kb.measure.packet")


def _write(root: Path, files: dict[str, str]) -> None:
    for rel, text in files.items():
        path = root / rel
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(textwrap.dedent(text))


FIXTURE_LAYERS = [
    Layer("base", ("pkg.util",), frozenset({"numpy"})),
    Layer("low", ("pkg.low",)),
    Layer("high", ("pkg.high",)),
    Layer("api", ("pkg",)),
]


def test_the_checker_catches_an_upward_function_level_import_and_a_cycle(tmp_path):
    _write(
        tmp_path / "pkg",
        {
            "__init__.py": "from pkg.high import run\n",
            "util.py": """
            import json
            import numpy as np

            def helper():
                import networkx  # the base layer allows numpy only
                from pkg.low import a  # upward, and hidden in a function
            """,
            "low/__init__.py": "",
            "low/a.py": "from pkg.low.b import f\n",
            "low/b.py": """
            def f():
                from . import a  # closes a cycle a -> b -> a
            """,
            "high/__init__.py": "from pkg.high.run import run\n",
            "high/run.py": """
            from pkg.low import a
            from pkg.util import helper

            def run():
                return a, helper
            """,
            "orphan.py": "",
        },
    )
    report = check_layers({"pkg": tmp_path / "pkg"}, FIXTURE_LAYERS)
    # orphan.py is claimed by the api layer ("pkg" prefix); a module outside all
    # prefixes is reported as unassigned (next test).
    assert report.upward == ["pkg.util (base) imports pkg.low.a (low), a higher layer"]
    assert report.third_party == ["pkg.util (base) imports networkx, which that layer does not allow"]
    assert report.cycles == [["pkg.low.a", "pkg.low.b"]]
    assert report.problems[-1] == "import cycle: pkg.low.a -> pkg.low.b -> pkg.low.a"


def test_the_checker_passes_a_clean_package_and_reports_an_unclaimed_module(tmp_path):
    _write(
        tmp_path / "pkg",
        {
            "__init__.py": "",
            "low/__init__.py": "",
            "low/a.py": "import math\n",
            "high/__init__.py": "",
            "high/run.py": "from pkg.low.a import math\n",
        },
    )
    _write(tmp_path / "extra", {"__init__.py": "from pkg.high import run\n"})
    layers = FIXTURE_LAYERS[1:3]
    assert check_layers({"pkg": tmp_path / "pkg"}, layers).problems == ["pkg: no layer claims this module"]
    report = check_layers({"pkg": tmp_path / "pkg", "extra": tmp_path / "extra"}, FIXTURE_LAYERS)
    assert report.problems == ["extra: no layer claims this module"]


def test_imports_are_resolved_to_modules_including_lazy_importlib_targets(tmp_path):
    _write(
        tmp_path / "pkg",
        {
            "__init__.py": """
            import importlib
            _EXPORTS = {"f": "pkg.m"}

            def __getattr__(name):
                return getattr(importlib.import_module(_EXPORTS[name]), name)
            """,
            "m.py": "",
            "sub/__init__.py": "",
            "sub/n.py": """
            from typing import TYPE_CHECKING
            from .. import m
            if TYPE_CHECKING:
                from pkg.sub import n2
            """,
            "sub/n2.py": "",
        },
    )
    root = tmp_path / "pkg"
    known = {"pkg", "pkg.m", "pkg.sub", "pkg.sub.n", "pkg.sub.n2"}
    assert module_imports("pkg", root / "__init__.py", known) == {"importlib", "pkg.m"}
    assert module_imports("pkg.sub.n", root / "sub" / "n.py", known) == {"typing", "pkg.m", "pkg.sub.n2"}


def test_the_checker_reports_an_import_the_graph_does_not_allow_even_downward(tmp_path):
    # high may import mid only: its import of low is downward in the order, and still
    # forbidden; mid's import of low is allowed; the exception names one module pair.
    _write(
        tmp_path / "pkg",
        {
            "__init__.py": "",
            "low.py": "",
            "mid.py": "from pkg import low\n",
            "high/__init__.py": "",
            "high/a.py": """
            from pkg import mid

            def f():
                from pkg import low  # inside a function, still an import
            """,
            "high/b.py": "import pkg.low\n",
        },
    )
    layers = [
        Layer("low", ("pkg.low",)),
        Layer("mid", ("pkg.mid",)),
        Layer("high", ("pkg.high",)),
        Layer("api", ("pkg",)),
    ]
    graph = {"low": set(), "mid": {"low"}, "high": {"mid"}, "api": set()}
    report = check_layers({"pkg": tmp_path / "pkg"}, layers, {("pkg.high.b", "pkg.low"): "the test's exception"}, graph)
    assert report.forbidden == ["pkg.high.a (high) imports pkg.low (low): high may not import low"]
    assert report.problems == report.forbidden
    assert report.layer_edges == {("mid", "low"), ("high", "mid")}
    assert report.allowed_used == {("pkg.high.b", "pkg.low")}
    with pytest.raises(ValueError, match=r"unknown layers \['nowhere'\], layers without an entry \['api'\]"):
        check_layers({"pkg": tmp_path / "pkg"}, layers, may_import={"low": {"nowhere"}, "mid": set(), "high": set()})
