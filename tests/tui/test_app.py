"""The terminal UI, driven headless with a Pilot."""

import asyncio
import re

import numpy as np
import pytest
from scipy.optimize import brentq

from cmr_kb.measure import write_packet
from cmr_kb.modal import ModalPacket
from cmr_kb.structures import modal_response, solve_modes, spec_for_frame
from cmr_kb_tui import CmrKbApp
from tests.tui.steps import identify_in_tab, settle


def cells(table):
    return [[str(c) for c in table.get_row_at(i)] for i in range(table.row_count)]


def clmass_frequencies_hz(n: int) -> np.ndarray:
    """The first n natural frequencies of the shipped ClMass link, from the analytic
    frequency equation of a clamped-free Euler-Bernoulli beam with a tip mass m,

        1 + cos x cosh x + mu x (cos x sinh x - sin x cosh x) = 0,  mu = m / (rhoA L),

    omega = x^2 sqrt(EI / (rhoA L^4)); knowledge/beams.toml: EI = 7.875 N m^2,
    rhoA = 0.405 kg/m, L = 1 m, m = 0.04 kg.  Roots bracketed on a fine grid."""
    mu = 0.04 / 0.405
    f = lambda x: 1 + np.cos(x) * np.cosh(x) + mu * x * (np.cos(x) * np.sinh(x) - np.sin(x) * np.cosh(x))
    grid = np.linspace(0.5, 3 * n + 3, 4000)
    values = f(grid)
    roots = [brentq(f, a, b) for a, b, va, vb in zip(grid, grid[1:], values, values[1:]) if va * vb < 0]
    return np.array(roots[:n]) ** 2 * np.sqrt(7.875 / 0.405) / (2 * np.pi)


def test_net_tree_and_frame_details(beams_kb):
    async def scenario():
        app = CmrKbApp(beams_kb)
        async with app.run_test(size=(140, 45)) as pilot:
            tree = app.query_one("#net-tree")
            labels = [str(node.label) for node in tree.root.children]
            assert labels[0].startswith("Beam")
            clfree = next(n for n in tree.root.children[0].children if n.data == "ClFree")
            clmass = next(n for n in clfree.children if n.data == "ClMass")
            tree.move_cursor(clmass)
            await pilot.press("enter")
            await pilot.pause()
            rows = {r[0]: r for r in cells(app.query_one("#slot-table"))}
            assert rows["tip_mass"][2:] == ["ClMass", "own"]
            assert rows["left"][2:] == ["ClFree", "inherited"]
            assert rows["EI"][1:] == ["7.875", "Beam", "inherited"]
            assert rows["right"][3] == "default"
            header = str(app.query_one("#frame-header").render())
            assert "level of abstraction 0" in header and "is_a ClFree" in header
            # Against the analytic frequencies (2.0866, 13.598, 38.989, 77.731 Hz), shown to
            # 3 decimals (+/- 0.0005); the 20-element model is within 5e-5 of them on mode 4.
            text = str(app.query_one("#frame-modes").render())
            shown = [float(v) for v in re.findall(r"\d+\.\d{3}", text.split(":", 1)[1])]
            np.testing.assert_allclose(shown[:4], clmass_frequencies_hz(4), rtol=1e-4, atol=5e-4)

    asyncio.run(scenario())


def test_identify_tab_runs_the_search_in_a_worker(tmp_path, beams_kb):
    spec = spec_for_frame(beams_kb, "SprgMass")
    r = modal_response(spec, 4)
    path = tmp_path / "packet.json"
    write_packet(ModalPacket(r.omega * 0.97, None, spec.sensors_x, r.shapes), path)

    async def scenario():
        app = CmrKbApp(beams_kb)
        async with app.run_test(size=(140, 45)) as pilot:
            await pilot.press("i")
            await pilot.pause()
            app.query_one("#packet-path").value = str(path)
            await pilot.click("#run-search")
            await pilot.pause()  # let the click's handler start the worker
            await app.workers.wait_for_complete()
            await pilot.pause()
            result = str(app.query_one("#search-result").render())
            assert "SprgMass" in result and "match" in result
            trace = cells(app.query_one("#trace-table"))
            assert trace[0][1].startswith("expand SprgFree")
            assert trace[-1][1].startswith("match: SprgMass")
            # a bad path is reported in place, the app keeps running
            app.query_one("#packet-path").value = str(tmp_path / "absent.json")
            await pilot.click("#run-search")
            await pilot.pause()
            assert "packet file not found" in str(app.query_one("#search-result").render())

    asyncio.run(scenario())


