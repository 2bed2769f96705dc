"""Who wins, by how much: per configuration of a run, the best method on each metric.

The metrics (:data:`METRICS`), each read from the :class:`cmr_kb.loop.study.ChangeResult`
of a method in a configuration:

=====================  =========================================  ==============  ======
metric                 what                                       unit            better
=====================  =========================================  ==============  ======
``gain_error``         mean gain error, Eq. (62)                  % of ideal      lower
``design_cost``        design cost J of Eq. (16) on the true       % above ideal J lower
                       form's model, over the ideal gain's J
``damping``            first-mode damping ratio zeta_1 on the     1 (ratio)       higher
                       actual plant (sampled loop)
``settling``           tip-velocity settling after the last knock s               lower
``energy_end``         energy of the plant's kept modes at the    J               lower
                       configuration's end
``peak_input``         largest |u| over the configuration         N (or N m)      lower
``rms_input``          RMS of |u| over the configuration          N (or N m)      lower
=====================  =========================================  ==============  ======

Only stable loops are compared.  A method whose loop in the configuration is not stable
(a pole of the sampled loop on the actual plant with re >= 0), diverged, or was never
reached (it diverged before) loses every metric: its numbers are not compared, since what
they measure depends on the growth and round-off, not on the method.  Among the stable
methods, a missing value ranks behind every number and is not compared either: settling
None (the velocity did not settle within the configuration) and a design cost of inf (the
gain does not stabilize the true form's design model).

Winner and margin.  The winners are the stable methods whose value ties with the best
(see below): one method, or several (a tie).  The runner-up is the best-ranked method after
them with a number.  The margin is |runner-up - best| in the metric's unit, and relative to
the runner-up, 100 |runner-up - best| / |runner-up + offset| [%], where the offset is 100 for
the design cost (so the relative margin is that of J itself, not of its excess over the ideal)
and 0 otherwise.  Without a numeric runner-up (every other method unstable or missing) there is
no margin, and :attr:`MetricVerdict.note` says why.

Ties.  Two values a and b tie when

    |a - b| <= max(resolution, TIE_RELATIVE * max(|a + offset|, |b + offset|)),

with :data:`TIE_RELATIVE` = 1% and the resolution the metric is measured at: one sample
period of the controller for the settling time (it is read off the sampled record), 0 for the
others.  A design cost within 1% of J of another is a tie, as the same damping to 1%.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Callable, Mapping, Sequence

from cmr_kb.loop.runner import input_unit
from cmr_kb.loop.study import ChangeResult, Study

__all__ = [
    "Metric",
    "MetricVerdict",
    "ChangeVerdict",
    "METRICS",
    "TIE_RELATIVE",
    "metrics_for",
    "verdict",
    "verdict_of_configuration",
    "verdict_table",
    "VERDICT_TITLE",
    "verdict_legend",
    "verdict_summary",
    "input_unit",
    "loop_status",
]

#: Two values tie when they differ by no more than this fraction of the larger (see the module doc).
TIE_RELATIVE = 0.01


@dataclass(frozen=True)
class Metric:
    """One metric of the verdict: how to read it, its unit, and which way is better.

    ``offset`` is added to values before relative margins and tie tolerances (100 for a
    percentage over an ideal: relative to the quantity itself); ``resolution`` [unit] is the
    finest difference the metric is measured to (a tie below it).
    """

    key: str
    label: str
    unit: str
    higher_is_better: bool
    read: Callable[[ChangeResult], float | None]
    offset: float = 0.0
    resolution: float = 0.0
    #: A few letters for narrow tables (the TUI).
    short: str = ""

    @property
    def better(self) -> str:
        return "higher" if self.higher_is_better else "lower"

    @property
    def heading(self) -> str:
        """ "label [unit]", as every header shows it."""
        return f"{self.label} [{self.unit}]"

    @property
    def short_heading(self) -> str:
        """ "short [unit]" for narrow tables."""
        return f"{self.short or self.label} [{self.unit}]"


def metrics_for(sensing: str, dt: float) -> tuple[Metric, ...]:
    """The verdict's metrics for a loop with ``sensing`` sampled every ``dt`` [s]."""
    u = input_unit(sensing)
    return (
        Metric("gain_error", "gain error", "% of ideal", False, lambda r: r.gain_error_pct, short="gain err"),
        Metric(
            "design_cost",
            "design cost on the true model",
            "% above ideal J",
            False,
            lambda r: r.cost_increase_pct,
            offset=100.0,
            short="cost",
        ),
        Metric("damping", "first-mode damping", "1", True, lambda r: r.first_mode_damping, short="zeta_1"),
        Metric("settling", "settling time", "s", False, lambda r: r.settling_time_s, resolution=dt, short="settle"),
        Metric("energy_end", "energy left at the end", "J", False, lambda r: r.energy_end_j, short="energy"),
        Metric("peak_input", "peak input", u, False, lambda r: r.peak_input, short="peak u"),
        Metric("rms_input", "RMS input", u, False, lambda r: r.rms_input, short="rms u"),
    )


