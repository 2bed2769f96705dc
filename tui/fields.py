"""Input fields that keep their name once filled."""

from __future__ import annotations

from typing import Any

from textual.widgets import Input

__all__ = ["named_input"]


def named_input(name: str, **kwargs: Any) -> Input:
    """An :class:`~textual.widgets.Input` with ``name`` on its top border.

    A placeholder is the only label a bare field has, and it disappears as soon as the
    field holds a value (a default, or what the user typed); the border title stays.  The
    field needs about ``len(name) + 6`` cells for the whole name to show.
    """
    kwargs.setdefault("placeholder", name)
    field = Input(**kwargs)
    field.border_title = name.replace("[", "\\[")  # a unit in brackets, [Hz], is not markup
    return field
