"""The Control pane: design an output-feedback gain in a worker; gain, pole table, response plots."""

from __future__ import annotations

from textual import work
from textual.app import ComposeResult
from textual.containers import Horizontal, Vertical
from textual.widgets import Button, DataTable, Input, ProgressBar, Select, Static
from textual_plotext import PlotextPlot

from cmr_kb.control import (
    ROLLOFF_FACTOR,
    DesignReport,
    design_controller,
    loop_table,
    rate_from_text,
    rolloff_from_text,
)
from cmr_kb.errors import CmrKbError
from cmr_kb.kb import KnowledgeBase

from .busy import BusyPane
from .fields import named_input
from .plots import draw_lines

__all__ = ["ControlPane"]

#: Plot at most this many points per curve (the response has tens of thousands of samples).
_PLOT_POINTS = 800


def _authority(report: DesignReport) -> str:
    """The authority used and, for a sampled design, the margins on the evaluation model."""
    text = f"; r = {report.settings['r']:.4g}"
    m = report.margins
    if m is None:
        return text + " (continuous design)"
    gm = (">=" if m.gain_margin_is_bound else "") + f"{m.gain_margin_db:.1f}"
    dm = (">=" if m.delay_margin_is_bound else "") + f"{m.delay_margin_samples:.2f}"
    short = "" if m.meets_goals else " [red]margins SHORT[/red]"
    dropped = report.settings.get("rolloff_dropped")
    rolloff = (
        f", roll-off {report.rolloff_rad_s:.4g} rad/s"
        if report.rolloff_rad_s is not None
        else f", roll-off dropped (zeta_1 {dropped['first_mode_damping']:.4f} with it)"
        if dropped
        else ""
    )
    return (
        f"{text} at {report.rate_hz:g} Hz{' with delay' if report.delay else ''}{rolloff}: evaluation model "
        f"zeta_1 {m.first_mode_damping:.4f}, gain margin {gm} dB, delay margin {dm} samples{short}"
    )


