"""Feeding a packet on the Rules tab: an error the monitor did not raise on purpose is shown as
one located line, and the app keeps running."""

import asyncio

from cmr_kb.measure import write_packet
from cmr_kb.modal import ModalPacket
from cmr_kb.rules import Monitor
from cmr_kb.structures import modal_response, spec_for_frame
from cmr_kb_tui import CmrKbApp
from tests.tui.steps import settle


def test_a_bug_in_the_monitor_is_one_located_line_not_a_crash(tmp_path, beams_kb, monkeypatch):
    spec = spec_for_frame(beams_kb, "ClMass")
    r = modal_response(spec, 4)
    packet = tmp_path / "p.json"
    write_packet(ModalPacket(r.omega, None, spec.sensors_x, r.shapes), packet)

    def broken(self, packet, t=None):
        raise OverflowError("int too large to convert to float")

    monkeypatch.setattr(Monitor, "process", broken)

    async def scenario():
        app = CmrKbApp(beams_kb)
        async with app.run_test(size=(180, 60)) as pilot:
            await pilot.press("r")
            await pilot.pause()
            app.query_one("#monitor-packet").value = str(packet)
            app.query_one("#monitor-packet").focus()
            await pilot.press("enter")
            await settle(app, pilot)
            status = str(app.query_one("#monitor-status").render())
            assert f"{packet}: internal error" in status and "OverflowError" in status
            assert app.is_running

    asyncio.run(scenario())
