"""Renamed public keywords: the old spelling still works, with a DeprecationWarning."""

from __future__ import annotations

import warnings
from typing import Any

__all__ = ["renamed_keyword"]


def renamed_keyword(function: str, old: str, old_value: Any, new: str, new_value: Any) -> Any:
    """The value of a keyword argument renamed from ``old`` to ``new``.

    Parameters
    ----------
    function : str
        The function's name, for the messages.
    old, new : str
        The deprecated and the current keyword.
    old_value, new_value : optional
        What the caller passed under each (None when not given).

    Returns
    -------
    The value given, under either name.

    Raises
    ------
    TypeError
        Both spellings given (as Python does for a keyword given twice).
    """
    if old_value is None:
        return new_value
    if new_value is not None:
        raise TypeError(f"{function}() got both '{new}' and its deprecated spelling '{old}'")
    warnings.warn(f"{function}(): '{old}' is deprecated, use '{new}'", DeprecationWarning, stacklevel=3)
    return old_value
