"""mkdocs hook: ``<!-- include: PATH -->`` is replaced by the file at PATH, relative to the
repository root, so that a page can show a file kept outside docs/ (CHANGELOG.md) without
a copy that could drift. The included file's first heading is kept."""

from __future__ import annotations

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
MARKER = re.compile(r"<!-- include: (\S+) -->")


def on_page_markdown(markdown: str, page, config, files) -> str:  # noqa: ANN001 (mkdocs' hook signature)
    return MARKER.sub(lambda m: (ROOT / m.group(1)).read_text(encoding="utf-8"), markdown)
