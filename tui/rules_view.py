"""The Rules pane: a runner for rule-test files, and a live monitor with its agenda, decisions and why-not."""

from __future__ import annotations

import glob
import json
from pathlib import Path

from textual import work
from textual.app import ComposeResult
from textual.containers import Horizontal, Vertical
from textual.widgets import Button, DataTable, Input, Select, Static

from cmr_kb.errors import CmrKbError
from cmr_kb.kb import KnowledgeBase
from cmr_kb.measure import load_packet
from cmr_kb.rules import RULE_NAMES, Monitor
from cmr_kb.rules.explain import why_not
from cmr_kb.rules.scripted import RuleTestResult, coverage, run_rule_test

__all__ = ["RulesPane"]


class RulesPane(Vertical):
    """Rule tests on top; the monitor below (feed packets, watch the rules decide)."""

    def __init__(self, kb: KnowledgeBase, **kwargs):
        super().__init__(**kwargs)
        self.kb = kb
        self.results: list[RuleTestResult] = []
        self.monitor: Monitor | None = None
        self._started_with: str | None = None

    def compose(self) -> ComposeResult:
        with Horizontal(classes="rules-controls"):
            yield Input(placeholder="rule-test files or globs, e.g. tests/rules/*.toml", id="rule-files")
            yield Button("Run tests", id="run-rule-tests", variant="primary")
        yield Static("", id="rule-test-summary")
        with Horizontal(id="rule-test-area"):
            table = DataTable(id="rule-test-table", cursor_type="row")
            table.add_columns("", "test", "file")
            yield table
            yield Static("", id="rule-test-detail")
        models = self.kb.candidates()
        with Horizontal(classes="rules-controls"):
            yield Select([(m, m) for m in models], value=models[0], allow_blank=False, id="monitor-model")
            yield Input(placeholder="packet file to feed the monitor", id="monitor-packet")
            yield Button("Feed packet", id="feed-packet")
            yield Select([(r, r) for r in RULE_NAMES], prompt="why not ...?", id="why-not-rule")
        yield Static("", id="monitor-status")
        with Horizontal(id="monitor-area"):
            log = DataTable(id="decision-log", zebra_stripes=True)
            log.add_columns("t", "decision", "rule", "because")
            yield log
            with Vertical(id="monitor-side"):
                yield Static("", id="agenda")
                yield Static("", id="working-memory")
                yield Static("", id="why-not")

    # -- rule tests --------------------------------------------------------------------
    def on_button_pressed(self, event: Button.Pressed) -> None:
        if event.button.id == "run-rule-tests":
            self.run_tests()
        elif event.button.id == "feed-packet":
            self.feed_packet()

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
            table.add_row("PASS" if r.passed else "FAIL", r.name, Path(r.path).name)
        passed = sum(r.passed for r in results)
        missing = coverage(results)
        text = f"{passed} passed, {len(results) - passed} failed; rules fired by no test: {', '.join(missing) or 'none'}"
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
        """Feed one packet file to the monitor (created on first use for the chosen model)."""
        status = self.query_one("#monitor-status", Static)
        model = str(self.query_one("#monitor-model", Select).value)
        try:
            packet = load_packet(self.query_one("#monitor-packet", Input).value.strip())
            if self.monitor is None or self._started_with != model:
                # A new starting model is a new monitoring session.
                self.monitor = Monitor(self.kb, model)
                self._started_with = model
                self.query_one("#decision-log", DataTable).clear()
            decisions = self.monitor.process(packet)
        except CmrKbError as exc:
            status.update(f"[red]{exc}[/red]")
            return
        m = self.monitor
        status.update(f"packet #{m.seq - 1}: controller in use {m.controller.model}; "
                      f"{m.identifications} identification(s), {m.swaps} swap(s)")
        log = self.query_one("#decision-log", DataTable)
        for d in decisions:
            log.add_row(f"{m.seq - 1:g}", d.kind, d.rule, d.because)
        self.query_one("#agenda", Static).update("agenda: " + (" > ".join(m.last_agenda) or "empty"))
        facts = [f for f in m.engine.facts.values() if type(f).__name__ != "InitialFact"]
        memory = "\n".join(f"{type(f).__name__} {json.dumps({k: v for k, v in f.as_dict().items()})}"
                           for f in facts)
        self.query_one("#working-memory", Static).update("working memory:\n" + memory)
        self._show_why_not()

    def on_select_changed(self, event: Select.Changed) -> None:
        if event.select.id == "why-not-rule":
            self._show_why_not()

    def _show_why_not(self) -> None:
        rule = self.query_one("#why-not-rule", Select).value
        if self.monitor is None or rule is Select.BLANK or rule is None:
            return
        reasons = why_not(self.monitor.engine.facts.values(), str(rule))
        text = "would fire" if not reasons else "; ".join(reasons)
        self.query_one("#why-not", Static).update(f"why not {rule}: {text}")
