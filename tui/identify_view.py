"""The Identify pane: read a packet or a measurement, identify it in a worker, show the trace or the parameters.

The input is any file ``cmr-kb identify`` takes, read by
:func:`cmr_kb.measure.packet_from_file`: a packet (.toml, .json, UFF dataset 55), or
time data or FRFs (.npz, .csv, UFF dataset 58), whose modes are extracted first; the
warnings of the reading (too few modes for J, a low sample rate) are shown under it.

Three identifications: the model search alone (its step-by-step queue), the
identification cycle of Corollary 3 (form and parameters) and EST (parameters on the
a-priori form); the last two show the parameter table with standard errors and
identifiability, as ``identify --params`` / ``--est`` print it.  "Design for it"
(key d) hands the identified form to the Control tab, and after a cycle or EST its
identified parameters too (as ``design`` takes an ``identify --params --json`` file).
"""

from __future__ import annotations

from pathlib import Path

from rich.text import Text
from textual import work
from textual.app import ComposeResult
from textual.containers import Horizontal, Vertical
from textual.message import Message
from textual.widgets import Button, DataTable, Input, ProgressBar, Select, Static

from cmr_kb.errors import CmrKbError
from cmr_kb.identify import SEARCHES, SearchResult, estimate_est, identify_cycle, identify_model
from cmr_kb.inputs import os_error_line
from cmr_kb.kb import DiscriminationNet, KnowledgeBase
from cmr_kb.measure import packet_from_file
from cmr_kb.modal import ModalPacket

from .busy import BusyPane
from .fields import named_input

_STEP_WIDTH, _ACTION_WIDTH = 4, 34

#: What the Identify tab runs: (label, key).
IDENTIFICATIONS = (("model search", "search"), ("cycle: form + params", "cycle"), ("EST: a-priori form", "est"))

__all__ = ["IdentifyPane"]


