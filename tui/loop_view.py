"""The Loop pane: run a scenario in a worker; live decision log, h and tip velocity, the comparison table
and the verdict (who wins each metric, by how much)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from rich.text import Text
from textual import work
from textual.app import ComposeResult
from textual.containers import Horizontal, Vertical
from textual.widgets import Button, DataTable, Input, ProgressBar, RichLog, Select, Static
from textual_plotext import PlotextPlot

from cmr_kb.errors import CmrKbError
from cmr_kb.kb.paths import shipped_names
from cmr_kb.loop import (
    UNCONTROLLED,
    Study,
    format_loop_event,
    is_notable,
    load_scenario,
    run_scenario,
    shipped_scenarios_dir,
    study,
)
from cmr_kb.loop.report import DIVERGED, r_unit, stability_mark
from cmr_kb.loop.study import ChangeResult
from cmr_kb.loop.verdict import verdict
from cmr_kb.rules import EventLog

from .busy import BusyPane
from .plots import draw_lines

__all__ = ["LoopPane"]

#: Plot at most this many points per curve.
_PLOT_POINTS = 800


def _short(value: float) -> str:
    """A percentage in at most 5 cells: 3 significant digits, whole numbers from 1000 on."""
    if not np.isfinite(value):
        return "inf" if value > 0 else "nan"
    return f"{value:.0f}" if abs(value) >= 1000 else f"{value:.3g}"


def _targets(rows: list[ChangeResult]) -> str:
    """The first-mode damping the designs' r was chosen for, or that r was given."""
    targets = sorted({r.target_damping for r in rows if r.target_damping is not None})
    if not targets:
        return "r given"
    return "r for zeta_1 = " + ", ".join(f"{t:g}" for t in targets)


class _LiveLog(EventLog):
    """An in-memory event log that also shows each notable event in the pane, from the worker thread."""

    def __init__(self, pane: "LoopPane", method: str):
        super().__init__()
        self.pane = pane
        self.method = method

    def write(self, event_type: str, **data):
        event = super().write(event_type, **data)
        if is_notable(event):
            self.pane.app.call_from_thread(self.pane.log_line, f"[{self.method}] {format_loop_event(event)}")
        return event


