"""Editing knowledge files: whole-file validation, comments kept, atomic writes with a backup.

Every edit is applied to the file's TOML document with tomlkit, so comments,
key order and layout survive; the new text is validated as a whole with
:func:`cmr_kb.kb.parse_knowledge` before anything is written; the previous
version is kept as ``PATH.bak`` and the new one replaces the file by an atomic
rename.  An edit whose file changed on disk after it was read is refused, so
two concurrent edits never lose one of the changes silently.
"""

from __future__ import annotations

import fcntl
import functools
import inspect
import json
import math
import os
import re
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Iterable, Mapping, TypeVar

import tomlkit
from tomlkit.items import Table

from cmr_kb.errors import KnowledgeFileError
from cmr_kb.inputs import atomic_write, os_error_reason, read_input_text
from cmr_kb.kb.frames import KnowledgeBase
from cmr_kb.kb.loader import parse_knowledge
from cmr_kb.kb.paths import default_knowledge_path, shipped_knowledge_dir

__all__ = [
    "EditResult",
    "EditStep",
    "KnowledgeEditor",
    "format_slot_value",
    "is_shipped_knowledge",
    "parse_slot_assignment",
    "new_knowledge_text",
    "create_knowledge_file",
    "edit_knowledge",
]

#: The installed package: knowledge files inside it are the shipped ones (a wheel copies
#: knowledge/ there), which an upgrade would overwrite, so they are never edited.
_PACKAGE_DIR = Path(__file__).resolve().parents[1]

#: Keys of a frame table that are not slots.
_FRAME_KEYS = ("is_a", "doc")

#: A value ``parse_slot_assignment`` reads as a bare word, not as TOML.
_BARE_WORD = re.compile(r"[A-Za-z_][\w.-]*")

_NEW_FILE = """\
# A model space R (see docs/reference/formats.md, "Knowledge file").
# Frames form a discrimination net: `is_a` names the parent, every other key is a slot,
# inherited by every frame below unless it sets its own value.

[knowledge]
name = "{name}"
description = "model space for ..."
characteristics = [["left", "right"], "tip_mass"]   # distinguishing characteristics, in level order
modes = 4                 # NM, modes used in the model evaluation J
frequency_weight = 1.0    # a: weight of the frequency error
shape_weight = 60.0       # b: weight of the mode-shape error (1 - MAC)
epsilon = 2.0             # J <= epsilon is a match
pairing_slack = 2         # model modes beyond NM that a measured mode may pair with
skip_penalty = 50.0       # J added per missed or spurious mode: well above epsilon, so that a
                          # model cannot match by leaving modes unpaired

[frames.Beam]             # the root: what every model shares
doc = "The structure."
length = 1.0              # m
EI = 7.875                # N m^2
rhoA = 0.405              # kg/m
elements = 20
damping_ratio = 0.01
sensors_x = [0.1, 0.25, 0.4, 0.55, 0.7, 0.85, 1.0]   # m
actuators_x = [0.45, 0.9]                            # m

[frames.ClFree]
is_a = "Beam"
doc = "Cantilever: clamped root, free tip."
left = "clamped"
"""


