"""Outcomes of fault cases: what the loop detected, what it did, and whether its controller stayed stable.

For each fault of a run (one method), :func:`fault_outcomes` reads the method's event log
and measures:

- the loop's own detection: the first event the loop itself wrote about the fault (the
  sensor guard's ``sensor_fault`` and ``sensor_disagree``, the actuator check's ``actuator_limited``, the monitor's refused packet or left-out sensor, the
  rules' decisions, the knowledge watch), never the injector's ``fault`` events;
- the actions that followed (identification, swap, alarm, probe request);
- stability: the largest closed-loop pole magnitude |z| of the sampled loop on the
  actual plant for the gain in effect, at every packet time and at every change (of
  plant, gain, guard mask, fault): the gain in use times the guard's mask times what the
  faulty sensors pass of the dynamics (0 dead, stuck or missing; the drift gain);
- whether the integration diverged.

:func:`fault_table` writes the Markdown table of docs/guides/faults.md.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from cmr_kb.loop.runner import LoopRun, MethodRun
from cmr_kb.loop.simulation import discrete_loop

__all__ = ["FaultOutcome", "fault_outcomes", "fault_table", "max_pole_magnitude"]


@dataclass(frozen=True)
class FaultOutcome:
    """One fault of one run: what happened, as measured."""

    scenario: str
    method: str
    fault: str
    window: str
    detection: str
    delay_s: float | None
    actions: str
    max_pole: float
    max_pole_t: float
    final_pole: float
    rigid_modes: int
    diverged: bool
    events: int


def _times_of_change(run: LoopRun, method: MethodRun) -> list[float]:
    s = run.scenario
    ts = {e["t"] for e in method.log.events if e["type"] == "packet"}
    ts |= (
        {e.t for e in method.epochs}
        | {t for t, _ in method.sensor_mask}
        | {t for t, _, _ in method.applied}
        | {c.t for c in run.timeline}
    )
    for f in s.fault:
        ts.add(f.t)
        if f.t_end is not None:
            ts.add(f.t_end - run.dt)
    ts.add(s.duration - run.dt)
    return sorted(t for t in ts if 0 <= t < s.duration)


def max_pole_magnitude(run: LoopRun, method: str, after: float = 0.0) -> tuple[float, float, float, int]:
    """Largest |z| of the sampled closed loop over the run (gain in effect on the actual plant), the
    time it occurs [s], |z| at the end of the run, and the most rigid-body modes of any plant form
    the run went through; with ``after`` [s], over the loop from that time on."""
    m = run.runs[method]
    times = [ch.t for ch in run.timeline]
    worst, when, last = 0.0, 0.0, 0.0
    rigid = 0
    for t in sorted({after} | {t for t in _times_of_change(run, m) if t >= after}):
        form = run.plant_forms[max(i for i, start in enumerate(times) if start <= t + 1e-12)]
        applied = m.applied_at(t)
        G, a = (None, 0.0) if applied is None else applied
        if G is not None:
            p = form.ss.C.shape[0]
            scale = (run.faults.dynamic_gain(t, p) if run.faults is not None else np.ones(p)) * _mask_at(m, t, p)
            G = np.asarray(G) * scale[None, :]
        z = np.abs(np.linalg.eigvals(discrete_loop(form, G, run.scenario.controller.delay, a)))
        last = float(z.max())
        if last > worst:
            worst, when = last, t
        rigid = max(rigid, int(np.count_nonzero(form.ss.omega < 1e-6 * form.first_elastic_omega)))
    return worst, when, last, rigid


def _mask_at(m: MethodRun, t: float, p: int) -> np.ndarray:
    current = np.ones(p)
    for start, mask in m.sensor_mask:
        if start <= t + 1e-12:
            current = mask
    return current


def _label(f: Any) -> str:
    if f.kind in ("sensor_dropout", "stuck_sensor", "sensor_drift"):
        where = f"output {f.output}" if f.target == "feedback" else f"packet sensor x = {f.x:g} m"
        extra = {
            "sensor_dropout": f" reads {getattr(f, 'reads', '')}",
            "sensor_drift": f" gain {getattr(f, 'rate_per_s', 0):+g}/s",
        }.get(f.kind, "")
        return f"{f.kind}: {where}{extra}"
    if f.kind == "nan_packets":
        return f"nan_packets: {f.fields}"
    if f.kind == "actuator_saturation":
        return f"actuator_saturation: \\|u\\| <= {f.limit:g} N"
    if f.kind == "structural_change":
        return f"structural_change: -> {f.frame}"
    if f.kind == "crack":
        return f"crack: EI x {f.ei_factor:g} over {f.width:g} m at x = {f.x:g} m"
    if f.kind == "knowledge_edit":
        return f"knowledge_edit: {f.edit}" + (f" = {f.value:g}" if f.value is not None else "")
    return f.kind


def _detects(f: Any, e: dict[str, Any]) -> bool:
    kind = e["type"]
    if f.kind in ("sensor_dropout", "stuck_sensor", "sensor_drift"):
        if kind == "sensor_disagree" and f.target == "feedback":
            return f.output in e.get("outputs", ())
        if kind == "sensor_fault":
            return (
                (e.get("output") == f.output)
                if f.target == "feedback"
                else (e.get("x") is not None and abs(e["x"] - f.x) < 1e-9)
            )
        if f.kind == "sensor_drift" and f.target == "packet" and kind == "decision":
            return e.get("kind") in ("beyond_tolerance", "frequency_drift", "hold_outlier")
        return False
    if f.kind == "nan_packets":
        return kind == "packet" and e.get("status") == "bad"
    if f.kind in ("structural_change", "crack", "free_free"):
        return kind == "decision" and e.get("kind") in ("beyond_tolerance", "frequency_drift", "hold_outlier")
    if f.kind == "knowledge_edit":
        return kind == "knowledge_changed"
    if f.kind == "actuator_saturation":
        return kind == "actuator_limited"
    return False


def _describe(e: dict[str, Any]) -> str:
    kind = e["type"]
    if kind == "sensor_fault":
        who = f"output {e['output']}" if "output" in e else f"x = {e['x']:g} m"
        return f"sensor_fault {who} {e['state']}: {e['reason']}"
    if kind == "packet":
        return f"packet refused: {e['reason']}"
    if kind == "sensor_disagree":
        return f"sensor_disagree outputs {e['outputs'][0]}, {e['outputs'][1]}: gain ratio {e['ratio']:.3g}"
    if kind == "actuator_limited":
        return f"actuator_limited actuator {e['actuator']}: {e['reason']}"
    if kind == "knowledge_changed":
        return f"knowledge_changed, valid = {e['valid']}" + (f" ({e['error']})" if e.get("error") else "")
    if kind == "decision":
        h = e.get("details", {}).get("h")
        return f"{e['kind']}" + (f" (h = {h:.3g})" if isinstance(h, float) else "")
    return kind


def _actions(f: Any, events: list[dict[str, Any]], end: float) -> str:
    # A recovery is reported up to 1 s after the window (the guard needs samples to see it).
    window = [
        e
        for e in events
        if f.t - 1e-12 <= e.get("t", -1) <= end + 1e-12
        or (e["type"] in ("sensor_recovered", "sensor_agree") and f.t <= e.get("t", -1) <= end + 1.0)
    ]
    out: list[str] = []
    bad = [e for e in window if e["type"] == "packet" and e.get("status") == "bad"]
    if bad and f.kind == "nan_packets":
        out.append(f"{len(bad)} packets refused")
    for e in window:
        kind = e["type"]
        if kind == "fallback":
            out.append(f"fallback to rate feedback at {e['t']:.2f} s")
        elif kind == "decision" and e.get("kind") in (
            "request_probe",
            "outside_model_space",
            "request_identification",
            "request_parameter_identification",
            "keep_previous_controller",
            "defer_swap",
        ):
            out.append(f"{e['kind']} at {e['t']:.2f} s")
        elif kind == "identification":
            out.append(f"identified {e['model']} (J = {e['J']:.3g}, match = {e['match']}) at {e['t']:.2f} s")
        elif kind == "gain_active":
            out.append(f"gain for {e['model']} active at {e['t']:.2f} s")
        elif kind == "sensor_agree" and _detects(f, {**e, "type": "sensor_disagree"}):
            out.append(f"pair agrees again at {e['t']:.2f} s (ratio {e['ratio']:.3g})")
        elif kind == "sensor_recovered":
            who = f"output {e['output']}" if "output" in e else f"x = {e['x']:g} m"
            if _detects(f, {**e, "type": "sensor_fault"}):
                out.append(f"{who} back at {e['t']:.2f} s")
        elif (
            kind == "fault" and e.get("phase") == "end" and "saturated_samples" in e and f.kind == "actuator_saturation"
        ):
            out.append(
                f"saturated {e['saturated_samples']} of {e['samples']} samples, peak command "
                f"{e['peak_commanded']:.3g} N"
            )
        elif kind in ("actuator_recovered", "actuator_limited_end") and f.kind == "actuator_saturation":
            state = "still limited at the end" if kind == "actuator_limited_end" else f"recovered at {e['t']:.2f} s"
            out.append(
                f"actuator {e['actuator']} {state}: {e['clipped_samples']} samples clipped, peak command "
                f"{e['peak_commanded']:.3g} N"
            )
        elif kind == "knowledge_changed" and f.kind == "knowledge_edit" and abs(e["t"] - f.t) < 0.5:
            out.append("kept the loaded knowledge")
    seen: list[str] = []
    for a in out:
        if a not in seen:
            seen.append(a)
    return "; ".join(seen) if seen else "none"


def fault_outcomes(run: LoopRun, method: str = "cmr") -> list[FaultOutcome]:
    """One outcome per fault of the scenario, for ``method``'s run."""
    s = run.scenario
    m = run.runs[method]
    events = list(m.log.events)
    worst, when, last, rigid = max_pole_magnitude(run, method)
    diverged = any(e["type"] == "diverged" for e in events) or not bool(np.all(np.isfinite(m.velocity)))
    out = []
    for f in s.fault:
        end = f.t_end if f.t_end is not None else s.duration
        window = f"{f.t:g}-{end:g} s"
        detection, delay = "not detected", None
        # Each fault's detection: the first loop event about it from its start on (the next fault
        # of the same family may start later).
        for e in events:
            if e["type"] in ("fault",) or e.get("t", -1) < f.t - 1e-12:
                continue
            if _detects(f, e):
                detection, delay = f"{_describe(e)} at {e['t']:.3f} s", e["t"] - f.t
                break
        out.append(
            FaultOutcome(
                s.name,
                method,
                _label(f),
                window,
                detection,
                delay,
                _actions(f, events, end if f.t_end is not None else s.duration),
                worst,
                when,
                last,
                rigid,
                diverged,
                m.log.written,
            )
        )
    return out


def fault_table(outcomes: list[FaultOutcome]) -> str:
    """The Markdown table of fault cases and their outcomes."""
    rows = [
        "| Case | Fault (window) | Loop's own detection | What followed | max \\|z\\| (at t) | \\|z\\| at end | "
        "Diverged |",
        "|---|---|---|---|---|---|---|",
    ]
    for o in outcomes:
        pole = f"{o.max_pole:.4f} ({o.max_pole_t:.2f} s) | {o.final_pole:.4f}" + (
            f" ({o.rigid_modes} rigid-body modes)" if o.rigid_modes else ""
        )
        detection = o.detection.replace("|", "\\|")
        rows.append(
            f"| {o.scenario.removeprefix('fault_')} | {o.fault} ({o.window}) | {detection} | "
            f"{o.actions.replace('|', chr(92) + '|')} | {pole} | {'yes' if o.diverged else 'no'} |"
        )
    return "\n".join(rows) + "\n"
