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
from cmr_kb.loop.runner import UNCONTROLLED, LoopRun, input_unit
from cmr_kb.loop.simulation import loop_poles
from cmr_kb.loop.study import ChangeResult, Study, gain_used, uncontrolled_settling
from cmr_kb.loop.verdict import VERDICT_TITLE, verdict, verdict_legend, verdict_summary, verdict_table

__all__ = [
    "comparison_table",
    "comparison_legend",
    "decision_lines",
    "packet_log_lines",
    "decision_counts",
    "decision_summary",
    "identified_cell",
    "r_unit",
    "verdict_section",
    "results_document",
    "format_loop_event",
    "is_notable",
    "write_report",
    "report_markdown",
    "FIGURES",
    "ReportFiles",
    "stability_mark",
    "authority_text",
    "divergence_lines",
    "DIVERGED",
    "NOT_REACHED",
]

#: PNG files a report writes (with matplotlib).
FIGURES = (
    "parameter_errors.png",
    "gain_errors.png",
    "monitoring_h.png",
    "tip_velocity.png",
    "control_input.png",
    "plant_energy.png",
)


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


def r_unit(q: str, sensing: str) -> str:
    """The unit of the control weight r (R = r I): energy per input squared for the energy weight
    (z'Qz is the plant's energy [J]), Q's own units per input squared otherwise."""
    u = input_unit(sensing)
    per = f"{u}^2" if " " not in u else f"({u})^2"
    return f"J/{per}" if q == "energy" else f"Q/{per}"


def identified_cell(r: ChangeResult, epsilon: float) -> str:
    """The identified form; with "no match (J > epsilon)" where the last identification matched none."""
    if r.match is False and r.identified_J is not None:
        return f"{r.identified_form}, no match (J {_num(r.identified_J)} > {epsilon:g})"
    return r.identified_form


def comparison_table(st: Study) -> str:
    """One row per change and method, as plain text, every header with its unit (:func:`comparison_legend`)."""
    s = st.run.scenario
    u = input_unit(s.controller.sensing)
    epsilon = st.run.loaded.kb.header.epsilon
    header = [
        "t [s]",
        "true form",
        "method",
        "identified",
        "alarm",
        "gain used",
        f"r [{r_unit(s.controller.q, s.controller.sensing)}]",
        "target zeta_1 [1]",
        "GM [dB]",
        "DM [samples]",
        "param err [%]",
        "gain err [% of ideal]",
        "cost [% above ideal J]",
        "stable",
        "zeta_1 [1]",
        "settle [s]",
        "energy end [J]",
        f"peak u [{u}]",
        f"rms u [{u}]",
        "swap/retune delay [s]",
    ]
    rows = []
    for i in range(len(s.configuration)):
        for method, results in st.results.items():
            r = results[i]
            rows.append(
                [
                    f"{r.t:g}",
                    r.true_form,
                    method,
                    identified_cell(r, epsilon),
                    r.alarm or "-",
                    r.gain_used,
                    _num(r.r),
                    _num(r.target_damping),
                    _num(r.gain_margin_db, ".1f"),
                    _num(r.delay_margin_samples, ".2f"),
                    _num(r.param_error_pct),
                    _num(r.gain_error_pct),
                    _num(r.cost_increase_pct),
                    stability_mark(r),
                    _num(r.first_mode_damping, ".4f"),
                    _after_divergence(r, r.settling_time_s),
                    _after_divergence(r, r.energy_end_j),
                    _after_divergence(r, r.peak_input),
                    _after_divergence(r, r.rms_input),
                    _num(r.swap_delay_s),
                ]
            )
    widths = [max(len(h), *(len(r[j]) for r in rows)) for j, h in enumerate(header)]
    lines = ["  ".join(h.ljust(w) for h, w in zip(header, widths)).rstrip()]
    lines.append("  ".join("-" * w for w in widths))
    lines += ["  ".join(c.ljust(w) for c, w in zip(r, widths)).rstrip() for r in rows]
    return "\n".join(lines)


