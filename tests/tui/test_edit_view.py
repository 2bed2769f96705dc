"""The Edit tab (issue 11, section 3), driven headless with a Pilot at 120x40, by keys where a user types.

The values asserted are the ones typed and the shipped file's text: the saved
file must hold the typed values, load as a valid model space and keep every
comment line of the original.
"""

import asyncio

import pytest

from cmr_kb.kb import load_knowledge
from cmr_kb_tui import CmrKbApp
from cmr_kb_tui.edit_view import EditDialog, EditPane, QuitDialog
from tests.conftest import BEAMS
from tests.tui.steps import settle

SIZE = (120, 40)


def shown(widget) -> str:
    """The plain text a Static shows, on textual 0.86 (a RichVisual around rich Text) and 8 (Content)."""
    rendered = widget.render()
    inner = getattr(rendered, "_renderable", rendered)
    return getattr(inner, "plain", str(inner))


@pytest.fixture
def copy(tmp_path):
    path = tmp_path / "space.toml"
    path.write_text(BEAMS.read_text())
    return path


def comments(text: str) -> list[str]:
    return [line.split("#", 1)[1] for line in text.splitlines() if "#" in line]


async def lint_text(app, pilot) -> str:
    """The lint panel once the lint of the current state is shown (it runs in a worker)."""
    pane = app.query_one(EditPane)
    for _ in range(200):
        await settle(app, pilot)
        text = shown(app.query_one("#lint-text"))
        if text.startswith("lint of") and pane.lint_report is not None:
            return text
    raise AssertionError(f"the lint did not finish: {text!r}")


async def open_edit_tab(app, pilot, frame: str):
    await pilot.press("e")
    await settle(app, pilot)
    pane = app.query_one(EditPane)
    tree = app.query_one("#edit-tree")
    node = next(n for n in _nodes(tree.root) if n.data == frame)
    tree.move_cursor(node)
    await pilot.pause()
    assert pane.frame == frame
    return pane


def _nodes(node):
    for child in node.children:
        yield child
        yield from _nodes(child)


async def type_into(pilot, app, field_id: str, text: str):
    field = app.query_one(field_id)
    field.focus()
    field.value = ""
    await pilot.press(*text, "enter")
    await pilot.pause()


def test_edit_a_slot_refuse_a_bad_value_undo_redo_and_save(copy):
    original = copy.read_text()

    async def scenario():
        app = CmrKbApp(load_knowledge(copy))
        async with app.run_test(size=SIZE) as pilot:
            pane = await open_edit_tab(app, pilot, "ClSprg")
            assert app.query_one("#field-right_k").value == "400.0"
            assert shown(app.query_one("#origin-right_k")) == "own"
            # inherited values are shown with the frame they come from
            assert app.query_one("#field-EI").value == "" and app.query_one("#field-EI").placeholder == "7.875"
            assert shown(app.query_one("#origin-EI")) == "from Beam"
            await type_into(pilot, app, "#field-right_k", "500")
            assert app.query_one("#field-right_k").value == "500"
            assert load_knowledge(copy).slot_values("ClSprg")["right_k"] == 400.0  # not saved yet
            assert pane.kb.slot_values("ClSprg")["right_k"] == 500
            # a value the library refuses: its message beside the field, nothing changed
            text_before = pane.editor.text()
            await type_into(pilot, app, "#field-EI", "-3")
            assert "must be greater than 0, not -3" in shown(app.query_one("#message-EI"))
            assert pane.editor.text() == text_before and pane.editor.history == ["set ClSprg: right_k"]
            await type_into(pilot, app, "#field-sensors_x", "[0.5, 1.5]")
            assert "outside the beam [0, 1] m" in shown(app.query_one("#message-sensors_x"))
            # undo and redo from the keyboard, in the tree
            app.query_one("#edit-tree").focus()
            await pilot.press("ctrl+z")
            await pilot.pause()
            assert app.query_one("#field-right_k").value == "400.0" and not pane.modified
            await pilot.press("ctrl+y")
            await pilot.pause()
            assert app.query_one("#field-right_k").value == "500"
            # an own value emptied is inherited again (ClSprg's left comes from nowhere else: default free)
            await type_into(pilot, app, "#field-left", "")
            assert shown(app.query_one("#origin-left")) == "default"
            app.query_one("#edit-tree").focus()
            await pilot.press("ctrl+z", "ctrl+s")
            await settle(app, pilot)
            assert "previous version kept as" in shown(app.query_one("#edit-status"))
            assert not pane.modified

    asyncio.run(scenario())
    saved = copy.read_text()
    kb = load_knowledge(copy)  # the saved file validates
    assert kb.slot_values("ClSprg")["right_k"] == 500 and kb.slot_values("ClSprg")["left"] == "clamped"
    assert comments(saved) == comments(original)
    assert (copy.parent / "space.toml.bak").read_text() == original
    changed = [(a, b) for a, b in zip(original.splitlines(), saved.splitlines()) if a != b]
    assert changed == [("right_k = 400.0           # N/m", "right_k = 500           # N/m")]


