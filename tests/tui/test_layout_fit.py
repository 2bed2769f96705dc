"""Every tab at 120x40 fits its terminal: no table cuts columns, no text is cut.

Asserted from the laid-out widgets, independent of the snapshot pictures: for the
active tab (in the state of tests/tui/tab_states.py) and for the app's frame around
it (header, tab bar, footer),

- every DataTable's columns fit its region: the sum of the columns' rendered widths
  (content width plus cell padding) is at most the width the table has for them, and
  in a column of fixed width no one-line cell and no heading is wider than the column;
- every Static (Label, the tab bar's tabs), Button and footer key shows all of its
  text: it is not clipped by the screen or by a container that does not scroll, and
  the lines its text needs at its width fit its height (and, for a Button or footer
  key, whose text does not wrap, the text's width fits its width), and no footer key
  is under another (the command palette's key is docked over the footer's right end);
- every empty Input shows its whole placeholder (what the field is for), and every
  Input that holds a value and has a placeholder (its only label) shows its whole name
  on its border instead (the placeholder is gone once the field is filled).
"""

from __future__ import annotations

import asyncio

from rich.cells import cell_len
from rich.text import Text
from textual.app import App, ComposeResult
from textual.containers import Vertical
from textual.errors import NoWidget
from textual.geometry import Size
from textual.widget import Widget
from textual.widgets import Button, DataTable, Footer, Input, Label, Static, TabbedContent

from .tab_states import ROOT, SIZE, TABS, make_app

try:  # the footer's key widget (textual >= 0.63)
    from textual.widgets._footer import FooterKey
except ImportError:  # pragma: no cover - an older textual has no key widgets
    FooterKey = ()


def _text_width(value: object) -> int:
    """Cells of the widest line of a table cell or heading."""
    text = value if isinstance(value, Text) else Text(str(value))
    return max((cell_len(line.plain) for line in text.split("\n")), default=0)


def _shown(widget: Widget) -> bool:
    """Whether the widget is on screen at all (displayed, in the layout, with a size)."""
    node: Widget | None = widget
    while isinstance(node, Widget):
        if not node.display or not node.visible:
            return False
        node = node.parent if isinstance(node.parent, Widget) else None
    return widget.size.width > 0 and widget.size.height > 0


def _clipped_by_a_fixed_container(widget: Widget) -> bool:
    """Whether part of ``widget`` lies outside what the screen shows, not reachable by scrolling."""
    try:
        geometry = widget.screen.find_widget(widget)
    except NoWidget:
        return True
    if geometry.region.intersection(geometry.clip) == geometry.region:
        return False
    # Clipped: acceptable only inside a container the user can scroll to the rest. Not the
    # footer: it scrolls only as textual's fallback, and a key run off its end is not seen.
    node = widget.parent
    while isinstance(node, Widget):
        if (node.allow_vertical_scroll or node.allow_horizontal_scroll) and not isinstance(node, Footer):
            return False
        node = node.parent
    return True


def table_problems(table: DataTable) -> list[str]:
    """Columns of ``table`` that do not fit (empty when every column and cell shows whole)."""
    problems = []
    name = f"DataTable #{table.id}"
    available = table.scrollable_content_region.width
    widths = {key: column.get_render_width(table) for key, column in table.columns.items()}
    if sum(widths.values()) > available:
        problems.append(
            f"{name}: columns need {sum(widths.values())} cells, the table has {available} "
            f"({', '.join(f'{c.label.plain or repr(c.label.plain)}={widths[k]}' for k, c in table.columns.items())})"
        )
    for key, column in table.columns.items():
        if column.auto_width:
            continue  # sized to its widest cell and heading
        if _text_width(column.label) > column.width:
            problems.append(f"{name}: heading {column.label.plain!r} is wider than its column ({column.width})")
        for row_key, row in table.rows.items():
            if row.height != 1:
                continue  # a row of height auto wraps its cells
            cell = table.get_cell(row_key, key)
            if _text_width(cell) > column.width:
                problems.append(
                    f"{name}: cell {str(cell)!r} of column {column.label.plain!r} is cut "
                    f"({_text_width(cell)} > {column.width})"
                )
    if _clipped_by_a_fixed_container(table):
        problems.append(f"{name}: the table is clipped by the screen or its container")
    return problems


def text_problems(widget: Widget) -> list[str]:
    """How the text of a Static, Button or footer key is cut (empty when it shows whole)."""
    name = f"{type(widget).__name__}" + (f" #{widget.id}" if widget.id else "")
    box = widget.content_region.size
    problems = []
    if _clipped_by_a_fixed_container(widget):
        problems.append(f"{name}: clipped by the screen or its container")
    if isinstance(widget, Static):
        needed = widget.get_content_height(box, widget.app.size, box.width)
        if needed > box.height:
            problems.append(f"{name}: its text needs {needed} lines at width {box.width}, it has {box.height}")
    else:  # a Button's or footer key's text does not wrap
        needed_width = widget.get_content_width(Size(10_000, box.height), widget.app.size)
        if needed_width > box.width:
            problems.append(f"{name}: its text needs {needed_width} cells, it has {box.width}")
    if problems:
        problems[-1] += f": {str(widget.render())[:80]!r}"
    return problems


def placeholder_problems(field: Input) -> list[str]:
    """The placeholder of an empty Input, when it is wider than the field's text area."""
    if field.value or not field.placeholder:
        return []
    needed, width = cell_len(str(field.placeholder)), field.content_region.width
    if needed > width:
        return [f"Input #{field.id}: placeholder {field.placeholder!r} needs {needed} cells, it has {width}"]
    return []


