"""PNG plot of a modal extraction: FRF magnitude with the modes found, and the
stabilization diagram of LSCF, ERA or SSI when there is one (matplotlib, the ``plot`` extra)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from cmr_kb.errors import ModelError
from cmr_kb.measure.extraction import ModalExtraction
from cmr_kb.measure.frf import FRFData
from cmr_kb.plotting import pyplot, save_png

__all__ = ["plot_extraction"]


def plot_extraction(frf: FRFData, extraction: ModalExtraction, path: str | Path) -> None:
    """Sensor-summed |H| (log axis) with a line at each extracted mode; stabilization poles on a second axis."""
    plt = pyplot(ModelError)
    fig, ax = plt.subplots(figsize=(9, 5))
    magnitude = np.sqrt(np.sum(np.abs(frf.H) ** 2, axis=0))
    ax.semilogy(frf.f[1:], magnitude[1:], lw=0.8, label=f"|H| ({frf.sensor_kind} per force, sensor sum)")
    for m in extraction.modes:
        ax.axvline(m.frequency_hz, color="k", ls=":", lw=0.8)
    ax.set_xlabel("f [Hz]")
    ax.set_ylabel("|H|")
    diagram = extraction.stabilization
    if diagram is not None and diagram.rows:
        ax2 = ax.twinx()
        rows = np.array([(o, f, s) for o, f, _, s in diagram.rows], dtype=float)
        unstable, stable = rows[rows[:, 2] == 0], rows[rows[:, 2] == 1]
        ax2.plot(unstable[:, 1], unstable[:, 0], "o", ms=2, color="0.6", label="pole")
        ax2.plot(stable[:, 1], stable[:, 0], "+", ms=5, color="r", label="stable pole")
        ax2.set_ylabel("model order")
        ax2.legend(loc="upper right")
    ax.legend(loc="upper left")
    ax.set_title(f"{len(extraction.modes)} modes ({extraction.method})")
    fig.tight_layout()
    save_png(fig, path)
