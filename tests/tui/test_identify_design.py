"""Identify tab -> "Design for it" -> Control tab: the design takes the identified parameters.

The packet is a ClMass plant 10% stiffer and 5% heavier than the knowledge file;
after the cycle, key d on the Identify tab designs on the Control tab, and its gain
must equal ``design_controller`` called directly with the cycle's parameters (the
Control tab's default settings: moment-rate sensing, Q = energy, r = auto, 500 Hz with the delay), and
differ from the design at the file's values (the parameters reached it).
"""

import asyncio

import numpy as np

from cmr_kb.control import design_controller
from cmr_kb.identify import identify_cycle
from cmr_kb.measure import load_packet, write_packet
from cmr_kb.modal import ModalPacket
from cmr_kb.structures import modal_response, spec_for_frame
from cmr_kb_tui import CmrKbApp
from cmr_kb_tui.control_view import ControlPane
from cmr_kb_tui.identify_view import IdentifyPane
from tests.tui.steps import identify_in_tab


def test_design_for_it_hands_the_identified_parameters(tmp_path, beams_kb):
    spec = spec_for_frame(beams_kb, "ClMass", {"EI": 1.1 * 7.875, "rhoA": 1.05 * 0.405, "elements": 80})
    r = modal_response(spec, 4)
    path = tmp_path / "packet.json"
    write_packet(ModalPacket(r.omega, None, spec.sensors_x, r.shapes), path)
    identified = identify_cycle(beams_kb, load_packet(path))  # the packet as the tab reads it
    assert identified.model == "ClMass"
    direct = design_controller(
        beams_kb,
        "ClMass",
        sensing="moment-rate",
        q="energy",
        r="auto",
        parameters=identified.parameters,
        rate_hz=500.0,
        delay=True,
    )
    nominal = design_controller(
        beams_kb, "ClMass", sensing="moment-rate", q="energy", r="auto", rate_hz=500.0, delay=True
    )
    assert not np.allclose(direct.G, nominal.G, rtol=1e-3)

    async def scenario():
        app = CmrKbApp(beams_kb)
        async with app.run_test(size=(140, 45)) as pilot:
            await identify_in_tab(app, pilot, path, "cycle")
            pane = app.query_one(IdentifyPane)
            assert pane.chosen() == ("ClMass", identified.parameters)
            app.query_one("#trace-table").focus()
            await pilot.press("d")
            await pilot.pause()
            await app.workers.wait_for_complete()
            await pilot.pause()
            control = app.query_one(ControlPane)
            assert control.report is not None and control.report.model == "ClMass"
            np.testing.assert_allclose(control.report.G, direct.G, rtol=1e-9, atol=0)
            assert "at the identified EI" in str(app.query_one("#design-summary").render())

    asyncio.run(scenario())