@dataclass(frozen=True)
class EditResult:
    """What an edit changed.

    Attributes
    ----------
    path : Path
        The knowledge file written.
    action : str
        ``new``, ``add``, ``set``, ``unset``, ``rm``, ``mv`` or ``rename``.
    changes : list of dict
        One entry per changed value: ``{"frame", "key", "old", "new"}`` (None
        where there was or is no value).
    backup : Path or None
        The previous version, ``PATH.bak``.
    through : Path or None
        The symbolic link the edit was made through (``path`` is then the file it points to).
    """

    path: Path
    action: str
    changes: list[dict[str, Any]] = field(default_factory=list)
    backup: Path | None = None
    through: Path | None = None

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready form (``kb ... --json``)."""
        return {
            "path": str(self.path),
            "action": self.action,
            "changes": self.changes,
            "backup": str(self.backup) if self.backup else None,
            "through": str(self.through) if self.through else None,
        }


def parse_slot_assignment(text: str) -> tuple[str, Any]:
    """``SLOT=VALUE`` as (slot, value): VALUE is a TOML value, a bare word a string.

    ``EI=8.3`` gives 8.3, ``sensors_x=[0.5, 1.0]`` a list, ``left=clamped`` the
    string "clamped".

    Raises
    ------
    KnowledgeFileError
        Not of the form SLOT=VALUE.
    """
    slot, sep, raw = text.partition("=")
    slot, raw = slot.strip(), raw.strip()
    if not sep or not slot or not raw:
        raise KnowledgeFileError(f"{text!r}: expected SLOT=VALUE")
    if "\n" in text or "\r" in text:
        # The value is read as one TOML line: a second line would be another key of it,
        # silently dropped.
        raise KnowledgeFileError(f"{text!r}: SLOT=VALUE is one line; give each slot its own SLOT=VALUE")
    try:
        parsed = tomllib.loads(f"value = {raw}")
        if set(parsed) != {"value"}:
            raise KnowledgeFileError(f"{text!r}: VALUE holds more than one value")
        return slot, parsed["value"]
    except tomllib.TOMLDecodeError:
        if _BARE_WORD.fullmatch(raw):
            return slot, raw
        raise KnowledgeFileError(f"{text!r}: VALUE is neither a TOML value nor a word") from None


def _toml_value(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        if math.isnan(value):
            return "nan"
        return repr(value) if math.isfinite(value) else ("inf" if value > 0 else "-inf")
    if isinstance(value, str):
        return json.dumps(value)  # a JSON string is a TOML basic string
    if isinstance(value, Mapping):
        keys = (k if re.fullmatch(r"[A-Za-z0-9_-]+", k) else json.dumps(k) for k in value)
        return "{ " + ", ".join(f"{k} = {_toml_value(v)}" for k, v in zip(keys, value.values())) + " }"
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(_toml_value(v) for v in value) + "]"
    raise KnowledgeFileError(f"a slot value of type {type(value).__name__} has no TOML form")


def format_slot_value(value: Any) -> str:
    """A slot value as the text :func:`parse_slot_assignment` reads back to the same value.

    A string that is a plain word stays bare (``clamped``); any other value is
    written as TOML (``8.3``, ``[0.5, 1.0]``, ``"two words"``, ``{ x = 0.5, mass = 0.1 }``).
    """
    value = _plain(value)
    if isinstance(value, str) and _BARE_WORD.fullmatch(value) and not _is_toml(value):
        return value
    return _toml_value(value)


def _is_toml(raw: str) -> bool:
    try:
        tomllib.loads(f"value = {raw}")
    except tomllib.TOMLDecodeError:
        return False
    return True


def is_shipped_knowledge(path: str | Path) -> bool:
    """Whether ``path`` is a knowledge file shipped with cmr-kb (in the installed package or ``knowledge/``).

    Such a file is opened read-only by the editors: an upgrade would overwrite it,
    and the source checkout's copy is what every user gets.
    """
    resolved = Path(path).resolve()
    return resolved.is_relative_to(_PACKAGE_DIR) or resolved.parent == shipped_knowledge_dir().resolve()


def new_knowledge_text(name: str = "my_space") -> str:
    """A minimal valid knowledge file with comments: a root and one model."""
    return _NEW_FILE.format(name=name)


def create_knowledge_file(path: str | Path, source: str | Path | None = None) -> EditResult:
    """Write a new knowledge file at ``path``: minimal, or a copy of ``source``.

    ``source`` may be ``"default"`` for the shipped knowledge file.  An existing
    ``path`` is never overwritten.
    """
    path = Path(path)
    if source is None:
        text = new_knowledge_text(path.stem)
    else:
        src = default_knowledge_path() if str(source) == "default" else Path(source)
        text = read_input_text(src, "knowledge file", KnowledgeFileError)
    parse_knowledge(text, path)
    if not path.parent.is_dir():
        raise KnowledgeFileError(f"folder {path.parent} does not exist", path)
    try:
        atomic_write(path, text, exclusive=True)
    except FileExistsError:
        raise KnowledgeFileError("exists already; `kb new` never overwrites a file", path) from None
    except OSError as exc:
        raise KnowledgeFileError(f"{os_error_reason(exc)}; nothing written", path) from None
    return EditResult(path, "new", [{"frame": None, "key": None, "old": None, "new": str(source or "minimal")}])


def _plain(value: Any) -> Any:
    return value.unwrap() if hasattr(value, "unwrap") else value


@dataclass(frozen=True)
class _Snapshot:
    """The editor's whole state between two edits."""

    text: str
    changes: tuple[dict[str, Any], ...]
    actions: tuple[str, ...]


