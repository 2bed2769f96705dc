"""Campaign summaries: per grid point, proportions with binomial intervals, rates with Poisson
intervals, error distributions; the table, report.md and its plots.

Intervals are at 95%.  Accuracy: Wilson's score interval (scipy's ``binomtest``),
which keeps its coverage near 0 and 1 where the normal approximation fails (an
accuracy of 50/50 would get a zero-width interval).  False alarms per hour: the
exact (Garwood) Poisson interval on the count, over the hours monitored.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from cmr_kb.campaign.spec import LoadedCampaign
from cmr_kb.errors import CmrKbError

__all__ = [
    "SummaryRow",
    "summarize",
    "summary_table",
    "wilson_interval",
    "poisson_rate_interval",
    "write_campaign_report",
    "CLAIMS",
    "claim_holds",
]

CONFIDENCE = 0.95


def wilson_interval(successes: int, trials: int, confidence: float = CONFIDENCE) -> tuple[float, float]:
    """Wilson score interval of a binomial proportion (``successes`` of ``trials``)."""
    from scipy.stats import binomtest

    ci = binomtest(successes, trials).proportion_ci(confidence_level=confidence, method="wilson")
    return float(ci.low), float(ci.high)


def poisson_rate_interval(count: int, exposure: float, confidence: float = CONFIDENCE) -> tuple[float, float]:
    """Exact (Garwood) interval of a Poisson rate: ``count`` events over ``exposure`` (e.g. hours)."""
    from scipy.stats import chi2

    a = 1.0 - confidence
    low = 0.0 if count == 0 else float(chi2.ppf(a / 2, 2 * count)) / 2
    high = float(chi2.ppf(1 - a / 2, 2 * count + 2)) / 2
    return low / exposure, high / exposure


@dataclass
class SummaryRow:
    """One grid point (or grid point and method, in a loop study): its conditions and figures."""

    conditions: dict[str, Any]
    trials: int
    failed: int
    figures: dict[str, Any]

    def to_dict(self) -> dict[str, Any]:
        return {**self.conditions, "trials": self.trials, "failed": self.failed, **self.figures}


def _pct(values: list[float], q: float) -> float | None:
    return float(np.percentile(np.abs(values), q)) if values else None


def _identification(ok: list[dict[str, Any]]) -> dict[str, Any]:
    n = len(ok)
    k = sum(1 for r in ok if r["correct"])
    low, high = wilson_interval(k, n) if n else (None, None)
    ambiguous = sum(
        1
        for r in ok
        if not r["correct"] and r.get("J_true") is not None and r["J"] is not None and r["J_true"] >= r["J"]
    )
    matched = sum(1 for r in ok if r["match"])
    return {
        "accuracy": k / n if n else None,
        "accuracy_low": low,
        "accuracy_high": high,
        "wrong": n - k,
        "matched": matched / n if n else None,
        "wrong_but_truth_no_better": ambiguous,
        "J": float(np.mean([r["J"] for r in ok if r["J"] is not None])) if n else None,
        "evaluations": float(np.mean([r["evaluations"] for r in ok])) if n else None,
    }


def _false_alarm(ok: list[dict[str, Any]]) -> dict[str, Any]:
    hours = sum(r["hours"] for r in ok)
    alarms = sum(r["alarms"] for r in ok)
    swaps = sum(r["swaps"] for r in ok)
    packets = sum(r["packets"] for r in ok)
    low, high = poisson_rate_interval(alarms, hours) if hours else (None, None)
    return {
        "hours": hours,
        "alarms": alarms,
        "alarms_per_hour": alarms / hours if hours else None,
        "alarms_per_hour_low": low,
        "alarms_per_hour_high": high,
        "swaps_per_hour": swaps / hours if hours else None,
        "beyond_tolerance": sum(r["beyond_tolerance"] for r in ok) / packets if packets else None,
    }


def _parameters(ok: list[dict[str, Any]]) -> dict[str, Any]:
    right = [r for r in ok if r["correct"]]
    n = len(ok)
    k = len(right)
    low, high = wilson_interval(k, n) if n else (None, None)
    out: dict[str, Any] = {"accuracy": k / n if n else None, "accuracy_low": low, "accuracy_high": high}
    for name in ("EI_error_pct", "rhoA_error_pct", "wave_speed_error_pct"):
        values = [r[name] for r in right if r[name] is not None]
        out[f"{name}_median_abs"] = _pct(values, 50)
        out[f"{name}_p95_abs"] = _pct(values, 95)
    return out


def _loop(ok: list[dict[str, Any]], method: str) -> dict[str, Any]:
    rows = [r[method] for r in ok if method in r]
    out: dict[str, Any] = {}
    for name in ("first_mode_damping", "gain_error_pct", "param_error_pct"):
        values = [r[name] for r in rows if r[name] is not None]
        out[name] = float(np.mean(values)) if values else None
        out[f"{name}_std"] = float(np.std(values, ddof=1)) if len(values) > 1 else None
    out["stable"] = sum(1 for r in rows if r["stable"]) / len(rows) if rows else None
    return out


#: What each claim of a study campaign asks of one configuration of one plant (cmr_kb.campaign.run._study):
#: a design cost, a settling time that is missing counts as infinite (the loop diverged or never
#: settled); a missing damping as minus infinity.
CLAIMS: dict[str, str] = {
    "cmr_stable": "CMR's loop is stable",
    "cmr_cost_below_both": "CMR's design cost on the true form is below EST's and below Fixed's",
    "cmr_damping_at_least_fixed": "CMR's first-mode damping is at least Fixed's",
    "cmr_settles_faster": "CMR settles faster than EST and than Fixed",
    "est_or_fixed_unstable": "EST's or Fixed's loop is unstable",
}


def _or(value: float | None, missing: float) -> float:
    return missing if value is None else float(value)


def claim_holds(claim: str, row: dict[str, Any]) -> bool:
    """Whether ``claim`` (a key of :data:`CLAIMS`) holds on one configuration's results ``row``."""
    cmr, est, fixed = row["cmr"], row["est"], row["fixed"]
    inf = math.inf
    if claim == "cmr_stable":
        return bool(cmr["stable"])
    if claim == "cmr_cost_below_both":
        c = _or(cmr["cost_increase_pct"], inf)
        return c < _or(est["cost_increase_pct"], inf) and c < _or(fixed["cost_increase_pct"], inf)
    if claim == "cmr_damping_at_least_fixed":
        return _or(cmr["first_mode_damping"], -inf) >= _or(fixed["first_mode_damping"], -inf)
    if claim == "cmr_settles_faster":
        c = _or(cmr["settling_time_s"], inf)
        return c < _or(est["settling_time_s"], inf) and c < _or(fixed["settling_time_s"], inf)
    if claim == "est_or_fixed_unstable":
        return not (est["stable"] and fixed["stable"])
    raise CmrKbError(f"unknown claim '{claim}' (claims: {', '.join(CLAIMS)})")


