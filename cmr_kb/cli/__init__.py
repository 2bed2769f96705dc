"""The ``cmr-kb`` command.  Thin: it parses arguments, calls the library, prints.

One module per command group (:mod:`~cmr_kb.cli.kb`, :mod:`~cmr_kb.cli.measure`,
:mod:`~cmr_kb.cli.identify`, :mod:`~cmr_kb.cli.design`, :mod:`~cmr_kb.cli.rules`,
:mod:`~cmr_kb.cli.loop`), each adding its parsers and holding its handlers; the
handlers import the library where they use it, so that ``--help`` stays fast.

Every user mistake (missing file, malformed knowledge file or packet, unknown
frame) ends with one line per problem on stderr and exit code 2.
"""

from __future__ import annotations

import argparse
import sys
import warnings
from typing import Sequence, TextIO

from cmr_kb import __version__
from cmr_kb.cli import design, identify, kb, loop, measure, rules
from cmr_kb.cli.common import EXIT_USER_ERROR, Parser, kb_option
from cmr_kb.errors import CmrKbError, InputFormatError, KnowledgeFileError, PacketError, shorten_quotes
from cmr_kb.inputs import internal_error_line, os_error_line

__all__ = ["main", "build_parser", "EXIT_USER_ERROR", "EXIT_INTERNAL_ERROR", "EXIT_INTERRUPTED"]

#: An internal error (a bug in cmr-kb, not the user's input); an interrupt (128 + SIGINT).
EXIT_INTERNAL_ERROR = 70
EXIT_INTERRUPTED = 130

#: Commands that read no knowledge file: a --kb before them is refused, not ignored.
_WITHOUT_KB = ("frf", "modal", "rules", "log")


def build_parser() -> Parser:
    """The argument parser of ``cmr-kb``; each command's parser is in its ``subcommands``."""
    parser = Parser(
        prog="cmr-kb",
        description="Controller model replacement for flexible structures: knowledge base, "
        "model search, identification.",
    )
    parser.add_argument("--version", action="version", version=f"%(prog)s {__version__}")
    parser.add_argument("--debug", action="store_true", help="on an internal error (a bug), show its Python traceback")
    kb_option(parser, top=True)
    # Not required: a bare `cmr-kb` (or `cmr-kb kb`) prints its help (see main).
    sub = parser.commands("command", "COMMAND")
    kb.add_parsers(sub)
    kb.add_modes_parser(sub)
    measure.add_parsers(sub)
    identify.add_parsers(sub)
    design.add_parsers(sub)
    rules.add_parsers(sub)
    loop.add_parsers(sub)
    rules.add_log_parsers(sub)
    loop.add_tui_parser(sub)
    return parser


def _show_warning(
    message: Warning | str,
    category: type[Warning],
    filename: str,
    lineno: int,
    file: TextIO | None = None,
    line: str | None = None,
) -> None:
    """The library's own warnings (a torn log line left out) as one ``warning:`` line on stderr;
    any other warning as Python shows it."""
    if category.__module__.startswith("cmr_kb"):
        print(f"warning: {message}", file=sys.stderr)
    else:
        sys.stderr.write(warnings.formatwarning(message, category, filename, lineno, line))


def main(argv: Sequence[str] | None = None) -> int:
    """Run ``cmr-kb``; returns the exit code."""
    parser = build_parser()
    args: argparse.Namespace | None = None
    try:
        with warnings.catch_warnings():
            warnings.showwarning = _show_warning
            # Inside the guard: an option's type refuses a bad value with a project error.
            args = parser.parse_args(argv)
            return _dispatch(parser, args)
    except (KnowledgeFileError, PacketError, InputFormatError) as exc:
        for problem in exc.problems:
            print(str(problem), file=sys.stderr)
        return EXIT_USER_ERROR
    except CmrKbError as exc:
        print(f"cmr-kb: {shorten_quotes(str(exc))}", file=sys.stderr)
        return EXIT_USER_ERROR
    except BrokenPipeError:
        return 0
    except KeyboardInterrupt:
        return EXIT_INTERRUPTED
    except OSError as exc:
        # The file system refused: an unreadable file, a symlink loop, a directory where a
        # file is expected, a full disk. The user's to fix, so one located line.
        print(os_error_line(exc), file=sys.stderr)
        return EXIT_USER_ERROR
    except Exception as exc:  # noqa: BLE001 - the last guard: a bug, said in one line
        if getattr(args, "debug", False):
            raise
        print(internal_error_line(exc), file=sys.stderr)
        return EXIT_INTERNAL_ERROR


def _dispatch(parser: Parser, args: argparse.Namespace) -> int:
    """Run the handler the command's parser names (``set_defaults(func=...)``)."""
    if args.command in _WITHOUT_KB and getattr(args, "kb", None) is not None:
        print(f"cmr-kb: --kb: `{args.command}` does not read a knowledge file", file=sys.stderr)
        return EXIT_USER_ERROR
    handler = getattr(args, "func", None)
    if handler is None:
        # A bare `cmr-kb` or `cmr-kb kb` asks what there is: the help, exit 0 (as pip does).
        # argparse's own reaction to a missing subcommand is a usage error, exit 2.
        (parser.subcommands[args.command] if args.command else parser).print_help()
        return 0
    return int(handler(args))


if __name__ == "__main__":
    sys.exit(main())
