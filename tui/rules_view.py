"""The Rules pane: a runner for rule-test files, and a live monitor with its agenda, decisions and why-not."""

from __future__ import annotations

import glob
import json
from pathlib import Path

from rich.markup import escape
from rich.text import Text
from textual import work
from textual.app import ComposeResult
from textual.containers import Horizontal, Vertical
from textual.widgets import Button, DataTable, Input, ProgressBar, Select, Static

from cmr_kb.errors import QUOTE_LIMIT, CmrKbError
from cmr_kb.inputs import os_error_line
from cmr_kb.kb import KnowledgeBase
from cmr_kb.measure import load_packet
from cmr_kb.rules import RULE_NAMES, Monitor
from cmr_kb.rules.explain import explain_packet, memory_snapshot
from cmr_kb.rules.scripted import RuleTestResult, coverage, run_rule_test

from .fields import named_input

__all__ = ["RulesPane"]


def _internal_error(path: str, exc: BaseException) -> str:
    """One line for an exception nobody raised on purpose while feeding ``path``: a bug."""
    message = " ".join(str(exc).split())[:QUOTE_LIMIT]
    return (
        f"{path}: internal error, a bug in cmr-kb and not in your packet: {type(exc).__name__}"
        f"{': ' + message if message else ''}"
    )


