"""The Loop tab, driven headless with a Pilot: a short scenario in a worker, the log, the table."""

import asyncio

from cmr_kb_tui import CmrKbApp
from tests.loop.conftest import DIVERGING, SHORT


def cells(table):
    return [[str(c) for c in table.get_row_at(i)] for i in range(table.row_count)]


def test_loop_tab_runs_a_scenario_in_a_worker(beams_kb, tmp_path):
    async def scenario():
        app = CmrKbApp(beams_kb)
        async with app.run_test(size=(180, 50)) as pilot:
            await pilot.press("l")
            await pilot.pause()
            assert app.query_one("#loop-scenario").value == "siso_sequence"
            app.query_one("#loop-path").value = str(SHORT)
            await pilot.click("#run-loop")
            await pilot.pause()  # let the click's handler start the worker
            await app.workers.wait_for_complete()
            await pilot.pause()
            from cmr_kb_tui.loop_view import LoopPane

            pane = app.query_one(LoopPane)
            assert pane.result is not None
            rows = cells(app.query_one("#loop-table"))
            assert [r[:4] for r in rows] == [
                ["0", "ClFree", "cmr", "ClFree"],
                ["0", "ClFree", "est", "ClFree"],
                ["0", "ClFree", "fixed", "ClFree"],
                ["1.5", "ClMass", "cmr", "ClMass"],
                ["1.5", "ClMass", "est", "ClFree (no match)"],
                ["1.5", "ClMass", "fixed", "ClFree"],
            ]
            assert rows[3][9] == f"{pane.result.results['cmr'][1].swap_delay_s:.3g}"
            # The authority: r of the design in the loop (r = auto, each design its own).
            results = [pane.result.results[m][i] for i in (0, 1) for m in ("cmr", "est", "fixed")]
            assert [r[4] for r in rows] == [f"{c.r:.2g}" for c in results]
            # The verdict: per configuration and metric the winner and the margin in the metric's unit.
            from cmr_kb.loop.verdict import verdict

            expected = [
                (f"{v.t:g}", mv.metric.short_heading, " = ".join(mv.winners) or "none")
                for v in verdict(pane.result)
                for mv in v.metrics
            ]
            shown = cells(app.query_one("#loop-verdict"))
            assert [tuple(r[:3]) for r in shown] == expected
            gain = next(r for r in shown if r[0] == "1.5" and r[1] == "gain err [% of ideal]")
            assert gain[2] == "cmr" and gain[3].endswith(" % of ideal") and gain[5] == "est"
            headings = [str(c.label) for c in app.query_one("#loop-table").columns.values()]
            assert headings[0] == "t [s]" and "settle [s]" in headings and "r [J/N^2]" in headings
            log = "\n".join(str(line.text) for line in app.query_one("#loop-log").lines)
            assert "[cmr]" in log and "identified ClMass" in log and "controller swap: ClFree -> ClMass" in log
            assert "plant changes form: ClFree -> ClMass" in log
            assert "every loop stable" in str(app.query_one("#loop-status").render())
            assert "r for zeta_1 = 0.05" in str(app.query_one("#loop-status").render())
            # A loop that diverges: marked in the table and the status line.
            app.query_one("#loop-path").value = str(DIVERGING)
            await pilot.click("#run-loop")
            await pilot.pause()
            await app.workers.wait_for_complete()
            await pilot.pause()
            rows = cells(app.query_one("#loop-table"))
            fixed = [r for r in rows if r[2] == "fixed"]
            assert [(r[1], r[6]) for r in fixed] == [
                ("ClFree", "yes"),
                ("ClSupp", "diverged"),
                ("Supported", "not reached"),
            ]
            assert [r[8] for r in fixed[1:]] == ["diverged", "diverged"]  # settling
            status = str(app.query_one("#loop-status").render())
            assert "DIVERGED: " in status and "fixed" in status.split("DIVERGED: ")[1]
            # A bad scenario is reported in place; the app keeps running.
            bad = tmp_path / "bad.toml"
            bad.write_text(SHORT.read_text().replace('frame = "ClMass"', 'frame = "ClMas"'))
            app.query_one("#loop-path").value = str(bad)
            await pilot.click("#run-loop")
            await pilot.pause()
            assert "unknown model 'ClMas'" in str(app.query_one("#loop-status").render())

    asyncio.run(scenario())
