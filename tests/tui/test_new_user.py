"""What a new user hits in the TUI (issue 13, section 1), driven headless with a Pilot at 120x40.

Each test takes the path a user takes (keys, not widget pokes, where the
defect was in the keys) and failed before its fix.  Run them on the lowest
and newest textual the project allows (e.g. ``PYTHONPATH=<textual 0.86 dir>``).
"""

import asyncio
import threading

import numpy as np

from cmr_kb.measure import simulate_test, write_packet
from cmr_kb.modal import ModalPacket
from cmr_kb.structures import modal_response, spec_for_frame
from cmr_kb_tui import CmrKbApp
from tests.tui.steps import settle

SIZE = (120, 40)


def shown(widget) -> str:
    """The plain text a Static shows, on textual 0.86 (a RichVisual around rich Text) and 8 (Content)."""
    rendered = widget.render()
    inner = getattr(rendered, "_renderable", rendered)
    return getattr(inner, "plain", str(inner))


def cells(table):
    return [[str(c) for c in table.get_row_at(i)] for i in range(table.row_count)]


def packet_file(kb, frame, path, scale=1.0):
    spec = spec_for_frame(kb, frame)
    r = modal_response(spec, 4)
    write_packet(ModalPacket(r.omega * scale, None, spec.sensors_x, r.shapes), path)
    return path


def test_live_monitor_first_packet_without_a_why_not_rule(tmp_path, beams_kb, monkeypatch):
    """Rules tab, r, a packet path, Enter: no crash (textual 8's Select.NULL), work off the UI thread."""
    import cmr_kb_tui.rules_view as rules_view

    threads = []

    class Recording(rules_view.Monitor):
        def process(self, *args, **kwargs):
            threads.append(threading.current_thread() is threading.main_thread())
            return super().process(*args, **kwargs)

    monkeypatch.setattr(rules_view, "Monitor", Recording)
    path = packet_file(beams_kb, "ClMass", tmp_path / "p.json", 1.01)

    async def scenario():
        app = CmrKbApp(beams_kb)
        async with app.run_test(size=SIZE) as pilot:
            await pilot.press("r")
            app.query_one("#monitor-packet").focus()
            await pilot.press(*str(path))
            await pilot.press("enter")
            await settle(app, pilot)
            assert threads == [False]  # processed once, in a worker thread
            status = shown(app.query_one("#monitor-status"))
            assert status.startswith("packet #0: controller in use ClFree")
            assert cells(app.query_one("#decision-log"))[0][1] == "beyond_tolerance"
            assert app.query_one("#monitor-progress").display is False
            # Now ask why healthy did not fire: in words, judged on the memory the packet met.
            app.query_one("#why-not-rule").value = "healthy"
            await pilot.pause()
            why = shown(app.query_one("#why-not"))
            assert why.startswith("healthy did not fire on packet #0; as packet #0 arrived")
            assert "h is within tolerance: not met, h <= tolerance is false" in why
            assert "<function" not in why and "no Packet fact" not in why
            # A rule that did fire says so.
            app.query_one("#why-not-rule").value = "count_beyond_tolerance"
            await pilot.pause()
            assert shown(app.query_one("#why-not")) == "count_beyond_tolerance fired on packet #0."

    asyncio.run(scenario())


def test_footer_keys_work_on_identify_and_rules_and_escape_leaves_a_field(beams_kb):
    async def scenario():
        app = CmrKbApp(beams_kb)
        async with app.run_test(size=SIZE) as pilot:
            tabs = app.query_one("TabbedContent")
            await pilot.press("i")
            assert tabs.active == "identify"
            await pilot.press("r")  # was typed into the packet path
            assert tabs.active == "rules"
            await pilot.press("i")  # was typed into the rule-file box
            assert tabs.active == "identify"
            app.query_one("#packet-path").focus()
            await pilot.press("c", "r", "n")  # in a text field, letters are text
            assert tabs.active == "identify" and app.query_one("#packet-path").value == "crn"
            await pilot.press("escape", "c")
            assert tabs.active == "control"
            await pilot.press("q")
        assert app.return_code == 0

    asyncio.run(scenario())


