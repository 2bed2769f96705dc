"""The cmr-kb app: one tab per job; later issues add Measure, Control and Rules tabs."""

from __future__ import annotations

from textual.app import App, ComposeResult
from textual.widgets import Footer, Header, TabbedContent, TabPane

from cmr_kb.kb import DiscriminationNet, KnowledgeBase
from cmr_kb.measure import ModalPacket
from tui.identify_view import IdentifyPane
from tui.net_view import NetPane

__all__ = ["CmrKbApp", "run_app"]


class CmrKbApp(App):
    """Terminal UI over the cmr-kb library.

    Parameters
    ----------
    kb : KnowledgeBase
        The model space to show.
    packet : ModalPacket, optional
        A packet to preload on the Identify tab.
    """

    CSS_PATH = "app.tcss"
    TITLE = "cmr-kb"
    BINDINGS = [
        ("n", "show_tab('net')", "Net"),
        ("i", "show_tab('identify')", "Identify"),
        ("q", "quit", "Quit"),
    ]

    def __init__(self, kb: KnowledgeBase, packet: ModalPacket | None = None):
        super().__init__()
        self.kb = kb
        self.net = DiscriminationNet.from_knowledge(kb)
        self.packet = packet
        self.sub_title = str(kb.path or kb.header.name)

    def compose(self) -> ComposeResult:
        yield Header()
        with TabbedContent(initial="identify" if self.packet is not None else "net"):
            with TabPane("Net", id="net"):
                yield NetPane(self.kb, self.net)
            with TabPane("Identify", id="identify"):
                yield IdentifyPane(self.kb, self.net, self.packet)
        yield Footer()

    _FOCUS = {"net": "#net-tree", "identify": "#packet-path"}

    def action_show_tab(self, tab: str) -> None:
        self.query_one(TabbedContent).active = tab

    def on_tabbed_content_tab_activated(self, event: TabbedContent.TabActivated) -> None:
        # Keys go where the user expects after switching: the tree, or the packet path.
        target = self._FOCUS.get(event.pane.id or "")
        if target:
            self.query_one(target).focus()


def run_app(kb: KnowledgeBase, packet: ModalPacket | None = None) -> None:
    """Run the app in the terminal until the user quits."""
    CmrKbApp(kb, packet).run()
