"""The shape of the CLI package: small modules over the library, argparse through its public API."""

import re
from pathlib import Path

from cmr_kb.cli import build_parser

CLI = Path(__file__).resolve().parents[1] / "cmr_kb" / "cli"


def test_each_command_module_is_small():
    sizes = {p.name: len(p.read_text(encoding="utf-8").splitlines()) for p in CLI.glob("*.py")}
    assert len(sizes) >= 6 and max(sizes.values()) <= 400, sizes


def test_no_private_argparse_names():
    used = {
        p.name: re.findall(r"\._actions\b|_SubParsersAction", p.read_text(encoding="utf-8")) for p in CLI.glob("*.py")
    }
    assert {name: hits for name, hits in used.items() if hits} == {}


def test_the_parser_records_every_subcommand_argparse_knows():
    # argparse's choices are the independent reference here (a test may read them).
    def walk(parser, path=()):
        yield path, set(parser.subcommands)
        for name, child in parser.subcommands.items():
            yield from walk(child, (*path, name))

    for path, names in walk(build_parser()):
        parser = build_parser()
        for part in path:
            parser = parser.subcommands[part]
        known = set()
        for action in parser._actions:
            known |= set(getattr(action, "choices", None) or {}) if action.dest.endswith("command") else set()
        assert names == known, path
