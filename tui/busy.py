"""What the panes that run work in a worker share: a progress bar, a run button, a status line."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any, Callable

from textual.widgets import Button, ProgressBar, Static

__all__ = ["BusyPane"]


class BusyPane:
    """Mixin for a pane with ``PROGRESS``, ``BUTTON``, ``STATUS`` and ``HOLDER`` widget ids.

    ``HOLDER`` (a table) holds the focus while the run button is disabled: a
    disabled button drops the focus, and textual would hand it to a text field,
    where the footer keys become text.
    """

    PROGRESS = ""
    BUTTON = ""
    STATUS = ""
    HOLDER = ""

    if TYPE_CHECKING:
        # Given by the textual widget the mixin is combined with.
        query_one: Callable[..., Any]

    def set_busy(self, busy: bool, message: str | None = None) -> None:
        """Show the progress bar and disable the run button while a worker runs."""
        self.query_one(self.PROGRESS, ProgressBar).display = busy
        button = self.query_one(self.BUTTON, Button)
        holder = self.query_one(self.HOLDER) if self.HOLDER else None
        if busy and holder is not None and button.has_focus:
            holder.focus()
        button.disabled = busy
        if not busy and holder is not None and holder.has_focus:
            button.focus()
        if message is not None:
            self.query_one(self.STATUS, Static).update(message)

    def show_error(self, message: str) -> None:
        """End the busy state and show a one-line error in the status line."""
        self.set_busy(False, f"[red]{message}[/red]")
