"""The Campaign pane: run a campaign in a worker with its progress; the summary and its plot."""

from __future__ import annotations

from pathlib import Path

from textual import work
from textual.app import ComposeResult
from textual.containers import Horizontal, Vertical
from textual.widgets import Button, DataTable, Input, ProgressBar, Select, Static
from textual_plotext import PlotextPlot

from cmr_kb.campaign import LoadedCampaign, load_campaign, run_campaign, summarize
from cmr_kb.campaign.run import CampaignRun
from cmr_kb.campaign.spec import shipped_campaigns_dir
from cmr_kb.errors import CmrKbError
from cmr_kb.kb.paths import shipped_names

from .busy import BusyPane
from .fields import named_input

__all__ = ["CampaignPane"]

#: Per study: the figure plotted against noise, with its interval, and the axis the curves follow.
_PLOTTED = {
    "identification": ("accuracy", "true form identified", None),
    "parameters": ("accuracy", "true form identified", None),
    "false-alarm": ("alarms_per_hour", "false alarms per hour", "tolerance"),
}


class CampaignPane(BusyPane, Vertical):
    """Campaign (shipped or a path), workers, results folder, Run; the summary fills in at the end."""

    PROGRESS, BUTTON, STATUS, HOLDER = "#campaign-progress", "#run-campaign", "#campaign-status", "#campaign-table"

    DEFAULT_CSS = """
    #campaign-controls { height: auto; }
    #campaign-name { width: 26; }
    #campaign-path { width: 1fr; }
    #campaign-workers { width: 13; }
    #campaign-out { width: 36; }
    #campaign-status { height: auto; margin: 1 0 0 0; }
    #campaign-table { height: 1fr; }
    #campaign-plot { height: 1fr; }
    """

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.result: CampaignRun | None = None

    def compose(self) -> ComposeResult:
        names = shipped_names(shipped_campaigns_dir())
        default = "false_alarms" if "false_alarms" in names else (names[0] if names else None)
        with Horizontal(id="campaign-controls"):
            yield Select([(n, n) for n in names], value=default, allow_blank=default is None, id="campaign-name")
            yield Input(placeholder="or a campaign file path", id="campaign-path")
            yield named_input("workers", value="0", id="campaign-workers", tooltip="0: in this process")
            yield Input(placeholder="results folder (NAME.campaign)", id="campaign-out")
            yield Button("Run", id="run-campaign", variant="primary")
        yield ProgressBar(total=100, show_eta=True, id="campaign-progress")
        yield Static(
            "Choose a campaign and press Run. A rerun into the same folder resumes; "
            "workers > 0 start a local Dask cluster.",
            id="campaign-status",
        )
        yield DataTable(id="campaign-table", zebra_stripes=True)
        yield PlotextPlot(id="campaign-plot")

    def on_mount(self) -> None:
        self.query_one(self.PROGRESS, ProgressBar).display = False

    def on_button_pressed(self, event: Button.Pressed) -> None:
        if event.button.id == "run-campaign":
            self.start_run()

    def start_run(self) -> None:
        """Validate the campaign and the fields here (errors show in place), then run it in a worker."""
        path_text = self.query_one("#campaign-path", Input).value.strip()
        choice = path_text or self.query_one("#campaign-name", Select).value
        workers_text = self.query_one("#campaign-workers", Input).value.strip() or "0"
        try:
            workers = int(workers_text)
        except ValueError:
            self.show_error(f"workers: '{workers_text[:40]}' is not a whole number")
            return
        if workers < 0:
            self.show_error(f"workers: {workers} is negative (0 runs in this process)")
            return
        try:
            loaded = load_campaign(Path(path_text) if path_text else str(choice))
        except CmrKbError as exc:
            self.show_error(str(exc).splitlines()[0])
            return
        out_text = self.query_one("#campaign-out", Input).value.strip()
        out = Path(out_text) if out_text else Path(f"{loaded.spec.name}.campaign")
        self.query_one("#campaign-table", DataTable).clear(columns=True)
        self.query_one(self.PROGRESS, ProgressBar).update(total=loaded.trial_count, progress=0)
        where = f"{workers} worker(s)" if workers else "in this process"
        self.set_busy(True, f"running {loaded.spec.name}: {loaded.trial_count} trials, {where}, into {out} ...")
        self._run(loaded, out, workers)

    def _progress(self, done: int, total: int, failed: int) -> None:
        self.query_one(self.PROGRESS, ProgressBar).update(total=total, progress=done)

    @work(thread=True, exclusive=True)
    def _run(self, loaded: LoadedCampaign, out: Path, workers: int) -> None:
        try:
            result = run_campaign(
                loaded,
                out,
                workers=workers,
                progress=lambda d, t, f: self.app.call_from_thread(self._progress, d, t, f),
            )
        except CmrKbError as exc:
            self.app.call_from_thread(self.show_error, str(exc).splitlines()[0])
            return
        self.app.call_from_thread(self._show, result)

    def _show(self, result: CampaignRun) -> None:
        self.result = result
        loaded = result.loaded
        self.set_busy(
            False,
            f"[b]{loaded.spec.name}[/b]: {len(result.records)} of {loaded.trial_count} trials "
            f"recorded ({result.ran} run now in {result.wall_s:.1f} s, {result.skipped} already "
            f"in {result.directory}, {result.failed} failed)",
        )
        pooled = "frames" in loaded.axes and len(loaded.axis_values("frames")) > 1
        rows = summarize(loaded, result.records, by=[a for a in loaded.axes if a != "frames"] if pooled else None)
        table = self.query_one("#campaign-table", DataTable)
        table.clear(columns=True)
        if not rows:
            return
        conditions = list(rows[0].conditions)
        figures = [k for k in rows[0].figures]
        table.add_columns(*conditions, "trials", "failed", *figures)
        for r in rows:
            table.add_row(
                *[str(r.conditions[c]) for c in conditions],
                str(r.trials),
                str(r.failed),
                *[_cell(r.figures.get(f)) for f in figures],
            )
        self._plot(loaded, rows)

    def _plot(self, loaded: LoadedCampaign, rows) -> None:
        if loaded.spec.study not in _PLOTTED:
            return
        value, label, by = _PLOTTED[loaded.spec.study]
        plot = self.query_one("#campaign-plot", PlotextPlot)
        plot.plt.clear_data()
        plot.plt.clear_figure()
        groups: dict[str, list] = {}
        for r in rows:
            groups.setdefault(str(r.conditions.get(by, "")) if by else "all plants", []).append(r)
        for name, series in groups.items():
            series = [r for r in series if r.figures.get(value) is not None]
            series.sort(key=lambda r: r.conditions["noise"])
            x = [100 * r.conditions["noise"] for r in series]
            plot.plt.plot(x, [r.figures[value] for r in series], label=f"{by} {name}" if by else name)
            plot.plt.plot(x, [r.figures[f"{value}_high"] for r in series], color="gray")
            plot.plt.plot(x, [r.figures[f"{value}_low"] for r in series], color="gray")
        plot.plt.title(f"{label} against noise (grey: 95% interval)")
        plot.plt.xlabel("noise [%]")
        plot.refresh()


def _cell(value) -> str:
    if value is None:
        return "-"
    if isinstance(value, float):
        return f"{value:.3g}"
    return str(value)
