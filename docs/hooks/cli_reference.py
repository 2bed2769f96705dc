"""mkdocs hook: the command-line reference, generated from cmr-kb's own argparse parser.

A page that holds the line ``<!-- cli-reference -->`` gets, in its place, one section per
command and subcommand of :func:`cmr_kb.cli.build_parser`, each with the help text the
command prints for ``--help``. The reference therefore cannot drift from the parser;
``tests/test_docs.py`` checks that it names every subcommand.
"""

from __future__ import annotations

import argparse
import os
from collections.abc import Iterator

MARKER = "<!-- cli-reference -->"
#: The help is wrapped at this width, whatever terminal builds the site.
WIDTH = "100"


def _children(parser: argparse.ArgumentParser) -> list[tuple[str, argparse.ArgumentParser]]:
    # cmr-kb's parsers record the subcommands they make (cmr_kb.cli.common.Parser).
    return list(getattr(parser, "subcommands", {}).items())


def commands(
    parser: argparse.ArgumentParser | None = None, path: tuple[str, ...] = ()
) -> Iterator[tuple[tuple[str, ...], argparse.ArgumentParser]]:
    """Every (command path, parser), the top-level ``cmr-kb`` first, depth first."""
    if parser is None:
        from cmr_kb.cli import build_parser

        parser = build_parser()
    yield path, parser
    for name, child in _children(parser):
        yield from commands(child, (*path, name))


def render() -> str:
    """The Markdown of the whole reference."""
    saved = os.environ.get("COLUMNS")
    os.environ["COLUMNS"] = WIDTH
    try:
        parts = []
        for path, parser in commands():
            title = " ".join(("cmr-kb", *path))
            level = "#" * min(2 + len(path), 4)
            help_text = parser.format_help().rstrip()
            parts.append(f"{level} `{title}`\n\n```text\n{help_text}\n```\n")
        return "\n".join(parts)
    finally:
        if saved is None:
            os.environ.pop("COLUMNS", None)
        else:
            os.environ["COLUMNS"] = saved


def on_page_markdown(markdown: str, page, config, files) -> str:  # noqa: ANN001 (mkdocs' hook signature)
    if MARKER in markdown:
        markdown = markdown.replace(MARKER, render())
    return markdown