def _claims(rows: list[dict[str, Any]], claims: Sequence[str]) -> dict[str, Any]:
    """Each claim's fraction of ``rows`` with its 95% Wilson interval."""
    n = len(rows)
    out: dict[str, Any] = {"cases": n}
    for claim in claims:
        k = sum(1 for r in rows if claim_holds(claim, r))
        low, high = wilson_interval(k, n) if n else (None, None)
        out[claim], out[f"{claim}_low"], out[f"{claim}_high"] = (k / n if n else None), low, high
    return out


def _study(loaded: LoadedCampaign, ok: list[dict[str, Any]], trials: int, failed: int) -> list[SummaryRow]:
    """A study's claims per configuration after the first (where the methods differ), then pooled
    over those configurations: each (plant, configuration) is one case."""
    claims = loaded.metrics
    count = min((len(r["configurations"]) for r in ok), default=0)
    out = []
    for i in range(1, count):
        cases = [r["configurations"][i] for r in ok]
        label = f"{i}: {cases[0]['form']}"
        out.append(SummaryRow({"configuration": label}, trials, failed, _claims(cases, claims)))
    pooled = [r["configurations"][i] for r in ok for i in range(1, count)]
    out.append(SummaryRow({"configuration": "every change"}, trials, failed, _claims(pooled, claims)))
    return out