#: The metrics of the shipped loops (disp-vel, forces in N); a run's own are :func:`metrics_for` its
#: sensing and sample time (the settling resolution).
METRICS = tuple(m.key for m in metrics_for("disp-vel", 0.0))


def loop_status(r: ChangeResult) -> str:
    """ "stable", "unstable", "diverged" (in this configuration) or "not reached" (diverged before)."""
    if not r.reached:
        return "not reached"
    if r.diverged:
        return "diverged"
    return "stable" if r.stable else "unstable"


@dataclass(frozen=True)
class MetricVerdict:
    """The verdict on one metric in one configuration.

    ``values`` holds every method's number (None: missing, or not compared because the loop is
    not stable); ``winners`` the stable methods that tie with the best (empty: no stable method
    has a number); ``runner_up`` the best-ranked method after them with a number; ``margin``
    |runner-up - best| [unit] and ``relative_margin_pct`` that relative to the runner-up [%]
    (None without a numeric runner-up, ``note`` says why).
    """

    metric: Metric
    values: Mapping[str, float | None]
    compared: tuple[str, ...]
    winners: tuple[str, ...]
    runner_up: str | None
    margin: float | None
    relative_margin_pct: float | None
    note: str = ""

    @property
    def tie(self) -> bool:
        return len(self.winners) > 1

    @property
    def best(self) -> float | None:
        """The winners' best value [unit]."""
        return self.values[self.winners[0]] if self.winners else None

    def to_dict(self) -> dict[str, Any]:
        """The entry of ``run --json``'s ``verdict[].metrics``; a non-finite number is null."""

        def finite(v: float | None) -> float | None:
            return v if v is not None and math.isfinite(v) else None

        return {
            "metric": self.metric.key,
            "label": self.metric.label,
            "unit": self.metric.unit,
            "better": self.metric.better,
            "values": {m: finite(v) for m, v in self.values.items()},
            "compared": list(self.compared),
            "winners": list(self.winners),
            "tie": self.tie,
            "runner_up": self.runner_up,
            "margin": finite(self.margin),
            "relative_margin_pct": finite(self.relative_margin_pct),
            "note": self.note,
        }


@dataclass(frozen=True)
class ChangeVerdict:
    """The verdict on one configuration: each method's loop status and the verdict per metric."""

    index: int
    t: float
    end: float
    true_form: str
    status: Mapping[str, str]
    metrics: tuple[MetricVerdict, ...] = field(default_factory=tuple)

    def to_dict(self) -> dict[str, Any]:
        """The entry of the ``verdict`` list of ``run --json``."""
        return {
            "index": self.index,
            "t": self.t,
            "end": self.end,
            "true_form": self.true_form,
            "status": dict(self.status),
            "metrics": [m.to_dict() for m in self.metrics],
        }


def _ties(metric: Metric, a: float, b: float) -> bool:
    scale = max(abs(a + metric.offset), abs(b + metric.offset))
    return abs(a - b) <= max(metric.resolution, TIE_RELATIVE * scale)


def _judge(metric: Metric, rows: Mapping[str, ChangeResult]) -> MetricVerdict:
    status = {m: loop_status(r) for m, r in rows.items()}
    stable = [m for m in rows if status[m] == "stable"]
    values: dict[str, float | None] = {}
    for m, r in rows.items():
        v = metric.read(r) if status[m] == "stable" else None
        values[m] = None if v is None or not math.isfinite(v) else float(v)
    numbers = {m: v for m in stable if (v := values[m]) is not None}
    numbered = list(numbers)
    sign = -1.0 if metric.higher_is_better else 1.0
    # Best first; ties in value keep the methods' order.
    ranked = sorted(numbered, key=lambda m: sign * numbers[m])
    others = [m for m in rows if m not in stable]
    if not ranked:
        note = (
            "no stable loop"
            if not stable
            else f"no stable loop has a number ({metric.label} missing for {', '.join(stable)})"
        )
        return MetricVerdict(metric, values, tuple(numbered), (), None, None, None, note)
    best = numbers[ranked[0]]
    winners = tuple(m for m in ranked if _ties(metric, numbers[m], best))
    rest = [m for m in ranked if m not in winners]
    missing = [m for m in stable if values[m] is None]
    if rest:
        runner_up = rest[0]
        second = numbers[runner_up]
        margin = abs(second - best)
        base = abs(second + metric.offset)
        relative = 100.0 * margin / base if base > 0 else math.inf
        return MetricVerdict(
            metric, values, tuple(numbered), winners, runner_up, margin, relative, "tie" if len(winners) > 1 else ""
        )
    reasons = []
    if missing:
        reasons.append(f"{', '.join(missing)}: no number")
    if others:
        reasons.append(f"{', '.join(others)}: {', '.join(sorted({status[m] for m in others}))}")
    if len(winners) > 1:
        note = "tie" + (f"; {'; '.join(reasons)}" if reasons else "")
    else:
        note = (
            "the only stable loop with a number" + (f" ({'; '.join(reasons)})" if reasons else "")
            if len(rows) > 1
            else "the only method"
        )
    return MetricVerdict(metric, values, tuple(numbered), winners, None, None, None, note)


