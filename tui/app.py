"""The cmr-kb app: one tab per job (Net, Measure, Identify, Control, Rules, Loop, Campaign, Edit)."""

from __future__ import annotations

from typing import Any, Callable, Iterable

from textual.app import App, ComposeResult, SystemCommand
from textual.binding import Binding
from textual.screen import Screen
from textual.widgets import Button, Footer, Header, Input, TabbedContent, TabPane

from cmr_kb.kb import DiscriminationNet, KnowledgeBase
from cmr_kb.modal import ModalPacket

from .busy import BusyPane
from .campaign_view import CampaignPane
from .control_view import ControlPane
from .edit_view import EditDialog, EditPane, QuitDialog
from .identify_view import IdentifyPane
from .loop_view import LoopPane
from .measure_view import MeasurePane
from .net_view import NetPane
from .rules_view import RulesPane

__all__ = ["CmrKbApp", "run_app"]


class CmrKbApp(App[None]):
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
        ("m", "show_tab('measure')", "Measure"),
        ("i", "show_tab('identify')", "Identify"),
        ("c", "show_tab('control')", "Control"),
        ("r", "show_tab('rules')", "Rules"),
        ("l", "show_tab('loop')", "Loop"),
        ("g", "show_tab('campaign')", "Campaign"),
        ("e", "show_tab('edit')", "Edit"),
        ("q", "quit", "Quit"),
        # An Input has no use for Escape: it hands the keys back to the tab.
        Binding("escape", "leave_field", "Leave field"),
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
            with TabPane("Measure", id="measure"):
                yield MeasurePane(self.kb)
            with TabPane("Identify", id="identify"):
                yield IdentifyPane(self.kb, self.net, self.packet)
            with TabPane("Control", id="control"):
                yield ControlPane(self.kb)
            with TabPane("Rules", id="rules"):
                yield RulesPane(self.kb)
            with TabPane("Loop", id="loop"):
                yield LoopPane()
            with TabPane("Campaign", id="campaign"):
                yield CampaignPane()
            with TabPane("Edit", id="edit"):
                yield EditPane(self.kb)
        yield Footer()

    # Focus starts on a widget that does not take letters, so the footer keys work at once.
    _FOCUS = {
        "net": "#net-tree",
        "measure": "#run-measure",
        "identify": "#run-search",
        "control": "#run-design",
        "rules": "#run-rule-tests",
        "loop": "#run-loop",
        "campaign": "#run-campaign",
        "edit": "#edit-tree",
    }

    #: The app's own commands in the palette: (title, help, action).
    COMMANDS_OF_THE_APP = (
        ("Net tab", "the discrimination net and the frames' slots", "show_tab('net')"),
        ("Measure tab", "simulate a modal test of a plant", "show_tab('measure')"),
        ("Identify tab", "search the net for the model of a packet", "show_tab('identify')"),
        ("Control tab", "design an output-feedback controller", "show_tab('control')"),
        ("Rules tab", "rule tests and the live monitor", "show_tab('rules')"),
        ("Loop tab", "the adaptive loop in time on a scenario", "show_tab('loop')"),
        ("Campaign tab", "many trials: identification accuracy, false alarms", "show_tab('campaign')"),
        ("Edit tab", "author the knowledge file: frames, own slots, undo, lint, save", "show_tab('edit')"),
        ("Simulate a test", "run the Measure tab's test with its settings", "run('measure')"),
        ("Run the search", "identify the Identify tab's packet", "run('identify')"),
        ("Design the controller", "design with the Control tab's settings", "run('control')"),
        (
            "Design for the identified model",
            "send the Identify tab's result to Control and design",
            "identified_to_control",
        ),
        ("Run the rule tests", "run the Rules tab's rule-test files", "run('rules')"),
        ("Run the scenario", "run the Loop tab's scenario with every method", "run('loop')"),
        ("Feed the packet to the monitor", "process the Rules tab's packet file", "feed_monitor"),
        ("Run the campaign", "run the Campaign tab's campaign (resuming its results folder)", "run('campaign')"),
    )

    def on_mount(self) -> None:
        # Focus from the app, once: a pane that focused its own widget on mount
        # could pull TabbedContent to its tab while another one is the initial.
        self._focus_tab(self.query_one(TabbedContent).active)

    # While a tab's worker runs its button is disabled and cannot take the focus: its table does.
    _FOCUS_WHEN_BUSY = {
        "measure": "#modes-table",
        "identify": "#trace-table",
        "control": "#pole-table",
        "rules": "#decision-log",
        "campaign": "#campaign-table",
    }

    def _focus_tab(self, tab: str) -> None:
        target = self._FOCUS.get(tab)
        if target:
            widget = self.query_one(target)
            if widget.disabled and tab in self._FOCUS_WHEN_BUSY:
                widget = self.query_one(self._FOCUS_WHEN_BUSY[tab])
            widget.focus()

    def on_measure_pane_packet_ready(self, message: MeasurePane.PacketReady) -> None:
        """A measured packet goes to the Identify tab, and the search runs on it."""
        pane = self.query_one(IdentifyPane)
        pane.packet = message.packet
        self.query_one("#packet-path", Input).value = ""
        self.action_show_tab("identify")
        pane.start_search()

    def action_show_tab(self, tab: str) -> None:
        self.query_one(TabbedContent).active = tab

    def check_action(self, action: str, parameters: tuple[object, ...]) -> bool | None:
        # The footer offers Escape only where it does something: in a text field.
        if action == "leave_field":
            return isinstance(self.focused, Input)
        if isinstance(self.screen, (EditDialog, QuitDialog)) and action in ("show_tab", "run", "quit"):
            return False  # the Edit tab's dialogs answer first
        return True

    def action_leave_field(self) -> None:
        """Escape in a text field gives the focus back to the tab's run button."""
        if isinstance(self.focused, Input):
            self._focus_tab(self.query_one(TabbedContent).active)

    def action_run(self, tab: str) -> None:
        """Run the main job of a tab (as its primary button would), showing the tab."""
        self.action_show_tab(tab)
        {
            "measure": lambda: self.query_one(MeasurePane).start_measure(),
            "identify": lambda: self.query_one(IdentifyPane).start_search(),
            "control": lambda: self.query_one(ControlPane).start_design(),
            "rules": lambda: self.query_one(RulesPane).run_tests(),
            "loop": lambda: self.query_one(LoopPane).start_run(),
            "campaign": lambda: self.query_one(CampaignPane).start_run(),
        }[tab]()

    def action_feed_monitor(self) -> None:
        self.action_show_tab("rules")
        self.query_one(RulesPane).feed_packet()

    def action_identified_to_control(self) -> None:
        chosen = self.query_one(IdentifyPane).chosen()
        if chosen is None:
            self.notify("Run a search on the Identify tab first.", severity="warning")
            return
        self._design_for(*chosen)

    def on_identify_pane_model_chosen(self, message: IdentifyPane.ModelChosen) -> None:
        self._design_for(message.model, message.parameters)

    def _design_for(self, model: str, parameters: dict[str, float] | None = None) -> None:
        self.query_one(ControlPane).design_for(model, parameters)
        self.action_show_tab("control")

    def get_system_commands(self, screen: Screen[Any]) -> Iterable[SystemCommand]:
        """textual's own commands, then the app's (tabs and the job of each tab)."""
        yield from super().get_system_commands(screen)
        for title, help_text, action in self.COMMANDS_OF_THE_APP:
            yield SystemCommand(title, help_text, lambda action=action: self.run_action(action))

    async def on_tabbed_content_tab_activated(self, event: TabbedContent.TabActivated) -> None:
        if event.pane.id != "edit":
            await self.use_knowledge(self.query_one(EditPane).kb)
        # Keys go where the user expects after switching: the tree, or the packet path.
        self._focus_tab(event.pane.id or "")

    async def on_edit_pane_knowledge_changed(self, message: EditPane.KnowledgeChanged) -> None:
        await self.use_knowledge(message.kb)

    async def use_knowledge(self, kb: KnowledgeBase) -> None:
        """Rebuild the Net, Measure, Identify and Control tabs on ``kb`` (the Edit tab's edited knowledge).

        A tab whose worker is running keeps the knowledge it has until the next tab switch.
        """
        if kb is self.kb:
            return
        net = DiscriminationNet.from_knowledge(kb)
        # Each tab's pane class and how to rebuild it from the pane it replaces.
        rebuild: tuple[tuple[str, type[Any], Callable[[Any], Any]], ...] = (
            ("net", NetPane, lambda old: NetPane(kb, net)),
            ("measure", MeasurePane, lambda old: MeasurePane(kb)),
            ("identify", IdentifyPane, lambda old: IdentifyPane(kb, net, old.packet)),
            ("control", ControlPane, lambda old: ControlPane(kb)),
        )
        for tab, pane_class, make in rebuild:
            old = self.query_one(pane_class)
            if old.kb is kb or (isinstance(old, BusyPane) and old.query_one(old.BUTTON, Button).disabled):
                continue
            await old.remove()
            await self.query_one(f"#{tab}", TabPane).mount(make(old))
        if all(self.query_one(pane_class).kb is kb for _tab, pane_class, _make in rebuild):
            self.kb, self.net = kb, net
        edited = self.query_one(EditPane).modified
        self.sub_title = str(kb.path or kb.header.name) + ("  (edited, not saved)" if edited else "")

    async def action_quit(self) -> None:
        """Quit; with unsaved edits on the Edit tab, ask first: save and quit, quit, or stay."""
        pane = self.query_one(EditPane)
        pane.apply_pending()  # a value typed and not yet applied counts as an edit
        if not pane.modified:
            self.exit()
            return

        def answer(quit_: bool | None) -> None:
            if quit_:
                self.exit()

        self.push_screen(QuitDialog(pane), answer)


def run_app(kb: KnowledgeBase, packet: ModalPacket | None = None) -> None:
    """Run the app in the terminal until the user quits."""
    CmrKbApp(kb, packet).run()