# Opens the Edit tab like the slot-edit test above (the Pilot idiom); other edits follow.
def test_add_rename_re_parent_and_remove_frames_with_the_lint_following(copy):
    original = copy.read_text()

    async def scenario():
        app = CmrKbApp(load_knowledge(copy))
        async with app.run_test(size=SIZE) as pilot:
            pane = await open_edit_tab(app, pilot, "ClFree")
            assert "0 errors" in await lint_text(app, pilot)
            app.query_one("#edit-tree").focus()
            await pilot.press("a")
            await pilot.pause()
            assert isinstance(app.screen, EditDialog)
            assert app.screen.query_one("#add-parent").value == "ClFree"
            app.screen.query_one("#add-name").value = "ClMassTwin"
            app.screen.query_one("#add-name").focus()
            await pilot.press("enter")  # no distinguishing characteristic yet: refused in the dialog
            await pilot.pause()
            assert isinstance(app.screen, EditDialog)
            assert "sets no distinguishing characteristic" in shown(app.screen.query_one("#dialog-error"))
            # the same payload as ClMass: a model the sensors cannot tell from ClMass
            app.screen.query_one("#add-slots").value = "tip_mass=0.04"
            await pilot.click("#dialog-ok")
            await settle(app, pilot)
            assert not isinstance(app.screen, EditDialog)
            assert pane.frame == "ClMassTwin" and pane.kb.frame("ClMassTwin").parent == "ClFree"
            assert shown(app.query_one("#origin-left")) == "from ClFree"
            lint = await lint_text(app, pilot)
            assert "4 errors" in lint and "cannot separate ClMass and ClMassTwin" in lint
            # rename: every is_a follows
            tree = app.query_one("#edit-tree")
            tree.move_cursor(next(n for n in _nodes(tree.root) if n.data == "ClFree"))
            await pilot.pause()
            await pilot.press("f2")
            await pilot.pause()
            app.screen.query_one("#rename-name").value = "Cantilever"
            await pilot.click("#dialog-ok")
            await settle(app, pilot)
            assert pane.kb.children("Cantilever") == ["ClMass", "ClMassLg", "ClMassTwin"]
            # re-parent SprgMass under the cantilever
            tree.move_cursor(next(n for n in _nodes(tree.root) if n.data == "SprgMass"))
            await pilot.pause()
            await pilot.press("p")
            await pilot.pause()
            app.screen.query_one("#move-parent").value = "Cantilever"
            await pilot.click("#dialog-ok")
            await settle(app, pilot)
            assert pane.kb.frame("SprgMass").parent == "Cantilever"
            # remove: refused while it has children unless they move up
            tree.move_cursor(next(n for n in _nodes(tree.root) if n.data == "Cantilever"))
            await pilot.pause()
            await pilot.press("x")
            await pilot.pause()
            # The button is pressed, not clicked: the refusal's message grows the dialog, and a
            # click aimed before the layout settles lands on the checkbox and toggles it back.
            app.screen.query_one("#dialog-ok").press()
            await settle(app, pilot)
            assert "has children" in shown(app.screen.query_one("#dialog-error"))
            app.screen.query_one("#remove-reparent").value = True
            await pilot.pause()
            assert app.screen.query_one("#remove-reparent").value is True
            app.screen.query_one("#dialog-ok").press()
            await settle(app, pilot)
            assert "Cantilever" not in pane.kb.frames and pane.kb.frame("ClMass").parent == "Beam"
            assert pane.frame == "Beam"
            assert pane.editor.history == [
                "add ClMassTwin under ClFree",
                "rename ClFree to Cantilever",
                "move SprgMass under Cantilever",
                "remove Cantilever",
            ]
            app.query_one("#edit-tree").focus()
            await pilot.press("ctrl+z", "ctrl+z", "ctrl+z", "ctrl+z")
            await settle(app, pilot)
            assert pane.editor.text() == original and not pane.modified
            assert "0 errors" in await lint_text(app, pilot)

    asyncio.run(scenario())
    assert copy.read_text() == original


