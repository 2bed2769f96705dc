"""The Control pane: design an output-feedback gain in a worker; gain, pole table, response plots."""

from __future__ import annotations

from textual import work
from textual.app import ComposeResult
from textual.containers import Horizontal, Vertical
from textual.widgets import Button, DataTable, Input, ProgressBar, Select, Static
from textual_plotext import PlotextPlot

from cmr_kb.control import DesignReport, design_controller, format_pole, loop_table
from cmr_kb.errors import CmrKbError
from cmr_kb.kb import KnowledgeBase
from tui.busy import BusyPane
from tui.plots import draw_lines

__all__ = ["ControlPane"]

#: Plot at most this many points per curve (the response has tens of thousands of samples).
_PLOT_POINTS = 800


class ControlPane(BusyPane, Vertical):
    """Model, sensing, Q, R and zeta; Design; then G, the closed-loop table and the plots."""

    PROGRESS, BUTTON, STATUS = "#design-progress", "#run-design", "#design-summary"

    def __init__(self, kb: KnowledgeBase, **kwargs):
        super().__init__(**kwargs)
        self.kb = kb
        self.report: DesignReport | None = None

    def compose(self) -> ComposeResult:
        models = self.kb.candidates()
        default = "ClMass" if "ClMass" in models else models[0]
        with Horizontal(id="control-controls"):
            yield Select([(m, m) for m in models], value=default, allow_blank=False, id="design-model")
            yield Select([("moment-rate", "moment-rate"), ("disp-vel", "disp-vel")], value="moment-rate",
                         allow_blank=False, id="design-sensing")
            yield Select([("Q = energy", "energy"), ("Q = inverse-eig", "inverse-eig")], value="energy",
                         allow_blank=False, id="design-q")
            yield Input(value="1.0", placeholder="r", id="design-r")
            yield Input(value="", placeholder="zeta (model's)", id="design-zeta")
            yield Button("Design", id="run-design", variant="primary")
        yield ProgressBar(total=None, show_eta=False, id="design-progress")
        yield Static("Choose a model and press Design.", id="design-summary")
        with Horizontal(id="design-tables"):
            gain = DataTable(id="gain-table")
            yield gain
            poles = DataTable(id="pole-table", zebra_stripes=True)
            poles.add_columns("order", "uncontrolled", "zeta", "design model", "zeta", "actual plant", "zeta")
            yield poles
        with Horizontal(id="design-plots"):
            yield PlotextPlot(id="velocity-plot")
            yield PlotextPlot(id="input-plot")

    def on_mount(self) -> None:
        self.query_one("#design-progress", ProgressBar).display = False

    def on_button_pressed(self, event: Button.Pressed) -> None:
        if event.button.id == "run-design":
            self.start_design()

    def start_design(self) -> None:
        """Read the settings and run the design in a worker."""
        summary = self.query_one("#design-summary", Static)
        try:
            r = float(self.query_one("#design-r", Input).value)
            zeta_text = self.query_one("#design-zeta", Input).value.strip()
            zeta = float(zeta_text) if zeta_text else None
        except ValueError:
            summary.update("[red]r and zeta must be numbers[/red]")
            return
        settings = dict(
            frame=str(self.query_one("#design-model", Select).value),
            sensing=str(self.query_one("#design-sensing", Select).value),
            q=str(self.query_one("#design-q", Select).value), r=r, zeta=zeta)
        self.set_busy(True, f"designing for {settings['frame']} ...")
        self._design(settings)

    @work(thread=True, exclusive=True)
    def _design(self, settings: dict) -> None:
        try:
            report = design_controller(self.kb, **settings)
        except CmrKbError as exc:
            self.app.call_from_thread(self.show_error, str(exc))
            return
        self.app.call_from_thread(self._show_report, report)

    def _show_report(self, report: DesignReport) -> None:
        self.set_busy(False)
        self.report = report
        fb = report.feedback
        state = "converged" if fb.converged else ("stalled at J's round-off" if fb.stalled else "NOT converged")
        plant = "stable" if report.plant_loop.stable else "UNSTABLE"
        settle = (f"settles to 5% in {report.settling_time_s:.2f} s" if report.settling_time_s is not None
                  else "does not settle")
        self.query_one("#design-summary", Static).update(
            f"[b]{report.model}[/b]: J = {fb.J:.5g} ({state}, {fb.iterations} steps); actual plant "
            f"({report.plant.n_states} states) {plant}; {settle}; peak input {report.peak_input:.3g}")
        gain = self.query_one("#gain-table", DataTable)
        gain.clear(columns=True)
        gain.add_columns("G", *[s.label() for s in report.design.sensors])
        for act, row in zip(report.design.actuators, report.G):
            gain.add_row(act.label(), *[f"{g:+.4e}" for g in row])
        poles = self.query_one("#pole-table", DataTable)
        poles.clear()
        for row in loop_table(report):
            cells = [str(row.order)]
            for p in (row.open_loop, row.design, row.plant):
                cells += [format_pole(p), "-" if p is None else f"{p.damping:.5f}"]
            poles.add_row(*cells)
        self._plot(report)

    def _plot(self, report: DesignReport) -> None:
        if report.response is None:
            return
        r = report.response
        step = max(1, len(r.t) // _PLOT_POINTS)
        t = r.t[::step].tolist()
        draw_lines(self.query_one("#velocity-plot", PlotextPlot), t, [(r.outputs[0, ::step].tolist(), None)],
                   f"velocity at x = {report.response_x:g} m [m/s]", "t [s]")
        draw_lines(self.query_one("#input-plot", PlotextPlot), t,
                   [(r.outputs[1 + k, ::step].tolist(), act.label()) for k, act in enumerate(report.design.actuators)],
                   "control inputs", "t [s]")