class IdentifyPane(BusyPane, Vertical):
    """Packet path, search choice and Run; then the result and the step-by-step queue."""

    PROGRESS, BUTTON, STATUS, HOLDER = "#search-progress", "#run-search", "#search-result", "#trace-table"
    BINDINGS = [("d", "send_to_control", "Design for it")]

    def __init__(self, kb: KnowledgeBase, net: DiscriminationNet, packet: ModalPacket | None = None, **kwargs):
        super().__init__(**kwargs)
        self.kb = kb
        self.net = net
        self.packet = packet
        # The file the packet was read from (None: sent by the Measure tab), and what reading it warned of.
        self.source_path: str | None = packet.path if packet is not None else None
        self.warnings: list[str] = []
        self.result: SearchResult | None = None
        # After a cycle or EST: the form and its identified parameters (slot units).
        self.identified: tuple[str, dict[str, float]] | None = None

    def compose(self) -> ComposeResult:
        with Horizontal(id="identify-controls"):
            preset = (self.packet.path or "") if self.packet is not None else ""
            yield named_input("packet or measurement file", value=preset, id="packet-path")
            yield Select([(s, s) for s in SEARCHES], value="best-first", allow_blank=False, id="search-kind")
            yield Select(list(IDENTIFICATIONS), value="search", allow_blank=False, id="identification-kind")
            yield Button("Run search", id="run-search", variant="primary")
            yield Button("Design for it", id="send-to-control", disabled=True)
        yield ProgressBar(total=None, show_eta=False, id="search-progress")
        yield Static(self._packet_summary(), id="packet-summary")
        yield Static("", id="search-result")
        yield DataTable(id="trace-table", zebra_stripes=True)

    class ModelChosen(Message):
        """Posted when the user sends the identified model on to the Control tab.

        ``parameters``: the identified slot values (slot units) after a cycle or EST, else {}.
        """

        def __init__(self, model: str, parameters: dict[str, float] | None = None) -> None:
            super().__init__()
            self.model = model
            self.parameters = dict(parameters or {})

    def on_mount(self) -> None:
        self.query_one("#search-progress", ProgressBar).display = False
        self._set_columns()

    def _set_columns(self) -> None:
        # The queue column takes what the step and action columns leave of the pane and its
        # cells wrap, so a long queue stays readable at 120 columns.
        table = self.query_one("#trace-table", DataTable)
        table.clear(columns=True)
        width = self.size.width or self.app.size.width
        table.add_column("step", width=_STEP_WIDTH)
        table.add_column("action", width=_ACTION_WIDTH)
        table.add_column("queue (model@level = J; ~ a bound)", width=max(24, width - _STEP_WIDTH - _ACTION_WIDTH - 8))

    def _packet_summary(self) -> Text:
        if self.packet is None:
            return Text("No packet loaded.")
        p = self.packet
        shapes = f", shapes at {len(p.sensors_x or [])} sensors" if p.has_shapes else ", frequencies only"
        text = Text(f"packet: {len(p.omega)} modes at " + ", ".join(f"{f:.3f}" for f in p.freq_hz) + f" Hz{shapes}")
        # A Text, not markup: a warning may hold brackets ("[0, 1)").
        for warning in self.warnings:
            text.append(f"\nwarning: {warning}", style="yellow")
        return text

    def on_button_pressed(self, event: Button.Pressed) -> None:
        if event.button.id == "run-search":
            self.start_search()
        elif event.button.id == "send-to-control":
            self.send_to_control()

    def action_send_to_control(self) -> None:
        self.send_to_control()

    def chosen(self) -> tuple[str, dict[str, float]] | None:
        """What "Design for it" sends: the model and its identified parameters ({} after a search)."""
        if self.identified is not None:
            return self.identified[0], dict(self.identified[1])
        if self.result is not None:
            return self.result.model, {}
        return None

    def send_to_control(self) -> None:
        """Send the identified model (and parameters) to the Control tab, which designs a controller for it."""
        chosen = self.chosen()
        if chosen is not None:
            self.post_message(self.ModelChosen(*chosen))

    def _clear(self, packet: bool = True) -> None:
        """Forget the previous result (and packet): what stays on screen must belong to the input shown."""
        if packet:
            self.packet = None
            self.source_path = None
            self.warnings = []
        self.result = None
        self.identified = None
        self.query_one("#packet-summary", Static).update(self._packet_summary())
        self.query_one("#trace-table", DataTable).clear()
        self.query_one("#send-to-control", Button).disabled = True

    def on_input_submitted(self, event: Input.Submitted) -> None:
        self.start_search()

    def start_search(self) -> None:
        """Read the file named in the input (if changed) and run the chosen identification, in a worker."""
        path = self.query_one("#packet-path", Input).value.strip()
        # A typed path wins over a packet sent from the Measure tab.
        source: ModalPacket | str | None = path if path and path != self.source_path else self.packet
        if source is None:
            self.query_one("#search-result", Static).update("[red]Give a packet or measurement file first.[/red]")
            return
        search = self.query_one("#search-kind", Select).value
        kind = str(self.query_one("#identification-kind", Select).value)
        label = {
            "search": f"running {search} search",
            "cycle": "running the identification cycle",
            "est": "running EST",
        }[kind]
        reading = "reading the file, then " if isinstance(source, str) else ""
        self.set_busy(True, f"{reading}{label} ...")
        self._search(source, str(search), kind)

    def _loaded(self, packet: ModalPacket, warnings: list[str], path: str) -> None:
        """The packet read from ``path`` is the tab's packet now, shown with its warnings."""
        self.packet, self.warnings, self.source_path = packet, warnings, path
        self.query_one("#packet-summary", Static).update(self._packet_summary())

    @work(thread=True, exclusive=True)
    def _search(self, source: ModalPacket | str, search: str, kind: str = "search") -> None:
        try:
            if isinstance(source, str):
                # Extracting the modes of a measurement takes a moment: here, off the UI thread.
                try:
                    packet, warnings, _ = packet_from_file(Path(source), self.kb.header.modes)
                except (CmrKbError, OSError) as exc:
                    # OSError: a directory, an unreadable file, said as the CLI says it.
                    message = str(exc) if isinstance(exc, CmrKbError) else os_error_line(exc)
                    self.app.call_from_thread(self._read_failed, message)
                    return
                self.app.call_from_thread(self._loaded, packet, warnings, source)
            else:
                packet = source
            if kind == "search":
                result = identify_model(self.kb, packet, search, net=self.net)
            elif kind == "cycle":
                # The packet records whether its shapes have unit modal mass; the library reads it.
                result = identify_cycle(self.kb, packet, search=search)
            else:
                result = estimate_est(self.kb, packet)  # on the a-priori form
        except CmrKbError as exc:
            self.app.call_from_thread(self.show_error, str(exc))
            return
        show = self._show_result if kind == "search" else self._show_parameters
        self.app.call_from_thread(show, result)

    def show_error(self, message: str) -> None:
        self._clear(packet=False)
        super().show_error(message)

    def _read_failed(self, message: str) -> None:
        """The file named could not be read: nothing of an earlier packet stays on screen."""
        self._clear()
        super().show_error(message)

    def _show_result(self, result: SearchResult) -> None:
        self.set_busy(False)
        self.result = result
        self.identified = None
        verdict = "match" if result.match else f"no model within epsilon = {result.epsilon:g}"
        self.query_one("#search-result", Static).update(
            f"[b]{result.model}[/b]  model evaluation J = {result.J:.4g}  ({verdict});  {result.search}: "
            f"{result.evaluations} of {result.models_in_space} models evaluated"
        )
        self.query_one("#send-to-control", Button).disabled = False
        self._set_columns()
        table = self.query_one("#trace-table", DataTable)
        for step in result.trace:
            table.add_row(str(step.step), Text(step.action), Text(step.queue_text), height=None)

    def _show_parameters(self, result) -> None:
        """A cycle's or EST's result: the form, J, and the parameter table."""
        self.set_busy(False)
        doc = result.to_dict()
        cycles = doc.get("cycles")
        how = (
            f"cycle: {len(cycles)} cycle(s), {'converged' if doc.get('converged') else 'NOT converged'}"
            if cycles is not None
            else "EST on the a-priori form"
        )
        verdict = "match" if doc["J"] <= self.kb.header.epsilon else f"J above epsilon = {self.kb.header.epsilon:g}"
        self.query_one("#search-result", Static).update(
            f"[b]{doc['model']}[/b]  model evaluation J = {doc['J']:.4g}  ({verdict});  {how};  "
            f"frequency RMS {100 * doc['frequency_rms']:.3g}%, mean MAC {doc['mean_mac']:.4f}"
        )
        self.result = None
        self.identified = (doc["model"], dict(doc["parameters"]))
        self.query_one("#send-to-control", Button).disabled = False
        table = self.query_one("#trace-table", DataTable)
        table.clear(columns=True)
        for column in ("parameter", "value", "prior", "std. error", "identifiable", "unit"):
            table.add_column(column)
        for slot, row in doc["params"].items():
            stderr = "-" if row["stderr"] is None else f"{row['stderr']:.3g}"
            table.add_row(
                slot,
                f"{row['value']:.6g}",
                f"{row['prior']:.6g}",
                stderr,
                "yes" if row["identifiable"] else "no",
                row["unit"],
            )