def test_quit_with_unsaved_edits_asks(copy):
    original = copy.read_text()

    async def scenario():
        app = CmrKbApp(load_knowledge(copy))
        async with app.run_test(size=SIZE) as pilot:
            await open_edit_tab(app, pilot, "ClMass")
            await type_into(pilot, app, "#field-tip_mass", "0.05")
            await pilot.press("ctrl+s")
            await pilot.pause()
            # up and down go from field to field: five down from tip_mass is damping_ratio
            await pilot.press("down", "down", "down", "down", "down", "up", "down")
            assert app.focused.id == "field-damping_ratio"
            await pilot.press("ctrl+u", *"0.02", "enter")
            await pilot.press("escape")  # out of the field: q is a key again, not text
            await pilot.press("q")
            await pilot.pause()
            assert isinstance(app.screen, QuitDialog)
            unsaved = shown(app.screen.query_one("#dialog-title"))
            assert "set ClMass: damping_ratio" in unsaved and "tip_mass" not in unsaved
            await pilot.press("q")  # the dialog answers first: no second dialog, no quit
            await pilot.click("#quit-cancel")
            await pilot.pause()
            assert not isinstance(app.screen, QuitDialog) and app.is_running
            await pilot.press("q")
            await pilot.pause()
            await pilot.click("#quit-save")
            await pilot.pause()
        assert app.return_code == 0

    asyncio.run(scenario())
    assert load_knowledge(copy).slot_values("ClMass")["tip_mass"] == 0.05
    assert load_knowledge(copy).slot_values("ClMass")["damping_ratio"] == 0.02
    assert comments(copy.read_text()) == comments(original)

    async def discard():
        app = CmrKbApp(load_knowledge(copy))
        async with app.run_test(size=SIZE) as pilot:
            await open_edit_tab(app, pilot, "ClMass")
            app.query_one("#field-tip_mass").focus()
            await pilot.press("ctrl+u", *"0.07")  # typed, not applied: quitting still asks
            # the app's quit (ctrl+q on textual 8, ctrl+c on 0.86), with the focus in the field
            await app.run_action("quit")
            await pilot.pause()
            assert "set ClMass: tip_mass" in shown(app.screen.query_one("#dialog-title"))
            await pilot.click("#quit-discard")
            await pilot.pause()

    saved = copy.read_text()
    asyncio.run(discard())
    assert copy.read_text() == saved


def test_the_shipped_file_is_read_only_and_saves_as_a_new_file(beams_kb, tmp_path):
    target = tmp_path / "mine.toml"

    async def scenario():
        app = CmrKbApp(beams_kb)
        async with app.run_test(size=SIZE) as pilot:
            pane = await open_edit_tab(app, pilot, "ClMass")
            assert "read-only" in shown(app.query_one("#edit-status"))
            await type_into(pilot, app, "#field-tip_mass", "0.05")
            app.query_one("#edit-tree").focus()
            await pilot.press("ctrl+s")
            await pilot.pause()
            assert "cmr-kb kb new --from default PATH" in shown(app.query_one("#edit-status"))
            await type_into(pilot, app, "#edit-path", str(target))  # Enter opens: refused, edits unsaved
            assert "Unsaved edits" in shown(app.query_one("#edit-status"))
            await pilot.click("#edit-save-as")
            await settle(app, pilot)
            assert pane.editor.path == target and not pane.modified
            assert "read-only" not in shown(app.query_one("#edit-status"))

    asyncio.run(scenario())
    assert BEAMS.read_text() != target.read_text()
    assert load_knowledge(target).slot_values("ClMass")["tip_mass"] == 0.05
    assert comments(target.read_text()) == comments(BEAMS.read_text())


def test_other_tabs_use_the_edited_knowledge(copy):
    async def scenario():
        app = CmrKbApp(load_knowledge(copy))
        async with app.run_test(size=SIZE) as pilot:
            await open_edit_tab(app, pilot, "ClFree")
            app.query_one("#edit-tree").focus()
            await pilot.press("a")
            await pilot.pause()
            app.screen.query_one("#add-name").value = "ClMassXL"
            app.screen.query_one("#add-slots").value = "tip_mass=0.25"
            await pilot.click("#dialog-ok")
            await settle(app, pilot)
            await pilot.press("n")  # leaving the tab: the other tabs take the edited knowledge, unsaved
            await settle(app, pilot)
            tree = app.query_one("#net-tree")
            assert "ClMassXL" in [n.data for n in _nodes(tree.root)]
            assert "not saved" in app.sub_title
            await pilot.press("c")
            await pilot.pause()
            options = [str(o) for o in app.query_one("#design-model")._options]
            assert any("ClMassXL" in o for o in options)
            assert app.kb.slot_values("ClMassXL")["tip_mass"] == 0.25

    asyncio.run(scenario())


def test_save_takes_the_value_typed_in_the_field(copy):
    async def scenario():
        app = CmrKbApp(load_knowledge(copy))
        async with app.run_test(size=SIZE) as pilot:
            await open_edit_tab(app, pilot, "ClSprg")
            app.query_one("#field-EI").focus()
            await pilot.press(*"8.25", "ctrl+s")  # no Enter
            await pilot.pause()
            assert "saved" in shown(app.query_one("#edit-status"))

    asyncio.run(scenario())
    kb = load_knowledge(copy)
    assert kb.effective_slots("ClSprg")["EI"].value == 8.25 and kb.effective_slots("ClSprg")["EI"].origin == "ClSprg"