def name_problems(field: Input) -> list[str]:
    """A filled Input whose placeholder named it: its border title must name it, whole.

    The title has the field's width less 6 cells (the corners, the padding around it and the
    line it sits on), as textual draws it on the 'tall' border of an Input."""
    if not field.value or not field.placeholder:
        return []
    if field.parent is not None and any(isinstance(w, Label) for w in field.parent.children):
        return []  # a form row: the Label beside the field names it
    title = str(field.border_title or "").replace("\\[", "[")
    if not title:
        return [f"Input #{field.id} holds {field.value!r} and nothing names it (its placeholder is gone)"]
    if cell_len(title) > field.outer_size.width - 6:
        return [
            f"Input #{field.id}: its name {title!r} needs {cell_len(title) + 6} cells, it has {field.outer_size.width}"
        ]
    return []


def layout_problems(app) -> list[str]:
    """Everything cut on the active tab and around it (header, tab bar, footer)."""
    tabs = app.screen.query(TabbedContent)
    active = tabs.first().active_pane if tabs else None
    problems = []
    for widget in app.screen.query("*"):
        if not _shown(widget):
            continue
        in_other_tab = (
            active is not None
            and active not in widget.ancestors_with_self
            and any(pane in widget.ancestors_with_self for pane in app.query("TabPane"))
        )
        if in_other_tab:
            continue
        if isinstance(widget, DataTable):
            problems += table_problems(widget)
        elif isinstance(widget, Input):
            problems += placeholder_problems(widget) + name_problems(widget)
        elif isinstance(widget, (Static, Button)) or (FooterKey and isinstance(widget, FooterKey)):
            problems += text_problems(widget)
    # The command-palette key is docked over the footer's right end: a key under it is hidden.
    keys = [key for key in app.screen.query(FooterKey)] if FooterKey else []
    for i, key in enumerate(keys):
        for other in keys[i + 1 :]:
            if key.region.overlaps(other.region):
                problems.append(f"footer keys {str(key.render())!r} and {str(other.render())!r} overlap")
    return problems


def test_every_tab_fits_120x40_as_it_opens_and_after_its_main_action(monkeypatch):
    # One app (each start costs about 0.8 s of CPU): every tab as it opens (empty tables, the
    # fields' placeholders), then every tab in the state of tab_states.py, which the snapshot
    # pictures show.
    monkeypatch.chdir(ROOT)

    async def scenario():
        app = make_app()
        opened, acted = {}, {}
        async with app.run_test(size=SIZE) as pilot:
            for tab in TABS:
                app.action_show_tab(tab)
                await pilot.pause()
                await app.workers.wait_for_complete()
                await pilot.pause()
                opened[tab] = layout_problems(app)
            for tab, bring_to_state in TABS.items():
                await bring_to_state(pilot)
                assert app.query_one(TabbedContent).active == tab
                acted[tab] = layout_problems(app)
        return opened, acted

    opened, acted = asyncio.run(scenario())
    assert opened == {tab: [] for tab in TABS}
    assert acted == {tab: [] for tab in TABS}


class _Cuts(App):
    """Made to cut: three 10-cell columns (12 with padding) in 30 cells, a 1-line box for 3 lines of
    text, a 10-cell button for a 19-cell label, a 14-cell field (8 or 10 for text, by
    the textual version's padding) for a 21-cell placeholder;
    and the same widgets where they fit."""

    CSS = """
    #narrow { width: 30; height: 4; }  #wide { width: 40; height: 4; }
    #box { height: 1; width: 20; }  #roomy { height: 3; width: 20; }
    Button { min-width: 0; }  #tight { width: 10; }  #loose { width: 25; }
    #field { width: 14; }  #broad { width: 30; }
    Vertical { height: auto; }
    """

    def compose(self) -> ComposeResult:
        with Vertical():
            yield DataTable(id="narrow")
            yield DataTable(id="wide")
            yield Static("one two three four five six seven eight nine ten eleven", id="box")
            yield Static("one two three four five six seven eight nine ten eleven", id="roomy")
            yield Button("A long button label", id="tight")
            yield Button("A long button label", id="loose")
            yield Input(placeholder="what the field is for", id="field")
            yield Input(placeholder="what the field is for", id="broad")

    def on_mount(self) -> None:
        for table in self.query(DataTable):
            for name in "abc":
                table.add_column(name, width=10)
            table.add_row("x" * 10, "y" * 12, "z")


def test_the_check_finds_what_is_cut_and_only_that():
    async def scenario():
        app = _Cuts()
        async with app.run_test(size=(60, 30)) as pilot:
            await pilot.pause()
            return layout_problems(app)

    problems = asyncio.run(scenario())
    # Expected from the sizes set above: 3 x (10 + 2) = 36 > 30; 'yyyyyyyyyyyy' 12 > 10 in both
    # tables; 55 cells of text need 3 lines at 20; a 19-cell label > 10; 21 > 14 - border - padding.
    assert len(problems) == 6, problems
    assert problems[0].startswith("DataTable #narrow: columns need 36 cells, the table has 30")
    assert problems[1] == "DataTable #narrow: cell 'yyyyyyyyyyyy' of column 'b' is cut (12 > 10)"
    assert problems[2] == "DataTable #wide: cell 'yyyyyyyyyyyy' of column 'b' is cut (12 > 10)"
    assert problems[3].startswith("Static #box: its text needs 3 lines at width 20, it has 1")
    assert problems[4].startswith("Button #tight: its text needs")
    assert problems[5].startswith("Input #field: placeholder 'what the field is for' needs 21 cells, it has ")