def comparison_legend(st: Study) -> list[str]:
    """What the comparison table's columns say, one line each (printed under it)."""
    epsilon = st.run.loaded.kb.header.epsilon
    return [
        "identified: the form of the configuration's last identification (the model in use where none ran); "
        f"'no match': its J of Eq. (56) is above epsilon = {epsilon:g}, so no model of the space matches.",
        "alarm: the last alarm the rules raised in the configuration (outside_model_space: no model within epsilon, "
        "the controller in use kept); gain used: the gain in the loop at the configuration's end (the X design, the "
        "rate-feedback fallback from it, or off).",
        "r, target zeta_1: the control weight R = r I of the design whose gain is in the loop and the first-mode "
        "damping that r was chosen for ('-': r given).  GM, DM: that gain's gain margin [dB] and delay margin "
        "[samples beyond the design delay] on its design's evaluation model ('-': a continuous design).",
        "param err: mean relative error of EI, rhoA, L and the tip mass and end springs, a slot only the plant or only "
        "the model has counting 100%.  gain err: Eq. (62) against the gain designed for the true form and parameters.  "
        "cost: how much more J of Eq. (16) is with the gain than with that ideal gain, on the true form's design model "
        "(inf: the gain does not stabilize it).",
        "stable: every pole of the sampled loop on the actual plant has re < 0 and the run did not diverge; "
        "'diverged': it diverged in the configuration (settling, energy and input then read 'diverged'); "
        "'not reached': it had diverged before.  zeta_1: damping ratio of the closed loop's first elastic mode on "
        "the actual plant.",
        "settle: |tip velocity| below 5% of its peak after the configuration's last knock ('-': not within the "
        "configuration).  energy end: kinetic + potential energy of the kept modes at the configuration's end.  "
        "peak u, rms u: largest |u| and RMS of |u| over the configuration.  swap/retune delay: from the change to the "
        "first new gain in the loop (a swap or a retune).",
    ]


def format_loop_event(event: dict[str, Any]) -> str:
    """One readable line for an event of the loop (switches, knocks, gains taking effect, rules)."""
    from cmr_kb.rules import format_event

    kind = event.get("type")
    stamp = f"t={event.get('t', 0.0):9.3f}s "
    if kind == "switch":
        # The same form at other parameters is a change of parameters, not of form.
        change = (
            f"plant changes form: {event['from']} -> {event['to']}"
            if event["from"] != event["to"]
            else f"plant changes parameters, same form {event['to']} ("
            + ", ".join(f"{k} = {v}" for k, v in (event.get("overrides") or {}).items())
            + ")"
        )
        return (
            f"{stamp}{change}; energy {event['energy_before_j']:.3g} J "
            f"before, {event['energy_projected_j']:.3g} J after the carry-over, {event['energy_after_j']:.3g} J "
            f"in the simulated modes"
        )
    if kind == "impulse":
        return f"{stamp}knock: {event['amplitude']:g} N s at x = {event['x']:g} m"
    if kind == "gain_active":
        return f"{stamp}gain for {event['model']} in the loop (decided at t = {event['decided']:g} s)"
    if kind == "no_packet":
        return f"{stamp}no packet from the sensor window: {event['reason']}"
    if kind == "diverged":
        why = f" ({event['reason']})" if event.get("reason") else ""
        return f"{stamp}the loop diverged{why}; the simulation stops here"
    if kind == "fallback":
        return f"{stamp}fallback to rate feedback from the {event.get('model')} gain: {event.get('reason')}"
    if kind == "controller_off":
        return f"{stamp}feedback switched off (the divergence watch); the {event.get('model')} gain is out"
    if kind == "decision" and event.get("kind") == "outside_model_space":
        details = event.get("details") or {}
        J = details.get("J")
        kept = (
            "the controller in use is kept"
            if details.get("action") == "keep"
            else f"a controller is designed for {details.get('model')}, with a warning"
        )
        return (
            f"{stamp}ALARM outside_model_space: no model within epsilon (best {details.get('model')}, "
            f"J = {_num(J) if isinstance(J, (int, float)) else J}); {kept}"
        )
    return format_event(event).split("\n")[0]


#: Decisions taken on every packet, left out of the readable log.
_ROUTINE = ("healthy", "beyond_tolerance", "clear_suspicion", "hold_suspicion")