def test_identify_queue_fits_120_columns_and_a_failed_load_clears(tmp_path, beams_kb):
    path = packet_file(beams_kb, "SprgMass", tmp_path / "p.json", 0.97)

    async def scenario():
        app = CmrKbApp(beams_kb)
        async with app.run_test(size=SIZE) as pilot:
            await pilot.press("i")
            app.query_one("#packet-path").value = str(path)
            await pilot.click("#run-search")
            await settle(app, pilot)
            table = app.query_one("#trace-table")
            from cmr_kb_tui.identify_view import IdentifyPane

            result = app.query_one(IdentifyPane).result
            # every column on screen: nothing to scroll to sideways
            assert table.virtual_size.width <= table.size.width <= SIZE[0]
            last = result.trace[-1]
            full = ", ".join(f"{q.model}@{q.level}{'~' if q.bound else ''}={q.J:.3g}" for q in last.queue)
            assert len(full) > table.size.width // 2  # the case that was cut off
            assert cells(table)[-1][2] == full  # whole, wrapped over lines
            # a failed load takes the previous packet and trace with it
            app.query_one("#packet-path").value = str(tmp_path / "absent.json")
            await pilot.click("#run-search")
            await pilot.pause()
            assert "packet file not found" in shown(app.query_one("#search-result"))
            assert table.row_count == 0
            assert shown(app.query_one("#packet-summary")) == "No packet loaded."
            assert app.query_one("#send-to-control").disabled

    asyncio.run(scenario())


def test_identify_result_goes_to_control_with_pairs_and_plant(tmp_path, beams_kb):
    path = packet_file(beams_kb, "ClMass", tmp_path / "p.json")

    async def scenario():
        app = CmrKbApp(beams_kb)
        async with app.run_test(size=SIZE) as pilot:
            await pilot.press("c")
            app.query_one("#design-model").value = "ClFree"
            app.query_one("#design-pairs").value = "1"
            app.query_one("#design-plant").value = "ClMassLg"
            app.query_one("#design-zeta").value = "0.005"
            await pilot.press("i")
            app.query_one("#packet-path").value = str(path)
            await pilot.click("#run-search")
            await settle(app, pilot)
            assert "ClMass" in shown(app.query_one("#search-result"))
            await pilot.press("d")  # the Identify tab's key for its button "Design for it"
            await settle(app, pilot)
            assert app.query_one("TabbedContent").active == "control"
            from cmr_kb_tui.control_view import ControlPane

            report = app.query_one(ControlPane).report
            settings = report.to_dict()["settings"]
            assert report.model == "ClMass" and settings["pairs"] == 1 and settings["plant_frame"] == "ClMassLg"
            assert report.G.shape == (1, 1)
            poles = app.query_one("#pole-table")
            # the actual plant's columns are on screen at 120 columns
            assert poles.virtual_size.width <= poles.size.width <= SIZE[0]
            assert str(poles.ordered_columns[5].label) == "actual plant |s|"
            rows = cells(poles)
            # The plant is ClMassLg, not the design model: its first mode (10.956 rad/s from the
            # fine-mesh FE model, against ClMass's 13.110) is what the plant column shows.
            plant_omega = modal_response(spec_for_frame(beams_kb, "ClMassLg"), 1).omega[0]
            assert abs(float(rows[0][5]) / plant_omega - 1) < 0.02
            assert abs(float(rows[0][3]) / 13.1104 - 1) < 0.02
            assert rows[0][2] == "0.00500"  # open loop with the zeta asked for

    asyncio.run(scenario())


