"""The README and the documentation site: the README stays short, links resolve, the CLI
reference covers the parser, and the site builds without warnings."""

import argparse
import importlib.util
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

from cmr_kb.cli import build_parser

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"

# [text](target) and ![alt](target); code spans and fenced blocks are removed first.
LINK = re.compile(r"!?\[[^\]]*\]\(([^)\s]+)(?:\s+\"[^\"]*\")?\)")
FENCE = re.compile(r"^(```|~~~).*?^\1", re.S | re.M)
CODE = re.compile(r"`[^`\n]*`")


def _pages() -> list[Path]:
    return [ROOT / "README.md", ROOT / "CHANGELOG.md", *sorted(DOCS.rglob("*.md"))]


def _links(path: Path) -> list[str]:
    text = CODE.sub("", FENCE.sub("", path.read_text(encoding="utf-8")))
    # Indented code blocks (four spaces after a blank line) hold commands, not links.
    text = "\n".join(line for line in text.splitlines() if not line.startswith("    "))
    return LINK.findall(text)


def _load_hook(name: str):
    spec = importlib.util.spec_from_file_location(f"docs_hook_{name}", DOCS / "hooks" / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_the_readme_is_at_most_200_lines_and_keeps_the_test_command():
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    assert len(text.splitlines()) <= 200
    # .ci/run runs "the README's test command"; the two set-up commands stay too.
    for command in (
        "pip install '.[test]' && python -m pytest -n auto",
        "pip install . && cmr-kb run",
        "pip install . && cmr-kb identify examples/clmass_packet.toml",
    ):
        assert command in text


def test_every_relative_link_in_the_readme_and_the_docs_resolves():
    broken = []
    checked = 0
    for page in _pages():
        for target in _links(page):
            if re.match(r"^[a-z][a-z0-9+.-]*:", target) or target.startswith("#"):
                continue
            path = target.split("#", 1)[0]
            checked += 1
            if not (page.parent / path).exists():
                broken.append(f"{page.relative_to(ROOT)}: {target}")
    assert checked > 50
    assert broken == []


def _walk(parser: argparse.ArgumentParser, path: tuple[str, ...] = ()):
    yield path
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for name, child in action.choices.items():
                yield from _walk(child, (*path, name))


def test_the_cli_reference_covers_every_subcommand_of_the_parser():
    assert "<!-- cli-reference -->" in (DOCS / "reference" / "cli.md").read_text(encoding="utf-8")
    rendered = _load_hook("cli_reference").render()
    paths = list(_walk(build_parser()))
    assert len(paths) > 20
    missing = [" ".join(p) for p in paths if f"`{' '.join(('cmr-kb', *p))}`" not in rendered]
    assert missing == []
    # Each command's own usage line is in its section (the help the parser prints).
    assert "usage: cmr-kb kb check" in rendered and "usage: cmr-kb run" in rendered


# The build runs this interpreter's mkdocs (`python -m mkdocs`): an mkdocs elsewhere on PATH
# does not count.
@pytest.mark.skipif(
    importlib.util.find_spec("mkdocs") is None,
    reason="mkdocs is not installed for this interpreter (pip install '.[docs]')",
)
def test_the_site_builds_without_warnings(tmp_path):
    env = {**os.environ, "NO_MKDOCS_2_WARNING": "1"}
    done = subprocess.run(
        [sys.executable, "-m", "mkdocs", "build", "--strict", "--site-dir", str(tmp_path / "site")],
        cwd=ROOT,
        env=env,
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert done.returncode == 0, done.stderr[-4000:]
    assert (tmp_path / "site" / "reference" / "cli" / "index.html").exists()
    assert (tmp_path / "site" / "performance" / "index.html").exists()
