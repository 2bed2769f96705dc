"""The cmr-kb terminal user interface (textual).  Start it with ``cmr-kb tui``."""

from .app import CmrKbApp, run_app

__all__ = ["CmrKbApp", "run_app"]
