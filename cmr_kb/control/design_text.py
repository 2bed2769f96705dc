"""The readable form of a design (``cmr-kb design``): settings, gain, convergence, the loop table.

Beside :meth:`DesignReport.to_dict <cmr_kb.control.design.DesignReport.to_dict>`, the
``design --json`` document, which it reads its settings from.
"""

from __future__ import annotations

from typing import Any, Mapping

from cmr_kb.control.design import DesignReport
from cmr_kb.control.tables import format_loop_table

__all__ = ["design_text"]


def _params(values: Mapping[str, Any]) -> str:
    return (
        ", ".join(f"{k} = {v:g}" if isinstance(v, float) else f"{k} = {v}" for k, v in values.items())
        or "the frame's own slot values"
    )


def design_text(report: DesignReport) -> str:
    """The design as ``cmr-kb design`` prints it, one line per fact, the loop table among them."""
    data = report.to_dict()
    out: list[str] = []
    fb = report.feedback
    settings = data["settings"]
    out.append(
        f"{report.model}: {settings['sensing']}, {settings['pairs']} pair(s), Q = {settings['q']}, R = {settings['r']:.4g} I, "
        f"zeta = {settings['zeta']:g}"
    )
    out.append(f"r: {settings['r_choice']}")
    if report.margins is not None:
        m = report.margins
        gm = (">= " if m.gain_margin_is_bound else "") + f"{m.gain_margin_db:.1f}"
        dm = (">= " if m.delay_margin_is_bound else "") + f"{m.delay_margin_samples:.2f}"
        out.append(
            f"sampled at {report.rate_hz:g} Hz{', one-sample delay' if report.delay else ', no delay'}; on the "
            f"evaluation model ({m.modes} modes of the design mesh): "
            f"{'stable' if m.stable else 'UNSTABLE'}, first-mode damping {m.first_mode_damping:.4f}, gain margin "
            f"{gm} dB, delay margin {dm} samples"
            f"{'' if m.meets_goals else ' (SHORT of 6 dB and 1 sample)'}"
        )
        if report.rolloff_rad_s is not None:
            out.append(
                f"roll-off filter on every output: first-order low-pass, corner {report.rolloff_rad_s:.4g} rad/s "
                f"({settings['rolloff_factor']:g} x the first elastic mode); G acts on the filtered outputs"
            )
        elif settings.get("rolloff_dropped"):
            dropped = settings["rolloff_dropped"]
            out.append(
                f"roll-off filter ({dropped['factor']:g} x the first elastic mode) tried and dropped: with it the "
                f"first mode reached only {dropped['first_mode_damping']:.4f}; G acts on the outputs themselves"
            )
    else:
        out.append("continuous design (no sampling or delay)")

    out.append(
        f"design model: {report.model}, {settings['design_modes']} modes; parameters: {_params(settings['design_parameters'])}"
    )
    out.append(
        f"actual plant: {settings['plant_frame']}, {settings['plant_elements']} elements; parameters: "
        f"{_params(settings['plant_parameters'])}"
    )
    out.append(f"inputs: {', '.join(data['inputs'])}; outputs: {', '.join(data['outputs'])}")
    out.append("G =")
    for row in report.G:
        out.append("    " + "  ".join(f"{g:+.4e}" for g in row))
    if fb.converged:
        state = "converged"
    else:
        state = "stalled at the round-off of J" if fb.stalled else "NOT converged"
    polish = (
        f" + {fb.polish_steps} Newton steps, estimated gain error {fb.gain_error:.1e}"
        if fb.gain_error is not None
        else ""
    )
    out.append(
        f"J = {fb.J:.6g}  ({state} in {fb.iterations} Moerder-Calise steps{polish}, gain residual {fb.residual:.1e})"
    )
    out.append(format_loop_table(report))
    barely = data["barely_damped_modes"]
    if barely and len(barely) == len(data["added_damping"]):
        out.append(
            "note: on every mode the closed loop is within 10% of the open-loop damping: "
            "this controller barely damps (lower r, or r = auto)"
        )
    elif barely:
        out.append(f"note: mode(s) {', '.join(map(str, barely))} (*): closed-loop damping within 10% of open loop")
    plant = data["actual_plant"]
    out.append(
        f"actual plant ({settings['plant_frame']}, {settings['plant_elements']} elements, "
        f"{plant['states']} states): {'stable' if plant['stable'] else 'UNSTABLE'}, spectral abscissa "
        f"{plant['spectral_abscissa_all_modes']:.4g} 1/s"
    )
    if report.settling_time_s is not None:
        out.append(
            f"settling time to {data['settling_level']:.0%} of the peak velocity at x = {report.response_x:g} m: "
            f"{report.settling_time_s:.3f} s; peak input {report.peak_input:.4g}, "
            f"effort {report.control_effort:.4g}"
        )
    elif report.settling_bound_s is not None:
        out.append(
            f"settling time to {data['settling_level']:.0%} of the peak velocity at x = {report.response_x:g} m: "
            f"> {report.settling_bound_s:.1f} s (not settled within the simulated window)"
        )
    else:
        out.append("settling time: not reached (the closed loop is unstable)")
    return "\n".join(out)
