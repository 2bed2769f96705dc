"""The Edit pane: author the knowledge file (frames, own slot values) with undo, lint and a safe save.

Every edit goes through :class:`cmr_kb.kb.edit.KnowledgeEditor` with
``check_each``: the library validates the whole file after each edit and
refuses (rolls back) one that leaves it invalid, and its message is shown
beside the field.  Saving is the library's atomic, comment-preserving write
with ``PATH.bak``; a shipped knowledge file is opened read-only and can be
saved to a new file only.  The lint of the model space runs in a worker after
each change.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Callable

from rich.text import Text
from textual import work
from textual.app import ComposeResult
from textual.binding import Binding
from textual.containers import Horizontal, Vertical, VerticalScroll
from textual.message import Message
from textual.screen import ModalScreen
from textual.widgets import Button, Checkbox, Input, Label, Select, Static, Tree

from cmr_kb.errors import CmrKbError, KnowledgeFileError
from cmr_kb.identify.lint import LintReport, lint_knowledge
from cmr_kb.kb import SLOT_NAMES, SLOT_UNITS, KnowledgeBase
from cmr_kb.kb.edit import KnowledgeEditor, format_slot_value, is_shipped_knowledge, parse_slot_assignment
from cmr_kb.structures import describe_frame

__all__ = ["EditPane", "EditDialog", "QuitDialog"]

#: The form's fields: the frame's doc, then every slot the knowledge-file format knows.
FIELDS = ("doc", *SLOT_NAMES)

_SEVERITY_STYLE = {"error": "red", "warning": "yellow", "info": "dim"}


def _message(exc: CmrKbError, frame: str | None = None, slot: str | None = None) -> str:
    """The library's message(s) for a refused edit, without what the field already says."""
    problems = getattr(exc, "problems", None)
    texts = [p.message for p in problems] if problems else [str(exc)]
    out = []
    for text in texts:
        text = text.removeprefix("edit refused: ")
        if frame is not None and slot is not None:
            text = text.removeprefix(f"frame {frame}: slot '{slot}': ")
        out.append(text)
    return "; ".join(out)


class EditDialog(ModalScreen[bool]):
    """A small form over one edit: its fields, OK and Cancel, and the library's refusal in place.

    Parameters
    ----------
    title : str
        What the edit is.
    fields : list of (id, label, widget)
        The inputs; ``apply`` receives ``{id: value}``.
    apply : callable
        Runs the edit; a :class:`CmrKbError` it raises is shown and the dialog stays open.
    """

    DEFAULT_CSS = """
    EditDialog { align: center middle; }
    #dialog { width: 84; height: auto; border: thick $accent; background: $surface; padding: 1 2; }
    #dialog-title, #dialog-error { height: auto; }
    #dialog-buttons { height: auto; margin-top: 1; }
    #dialog-buttons Button { margin-right: 2; }
    """
    BINDINGS = [Binding("escape", "cancel", "Cancel")]

    def __init__(self, title: str, fields: list[tuple[str, str, Any]], apply: Callable[[dict[str, Any]], None]):
        super().__init__()
        self.title_text = title
        self.fields = fields
        self.apply = apply

    def compose(self) -> ComposeResult:
        with Vertical(id="dialog"):
            yield Static(Text(self.title_text, style="bold"), id="dialog-title")
            for _field_id, label, widget in self.fields:
                yield Label(label)
                yield widget
            yield Static("", id="dialog-error")
            with Horizontal(id="dialog-buttons"):
                yield Button("OK", id="dialog-ok", variant="primary")
                yield Button("Cancel", id="dialog-cancel")

    def on_mount(self) -> None:
        self.fields[0][2].focus()

    def _values(self) -> dict[str, Any]:
        return {field_id: widget.value for field_id, _label, widget in self.fields}

    def _submit(self) -> None:
        try:
            self.apply(self._values())
        except CmrKbError as exc:
            self.query_one("#dialog-error", Static).update(Text(_message(exc), style="red"))
            return
        self.dismiss(True)

    def on_input_submitted(self, event: Input.Submitted) -> None:
        event.stop()
        self._submit()

    def on_button_pressed(self, event: Button.Pressed) -> None:
        event.stop()
        if event.button.id == "dialog-ok":
            self._submit()
        else:
            self.dismiss(False)

    def action_cancel(self) -> None:
        self.dismiss(False)