@dataclass(frozen=True)
class EditStep:
    """One undoable edit of a :class:`KnowledgeEditor`.

    Attributes
    ----------
    label : str
        What the edit did, e.g. ``set ClFree: EI``.
    before, after : _Snapshot
        The file text (and the list of changes) before and after it.
    """

    label: str
    before: _Snapshot
    after: _Snapshot


_Method = TypeVar("_Method", bound=Callable[..., None])


def _undoable(describe: Callable[[dict[str, Any]], str]) -> Callable[[_Method], _Method]:
    """Make an edit method one step of the undo history, all or nothing.

    The state before the edit is kept; an edit that raises (or, with
    ``check_each``, leaves a file that does not validate) is rolled back whole,
    so a refused edit changes nothing, even one that had set some slots already.
    """

    def wrap(method: _Method) -> _Method:
        signature = inspect.signature(method)

        @functools.wraps(method)
        def edit(self: "KnowledgeEditor", *args: Any, **kwargs: Any) -> None:
            arguments = signature.bind(self, *args, **kwargs)
            arguments.apply_defaults()
            before = self._snapshot()
            try:
                method(self, *args, **kwargs)
                if self.check_each:
                    self._validate_edit()
            except BaseException:
                self._restore(before)
                raise
            self._undo.append(EditStep(describe(arguments.arguments), before, self._snapshot()))
            self._redo.clear()

        return edit  # type: ignore[return-value]

    return wrap


def _listed(keys: Iterable[str]) -> str:
    return ", ".join(keys)


