"""Drawing line plots in a PlotextPlot widget."""

from __future__ import annotations

from typing import Sequence

from textual_plotext import PlotextPlot

__all__ = ["draw_lines", "draw_points"]


def draw_lines(
    plot: PlotextPlot, x: Sequence[float], series: Sequence[tuple[Sequence[float], str | None]], title: str, xlabel: str
) -> None:
    """Replace what ``plot`` shows with one line per (y, label) of ``series``."""
    plot.plt.clear_data()
    plot.plt.clear_figure()
    for y, label in series:
        plot.plt.plot(list(x), list(y), label=label)
    plot.plt.title(title)
    plot.plt.xlabel(xlabel)
    plot.refresh()


def draw_points(
    plot: PlotextPlot,
    series: Sequence[tuple[Sequence[float], Sequence[float], str | None]],
    title: str,
    xlabel: str,
    ylabel: str,
) -> None:
    """Replace what ``plot`` shows with one scatter per (x, y, label) of ``series``."""
    plot.plt.clear_data()
    plot.plt.clear_figure()
    for x, y, label in series:
        if len(x):
            plot.plt.scatter(list(x), list(y), label=label, marker="dot")
    plot.plt.title(title)
    plot.plt.xlabel(xlabel)
    plot.plt.ylabel(ylabel)
    plot.refresh()
