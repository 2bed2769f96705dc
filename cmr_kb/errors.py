"""The project's exception hierarchy.

Every error a user can cause derives from :class:`CmrKbError` and also from the
built-in exception that matches it, so callers may catch either::

    CmrKbError
    ├── KnowledgeFileError (ValueError)     malformed or invalid knowledge file
    ├── PacketError (ValueError)            malformed modal data packet
    ├── InputFormatError (ValueError)       another input file (identified model) malformed
    ├── InputFileNotFoundError (FileNotFoundError)
    ├── UnknownFrameError (LookupError)     a frame name not in the knowledge base
    ├── ModelError (ValueError)             a model that cannot be built or solved
    ├── DesignError (ValueError)            a control design whose assumptions fail
    │   └── NotStabilizableError            no stabilizing output-feedback gain was found
    ├── InvalidArgumentError (ValueError)   an argument a library function does not accept
    └── RuleLoopError (RuntimeError)        the monitor's rules did not settle

KnowledgeFileError, PacketError and InputFormatError share the base
:class:`LocatedError`: one or more problems, each with its file and line.

Each carries the context a user needs (file, line, frame, slot) and formats
itself as ``file:line: message`` so the CLI can print it on one line.
"""

from __future__ import annotations

import re
from pathlib import Path

__all__ = [
    "QUOTE_LIMIT",
    "shorten_quotes",
    "CmrKbError",
    "KnowledgeFileError",
    "PacketError",
    "InputFormatError",
    "InputFileNotFoundError",
    "UnknownFrameError",
    "ModelError",
    "DesignError",
    "NotStabilizableError",
    "InvalidArgumentError",
    "RuleLoopError",
    "LocatedError",
    "Problem",
]


class CmrKbError(Exception):
    """Root of every error the project raises on purpose.

    A message's quoted inputs are cut to about QUOTE_LIMIT characters (see
    :func:`shorten_quotes`), wherever the message is shown: CLI, TUI or a log.
    """

    def __init__(self, *args: object):
        super().__init__(*(shorten_quotes(a) if isinstance(a, str) else a for a in args))


#: Characters of a user's input that a message quotes at most (a 100,000-character frame
#: name must not be echoed whole).
QUOTE_LIMIT = 80

# A quoted input is taken without white space: a pattern with spaces could run from the
# closing quote of one input to the opening quote of the next.
# A path (it holds "/") is a location, not an input to shorten.
_QUOTED = re.compile(
    r"""'[^'\s/\\]{%d,}'|"[^"\s/\\]{%d,}"|[^\s'"/\\]{%d,}""" % (QUOTE_LIMIT + 1, QUOTE_LIMIT + 1, 2 * QUOTE_LIMIT + 1)
)
#: A whole message is cut beyond this (an input with spaces in it, quoted whole).
MESSAGE_LIMIT = 1000


def shorten_quotes(message: str) -> str:
    """``message`` with every quoted input longer than QUOTE_LIMIT characters (and every
    unquoted run longer than twice that, such as a number of thousands of digits) cut,
    saying how long it was."""

    def cut(match: re.Match[str]) -> str:
        text = match.group(0)
        quote = text[0] if text[0] in "'\"" else ""
        inner = text[1:-1] if quote else text
        keep = QUOTE_LIMIT - 20
        return f"{quote}{inner[:keep]}...{quote} ({len(inner)} characters)"

    message = _QUOTED.sub(cut, message)
    if len(message) > MESSAGE_LIMIT:
        message = f"{message[: MESSAGE_LIMIT - 40]}... (message cut at {MESSAGE_LIMIT - 40} characters)"
    return message


class Problem:
    """One located problem in an input file.

    Parameters
    ----------
    message : str
        What is wrong, naming the frame and slot where there is one.
    file : str or Path, optional
        The file that holds the problem.
    line : int, optional
        1-based line number in ``file``.
    """

    __slots__ = ("message", "file", "line")

    def __init__(self, message: str, file: str | Path | None = None, line: int | None = None):
        self.message = shorten_quotes(message)
        self.file = str(file) if file is not None else None
        self.line = line

    def __str__(self) -> str:
        where = self.file or "<input>"
        if self.line is not None:
            where = f"{where}:{self.line}"
        return f"{where}: {self.message}"

    def __repr__(self) -> str:
        return f"Problem({self.message!r}, file={self.file!r}, line={self.line!r})"


class LocatedError(CmrKbError):
    """An error made of one or more located problems (the base of the input-file errors).

    Parameters
    ----------
    problems : list of Problem, Problem or str
        The problems; a string is one problem at ``file`` and ``line``.
    file : str or Path, optional
        The file, when ``problems`` is a string.
    line : int, optional
        1-based line in ``file``, when ``problems`` is a string.
    """

    def __init__(
        self, problems: list[Problem] | Problem | str, file: str | Path | None = None, line: int | None = None
    ):
        if isinstance(problems, str):
            problems = [Problem(problems, file, line)]
        elif isinstance(problems, Problem):
            problems = [problems]
        self.problems: list[Problem] = list(problems)
        super().__init__("\n".join(str(p) for p in self.problems))

    @property
    def file(self) -> str | None:
        return self.problems[0].file if self.problems else None

    @property
    def line(self) -> int | None:
        return self.problems[0].line if self.problems else None


class KnowledgeFileError(LocatedError, ValueError):
    """A knowledge file that cannot be read, parsed or validated."""


class PacketError(LocatedError, ValueError):
    """A modal data packet that cannot be read or is inconsistent."""


class InputFormatError(LocatedError, ValueError):
    """An input file other than a knowledge file or packet that cannot be read."""


class InputFileNotFoundError(CmrKbError, FileNotFoundError):
    """An input file named by the user does not exist."""

    def __init__(self, path: str | Path, what: str = "file"):
        self.path = str(path)
        # Not through CmrKbError's shortening: the message is a location, kept whole.
        FileNotFoundError.__init__(self, f"{self.path}: {what} not found")

    def __str__(self) -> str:
        return self.args[0]


class UnknownFrameError(CmrKbError, LookupError):
    """A frame name that the knowledge base does not define."""

    def __init__(self, name: str, known: list[str] | None = None):
        self.name = name
        hint = ""
        if known:
            import difflib

            close = difflib.get_close_matches(name, known, n=3)
            if close:
                hint = f" (did you mean {', '.join(close)}?)"
        super().__init__(f"unknown frame '{name}'{hint}")

    def __str__(self) -> str:
        return self.args[0]


class ModelError(CmrKbError, ValueError):
    """A structural model that cannot be assembled or solved."""


class DesignError(CmrKbError, ValueError):
    """An output-feedback design problem that violates an assumption (says which)."""


class NotStabilizableError(DesignError):
    """No output-feedback gain that stabilizes the system was given or found."""


class InvalidArgumentError(CmrKbError, ValueError):
    """An argument outside what a library function accepts: an unknown search or rule name,
    an impossible size, frames that do not form a discrimination net."""


class RuleLoopError(CmrKbError, RuntimeError):
    """The rules did not settle within the step limit (a rule that undoes its own guard)."""