def summarize(
    loaded: LoadedCampaign, records: Sequence[dict[str, Any]], by: Sequence[str] | None = None
) -> list[SummaryRow]:
    """One row per grid point (per grid point and method in a loop study), in grid order.

    ``by``: the axes to group on (default every axis); the trials of the other axes pool.
    """
    axes = list(by) if by is not None else list(loaded.axes)
    unknown = [a for a in axes if a not in loaded.axes]
    if unknown:
        raise CmrKbError(f"not an axis of this campaign: {unknown[0]} (axes: {', '.join(loaded.axes)})")

    def point(coordinates: dict[str, Any]) -> str:
        return _point({a: coordinates[a] for a in axes})

    groups: dict[str, list[dict[str, Any]]] = {}
    for r in records:
        groups.setdefault(point(r["coordinates"]), []).append(r)
    rows = []
    seen = set()
    for trial in loaded.trials():
        key = point(dict(trial.coordinates))
        if key in seen or key not in groups:
            continue
        seen.add(key)
        group = groups[key]
        ok = [r["result"] for r in group if r.get("result") is not None]
        failed = len(group) - len(ok)
        conditions = {a: v for a, v in trial.coordinates if a in axes}
        study = loaded.spec.study
        if study == "study":
            rows.extend(_study(loaded, ok, len(group), failed))
            continue
        if study == "loop":
            methods = sorted({m for r in ok for m in r})
            for method in methods:
                rows.append(SummaryRow({**conditions, "method": method}, len(group), failed, _loop(ok, method)))
            continue
        figures = {"identification": _identification, "false-alarm": _false_alarm, "parameters": _parameters}[study](ok)
        rows.append(SummaryRow(conditions, len(group), failed, figures))
    return rows


def _point(coordinates: dict[str, Any]) -> str:
    return "|".join(f"{k}={v}" for k, v in coordinates.items())


def _fmt(value: Any) -> str:
    if value is None:
        return "-"
    if isinstance(value, float):
        if math.isnan(value):
            return "-"
        return f"{value:.3g}"
    return str(value)


#: Per study and metric: the summary columns it shows (value, and its interval where it has one).
_COLUMNS: dict[str, dict[str, list[str]]] = {
    "identification": {
        "accuracy": ["accuracy", "accuracy_low", "accuracy_high", "wrong_but_truth_no_better", "matched"],
        "J": ["J"],
        "evaluations": ["evaluations"],
    },
    "false-alarm": {
        "alarms_per_hour": ["hours", "alarms", "alarms_per_hour", "alarms_per_hour_low", "alarms_per_hour_high"],
        "swaps_per_hour": ["swaps_per_hour"],
        "beyond_tolerance": ["beyond_tolerance"],
    },
    "parameters": {
        "accuracy": ["accuracy", "accuracy_low", "accuracy_high"],
        "EI_error_pct": ["EI_error_pct_median_abs", "EI_error_pct_p95_abs"],
        "rhoA_error_pct": ["rhoA_error_pct_median_abs", "rhoA_error_pct_p95_abs"],
        "wave_speed_error_pct": ["wave_speed_error_pct_median_abs", "wave_speed_error_pct_p95_abs"],
    },
    "loop": {
        "first_mode_damping": ["first_mode_damping", "first_mode_damping_std", "stable"],
        "gain_error_pct": ["gain_error_pct"],
        "param_error_pct": ["param_error_pct"],
    },
    "study": {claim: [claim, f"{claim}_low", f"{claim}_high"] for claim in CLAIMS},
}


def _columns(loaded: LoadedCampaign, rows: Sequence[SummaryRow]) -> tuple[list[str], list[str]]:
    """The condition columns that vary (or are the plant), and the figure columns of the metrics."""
    varying = [
        a
        for a in (rows[0].conditions if rows else {})
        if a in ("frames", "method", "configuration") or len({str(r.conditions[a]) for r in rows}) > 1
    ]
    if rows and not varying:
        varying = list(rows[0].conditions)
    figures = [c for m in loaded.metrics for c in _COLUMNS[loaded.spec.study][m]]
    return varying, figures


def _cells(loaded: LoadedCampaign, rows: Sequence[SummaryRow]) -> tuple[list[str], list[list[str]]]:
    """The summary's header and its rows as text, for the table and for report.md."""
    conditions, figures = _columns(loaded, rows)
    header = conditions + ["trials", "failed"] + figures
    body = [
        [_fmt(r.conditions[c]) for c in conditions]
        + [str(r.trials), str(r.failed)]
        + [_fmt(r.figures.get(f)) for f in figures]
        for r in rows
    ]
    return header, body


def summary_table(loaded: LoadedCampaign, rows: Sequence[SummaryRow]) -> str:
    """The summary as an aligned text table (the command's output)."""
    header, body = _cells(loaded, rows)
    widths = [max(len(h), *(len(b[i]) for b in body)) if body else len(h) for i, h in enumerate(header)]
    lines = ["  ".join(h.ljust(w) for h, w in zip(header, widths))]
    lines += ["  ".join(v.ljust(w) for v, w in zip(b, widths)) for b in body]
    return "\n".join(lines)


def _markdown(loaded: LoadedCampaign, rows: Sequence[SummaryRow]) -> str:
    header, body = _cells(loaded, rows)
    out = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    out += ["| " + " | ".join(cells) + " |" for cells in body]
    return "\n".join(out)


