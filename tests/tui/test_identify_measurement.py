"""The Identify tab takes a measurement: modes extracted from time data, then identified.

References: the plant the time data were simulated from (its frame, and its natural
frequencies from the fine-mesh eigensolution), and for the warnings the count of the
plant's modes below the measured band.
"""

import asyncio
import math

import numpy as np
import pytest

from cmr_kb.measure import make_plant, simulate_test, write_measurement
from cmr_kb.structures import modal_response
from cmr_kb_tui import CmrKbApp
from cmr_kb_tui.identify_view import IdentifyPane
from tests.tui.steps import identify_in_tab


def _shown(widget) -> str:
    rendered = widget.render()
    inner = getattr(rendered, "_renderable", rendered)  # textual 0.86 wraps rich Text
    return getattr(inner, "plain", str(inner))


def _plant_hz(kb, frame: str) -> np.ndarray:
    return np.asarray(modal_response(make_plant(kb, frame).spec, kb.header.modes).omega) / (2 * math.pi)


def test_the_identify_tab_extracts_and_identifies_an_npz_measurement(tmp_path, beams_kb):
    path = tmp_path / "clmass.npz"
    write_measurement(simulate_test(beams_kb, "ClMass", noise=0.0, seed=1), path)

    async def scenario():
        app = CmrKbApp(beams_kb)
        async with app.run_test(size=(120, 40)) as pilot:
            await identify_in_tab(app, pilot, path)
            pane = app.query_one(IdentifyPane)
            assert pane.result is not None and pane.result.model == "ClMass" and pane.result.match
            np.testing.assert_allclose(pane.packet.freq_hz, _plant_hz(beams_kb, "ClMass"), rtol=5e-3)
            summary = _shown(app.query_one("#packet-summary"))
            assert summary.startswith(f"packet: {beams_kb.header.modes} modes at") and "warning" not in summary
            assert "ClMass" in _shown(app.query_one("#search-result"))
            # The cycle on the same file: the plant's own stiffness-to-mass ratio (beams.toml's
            # ClMass, EI = 7.875 N m^2, rhoA = 0.405 kg/m), from shapes scaled at the driving point.
            app.query_one("#identification-kind").value = "cycle"
            await pilot.click("#run-search")
            await pilot.pause()
            await app.workers.wait_for_complete()
            await pilot.pause()
            assert pane.identified is not None and pane.identified[0] == "ClMass"
            values = pane.identified[1]
            assert math.sqrt(values["EI"] / values["rhoA"]) == pytest.approx(math.sqrt(7.875 / 0.405), rel=0.01)

    asyncio.run(scenario())


def test_the_warnings_of_a_measurement_are_shown_under_its_packet(tmp_path, beams_kb):
    exact = _plant_hz(beams_kb, "ClMass")
    fs = 2.56 * (exact[1] + exact[2]) / 2  # the third and fourth modes lie above fs / 2
    path = tmp_path / "slow.npz"
    write_measurement(simulate_test(beams_kb, "ClMass", noise=0.0, seed=1, fs=fs), path)
    below = int(np.sum(exact < fs / 2))

    async def scenario():
        app = CmrKbApp(beams_kb)
        async with app.run_test(size=(120, 40)) as pilot:
            await identify_in_tab(app, pilot, path)
            summary = _shown(app.query_one("#packet-summary"))
            assert summary.startswith(f"packet: {below} modes at")
            assert f"warning: {below} mode(s) up to" in summary
            assert f"fewer than the {beams_kb.header.modes} J compares" in summary

    asyncio.run(scenario())
