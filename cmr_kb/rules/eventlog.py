"""The event log: JSON lines, one event per packet, decision, identification and swap.

Each line is written and flushed at once, so nothing is lost if the process
dies.  A kill or a full disk can still tear the last line: appending repairs
such a tail first (it is cut off, as a campaign cuts its own), and the reader
skips it with a warning, so the complete events stay readable.
``cmr-kb log show FILE`` prints a log readably.
"""

from __future__ import annotations

import json
import math
import os
import stat
import warnings
from collections import deque
from pathlib import Path
from typing import Any, Iterator, TextIO

from cmr_kb.errors import InputFileNotFoundError, InputFormatError
from cmr_kb.inputs import os_error_reason

__all__ = ["EventLog", "read_events", "format_event", "TornLogWarning"]


class TornLogWarning(UserWarning):
    """An event log's last line is torn (a kill or a full disk cut it); it was left out."""


#: How every event line begins (``json.dumps`` of a dict whose first key is "type"): a torn
#: tail that begins so is a cut event; anything else is not this project's line.
_EVENT_START = b'{"type": '


def _check_first_line(head: bytes, path: Path) -> None:
    """Refuse to append to a file whose first line is not an event: it is not an event log,
    and is left as it is."""
    first = head.split(b"\n", 1)[0]
    try:
        event = json.loads(first) if first.startswith(_EVENT_START) else None
    except ValueError:  # not UTF-8, not JSON (a first line torn by a kill is cut off below)
        event = {"type": ""} if b"\n" not in head else None
    if not isinstance(event, dict) or not isinstance(event.get("type"), str):
        raise InputFormatError(
            "is not an event log (its first line is not an event); nothing is appended to it", path, 1
        )


def _open_for_append(path: Path) -> TextIO:
    """``path`` opened to append events, its torn last line cut off first.

    Raises
    ------
    InputFormatError
        ``path`` is not a plain file (a FIFO with no reader would block for ever, a device
        is not a log), or it is not an event log: its first line is not an event, or its
        last line is torn and is not a cut event (nothing of it is changed).
    """
    try:
        # O_NONBLOCK: opening a FIFO with no reader fails at once instead of blocking.
        fd = os.open(path, os.O_RDWR | os.O_APPEND | os.O_CREAT | os.O_NONBLOCK, 0o644)
    except OSError as exc:
        raise InputFormatError(f"{os_error_reason(exc)} (the event log)", path) from None
    try:
        if not stat.S_ISREG(os.fstat(fd).st_mode):
            raise InputFormatError("is not a plain file (a FIFO or a device); the event log is written to a file", path)
        os.set_blocking(fd, True)
        size = os.fstat(fd).st_size
        if size:
            _check_first_line(os.pread(fd, min(size, 65536), 0), path)
            tail_start = max(0, size - 65536)
            tail = os.pread(fd, size - tail_start, tail_start)
            if not tail.endswith(b"\n"):
                cut = tail.rfind(b"\n")
                torn = tail[cut + 1 :]
                if cut < 0 and tail_start > 0:
                    raise InputFormatError(
                        "its last line is longer than 64 KiB and has no end; not an event "
                        "log this program wrote, left unchanged",
                        path,
                    )
                if not torn.startswith(_EVENT_START):
                    raise InputFormatError(
                        "its last line has no end and is not an event; not an event log "
                        "this program wrote, left unchanged",
                        path,
                    )
                os.ftruncate(fd, tail_start + cut + 1)
                warnings.warn(
                    f"{path}: its torn last line ({len(torn)} bytes, a cut event) was removed before appending",
                    TornLogWarning,
                    stacklevel=3,
                )
        return os.fdopen(fd, "a", encoding="utf-8")
    except BaseException:
        os.close(fd)
        raise


