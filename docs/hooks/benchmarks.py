"""mkdocs hook: the performance page's latest run, rendered from the recorded benchmark JSON.

``docs/tools/record_benchmarks.py`` runs each benchmark once as CI runs it and writes
``docs/benchmarks/NAME.json``: the command, where and when it was measured, and the
benchmark's own JSON. This hook replaces ``<!-- benchmarks -->`` with one section per file.
Nothing here runs a benchmark: the figures are those of the recorded run, and the page says
on which machine and at which load they were measured.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[2]
FOLDER = ROOT / "docs" / "benchmarks"
MARKER = "<!-- benchmarks -->"


def _fmt(value: Any) -> str:
    if isinstance(value, bool) or value is None:
        return str(value).lower() if value is not None else "null"
    if isinstance(value, float):
        return f"{value:.4g}"
    if isinstance(value, (list, dict)) and not value:
        return "none"
    if isinstance(value, list):
        return (
            ", ".join(_fmt(v) for v in value)
            if all(not isinstance(v, (dict, list)) for v in value)
            else f"({len(value)} entries)"
        )
    return str(value).replace("|", "\\|").replace("\n", " ")


def _scalar(value: Any) -> bool:
    return not isinstance(value, (dict, list)) or (
        isinstance(value, list) and all(not isinstance(v, (dict, list)) for v in value)
    )


def _flat(row: dict[str, Any], prefix: str = "") -> dict[str, Any]:
    out: dict[str, Any] = {}
    for key, value in row.items():
        if isinstance(value, dict):
            out.update(_flat(value, f"{prefix}{key}."))
        else:
            out[f"{prefix}{key}"] = value
    return out


def _table(rows: list[dict[str, Any]], first: str | None = None) -> str:
    rows = [_flat(r) for r in rows]
    columns: list[str] = []
    for row in rows:
        columns += [c for c in row if c not in columns and _scalar(row[c])]
    if first is not None:
        columns = [first] + [c for c in columns if c != first]
    lines = ["| " + " | ".join(columns) + " |", "|" + "---|" * len(columns)]
    lines += ["| " + " | ".join(_fmt(r.get(c, "")) for c in columns) + " |" for r in rows]
    return "\n".join(lines) + "\n"


def _render(obj: Any, path: str) -> str:
    """Markdown for one JSON value: key/value tables, a table for lists of records and for
    records of records with the same shape, recursing into the rest."""
    if isinstance(obj, list):
        if obj and all(isinstance(v, dict) for v in obj):
            return _table(obj)
        return f"{_fmt(obj)}\n"
    if not isinstance(obj, dict) or not obj:
        return f"{_fmt(obj)}\n"
    parts = []
    scalars = {k: v for k, v in obj.items() if _scalar(v)}
    if scalars:
        parts.append("| field | value |\n|---|---|\n" + "".join(f"| `{k}` | {_fmt(v)} |\n" for k, v in scalars.items()))
    for key, value in obj.items():
        if key in scalars:
            continue
        label = f"{path}.{key}" if path else key
        if (
            isinstance(value, dict)
            and value
            and all(isinstance(v, dict) and all(_scalar(x) for x in v.values()) for v in value.values())
        ):
            parts.append(f"**`{label}`**\n\n" + _table([{"": k, **v} for k, v in value.items()], first=""))
        else:
            parts.append(f"**`{label}`**\n\n" + _render(value, label))
    return "\n".join(parts)


def render_one(data: dict[str, Any]) -> str:
    m = data["measured_on"]
    versions = ", ".join(f"{k} {v}" for k, v in m.get("versions", {}).items() if v)
    head = (
        f"### {data['benchmark']}\n\n`{data['command']}`\n\n"
        f"Measured {m['date']} on {m['cores']} cores ({m['processor']}, {m['machine']}, "
        f"{m['system']}), load average {m['load_average_before']} before and "
        f"{m['load_average_after']} after; Python {m['python']}; {versions}.\n\n"
    )
    return head + _render(data["result"], "")


def render(folder: Path = FOLDER) -> str:
    files = sorted(folder.glob("*.json"))
    if not files:
        return "No benchmark has been recorded yet: run `python docs/tools/record_benchmarks.py`.\n"
    return "\n".join(render_one(json.loads(f.read_text())) for f in files)


def on_page_markdown(markdown: str, page, config, files) -> str:  # noqa: ANN001 (mkdocs' hook signature)
    if MARKER in markdown:
        markdown = markdown.replace(MARKER, render())
    return markdown
