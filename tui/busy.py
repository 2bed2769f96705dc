"""What the panes that run work in a worker share: a progress bar, a run button, a status line."""

from __future__ import annotations

from textual.widgets import Button, ProgressBar, Static

__all__ = ["BusyPane"]


class BusyPane:
    """Mixin for a pane with ``PROGRESS``, ``BUTTON`` and ``STATUS`` widget ids."""

    PROGRESS = ""
    BUTTON = ""
    STATUS = ""

    def set_busy(self, busy: bool, message: str | None = None) -> None:
        """Show the progress bar and disable the run button while a worker runs."""
        self.query_one(self.PROGRESS, ProgressBar).display = busy
        self.query_one(self.BUTTON, Button).disabled = busy
        if message is not None:
            self.query_one(self.STATUS, Static).update(message)

    def show_error(self, message: str) -> None:
        """End the busy state and show a one-line error in the status line."""
        self.set_busy(False, f"[red]{message}[/red]")
