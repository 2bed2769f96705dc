"""Each tab of the app at 120x40 in a state that shows its content, for the snapshot and layout tests.

A tab is shown after its main action where that takes well under 2 s (Measure's
simulation, Identify on examples/clmass_packet.toml, Control's design, the Rules
tab's rule tests and one packet fed to its monitor); the Loop and Campaign tabs
run for many seconds (and Campaign writes a results folder), so they are shown
as they open. What the tabs show is made stable: the app is started from the
repository root with the knowledge file given by its relative path, so the
header, the Edit tab and the path fields show ``knowledge/beams.toml`` and
``examples/...``, not the checkout's location; Measure's test has a fixed seed.
"""

from __future__ import annotations

from pathlib import Path
from typing import Awaitable, Callable

from textual.pilot import Pilot

from cmr_kb.kb import load_knowledge
from cmr_kb_tui import CmrKbApp

__all__ = ["ROOT", "SIZE", "TABS", "make_app"]

#: The repository root: the tests start the app from here (relative paths only on screen).
ROOT = Path(__file__).resolve().parents[2]
#: The terminal the pictures and the layout checks are made at: (columns, rows).
SIZE = (120, 40)


def make_app() -> CmrKbApp:
    """The app on the shipped knowledge file, named by its path relative to the root (cwd must be ROOT)."""
    return CmrKbApp(load_knowledge(Path("knowledge/beams.toml")))


async def _settle(pilot: Pilot) -> None:
    """Wait until the workers have finished and the screen shows what they sent."""
    await pilot.pause()
    await pilot.app.workers.wait_for_complete()
    await pilot.pause()
    await pilot.pause()


async def _net(pilot: Pilot) -> None:
    await pilot.press("n")
    await pilot.pause()
    tree = pilot.app.query_one("#net-tree")
    clfree = next(n for n in tree.root.children[0].children if n.data == "ClFree")
    tree.move_cursor(next(n for n in clfree.children if n.data == "ClMass"))
    await _settle(pilot)


async def _measure(pilot: Pilot) -> None:
    await pilot.press("m")
    await pilot.pause()
    pilot.app.action_run("measure")  # the default plant, random excitation, seed 1
    await _settle(pilot)


async def _identify(pilot: Pilot) -> None:
    await pilot.press("i")
    await pilot.pause()
    pilot.app.query_one("#packet-path").value = "examples/clmass_packet.toml"
    pilot.app.action_run("identify")
    await _settle(pilot)


async def _control(pilot: Pilot) -> None:
    await pilot.press("c")
    await pilot.pause()
    pilot.app.action_run("control")  # ClMass, moment-rate, Q = energy, r auto
    await _settle(pilot)


async def _rules(pilot: Pilot) -> None:
    await pilot.press("r")
    await pilot.pause()
    pilot.app.query_one("#rule-files").value = "tests/rules/*.toml"
    pilot.app.action_run("rules")
    await _settle(pilot)
    pilot.app.query_one("#monitor-packet").value = "examples/clmass_packet.toml"
    pilot.app.action_feed_monitor()
    await _settle(pilot)
    pilot.app.query_one("#run-rule-tests").focus()


async def _loop(pilot: Pilot) -> None:
    await pilot.press("l")
    await _settle(pilot)


async def _campaign(pilot: Pilot) -> None:
    await pilot.press("g")
    await _settle(pilot)


async def _edit(pilot: Pilot) -> None:
    await pilot.press("e")
    await _settle(pilot)  # the lint of the model space runs in a worker when the tab is first shown


#: Tab id -> how to bring it to the state it is checked in (key as in the footer).
TABS: dict[str, Callable[[Pilot], Awaitable[None]]] = {
    "net": _net,
    "measure": _measure,
    "identify": _identify,
    "control": _control,
    "rules": _rules,
    "loop": _loop,
    "campaign": _campaign,
    "edit": _edit,
}
