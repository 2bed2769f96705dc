"""Where the terminal user interface is imported from, installed or in a checkout.

The repository keeps the app in its top-level ``tui/`` folder; the wheel installs
that folder under the import name :data:`TUI_PACKAGE` (``cmr_kb_tui``), because
the generic top-level name ``tui`` belongs to an unrelated published
distribution. In a checkout (nothing installed, the project run from its root)
the folder is loaded under that same name, so the CLI and the tests see one
package, ``cmr_kb_tui``, wherever they run.
"""

from __future__ import annotations

import importlib
import importlib.util
import sys
from pathlib import Path
from types import ModuleType

__all__ = ["TUI_PACKAGE", "checkout_tui_folder", "import_tui"]

#: The import name of the textual app, as the wheel installs it.
TUI_PACKAGE = "cmr_kb_tui"


def checkout_tui_folder() -> Path | None:
    """The ``tui/`` folder beside this ``cmr_kb`` when it runs from a checkout, else ``None``.

    A checkout is recognised by the project's ``pyproject.toml`` beside both
    packages; an installed ``cmr_kb`` sits in site-packages, where a ``tui``
    folder would be another distribution's.
    """
    root = Path(__file__).resolve().parents[1]
    folder = root / "tui"
    if (root / "pyproject.toml").is_file() and (folder / "__init__.py").is_file() and (folder / "app.py").is_file():
        return folder
    return None


def import_tui(submodule: str = "") -> ModuleType:
    """Import the app package (or ``submodule`` of it, e.g. ``"app"``) as ``cmr_kb_tui``.

    Parameters
    ----------
    submodule : str, optional
        A module inside the package, without the package prefix.

    Returns
    -------
    module
        ``cmr_kb_tui`` or ``cmr_kb_tui.<submodule>``: from the checkout's
        ``tui/`` folder when this ``cmr_kb`` runs from a checkout, else the
        installed package.
    """
    if TUI_PACKAGE not in sys.modules:
        folder = checkout_tui_folder()
        if folder is not None:
            spec = importlib.util.spec_from_file_location(
                TUI_PACKAGE, folder / "__init__.py", submodule_search_locations=[str(folder)]
            )
            assert spec is not None and spec.loader is not None
            package = importlib.util.module_from_spec(spec)
            sys.modules[TUI_PACKAGE] = package
            try:
                spec.loader.exec_module(package)
            except BaseException:
                del sys.modules[TUI_PACKAGE]
                raise
    name = f"{TUI_PACKAGE}.{submodule}" if submodule else TUI_PACKAGE
    return importlib.import_module(name)
