"""Users' files: reading them with located errors, and writing outputs that are never half written."""

from __future__ import annotations

import errno
import json
import os
import re
import tempfile
import tomllib
from contextlib import contextmanager
from pathlib import Path
from typing import Any, Iterator, Protocol, Sequence

from pydantic import BaseModel, ValidationError

from cmr_kb.errors import QUOTE_LIMIT, InputFileNotFoundError, InputFormatError, LocatedError, Problem
from cmr_kb.toml_lines import TomlLineIndex, decode_error_line

__all__ = [
    "json_ready",
    "read_input_text",
    "parse_toml",
    "parse_json",
    "validate_file_model",
    "LineLookup",
    "atomic_output",
    "atomic_write",
    "check_output_path",
    "LARGEST_VALUE",
    "os_error_reason",
    "os_error_line",
    "internal_error_line",
    "interrupted",
    "remove_stale_temporaries",
    "check_input_file",
    "check_output_folder",
]

#: Largest magnitude a measured value (a sample, a frequency, a mode-shape value) may have:
#: beyond it the squares that FRF estimation, modal fitting and the model evaluation take
#: overflow double precision (1e300 gave overflow warnings and infinite spectra). No sensor
#: reads 1e150 of anything.
LARGEST_VALUE = 1e150


def os_error_reason(exc: OSError) -> str:
    """What the file system refused, in words (the file is not named)."""
    return {
        errno.ELOOP: "a symbolic link loop (the link points, in the end, to itself)",
        errno.EACCES: "permission denied (cannot read or write it)",
        errno.EISDIR: "is a directory, not a file",
        errno.ENOTDIR: "a part of the path is a file, not a folder",
        errno.ENOSPC: "no space left on the device",
    }.get(exc.errno or -1, exc.strerror or str(exc))


def os_error_line(exc: OSError) -> str:
    """One line for what the file system refused, naming the file: ``path: reason``."""
    reason = os_error_reason(exc)
    where = exc.filename if exc.filename is not None else "cmr-kb"
    return f"{where}: {reason}"


def internal_error_line(exc: BaseException) -> str:
    """One line for an exception nobody raised on purpose: a bug, with the way to see more."""
    message = " ".join(str(exc).split())
    if len(message) > QUOTE_LIMIT:
        message = message[: QUOTE_LIMIT - 3] + "..."
    return (
        f"cmr-kb: internal error, a bug in cmr-kb and not in your input: {type(exc).__name__}"
        f"{': ' + message if message else ''} (rerun as `cmr-kb --debug ...` for the traceback)"
    )


def interrupted(exc: BaseException) -> bool:
    """Whether ``exc`` is, or was raised while handling, a KeyboardInterrupt.

    pyuff catches every exception in its writers with a bare ``except:`` and raises a new
    ``Exception`` in its place; the interrupt survives only as the new one's context.
    """
    seen: set[int] = set()
    current: BaseException | None = exc
    while current is not None and id(current) not in seen:
        if isinstance(current, KeyboardInterrupt):
            return True
        seen.add(id(current))
        current = current.__cause__ or current.__context__
    return False


def check_input_file(path: str | Path, what: str, error: type[LocatedError]) -> Path:
    """``path`` as a file that can be read: a missing file raises InputFileNotFoundError naming
    ``what``; a directory, a symlink loop or a file without read permission raises ``error``
    (for readers, such as numpy's and pyuff's, that would report them as something else)."""
    path = Path(path)
    try:
        with open(path, "rb"):
            pass
    except FileNotFoundError:
        raise InputFileNotFoundError(path, what) from None
    except IsADirectoryError:
        raise error(f"is a directory, not a {what}", path) from None
    except OSError as exc:
        raise error(os_error_reason(exc) + f" (the {what})", path) from None
    return path


def read_input_text(path: str | Path, what: str, error: type[LocatedError]) -> str:
    """The text of ``path``; a missing file raises InputFileNotFoundError naming ``what``,
    a directory, an unreadable file, a symlink loop or non-UTF-8 text raises ``error``."""
    path = Path(path)
    try:
        return path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise InputFileNotFoundError(path, what) from None
    except IsADirectoryError:
        raise error(f"is a directory, not a {what}", path) from None
    except UnicodeDecodeError as exc:
        raise error(f"not UTF-8 text ({exc.reason})", path) from None
    except OSError as exc:
        raise error(os_error_reason(exc) + f" (the {what})", path) from None


def parse_toml(text: str, path: str | Path | None, error: type[LocatedError]) -> tuple[dict[str, Any], TomlLineIndex]:
    """TOML data and its line index; a syntax error raises ``error`` at its line."""
    lines = TomlLineIndex.from_text(text)
    try:
        return tomllib.loads(text), lines
    except RecursionError:
        raise error("TOML nested too deeply for this reader", path) from None
    except tomllib.TOMLDecodeError as exc:
        if lines.duplicate_tables:
            table, first, second = lines.duplicate_tables[0]
            raise error(f"table [{'.'.join(table)}] is declared twice (first at line {first})", path, second) from None
        message = str(exc).split(" (at line")[0]
        raise error(f"TOML syntax error: {message}", path, decode_error_line(str(exc))) from None