class QuitDialog(ModalScreen[bool]):
    """Asked on quit with unsaved edits: save and quit, quit without saving, or stay."""

    DEFAULT_CSS = """
    QuitDialog { align: center middle; }
    #dialog { width: 84; height: auto; border: thick $accent; background: $surface; padding: 1 2; }
    #dialog-title, #dialog-error { height: auto; }
    #dialog-buttons { height: auto; margin-top: 1; }
    #dialog-buttons Button { margin-right: 2; }
    """
    BINDINGS = [Binding("escape", "stay", "Cancel")]

    def __init__(self, pane: "EditPane"):
        super().__init__()
        self.pane = pane

    def compose(self) -> ComposeResult:
        with Vertical(id="dialog"):
            path = self.pane.editor.path if self.pane.editor else ""
            yield Static(
                Text.assemble(
                    ("Unsaved edits", "bold"),
                    f" of {path}:\n",
                    "\n".join(f"  {label}" for label in self.pane.unsaved_edits()),
                ),
                id="dialog-title",
            )
            yield Static("", id="dialog-error")
            with Horizontal(id="dialog-buttons"):
                yield Button("Save and quit", id="quit-save", variant="primary")
                yield Button("Quit without saving", id="quit-discard", variant="error")
                yield Button("Cancel", id="quit-cancel")

    def on_mount(self) -> None:
        self.query_one("#quit-cancel", Button).focus()

    def on_button_pressed(self, event: Button.Pressed) -> None:
        event.stop()
        if event.button.id == "quit-save":
            error = self.pane.save()
            if error is not None:
                self.query_one("#dialog-error", Static).update(Text(error, style="red"))
                return
            self.dismiss(True)
        else:
            self.dismiss(event.button.id == "quit-discard")

    def action_stay(self) -> None:
        self.dismiss(False)


