"""Pilot steps the TUI tests share: waiting for the workers, running an identification."""

from __future__ import annotations

from pathlib import Path
from typing import Any


async def settle(app: Any, pilot: Any) -> None:
    """Wait until the workers have finished and the screen shows what they sent."""
    await pilot.pause()
    await app.workers.wait_for_complete()
    await pilot.pause()


async def identify_in_tab(app: Any, pilot: Any, packet: Path, kind: str | None = None) -> None:
    """Open the Identify tab, load ``packet``, choose ``kind`` (model, cycle, est) and run it."""
    await pilot.press("i")
    await pilot.pause()
    app.query_one("#packet-path").value = str(packet)
    if kind is not None:
        app.query_one("#identification-kind").value = kind
    await pilot.click("#run-search")
    await settle(app, pilot)


async def shown_eventually(app: Any, pilot: Any, selector: str, text: str, pauses: int = 100) -> str:
    """The rendered text of ``selector`` once it holds ``text`` (or after ``pauses`` pauses, for the
    assertion to show): a click's handler runs after the click returns, later on a loaded machine."""
    shown = ""
    for _ in range(pauses):
        await pilot.pause()
        shown = str(app.query_one(selector).render())
        if text in shown:
            break
    return shown