def is_notable(event: dict[str, Any]) -> bool:
    """An event worth reading: switches, identifications, designs, swaps, gains in the loop; not routine packets."""
    if event["type"] in ("packet", "impulse"):
        return False
    return not (event["type"] == "decision" and event.get("kind") in _ROUTINE)


def _gain_note(run: LoopRun, method: str, t: float) -> str:
    """ "; gain in the loop: ..." at time ``t`` [s] of a method's run (what an alarm leaves acting)."""
    mrun = run.runs[method]
    epoch = mrun.epoch_at(t)
    applied = mrun.applied_at(t)
    if epoch.G is None:
        return ""
    return f"; gain in the loop: {gain_used(epoch, epoch.G if applied is None else applied[0])}"


def _line(run: LoopRun, method: str, event: dict[str, Any]) -> str:
    line = format_loop_event(event)
    if event["type"] == "decision" and isinstance(event.get("details"), dict) and event["details"].get("alarm"):
        line += _gain_note(run, method, float(event["t"]))
    return line


def decision_lines(run: LoopRun, method: str) -> list[str]:
    """The notable events of one method, one readable line each; an alarm names the gain left in the loop."""
    return [_line(run, method, e) for e in run.runs[method].log.events if is_notable(e)]


def packet_log_lines(run: LoopRun, method: str) -> list[str]:
    """Every event of one method, packet by packet: each packet's h and status, then what the
    monitor decided on it (the routine decisions too) and what followed (the latest events the
    run's log keeps: :class:`cmr_kb.rules.EventLog`)."""
    return [_line(run, method, e) for e in run.runs[method].log.events]


def decision_counts(run: LoopRun, method: str) -> dict[str, int]:
    """How often the monitor of one method decided each kind (decision events), in the order first seen."""
    counts: dict[str, int] = {}
    for e in run.runs[method].log.events:
        if e["type"] == "decision":
            kind = str(e.get("kind"))
            counts[kind] = counts.get(kind, 0) + 1
    return counts


def decision_summary(run: LoopRun, method: str) -> str:
    """One line of what a method's monitor decided: packets (ok, bad), identifications (matched or
    not), swaps, retunes, alarms, and the count of each decision kind."""
    events = run.runs[method].log.events
    packets = [e for e in events if e["type"] == "packet"]
    bad = sum(e.get("status") != "ok" for e in packets)
    idents = [e for e in events if e["type"] == "identification"]
    matched = sum(bool(e.get("match")) for e in idents)
    count = {k: sum(e["type"] == k for e in events) for k in ("swap", "retune", "fallback", "controller_off")}
    alarms = sum(
        e["type"] == "decision" and isinstance(e.get("details"), dict) and bool(e["details"].get("alarm"))
        for e in events
    )
    kinds = decision_counts(run, method)
    parts = [
        f"{len(packets)} packets ({bad} bad)",
        f"{len(idents)} identifications ({matched} matched)",
        f"{count['swap']} swaps",
        f"{count['retune']} retunes",
        f"{alarms} alarms",
    ]
    if count["fallback"]:
        parts.append(f"{count['fallback']} rate-feedback fallbacks")
    if count["controller_off"]:
        parts.append(f"{count['controller_off']} feedback switch-offs")
    decided = ", ".join(f"{k} {n}" for k, n in kinds.items()) or "none"
    return f"{method}: " + ", ".join(parts) + f"; decisions: {decided}"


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
        out.append(
            f"{method}: diverged at t = {first.diverged_at_s:.4g} s on {first.true_form} (configuration "
            f"{first.index}); the simulation stopped there"
            + (
                ""
                if not later
                else ", and the later configuration was not reached"
                if later == 1
                else f", and the {later} later configurations were not reached"
            )
        )
    return out


def _setting(value: Any) -> str:
    return value if isinstance(value, str) else f"{value:g}"


