"""The Campaign tab, driven headless with a Pilot: a small campaign in a worker, its summary, a resume."""

import asyncio
import json

from cmr_kb.kb import default_knowledge_path, load_knowledge
from cmr_kb_tui import CmrKbApp
from tests.tui.steps import settle, shown_eventually

# A smaller false-alarm campaign than test_campaign.py's FALSE_ALARM (3 trials of 20 packets): its own spec.
SPEC = """\
name = "tab_test"
study = "false-alarm"
seed = 4
replicates = 3
[grid]
noise = [0.0, 0.2]
frames = ["ClFree"]
tolerance = [2.0]
[false_alarm]
packets = 20
"""


def cells(table):
    return [[str(c) for c in table.get_row_at(i)] for i in range(table.row_count)]


def test_campaign_tab_runs_resumes_and_refuses_bad_fields(tmp_path):
    spec = tmp_path / "c.toml"
    spec.write_text(SPEC)
    out = tmp_path / "results"

    # The button is pressed, not clicked: a click aims at where the layout last put it, and after a
    # refusal re-laid the status line, at textual 0.86 it missed (the status kept the old message).
    async def scenario():
        app = CmrKbApp(load_knowledge(default_knowledge_path()))
        async with app.run_test(size=(120, 40)) as pilot:
            await pilot.press("g")
            await pilot.pause()
            assert app.focused is app.query_one("#run-campaign")
            app.query_one("#campaign-path").value = str(spec)
            app.query_one("#campaign-out").value = str(out)
            app.query_one("#run-campaign").press()
            await settle(app, pilot)
            rows = cells(app.query_one("#campaign-table"))
            records = [json.loads(line) for line in (out / "trials.jsonl").read_text().splitlines()]
            assert len(records) == 6
            # The table holds what the results file says: alarms per noise level, 3 trials of 20 packets.
            for noise, row in zip((0.0, 0.2), rows):
                alarms = sum(r["result"]["alarms"] for r in records if r["coordinates"]["noise"] == noise)
                assert row[:3] == [str(noise), "2.0", "ClFree"] and row[3] == "3"
                header = [str(c.label) for c in app.query_one("#campaign-table").columns.values()]
                assert row[header.index("alarms")] == str(alarms)
            assert "6 of 6 trials recorded (6 run now" in str(app.query_one("#campaign-status").render())
            # A rerun into the same folder resumes: nothing to run.
            app.query_one("#run-campaign").press()
            await settle(app, pilot)
            assert "(0 run now" in str(app.query_one("#campaign-status").render())
            assert len((out / "trials.jsonl").read_text().splitlines()) == 6
            # Bad fields are refused in place.
            app.query_one("#campaign-workers").value = "two"
            app.query_one("#run-campaign").press()
            message = "workers: 'two' is not a whole number"
            assert message in await shown_eventually(app, pilot, "#campaign-status", message)
            app.query_one("#campaign-workers").value = "0"
            spec.write_text(SPEC.replace("noise = [0.0, 0.2]", "noise = [2.0]"))
            app.query_one("#run-campaign").press()
            assert "grid.noise" in await shown_eventually(app, pilot, "#campaign-status", "grid.noise")

    asyncio.run(scenario())