def _series(rows: Sequence[SummaryRow], by: str, x: str = "noise") -> dict[str, list[SummaryRow]]:
    out: dict[str, list[SummaryRow]] = {}
    for r in rows:
        out.setdefault(str(r.conditions.get(by, "")), []).append(r)
    for series in out.values():
        series.sort(key=lambda r: r.conditions[x])
    return out


def _axis_label(axis: str, value: Any) -> str:
    """A grid coordinate as a legend reads it: a long sensor set by its count and reach."""
    if axis == "sensors" and isinstance(value, list):
        if len(value) > 3:
            return f"{len(value)} sensors {min(value):g}-{max(value):g} m"
        return "sensors at " + ", ".join(f"{x:g}" for x in value) + " m"
    return f"{axis} {value}"


#: At most this many curves share a panel of a campaign figure, each with its own marker.
LINES_PER_PANEL = 8
MARKERS = ("o", "s", "^", "v", "D", "P", "X", "*")


def _plot_with_interval(
    ax: Any, rows: list[SummaryRow], value: str, label: str, scale: float = 1.0, marker: str = "o"
) -> None:
    rows = [r for r in rows if r.figures.get(value) is not None]
    if not rows:
        return
    x = [100 * r.conditions["noise"] for r in rows]
    y = np.array([r.figures[value] for r in rows]) * scale
    low = np.array([r.figures[f"{value}_low"] for r in rows]) * scale
    high = np.array([r.figures[f"{value}_high"] for r in rows]) * scale
    ax.errorbar(x, y, yerr=[y - low, high - y], marker=marker, ms=4, capsize=3, lw=1, label=label)


def _figures(
    loaded: LoadedCampaign, rows: Sequence[SummaryRow], directory: Path, records: Sequence[dict[str, Any]]
) -> list[str]:
    from cmr_kb.plotting import pyplot, save_report_png

    plt = pyplot(CmrKbError)
    study = loaded.spec.study
    written: list[str] = []
    if study in ("identification", "parameters"):
        # One curve per plant; where other axes vary too (modes, sensors, search), one per
        # combination of those, every plant pooled.  At most LINES_PER_PANEL curves to a panel.
        others = [a for a in loaded.axes if a not in ("noise", "frames") and len(loaded.axis_values(a)) > 1]
        if others:
            plotted = summarize(loaded, records, by=["noise", *others])
            curves: dict[str, list[SummaryRow]] = {}
            for r in plotted:
                curves.setdefault(", ".join(_axis_label(a, r.conditions[a]) for a in others), []).append(r)
            what = "every plant pooled"
        else:
            curves, what = _series(rows, "frames"), "per plant"
        curve_names = list(curves)
        panels = [curve_names[i : i + LINES_PER_PANEL] for i in range(0, len(curve_names), LINES_PER_PANEL)] or [[]]
        # The legend beside each panel, not over its curves.
        fig, axes = plt.subplots(len(panels), 1, figsize=(12, 3.4 * len(panels) + 0.6), sharex=True, squeeze=False)
        for ax, panel in zip(axes[:, 0], panels):
            for k, name in enumerate(panel):
                series = sorted(curves[name], key=lambda r: r.conditions["noise"])
                _plot_with_interval(ax, series, "accuracy", name, 100.0, marker=MARKERS[k % len(MARKERS)])
            ax.set_ylabel("true form identified [%]")
            ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0)
        fig.subplots_adjust(right=0.62)
        axes[0, 0].set_title(f"identification accuracy, {what} (95% Wilson interval)", fontsize=9)
        axes[-1, 0].set_xlabel("noise [%]")
        save_report_png(fig, directory, "accuracy.png", written)
    if study == "false-alarm":
        fig, ax = plt.subplots(figsize=(8, 4.5))
        for tolerance, series in _series(rows, "tolerance").items():
            _plot_with_interval(ax, series, "alarms_per_hour", f"tolerance {tolerance}")
        ax.set_xlabel("noise [%]")
        ax.set_ylabel("false alarms per hour (95% Poisson interval)")
        ax.legend()
        save_report_png(fig, directory, "false_alarms.png", written)
    if study == "parameters":
        names = ("EI_error_pct", "rhoA_error_pct", "wave_speed_error_pct")
        fig, axes = plt.subplots(1, 3, figsize=(11, 3.8))
        noises = sorted({r["coordinates"]["noise"] for r in records})
        for ax, name in zip(axes, names):
            data = [
                [
                    r["result"][name]
                    for r in records
                    if r.get("result")
                    and r["result"]["correct"]
                    and r["coordinates"]["noise"] == n
                    and r["result"][name] is not None
                ]
                for n in noises
            ]
            ax.boxplot([d if d else [np.nan] for d in data])
            # set_xticks, not boxplot(labels=): renamed tick_labels in matplotlib 3.9, the floor is 3.8.
            ax.set_xticks(range(1, len(noises) + 1), [f"{100 * n:g}" for n in noises])
            ax.set_xlabel("noise [%]")
            ax.set_ylabel(f"{name.replace('_error_pct', '')} error [%]")
        save_report_png(fig, directory, "parameter_errors.png", written)
    if study == "loop":
        fig, ax = plt.subplots(figsize=(8, 4))
        for method, series in _series(rows, "method").items():
            xs = [100 * r.conditions["noise"] for r in series]
            ax.errorbar(
                xs,
                [r.figures["first_mode_damping"] for r in series],
                yerr=[r.figures["first_mode_damping_std"] or 0 for r in series],
                marker="o",
                capsize=3,
                label=method,
            )
        ax.set_xlabel("packet noise [%]")
        ax.set_ylabel("first-mode damping after the changes (mean, std)")
        ax.legend()
        save_report_png(fig, directory, "loop_damping.png", written)
    if study == "study" and rows:
        claims = loaded.metrics
        fig, ax = plt.subplots(figsize=(9, 4.5))
        width = 0.8 / len(rows)
        for j, row in enumerate(rows):
            x = np.arange(len(claims)) - 0.4 + (j + 0.5) * width
            y = np.array([100 * _or(row.figures[c], math.nan) for c in claims])
            low = np.array([100 * _or(row.figures[f"{c}_low"], math.nan) for c in claims])
            high = np.array([100 * _or(row.figures[f"{c}_high"], math.nan) for c in claims])
            ax.errorbar(
                x,
                y,
                yerr=[y - low, high - y],
                fmt="o" if j < len(rows) - 1 else "s",
                ms=4,
                capsize=3,
                lw=1,
                label=str(row.conditions["configuration"]),
            )
        ax.set_xticks(range(len(claims)), [c.replace("_", " ") for c in claims], fontsize=8)
        ax.set_ylim(-2, 102)
        ax.set_ylabel("cases where the claim holds [%] (95% Wilson interval)")
        ax.set_title(f"{len(records)} random plants, spread +-{100 * loaded.spec.plants.spread:g} %", fontsize=9)
        ax.legend(fontsize=7, title="configuration", title_fontsize=7)
        save_report_png(fig, directory, "study_claims.png", written)
    return written


