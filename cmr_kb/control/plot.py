"""PNG plots of a design's time response (Figs. 8-11), with matplotlib (the ``plot`` extra)."""

from __future__ import annotations

from pathlib import Path

from cmr_kb.control.design import SETTLING_LEVEL, DesignReport
from cmr_kb.errors import DesignError
from cmr_kb.plotting import pyplot, save_png

__all__ = ["plot_response"]


def plot_response(report: DesignReport, path: str | Path) -> None:
    """Velocity at the response point and the control inputs against time, as a PNG."""
    if report.response is None:
        raise DesignError("the design has no time response to plot")
    plt = pyplot(DesignError)
    r = report.response
    fig, (ax1, ax2) = plt.subplots(2, 1, sharex=True, figsize=(8, 6))
    ax1.plot(r.t, r.outputs[0], lw=0.8)
    ax1.set_ylabel(f"velocity at x = {report.response_x:g} m [m/s]")
    if report.settling_time_s is not None:
        ax1.axvline(
            report.settling_time_s,
            color="k",
            ls="--",
            lw=0.8,
            label=f"settled to {SETTLING_LEVEL:.0%}: {report.settling_time_s:.2f} s",
        )
        ax1.legend(loc="upper right")
    elif report.settling_bound_s is not None:
        ax1.set_title(
            f"not settled to {SETTLING_LEVEL:.0%} within the {report.settling_bound_s:.0f} s simulated", fontsize=9
        )
    for k, actuator in enumerate(report.design.actuators):
        ax2.plot(r.t, r.outputs[1 + k], lw=0.8, label=actuator.label())
    ax2.set_ylabel("control input")
    ax2.set_xlabel("time [s]")
    ax2.legend(loc="upper right")
    fig.suptitle(f"{report.model}: impulse response on the actual plant")
    fig.tight_layout()
    save_png(fig, path)