def parse_json(text: str, path: str | Path | None, error: type[LocatedError]) -> Any:
    """JSON data (NaN and Infinity are read as floats, for the validators to refuse)."""
    try:
        return json.loads(text, parse_constant=float)
    except RecursionError:
        raise error("JSON nested too deeply for this reader", path) from None
    except json.JSONDecodeError as exc:
        raise error(f"JSON syntax error: {exc.msg}", path, exc.lineno) from None
    except ValueError:
        # Python reads an integer of more than sys.get_int_max_str_digits() (4300) digits as
        # a denial of service: no value of a file this project reads has such a number.
        raise error(f"JSON holds an integer of more than {_int_digits_limit()} digits", path) from None


def _int_digits_limit() -> int:
    import sys

    return sys.get_int_max_str_digits() or 4300


class LineLookup(Protocol):
    """What :func:`validate_file_model` needs of a line index (a TomlLineIndex, or a reader's own
    index that numbers arrays of tables)."""

    def line_of(self, path: tuple[Any, ...]) -> int | None: ...


def validate_file_model(
    model: type[BaseModel], data: Any, path: str | Path, lines: LineLookup, error: type[LocatedError]
) -> Any:
    """``model.model_validate(data)``; its problems, every one at its TOML line, raise ``error``."""
    try:
        return model.model_validate(data)
    except ValidationError as exc:
        problems = []
        for err in exc.errors():
            loc = tuple(err["loc"])
            problems.append(Problem(f"'{'.'.join(str(p) for p in loc)}': {err['msg']}", path, lines.line_of(loc)))
        raise error(problems) from None


def _default_mode() -> int:
    """The permissions a new file gets under this process's umask (``mkstemp`` makes 0600)."""
    # Linux tells the umask without changing it; elsewhere it can only be read by setting it
    # (and set back at once), which another thread could see for that moment.
    try:
        with open("/proc/self/status", encoding="ascii") as status:
            for line in status:
                if line.startswith("Umask:"):
                    return 0o666 & ~int(line.split()[1], 8)
    except (OSError, ValueError):
        pass
    mask = os.umask(0o022)
    os.umask(mask)
    return 0o666 & ~mask


def _fsync_folder(folder: Path) -> None:
    """Make a rename in ``folder`` durable (a crash after it must not bring the old name back)."""
    try:
        fd = os.open(folder, os.O_RDONLY | getattr(os, "O_DIRECTORY", 0))
    except OSError:
        return  # a folder that cannot be opened for reading: the rename itself is done
    try:
        os.fsync(fd)
    except OSError:
        pass  # some file systems do not sync folders; the data itself was synced
    finally:
        os.close(fd)


