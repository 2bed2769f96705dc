"""The Measure pane: simulate a modal test of a plant, see FRFs and coherence, extract modes, send them on."""

from __future__ import annotations

import numpy as np
from textual import work
from textual.app import ComposeResult
from textual.containers import Horizontal, Vertical
from textual.message import Message
from textual.widgets import Button, DataTable, Input, ProgressBar, Select, Static
from textual_plotext import PlotextPlot

from cmr_kb.errors import CmrKbError
from cmr_kb.kb import KnowledgeBase
from cmr_kb.measure import EXCITATIONS, FRFData, ModalExtraction, modal_analysis, simulate_test
from cmr_kb.measure.pipeline import EXTRACTION_METHODS
from cmr_kb.measure.plant import SENSOR_KINDS, parse_overrides, split_overrides
from cmr_kb.measure.simulate import TimeData
from cmr_kb.modal import ModalPacket

from .busy import BusyPane
from .fields import named_input
from .plots import draw_lines, draw_points

__all__ = ["MeasurePane"]

_PLOT_POINTS = 1500

#: The modes table's formats: the digits the extraction determines.  Each mode's fit window is
#: bounded by half-power lines, so round-off that moves one line in or out of it moves the
#: frequency by up to about 2e-6 and the damping ratio and the MAC by up to about 1e-3,
#: relative; the digits beyond would differ from one machine to the next.
FREQUENCY_FORMAT, DAMPING_FORMAT, QUALITY_FORMAT = "#.5g", ".4f", ".3f"