class EditPane(Horizontal):
    """Frame tree on the left; the selected frame's form, the file's actions and the lint on the right.

    Parameters
    ----------
    kb : KnowledgeBase
        The knowledge the app was opened with; its file is the one edited.
    """

    DEFAULT_CSS = """
    EditPane #edit-tree { width: 30; border: round $accent; }
    EditPane #edit-main { padding: 0 0 0 1; }
    EditPane #edit-file { height: auto; }
    EditPane #edit-path { width: 1fr; }
    EditPane #edit-status, EditPane #edit-frame-header { height: auto; }
    EditPane #edit-actions { height: 1; margin: 0 0 1 0; }
    EditPane #edit-actions Button, EditPane #edit-file Button { min-width: 0; width: auto; height: 1; border: none;
        margin: 0 1 0 0; }
    EditPane #edit-file Button { margin: 1 0 0 1; }
    EditPane #lint-panel { height: 8; border: round $accent; }
    EditPane #edit-form { height: 1fr; margin-top: 1; overflow-y: auto; }
    EditPane .slot-row { height: auto; }
    EditPane .slot-label { width: 20; }
    EditPane .slot-input { width: 28; height: 1; border: none; padding: 0 1; }
    EditPane .slot-input:focus { border: none; background: $accent 40%; }
    EditPane .slot-origin { width: 15; padding: 0 1; }
    EditPane .slot-message { width: 1fr; }
    """

    BINDINGS = [
        # Undo and redo are on the pane's buttons ("Undo ^z", "Redo ^y"), not in the footer: at
        # 120 columns the three keys with the app's nine ran the footer's Quit under ^p palette.
        Binding("ctrl+z", "undo", "Undo", show=False),
        Binding("ctrl+y", "redo", "Redo", show=False),
        Binding("ctrl+s", "save", "Save"),
        Binding("a", "add_frame", "Add frame", show=False),
        Binding("f2", "rename_frame", "Rename", show=False),
        Binding("p", "move_frame", "Re-parent", show=False),
        Binding("x", "remove_frame", "Remove", show=False),
        # In the form, up and down go from field to field (an Input has no use for them).
        Binding("down", "next_field(1)", "Next field", show=False),
        Binding("up", "next_field(-1)", "Previous field", show=False),
    ]

    class KnowledgeChanged(Message):
        """Posted when the edited knowledge is saved or another file is opened: other tabs should use it."""

        def __init__(self, kb: KnowledgeBase) -> None:
            super().__init__()
            self.kb = kb

    def __init__(self, kb: KnowledgeBase, **kwargs):
        super().__init__(**kwargs)
        self.kb = kb
        self.editor: KnowledgeEditor | None = None
        self.frame: str | None = None
        self._lint_generation = 0
        #: The lint runs when the tab is first shown, not for every start of the app.
        self._lint_pending = True
        self.lint_report: LintReport | None = None
        #: The undo history when the file was last saved.
        self._saved_history: list[str] = []
        #: What each field showed when the frame was shown, to tell an edit from a visit.
        self._shown: dict[str, str] = {}

    # -- layout -----------------------------------------------------------------------
    def compose(self) -> ComposeResult:
        tree: Tree[str] = Tree("frames", id="edit-tree")
        tree.auto_expand = False  # Enter edits the frame: it goes to the form
        tree.root.expand()
        yield tree
        with Vertical(id="edit-main"):
            yield Static("", id="edit-status")
            with Horizontal(id="edit-actions"):
                for label, button_id in (
                    ("Add (a)", "edit-add"),
                    ("Rename (F2)", "edit-rename"),
                    ("Re-parent (p)", "edit-move"),
                    ("Remove (x)", "edit-remove"),
                    ("Undo ^z", "edit-undo"),
                    ("Redo ^y", "edit-redo"),
                    ("Save ^s", "edit-save"),
                ):
                    button = Button(label, id=button_id, variant="primary" if button_id == "edit-save" else "default")
                    # Each has its key: Tab goes from the tree straight to the form.
                    button.can_focus = False
                    yield button
            yield Static("", id="edit-frame-header")
            # A Vertical that scrolls, not a VerticalScroll: that one would take up and down
            # for scrolling, which here go from field to field.
            with Vertical(id="edit-form"):
                for slot in FIELDS:
                    unit = SLOT_UNITS.get(slot, "")
                    with Horizontal(classes="slot-row"):
                        yield Label(Text(f"{slot} [{unit}]" if unit else slot), classes="slot-label")
                        yield Input(id=f"field-{slot}", name=slot, classes="slot-input")
                        yield Static("", id=f"origin-{slot}", classes="slot-origin")
                        yield Static("", id=f"message-{slot}", classes="slot-message")
            with VerticalScroll(id="lint-panel"):
                yield Static("lint: waiting for the knowledge file", id="lint-text")
            with Horizontal(id="edit-file"):
                yield Input(placeholder="knowledge file to open, or to save the edits to as a new file", id="edit-path")
                yield Button("Open", id="edit-open")
                yield Button("Save as", id="edit-save-as")

    def on_mount(self) -> None:
        # The app's knowledge is the file's: the other tabs keep it until an edit changes it.
        self.open(self.kb.path, self.kb)

    def on_show(self) -> None:
        if self._lint_pending:
            self._start_lint()

    # -- opening and state --------------------------------------------------------------
    def open(self, path: Path | str | None, kb: KnowledgeBase | None = None) -> str | None:
        """Edit the knowledge file at ``path`` (shipped files read-only); returns an error or None.

        ``kb``, when given, is the file's knowledge already loaded.
        """
        if path is None:
            self._status(Text("This knowledge has no file to edit.", style="red"))
            return "no file"
        try:
            editor = KnowledgeEditor(path, read_only=is_shipped_knowledge(path), check_each=True)
            kb = kb or editor.knowledge()
        except CmrKbError as exc:
            self._status(Text(str(exc), style="red"))
            return str(exc)
        self.editor, self.kb = editor, kb
        self._saved_history = []
        self._refresh(self.kb.root, reparse=False)
        return None

    def unsaved_edits(self) -> list[str]:
        """Labels of the edits made since the last save, for the quit prompt."""
        if self.editor is None:
            return []
        history, saved = self.editor.history, self._saved_history
        if history[: len(saved)] == saved:
            return history[len(saved) :]
        return ["(edits saved before were undone)", *history]

    @property
    def modified(self) -> bool:
        return self.editor is not None and self.editor.modified

    def _status(self, text: Text, error: str | None = None) -> None:
        """The status line: ``text``, and ``error`` in red on a line of its own."""
        if error is not None:
            text = Text.assemble(text, "\n", (error, "red"))
        self.query_one("#edit-status", Static).update(text)

    def _describe_state(self, note: str = "") -> Text:
        editor = self.editor
        if editor is None:
            return Text("")
        text = Text(str(editor.path), style="bold")
        if editor.read_only:
            text.append("  read-only (a shipped file): Save as a new file, path box below", style="yellow")
        text.append("\n")
        text.append(*(("modified, not saved", "yellow") if editor.modified else ("saved",)))
        if editor.history:
            text.append(f"; last edit: {editor.history[-1]}")
        if note:
            text.append(f"; {note}")
        return text

    # -- showing ------------------------------------------------------------------------
    def _refresh(self, frame: str | None = None, reparse: bool = True) -> None:
        """After any change: the tree, the form of ``frame`` (or the current one), the buttons, the lint."""
        assert self.editor is not None
        if reparse:
            self.kb = self.editor.knowledge()
        if frame is None or frame not in self.kb.frames:
            frame = self.frame if self.frame in self.kb.frames else self.kb.root
        self._fill_tree(frame)
        self.show_frame(frame)
        self._status(self._describe_state())
        self.query_one("#edit-undo", Button).disabled = not self.editor.can_undo
        self.query_one("#edit-redo", Button).disabled = not self.editor.can_redo
        self._start_lint()

    def _fill_tree(self, selected: str) -> None:
        tree = self.query_one("#edit-tree", Tree)
        tree.clear()
        tree.root.set_label(self.kb.header.name)
        nodes = {}

        def add(name: str, parent) -> None:
            label = Text.assemble(name, (f"  L{self.kb.level(name)}", "dim"))
            children = self.kb.children(name)
            node = parent.add(label, data=name, expand=True) if children else parent.add_leaf(label, data=name)
            nodes[name] = node
            for child in children:
                add(child, node)

        add(self.kb.root, tree.root)
        tree.root.expand()
        self.frame = selected
        tree.move_cursor(nodes[selected])

    def on_tree_node_highlighted(self, event: Tree.NodeHighlighted) -> None:
        if event.node.data is not None and event.node.data != self.frame:
            self.show_frame(event.node.data)

    def on_tree_node_selected(self, event: Tree.NodeSelected) -> None:
        if event.node.data is not None:
            if event.node.data != self.frame:
                self.show_frame(event.node.data)
            self.query_one("#field-doc", Input).focus()

    def show_frame(self, name: str) -> None:
        """Fill the form with frame ``name``: its own values editable, inherited ones with their origin."""
        assert self.editor is not None
        self.frame = name
        info = describe_frame(self.kb, name)
        own = self.editor.own_values(name)
        parent = info["parent"]
        inherited = describe_frame(self.kb, parent)["slots"] if parent else {}
        children = self.kb.children(name)
        self.query_one("#edit-frame-header", Static).update(
            Text.assemble(
                (name, "bold"),
                f"  is_a {parent or '- (the root)'}   level {info['level']}   "
                f"level of abstraction {info['level_of_abstraction']}   "
                f"children: {', '.join(children) if children else 'none'}",
            )
        )
        self._shown = {}
        for slot in FIELDS:
            field = self.query_one(f"#field-{slot}", Input)
            origin = self.query_one(f"#origin-{slot}", Static)
            if slot == "doc":
                value = self.kb.frame(name).doc
                field.placeholder, text, where = "free text", value, "own" if value else ""
            else:
                text = format_slot_value(own[slot]) if slot in own else ""
                if slot in inherited:
                    field.placeholder = format_slot_value(inherited[slot]["value"])
                    where = "own" if slot in own else f"from {inherited[slot]['from']}"
                elif slot in info["defaults"]:
                    field.placeholder = format_slot_value(info["defaults"][slot])
                    where = "own" if slot in own else "default"
                else:
                    field.placeholder, where = "", "own" if slot in own else ""
            field.value = text
            self._shown[slot] = text
            origin.update(where)
            self.query_one(f"#message-{slot}", Static).update("")

    # -- field edits --------------------------------------------------------------------
    def action_next_field(self, step: int) -> None:
        focused = self.app.focused
        if isinstance(focused, Input) and focused.name in FIELDS:
            index = (FIELDS.index(focused.name) + step) % len(FIELDS)
            field = self.query_one(f"#field-{FIELDS[index]}", Input)
            field.focus()
            field.scroll_visible()

    def on_input_submitted(self, event: Input.Submitted) -> None:
        if event.input.id == "edit-path":
            event.stop()
            self.open_from_path()
        elif event.input.name in FIELDS:
            event.stop()
            self.apply_field(event.input.name, event.value)

    def on_input_blurred(self, event: Input.Blurred) -> None:
        # Leaving a field applies what was typed, as Enter does: an edit is never dropped silently.
        name = event.input.name
        if name in FIELDS and event.input.value != self._shown.get(name):
            self.apply_field(name, event.input.value)

    def apply_pending(self) -> bool:
        """Apply what was typed in the focused field and not yet applied; False when it was refused."""
        focused = self.app.focused
        if isinstance(focused, Input) and focused.name in FIELDS and focused.value != self._shown.get(focused.name):
            return self.apply_field(focused.name, focused.value)
        return True

    def apply_field(self, slot: str, text: str) -> bool:
        """Set (or, when empty, unset) slot ``slot`` of the current frame; returns whether it was taken."""
        if self.editor is None or self.frame is None:
            return False
        text = text.strip()
        message = self.query_one(f"#message-{slot}", Static)
        own = self.editor.own_values(self.frame)
        try:
            if slot == "doc":
                if text == self.kb.frame(self.frame).doc:
                    return True
                self.editor.set(self.frame, {}, doc=text)
            elif not text:
                if slot not in own:
                    return True
                self.editor.unset(self.frame, [slot])
            else:
                value = parse_slot_assignment(f"{slot}={text}")[1]
                if slot in own and own[slot] == value:
                    return True
                self.editor.set(self.frame, {slot: value})
        except CmrKbError as exc:
            message.update(Text(_message(exc, self.frame, slot), style="red"))
            return False
        self._refresh()
        return True

    # -- frame edits --------------------------------------------------------------------
    def _dialog(
        self, title: str, fields: list[tuple[str, str, Any]], apply: Callable[[dict[str, Any]], str | None]
    ) -> None:
        """Push an edit dialog; ``apply`` runs the edit and returns the frame to select afterwards."""
        chosen: list[str | None] = []

        def run(values: dict[str, Any]) -> None:
            chosen.append(apply(values))

        def done(applied: bool | None) -> None:
            if applied:
                self._refresh(chosen[-1] if chosen else None)
            self.query_one("#edit-tree", Tree).focus()

        self.app.push_screen(EditDialog(title, fields, run), done)

    def action_add_frame(self) -> None:
        if self.editor is None or self.frame is None:
            return
        editor = self.editor

        def apply(values: dict[str, Any]) -> str:
            name = values["name"].strip()
            slots = dict(parse_slot_assignment(part) for part in values["slots"].split(";") if part.strip())
            editor.add(name, values["parent"].strip(), values["doc"].strip() or None, slots)
            return name

        self._dialog(
            "Add a frame",
            [
                ("name", "name", Input(placeholder="NewFrame", id="add-name")),
                ("parent", "is_a (parent)", Input(value=self.frame, id="add-parent")),
                (
                    "slots",
                    "its own slots, SLOT=VALUE; SLOT=VALUE: at least what tells it from its parent",
                    Input(placeholder="tip_mass=0.2", id="add-slots"),
                ),
                ("doc", "doc", Input(placeholder="what the model is", id="add-doc")),
            ],
            apply,
        )

    def action_rename_frame(self) -> None:
        if self.editor is None or self.frame is None:
            return
        editor, old = self.editor, self.frame

        def apply(values: dict[str, Any]) -> str:
            editor.rename(old, values["name"].strip())
            return values["name"].strip()

        self._dialog(
            f"Rename {old} (every is_a naming it follows)",
            [("name", "new name", Input(value=old, id="rename-name"))],
            apply,
        )

    def action_move_frame(self) -> None:
        if self.editor is None or self.frame is None:
            return
        editor, name = self.editor, self.frame
        options = [(f, f) for f in self.kb.frames if f != name]

        def apply(values: dict[str, Any]) -> str:
            if values["parent"] is Select.BLANK or values["parent"] is None:
                raise KnowledgeFileError("choose the new parent")
            editor.move(name, str(values["parent"]))
            return name

        current = self.kb.frame(name).parent
        select: Select[str] = Select(
            options, value=current if current else Select.BLANK, id="move-parent", prompt="new parent"
        )
        self._dialog(f"Re-parent {name}", [("parent", "is_a", select)], apply)

    def action_remove_frame(self) -> None:
        if self.editor is None or self.frame is None:
            return
        editor, name = self.editor, self.frame
        parent = self.kb.frame(name).parent
        children = self.kb.children(name)

        def apply(values: dict[str, Any]) -> str | None:
            editor.remove(name, reparent=bool(values["reparent"]))
            return parent

        label = f"{name} has children ({', '.join(children)})" if children else f"{name} has no children"
        self._dialog(
            f"Remove {name}?",
            [("reparent", label, Checkbox(f"move its children to {parent}", value=False, id="remove-reparent"))],
            apply,
        )

    def on_button_pressed(self, event: Button.Pressed) -> None:
        actions = {
            "edit-add": self.action_add_frame,
            "edit-rename": self.action_rename_frame,
            "edit-move": self.action_move_frame,
            "edit-remove": self.action_remove_frame,
            "edit-undo": self.action_undo,
            "edit-redo": self.action_redo,
            "edit-save": self.action_save,
            "edit-open": self.open_from_path,
            "edit-save-as": self.save_as,
        }
        if event.button.id in actions:
            event.stop()
            actions[event.button.id]()

    # -- history and files ----------------------------------------------------------------
    def action_undo(self) -> None:
        if self.editor is not None:
            self._after_history("undo", "undid", self.editor.undo())

    def action_redo(self) -> None:
        if self.editor is not None:
            self._after_history("redo", "redid", self.editor.redo())

    def _after_history(self, action: str, verb: str, label: str | None) -> None:
        if label is None:
            self.app.notify(f"Nothing to {action}.", severity="warning")
            return
        self._refresh()
        self._status(self._describe_state(f"{verb}: {label}"))

    def action_save(self) -> None:
        if not self.apply_pending():
            self._status(self._describe_state(), "Not saved: a value typed in the form was refused (see beside it).")
            return
        error = self.save()
        if error is not None:
            self._status(self._describe_state(), error)

    def save(self) -> str | None:
        """Save through the library's atomic writer; returns the refusal, or None when saved."""
        if self.editor is None:
            return "no file is open"
        try:
            result = self.editor.save()
        except CmrKbError as exc:
            return str(exc)
        self._saved_history = self.editor.history
        self._refresh()
        through = (
            f"{result.through} is a symbolic link: saved the file it points to, {result.path}; "
            if result.through is not None
            else ""
        )
        self._status(self._describe_state(f"{through}previous version kept as {result.backup}"))
        self.post_message(self.KnowledgeChanged(self.kb))
        return None

    def save_as(self) -> None:
        """Save the edited file to the path typed above (a new file), which is edited from then on."""
        path = self.query_one("#edit-path", Input).value.strip()
        if self.editor is None:
            return
        if not path:
            self._status(self._describe_state(), "Type the new file's path in the box above.")
            return
        try:
            self.editor.save_as(Path(path).expanduser())
        except CmrKbError as exc:
            self._status(self._describe_state(), str(exc))
            return
        self._saved_history = self.editor.history
        self._refresh()
        self.post_message(self.KnowledgeChanged(self.kb))

    def open_from_path(self) -> None:
        """Open the file typed above for editing (refused while there are unsaved edits)."""
        path = self.query_one("#edit-path", Input).value.strip()
        if not path:
            self._status(self._describe_state(), "Type the path of the file to open above.")
            return
        if self.modified:
            self._status(self._describe_state(), "Unsaved edits: save them (or undo them) before opening another file.")
            return
        if self.open(Path(path).expanduser()) is not None:
            return  # the error is on the status line; the previous file stays open
        self.post_message(self.KnowledgeChanged(self.kb))

    # -- lint -----------------------------------------------------------------------------
    def _shown_on_screen(self) -> bool:
        node: Any = self
        while node is not None and hasattr(node, "display"):
            if not node.display:
                return False  # e.g. the Edit tab is not the active one
            node = node.parent
        return True

    def _start_lint(self) -> None:
        if not self._shown_on_screen():
            self._lint_pending = True
            self.query_one("#lint-text", Static).update("lint: runs when the Edit tab is shown")
            return
        self._lint_pending = False
        self._lint_generation += 1
        self.query_one("#lint-text", Static).update("lint: running ...")
        self._lint(self.kb, self._lint_generation)

    @work(thread=True, exclusive=True, group="lint")
    def _lint(self, kb: KnowledgeBase, generation: int) -> None:
        try:
            report: LintReport | str = lint_knowledge(kb)
        except Exception as exc:  # noqa: BLE001 - a lint failure is shown in its panel, the editor goes on
            report = f"{type(exc).__name__}: {exc}" if not isinstance(exc, CmrKbError) else str(exc)
        try:
            self.app.call_from_thread(self._show_lint, report, generation)
        except RuntimeError:
            pass  # the app has closed meanwhile: there is no panel to show it in

    def _show_lint(self, report: LintReport | str, generation: int) -> None:
        if generation != self._lint_generation:
            return  # the lint of a state already edited further
        text = self.query_one("#lint-text", Static)
        if isinstance(report, str):
            self.lint_report = None
            text.update(Text(f"lint failed: {report}", style="red"))
            return
        self.lint_report = report
        out = Text.assemble(
            ("lint", "bold"), f" of the edited knowledge: {report.errors} errors, {report.warnings} warnings"
        )
        for f in report.findings:
            out.append("\n")
            out.append(f.severity, style=_SEVERITY_STYLE.get(f.severity, ""))
            out.append(f" [{f.check}] {f.message}")
            if f.remedy:
                out.append(f"\n    {f.remedy}", style="dim")
        text.update(out)