def test_preloaded_packet_opens_on_identify(beams_kb):
    # A pinned-pinned beam's first two frequencies, omega_n = (n pi)^2 sqrt(EI / (rhoA L^4))
    # with the file's EI = 7.875 N m^2, rhoA = 0.405 kg/m, L = 1 m (6.93 and 27.7 Hz):
    # the form of the Supported frame, which the search must find.
    n = np.arange(1, 3)
    packet = ModalPacket((n * np.pi) ** 2 * np.sqrt(7.875 / 0.405))

    async def scenario():
        app = CmrKbApp(beams_kb, packet)
        async with app.run_test(size=(140, 45)) as pilot:
            await pilot.pause()
            assert "2 modes" in str(app.query_one("#packet-summary").render())
            await pilot.click("#run-search")
            await pilot.pause()  # let the click's handler start the worker
            await app.workers.wait_for_complete()
            await pilot.pause()
            from cmr_kb_tui.identify_view import IdentifyPane

            result = app.query_one(IdentifyPane).result
            assert (result.model, result.match) == ("Supported", True)
            assert "Supported" in str(app.query_one("#search-result").render())

    asyncio.run(scenario())


def test_control_tab_designs_in_a_worker(beams_kb):
    async def scenario():
        app = CmrKbApp(beams_kb)
        async with app.run_test(size=(160, 50)) as pilot:
            await pilot.press("c")
            await pilot.pause()
            app.query_one("#design-zeta").value = "0.005"
            await pilot.click("#run-design")
            await pilot.pause()  # let the click's handler start the worker
            await app.workers.wait_for_complete()
            await pilot.pause()
            summary = str(app.query_one("#design-summary").render())
            assert "ClMass" in summary and "converged" in summary and "stable" in summary
            gain = cells(app.query_one("#gain-table"))
            # Two collocated moment-pair / moment-rate pairs: a 2 x 2 gain whose diagonal
            # is positive, as rate feedback u = -G y must be to take energy out.
            assert len(gain) == 2 and all(len(row) == 3 for row in gain)
            assert float(gain[0][1]) > 0 and float(gain[1][2]) > 0
            poles = cells(app.query_one("#pole-table"))
            # Mode 1 open loop: |s| = omega_1 of the analytic tip-mass beam (13.1104 rad/s)
            # and the damping ratio given; closed, on the design model and the actual
            # plant, more damped than the structure's 0.005.
            assert len(poles) == 4 and poles[0][2] == "0.00500"
            assert float(poles[0][1]) == pytest.approx(2 * np.pi * clmass_frequencies_hz(1)[0], rel=1e-5)
            assert float(poles[0][4]) > 0.005 and float(poles[0][6]) > 0.005
            # a refused design is reported in place
            app.query_one("#design-model").value = "PinFree"
            await pilot.click("#run-design")
            await pilot.pause()  # let the click's handler start the worker
            await app.workers.wait_for_complete()
            await pilot.pause()
            assert "not reachable from the actuators" in str(app.query_one("#design-summary").render())

    asyncio.run(scenario())


