"""Save an SVG picture of one tab of the terminal UI at 120x40, after its main action.

Run from the repository root, with cmr-kb installed (``pip install '.[test]'``):

    python docs/tools/tui_screenshot.py loop docs/img/tui-loop.svg

The tab is brought to its state the way a user would (its key, then its run
action) and pictured by textual's own ``save_screenshot`` once its workers have
finished, so the picture shows results, not a progress bar.
"""

from __future__ import annotations

import asyncio
import sys
from pathlib import Path

from cmr_kb.kb import load_knowledge
from cmr_kb_tui import CmrKbApp

#: Tab id -> its footer key.
KEYS = {
    "net": "n",
    "measure": "m",
    "identify": "i",
    "control": "c",
    "rules": "r",
    "loop": "l",
    "campaign": "g",
    "edit": "e",
}


async def picture(tab: str, out: Path) -> None:
    # A relative knowledge path, so the header shows knowledge/beams.toml, not this checkout's location.
    app = CmrKbApp(load_knowledge(Path("knowledge/beams.toml")))
    async with app.run_test(size=(120, 40)) as pilot:
        await pilot.press(KEYS[tab])
        await pilot.pause()
        if tab == "identify":
            app.query_one("#packet-path").value = "examples/clmass_packet.toml"
        if tab in ("measure", "identify", "control", "loop"):
            app.action_run(tab)
        await pilot.pause()
        await app.workers.wait_for_complete()
        await pilot.pause()
        await pilot.pause()
        app.save_screenshot(filename=out.name, path=str(out.parent))


if __name__ == "__main__":
    asyncio.run(picture(sys.argv[1], Path(sys.argv[2])))