def write_campaign_report(
    loaded: LoadedCampaign, records: Sequence[dict[str, Any]], directory: str | Path, run_note: str = ""
) -> list[Path]:
    """Write ``report.md`` (every plant pooled, then per grid point) and its PNGs into ``directory``;
    the paths written."""
    from cmr_kb.inputs import atomic_output

    directory = Path(directory)
    if directory.exists() and not directory.is_dir():
        raise CmrKbError(f"--report: {directory} exists and is not a directory")
    directory.mkdir(parents=True, exist_ok=True)
    rows = summarize(loaded, records)
    figures = _figures(loaded, rows, directory, records)
    s = loaded.spec
    total = len(records)
    failed = sum(1 for r in records if r.get("error"))
    text = [
        f"# Campaign {s.name}",
        "",
        s.description,
        "",
        f"Study: {s.study}; knowledge file {loaded.knowledge_path.name}; seed {s.seed}; "
        f"{s.replicates} replicate(s) per grid point; {total} trials recorded ({failed} failed).",
        "",
    ]
    if run_note:
        text += [run_note, ""]
    text += ["Intervals are 95%: Wilson score for proportions, exact Poisson (Garwood) for rates.", ""]
    if "frames" in loaded.axes and "noise" in loaded.axes and len(loaded.axis_values("frames")) > 1:
        pooled = summarize(loaded, records, by=[a for a in loaded.axes if a != "frames"])
        text += ["## Every plant pooled", "", _markdown(loaded, pooled), "", "## Per plant", ""]
    text += [_markdown(loaded, rows), ""]
    errors = sorted({r["error"] for r in records if r.get("error")})
    if errors:
        text += ["## Failed trials", ""] + [f"- {e}" for e in errors[:20]] + [""]
    text += [f"![{f}]({f})" for f in figures]
    path = directory / "report.md"
    with atomic_output(path) as tmp:
        tmp.write_text("\n".join(text) + "\n", encoding="utf-8")
    return [path] + [directory / f for f in figures]