def _clean(value: Any) -> Any:
    """``value`` as JSON can hold it: lists for tuples and arrays, "nan" and "inf" as text."""
    if isinstance(value, float):
        return value if math.isfinite(value) else str(value)
    if value is None or isinstance(value, (str, int)):  # most of an event: nothing to change
        return value
    if isinstance(value, dict):
        return {str(k): _clean(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_clean(v) for v in value]
    if hasattr(value, "tolist"):
        return _clean(value.tolist())
    return value


class EventLog:
    """Append events to a JSON-lines file, and keep the latest in memory.

    Parameters
    ----------
    path : path, optional
        The JSON-lines file (every event, flushed per line); None keeps the
        events in memory only.
    keep : int or None
        How many of the latest events ``events`` holds (None: all).  A monitor
        writes about two events per packet for as long as it runs, so an
        unbounded list grows without limit; the file keeps the whole history.

    Attributes
    ----------
    events : deque of dict
        The latest ``keep`` events, oldest first.
    written : int
        Events recorded since the log was opened.
    """

    def __init__(self, path: str | Path | None = None, keep: int | None = 10_000):
        self.path = Path(path) if path is not None else None
        self.events: deque[dict[str, Any]] = deque(maxlen=keep)
        self.written = 0
        self._file: TextIO | None = None
        if self.path is not None:
            self._file = _open_for_append(self.path)

    def write(self, event_type: str, **data: Any) -> dict[str, Any]:
        """Record one event; returns it."""
        event = {"type": event_type, **_clean(data)}
        self.events.append(event)
        self.written += 1
        if self._file is not None:
            self._file.write(json.dumps(event) + "\n")
            self._file.flush()
        return event

    def close(self) -> None:
        if self._file is not None:
            self._file.close()
            self._file = None

    def __enter__(self) -> "EventLog":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def read_events(path: str | Path) -> Iterator[dict[str, Any]]:
    """Events of a log file; a malformed line is an error naming file and line.

    A last line with no newline that is not an event is a write a kill or a full disk
    tore: it is left out with a :class:`TornLogWarning` naming file and line, and the
    complete events before it are read.
    """
    path = Path(path)
    try:
        handle = path.open("rb")
    except FileNotFoundError:
        raise InputFileNotFoundError(path, "event log") from None
    except IsADirectoryError:
        raise InputFormatError("is a directory, not an event log", path) from None
    except OSError as exc:  # a symlink loop, no read permission
        raise InputFormatError(f"{os_error_reason(exc)} (the event log)", path) from None
    with handle:
        for number, raw in enumerate(handle, start=1):
            torn = not raw.endswith(b"\n")  # only the last line can end without one
            try:
                line = raw.decode("utf-8")
            except UnicodeDecodeError as exc:
                if torn:
                    _warn_torn(path, number)
                    return
                raise InputFormatError(f"not UTF-8 text ({exc.reason})", path, number) from None
            if not line.strip():
                continue
            try:
                event = json.loads(line)
            except json.JSONDecodeError as exc:
                if torn:
                    _warn_torn(path, number)
                    return
                raise InputFormatError(f"not a JSON event: {exc.msg}", path, number) from None
            except RecursionError:
                raise InputFormatError("JSON nested too deeply for this reader", path, number) from None
            except ValueError:  # an integer beyond Python's digit limit for reading one (4300)
                raise InputFormatError("an integer of more digits than this reader takes", path, number) from None
            if not isinstance(event, dict) or not isinstance(event.get("type"), str):
                raise InputFormatError('an event needs a "type" (text)', path, number)
            yield event


def _warn_torn(path: Path, number: int) -> None:
    warnings.warn(
        f"{path}:{number}: the last line is torn (no end, not a whole event); left out", TornLogWarning, stacklevel=3
    )


def _is_number(value: Any) -> bool:
    """A JSON number that formats as a float (an integer of 400 digits does not)."""
    if not isinstance(value, (int, float)) or isinstance(value, bool):
        return False
    try:
        float(value)
    except OverflowError:
        return False
    return True


def _number(value: Any, spec: str) -> str:
    """A number formatted by ``spec``; anything else as it is (a log may hold what it likes)."""
    if _is_number(value):
        return format(value, spec)
    return "-" if value is None else json.dumps(value)[:40]


def _changed(event: dict[str, Any]) -> str:
    """ ", EI 7.875 -> 8.1" for the parameters a retune changed (the slots a log holds, as they are)."""
    before, after = event.get("parameters_before"), event.get("parameters_after")
    if not isinstance(before, dict) or not isinstance(after, dict):
        return ""
    # A slot the old set lacks had its a-priori value (the knowledge file's).
    moved = [
        f"{k} {'a priori' if k not in before else _number(before[k], '.4g')} -> {_number(v, '.4g')}"
        for k, v in after.items()
        if before.get(k) != v
    ]
    return (", " + ", ".join(moved)) if moved else ""


def format_event(event: dict[str, Any]) -> str:
    """One readable line for an event; a field of an unexpected type is shown as it is."""
    kind = event.get("type")
    t = event.get("t")
    stamp = f"t={t:9.3f}s " if _is_number(t) else " " * 13
    if kind == "packet":
        hs = f"h={_number(event.get('h'), '.4g')}"
        return f"{stamp}packet #{event.get('seq')}: {event.get('status')} {hs} {event.get('reason') or ''}".rstrip()
    if kind == "decision":
        raw = event.get("details")
        items = raw.items() if isinstance(raw, dict) else ([("details", raw)] if raw else [])
        details = ", ".join(f"{k}={v:.4g}" if isinstance(v, float) else f"{k}={v}" for k, v in items)
        return (
            f"{stamp}{event.get('kind')} [{event.get('rule')}] {details}\n{' ' * 13}  because: {event.get('because')}"
        )
    if kind == "identification":
        # "match" is J <= epsilon; a fit taken without one (a self-tuner's) says so.
        verdict = (
            f"match={event.get('match')}"
            if not event.get("accepted")
            else "match=False, fit taken anyway (the method takes its fit whatever J)"
        )
        return (
            f"{stamp}identified {event.get('model')} J={_number(event.get('J'), '.4g')} "
            f"{verdict} ({event.get('evaluations')} of {event.get('models_in_space')} models)"
        )
    if kind == "swap":
        return f"{stamp}controller swap: {event.get('from')} -> {event.get('to')} ({event.get('source')})"
    if kind == "retune":
        return (
            f"{stamp}controller retune: {event.get('model')} at new parameters{_changed(event)} ({event.get('source')})"
        )
    if kind == "design":
        return (
            f"{stamp}design for {event.get('model')}: ok={event.get('ok')} stable={event.get('stable')} "
            f"{event.get('reason') or ''}"
        ).rstrip()
    rest = {k: v for k, v in event.items() if k not in ("type", "t")}
    return f"{stamp}{kind}: {json.dumps(rest)}"