def report_markdown(st: Study, figures: list[str], note: str = "") -> str:
    """report.md: the comparison, then per change the gains, eigenvalues and damping (Tables 1-3)."""
    run: LoopRun = st.run
    s = run.scenario
    c = s.controller
    lines = [
        f"# Loop study: {s.name}",
        "",
        s.description,
        "",
        f"Knowledge file: `{run.loaded.kb.path}`.  Controller: {c.sensing}, "
        f"{run.initial.G.shape[0]} input(s), {run.initial.G.shape[1]} output(s), Q = {c.q}, r = {_setting(c.r)} "
        f"(initial design: {authority_text(run.initial.settings)}), "
        f"sampled at {c.rate_hz:g} Hz{' with a one-sample delay' if c.delay else ''}, redesign latency "
        f"{c.latency_s:g} s.  Structural damping zeta = {s.damping_ratio:g}.  Packets every "
        f"{s.packets.period_s:g} s with {s.packets.noise:.0%} uniform noise.  Plant modes kept below "
        f"{(s.plant.modes_below_hz or 0.45 * c.rate_hz):g} Hz.  CPU time {run.cpu_s:.1f} s.",
        "",
        "## Comparison",
        "",
        "```",
        comparison_table(st),
        "```",
        "",
        *([*divergence_lines(st), ""] if divergence_lines(st) else []),
        *(f"- {line}" for line in comparison_legend(st)),
        "",
        *verdict_section(st),
        "",
    ]
    free_settle = uncontrolled_settling(run)
    for i, cfg in enumerate(s.configuration):
        form = run.forms[i]
        lines += [f"## {i}: {cfg.form_name} from t = {cfg.t:g} s", ""]
        if cfg.overrides:
            lines += ["Plant overrides: " + ", ".join(f"{k} = {v}" for k, v in cfg.overrides.items()) + ".", ""]
        methods = list(st.results)
        ideal = run.ideal[i].G
        gain_rows = []
        for (a, b), g in np.ndenumerate(ideal):
            gain_rows.append([f"g{a + 1}{b + 1}", f"{g:.4e}"] + [f"{st.results[m][i].gain[a, b]:.4e}" for m in methods])
        lines += [
            "Authority of the gain in the loop at the end of the configuration: "
            + "; ".join(f"{m} {_authority_cell(st.results[m][i])}" for m in methods)
            + ".",
            "",
        ]
        lines += ["Gains (Table 1 layout):", "", _md_table(["G", "ideal"] + methods, gain_rows), ""]
        order_count = 5
        free = _orders(loop_poles(form, None, c.delay), order_count)
        per_method = {m: _orders(st.results[m][i].poles, order_count) for m in methods}
        pole_rows, damp_rows = [], []
        for k in range(order_count):
            pole_rows.append(
                [str(k + 1), _pole(free[k]) if k < len(free) else "-"]
                + [_pole(per_method[m][k]) if k < len(per_method[m]) else "-" for m in methods]
            )
            damp_rows.append(
                [str(k + 1), _num(-free[k].real / abs(free[k]), ".5f") if k < len(free) else "-"]
                + [
                    (_num(-p.real / abs(p), ".5f") if (p := per_method[m][k]).real < 0 else "(unstable)")
                    if k < len(per_method[m])
                    else "-"
                    for m in methods
                ]
            )
        lines += [
            "Closed-loop eigenvalues on the actual plant [1/s] (Table 2 layout):",
            "",
            _md_table(["order", "uncontrolled"] + methods, pole_rows),
            "",
            "Closed-loop damping ratios (Table 3 layout):",
            "",
            _md_table(["order", "uncontrolled"] + methods, damp_rows),
            "",
            f"Uncontrolled settling time: {_num(free_settle[i])} s.",
            "",
        ]
    energy_rows = _energy_rows(run)
    if energy_rows:
        lines += [
            "## Energy at the switches",
            "",
            _md_table(
                ["t [s]", "from", "to", "method", "before [J]", "carried over [J]", "kept modes [J]"], energy_rows
            ),
            "",
            "(velocity: the momentum of the mass both forms share, kept in every admissible direction; "
            "displacement: the new form's least-energy configuration under the elastic load of the stiffness "
            "both share; neither can raise the energy; 'diverged': the method's run had diverged before "
            "the switch)",
            "",
        ]
    for method in run.methods:
        lines += [f"## Decision log ({method})", "", "```", *decision_lines(run, method), "```", ""]
    if figures:
        lines += ["## Figures", ""] + [f"![{f}]({f})" for f in figures] + [""]
    if note:
        lines += [f"Figures not written: {note}", ""]
    return "\n".join(lines)