class ControlPane(BusyPane, Vertical):
    """Model, sensing, Q, R and zeta; Design; then G, the closed-loop table and the plots."""

    PROGRESS, BUTTON, STATUS, HOLDER = "#design-progress", "#run-design", "#design-summary", "#pole-table"

    def __init__(self, kb: KnowledgeBase, **kwargs):
        super().__init__(**kwargs)
        self.kb = kb
        self.report: DesignReport | None = None
        # Identified parameters handed over by the Identify tab, for the model they belong to.
        self.identified: tuple[str, dict[str, float]] | None = None

    def compose(self) -> ComposeResult:
        models = self.kb.candidates()
        default = "ClMass" if "ClMass" in models else models[0]
        with Horizontal(id="control-controls"):
            yield Select([(m, m) for m in models], value=default, allow_blank=False, id="design-model")
            yield Select(
                [("moment-rate", "moment-rate"), ("disp-vel", "disp-vel")],
                value="moment-rate",
                allow_blank=False,
                id="design-sensing",
            )
            yield Select(
                [("Q = energy", "energy"), ("Q = inverse-eig", "inverse-eig")],
                value="energy",
                allow_blank=False,
                id="design-q",
            )
            yield named_input("r", value="auto", placeholder="r (auto)", id="design-r")
            # The border title names the field; the tooltip says what empty means.
            yield named_input(
                "zeta",
                value="",
                id="design-zeta",
                tooltip="damping ratio of the design (empty: the model's)",
            )
            yield Button("Design", id="run-design", variant="primary")
        with Horizontal(id="control-controls-2"):
            yield named_input("pairs", value="", placeholder="pairs (all)", id="design-pairs")
            yield named_input("modes", value="", placeholder="modes (NM)", id="design-modes")
            yield Select([(f"plant: {m}", m) for m in models], prompt="plant: the model", id="design-plant")
            yield named_input(
                "rate [Hz]",
                value="500",
                id="design-rate",
                tooltip="the controller's sample rate [Hz]; 'continuous' for the continuous design",
            )
            yield Select(
                [("1-sample delay", True), ("no delay", False)], value=True, allow_blank=False, id="design-delay"
            )
            yield named_input(
                "roll-off",
                value="3",
                id="design-rolloff",
                tooltip="sampled designs: the output filter's corner as a multiple of the first elastic "
                "frequency; 'none' for no filter",
            )
        yield ProgressBar(total=None, show_eta=False, id="design-progress")
        yield Static("Choose a model and press Design.", id="design-summary")
        # Stacked, not side by side: the three loops' columns need the full width at 120 columns.
        with Vertical(id="design-tables"):
            gain = DataTable(id="gain-table")
            yield gain
            poles = DataTable(id="pole-table", zebra_stripes=True)
            poles.add_columns(
                "mode", "uncontrolled |s|", "zeta", "design model |s|", "zeta", "actual plant |s|", "zeta"
            )
            yield poles
        with Horizontal(id="design-plots"):
            yield PlotextPlot(id="velocity-plot")
            yield PlotextPlot(id="input-plot")

    def on_mount(self) -> None:
        self.query_one("#design-progress", ProgressBar).display = False

    def on_input_submitted(self, event: Input.Submitted) -> None:
        """Enter in any of the tab's fields runs it, as the button would."""
        if not self.query_one(self.BUTTON, Button).disabled:
            self.start_design()

    def on_button_pressed(self, event: Button.Pressed) -> None:
        if event.button.id == "run-design":
            self.start_design()

    def design_for(self, model: str, parameters: dict[str, float] | None = None) -> None:
        """Design for ``model`` (e.g. the Identify tab's result) with the other settings as they are.

        ``parameters``: identified slot values (slot units) for the design model; they
        apply while ``model`` stays the chosen one (another form has other slots).
        """
        self.identified = (model, dict(parameters)) if parameters else None
        self.query_one("#design-model", Select).value = model
        self.start_design()

    def _number(self, widget_id: str, kind: type, name: str):
        text = self.query_one(widget_id, Input).value.strip()
        if not text:
            return None
        try:
            return kind(text)
        except ValueError:
            raise ValueError(
                f"{name} must be {'a whole number' if kind is int else 'a number'}, not {text!r}"
            ) from None

    def start_design(self) -> None:
        """Read the settings and run the design in a worker."""
        summary = self.query_one("#design-summary", Static)
        try:
            # The library reads r ("auto" or a number) and refuses a bad one, as for the CLI.
            r = self.query_one("#design-r", Input).value.strip() or None
            zeta = self._number("#design-zeta", float, "zeta")
            pairs = self._number("#design-pairs", int, "pairs")
            n_modes = self._number("#design-modes", int, "modes")
            rate_hz = rate_from_text(self.query_one("#design-rate", Input).value)
            rolloff_text = self.query_one("#design-rolloff", Input).value.strip()
            try:
                rolloff = ROLLOFF_FACTOR if not rolloff_text else rolloff_from_text(rolloff_text)
            except ValueError as exc:
                raise ValueError(f"roll-off: {exc}") from None
        except (ValueError, CmrKbError) as exc:
            summary.update(f"[red]{exc}[/red]")
            return
        if n_modes is not None and n_modes < 1:
            summary.update("[red]modes must be at least 1[/red]")
            return
        plant = self.query_one("#design-plant", Select)
        settings = dict(
            frame=str(self.query_one("#design-model", Select).value),
            sensing=str(self.query_one("#design-sensing", Select).value),
            q=str(self.query_one("#design-q", Select).value),
            r=r,
            damping_ratio=zeta,
            pairs=pairs,
            n_modes=n_modes,
            plant_frame=None if plant.is_blank() else str(plant.value),
            rate_hz=rate_hz,
            delay=bool(self.query_one("#design-delay", Select).value),
            rolloff=rolloff,
        )
        if self.identified is not None and self.identified[0] == settings["frame"]:
            settings["parameters"] = dict(self.identified[1])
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
        settle = (
            f"settles to 5% in {report.settling_time_s:.2f} s"
            if report.settling_time_s is not None
            else "does not settle"
        )
        at = ""
        if self.identified is not None and self.identified[0] == report.model:
            at = " at the identified " + ", ".join(f"{k} = {v:.5g}" for k, v in self.identified[1].items())
        self.query_one("#design-summary", Static).update(
            # Not the step count: it follows the floating-point path (5 or 7 steps between numpy
            # releases for the same gain); `cmr-kb design` prints it.
            f"[b]{report.model}[/b]{at}: quadratic cost J = {fb.J:.5g} ({state}); actual plant "
            f"({report.plant.n_states} states) {plant}; {settle}; peak input {report.peak_input:.3g}"
            + _authority(report)
        )
        gain = self.query_one("#gain-table", DataTable)
        gain.clear(columns=True)
        gain.add_columns("G", *[s.label() for s in report.design.sensors])
        for act, row in zip(report.design.actuators, report.G):
            gain.add_row(act.label(), *[f"{g:+.4e}" for g in row])
        poles = self.query_one("#pole-table", DataTable)
        poles.clear()
        for row in loop_table(report):
            # |s| and zeta rather than re +/- j im: three loops side by side fit 120 columns.
            cells = [str(row.order)]
            for p in (row.open_loop, row.design, row.plant):
                cells += ["-" if p is None else f"{p.frequency:.4f}", "-" if p is None else f"{p.damping:.5f}"]
            poles.add_row(*cells)
        self._plot(report)

    def _plot(self, report: DesignReport) -> None:
        if report.response is None:
            return
        r = report.response
        step = max(1, len(r.t) // _PLOT_POINTS)
        t = r.t[::step].tolist()
        draw_lines(
            self.query_one("#velocity-plot", PlotextPlot),
            t,
            [(r.outputs[0, ::step].tolist(), None)],
            f"velocity at x = {report.response_x:g} m [m/s]",
            "t [s]",
        )
        draw_lines(
            self.query_one("#input-plot", PlotextPlot),
            t,
            [(r.outputs[1 + k, ::step].tolist(), act.label()) for k, act in enumerate(report.design.actuators)],
            "control inputs",
            "t [s]",
        )
