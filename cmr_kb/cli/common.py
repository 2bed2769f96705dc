"""What every command module shares: the parser class, option types, the knowledge file, output.

Option values are checked where argparse converts them (``type=``).  A type that
:func:`option` makes raises :class:`OptionError`, a project error argparse lets through
(it handles only ``ArgumentTypeError``, ``TypeError`` and ``ValueError``), so the
message is printed as every other user mistake: ``cmr-kb: --r: ...``, exit 2.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path
from typing import TYPE_CHECKING, Any, Callable, NoReturn, TypeVar

from cmr_kb.errors import CmrKbError, shorten_quotes

if TYPE_CHECKING:
    from cmr_kb.kb import KnowledgeBase

__all__ = [
    "EXIT_USER_ERROR",
    "Parser",
    "Commands",
    "OptionError",
    "option",
    "positive_number",
    "whole_number",
    "whole_between",
    "HelpFormatter",
    "knowledge_ref",
    "kb_option",
    "knowledge_path",
    "load_kb",
    "shipped_names",
    "print_json",
    "write_json",
    "progress",
    "warn",
]

EXIT_USER_ERROR = 2

T = TypeVar("T")


class OptionError(CmrKbError):
    """A bad option value, already named (``--r: ...``); not a ValueError, so argparse passes it on."""


def option(name: str, convert: Callable[[str], T]) -> Callable[[str], T]:
    """argparse type: ``convert``, its refusal (a project error or ValueError) prefixed by ``name``."""

    def parse(text: str) -> T:
        try:
            return convert(text)
        except OptionError:
            raise
        except (CmrKbError, ValueError) as exc:
            raise OptionError(f"{name}: {exc}") from None

    parse.__name__ = name.lstrip("-").replace("-", "_")
    return parse


def positive_number(text: str) -> float:
    """argparse type: a positive finite number (inf, nan, 0 and negatives are refused)."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, not {text!r}") from None
    if not (math.isfinite(value) and value > 0):
        raise argparse.ArgumentTypeError(f"must be a positive finite number, not {text}")
    return value


def whole_number(low: int, high: int | None, meaning: str) -> Callable[[str], int]:
    """argparse type: a whole number in [low, high] (high None: no upper bound)."""

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected a whole number, not {text!r}") from None
        if value < low or (high is not None and value > high):
            raise argparse.ArgumentTypeError(f"must be {meaning}, not {text}")
        return value

    return parse


def whole_between(low: int, high: int | None, message: str) -> Callable[[str], int]:
    """argparse type: a whole number in [low, high] (high None: no upper bound), else ``message``."""

    def parse(text: str) -> int:
        value = int(text)  # not a whole number: argparse says so ("invalid int value")
        if value < low or (high is not None and value > high):
            raise OptionError(message)
        return value

    return parse


class HelpFormatter(argparse.HelpFormatter):
    """Adds "(default: X)" to an option whose help does not already say its default."""

    def _get_help_string(self, action: argparse.Action) -> str:
        text = action.help or ""
        default = action.default
        if (
            not action.option_strings
            or "default" in text
            or default is None
            or default is False
            or default is argparse.SUPPRESS
            or default == []
            or action.nargs == 0
        ):
            return text
        return f"{text} (default: %(default)s)".strip()


class Parser(argparse.ArgumentParser):
    """argparse, with a usage error said in one line (exit 2) and its subcommands by name.

    ``subcommands``: the parsers :meth:`commands` made, by command name (for the help
    of a command group given without its action, and the generated reference).
    """

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        kwargs.setdefault("formatter_class", HelpFormatter)
        super().__init__(*args, **kwargs)
        self.subcommands: dict[str, Parser] = {}

    def error(self, message: str) -> NoReturn:
        self.exit(EXIT_USER_ERROR, f"{self.prog}: {shorten_quotes(message)} (see {self.prog} --help)\n")

    def commands(self, dest: str, metavar: str) -> Commands:
        """The subcommands of this parser, stored in ``dest`` (not required: a bare group prints its help)."""
        return Commands(self, dest, metavar)


class Commands:
    """Adds subcommand parsers to a :class:`Parser` and records each in its ``subcommands``."""

    def __init__(self, parser: Parser, dest: str, metavar: str) -> None:
        self._parser = parser
        self._action = parser.add_subparsers(dest=dest, metavar=metavar)

    def add(self, name: str, help: str, **kwargs: Any) -> Parser:
        """A new subcommand ``name`` with its one-line ``help``."""
        child = self._action.add_parser(name, help=help, **kwargs)
        assert isinstance(child, Parser)  # add_subparsers makes children of the parent's class
        self._parser.subcommands[name] = child
        return child


def knowledge_ref(text: str) -> Path:
    """``--kb``: a path as given, or the shipped knowledge file of that name (``lab_beams``)."""
    from cmr_kb.kb.paths import shipped_data_dir

    path = Path(text)
    if path.exists() or path.suffix or len(path.parts) != 1:
        return path
    shipped = shipped_data_dir("knowledge", "beams.toml") / f"{text}.toml"
    return shipped if shipped.is_file() else path


def shipped_names(folder: str, marker: str) -> str:
    """The shipped input files of ``folder`` (scenarios, campaigns) by name, for the help."""
    from cmr_kb.kb.paths import shipped_data_dir
    from cmr_kb.kb.paths import shipped_names as names

    return ", ".join(names(shipped_data_dir(folder, f"{marker}.toml")))


def kb_option(parser: argparse.ArgumentParser, top: bool = False) -> None:
    """``--kb PATH``, on the top parser and on each command that reads a knowledge file."""
    # On the top parser it sets the default; on subcommands SUPPRESS keeps an
    # earlier `cmr-kb --kb X sub` from being reset by the subparser.
    parser.add_argument(
        "--kb",
        metavar="PATH",
        type=knowledge_ref,
        default=None if top else argparse.SUPPRESS,
        help=f"knowledge file, or a shipped one by name ({shipped_names('knowledge', 'beams')}; default: beams)",
    )


def knowledge_path(args: argparse.Namespace) -> Path:
    """The knowledge file the command reads: ``--kb``, else the shipped default."""
    from cmr_kb.kb import default_knowledge_path

    return args.kb if args.kb is not None else default_knowledge_path()


def load_kb(args: argparse.Namespace) -> KnowledgeBase:
    """The knowledge base of ``--kb`` (or the shipped default)."""
    from cmr_kb.kb import load_knowledge

    return load_knowledge(knowledge_path(args))


def print_json(data: Any) -> None:
    """Print ``data`` as JSON, with null where a number is infinite or NaN (JSON has neither)."""
    from cmr_kb.inputs import json_ready

    print(json.dumps(json_ready(data), indent=2, allow_nan=False))


def write_json(path: Path, data: Any) -> None:
    """Write ``data`` as indented JSON to ``path``, atomically."""
    from cmr_kb.inputs import atomic_output

    with atomic_output(path) as tmp:
        tmp.write_text(json.dumps(data, indent=2) + "\n", encoding="utf-8")


def progress(label: str) -> Callable[[int, int], None]:
    """A progress callback that rewrites one stderr line: 'label 3/12'."""

    def report(done: int, total: int) -> None:
        print(f"\r{label} {done}/{total}", end="", file=sys.stderr, flush=True)

    return report


def warn(warnings: list[str]) -> None:
    """Each warning as one ``warning:`` line on stderr."""
    for warning in warnings:
        print(f"warning: {warning}", file=sys.stderr)
