"""The decision rules of the monitor (Sec. III, "Monitoring and Decision Making").

Each rule's docstring is its because-text: it goes into every decision the
rule makes.  Salience orders the rules where order matters: pending swaps and
bad packets first, then gross outliers, then the tolerance tests, then the
requests they lead to.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field
from typing import Any

from cmr_kb.errors import RuleLoopError
from cmr_kb.rules.experta_adapter import AS, MATCH, NOT, TEST, Engine, Fact, P, Rule, unfreeze
from cmr_kb.rules.facts import (
    Controller,
    Design,
    Drift,
    Hold,
    Identification,
    Packet,
    Pending,
    Request,
    Settings,
    Tracker,
)
from cmr_kb.rules.strategy import CompleteDepthStrategy

__all__ = ["Decision", "FiredRule", "MonitorRules", "RuleLoopError", "RULE_NAMES", "DEFAULT_STEP_LIMIT", "rule_names"]

DEFAULT_STEP_LIMIT = 200


@dataclass(frozen=True)
class FiredRule:
    """One rule firing: its name, the facts it matched (as dicts) and the variables bound."""

    rule: str
    facts: tuple[dict[str, Any], ...]
    bindings: dict[str, Any]


@dataclass(frozen=True)
class Decision:
    """A decision with its explanation.

    Attributes
    ----------
    kind : str
        What was decided (``healthy``, ``request_identification``, ``swap_controller``, ...).
    rule : str
        The rule that decided.
    because : str
        The rule's because-text.
    facts : tuple of dict
        The facts the rule matched.
    bindings : dict
        Variables the rule bound.
    details : dict
        Numbers behind the decision.
    """

    kind: str
    rule: str
    because: str
    facts: tuple[dict[str, Any], ...] = ()
    bindings: dict[str, Any] = field(default_factory=dict)
    details: dict[str, Any] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        return {
            "kind": self.kind,
            "rule": self.rule,
            "because": self.because,
            "facts": list(self.facts),
            "bindings": self.bindings,
            "details": self.details,
        }


#: Field values ``Fact.as_dict`` hands back as they are (it unfreezes only frozen containers).
_AS_IS = (str, int, float, bool, type(None))


def _plain(fact: Any) -> dict[str, Any]:
    """The fields of ``fact`` without experta's own (``__factid__``), and its type as ``__type__``.

    As ``fact.as_dict()`` filtered, without its per-field dispatch for the scalar fields
    that make up nearly every fact (two to three of these a rule firing).
    """
    data = {
        k: (v if isinstance(v, _AS_IS) else unfreeze(v))
        for k, v in fact.items()
        if not (isinstance(k, str) and k.startswith("__"))
    }
    data["__type__"] = type(fact).__name__
    return data


# Named tests: "why not" shows these names with the values they were given.
def bad_packets_persist(bad: int, probe_after: int) -> bool:
    """Bad packets have come `probe_after` times in a row."""
    return bad >= probe_after


def gross_outlier(h: float, outlier_bound: float) -> bool:
    """h is beyond the gross-outlier bound."""
    return h > outlier_bound


def beyond_tolerance(h: float, tolerance: float) -> bool:
    """h (the packet's model evaluation J against the current model) is beyond tolerance."""
    return h > tolerance


def within_tolerance(h: float, tolerance: float) -> bool:
    """h is within tolerance."""
    return h <= tolerance


def within_hysteresis_band(h: float, tolerance: float, hysteresis: float) -> bool:
    """h is within tolerance, but by less than the hysteresis margin."""
    return tolerance * (1 - hysteresis) < h <= tolerance


def clearly_within_tolerance(h: float, tolerance: float, hysteresis: float) -> bool:
    """h is within tolerance by at least the hysteresis margin."""
    return h <= tolerance * (1 - hysteresis)


def suspicion_persists(suspect: int, persistence: int) -> bool:
    """h has been beyond tolerance for `persistence` packets in a row."""
    return suspect >= persistence


def frequency_drift(residual: float, frequency_tolerance: float, h: float, tolerance: float) -> bool:
    """h is within tolerance (the form matches) but the frequencies are off the model in use
    by more than the frequency tolerance."""
    return h <= tolerance and abs(residual) > frequency_tolerance


def frequency_within(residual: float, frequency_tolerance: float) -> bool:
    """The packet's frequencies are within the frequency tolerance of the model in use."""
    return abs(residual) <= frequency_tolerance


def drift_not_counted(residual: float, frequency_tolerance: float, h: float, tolerance: float) -> bool:
    """Nothing to count: the frequencies match, or h is beyond tolerance (a change of form,
    which the tolerance rules judge)."""
    return not (h <= tolerance and abs(residual) > frequency_tolerance)


def drift_persists(drifting: int, persistence: int) -> bool:
    """The frequency residual has been beyond its tolerance for `persistence` packets in a row."""
    return drifting >= persistence


def dwell_elapsed(t: float, since: float, dwell_time: float) -> bool:
    """The dwell time has passed since the last swap."""
    return t - since >= dwell_time


def dwell_not_elapsed(t: float, since: float, dwell_time: float) -> bool:
    """The dwell time since the last swap has not passed yet."""
    return t - since < dwell_time


class MonitorRules(Engine):
    """The monitoring and decision rules, with a record of what fired and why."""

    def __init__(self) -> None:
        super().__init__()
        self.strategy = CompleteDepthStrategy()
        self.decisions: list[Decision] = []
        self.fired: list[FiredRule] = []
        self._current: FiredRule | None = None
        self._because_texts: dict[str, str] = {}

    # -- bookkeeping -------------------------------------------------------------------
    def decide(self, kind: str, **details: Any) -> None:
        """Record a decision of the rule now firing."""
        current = self._current
        because = self._because(current.rule) if current else ""
        self.decisions.append(
            Decision(
                kind,
                current.rule if current else "",
                because,
                current.facts if current else (),
                dict(current.bindings) if current else {},
                details,
            )
        )

    def _because(self, rule: str) -> str:
        """The because-text of ``rule``: its docstring on one line (made once per rule)."""
        text = self._because_texts.get(rule)
        if text is None:
            text = self._because_texts[rule] = " ".join((getattr(type(self), rule).__doc__ or "").split())
        return text

    def _drop_pending(self) -> list[str]:
        """Retract every Pending fact (a controller waiting for the dwell time); their models."""
        pending = [f for f in self.facts.values() if isinstance(f, Pending)]
        for fact in pending:
            self.retract(fact)
        return [f["model"] for f in pending]

    def run(self, steps: float = DEFAULT_STEP_LIMIT) -> None:
        """Fire activations until the agenda is empty; raise RuleLoopError past ``steps`` firings."""
        self.running = True
        try:
            while self.running:
                added, removed = self.get_activations()
                self.strategy.update_agenda(self.agenda, added, removed)
                activation = self.agenda.get_next()
                if activation is None:
                    return
                if steps <= 0:
                    raise RuleLoopError(
                        f"the rules did not settle within the step limit; still firing {activation.rule.__name__}"
                    )
                steps -= 1
                bindings = {k: v for k, v in activation.context.items() if not k.startswith("__")}
                self._current = FiredRule(
                    activation.rule.__name__,
                    tuple(_plain(f) for f in sorted(activation.facts, key=lambda f: f["__factid__"])),
                    {k: (_plain(v) if isinstance(v, Fact) else v) for k, v in bindings.items()},
                )
                self.fired.append(self._current)
                activation.rule(self, **bindings)
        finally:
            self._current = None
            self.running = False

    # -- rules ---------------------------------------------------------------------------
    @Rule(
        AS.pending << Pending(model=MATCH.model),
        Packet(t=MATCH.t),
        Controller(since=MATCH.since),
        Settings(dwell_time=MATCH.dwell_time),
        TEST(dwell_elapsed),
        NOT(Hold()),
        salience=50,
    )
    def swap_when_dwell_elapsed(self, pending: Pending, model: str, t: float, since: float, dwell_time: float) -> None:
        """The dwell time since the last swap has passed, so the controller designed meanwhile goes in."""
        self.retract(pending)
        self.declare(Request(kind="swap", model=model, source="pending"))
        self.decide("swap_controller", model=model, waited_s=t - since)

    @Rule(AS.packet << Packet(status="bad", reason=MATCH.reason), AS.tracker << Tracker(bad=MATCH.bad), salience=40)
    def ignore_bad_packet(self, packet: Packet, reason: str, tracker: Tracker, bad: int) -> None:
        """A bad packet (NaN, missing modes, low coherence) says nothing about the structure:
        no identification on it."""
        self.retract(packet)
        self.modify(tracker, bad=bad + 1)
        self.decide("ignore_bad_packet", reason=reason, bad_in_a_row=bad + 1)

    @Rule(
        Tracker(bad=MATCH.bad),
        Settings(probe_after=MATCH.probe_after),
        TEST(bad_packets_persist),
        NOT(Request(kind="probe")),
        salience=39,
    )
    def request_probe(self, bad: int, probe_after: int) -> None:
        """Bad packets persist: the responses cannot be measured from the disturbances alone,
        so a probing signal is needed."""
        self.declare(Request(kind="probe"))
        self.decide("request_probe", bad_in_a_row=bad)

    @Rule(
        AS.packet << Packet(status="ok", h=MATCH.h),
        Settings(outlier_bound=MATCH.outlier_bound),
        TEST(gross_outlier),
        AS.tracker << Tracker(suspect=0, outlier=0),
        salience=30,
    )
    def hold_gross_outlier(self, packet: Packet, h: float, outlier_bound: float, tracker: Tracker) -> None:
        """A single gross outlier is more likely a measurement fault than a model change:
        wait for the next packet to confirm it."""
        self.retract(packet)
        self.modify(tracker, outlier=1, bad=0)
        self.decide("hold_outlier", h=h)

    @Rule(
        AS.packet << Packet(status="ok", h=MATCH.h),
        Settings(tolerance=MATCH.tolerance),
        TEST(beyond_tolerance),
        AS.tracker << Tracker(suspect=MATCH.suspect, outlier=MATCH.outlier),
        salience=20,
    )
    def count_beyond_tolerance(
        self, packet: Packet, h: float, tolerance: float, tracker: Tracker, suspect: int, outlier: int
    ) -> None:
        """The current model no longer matches this packet (h beyond tolerance); a change is
        suspected once it persists."""
        self.retract(packet)
        count = suspect + 1 + outlier
        self.modify(tracker, suspect=count, outlier=0, bad=0)
        self.decide("beyond_tolerance", h=h, in_a_row=count)

    @Rule(
        AS.packet << Packet(status="ok", h=MATCH.h),
        Settings(tolerance=MATCH.tolerance, hysteresis=MATCH.hysteresis),
        TEST(within_hysteresis_band),
        AS.tracker << Tracker(suspect=P(lambda k: k > 0)),
        salience=20,
    )
    def hold_suspicion_in_hysteresis(
        self, packet: Packet, h: float, tolerance: float, hysteresis: float, tracker: Tracker
    ) -> None:
        """h is back within tolerance but not clearly: hysteresis keeps the suspicion until it is."""
        self.retract(packet)
        self.modify(tracker, outlier=0, bad=0)
        self.decide("hold_suspicion", h=h)

    @Rule(
        AS.packet << Packet(status="ok", h=MATCH.h),
        Settings(tolerance=MATCH.tolerance),
        TEST(within_tolerance),
        AS.tracker << Tracker(suspect=0),
        salience=20,
    )
    def healthy(self, packet: Packet, h: float, tolerance: float, tracker: Tracker) -> None:
        """h is within tolerance: the structure matches the current model."""
        self.retract(packet)
        self.modify(tracker, outlier=0, bad=0)
        self.decide("healthy", h=h)

    @Rule(
        AS.packet << Packet(status="ok", h=MATCH.h),
        Settings(tolerance=MATCH.tolerance, hysteresis=MATCH.hysteresis),
        TEST(clearly_within_tolerance),
        AS.tracker << Tracker(suspect=P(lambda k: k > 0)),
        salience=20,
    )
    def clear_suspicion(self, packet: Packet, h: float, tolerance: float, hysteresis: float, tracker: Tracker) -> None:
        """h is clearly back within tolerance (below it by the hysteresis): the suspicion is cleared."""
        self.retract(packet)
        self.modify(tracker, suspect=0, outlier=0, bad=0)
        self.decide("healthy", h=h, cleared=True)

    @Rule(
        AS.tracker << Tracker(suspect=MATCH.suspect, identifying=False),
        Settings(persistence=MATCH.persistence),
        TEST(suspicion_persists),
        salience=10,
    )
    def request_identification(self, tracker: Tracker, suspect: int, persistence: int) -> None:
        """h has stayed beyond tolerance for `persistence` packets: the change is real, so the
        identification cycle runs."""
        self.modify(tracker, identifying=True)
        self.declare(Request(kind="identify"))
        self.decide("request_identification", in_a_row=suspect)

    @Rule(
        AS.drift << Drift(residual=MATCH.residual, h=MATCH.h),
        Settings(frequency_tolerance=MATCH.frequency_tolerance, tolerance=MATCH.tolerance),
        TEST(frequency_drift),
        AS.tracker << Tracker(drifting=MATCH.drifting),
        salience=19,
    )
    def count_frequency_drift(
        self,
        drift: Drift,
        residual: float,
        h: float,
        frequency_tolerance: float,
        tolerance: float,
        tracker: Tracker,
        drifting: int,
    ) -> None:
        """The form matches (h within tolerance) but the frequencies are off the model in use by
        more than their tolerance, which J's shape term can hide (a uniform stiffness loss keeps
        the shapes): drift within the same form is suspected once it persists."""
        self.retract(drift)
        self.modify(tracker, drifting=drifting + 1)
        self.decide("frequency_drift", residual=residual, in_a_row=drifting + 1)

    @Rule(
        AS.drift << Drift(residual=MATCH.residual),
        Settings(frequency_tolerance=MATCH.frequency_tolerance),
        TEST(frequency_within),
        AS.tracker << Tracker(drifting=P(lambda k: k > 0)),
        salience=19,
    )
    def clear_frequency_drift(
        self, drift: Drift, residual: float, frequency_tolerance: float, tracker: Tracker
    ) -> None:
        """The frequencies are back within their tolerance: the drift suspicion is cleared."""
        self.retract(drift)
        self.modify(tracker, drifting=0)
        self.decide("frequency_drift_cleared", residual=residual)

    @Rule(
        AS.drift << Drift(residual=MATCH.residual, h=MATCH.h),
        Settings(frequency_tolerance=MATCH.frequency_tolerance, tolerance=MATCH.tolerance),
        TEST(drift_not_counted),
        Tracker(drifting=0),
        salience=18,
    )
    def frequencies_not_drifting(
        self, drift: Drift, residual: float, h: float, frequency_tolerance: float, tolerance: float
    ) -> None:
        """No drift to count: the frequencies match the model in use, or h is beyond tolerance
        and a change of form is judged instead."""
        self.retract(drift)

    @Rule(
        AS.tracker << Tracker(drifting=MATCH.drifting, suspect=0, identifying=False),
        Settings(persistence=MATCH.persistence),
        TEST(drift_persists),
        salience=9,
    )
    def request_parameter_identification(self, tracker: Tracker, drifting: int, persistence: int) -> None:
        """The frequencies have stayed off the model in use for `persistence` packets while h
        is within tolerance: the form still matches but its parameters have drifted, so
        parameter identification runs on the form in use (not a model search), then a redesign."""
        self.modify(tracker, identifying=True, drifting=0)
        self.declare(Request(kind="identify_parameters"))
        self.decide("request_parameter_identification", in_a_row=drifting)

    @Rule(
        AS.ident << Identification(match=False, model=MATCH.model, J=MATCH.J),
        Settings(outside_model_space="keep"),
        salience=14,
    )
    def keep_controller_outside_model_space(self, ident: Identification, model: str, J: float) -> None:
        """No model of R is within epsilon: the plant may not be in the model space, and a
        controller designed for a model the data do not match may do worse than the one in
        use. The controller in use stays, and an alarm is raised."""
        self.retract(ident)
        self.decide("outside_model_space", model=model, J=J, alarm=True, action="keep")

    @Rule(
        AS.ident << Identification(model=MATCH.model, J=MATCH.J, match=MATCH.match, differs_from_in_use=False),
        Controller(model=MATCH.model),
        salience=13,
    )
    def identified_model_in_use(self, ident: Identification, model: str, J: float, match: bool) -> None:
        """The identification returns the model the controller in use was designed for, at
        parameters within the cache tolerance of its own: nothing new is scheduled, and a
        controller waiting for the dwell time is dropped."""
        self.retract(ident)
        dropped = self._drop_pending()
        self.decide("model_in_use", model=model, J=J, match=match, dropped_pending=dropped)

    @Rule(
        AS.ident << Identification(model=MATCH.model, J=MATCH.J, differs_from_pending=False),
        Pending(model=MATCH.model),
        salience=13,
    )
    def identified_model_pending(self, ident: Identification, model: str, J: float) -> None:
        """The identification returns the model whose controller already waits for the dwell
        time, at parameters within the cache tolerance of its own: nothing new is scheduled."""
        self.retract(ident)
        self.decide("already_pending", model=model, J=J)

    @Rule(
        AS.ident
        << Identification(
            match=True, cached=True, model=MATCH.model, t=MATCH.t, current_unstable=MATCH.current_unstable
        ),
        salience=12,
    )
    def reuse_cached_gain(self, ident: Identification, model: str, t: float, current_unstable: bool) -> None:
        """A gain precomputed for this model and a parameter set within the cache tolerance is
        stored with the model: reuse it instead of redesigning."""
        self.retract(ident)
        self.declare(
            Design(
                model=model,
                ok=True,
                stable=True,
                current_unstable=current_unstable,
                t=t,
                reason="cached",
                source="cache",
            )
        )
        self.decide("reuse_cached_gain", model=model)

    @Rule(AS.ident << Identification(match=True, cached=False, model=MATCH.model, J=MATCH.J), salience=10)
    def request_design(self, ident: Identification, model: str, J: float) -> None:
        """The identified model matches within epsilon: design a new controller for it."""
        self.retract(ident)
        self.declare(Request(kind="design", model=model))
        self.decide("request_design", model=model, J=J)

    @Rule(
        AS.ident << Identification(match=False, model=MATCH.model, J=MATCH.J),
        Settings(outside_model_space="best"),
        salience=10,
    )
    def warn_outside_model_space(self, ident: Identification, model: str, J: float) -> None:
        """No model of R is within epsilon, and the knowledge file asks for the best model
        found (outside_model_space = "best"): it is used, with a warning."""
        self.retract(ident)
        self.declare(Request(kind="design", model=model, warning=True))
        self.decide("outside_model_space", model=model, J=J, warning=True, action="design")

    @Rule(AS.design << Design(ok=False, model=MATCH.model, reason=MATCH.reason), salience=15)
    def keep_controller_design_failed(self, design: Design, model: str, reason: str) -> None:
        """The design failed: the previous controller stays, and an alarm is raised."""
        self.retract(design)
        self.decide("keep_previous_controller", model=model, reason=reason, alarm=True)

    @Rule(AS.design << Design(ok=True, stable=False, model=MATCH.model), salience=15)
    def keep_controller_unstable_design(self, design: Design, model: str) -> None:
        """The new closed loop is predicted unstable on the identified model: the previous
        controller stays, and an alarm is raised."""
        self.retract(design)
        self.decide("keep_previous_controller", model=model, reason="new closed loop unstable", alarm=True)

    @Rule(AS.design << Design(ok=True, stable=True, current_unstable=True, model=MATCH.model), salience=14)
    def swap_on_instability(self, design: Design, model: str) -> None:
        """The controller in use is unstable on the identified model: swap at once, dwell time or not."""
        self.retract(design)
        self._drop_pending()
        self.declare(Request(kind="swap", model=model, source="design"))
        self.decide("swap_controller", model=model, instability=True)

    @Rule(
        AS.design << Design(ok=True, stable=True, current_unstable=False, model=MATCH.model, t=MATCH.t),
        Controller(since=MATCH.since),
        Settings(dwell_time=MATCH.dwell_time),
        TEST(dwell_elapsed),
        NOT(Hold()),
        salience=12,
    )
    def swap_controller(self, design: Design, model: str, t: float, since: float, dwell_time: float) -> None:
        """A stable controller for the identified model is ready and the dwell time has passed: swap."""
        self.retract(design)
        self._drop_pending()
        self.declare(Request(kind="swap", model=model, source="design"))
        self.decide("swap_controller", model=model)

    @Rule(
        AS.design << Design(ok=True, stable=True, current_unstable=False, model=MATCH.model, t=MATCH.t),
        Controller(since=MATCH.since),
        Settings(dwell_time=MATCH.dwell_time),
        TEST(dwell_not_elapsed),
        NOT(Hold()),
        salience=12,
    )
    def defer_swap_for_dwell(self, design: Design, model: str, t: float, since: float, dwell_time: float) -> None:
        """The last swap was less than the dwell time ago and nothing is unstable: the new
        controller waits, so switching does not chatter."""
        self.retract(design)
        replaced = self._drop_pending()  # a newer design supersedes the one waiting
        self.declare(Pending(model=model))
        self.decide("defer_swap", model=model, wait_s=dwell_time - (t - since), replaced=replaced)

    @Rule(
        AS.design << Design(ok=True, stable=True, current_unstable=False, model=MATCH.model),
        Hold(rule=MATCH.hold),
        salience=13,
    )
    def hold_swap_for_rule(self, design: Design, model: str, hold: str) -> None:
        """A rule of the knowledge file holds controller swaps: the controller designed for the
        identified model waits as pending until the hold is released (instability is not held)."""
        self.retract(design)
        replaced = self._drop_pending()
        self.declare(Pending(model=model))
        self.decide("hold_swap", model=model, held_by=hold, replaced=replaced)


def rule_names(engine_class: type = MonitorRules) -> tuple[str, ...]:
    """The rules of ``engine_class``: the built-in ones in definition order, then those a
    subclass adds (the declarative rules of a knowledge file, in file order)."""
    names: dict[str, None] = {}
    for cls in reversed(engine_class.__mro__):
        for name, value in vars(cls).items():
            if isinstance(value, Rule):
                names[name] = None
    return tuple(names)


RULE_NAMES = rule_names(MonitorRules)

logging.getLogger(__name__).addHandler(logging.NullHandler())