def results_document(st: Study) -> dict[str, Any]:
    """The ``run --json`` document and results.json: ``{"scenario", "methods": {name: {"changes": [...]}},
    "verdict": [...]}``, the verdict one entry per configuration (:meth:`cmr_kb.loop.verdict.ChangeVerdict.to_dict`)."""
    return {**st.to_dict(), "verdict": [v.to_dict() for v in verdict(st)]}


def verdict_section(st: Study) -> list[str]:
    """report.md's verdict: who wins each metric in each configuration, by how much, and the legend."""
    verdicts = verdict(st)
    return [
        "## Verdict",
        "",
        VERDICT_TITLE + ".",
        "",
        "```",
        verdict_table(verdicts),
        "```",
        "",
        verdict_summary(verdicts) + ".",
        "",
        *(f"- {line}" for line in verdict_legend(st.run.dt)),
    ]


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
                rows.append(
                    [
                        f"{a.t:g}",
                        a.from_form,
                        a.to_form,
                        method,
                        f"{a.before:.4g}",
                        f"{a.projected:.4g}",
                        f"{a.after:.4g}",
                    ]
                )
            else:
                stopped = run.runs[method].diverged_at
                mark = DIVERGED if stopped is not None and stopped < after.t else "-"
                rows.append([f"{after.t:g}", before.frame, after.frame, method, mark, mark, mark])
    return rows


#: The window [s] of the moving RMS drawn over the tip velocity: several periods of the first
#: mode of every shipped form (2.5-10 Hz), short against a configuration (12 s).
RMS_WINDOW_S = 0.5


def moving_rms(x: np.ndarray, window: int) -> np.ndarray:
    """The RMS of ``x`` over the last ``window`` samples (fewer at the start), NaN where x is."""
    x2 = np.where(np.isfinite(x), x, np.nan) ** 2
    c = np.concatenate([[0.0], np.cumsum(np.nan_to_num(x2))])
    n = np.arange(1, len(x) + 1)
    lo = np.maximum(n - window, 0)
    out = np.sqrt((c[n] - c[lo]) / (n - lo))
    out[~np.isfinite(x)] = np.nan
    return out


