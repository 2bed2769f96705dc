"""Names a package exports but loads on first use (PEP 562 module ``__getattr__``).

``cmr_kb``, ``cmr_kb.identify`` and ``cmr_kb.measure`` map each public name to the module
that defines it, so that importing the package does not import every module behind it
(``cmr-kb identify`` would otherwise load scipy.optimize, scipy.signal and scipy.stats,
which it never uses: the start-up goal, kept by tests/test_startup.py).
"""

from __future__ import annotations

import importlib
from typing import Any

__all__ = ["load_export", "export_names"]


def load_export(namespace: dict[str, Any], exports: dict[str, str], name: str) -> Any:
    """The value of ``name`` for a package's ``__getattr__``: imported from ``exports[name]`` and
    kept in the package's ``namespace`` (its globals), so later look-ups skip the package's
    ``__getattr__``.

    Raises
    ------
    AttributeError
        ``name`` is not one of the package's lazily loaded names.
    """
    try:
        module = exports[name]
    except KeyError:
        raise AttributeError(f"module {namespace['__name__']!r} has no attribute {name!r}") from None
    value = getattr(importlib.import_module(module), name)
    namespace[name] = value
    return value


def export_names(namespace: dict[str, Any], exports: dict[str, str]) -> list[str]:
    """The package's names for ``dir()``: those loaded and those still to load."""
    return sorted(set(namespace) | set(exports))