class MeasurePane(BusyPane, Vertical):
    """Plant, overrides, noise and excitation; Simulate; FRF and coherence plots; the modes table."""

    class PacketReady(Message):
        """Posted when the user sends the extracted packet to identification."""

        def __init__(self, packet: ModalPacket) -> None:
            super().__init__()
            self.packet = packet

    PROGRESS, BUTTON, STATUS, HOLDER = "#measure-progress", "#run-measure", "#measure-summary", "#modes-table"

    def __init__(self, kb: KnowledgeBase, **kwargs):
        super().__init__(**kwargs)
        self.kb = kb
        self.data: TimeData | None = None
        self.frf: FRFData | None = None
        self.extraction: ModalExtraction | None = None

    def compose(self) -> ComposeResult:
        models = self.kb.candidates()
        with Horizontal(classes="measure-controls"):
            yield Select([(m, m) for m in models], value=models[0], allow_blank=False, id="plant-frame")
            # The placeholder fits the field's 26 cells at 120 columns; the tooltip has the full example.
            yield Input(
                placeholder="overrides, e.g. EI=8.27",
                id="plant-overrides",
                tooltip="slot overrides of the plant, e.g. EI=8.27 tip_mass=0.05",
            )
            yield named_input("noise", value="0.1", id="plant-noise")
            yield Select([(e, e) for e in EXCITATIONS], value="random", allow_blank=False, id="plant-excitation")
            yield Button("Simulate", id="run-measure", variant="primary")
            yield Button("Send to Identify", id="send-packet", disabled=True)
        with Horizontal(classes="measure-controls"):
            yield named_input("duration [s]", value="", placeholder="duration [s] (auto)", id="plant-duration")
            yield named_input("seed", value="1", id="plant-seed")
            yield Select(
                [(f"{k} sensors", k) for k in SENSOR_KINDS], value="acceleration", allow_blank=False, id="plant-sensor"
            )
            # The methods of `cmr-kb modal --method`: FRF peaks (circle), LSCF, and the time-domain ERA and SSI.
            yield Select(
                [(f"{m} method", m) for m in EXTRACTION_METHODS], value="circle", allow_blank=False, id="measure-method"
            )
        yield ProgressBar(total=None, show_eta=False, id="measure-progress")
        yield Static("Choose a plant and press Simulate.", id="measure-summary")
        with Horizontal(id="measure-plots"):
            yield PlotextPlot(id="frf-plot")
            yield PlotextPlot(id="coherence-plot")
        table = DataTable(id="modes-table", zebra_stripes=True)
        table.add_columns("mode", "f [Hz]", "zeta", "MPC", "coherence", "MAC to neighbours")
        yield table

    def on_mount(self) -> None:
        self.query_one("#measure-progress", ProgressBar).display = False

    def on_input_submitted(self, event: Input.Submitted) -> None:
        """Enter in any of the tab's fields runs it, as the button would."""
        if not self.query_one(self.BUTTON, Button).disabled:
            self.start_measure()

    def on_button_pressed(self, event: Button.Pressed) -> None:
        if event.button.id == "run-measure":
            self.start_measure()
        elif event.button.id == "send-packet" and self.extraction is not None:
            self.post_message(self.PacketReady(self.extraction.packet(self.kb.header.modes, source="Measure tab")))

    def start_measure(self) -> None:
        """Read the settings and simulate + extract in a worker."""
        summary = self.query_one("#measure-summary", Static)
        try:
            # The same check as `simulate --set`: a misspelt slot is refused, not ignored.
            overrides = parse_overrides(split_overrides(self.query_one("#plant-overrides", Input).value))
        except CmrKbError as exc:
            summary.update(f"[red]overrides: {exc}[/red]")
            return
        try:
            noise = float(self.query_one("#plant-noise", Input).value or 0)
            duration_text = self.query_one("#plant-duration", Input).value.strip()
            duration = float(duration_text) if duration_text else None
            seed = int(self.query_one("#plant-seed", Input).value or 0)
        except ValueError:
            summary.update("[red]noise and duration must be numbers, seed a whole number[/red]")
            return
        if noise < 0 or (duration is not None and not duration > 0):
            summary.update("[red]noise must be >= 0 and duration > 0[/red]")
            return
        settings = dict(
            frame=str(self.query_one("#plant-frame", Select).value),
            overrides=overrides,
            kind=str(self.query_one("#plant-excitation", Select).value),
            noise=noise,
            duration=duration,
            seed=seed,
            sensor=str(self.query_one("#plant-sensor", Select).value),
            method=str(self.query_one("#measure-method", Select).value),
        )
        self.set_busy(True, f"simulating a {settings['kind']} test of {settings['frame']} ...")
        self._measure(settings)

    @work(thread=True, exclusive=True)
    def _measure(self, settings: dict) -> None:
        frame = settings.pop("frame")
        method = settings.pop("method")
        try:
            data = simulate_test(self.kb, frame, **settings)
            frf, extraction = modal_analysis(data, method=method)
        except (CmrKbError, TypeError) as exc:
            self.app.call_from_thread(self.show_error, str(exc))
            return
        self.app.call_from_thread(self._show, frame, data, frf, extraction, settings["seed"])

    def _show(self, frame: str, data: TimeData, frf: FRFData, extraction: ModalExtraction, seed: int) -> None:
        self.set_busy(False)
        self.data, self.frf, self.extraction = data, frf, extraction
        warnings = ("; " + "; ".join(extraction.warnings)) if extraction.warnings else ""
        self.query_one("#measure-summary", Static).update(
            f"[b]{frame}[/b] plant: {len(data.force) / data.fs:.1f} s at {data.fs:g} Hz (seed {seed}), "
            f"{len(data.sensors_x)} {data.sensor_kind} sensors; {len(frf.f)} lines, df = {frf.df:.4g} Hz, "
            f"{frf.estimator}, {len(extraction.modes)} modes{warnings}"
        )
        self.query_one("#send-packet", Button).disabled = not extraction.modes
        table = self.query_one("#modes-table", DataTable)
        table.clear()
        for i, (m, nm) in enumerate(zip(extraction.modes, extraction.neighbour_mac), start=1):
            table.add_row(
                str(i),
                format(m.frequency_hz, FREQUENCY_FORMAT),
                format(m.damping, DAMPING_FORMAT),
                *(format(v, QUALITY_FORMAT) for v in (m.mpc, m.coherence, nm)),
            )
        step = max(1, len(frf.f) // _PLOT_POINTS)
        f = frf.f[1::step].tolist()
        # log10 on a linear axis: plotext's log-scale axis crashes on re-render.
        magnitude = np.log10(np.sum(np.abs(frf.H[:, 1::step]) ** 2, axis=0) + 1e-300) / 2
        draw_lines(
            self.query_one("#frf-plot", PlotextPlot),
            f,
            [(magnitude.tolist(), None)],
            f"log10 |H| ({frf.sensor_kind} per force, sensor sum)",
            "f [Hz]",
        )
        diagram = extraction.stabilization
        if diagram is not None and diagram.rows:
            # The stabilization diagram of LSCF, ERA or SSI (as `modal --plot` draws it): the poles
            # per model order, those stable from the order below apart.
            rows = diagram.rows
            draw_points(
                self.query_one("#coherence-plot", PlotextPlot),
                [
                    ([r[1] for r in rows if not r[3]], [r[0] for r in rows if not r[3]], "pole"),
                    ([r[1] for r in rows if r[3]], [r[0] for r in rows if r[3]], "stable"),
                ],
                f"stabilization diagram ({extraction.method})",
                "f [Hz]",
                "model order",
            )
        else:
            draw_lines(
                self.query_one("#coherence-plot", PlotextPlot),
                f,
                [(frf.coherence[:, 1::step].mean(axis=0).tolist(), None)],
                "coherence (sensor mean)",
                "f [Hz]",
            )