def _fsync_path(path: Path) -> None:
    fd = os.open(path, os.O_RDONLY | getattr(os, "O_NOFOLLOW", 0))
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def json_ready(value: Any) -> Any:
    """``value`` with None where a number is infinite or NaN (JSON has neither) and numpy
    scalars as Python numbers, in nested dicts, lists and tuples."""
    import math

    import numpy as np

    if isinstance(value, dict):
        return {k: json_ready(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [json_ready(v) for v in value]
    if isinstance(value, (float, np.floating)):
        return float(value) if math.isfinite(value) else None
    if isinstance(value, (np.integer, np.bool_)):
        return value.item()
    return value


@contextmanager
def atomic_output(
    path: str | Path, suffix: str = "", mode: int | None = None, exclusive: bool = False
) -> Iterator[Path]:
    """A temporary path beside ``path`` to write to; it replaces ``path`` only when the block
    succeeds, and is removed when it fails, so nothing is ever half written.

    The temporary is created by :func:`tempfile.mkstemp` (``O_CREAT | O_EXCL``, an
    unpredictable name): a symbolic link or any file planted at a temporary name is never
    followed or overwritten. The data is synced before the rename, and the rename replaces
    what is at ``path`` (a symbolic link there is replaced, its target is left alone).

    Parameters
    ----------
    path : path
        The file to write.
    suffix : str
        Appended to the temporary name, for writers that choose a format by it (``.npz``, ``.png``).
    mode : int, optional
        Permissions of the written file (default: what a new file gets under the umask).
    exclusive : bool
        Never replace an existing ``path`` (a hard link, which fails when anything, a
        symbolic link too, is there); raises FileExistsError then.
    """
    path = Path(path)
    remove_stale_temporaries(path)
    # The PID in the name lets a later run tell a killed run's leftover from a live one's.
    fd, name = tempfile.mkstemp(prefix=f".{path.name}.{os.getpid()}.", suffix=f".tmp{suffix}", dir=path.parent)
    os.close(fd)
    tmp = Path(name)
    try:
        os.chmod(tmp, _default_mode() if mode is None else mode)
        yield tmp
        _fsync_path(tmp)
        if exclusive:
            os.link(tmp, path)
        else:
            os.replace(tmp, path)
        _fsync_folder(path.parent)
    finally:
        # Also on KeyboardInterrupt (SIGINT): the interrupted run leaves nothing behind.
        # lexists, not exists: the temporary is ours, whatever a writer put at its name.
        if os.path.lexists(tmp):
            tmp.unlink()


def atomic_write(path: str | Path, data: bytes | str, mode: int | None = None, exclusive: bool = False) -> Path:
    """Write ``data`` (text as UTF-8) to ``path`` through :func:`atomic_output`; returns ``path``.

    The file holds the old content or the new, never a part: on a full disk (ENOSPC) or
    any failure the OSError is raised and ``path`` is as it was.
    """
    raw = data.encode("utf-8") if isinstance(data, str) else data
    path = Path(path)
    with atomic_output(path, mode=mode, exclusive=exclusive) as tmp:
        # O_NOFOLLOW: the temporary is the regular file mkstemp made; never a link.
        fd = os.open(tmp, os.O_WRONLY | os.O_TRUNC | getattr(os, "O_NOFOLLOW", 0))
        with os.fdopen(fd, "wb") as handle:
            handle.write(raw)
    return path


def remove_stale_temporaries(path: str | Path) -> list[Path]:
    """Remove the temporaries of ``path`` that a killed run (SIGKILL) left behind.

    A temporary is named ``.NAME.PID.XXXXXXXX.tmp[SUFFIX]``; it is stale when no process PID
    runs any more (a live PID, even a reused one, keeps its file: it may be writing).
    Returns the files removed.
    """
    path = Path(path)
    pattern = re.compile(rf"^\.{re.escape(path.name)}\.(\d+)\.[a-z0-9_]{{8}}\.tmp")
    removed: list[Path] = []
    try:
        siblings = list(path.parent.iterdir())
    except OSError:  # the folder is checked and reported by check_output_path
        return removed
    for sibling in siblings:
        match = pattern.match(sibling.name)
        if match is None or _process_alive(int(match.group(1))):
            continue
        try:
            sibling.unlink()
            removed.append(sibling)
        except OSError:  # another run removed it first, or it is not ours to remove
            pass
    return removed


def _process_alive(pid: int) -> bool:
    if pid == os.getpid():
        return True
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except (PermissionError, OverflowError, OSError):
        return True  # another user's process, or a PID we cannot judge: leave its file
    return True


def _reachable(path: Path, what: str) -> Path:
    """``path``, refused when the file system cannot say what is there: a symlink loop, a path
    through a file, no permission (a path that does not exist yet is fine)."""
    try:
        os.stat(path)
    except FileNotFoundError:
        pass
    except OSError as exc:
        raise InputFormatError(os_error_reason(exc) + f" (the {what})", path) from None
    return path


def check_output_path(path: str | Path, what: str, suffixes: Sequence[str] | None = None) -> Path:
    """Refuse an output path before any work is done: a directory, a folder that does not
    exist, or a suffix no writer takes (the errors name the path).

    Raises
    ------
    InputFormatError
        One line naming ``path`` and what is wrong with it.
    """
    path = _reachable(Path(path), what)
    if path.is_dir():
        raise InputFormatError(f"is a directory; the {what} needs a file name", path)
    if not path.parent.is_dir():
        raise InputFormatError(
            f"folder {path.parent} does not exist (the {what} is not written into a new folder)", path
        )
    if not os.access(path.parent, os.W_OK | os.X_OK):
        raise InputFormatError(f"folder {path.parent} is not writable (the {what} cannot be written there)", path)
    if suffixes is not None and path.suffix.lower() not in suffixes:
        raise InputFormatError(
            f"the {what} is written as {', '.join(suffixes)}, not {path.suffix or 'no suffix'!r}", path
        )
    return path


def check_output_folder(path: str | Path, what: str) -> Path:
    """Refuse a folder to write into before any work is done: a symlink loop, a file, a folder
    that cannot be written; a folder that does not exist yet is made later, so its nearest
    existing parent must be writable.

    Raises
    ------
    InputFormatError
        One line naming ``path`` and what is wrong with it.
    """
    path = _reachable(Path(path), what)
    if path.exists() and not path.is_dir():
        raise InputFormatError(f"exists and is not a directory (the {what})", path)
    existing = path
    while not existing.exists() and existing != existing.parent:
        existing = existing.parent
    if not existing.is_dir():
        raise InputFormatError(f"{existing} is a file, not a folder (the {what} cannot be made there)", path)
    if not os.access(existing, os.W_OK | os.X_OK):
        raise InputFormatError(f"folder {existing} is not writable (the {what} cannot be written there)", path)
    return path
