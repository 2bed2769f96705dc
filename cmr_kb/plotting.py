"""matplotlib for PNG outputs (the ``plot`` extra): the import with a clear error, and saving."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from cmr_kb.errors import CmrKbError
from cmr_kb.inputs import atomic_output

__all__ = ["pyplot", "save_png", "save_report_png"]


def pyplot(error: type[CmrKbError]) -> Any:
    """``matplotlib.pyplot`` on the Agg backend; ``error`` when matplotlib is not installed."""
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        raise error("matplotlib is not installed: pip install 'cmr-kb[plot]'") from None
    return plt


def save_png(fig: Any, path: str | Path) -> None:
    """Save ``fig`` to ``path`` atomically and close it."""
    import matplotlib.pyplot as plt

    try:
        with atomic_output(path, ".png") as tmp:
            fig.savefig(tmp, dpi=110)
    finally:
        plt.close(fig)


def save_report_png(fig: Any, directory: Path, name: str, written: list[str]) -> None:
    """Lay ``fig`` out tight, save it as ``directory / name`` (:func:`save_png`) and add ``name``
    to ``written``, the list of figures a report links."""
    fig.tight_layout()
    save_png(fig, directory / name)
    written.append(name)
