"""The comparison as text, Markdown (tables in the layout of the paper's Tables 1-3), JSON and PNG figures.

Figures (the ``plot`` extra, matplotlib) follow the paper's Figs. 6-11: mean
parameter errors, mean gain errors per change, and tip-velocity and
control-input time plots for the uncontrolled plant and each method with the
switch and swap times marked.  Without matplotlib the report says how to
install it and still writes report.md and results.json.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from cmr_kb.errors import CmrKbError
from cmr_kb.inputs import atomic_output
from cmr_kb.loop.runner import UNCONTROLLED, LoopRun
from cmr_kb.loop.simulation import loop_poles
from cmr_kb.loop.study import ChangeResult, Study, uncontrolled_settling

__all__ = ["comparison_table", "decision_lines", "format_loop_event", "is_notable", "write_report", "report_markdown", "FIGURES", "ReportFiles",
           "stability_mark", "authority_text", "divergence_lines", "DIVERGED", "NOT_REACHED"]

#: PNG files a report writes (with matplotlib).
FIGURES = ("parameter_errors.png", "gain_errors.png", "monitoring_h.png", "tip_velocity.png", "control_input.png",
           "plant_energy.png")


def _num(value: float | None, fmt: str = ".3g") -> str:
    if value is None:
        return "-"
    if not np.isfinite(value):
        return "inf" if value > 0 else str(value)
    return format(value, fmt)


#: What a diverged configuration's effort and settling read (and its stability cell).
DIVERGED = "diverged"
#: The stability cell of a configuration the run never reached (it diverged before).
NOT_REACHED = "not reached"


def stability_mark(r: ChangeResult) -> str:
    """The stability cell of a result: yes, NO, diverged (in this configuration) or not reached."""
    if not r.reached:
        return NOT_REACHED
    if r.diverged:
        return DIVERGED
    return "yes" if r.stable else "NO"


def _after_divergence(r: ChangeResult, value: float | None, fmt: str = ".3g") -> str:
    # Effort and settling of a diverged configuration depend on round-off, not on the method.
    return DIVERGED if r.diverged else _num(value, fmt)


def comparison_table(st: Study) -> str:
    """One row per change and method, as plain text.

    ``r`` and ``target zeta_1`` are the authority of the design whose gain is in the loop at the
    configuration's end: the control weight R = r I and the first-mode damping r was chosen for
    ("-" where r was given); ``GM`` and ``DM`` that gain's gain margin and delay margin (samples
    beyond the design delay) on its design's evaluation model ("-" for a continuous design).
    """
    header = ["t [s]", "true form", "method", "identified", "r", "target zeta_1", "GM [dB]", "DM [samples]",
              "param err %", "gain err %", "cost +%", "stable", "zeta_1", "settle [s]", "peak u", "rms u",
              "swap delay [s]"]
    rows = []
    for i, cfg in enumerate(st.run.scenario.configuration):
        for method, results in st.results.items():
            r = results[i]
            rows.append([f"{r.t:g}", r.true_form, method, r.identified_form, _num(r.r), _num(r.target_damping),
                         _num(r.gain_margin_db, ".1f"), _num(r.delay_margin_samples, ".2f"), _num(r.param_error_pct), _num(r.gain_error_pct), _num(r.cost_increase_pct), stability_mark(r),
                         _num(r.first_mode_damping, ".4f"), _after_divergence(r, r.settling_time_s),
                         _after_divergence(r, r.peak_input), _after_divergence(r, r.rms_input), _num(r.swap_delay_s)])
    widths = [max(len(h), *(len(r[j]) for r in rows)) for j, h in enumerate(header)]
    lines = ["  ".join(h.ljust(w) for h, w in zip(header, widths)).rstrip()]
    lines.append("  ".join("-" * w for w in widths))
    lines += ["  ".join(c.ljust(w) for c, w in zip(r, widths)).rstrip() for r in rows]
    return "\n".join(lines)


def format_loop_event(event: dict[str, Any]) -> str:
    """One readable line for an event of the loop (switches, knocks, gains taking effect, rules)."""
    from cmr_kb.rules import format_event

    kind = event.get("type")
    stamp = f"t={event.get('t', 0.0):9.3f}s "
    if kind == "switch":
        return (f"{stamp}plant changes form: {event['from']} -> {event['to']}; energy {event['energy_before_j']:.3g} J "
                f"before, {event['energy_projected_j']:.3g} J after the carry-over, {event['energy_after_j']:.3g} J "
                f"in the simulated modes")
    if kind == "impulse":
        return f"{stamp}knock: {event['amplitude']:g} N s at x = {event['x']:g} m"
    if kind == "gain_active":
        return f"{stamp}gain for {event['model']} in the loop (decided at t = {event['decided']:g} s)"
    if kind == "no_packet":
        return f"{stamp}no packet from the sensor window: {event['reason']}"
    if kind == "diverged":
        why = f" ({event['reason']})" if event.get("reason") else ""
        return f"{stamp}the loop diverged{why}; the simulation stops here"
    return format_event(event).split("\n")[0]


#: Decisions taken on every packet, left out of the readable log.
_ROUTINE = ("healthy", "beyond_tolerance", "clear_suspicion", "hold_suspicion")


def is_notable(event: dict[str, Any]) -> bool:
    """An event worth reading: switches, identifications, designs, swaps, gains in the loop; not routine packets."""
    if event["type"] in ("packet", "impulse"):
        return False
    return not (event["type"] == "decision" and event.get("kind") in _ROUTINE)


def decision_lines(run: LoopRun, method: str) -> list[str]:
    """The notable events of one method, one readable line each."""
    return [format_loop_event(e) for e in run.runs[method].log.events if is_notable(e)]


def _md_table(header: list[str], rows: list[list[str]]) -> str:
    out = ["| " + " | ".join(header) + " |", "|" + "|".join("---" for _ in header) + "|"]
    out += ["| " + " | ".join(r) + " |" for r in rows]
    return "\n".join(out)


def _pole(s: complex) -> str:
    return f"{s.real:.4g} ± {abs(s.imag):.4g}j" if abs(s.imag) > 0 else f"{s.real:.4g}"


def _orders(poles: np.ndarray, count: int) -> list[complex]:
    kept = poles[poles.imag >= -1e-9]
    return sorted(kept, key=lambda s: (abs(s), s.real))[:count]


def authority_text(settings: dict[str, Any]) -> str:
    """The authority of a design, from its ``settings``: "r = 0.0025 for zeta_1 = 0.05" or "r = 1, given"."""
    r, target = settings.get("r"), settings.get("target_damping")
    if r is None:
        return "r unknown"
    return f"r = {float(r):.3g}" + (f" for zeta_1 = {float(target):.3g}" if target is not None else ", given")


def divergence_lines(st: Study) -> list[str]:
    """One line per method whose run diverged: when, in which configuration, what followed."""
    out = []
    for method, rows in st.results.items():
        diverged = [r for r in rows if r.diverged]
        if not diverged:
            continue
        first = diverged[0]
        later = len(diverged) - 1
        out.append(f"{method}: diverged at t = {first.diverged_at_s:.4g} s on {first.true_form} (configuration "
                   f"{first.index}); the simulation stopped there"
                   + ("" if not later else ", and the later configuration was not reached" if later == 1 else
                      f", and the {later} later configurations were not reached"))
    return out


def _setting(value: Any) -> str:
    return value if isinstance(value, str) else f"{value:g}"


def report_markdown(st: Study, figures: list[str], note: str = "") -> str:
    """report.md: the comparison, then per change the gains, eigenvalues and damping (Tables 1-3)."""
    run: LoopRun = st.run
    s = run.scenario
    c = s.controller
    lines = [f"# Loop study: {s.name}", "", s.description, "",
             f"Knowledge file: `{run.loaded.kb.path}`.  Controller: {c.sensing}, "
             f"{run.initial.G.shape[0]} input(s), {run.initial.G.shape[1]} output(s), Q = {c.q}, r = {_setting(c.r)} "
             f"(initial design: {authority_text(run.initial.settings)}), "
             f"sampled at {c.rate_hz:g} Hz{' with a one-sample delay' if c.delay else ''}, redesign latency "
             f"{c.latency_s:g} s.  Structural damping zeta = {s.damping_ratio:g}.  Packets every "
             f"{s.packets.period_s:g} s with {s.packets.noise:.0%} uniform noise.  Plant modes kept below "
             f"{(s.plant.modes_below_hz or 0.45 * c.rate_hz):g} Hz.  CPU time {run.cpu_s:.1f} s.", "",
             "## Comparison", "", "```", comparison_table(st), "```", "",
             *([*divergence_lines(st), ""] if divergence_lines(st) else []),
             "r, target zeta_1: the control weight R = r I of the design whose gain is in the loop at the end of the "
             "configuration, and the first-mode damping that r was chosen for ('-': r given).  GM, DM: that gain's "
             "gain margin [dB] and delay margin [samples beyond the design delay] on its design's evaluation model "
             "(all modes of the design mesh, sampled and delayed; '-': a continuous design).  "
             "Stable: every pole of the sampled loop on the actual plant has re < 0 and the run did not diverge; "
             "'diverged': the loop diverged in the configuration and the simulation stopped, so its settling and "
             "effort read 'diverged' (what the record holds past that point is not physical); 'not reached': the "
             "run had diverged before the configuration began.  "
             "zeta_1: damping ratio of the closed loop's first elastic mode on the actual plant (sampled loop).  "
             "Settling: |tip velocity| below 5% of its peak after the last knock of the configuration ('-': not "
             "within the configuration).  Gain error: Eq. (62) against the gain designed for the true form and "
             "parameters.  Cost +%: how much more the design cost J of Eq. (16) is with the gain than with the ideal gain, "
             "on the true form's design model (inf: the gain does not stabilize it).  Parameter error: mean relative error of EI, rhoA, L and the tip mass and end "
             "springs that the true form has.", ""]
    free_settle = uncontrolled_settling(run)
    for i, cfg in enumerate(s.configuration):
        form = run.forms[i]
        lines += [f"## {i}: {cfg.frame} from t = {cfg.t:g} s", ""]
        if cfg.overrides:
            lines += ["Plant overrides: " + ", ".join(f"{k} = {v}" for k, v in cfg.overrides.items()) + ".", ""]
        methods = list(st.results)
        ideal = run.ideal[i].G
        gain_rows = []
        for (a, b), g in np.ndenumerate(ideal):
            gain_rows.append([f"g{a + 1}{b + 1}", f"{g:.4e}"] + [f"{st.results[m][i].gain[a, b]:.4e}" for m in methods])
        lines += ["Authority of the gain in the loop at the end of the configuration: "
                  + "; ".join(f"{m} {_authority_cell(st.results[m][i])}" for m in methods) + ".", ""]
        lines += [f"Gains (Table 1 layout):", "", _md_table(["G", "ideal"] + methods, gain_rows), ""]
        order_count = 5
        free = _orders(loop_poles(form, None, c.delay), order_count)
        per_method = {m: _orders(st.results[m][i].poles, order_count) for m in methods}
        pole_rows, damp_rows = [], []
        for k in range(order_count):
            pole_rows.append([str(k + 1), _pole(free[k]) if k < len(free) else "-"] +
                             [_pole(per_method[m][k]) if k < len(per_method[m]) else "-" for m in methods])
            damp_rows.append([str(k + 1), _num(-free[k].real / abs(free[k]), ".5f") if k < len(free) else "-"] +
                             [(_num(-p.real / abs(p), ".5f") if (p := per_method[m][k]).real < 0 else "(unstable)")
                              if k < len(per_method[m]) else "-" for m in methods])
        lines += ["Closed-loop eigenvalues on the actual plant [1/s] (Table 2 layout):", "",
                  _md_table(["order", "uncontrolled"] + methods, pole_rows), "",
                  "Closed-loop damping ratios (Table 3 layout):", "",
                  _md_table(["order", "uncontrolled"] + methods, damp_rows), "",
                  f"Uncontrolled settling time: {_num(free_settle[i])} s.", ""]
    energy_rows = _energy_rows(run)
    if energy_rows:
        lines += ["## Energy at the switches", "",
                  _md_table(["t [s]", "from", "to", "method", "before [J]", "carried over [J]", "kept modes [J]"],
                            energy_rows), "",
                  "(velocity: the momentum of the mass both forms share, kept in every admissible direction; "
                  "displacement: the new form's least-energy configuration under the elastic load of the stiffness "
                  "both share; neither can raise the energy; 'diverged': the method's run had diverged before "
                  "the switch)", ""]
    for method in run.methods:
        lines += [f"## Decision log ({method})", "", "```", *decision_lines(run, method), "```", ""]
    if figures:
        lines += ["## Figures", ""] + [f"![{f}]({f})" for f in figures] + [""]
    if note:
        lines += [f"Figures not written: {note}", ""]
    return "\n".join(lines)


def _authority_cell(r: ChangeResult) -> str:
    text = f"r = {_num(r.r)}" + (f" (for zeta_1 = {_num(r.target_damping)})" if r.target_damping is not None else "")
    if r.diverged:
        text += f", diverged at t = {r.diverged_at_s:.4g} s" if r.reached else ", not reached (diverged before)"
    return text


def _energy_rows(run: LoopRun) -> list[list[str]]:
    """Per switch of the plant and method: the energy account, or 'diverged' where the run had stopped."""
    switches = list(zip(run.timeline, run.timeline[1:]))
    rows = []
    for before, after in switches:
        k = round(after.t / run.dt)
        for method in run.methods:
            found = [a for a in run.runs[method].energy if round(a.t / run.dt) == k]
            if found:
                a = found[0]
                rows.append([f"{a.t:g}", a.from_form, a.to_form, method, f"{a.before:.4g}", f"{a.projected:.4g}",
                             f"{a.after:.4g}"])
            else:
                stopped = run.runs[method].diverged_at
                mark = DIVERGED if stopped is not None and stopped < after.t else "-"
                rows.append([f"{after.t:g}", before.frame, after.frame, method, mark, mark, mark])
    return rows


def _figures(st: Study, directory: Path) -> list[str]:
    from cmr_kb.plotting import pyplot, save_report_png

    plt = pyplot(CmrKbError)
    run = st.run
    s = run.scenario
    methods = list(st.results)
    labels = [f"{i}: {c.frame}" for i, c in enumerate(s.configuration)]
    x = np.arange(len(labels))
    width = 0.8 / max(1, len(methods))
    written: list[str] = []
    for name, attr, ylabel in (("parameter_errors.png", "param_error_pct", "mean parameter error [%]"),
                               ("gain_errors.png", "gain_error_pct", "mean gain error [% of ideal], Eq. (62)")):
        fig, ax = plt.subplots(figsize=(7, 3.5))
        for j, m in enumerate(methods):
            ax.bar(x + j * width, [getattr(r, attr) for r in st.results[m]], width, label=m)
        ax.set_xticks(x + width * (len(methods) - 1) / 2, labels)
        ax.set_ylabel(ylabel)
        ax.legend()
        save_report_png(fig, directory, name, written)
    fig, ax = plt.subplots(figsize=(8, 3))
    for m in methods:
        t, h = run.runs[m].h
        ok = np.isfinite(h) & (h > 0)
        ax.semilogy(t[ok], h[ok], ".-", ms=3, lw=0.6, label=m)
    for t_switch in s.switch_times:
        ax.axvline(t_switch, color="k", ls="--", lw=0.8)
    tolerance = run.loaded.kb.monitoring.tolerance
    ax.axhline(tolerance, color="tab:gray", lw=0.8, label=f"tolerance {tolerance:g}")
    ax.set_xlabel("time [s]")
    ax.set_ylabel("h, Eq. (56)")
    ax.set_title("monitoring criterion h: J of each packet against the model in use")
    ax.legend()
    save_report_png(fig, directory, "monitoring_h.png", written)
    shown = [UNCONTROLLED] + methods
    for name, row, ylabel in (("tip_velocity.png", None, "tip velocity [m/s]"),
                              ("control_input.png", -1, "control input (outer actuator)")):
        fig, axes = plt.subplots(len(shown), 1, figsize=(8, 1.8 * len(shown)), sharex=True, squeeze=False)
        for ax, m in zip(axes[:, 0], shown):
            r = run.runs[m]
            y = r.velocity if row is None else r.inputs[row]
            ax.plot(r.t, y, lw=0.6)
            for t_switch in s.switch_times:
                ax.axvline(t_switch, color="k", ls="--", lw=0.8)
            for e in r.epochs[1:]:
                ax.axvline(e.t, color="tab:red", ls=":", lw=1.0)
            ax.set_ylabel(m)
        axes[0, 0].set_title(f"{ylabel}: switches dashed, swaps dotted")
        axes[-1, 0].set_xlabel("time [s]")
        save_report_png(fig, directory, name, written)
    # The plant's energy shows what a switch does to it: a knock adds energy, a switch never does.
    fig, ax = plt.subplots(figsize=(8, 4))
    for m in shown:
        r = run.runs[m]
        ok = np.isfinite(r.plant_energy) & (r.plant_energy > 0)
        ax.semilogy(r.t[ok], r.plant_energy[ok], lw=0.7, label=m)
    for t_switch in s.switch_times:
        ax.axvline(t_switch, color="k", ls="--", lw=0.8)
    for knock in s.disturbance.impulse:
        ax.axvline(knock.t, color="tab:gray", ls=":", lw=0.8)
    ax.set_xlabel("time [s]")
    ax.set_ylabel("plant energy [J]")
    ax.set_title("plant energy, kinetic + potential (kept modes): switches dashed, knocks dotted")
    ax.legend()
    save_report_png(fig, directory, "plant_energy.png", written)
    return written


@dataclass(frozen=True)
class ReportFiles:
    """What ``write_report`` wrote, and why figures are missing if they are."""

    directory: Path
    files: list[str]
    note: str = ""


def write_report(st: Study, directory: str | Path) -> ReportFiles:
    """Write report.md, results.json and (with matplotlib) the PNG figures into ``directory``."""
    directory = Path(directory)
    if directory.exists() and not directory.is_dir():
        raise CmrKbError(f"--report {directory}: exists and is not a directory")
    directory.mkdir(parents=True, exist_ok=True)
    note = ""
    try:
        figures = _figures(st, directory)
    except CmrKbError as exc:
        figures, note = [], str(exc)
    with atomic_output(directory / "results.json") as tmp:
        tmp.write_text(json.dumps(st.to_dict(), indent=2) + "\n", encoding="utf-8")
    with atomic_output(directory / "report.md") as tmp:
        tmp.write_text(report_markdown(st, figures, note), encoding="utf-8")
    return ReportFiles(directory, ["report.md", "results.json", *figures], note)
