"""Importing experta on current Pythons.

experta 1.9.4 (its last release, 2019) pins frozendict==1.2, whose class
statement reads ``collections.Mapping``; that alias left ``collections`` in
Python 3.10.  pip cannot override the pin (asking for frozendict>=2.4 beside it
ends in ResolutionImpossible), so the project depends on experta as published
and restores the alias from ``collections.abc`` before experta is first
imported.  experta's own test suite passes this way on 3.10-3.13.

experta also calls ``logging.basicConfig()`` at import, which would attach a
stderr handler to the root logger of whatever program imports the project; a
temporary handler on the root logger during the import makes that call a no-op.
"""

from __future__ import annotations

import collections
import collections.abc
import logging
from types import ModuleType

__all__ = ["import_experta"]

_ALIASES = ("Mapping", "MutableMapping", "Sequence", "Iterable", "Hashable", "Callable")


def import_experta() -> ModuleType:
    """Import and return the ``experta`` module, patched for Python >= 3.10."""
    for name in _ALIASES:
        if not hasattr(collections, name):
            setattr(collections, name, getattr(collections.abc, name))
    root = logging.getLogger()
    guard = None
    if not root.handlers:
        guard = logging.NullHandler()
        root.addHandler(guard)
    try:
        import experta
    finally:
        if guard is not None:
            root.removeHandler(guard)
    return experta
