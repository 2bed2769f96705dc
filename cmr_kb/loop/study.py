"""Per structural change and method: forms, parameter and gain errors, closed loop, time response.

For each configuration of the actual plant (the initial one and every change)
and each method, the controller judged is the one in the loop at the end of
the configuration.  The mean gain error is Eq. (62),

    e = 100 / (m p) * sum_ij |g_ij - g*_ij| / |g*_ij|   [% of ideal],

where g* is the ideal gain: designed for the true form and parameters with the
same model order and settings (the paper: "the optimal gains obtained for the
actual model").

A run that diverged (:data:`cmr_kb.loop.runner.DIVERGENCE_GROWTH`) stopped at
``diverged_at``: the configuration it diverged in and every later one, which the
run never reached, are not stable, and their effort and settling are None
(null in JSON): what the record holds after the loop left its physical range
depends on round-off, not on the method.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from cmr_kb.control import (
    SETTLING_LEVEL,
    DesignReport,
    evaluation_model,
    loop_margins,
    output_feedback_cost,
    state_weight,
)
from cmr_kb.control.sampled import discrete_output_feedback_cost, sampled_problem
from cmr_kb.kb import KnowledgeBase
from cmr_kb.loop.runner import UNCONTROLLED, GainEpoch, LoopRun, MethodRun
from cmr_kb.loop.simulation import PlantForm, loop_poles

__all__ = [
    "ChangeResult",
    "Study",
    "study",
    "gain_error_pct",
    "cost_increase_pct",
    "uncontrolled_settling",
    "parameter_error_pct",
    "first_mode_damping",
    "settling_after",
    "reported_poles",
    "gain_used",
    "energy_at_end",
    "last_alarm",
    "PARAMETER_SLOTS",
    "POLE_BAND_FACTOR",
]

#: ``closed_loop_poles`` lists the poles up to this many times the highest mode frequency of the true
#: form's design model (and every pole with re >= 0 wherever it is).
POLE_BAND_FACTOR = 2.0

#: The physical parameters compared for the parameter error (where the true value is not 0).
PARAMETER_SLOTS = ("EI", "rhoA", "length", "tip_mass", "left_k", "left_kr", "right_k", "right_kr")


def gain_error_pct(G: np.ndarray, ideal: np.ndarray) -> float:
    """Mean gain error of Eq. (62) [% of the ideal gain's elements]."""
    G, ideal = np.asarray(G, float), np.asarray(ideal, float)
    if G.shape != ideal.shape:
        raise ValueError(f"gain shapes differ: {G.shape} and {ideal.shape}")
    with np.errstate(divide="ignore", invalid="ignore"):
        return float(100.0 * np.mean(np.abs(G - ideal) / np.abs(ideal)))


def _effective(kb: KnowledgeBase, frame: str, overrides: dict[str, Any]) -> dict[str, float]:
    from cmr_kb.structures import spec_for_frame

    spec = spec_for_frame(kb, frame, overrides)
    values = {slot: float(getattr(spec, slot)) for slot in PARAMETER_SLOTS}
    # A spring constant means nothing at an end that is not a spring.
    for end in ("left", "right"):
        if getattr(spec, end) != "spring":
            values[f"{end}_k"] = values[f"{end}_kr"] = 0.0
    return values


def parameter_error_pct(
    kb: KnowledgeBase, model: str, parameters: dict[str, Any], true_frame: str, true_overrides: dict[str, Any]
) -> float:
    """Mean relative error [%] of the design model's physical parameters against the plant's.

    Over the slots of PARAMETER_SLOTS that the plant or the model has (a value other than
    zero).  A slot both have counts its relative error |model - true| / |true|.  A slot the
    model lacks (the plant's tip mass, which the cantilever model does not have: a missing
    slot) and a slot only the model has (a tip mass or an end spring the plant does not have:
    an extra slot) count 100% each: a wrong form is wrong by a whole parameter, whatever the
    value it carries.  Slots neither has are left out.
    """
    model_values = _effective(kb, model, parameters)
    true_values = _effective(kb, true_frame, true_overrides)
    errors = []
    for slot, v in true_values.items():
        mine = model_values[slot]
        if v != 0 and mine != 0:
            errors.append(abs(mine - v) / abs(v))
        elif v != 0 or mine != 0:
            errors.append(1.0)  # missing (v only) or extra (mine only)
    return float(100.0 * np.mean(errors)) if errors else 0.0


def cost_increase_pct(G: np.ndarray, ideal: DesignReport, rolloff_pole: float = 0.0) -> float:
    """How much more the design cost J = tr(P X0) of Eq. (16) is with ``G`` than with the ideal gain [%].

    Evaluated on the ideal design's model (true form and parameters, the same
    order, Q, R and X0 = I): the quantity every design minimizes; inf when G does
    not stabilize that model.  For a sampled design the cost is the sampled one
    (the continuous cost integrated over the held samples, with the delay;
    :mod:`cmr_kb.control.sampled`), at the ideal design's r, each gain behind its own
    controller's roll-off filter (``rolloff_pole`` for G; the filters' states start at rest
    and carry no cost, so the two costs weigh the same plant response).
    """
    d = ideal.design
    Q = state_weight(ideal.settings["q"], d.omega)
    R = ideal.settings["r"] * np.eye(d.B.shape[1])
    if ideal.dt is not None:
        J, _ = discrete_output_feedback_cost(
            sampled_problem(d, Q, R, ideal.dt, ideal.delay, rolloff_pole), np.asarray(G)
        )
        J_ideal, _ = discrete_output_feedback_cost(
            sampled_problem(d, Q, R, ideal.dt, ideal.delay, ideal.rolloff_pole), ideal.G
        )
        return float(100.0 * (J - J_ideal) / J_ideal)
    J, _ = output_feedback_cost(d.A, d.B, d.C, Q, R, np.eye(d.A.shape[0]), np.asarray(G))
    J_ideal, _ = output_feedback_cost(d.A, d.B, d.C, Q, R, np.eye(d.A.shape[0]), ideal.G)
    return float(100.0 * (J - J_ideal) / J_ideal)


def first_mode_damping(poles: np.ndarray, form: PlantForm) -> float:
    """Damping ratio of the closed-loop pole closest in frequency to the plant's first elastic mode."""
    oscillatory = poles[poles.imag > 0]
    candidates = oscillatory if len(oscillatory) else poles
    w1 = form.first_elastic_omega
    pole = candidates[np.argmin(np.abs(np.abs(candidates) - w1))]
    return float(-pole.real / abs(pole))


def settling_after(
    t: np.ndarray, signal: np.ndarray, start: float, end: float, level: float = SETTLING_LEVEL
) -> float | None:
    """Time [s] from ``start`` after which |signal| stays below ``level`` of its peak in [start, end).

    None when it does not settle before ``end`` (or the run diverged).
    """
    sel = (t >= start) & (t < end)
    x = np.abs(signal[sel])
    if not len(x) or not np.all(np.isfinite(x)):
        return None
    peak = x.max()
    if peak == 0:
        return 0.0
    above = np.nonzero(x > level * peak)[0]
    last = above[-1]
    if last >= len(x) - 1 - max(1, len(x) // 20):
        return None  # still above the level in the last 5% of the window
    return float(t[sel][last + 1] - start)


def reported_poles(poles: np.ndarray, band: float) -> np.ndarray:
    """The closed-loop poles worth reporting: one per conjugate pair (im >= 0), |s| <= ``band``
    [rad/s] or re >= 0, sorted by |s| (then by re).

    Parameters
    ----------
    poles : ndarray of complex
        Continuous-equivalent poles s = ln(z) / T [1/s] of the sampled loop.
    band : float
        Largest |s| [rad/s] kept among the stable poles.
    """
    poles = np.asarray(poles, complex)
    kept = poles[(poles.imag >= 0) & ((np.abs(poles) <= band) | (poles.real >= 0))]
    return np.array(sorted(kept, key=lambda p: (abs(p), p.real)), complex)


def _finite(value: Any) -> Any:
    # JSON has no inf or NaN: an unbounded error or a diverged run's effort is null.
    if isinstance(value, dict):
        return {k: _finite(v) for k, v in value.items()}
    if isinstance(value, list):
        return [_finite(v) for v in value]
    if isinstance(value, float) and not np.isfinite(value):
        return None
    return value


@dataclass
class ChangeResult:
    """One configuration of the plant under one method.

    ``poles`` are all the sampled loop's continuous-equivalent poles s = ln(z) / T [1/s] with the
    gain in the loop at the configuration's end on the actual plant form; ``closed_loop_poles``
    those :func:`reported_poles` keeps.  ``stable`` holds when every pole has re < 0 and the run
    did not diverge in or before the configuration.  ``peak_input``, ``rms_input`` and
    ``settling_time_s`` are None where it did (``diverged``).  ``r`` and ``target_damping`` are
    the authority of the design the gain came from (``target_damping`` None when r was given).
    """

    index: int
    t: float
    end: float
    true_form: str
    identified_form: str
    controller_model: str
    param_error_pct: float
    gain: np.ndarray
    ideal_gain: np.ndarray
    gain_error_pct: float
    cost_increase_pct: float
    poles: np.ndarray
    stable: bool
    first_mode_damping: float
    settling_time_s: float | None
    settling_from: float
    peak_input: float | None
    rms_input: float | None
    swap_delay_s: float | None
    identifications: int
    #: Whether the run reached the configuration (False: it diverged before its start).
    reached: bool = True
    #: When the run diverged [s], for the configuration it diverged in and every later one; else None.
    diverged_at_s: float | None = None
    closed_loop_poles: np.ndarray = field(default_factory=lambda: np.zeros(0, complex))
    r: float | None = None
    target_damping: float | None = None
    #: Margins of the gain on the evaluation model of its design: gain margin [dB], delay margin
    #: [samples beyond the design delay]; None where not computed (see :func:`_margins`).
    gain_margin_db: float | None = None
    delay_margin_samples: float | None = None
    #: The controller's roll-off filter on its outputs: the discrete pole a of f[k] = a f[k-1] +
    #: (1 - a) y[k] (cmr_kb.control.rolloff; 0: none) and its corner -ln(a) / T [rad/s].
    rolloff_pole: float = 0.0
    rolloff_rad_s: float | None = None
    #: Kinetic plus potential energy [J] of the plant's kept modes at the configuration's end (the
    #: switch to the next one, or the end of the record); None where the run diverged.
    energy_end_j: float | None = None
    #: J of Eq. (56) of the configuration's last identification and whether it matched (J <= the
    #: knowledge file's epsilon); None where no identification ran in the configuration.
    identified_J: float | None = None
    match: bool | None = None
    #: The gain in the loop at the configuration's end, in words (:func:`gain_used`).
    gain_used: str = ""
    #: The last alarm the rules raised in the configuration (a decision with alarm = true: its kind,
    #: e.g. "outside_model_space", or "alarm (rule name)" for a knowledge file's rule); None: none.
    alarm: str | None = None
    #: The plant's energy [J] at the switch into this configuration: the old form's of its state,
    #: and the new form's of the state it goes on with (:class:`cmr_kb.loop.EnergyAccount`); None
    #: for the first configuration and one the run did not reach.
    energy_before_j: float | None = None
    energy_after_j: float | None = None

    @property
    def diverged(self) -> bool:
        """The run diverged in this configuration or before it."""
        return self.diverged_at_s is not None

    @property
    def outside_model_space(self) -> bool:
        """The configuration's last identification matched no model (J > epsilon): the alarm."""
        return self.match is False

    def to_dict(self) -> dict[str, Any]:
        """The entry of the ``run --json`` document (the issue's contract); a non-finite number is null."""
        return _finite(
            {
                "t": self.t,
                "true_form": self.true_form,
                "identified_form": self.identified_form,
                "param_error_pct": self.param_error_pct,
                "gain_error_pct": self.gain_error_pct,
                "cost_increase_pct": self.cost_increase_pct,
                "stable": self.stable,
                "reached": self.reached,
                "diverged_at_s": self.diverged_at_s,
                "first_mode_damping": self.first_mode_damping,
                "closed_loop_poles": [[float(p.real), float(p.imag)] for p in self.closed_loop_poles],
                "settling_time_s": self.settling_time_s,
                "control_effort": {"peak": self.peak_input, "rms": self.rms_input},
                "swap_delay_s": self.swap_delay_s,
                "r": self.r,
                "target_damping": self.target_damping,
                "gain_margin_db": self.gain_margin_db,
                "delay_margin_samples": self.delay_margin_samples,
                "rolloff_rad_s": self.rolloff_rad_s,
                "energy_end_j": self.energy_end_j,
                "identified_J": self.identified_J,
                "match": self.match,
                "gain_used": self.gain_used,
                "alarm": self.alarm,
                "energy_before_j": self.energy_before_j,
                "energy_after_j": self.energy_after_j,
            }
        )


@dataclass
class Study:
    """The comparison of a run: one list of ChangeResult per method."""

    run: LoopRun
    results: dict[str, list[ChangeResult]]

    def to_dict(self) -> dict[str, Any]:
        """``{"scenario", "methods": {name: {"changes": [...]}}}``: the ``run --json`` document without
        its verdict (:func:`cmr_kb.loop.report.results_document` adds it)."""
        return {
            "scenario": self.run.scenario.name,
            "methods": {m: {"changes": [c.to_dict() for c in rows]} for m, rows in self.results.items()},
        }


def _last_identified(run: MethodRun, start: float, end: float) -> tuple[dict[str, Any] | None, int]:
    """The last identification event in [start, end) (None: none) and how many there were."""
    found = [e for e in run.log.events if e["type"] == "identification" and start <= e["t"] < end]
    return (found[-1] if found else None), len(found)


def last_alarm(run: MethodRun, start: float, end: float) -> str | None:
    """The last alarm the rules raised in [start, end) [s]: the decision's kind ("alarm (rule)" for a
    knowledge file's alarm rule, whose kind is only "alarm"); None when none was raised."""
    found = [
        e
        for e in run.log.events
        if e["type"] == "decision"
        and start <= e["t"] < end
        and isinstance(e.get("details"), dict)
        and e["details"].get("alarm")
    ]
    if not found:
        return None
    e = found[-1]
    return f"alarm ({e.get('rule')})" if e.get("kind") == "alarm" else str(e.get("kind"))


def gain_used(epoch: GainEpoch, applied: np.ndarray) -> str:
    """The gain the loop applies, in words: whose design it is, and how it differs from that design.

    ``applied`` is the gain acting (the epoch's, or that gain degraded while outputs are out of the
    loop).  "off": the divergence watch switched the feedback off; "rate feedback from the X gain":
    the loop's fallback outside the model space (velocity columns of the X design only); "X
    design": the gain designed for model X as it came out of the design.
    """
    if not np.any(applied):
        return "off (feedback switched off)"
    design = epoch.design
    assert epoch.G is not None  # a method's epoch always has a gain
    if design is not None and not np.array_equal(np.asarray(epoch.G), design.G):
        text = f"rate feedback from the {epoch.model} gain"
    else:
        text = f"{epoch.model} design"
    if not np.array_equal(np.asarray(applied), np.asarray(epoch.G)):
        text += ", degraded for the outputs out of the loop"
    return text


def energy_at_end(run: LoopRun, mrun: MethodRun, end: float, last: bool) -> float | None:
    """Energy [J] of the plant's kept modes at a configuration's end ``end`` [s] in one method's run.

    At a switch, the energy of the state before it is carried over (``EnergyAccount.before``); at
    the end of the record, the run's final energy.  None where the run diverged before ``end``.
    """
    if mrun.diverged_at is not None and mrun.diverged_at < end:
        return None
    if last:
        return mrun.final_energy_j
    k = round(end / run.dt)
    found = [a.before for a in mrun.energy if round(a.t / run.dt) == k]
    return found[0] if found else None


def _authority(epoch: GainEpoch) -> tuple[float | None, float | None]:
    """r and the target first-mode damping of the design the epoch's gain came from."""
    settings = epoch.design.settings if epoch.design is not None else {}
    r, target = settings.get("r"), settings.get("target_damping")
    return (None if r is None else float(r)), (None if target is None else float(target))


def _margins(run: LoopRun, epoch: GainEpoch) -> tuple[float | None, float | None]:
    """Gain margin [dB] and delay margin [samples] of the epoch's gain on its design's evaluation model.

    The design's own margins when the gain in the loop is its gain; for a gain changed since (the
    rate-feedback fallback) they are computed anew on the same evaluation model.  (None, None) for
    a continuous design, which has no sample rate to judge margins at.
    """
    design = epoch.design
    if design is None or design.margins is None or epoch.G is None or design.dt is None:
        return None, None
    if np.array_equal(np.asarray(epoch.G), design.G) and epoch.rolloff_pole == design.rolloff_pole:
        return design.margins.gain_margin_db, design.margins.delay_margin_samples
    m = loop_margins(
        evaluation_model(design.design), np.asarray(epoch.G), design.dt, design.delay_samples, epoch.rolloff_pole
    )
    return m.gain_margin_db, m.delay_margin_samples


def study(run: LoopRun) -> Study:
    """Evaluate every method on every configuration of the run."""
    s = run.scenario
    kb = run.loaded.kb
    starts = [c.t for c in s.configuration]
    ends = starts[1:] + [s.duration]
    impulses = sorted(i.t for i in s.disturbance.impulse)
    results: dict[str, list[ChangeResult]] = {}
    for name in run.methods:
        mrun = run.runs[name]
        rows = []
        for i, (cfg, start, end) in enumerate(zip(s.configuration, starts, ends)):
            form = run.forms[i]
            epoch = mrun.epoch_at(end - 0.5 * run.dt)
            assert epoch.G is not None  # a method's run always has a gain (only the uncontrolled run has none)
            ideal = run.ideal[i].G
            # The loop's poles with the gain it applied (the epoch's, or that gain degraded while a
            # feedback sensor was out: cmr_kb.loop.sensor_loss).
            applied = mrun.applied_at(end - 0.5 * run.dt)
            G_end, a_end = (epoch.G, epoch.rolloff_pole) if applied is None else applied
            poles = loop_poles(form, G_end, s.controller.delay, a_end)
            last_id, count = _last_identified(mrun, start, end)
            identified_J = None if last_id is None else float(last_id["J"])
            # A swap puts a new gain in; the divergence watch switching the feedback off is not one.
            swaps = [e.t for e in mrun.epochs[1:] if start <= e.t < end and e.G is not None and np.any(e.G)]
            # Settling after the last knock of the configuration (after any swap), else from its start.
            knocks = [t for t in impulses if start <= t < end]
            settle_from = knocks[-1] if knocks else start
            sel = (mrun.t >= start) & (mrun.t < end)
            u = mrun.inputs[:, sel]
            # The configuration the run diverged in and every later one (never reached).
            diverged = mrun.diverged_at is not None and mrun.diverged_at < end
            reached = mrun.diverged_at is None or mrun.diverged_at >= start
            r, target = _authority(epoch)
            gain_margin, delay_margin = _margins(run, epoch)
            band = POLE_BAND_FACTOR * float(np.max(run.ideal[i].design.omega))
            switch = [a for a in mrun.energy if i > 0 and round(a.t / run.dt) == round(start / run.dt)]
            rows.append(
                ChangeResult(
                    index=i,
                    t=start,
                    end=end,
                    true_form=cfg.form_name,
                    identified_form=last_id["model"] if last_id is not None else epoch.model,
                    controller_model=epoch.model,
                    param_error_pct=parameter_error_pct(kb, epoch.model, epoch.parameters, cfg.frame, cfg.overrides),
                    gain=np.asarray(epoch.G),
                    ideal_gain=ideal,
                    gain_error_pct=gain_error_pct(epoch.G, ideal),
                    cost_increase_pct=cost_increase_pct(epoch.G, run.ideal[i], epoch.rolloff_pole),
                    poles=poles,
                    stable=bool(np.max(poles.real) < 0) and not diverged,
                    first_mode_damping=first_mode_damping(poles, form),
                    settling_time_s=None if diverged else settling_after(mrun.t, mrun.velocity, settle_from, end),
                    settling_from=settle_from,
                    peak_input=None if diverged else float(np.abs(u).max()),
                    rms_input=None if diverged else float(np.sqrt(np.mean(np.sum(u**2, axis=0)))),
                    swap_delay_s=(swaps[0] - start) if swaps and i > 0 else None,
                    identifications=count,
                    reached=reached,
                    diverged_at_s=mrun.diverged_at if diverged else None,
                    closed_loop_poles=reported_poles(poles, band),
                    r=r,
                    target_damping=target,
                    gain_margin_db=gain_margin,
                    delay_margin_samples=delay_margin,
                    rolloff_pole=epoch.rolloff_pole,
                    rolloff_rad_s=-math.log(epoch.rolloff_pole) / run.dt if epoch.rolloff_pole > 0 else None,
                    energy_end_j=None if diverged else energy_at_end(run, mrun, end, i == len(starts) - 1),
                    identified_J=identified_J,
                    match=None if identified_J is None else bool(identified_J <= kb.header.epsilon),
                    gain_used=gain_used(epoch, G_end),
                    alarm=last_alarm(mrun, start, end),
                    energy_before_j=switch[0].before if switch else None,
                    energy_after_j=switch[0].after if switch else None,
                )
            )
        results[name] = rows
    return Study(run, results)


def uncontrolled_settling(run: LoopRun) -> list[float | None]:
    """Settling times of the uncontrolled plant, per configuration (for the report)."""
    s = run.scenario
    starts = [c.t for c in s.configuration]
    ends = starts[1:] + [s.duration]
    impulses = sorted(i.t for i in s.disturbance.impulse)
    r = run.runs[UNCONTROLLED]
    out = []
    for start, end in zip(starts, ends):
        knocks = [t for t in impulses if start <= t < end]
        out.append(settling_after(r.t, r.velocity, knocks[-1] if knocks else start, end))
    return out