class KnowledgeEditor:
    """Edits of one knowledge file, applied in memory and written by :meth:`save`.

    Parameters
    ----------
    path : path
        The knowledge file.  Editing a shipped file inside the installed
        package is refused: copy it first with ``cmr-kb kb new --from default PATH``.
    read_only : bool
        Open any file, a shipped one too, for edits that :meth:`save` refuses
        (:meth:`save_as` writes them to a new file).
    check_each : bool
        Validate the whole file after every edit and refuse (roll back) an edit
        that leaves it invalid, so the edited text is always a valid model space
        (the TUI's editor); without it only :meth:`save` validates (the CLI,
        whose several edits are checked together).

    Every edit is a step of an undo history (:meth:`undo`, :meth:`redo`).
    """

    def __init__(self, path: str | Path, read_only: bool = False, check_each: bool = False):
        self.path = Path(path)
        self.read_only = read_only
        self.check_each = check_each
        if not read_only and self.path.resolve().is_relative_to(_PACKAGE_DIR):
            raise KnowledgeFileError(
                "is a knowledge file shipped inside the installed package; copy it first with "
                "`cmr-kb kb new --from default PATH` and edit the copy",
                self.path,
            )
        self._original = read_input_text(self.path, "knowledge file", KnowledgeFileError)
        parse_knowledge(self._original, self.path)
        self._doc = tomlkit.parse(self._original)
        self.changes: list[dict[str, Any]] = []
        self.actions: list[str] = []
        self._undo: list[EditStep] = []
        self._redo: list[EditStep] = []

    # -- the undo history -------------------------------------------------------------
    def _snapshot(self) -> _Snapshot:
        return _Snapshot(self.text(), tuple(self.changes), tuple(self.actions))

    def _restore(self, snapshot: _Snapshot) -> None:
        self._doc = tomlkit.parse(snapshot.text)
        self.changes = list(snapshot.changes)
        self.actions = list(snapshot.actions)

    def _validate_edit(self) -> None:
        try:
            parse_knowledge(self.text(), self.path)
        except KnowledgeFileError as exc:
            for problem in exc.problems:
                problem.message = f"edit refused: {problem.message}"
            raise

    @property
    def can_undo(self) -> bool:
        return bool(self._undo)

    @property
    def can_redo(self) -> bool:
        return bool(self._redo)

    @property
    def history(self) -> list[str]:
        """The labels of the edits that :meth:`undo` would take back, oldest first."""
        return [step.label for step in self._undo]

    def undo(self) -> str | None:
        """Take back the last edit; returns its label, None when there is nothing to undo."""
        return self._replay(self._undo, self._redo, forward=False)

    def redo(self) -> str | None:
        """Apply again the last edit undone; returns its label, None when there is none."""
        return self._replay(self._redo, self._undo, forward=True)

    def _replay(self, source: list[EditStep], target: list[EditStep], forward: bool) -> str | None:
        """Move the last step of ``source`` to ``target``, restoring the state after it
        (``forward``) or before it; its label, None when ``source`` is empty."""
        if not source:
            return None
        step = source.pop()
        self._restore(step.after if forward else step.before)
        target.append(step)
        return step.label

    @property
    def modified(self) -> bool:
        """Whether the edited text differs from the file as last read or saved."""
        return self.text() != self._original

    # -- reading the edited file --------------------------------------------------------
    def knowledge(self) -> KnowledgeBase:
        """The edited file as a validated knowledge base (raises KnowledgeFileError when invalid)."""
        return parse_knowledge(self.text(), self.path)

    def frame_names(self) -> list[str]:
        """The frames of the edited file, in file order."""
        return list(self._frames())

    def own_values(self, name: str) -> dict[str, Any]:
        """The slot values frame ``name`` sets itself, as written (not ``is_a``, ``doc``, ``parameters``)."""
        return {
            key: _plain(value)
            for key, value in self._frame(name).items()
            if key not in _FRAME_KEYS and key != "parameters"
        }

    # -- the frames table -------------------------------------------------------------
    def _frames(self) -> Table:
        frames = self._doc.get("frames")
        if not isinstance(frames, Table):
            raise KnowledgeFileError("has no [frames.NAME] tables to edit", self.path)
        return frames

    def _frame(self, name: str) -> Table:
        frames = self._frames()
        if name not in frames:
            known = ", ".join(frames)
            raise KnowledgeFileError(f"unknown frame '{name}' (frames: {known})", self.path)
        return frames[name]

    def _children(self, name: str) -> list[str]:
        return [n for n, t in self._frames().items() if _plain(t.get("is_a")) == name]

    def _record(self, frame: str | None, key: str | None, old: Any, new: Any) -> None:
        self.changes.append({"frame": frame, "key": key, "old": _plain(old), "new": _plain(new)})

    def _assign(self, table: Table, frame: str, key: str, value: Any) -> None:
        old = table.get(key)
        table[key] = value  # tomlkit keeps the key's place and its trailing comment
        self._record(frame, key, old, value)

    @staticmethod
    def _check_slot(key: str) -> None:
        if key in _FRAME_KEYS:
            raise KnowledgeFileError(f"'{key}' is not a slot; use `kb mv` for is_a and --doc for doc")

    # -- edits ------------------------------------------------------------------------
    @_undoable(lambda a: f"add {a['name']} under {a['is_a']}")
    def add(self, name: str, is_a: str, doc: str | None = None, slots: Mapping[str, Any] | None = None) -> None:
        """Add frame ``name`` under ``is_a`` with its own slot values."""
        frames = self._frames()
        if name in frames:
            raise KnowledgeFileError(f"frame '{name}' exists already", self.path)
        if not re.fullmatch(r"[A-Za-z_][A-Za-z0-9_]*", name):
            raise KnowledgeFileError(f"frame name '{name}': use letters, digits and _", self.path)
        self._frame(is_a)
        table = tomlkit.table()
        table["is_a"] = is_a
        if doc is not None:
            table["doc"] = doc
        for key, value in (slots or {}).items():
            self._check_slot(key)
            table[key] = value
        frames[name] = table
        self._record(name, "is_a", None, is_a)
        if doc is not None:
            self._record(name, "doc", None, doc)
        for key, value in (slots or {}).items():
            self._record(name, key, None, value)
        self.actions.append("add")

    @_undoable(lambda a: f"set {a['name']}: " + _listed([*a["slots"], *(["doc"] if a["doc"] is not None else [])]))
    def set(self, name: str, slots: Mapping[str, Any], doc: str | None = None) -> None:
        """Set own slot values of frame ``name`` (and its doc)."""
        table = self._frame(name)
        for key, value in slots.items():
            self._check_slot(key)
            self._assign(table, name, key, value)
        if doc is not None:
            self._assign(table, name, "doc", doc)
        self.actions.append("set")

    @_undoable(lambda a: f"unset {a['name']}: " + _listed(a["slots"]))
    def unset(self, name: str, slots: Iterable[str]) -> None:
        """Remove own slot values of ``name``; it inherits them again."""
        table = self._frame(name)
        for key in slots:
            self._check_slot(key)
            if key not in table:
                raise KnowledgeFileError(f"frame '{name}' has no own value for '{key}'", self.path)
            self._record(name, key, table[key], None)
            del table[key]
        self.actions.append("unset")

    @_undoable(lambda a: f"remove {a['name']}")
    def remove(self, name: str, reparent: bool = False) -> None:
        """Remove frame ``name``; with ``reparent`` its children move to its parent."""
        table = self._frame(name)
        children = self._children(name)
        parent = _plain(table.get("is_a"))
        if children and not reparent:
            raise KnowledgeFileError(
                f"frame '{name}' has children ({', '.join(children)}); use --reparent to move them to its parent",
                self.path,
            )
        if children and parent is None:
            raise KnowledgeFileError(f"frame '{name}' is the root; its children have no parent to move to", self.path)
        for child in children:
            self._assign(self._frame(child), child, "is_a", parent)
        self._record(name, None, name, None)
        del self._frames()[name]
        self.actions.append("rm")

    @_undoable(lambda a: f"move {a['name']} under {a['is_a']}")
    def move(self, name: str, is_a: str) -> None:
        """Re-parent frame ``name`` under ``is_a``."""
        table = self._frame(name)
        self._frame(is_a)
        self._assign(table, name, "is_a", is_a)
        self.actions.append("mv")

    @_undoable(lambda a: f"rename {a['old']} to {a['new']}")
    def rename(self, old: str, new: str) -> None:
        """Rename frame ``old`` to ``new`` and every ``is_a`` that names it."""
        self._frame(old)
        if new in self._frames():
            raise KnowledgeFileError(f"frame '{new}' exists already", self.path)
        if not re.fullmatch(r"[A-Za-z_][A-Za-z0-9_]*", new):
            raise KnowledgeFileError(f"frame name '{new}': use letters, digits and _", self.path)
        children = self._children(old)
        # tomlkit cannot rename a table in place; the header line is rewritten in the text,
        # which keeps the table where it is with its comments.
        text = tomlkit.dumps(self._doc)
        header = re.compile(rf'^(\s*\[\s*frames\s*\.\s*)("?){re.escape(old)}\2(\s*\])', re.M)
        text, count = header.subn(rf"\g<1>{new}\g<3>", text)
        # The frame's own subtables ([frames.OLD.parameters]) follow it.
        subtable = re.compile(rf'^(\s*\[\s*frames\s*\.\s*)("?){re.escape(old)}\2(\s*\.)', re.M)
        text = subtable.sub(rf"\g<1>{new}\g<3>", text)
        if count != 1:
            raise KnowledgeFileError(
                f"frame '{old}' is not declared as a [frames.{old}] table; rename it by hand", self.path
            )
        self._doc = tomlkit.parse(text)
        self._record(old, None, old, new)
        for child in children:
            self._assign(self._frame(child), child, "is_a", new)
        self._rename_in_rules(old, new)
        self.actions.append("rename")

    def _rename_in_rules(self, old: str, new: str) -> None:
        """Model names quoted in the conditions of ``[[rules]]`` follow a renamed frame."""
        rules = self._doc.get("rules")
        if not isinstance(rules, list):
            return
        quoted = re.compile(rf"""(['"]){re.escape(old)}\1""")
        for table in rules:
            when = table.get("when") if isinstance(table, dict) else None
            if not isinstance(when, list):
                continue
            for i, condition in enumerate(list(when)):
                if isinstance(condition, str) and quoted.search(condition):
                    renamed = quoted.sub(lambda m: f"{m.group(1)}{new}{m.group(1)}", condition)
                    when[i] = renamed
                    self._record(None, f"rules.{table.get('name')}.when", str(condition), renamed)

    # -- writing ----------------------------------------------------------------------
    def text(self) -> str:
        """The edited file's text."""
        return tomlkit.dumps(self._doc)

    def _validated_text(self) -> str:
        text = self.text()
        try:
            parse_knowledge(text, self.path)
        except KnowledgeFileError as exc:
            for problem in exc.problems:
                problem.message = f"edit refused, the file is unchanged: {problem.message}"
            raise
        return text

    def _result(self, path: Path, backup: Path | None, through: Path | None = None) -> EditResult:
        action = self.actions[-1] if len(set(self.actions)) == 1 else "+".join(self.actions)
        return EditResult(path, action, list(self.changes), backup, through)

    def save_as(self, path: str | Path) -> EditResult:
        """Validate the edited file and write it to a new file ``path``, which the editor then edits.

        An existing ``path`` is never overwritten, and a file inside the
        installed package is refused; the undo history is kept.

        Raises
        ------
        KnowledgeFileError
            The edited file is not valid, ``path`` exists or its folder does not.
        """
        path = Path(path)
        if path.resolve().is_relative_to(_PACKAGE_DIR):
            raise KnowledgeFileError("is inside the installed package; save elsewhere", path)
        text = self._validated_text()
        if not path.parent.is_dir():
            raise KnowledgeFileError(f"folder {path.parent} does not exist", path)
        try:
            # A hard link appears whole or not at all, and never replaces an existing file
            # (a symbolic link there included: its target is not written).
            atomic_write(path, text, exclusive=True)
        except FileExistsError:
            raise KnowledgeFileError("exists already; saving to a new file never overwrites one", path) from None
        except OSError as exc:
            raise KnowledgeFileError(f"{os_error_reason(exc)}; nothing written", path) from None
        self.path, self.read_only, self._original = path, False, text
        return self._result(path, None)

    def save(self) -> EditResult:
        """Validate the whole edited file, then write it atomically with ``PATH.bak``.

        The backup and the file are each written to a temporary of an unpredictable name,
        synced, and renamed into place, so a full disk or a kill leaves both whole. Saved
        through a symbolic link, the file it points to is edited (the link stays) and the
        result's ``through`` names the link.

        Raises
        ------
        KnowledgeFileError
            The edited file is not valid (the problems name lines of the edited
            text; the file on disk is unchanged), or the file changed on disk
            since it was read, or the editor is read-only.
        """
        if self.read_only:
            raise KnowledgeFileError(
                "opened read-only: it is a shipped knowledge file; save the edits to a new "
                "file instead, or copy it first with `cmr-kb kb new --from default PATH` "
                "and edit the copy",
                self.path,
            )
        text = self._validated_text()
        # Through a symbolic link the real file is edited (replacing the link by a copy
        # would leave the file it points to unedited), and its backup lies beside it.
        through = self.path if self.path.is_symlink() else None
        real = self.path.resolve() if through is not None else self.path
        if real.is_relative_to(_PACKAGE_DIR):
            raise KnowledgeFileError(
                "is a knowledge file shipped inside the installed package; copy it first "
                "with `cmr-kb kb new --from default PATH` and edit the copy",
                self.path,
            )
        backup = real.with_name(real.name + ".bak")
        try:
            locked = real.open("rb")
        except OSError as exc:
            raise KnowledgeFileError(f"{os_error_reason(exc)}; nothing written", real) from None
        with locked:
            # Serializes concurrent edits of one file: the second waits here, then sees
            # that the file is no longer the one it read, and refuses.
            fcntl.flock(locked, fcntl.LOCK_EX)
            try:
                current = real.read_bytes()
                if current != self._original.encode("utf-8"):
                    raise KnowledgeFileError(
                        "changed on disk since this edit read it; nothing written, run the edit again", self.path
                    )
                mode = os.stat(real).st_mode & 0o777
                try:
                    # The backup first, itself atomic: a full disk leaves the old backup whole,
                    # and a kill between the two renames leaves the file and a backup of it.
                    atomic_write(backup, current, mode=mode)
                    atomic_write(real, text, mode=mode)
                except OSError as exc:
                    raise KnowledgeFileError(
                        f"{os_error_reason(exc)}; the edit is refused, the file is unchanged", real
                    ) from None
            finally:
                fcntl.flock(locked, fcntl.LOCK_UN)
        self._original = text
        return self._result(real, backup, through)


def edit_knowledge(path: str | Path, edit: Callable[[KnowledgeEditor], None]) -> EditResult:
    """Apply ``edit`` to the knowledge file at ``path`` and save it (see :class:`KnowledgeEditor`)."""
    editor = KnowledgeEditor(path)
    edit(editor)
    return editor.save()