def test_rules_tab_runs_rule_tests_and_the_monitor(tmp_path, beams_kb):
    from pathlib import Path

    rules_dir = Path(__file__).resolve().parents[1] / "rules"
    spec = spec_for_frame(beams_kb, "ClMass")
    r = modal_response(spec, 4)
    packet = tmp_path / "p.json"
    write_packet(ModalPacket(r.omega * 1.01, None, spec.sensors_x, r.shapes), packet)

    async def scenario():
        app = CmrKbApp(beams_kb)
        async with app.run_test(size=(180, 60)) as pilot:
            await pilot.press("r")
            await pilot.pause()
            app.query_one("#rule-files").value = str(rules_dir / "healthy.toml") + " " + str(rules_dir / "outlier.toml")
            await pilot.click("#run-rule-tests")
            await settle(app, pilot)
            table = cells(app.query_one("#rule-test-table"))
            assert [row[0] for row in table] == ["PASS", "PASS"]
            assert "2 passed, 0 failed" in str(app.query_one("#rule-test-summary").render())
            app.query_one("#monitor-packet").value = str(packet)
            app.query_one("#why-not-rule").value = "healthy"
            # Enter in the packet box feeds it (three quick clicks can merge into one multi-click).
            app.query_one("#monitor-packet").focus()
            for _ in range(3):
                await pilot.press("enter")
                await settle(app, pilot)
            log = cells(app.query_one("#decision-log"))
            assert [row[1] for row in log][:3] == ["beyond_tolerance"] * 3
            assert "request_identification" in [row[1] for row in log]
            assert "swap" in str(app.query_one("#monitor-status").render()) and "1 swap(s)" in str(
                app.query_one("#monitor-status").render()
            )
            assert "agenda: count_beyond_tolerance" in str(app.query_one("#agenda").render())
            why = str(app.query_one("#why-not").render())
            assert "healthy did not fire on packet #2" in why and "h is within tolerance: not met" in why

    asyncio.run(scenario())


def test_measure_tab_simulates_extracts_and_sends_to_identify(beams_kb):
    async def scenario():
        app = CmrKbApp(beams_kb)
        async with app.run_test(size=(180, 60)) as pilot:
            await pilot.press("m")
            await pilot.pause()
            app.query_one("#plant-frame").value = "ClSprg"
            app.query_one("#plant-overrides").value = "EI=8.2"
            await pilot.click("#run-measure")
            await settle(app, pilot)
            from cmr_kb_tui.measure_view import MeasurePane

            assert app.query_one(MeasurePane).extraction is not None
            rows = cells(app.query_one("#modes-table"))
            # The modes extracted from the simulated test (10 % noise) against the plant's
            # eigenvalues, a different computation: the plant is the frame at EI = 8.2 on
            # 4x the frame's 20 elements.
            truth = solve_modes(spec_for_frame(beams_kb, "ClSprg", {"EI": 8.2, "elements": 80}), 4).omega
            assert len(rows) >= 4
            np.testing.assert_allclose([float(row[1]) for row in rows[:4]], truth / (2 * np.pi), rtol=1e-3)
            assert "modes" in str(app.query_one("#measure-summary").render())
            await pilot.click("#send-packet")
            await settle(app, pilot)
            assert "ClSprg" in str(app.query_one("#search-result").render())

    asyncio.run(scenario())


def test_identify_tab_runs_the_cycle_and_est_with_a_parameter_table(tmp_path, beams_kb):
    """The cycle on a ClMass packet whose plant is 10% stiffer than the file: the form, and
    parameters whose ratio sqrt(EI/rhoA) is the plant's (frequencies fix it; reference: the
    plant's own EI = 8.6625 N m^2 and rhoA = 0.405 kg/m)."""
    import math

    spec = spec_for_frame(beams_kb, "ClMass", {"EI": 1.1 * 7.875})
    r = modal_response(spec, 4)
    path = tmp_path / "packet.json"
    write_packet(ModalPacket(r.omega, None, spec.sensors_x, r.shapes), path)

    async def scenario():
        app = CmrKbApp(beams_kb)
        async with app.run_test(size=(120, 40)) as pilot:
            await identify_in_tab(app, pilot, path, "cycle")
            result = str(app.query_one("#search-result").render())
            # (str of a rendered Static differs between textual versions: test substrings)
            assert "ClMass  model evaluation J" in result and "cycle:" in result
            rows = {row[0]: row for row in cells(app.query_one("#trace-table"))}
            ratio = math.sqrt(float(rows["EI"][1]) / float(rows["rhoA"][1]))
            assert ratio == pytest.approx(math.sqrt(1.1 * 7.875 / 0.405), rel=1e-3)
            app.query_one("#identification-kind").value = "est"
            await pilot.click("#run-search")
            await settle(app, pilot)
            assert "ClFree  model evaluation J" in str(app.query_one("#search-result").render())
            assert "EST" in str(app.query_one("#search-result").render())

    asyncio.run(scenario())