class RulesPane(Vertical):
    """Rule tests on top; the monitor below (feed packets, watch the rules decide)."""

    # The detail beside the test table takes what the table leaves (a Static alone would
    # take the row's full width and run off the screen).
    DEFAULT_CSS = """
    RulesPane #rule-test-detail { width: 1fr; }
    """

    def __init__(self, kb: KnowledgeBase, **kwargs):
        super().__init__(**kwargs)
        self.kb = kb
        self.results: list[RuleTestResult] = []
        self.monitor: Monitor | None = None
        self._started_with: str | None = None
        self._last: dict | None = None

    def compose(self) -> ComposeResult:
        with Horizontal(classes="rules-controls"):
            yield named_input(
                "rule-test files or globs",
                placeholder="rule-test files or globs, e.g. tests/rules/*.toml",
                id="rule-files",
            )
            yield Button("Run tests", id="run-rule-tests", variant="primary")
        yield Static("", id="rule-test-summary")
        with Horizontal(id="rule-test-area"):
            yield DataTable(id="rule-test-table", cursor_type="row")
            yield Static("", id="rule-test-detail")
        models = self.kb.candidates()
        with Horizontal(classes="rules-controls"):
            yield Select([(m, m) for m in models], value=models[0], allow_blank=False, id="monitor-model")
            yield named_input("packet file to feed the monitor", id="monitor-packet")
            yield Button("Feed packet", id="feed-packet")
            yield Select([(r, r) for r in RULE_NAMES], prompt="why not ...?", id="why-not-rule")
        yield ProgressBar(total=None, show_eta=False, id="monitor-progress")
        yield Static("", id="monitor-status")
        with Horizontal(id="monitor-area"):
            yield DataTable(id="decision-log", zebra_stripes=True)
            with Vertical(id="monitor-side"):
                yield Static("", id="agenda")
                yield Static("", id="working-memory")
                yield Static("", id="why-not")

    def on_mount(self) -> None:
        self.query_one("#monitor-progress", ProgressBar).display = False
        # Long texts (a test's name, a because-text) wrap in what the other columns leave
        # of their table (60% of the pane), so nothing is cut at 120 columns.
        width = int(0.6 * (self.size.width or self.app.size.width))
        tests = self.query_one("#rule-test-table", DataTable)
        tests.add_column("", width=4)
        tests.add_column("test", width=max(20, width - 4 - 22 - 8))
        tests.add_column("file", width=22)
        log = self.query_one("#decision-log", DataTable)
        log.add_column("#", width=3)
        log.add_column("decision", width=18)
        log.add_column("rule", width=24)
        # 10: one cell of padding each side of the four columns, and the scrollbar of a long log.
        log.add_column("because", width=max(12, width - 3 - 18 - 24 - 10))

    # -- rule tests --------------------------------------------------------------------
    def on_button_pressed(self, event: Button.Pressed) -> None:
        if event.button.id == "run-rule-tests":
            self.run_tests()
        elif event.button.id == "feed-packet":
            self.feed_packet()

    # Enter in a field runs the tab's action, as in the Identify tab: textual's event handlers, per tab.
    def on_input_submitted(self, event: Input.Submitted) -> None:
        if event.input.id == "rule-files":
            self.run_tests()
        elif event.input.id == "monitor-packet":
            self.feed_packet()

    def run_tests(self) -> None:
        """Expand the file patterns and run the tests in a worker."""
        text = self.query_one("#rule-files", Input).value.split()
        paths = sorted({p for pattern in text for p in (glob.glob(pattern) or [pattern])})
        if not paths:
            self.query_one("#rule-test-summary", Static).update("[red]Give rule-test files.[/red]")
            return
        self.query_one("#rule-test-summary", Static).update(f"running {len(paths)} rule test(s) ...")
        self._run_tests(paths)

    @work(thread=True, exclusive=True)
    def _run_tests(self, paths: list[str]) -> None:
        results, errors = [], []
        for path in paths:
            try:
                results.append(run_rule_test(path))
            except CmrKbError as exc:
                errors.append(str(exc))
        self.app.call_from_thread(self._show_tests, results, errors)

    def _show_tests(self, results: list[RuleTestResult], errors: list[str]) -> None:
        self.results = results
        table = self.query_one("#rule-test-table", DataTable)
        table.clear()
        for r in results:
            table.add_row("PASS" if r.passed else "FAIL", Text(r.name), Text(Path(r.path).name), height=None)
        passed = sum(r.passed for r in results)
        missing = coverage(results)
        text = (
            f"{passed} passed, {len(results) - passed} failed; rules fired by no test: {', '.join(missing) or 'none'}"
        )
        if errors:
            text += "\n[red]" + "\n".join(errors) + "[/red]"
        self.query_one("#rule-test-summary", Static).update(text)
        if results:
            self._show_test_detail(0)

    def on_data_table_row_highlighted(self, event: DataTable.RowHighlighted) -> None:
        if event.data_table.id == "rule-test-table" and 0 <= event.cursor_row < len(self.results):
            self._show_test_detail(event.cursor_row)

    def _show_test_detail(self, index: int) -> None:
        r = self.results[index]
        body = "\n".join(r.failures) if r.failures else "decisions: " + ", ".join(r.decisions)
        self.query_one("#rule-test-detail", Static).update(body)

    # -- live monitor ------------------------------------------------------------------
    def feed_packet(self) -> None:
        """Feed one packet file to the monitor in a worker (the monitor is created on first use)."""
        if self.query_one("#feed-packet", Button).disabled:
            self.app.notify("The monitor is still processing the previous packet.", severity="warning")
            return  # one packet at a time: the monitor is not shared between threads
        path = self.query_one("#monitor-packet", Input).value.strip()
        if not path:
            self.query_one("#monitor-status", Static).update("[red]Give a packet file to feed.[/red]")
            return
        model = str(self.query_one("#monitor-model", Select).value)
        self._set_monitor_busy(True, f"processing {path} ...")
        self._feed(path, model)

    def _set_monitor_busy(self, busy: bool, message: str | None = None) -> None:
        self.query_one("#monitor-progress", ProgressBar).display = busy
        self.query_one("#feed-packet", Button).disabled = busy
        if message is not None:
            self.query_one("#monitor-status", Static).update(message)

    @work(thread=True, group="monitor")
    def _feed(self, path: str, model: str) -> None:
        # Identification and design run here, off the UI thread; widgets change only
        # through call_from_thread.
        try:
            packet = load_packet(path)
            fresh = self.monitor is None or self._started_with != model
            if fresh:
                # A new starting model is a new monitoring session.
                self.monitor = Monitor(self.kb, model)
                self._started_with = model
            m = self.monitor
            before = memory_snapshot(m.engine.facts.values())
            first_event = m.log.written
            decisions = m.process(packet)
        except CmrKbError as exc:
            self.app.call_from_thread(self._set_monitor_busy, False, f"[red]{escape(str(exc))}[/red]")
            return
        except OSError as exc:
            self.app.call_from_thread(self._set_monitor_busy, False, f"[red]{escape(os_error_line(exc))}[/red]")
            return
        except Exception as exc:  # noqa: BLE001 -- a bug must not take the app down with a traceback
            self.app.call_from_thread(self._set_monitor_busy, False, f"[red]{escape(_internal_error(path, exc))}[/red]")
            return
        # The log keeps its latest events only; `written` counts them all.
        events = list(m.log.events)[len(m.log.events) - (m.log.written - first_event) :]
        record = {
            "seq": m.seq - 1,
            "before": before,
            "after": memory_snapshot(m.engine.facts.values()),
            "packet": next(e for e in events if e["type"] == "packet"),
            "fired": list(m.last_fired),
            "decisions": decisions,
            "agenda": list(m.last_agenda),
            "status": f"packet #{m.seq - 1}: controller in use {m.controller.model}; "
            f"{m.identifications} identification(s), {m.swaps} swap(s), {m.retunes} retune(s)",
        }
        self.app.call_from_thread(self._show_monitor, record, fresh)

    def _show_monitor(self, record: dict, fresh: bool) -> None:
        self._last = record
        self._set_monitor_busy(False, record["status"])
        log = self.query_one("#decision-log", DataTable)
        if fresh:
            log.clear()
        for d in record["decisions"]:
            log.add_row(f"{record['seq']:g}", d.kind, Text(d.rule), Text(d.because), height=None)
        self.query_one("#agenda", Static).update("agenda: " + (" > ".join(record["agenda"]) or "empty"))
        memory = "\n".join(
            f"{f['__type__']} {json.dumps({k: v for k, v in f.items() if k != '__type__'})}" for f in record["after"]
        )
        self.query_one("#working-memory", Static).update("working memory:\n" + memory)
        self._show_why_not()

    def on_select_changed(self, event: Select.Changed) -> None:
        if event.select.id == "why-not-rule":
            self._show_why_not()

    def _show_why_not(self) -> None:
        select = self.query_one("#why-not-rule", Select)
        # is_blank() rather than comparing with the sentinel: it is Select.BLANK up to
        # textual 0.x and Select.NULL from textual 1.0 on.
        if self._last is None or select.is_blank():
            return
        r = self._last
        text = explain_packet(str(select.value), r["seq"], r["before"], r["packet"], r["after"], r["fired"]).text()
        self.query_one("#why-not", Static).update(text)