class LoopPane(BusyPane, Vertical):
    """Scenario (shipped or a path), Run; the decision log, the plots and the table fill in as it runs."""

    PROGRESS, BUTTON, STATUS = "#loop-progress", "#run-loop", "#loop-status"

    DEFAULT_CSS = """
    #loop-controls { height: auto; }
    #loop-scenario { width: 30; }
    #loop-path { width: 1fr; }
    #loop-status { height: auto; margin: 1 0 0 0; }
    #loop-upper { height: 1fr; }
    #loop-log { width: 22%; }
    #loop-tables { width: 1fr; }
    #loop-table { height: 1fr; }
    #loop-verdict { height: 1fr; }
    #loop-plots { height: 1fr; }
    """

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.result: Study | None = None

    def compose(self) -> ComposeResult:
        names = shipped_names(shipped_scenarios_dir())
        default = "siso_sequence" if "siso_sequence" in names else (names[0] if names else None)
        with Horizontal(id="loop-controls"):
            yield Select([(n, n) for n in names], value=default, allow_blank=default is None, id="loop-scenario")
            yield Input(placeholder="or a scenario file path", id="loop-path")
            yield Button("Run", id="run-loop", variant="primary")
        yield ProgressBar(total=100, show_eta=False, id="loop-progress")
        yield Static(
            "Choose a scenario and press Run: every method runs on the same plant and disturbances.", id="loop-status"
        )
        with Horizontal(id="loop-upper"):
            yield RichLog(id="loop-log", wrap=True, markup=False)
            with Vertical(id="loop-tables"):
                # Short headings with their units: the ten columns fit beside the log at 120 columns
                # ("form": the true form of the plant).
                # Text, not str: a str heading is read as markup, and "[s]" (strike) ate a unit in brackets.
                # r's unit is that of the shipped loops (Q the energy, u a force); a run shows its own.
                table = DataTable(id="loop-table", zebra_stripes=True)
                table.add_columns(*map(Text, self._comparison_headings("energy", "disp-vel")))
                yield table
                verdict_table = DataTable(id="loop-verdict", zebra_stripes=True)
                verdict_table.add_columns(
                    *map(
                        Text,
                        (
                            "t [s]",
                            "metric [unit]",
                            "winner",
                            "margin [metric unit]",
                            "margin [% of runner-up]",
                            "runner-up",
                        ),
                    )
                )
                yield verdict_table
        with Horizontal(id="loop-plots"):
            yield PlotextPlot(id="loop-h")
            yield PlotextPlot(id="loop-velocity")

    @staticmethod
    def _comparison_headings(q: str, sensing: str) -> tuple[str, ...]:
        return (
            "t [s]",
            "form",
            "method",
            "found",
            f"r [{r_unit(q, sensing)}]",
            "gain [%]",
            "stable",
            "zeta_1 [1]",
            "settle [s]",
            "swap [s]",
        )

    def on_mount(self) -> None:
        self.query_one(self.PROGRESS, ProgressBar).display = False

    def on_button_pressed(self, event: Button.Pressed) -> None:
        if event.button.id == "run-loop":
            self.start_run()

    def start_run(self) -> None:
        """Validate the chosen scenario here (errors show in place), then run it in a worker."""
        path_text = self.query_one("#loop-path", Input).value.strip()
        choice = path_text or self.query_one("#loop-scenario", Select).value
        try:
            loaded = load_scenario(Path(path_text) if path_text else str(choice))
        except CmrKbError as exc:
            self.show_error(str(exc).splitlines()[0])
            return
        self.query_one("#loop-log", RichLog).clear()
        self.query_one("#loop-table", DataTable).clear()
        self.query_one("#loop-verdict", DataTable).clear()
        self.query_one(self.PROGRESS, ProgressBar).update(total=100, progress=0)
        self.set_busy(True, f"running {loaded.name}: {', '.join(loaded.scenario.methods)} ...")
        self._run(loaded)

    def log_line(self, line: str) -> None:
        self.query_one("#loop-log", RichLog).write(line)

    def _progress(self, done: int, total: int) -> None:
        self.query_one(self.PROGRESS, ProgressBar).update(total=total, progress=done)

    @work(thread=True, exclusive=True)
    def _run(self, loaded) -> None:
        try:
            result = study(
                run_scenario(
                    loaded,
                    progress=lambda done, total: self.app.call_from_thread(self._progress, done, total),
                    log_for=lambda method: _LiveLog(self, method),
                )
            )
        except CmrKbError as exc:
            self.app.call_from_thread(self.show_error, str(exc).splitlines()[0])
            return
        self.app.call_from_thread(self._show, result)

    def _show(self, result: Study) -> None:
        self.result = result
        run = result.run
        rows_all = [r for rows in result.results.values() for r in rows]
        stable = all(r.stable for r in rows_all)
        diverged = [m for m, rows in result.results.items() if any(r.diverged for r in rows)]
        health = (
            "every loop stable"
            if stable
            else f"DIVERGED: {', '.join(diverged)} (see the table)"
            if diverged
            else "an UNSTABLE loop (see the table)"
        )
        self.set_busy(
            False,
            f"[b]{run.scenario.name}[/b]: {len(run.scenario.configuration)} configurations, "
            f"methods {', '.join(result.results)}; {_targets(rows_all)}; CPU {run.cpu_s:.1f} s; "
            f"{health}",
        )
        c = run.scenario.controller
        table = self.query_one("#loop-table", DataTable)
        table.clear(columns=True)
        table.add_columns(*map(Text, self._comparison_headings(c.q, c.sensing)))
        for i in range(len(run.scenario.configuration)):
            for method, rows in result.results.items():
                r = rows[i]
                # A configuration whose last identification matched no model says so, and names the
                # alarm the rules raised and the gain left in the loop.
                notes = (["no match"] if r.match is False else []) + (
                    [f"alarm {r.alarm}, gain used: {r.gain_used}"] if r.alarm else []
                )
                found = r.identified_form + (f" ({'; '.join(notes)})" if notes else "")
                table.add_row(
                    f"{r.t:g}",
                    r.true_form,
                    method,
                    found,
                    "-" if r.r is None else f"{r.r:.2g}",
                    _short(r.gain_error_pct),
                    stability_mark(r),
                    f"{r.first_mode_damping:.4f}",
                    DIVERGED if r.diverged else "-" if r.settling_time_s is None else f"{r.settling_time_s:.3g}",
                    "-" if r.swap_delay_s is None else f"{r.swap_delay_s:.3g}",
                )
        self._show_verdict(result)
        self._plot(result)

    def _show_verdict(self, result: Study) -> None:
        """Per configuration and metric: the winner(s) and the margin over the runner-up, in the metric's unit."""
        table = self.query_one("#loop-verdict", DataTable)
        table.clear()
        for v in verdict(result):
            for mv in v.metrics:
                winner = " = ".join(mv.winners) if mv.winners else "none"
                margin = "-" if mv.margin is None else f"{mv.margin:.3g} {mv.metric.unit}"
                relative = "-" if mv.relative_margin_pct is None else f"{mv.relative_margin_pct:.3g}"
                table.add_row(f"{v.t:g}", mv.metric.short_heading, winner, margin, relative, mv.runner_up or "-")

    def _plot(self, result: Study) -> None:
        run = result.run
        series = []
        for method in result.results:
            t, h = run.runs[method].h
            # plotext's log axis fails on re-render: plot log10 h on a linear axis.
            ok = np.isfinite(h) & (h > 0)
            if np.any(
                ok
            ):  # a run that diverged before its first packet has no h (plotext fails on an empty legend entry)
                series.append((t[ok], np.log10(h[ok]), method))
        plot_h = self.query_one("#loop-h", PlotextPlot)
        if series:
            plot_h.plt.clear_data()
            plot_h.plt.clear_figure()
            for t, y, label in series:
                plot_h.plt.plot(t.tolist(), y.tolist(), label=label)
            plot_h.plt.title("log10 h (J of each packet against the model in use)")
            plot_h.plt.xlabel("t [s]")
            self._markers(plot_h, result)
        shown = [UNCONTROLLED, *result.results]
        first = run.runs[shown[0]]
        step = max(1, len(first.t) // _PLOT_POINTS)
        plot_v = self.query_one("#loop-velocity", PlotextPlot)
        diverged = any(run.runs[m].diverged_at is not None for m in shown)
        draw_lines(
            plot_v,
            first.t[::step].tolist(),
            [(np.nan_to_num(run.runs[m].velocity[::step]).tolist(), m) for m in shown],
            "tip velocity [m/s]: switches, swaps and divergence marked"
            if diverged
            else "tip velocity [m/s]: switches and swaps marked",
            "t [s]",
        )
        self._markers(plot_v, result)

    def _markers(self, plot: PlotextPlot, result: Study) -> None:
        for t in result.run.scenario.switch_times:
            plot.plt.vline(t, "red")
        for method in result.results:
            for epoch in result.run.runs[method].epochs[1:]:
                plot.plt.vline(epoch.t, "green")
            if result.run.runs[method].diverged_at is not None:
                plot.plt.vline(result.run.runs[method].diverged_at, "magenta")
        plot.refresh()