def test_measure_refuses_a_misspelt_override_as_the_cli_does(tmp_path, beams_kb, capsys, monkeypatch):
    from cmr_kb.cli import main

    monkeypatch.chdir(tmp_path)
    assert main(["simulate", "ClFree", "--set", "foo=1", "-o", "x.npz"]) == 2
    cli_message = capsys.readouterr().err.strip()
    assert cli_message == "cmr-kb: --set: unknown slot 'foo'"

    async def scenario():
        app = CmrKbApp(beams_kb)
        async with app.run_test(size=SIZE) as pilot:
            await pilot.press("m")
            app.query_one("#plant-overrides").value = "EI=8.0 foo=1"
            await pilot.click("#run-measure")
            await pilot.pause()
            message = shown(app.query_one("#measure-summary"))
            assert message == "overrides: unknown slot 'foo'"
            assert message.split(": ", 1)[1] == cli_message.split("--set: ", 1)[1]
            assert not app.workers._workers  # nothing was simulated

    asyncio.run(scenario())
    assert not (tmp_path / "x.npz").exists()


# Fills its tab's fields like the Identify-to-Control test above (the Pilot idiom); other fields.
def test_measure_takes_duration_seed_and_sensor(beams_kb):
    async def scenario():
        app = CmrKbApp(beams_kb)
        async with app.run_test(size=SIZE) as pilot:
            await pilot.press("m")
            app.query_one("#plant-frame").value = "ClFree"
            app.query_one("#plant-duration").value = "40"
            app.query_one("#plant-seed").value = "3"
            app.query_one("#plant-sensor").value = "velocity"
            await pilot.click("#run-measure")
            await settle(app, pilot)
            from cmr_kb_tui.measure_view import MeasurePane

            data = app.query_one(MeasurePane).data
            assert data.sensor_kind == "velocity"
            assert abs(len(data.force) / data.fs - 40.0) <= 1 / data.fs
            # the seed reaches the library: the same force as a direct call with seed 3, not seed 4
            same = simulate_test(beams_kb, "ClFree", kind="random", duration=40.0, noise=0.1, seed=3, sensor="velocity")
            other = simulate_test(
                beams_kb, "ClFree", kind="random", duration=40.0, noise=0.1, seed=4, sensor="velocity"
            )
            assert np.array_equal(data.force, same.force) and not np.array_equal(data.force, other.force)
            assert "velocity sensors" in shown(app.query_one("#measure-summary"))

    asyncio.run(scenario())


def test_command_palette_offers_the_apps_own_actions(beams_kb):
    async def scenario():
        app = CmrKbApp(beams_kb)
        async with app.run_test(size=SIZE) as pilot:
            titles = [c.title for c in app.get_system_commands(app.screen)]
            assert {
                "Rules tab",
                "Design the controller",
                "Design for the identified model",
                "Feed the packet to the monitor",
            } <= set(titles)
            assert "Quit the application" in titles or "Quit" in " ".join(titles)  # textual's own stay
            await pilot.press("ctrl+p")
            await pilot.pause()
            await pilot.press(*"Rules tab")
            await pilot.pause(0.5)
            await pilot.press("enter")
            await pilot.pause(0.2)
            assert app.query_one("TabbedContent").active == "rules"

    asyncio.run(scenario())


def test_make_plant_refuses_a_misspelt_override(beams_kb):
    """The library door refuses too: one check for the CLI, the TUI and make_plant."""
    import pytest

    from cmr_kb.errors import ModelError
    from cmr_kb.measure.plant import make_plant, parse_overrides
    from cmr_kb.structures import check_overrides

    with pytest.raises(ModelError, match=r"^unknown slot 'EJ'$"):
        make_plant(beams_kb, "ClFree", {"EJ": 3.0})
    with pytest.raises(ModelError, match=r"unknown slot 'tipmass' \(did you mean 'tip_mass'\?\)"):
        check_overrides({"tipmass": 0.1})
    with pytest.raises(ModelError, match="expected SLOT=NUMBER"):
        parse_overrides(["EI"])
    assert parse_overrides(["EI=8.27", "tip_mass=0.05"]) == {"EI": 8.27, "tip_mass": 0.05}
