"""The Net pane: the discrimination net as a tree, and the selected frame's slots and modes."""

from __future__ import annotations

import json

from textual.app import ComposeResult
from textual.containers import Horizontal, Vertical
from textual.widgets import DataTable, Static, Tree

from cmr_kb.errors import CmrKbError
from cmr_kb.kb import DiscriminationNet, KnowledgeBase
from cmr_kb.structures import describe_frame, describe_modes

__all__ = ["NetPane"]


class NetPane(Horizontal):
    """Tree of frames on the left; slots (own against inherited) and frequencies on the right."""

    def __init__(self, kb: KnowledgeBase, net: DiscriminationNet, **kwargs):
        super().__init__(**kwargs)
        self.kb = kb
        self.net = net

    def compose(self) -> ComposeResult:
        tree: Tree[str] = Tree(f"{self.kb.header.name} ({self.net.models_in_space} models)", id="net-tree")
        nodes = {}
        for row in self.net.summary():
            label = f"{row.name}  [dim]L{row.level} LA{row.level_of_abstraction}[/dim]"
            parent = nodes.get(row.parent, tree.root)
            if self.net.children(row.name):
                nodes[row.name] = parent.add(label, data=row.name, expand=True)
            else:
                nodes[row.name] = parent.add_leaf(label, data=row.name)
        tree.root.expand()
        yield tree
        with Vertical(id="frame-detail"):
            yield Static("Select a frame.", id="frame-header")
            yield Static("", id="frame-modes")
            table = DataTable(id="slot-table", zebra_stripes=True, cursor_type="row")
            table.add_columns("slot", "value", "from", "")
            yield table

    def on_tree_node_highlighted(self, event: Tree.NodeHighlighted) -> None:
        if event.node.data is not None:
            self.show_frame(event.node.data)

    def on_tree_node_selected(self, event: Tree.NodeSelected) -> None:
        if event.node.data is not None:
            self.show_frame(event.node.data)

    def show_frame(self, name: str) -> None:
        """Fill the detail panel with frame ``name``."""
        info = describe_frame(self.kb, name)
        header = (
            f"[b]{name}[/b]  is_a {info['parent'] or '-'}   level {info['level']}   "
            f"level of abstraction {info['level_of_abstraction']}"
        )
        if info["doc"]:
            header += f"\n{info['doc']}"
        self.query_one("#frame-header", Static).update(header)
        table = self.query_one("#slot-table", DataTable)
        table.clear()
        for slot, sv in info["slots"].items():
            own = sv["from"] == name
            table.add_row(slot, json.dumps(sv["value"]), sv["from"], "own" if own else "inherited", key=slot)
        for slot, value in info["defaults"].items():
            table.add_row(slot, json.dumps(value), "-", "default", key=slot)
        modes = self.query_one("#frame-modes", Static)
        if not info["candidate"]:
            modes.update("The root frame is not a model: it holds what every model shares.")
            return
        try:
            data = describe_modes(self.kb, name)
        except CmrKbError as exc:
            modes.update(f"[red]{exc}[/red]")
            return
        freqs = "  ".join(f"{f:.3f}" for f in data["freq_hz"])
        rigid = f"  (+{data['rigid_body_modes']} rigid-body)" if data["rigid_body_modes"] else ""
        modes.update(f"natural frequencies (Hz): {freqs}{rigid}")