def verdict_of_configuration(index: int, rows: Mapping[str, ChangeResult], metrics: Sequence[Metric]) -> ChangeVerdict:
    """The verdict on one configuration from each method's result in it (``rows``: method -> result)."""
    first = next(iter(rows.values()))
    return ChangeVerdict(
        index,
        first.t,
        first.end,
        first.true_form,
        {m: loop_status(r) for m, r in rows.items()},
        tuple(_judge(metric, rows) for metric in metrics),
    )


def verdict(st: Study) -> list[ChangeVerdict]:
    """The verdict on every configuration of a study, with the metrics of its loop (:func:`metrics_for`)."""
    metrics = metrics_for(st.run.scenario.controller.sensing, st.run.dt)
    count = len(st.run.scenario.configuration)
    return [verdict_of_configuration(i, {m: rows[i] for m, rows in st.results.items()}, metrics) for i in range(count)]


def _num(value: float | None) -> str:
    if value is None:
        return "-"
    if not math.isfinite(value):
        return "inf"
    return f"{value:.3g}"


def verdict_table(verdicts: Sequence[ChangeVerdict]) -> str:
    """The verdict as plain text: one row per configuration and metric, each method's value, the
    winner(s), the margin [the metric's unit] and the margin relative to the runner-up [%]."""
    if not verdicts:
        return ""
    methods = list(verdicts[0].status)
    header = [
        "t [s]",
        "true form",
        "metric [unit]",
        "better",
        *(f"{m}" for m in methods),
        "winner",
        "margin [metric unit]",
        "margin [% of runner-up]",
        "runner-up",
    ]
    rows = []
    for v in verdicts:
        for mv in v.metrics:
            cells = []
            for m in methods:
                status = v.status[m]
                cells.append(_num(mv.values[m]) if status == "stable" else status)
            winner = " = ".join(mv.winners) if mv.winners else "none"
            rows.append(
                [
                    f"{v.t:g}",
                    v.true_form,
                    mv.metric.heading,
                    mv.metric.better,
                    *cells,
                    winner,
                    _num(mv.margin),
                    _num(mv.relative_margin_pct),
                    mv.runner_up or "-",
                ]
            )
    widths = [max(len(h), *(len(r[j]) for r in rows)) for j, h in enumerate(header)]
    lines = ["  ".join(h.ljust(w) for h, w in zip(header, widths)).rstrip(), "  ".join("-" * w for w in widths)]
    lines += ["  ".join(c.ljust(w) for c, w in zip(r, widths)).rstrip() for r in rows]
    return "\n".join(lines)


def verdict_summary(verdicts: Sequence[ChangeVerdict]) -> str:
    """One line: how many (configuration, metric) verdicts each method won outright, and the ties."""
    if not verdicts:
        return ""
    methods = list(verdicts[0].status)
    outright = {m: 0 for m in methods}
    ties = none = total = 0
    for v in verdicts:
        for mv in v.metrics:
            total += 1
            if not mv.winners:
                none += 1
            elif mv.tie:
                ties += 1
            else:
                outright[mv.winners[0]] += 1
    text = (
        f"wins outright of {total} (configuration, metric) verdicts: "
        + ", ".join(f"{m} {n}" for m, n in outright.items())
        + f"; ties {ties}"
    )
    return text + (f"; no winner {none}" if none else "")


#: The verdict table's title.
VERDICT_TITLE = (
    "Verdict: per configuration and metric, the winner among the stable loops and its margin over the runner-up"
)


def verdict_legend(tie_resolution_s: float | None = None) -> list[str]:
    """What the verdict table says, one line each, under it (``tie_resolution_s``: the settling
    resolution, one sample [s])."""
    sample = f" ({tie_resolution_s:g} s)" if tie_resolution_s is not None else ""
    return [
        "better: which way wins (lower for errors, cost, settling, energy and input; higher for damping).",
        "A method whose loop is unstable, diverged or not reached loses every metric; its number is not compared "
        "(the cell shows its status).",
        "'-': no number (settling: the velocity did not settle within the configuration); it ranks behind every "
        "number.",
        f"Tie ('a = b'): values within {TIE_RELATIVE:.0%} of the larger (for the design cost, of J itself), or "
        f"one sample{sample} for the settling time.",
        "margin: |runner-up - winner| in the metric's unit; relative: that over the runner-up's value (for the "
        "design cost, over the runner-up's J) [%].",
        "gain error: Eq. (62) against the gain designed for the true form; design cost: J of Eq. (16) on the "
        "true form's model over the ideal gain's J; energy: kinetic + potential energy of the kept modes at the "
        "configuration's end; peak and RMS input over the configuration.",
    ]
