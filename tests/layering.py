"""A static checker of the project's import layers, used by ``tests/test_layers.py``.

It reads every module of the given packages with :mod:`ast` (nothing is
imported), records each import -- at module level, inside functions, under
``if TYPE_CHECKING:``, and string targets of ``importlib.import_module`` or of
the project's lazy exports (``cmr_kb.lazy.load_export``) -- as an edge of a
module graph, and reports

- an import from one layer into another that the graph of allowed imports
  (``may_import``) does not list, or, without that graph, into a higher layer,
- a module that no layer claims (so a new module must be placed),
- a third-party import that a layer does not allow,
- every import cycle, found with networkx on the module graph.

Importing ``a.b.c`` also runs ``a/__init__`` and ``a/b/__init__``; those
implicit parent imports are not edges (every module would be in a cycle with
its package), but an explicit ``import a`` or ``from a.b import name`` is.
"""

from __future__ import annotations

import ast
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Collection, Mapping

import networkx as nx

__all__ = ["Layer", "LayerReport", "check_layers", "module_imports"]


@dataclass(frozen=True)
class Layer:
    """One layer: the module prefixes it owns and the third-party packages it may import.

    ``third_party=None`` allows any third-party package.
    """

    name: str
    prefixes: tuple[str, ...]
    third_party: frozenset[str] | None = None


@dataclass
class LayerReport:
    """What :func:`check_layers` found; empty lists when the layers hold."""

    modules: dict[str, Path] = field(default_factory=dict)
    upward: list[str] = field(default_factory=list)
    forbidden: list[str] = field(default_factory=list)
    unassigned: list[str] = field(default_factory=list)
    third_party: list[str] = field(default_factory=list)
    cycles: list[list[str]] = field(default_factory=list)
    allowed_used: set[tuple[str, str]] = field(default_factory=set)
    #: (importing layer, imported layer) for every import between two layers.
    layer_edges: set[tuple[str, str]] = field(default_factory=set)
    graph: nx.DiGraph = field(default_factory=nx.DiGraph)

    @property
    def problems(self) -> list[str]:
        """One line per problem."""
        return (
            self.upward
            + self.forbidden
            + [f"{m}: no layer claims this module" for m in self.unassigned]
            + self.third_party
            + [f"import cycle: {' -> '.join(c + c[:1])}" for c in self.cycles]
        )


def _module_name(root_name: str, root: Path, path: Path) -> str:
    parts = [root_name, *path.relative_to(root).with_suffix("").parts]
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def _discover(roots: dict[str, Path]) -> dict[str, Path]:
    modules = {}
    for name, root in roots.items():
        for path in sorted(root.rglob("*.py")):
            modules[_module_name(name, root, path)] = path
    return modules


def module_imports(module: str, path: Path, known: set[str]) -> set[str]:
    """Every module that ``module`` (read from ``path``) imports, anywhere in its body.

    Project targets are resolved to the deepest known module (``from p.m import f``
    gives ``p.m``; ``from p import m`` gives ``p.m`` when ``p.m`` is a module);
    other imports are returned as their top-level package name.
    """
    tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
    is_package = path.name == "__init__.py"
    package = module if is_package else module.rpartition(".")[0]
    targets: set[str] = set()

    def deepest(name: str) -> str:
        while name and name not in known:
            name = name.rpartition(".")[0]
        return name

    def add(name: str) -> None:
        if not name:
            return
        found = deepest(name)
        targets.add(found if found else name.split(".")[0])

    uses_import_module = False
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for alias in node.names:
                add(alias.name)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                base = base[: len(base) - (node.level - 1)]
                origin = ".".join(base + ([node.module] if node.module else []))
            else:
                origin = node.module or ""
            for alias in node.names:
                sub = f"{origin}.{alias.name}"
                add(sub if sub in known else origin)
        elif (
            isinstance(node, ast.Attribute)
            and node.attr == "import_module"
            or isinstance(node, ast.Name)
            and node.id in ("import_module", "__import__", "load_export")
        ):
            uses_import_module = True
    if uses_import_module:
        # Lazy loading through importlib (or cmr_kb.lazy.load_export, which calls it with
        # the package's table) names its targets as strings.
        for node in ast.walk(tree):
            if isinstance(node, ast.Constant) and isinstance(node.value, str) and node.value in known:
                targets.add(node.value)
    targets.discard(module)
    return targets


def _layer_of(module: str, layers: list[Layer]) -> int | None:
    best, best_len = None, -1
    for i, layer in enumerate(layers):
        for prefix in layer.prefixes:
            if (module == prefix or module.startswith(prefix + ".")) and len(prefix) > best_len:
                best, best_len = i, len(prefix)
    return best


def check_layers(
    roots: dict[str, Path],
    layers: list[Layer],
    allowed: dict[tuple[str, str], str] | None = None,
    may_import: Mapping[str, Collection[str]] | None = None,
) -> LayerReport:
    """Check the packages in ``roots`` (import name -> folder) against ``layers``, lowest first.

    ``may_import`` maps each layer's name to the other layers it may import (its own it
    always may); without it, a layer may import every layer listed before it.
    ``allowed`` maps an (importer, imported) module pair to the reason it may break
    that rule; such an edge is still part of the cycle check.
    """
    allowed = allowed or {}
    if may_import is not None:
        unknown = (set(may_import) | {t for ts in may_import.values() for t in ts}) - {layer.name for layer in layers}
        missing = {layer.name for layer in layers} - set(may_import)
        if unknown or missing:
            raise ValueError(f"may_import: unknown layers {sorted(unknown)}, layers without an entry {sorted(missing)}")
    report = LayerReport(modules=_discover(roots))
    known = set(report.modules)
    stdlib = set(sys.stdlib_module_names) | {"__future__"}
    graph = report.graph
    graph.add_nodes_from(known)
    for module, path in sorted(report.modules.items()):
        here = _layer_of(module, layers)
        if here is None:
            report.unassigned.append(module)
        for target in sorted(module_imports(module, path, known)):
            if target in known:
                graph.add_edge(module, target)
                there = _layer_of(target, layers)
                if here is None or there is None or there == here:
                    continue
                source, dest = layers[here].name, layers[there].name
                if may_import is None:
                    ok = there < here
                else:
                    ok = dest in may_import[source]
                if ok:
                    report.layer_edges.add((source, dest))
                    continue
                if (module, target) in allowed:
                    report.allowed_used.add((module, target))
                    continue
                if may_import is None:
                    report.upward.append(f"{module} ({source}) imports {target} ({dest}), a higher layer")
                else:
                    report.forbidden.append(
                        f"{module} ({source}) imports {target} ({dest}): {source} may not import {dest}"
                    )
            elif here is not None and target not in stdlib:
                permitted = layers[here].third_party
                if permitted is not None and target not in permitted:
                    report.third_party.append(
                        f"{module} ({layers[here].name}) imports {target}, which that layer does not allow"
                    )
    report.cycles = sorted((sorted_cycle(c) for c in nx.simple_cycles(graph)), key=lambda c: (len(c), c))
    return report


def sorted_cycle(cycle: list[str]) -> list[str]:
    """The cycle rotated to start at its smallest module name, for stable messages."""
    start = cycle.index(min(cycle))
    return cycle[start:] + cycle[:start]