def _figures(st: Study, directory: Path) -> list[str]:
    from cmr_kb.plotting import pyplot, save_report_png

    plt = pyplot(CmrKbError)
    run = st.run
    s = run.scenario
    methods = list(st.results)
    labels = [f"{i}: {c.form_name}" for i, c in enumerate(s.configuration)]
    x = np.arange(len(labels))
    width = 0.8 / max(1, len(methods))
    written: list[str] = []
    for name, attr, ylabel in (
        ("parameter_errors.png", "param_error_pct", "mean parameter error [%]"),
        ("gain_errors.png", "gain_error_pct", "mean gain error [% of ideal], Eq. (62)"),
    ):
        fig, ax = plt.subplots(figsize=(7, 3.5))
        for j, m in enumerate(methods):
            ax.bar(x + j * width, [getattr(r, attr) for r in st.results[m]], width, label=m)
        ax.set_xticks(x + width * (len(methods) - 1) / 2, labels)
        ax.set_ylabel(ylabel)
        ax.legend()
        save_report_png(fig, directory, name, written)
    # One panel per method, on shared axes: before the first change the methods see the same
    # packets and the same model, and overlaid their h would hide each other.
    fig, axes = plt.subplots(
        len(methods), 1, figsize=(8, 1.6 + 1.2 * len(methods)), sharex=True, sharey=True, squeeze=False
    )
    tolerance = run.loaded.kb.monitoring.tolerance
    for k, (ax, m) in enumerate(zip(axes[:, 0], methods)):
        t, h = run.runs[m].h
        ok = np.isfinite(h) & (h > 0)
        ax.semilogy(t[ok], h[ok], ".-", ms=3, lw=0.6, color=f"C{k}", label=m)
        for t_switch in s.switch_times:
            ax.axvline(t_switch, color="k", ls="--", lw=0.8)
        ax.axhline(tolerance, color="tab:gray", lw=0.8)
        ax.set_ylabel(f"{m}\nh [1]")
    axes[0, 0].set_title(
        f"monitoring criterion h, Eq. (56): J of each packet against the model in use "
        f"(grey: tolerance {tolerance:g}; switches dashed)",
        fontsize=9,
    )
    axes[-1, 0].set_xlabel("time [s]")
    save_report_png(fig, directory, "monitoring_h.png", written)
    shown = [UNCONTROLLED] + methods
    colors = {m: ("tab:gray" if m == UNCONTROLLED else f"C{k}") for k, m in enumerate(shown, start=-1)}
    # Methods that act alike (all of them before the first change) overlap: the line style tells them apart.
    styles = {m: ("-", "--", "-.", ":")[k % 4] for k, m in enumerate(shown)}
    starts = [c.t for c in s.configuration]
    ends = starts[1:] + [s.duration]
    window = max(1, round(RMS_WINDOW_S / run.dt))
    # Tip velocity: the methods overlaid, one panel per configuration, each with its moving RMS
    # (the envelope, over RMS_WINDOW_S) drawn over the signal.
    fig, axes = plt.subplots(len(labels), 1, figsize=(8, 1.9 * len(labels) + 0.6), squeeze=False)
    for ax, label, start, end in zip(axes[:, 0], labels, starts, ends):
        for m in shown:
            r = run.runs[m]
            sel = (r.t >= start) & (r.t < end)
            if not np.any(sel):
                continue
            v = r.velocity[sel]
            ax.plot(r.t[sel], v, lw=0.4, alpha=0.35, color=colors[m])
            ax.plot(r.t[sel], moving_rms(v, window), lw=1.4, color=colors[m], ls=styles[m], label=m)
        for e in (e for m in methods for e in run.runs[m].epochs[1:] if start <= e.t < end):
            ax.axvline(e.t, color="tab:red", ls=":", lw=0.8)
        ax.set_ylabel(f"{label}\n[m/s]")
    axes[0, 0].set_title(
        f"tip velocity [m/s], thin, and its RMS over {RMS_WINDOW_S:g} s, thick; gain changes dotted", fontsize=9
    )
    axes[0, 0].legend(fontsize=7, ncol=len(shown), loc="upper right")
    axes[-1, 0].set_xlabel("time [s]")
    save_report_png(fig, directory, "tip_velocity.png", written)
    # Control input per method, with the actuator's limit where the scenario has one.
    limits = [f.limit for f in s.fault if f.kind == "actuator_saturation"]
    u = input_unit(s.controller.sensing)
    fig, axes = plt.subplots(len(methods), 1, figsize=(8, 1.8 * len(methods) + 0.4), sharex=True, squeeze=False)
    for k, (ax, m) in enumerate(zip(axes[:, 0], methods)):
        r = run.runs[m]
        ax.plot(r.t, r.inputs[-1], lw=0.6, color=f"C{k}")
        for limit in limits:
            ax.axhline(limit, color="tab:red", ls="--", lw=0.8)
            ax.axhline(-limit, color="tab:red", ls="--", lw=0.8)
        for t_switch in s.switch_times:
            ax.axvline(t_switch, color="k", ls="--", lw=0.8)
        for e in r.epochs[1:]:
            ax.axvline(e.t, color="tab:red", ls=":", lw=1.0)
        ax.set_ylabel(f"{m}\n[{u}]")
    limit_note = (
        f"actuator limit +-{', '.join(f'{x:g}' for x in limits)} {u} dashed red"
        if limits
        else "no actuator limit in the scenario"
    )
    axes[0, 0].set_title(
        f"control input, outer actuator [{u}]: {limit_note}; switches dashed, gain changes dotted", fontsize=9
    )
    axes[-1, 0].set_xlabel("time [s]")
    save_report_png(fig, directory, "control_input.png", written)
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
        tmp.write_text(json.dumps(results_document(st), indent=2) + "\n", encoding="utf-8")
    with atomic_output(directory / "report.md") as tmp:
        tmp.write_text(report_markdown(st, figures, note), encoding="utf-8")
    return ReportFiles(directory, ["report.md", "results.json", *figures], note)
