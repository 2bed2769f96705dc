"""mkdocs hook: expands ``<!-- api-modules: ... -->`` into mkdocstrings blocks, one per module.

Tokens are module names (``cmr_kb.errors``), a package with ``.*`` for the package and
every public module in it (found on disk, so a new module is documented without editing
the page), and ``-PATTERN`` to leave out modules whose last name matches (fnmatch).
mkdocstrings then renders each ``::: module`` from its docstrings.
"""

from __future__ import annotations

import fnmatch
import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
MARKER = re.compile(r"<!-- api-modules: (.*?) -->")


def modules(spec: str) -> list[str]:
    """The modules a marker names, in order."""
    names: list[str] = []
    excluded = [t[1:] for t in spec.split() if t.startswith("-")]
    for token in spec.split():
        if token.startswith("-"):
            continue
        if token.endswith(".*"):
            package = token[:-2]
            folder = ROOT.joinpath(*package.split("."))
            names.append(package)
            names += [f"{package}.{p.stem}" for p in sorted(folder.glob("*.py")) if not p.stem.startswith("_")]
        else:
            names.append(token)
    return [n for n in names if not any(fnmatch.fnmatch(n.rsplit(".", 1)[-1], pattern) for pattern in excluded)]


def _block(name: str) -> str:
    # A package's page entry is its docstring; its names are documented once, in the
    # module that defines them (a package re-exports them).
    if (ROOT.joinpath(*name.split(".")) / "__init__.py").exists():
        return f"::: {name}\n    options:\n      members: false"
    return f"::: {name}"


def _blocks(match: re.Match[str]) -> str:
    return "\n\n".join(_block(name) for name in modules(match.group(1)))


def on_page_markdown(markdown: str, page, config, files) -> str:  # noqa: ANN001 (mkdocs' hook signature)
    return MARKER.sub(_blocks, markdown)
