"""The monitor: packets in, decisions out, with identification and redesign on request.

For each packet the monitor computes the monitoring criterion h, J of
Eq. (56) of the packet against the model that will be in use (Sec. III and V):
the controller in use, or the controller waiting for the dwell time once its
design is ready (judging against the old model would re-identify the same
change every ``persistence`` packets while the swap waits).  It hands the
packet to the rules.  The rules decide; the monitor does the work they
request through the library's public functions (``identify_model``,
``design_controller``) and reports the results back as facts.  The previous
controller stays in use until a new one is swapped in.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Any, Callable, Mapping

import numpy as np

from cmr_kb.control import design_controller, design_model, spectral_abscissa
from cmr_kb.control.margins import evaluation_model, is_stable
from cmr_kb.errors import CmrKbError, PacketError
from cmr_kb.identify import ModelEvaluator, frequency_residual, identify_model, identify_parameters
from cmr_kb.kb import DiscriminationNet, KnowledgeBase
from cmr_kb.modal import ModalPacket, packet_from_mapping
from cmr_kb.rules.declarative import engine_class_for
from cmr_kb.rules.engine import DEFAULT_STEP_LIMIT, Decision
from cmr_kb.rules.eventlog import EventLog
from cmr_kb.rules.facts import (
    Changes,
    Controller,
    Drift,
    Identification,
    Packet,
    Pending,
    Request,
    Tracker,
    initial_facts,
)
from cmr_kb.rules.facts import Design as DesignFact

__all__ = ["Monitor", "ControllerInUse", "monitoring_criterion"]

#: The value a model takes for a slot no frame sets (an end is free, a point load 0).
_UNSET: dict[str, Any] = {"left": "free", "right": "free", "tip_mass": 0.0, "tip_inertia": 0.0}


@dataclass
class ControllerInUse:
    """The controller in use: the model it was designed for, its parameter set and gain.

    ``design`` is the :class:`cmr_kb.control.DesignReport` the gain came from (None for a gain
    handed in from outside): what the loop reports of its authority (r, the target damping).
    ``rolloff_pole`` is the discrete pole of the controller's roll-off filter on its outputs
    (:mod:`cmr_kb.control.rolloff`; 0: G acts on the outputs themselves).  ``off``: the loop
    switched the feedback off (:meth:`Monitor.feedback_off`); G is then zero until the next swap.
    """

    model: str
    parameters: dict[str, float] = field(default_factory=dict)
    G: np.ndarray | None = None
    since: float = float("-inf")
    design: Any = None
    rolloff_pole: float = 0.0
    off: bool = False


def monitoring_criterion(
    kb: KnowledgeBase, packet: ModalPacket, model: str, parameters: Mapping[str, Any] | None = None
) -> float:
    """h: the model evaluation J of Eq. (56) of ``packet`` against ``model`` (Sec. III, V)."""
    return ModelEvaluator.for_knowledge(kb, packet, parameters).J(model)


def _held_positions(kb: KnowledgeBase) -> set[float]:
    """Positions [m] where some model of the space holds the beam (a clamped or pinned end, a support)."""
    from cmr_kb.structures import spec_for_frame

    held: set[float] = set()
    for name in kb.candidates():
        spec = spec_for_frame(kb, name, {})
        if spec.left in ("clamped", "pinned"):
            held.add(0.0)
        if spec.right in ("clamped", "pinned"):
            held.add(float(spec.length))
        held.update(float(x) for x in spec.supports)
    return held


def _non_finite(packet: ModalPacket) -> str:
    """Why a packet's numbers cannot be used (NaN or infinite values, a frequency <= 0); "" if they can."""
    omega = np.asarray(packet.omega, float)
    bad = int(np.count_nonzero(~np.isfinite(omega)))
    if bad:
        return f"non-finite frequencies ({bad} of {omega.size})"
    if np.any(omega <= 0):
        return f"a frequency <= 0 ({float(omega.min()):g} rad/s)"
    if packet.shapes is not None:
        shapes = np.asarray(packet.shapes, float)
        bad = int(np.count_nonzero(~np.isfinite(shapes)))
        if bad:
            return f"non-finite mode shapes ({bad} of {shapes.size} values)"
    if packet.damping is not None and not np.all(np.isfinite(np.asarray(packet.damping, float))):
        return "non-finite damping ratios"
    return ""


class Monitor:
    """Watch a stream of modal packets and decide when to identify and swap controllers.

    Parameters
    ----------
    kb : KnowledgeBase
        The model space and its [monitoring] thresholds.
    model : str
        The model the controller in use was designed for.
    parameters : mapping, optional
        Its parameter set.
    G : ndarray, optional
        The gain in use (None: the default control).
    design_options : mapping, optional
        Keyword arguments for :func:`cmr_kb.control.design_controller`
        (sensing, pairs, q, r, damping_ratio).
    log : EventLog, optional
        Where events go (in memory when omitted).
    step_limit : int
        Most rule firings per packet.
    identify : callable, optional
        Used instead of :func:`cmr_kb.identify.identify_model`, with its signature
        ``(kb, packet, search, parameters=..., net=...)`` and a result with ``model``,
        ``J``, ``match``, ``evaluations`` and ``models_in_space`` (EST or the
        identification cycle plug in here).
    astar_fallback : bool
        When best-first finds no model within epsilon, continue with A* before the data
        are declared outside the model space (:func:`cmr_kb.identify.identify_model`'s
        ``astar_fallback``, passed to ``identify``, which must then accept it).  The
        identification event logs ``fallback = true`` when A* ran.
    """

    def __init__(
        self,
        kb: KnowledgeBase,
        model: str,
        parameters: Mapping[str, Any] | None = None,
        G: np.ndarray | None = None,
        design_options: Mapping[str, Any] | None = None,
        log: EventLog | None = None,
        step_limit: int = DEFAULT_STEP_LIMIT,
        identify: Callable[..., Any] | None = None,
        astar_fallback: bool = False,
    ):
        kb.frame(model)
        self.identify = identify or identify_model
        self.astar_fallback = astar_fallback
        self.kb = kb
        self.net = DiscriminationNet.from_knowledge(kb)
        self.settings = kb.monitoring
        self.controller = ControllerInUse(model, dict(parameters or {}), G)
        self.design_options = dict(design_options or {})
        self.log = log or EventLog()
        self.step_limit = step_limit
        self.gain_cache: list[ControllerInUse] = []
        self._identified: dict[str, dict[str, float]] = {}  # model -> the parameters last identified for it
        self.pending: ControllerInUse | None = None  # designed, waiting for the dwell time
        self.seq = 0
        self.last_time = -math.inf  # the time of the latest packet whose time was accepted
        self.identifications = 0
        self.swaps = 0  # new gains for another form
        self.retunes = 0  # new gains for the form in use, at new parameters
        # The built-in rules and the knowledge file's [[rules]].
        self.engine = engine_class_for(kb)()
        self.engine.reset()
        self._change_slots = [slot for group in kb.header.characteristic_groups for slot in group]
        self._changes: list[tuple[float, frozenset[str]]] = []  # (t, what changed) per identified change
        self._last_identified = model
        self._stale_identifying = False
        for fact in initial_facts(self.settings, model, self._change_slots):
            self.engine.declare(fact)
        self._last_packet: ModalPacket | None = None
        self._last_raw: ModalPacket | None = None  # the last finite packet as it came, every sensor
        self.sensor_faults: dict[float, str] = {}  # sensor x [m] -> dead, stuck or missing
        self._held_at = _held_positions(kb)
        self._known_sensors: set[float] = set()  # every sensor position a packet has had
        self.last_fired: list[str] = []
        self.last_agenda: list[str] = []
        self._logged = 0
        self._response_key: tuple[Any, ...] | None = None  # (parameter set, sensors) of the responses kept
        self._responses: dict[str, Any] = {}  # model -> its response at that parameter set and sensors

    # -- facts -----------------------------------------------------------------------------
    def _fact(self, cls: type) -> Any:
        return next((f for f in self.engine.facts.values() if isinstance(f, cls)), None)

    @property
    def judged_against(self) -> ControllerInUse:
        """The controller whose model packets are judged against: the pending one once its
        design is ready, else the one in use."""
        return self.pending or self.controller

    def _requests(self) -> list[Any]:
        return [f for f in self.engine.facts.values() if isinstance(f, Request) and f["kind"] != "probe"]

    # -- the stream ------------------------------------------------------------------------
    def process(self, packet: ModalPacket | Mapping[str, Any], t: float | None = None) -> list[Decision]:
        """Handle one packet (a ModalPacket, or a raw mapping that may be malformed) at time ``t`` [s].

        ``t`` must be finite and not earlier than the previous packet's (the persistence, dwell
        and chatter windows are spans of time). A packet whose time is not is refused: it is
        logged as a bad packet with the reason, and the rules see it at the previous time.
        """
        seq = self.seq
        self.seq += 1
        t, refused = self._checked_time(float(seq) if t is None else t)
        status, reason, h, drift = "ok", "", float("nan"), float("nan")
        if refused:
            status, reason = "bad", refused
        else:
            try:
                if not isinstance(packet, ModalPacket):
                    packet = packet_from_mapping(packet)
                packet, status, reason, h, drift = self._judge(packet, t)
            except PacketError as exc:
                status, reason = "bad", str(exc).split(": ", 1)[-1]
        self.log.write("packet", seq=seq, t=t, h=h, status=status, reason=reason, frequency_residual=drift)
        if status == "ok":
            assert isinstance(packet, ModalPacket)  # "ok" only once packet_from_mapping made it one
            self._last_packet = packet
            for request in [f for f in self.engine.facts.values() if isinstance(f, Request) and f["kind"] == "probe"]:
                self.engine.retract(request)  # good data again: the probe request is answered
        self._count_changes(t)
        if self._stale_identifying:
            self.engine.modify(self._fact(Tracker), identifying=False)
            self._stale_identifying = False
        first = len(self.engine.decisions)
        first_fired = len(self.engine.fired)
        self._logged = first
        self.engine.declare(Packet(seq=seq, t=t, h=h, status=status, reason=reason))
        if status == "ok":
            self.engine.declare(Drift(residual=drift, h=h, t=t))
        # The agenda the packet raises, before any rule fires (what the Rules screen shows).
        added, removed = self.engine.get_activations()
        self.engine.strategy.update_agenda(self.engine.agenda, added, removed)
        self.last_agenda = [a.rule.__name__ for a in reversed(self.engine.agenda.activations)]
        self._run(t, seq)
        self._serve(t, seq)
        decisions = self.engine.decisions[first:]
        self.last_fired = [f.rule for f in self.engine.fired[first_fired:]]
        # The record of firings is only needed per packet: keep a long-running monitor small.
        self.engine.fired.clear()
        self.engine.decisions.clear()
        return decisions

    def _judge(self, packet: ModalPacket, t: float) -> tuple[ModalPacket, str, str, float, float]:
        """``(packet, status, reason, h, frequency residual)`` of a packet that arrived in time;
        the packet returned is without the sensors found faulty."""
        h, drift = float("nan"), float("nan")
        finite = _non_finite(packet)
        if not finite:
            packet = self._screen_sensors(packet, t)
        if finite:
            return packet, "bad", finite, h, drift
        if packet.shapes is not None and packet.shapes.shape[1] == 0:
            return packet, "bad", "no working sensor left in the packet", h, drift
        if len(packet.omega) < self.settings.min_modes:
            return packet, "bad", f"{len(packet.omega)} modes, fewer than {self.settings.min_modes}", h, drift
        if packet.coherence is not None and packet.coherence < self.settings.min_coherence:
            return (packet, "bad", f"coherence {packet.coherence:.3g} below {self.settings.min_coherence:g}", h, drift)
        reference = self.judged_against
        # One evaluation of the model serves h and the frequency residual.
        evaluator = ModelEvaluator.for_knowledge(self.kb, packet, reference.parameters)
        evaluator.response_of = self._kept_responses(evaluator.response_of, reference, packet)
        h = evaluator.J(reference.model)
        drift = frequency_residual(self.kb, reference.model, packet, reference.parameters, evaluator).mean
        return packet, "ok", "", h, drift

    def _checked_time(self, t: Any) -> tuple[float, str]:
        """``(t, "")`` for a finite time not before the last one, else the last time (or 0 before
        any) and why ``t`` is refused."""
        try:
            value = float(t)
        except (TypeError, ValueError, OverflowError):
            value = math.nan
        fallback = self.last_time if math.isfinite(self.last_time) else 0.0
        if not math.isfinite(value):
            return fallback, f"packet time {str(t)[:40]} is not a finite number of seconds; packet refused"
        if value < self.last_time:
            return fallback, (
                f"packet time {value:.6g} s is earlier than the previous packet's "
                f"({self.last_time:.6g} s); packet refused"
            )
        self.last_time = value
        return value, ""

    def _kept_responses(
        self, response_of: Callable[[str], Any], reference: ControllerInUse, packet: ModalPacket
    ) -> Callable[[str], Any]:
        """``response_of`` with the responses kept while the parameter set and sensors stay.

        The model judged against changes only on a swap or a design, yet resolving its
        slots into a beam spec took a fifth of the monitor's own per-packet work (twice a
        packet: for h and for the frequency residual); the response itself is the same
        object ``modal_response`` caches.
        """
        key = (repr(sorted(reference.parameters.items())), packet.sensors_x)
        if key != self._response_key:
            self._response_key, self._responses = key, {}
        kept = self._responses

        def response(name: str) -> Any:
            found = kept.get(name)
            if found is None:
                found = kept[name] = response_of(name)
            return found

        return response

    def _screen_sensors(self, packet: ModalPacket, t: float) -> ModalPacket:
        """The packet without the sensors its own data show dead or stuck; changes are logged.

        Dead: the sensor's shape value is exactly 0 in every mode (no mode has a node at a
        sensor in every mode).  Stuck: its column repeats the previous packet's exactly while
        another sensor's changed (measurement noise changes every value of a live sensor).
        Missing: a sensor of an earlier packet is absent.  J is then computed at the
        sensors left, as a packet from fewer sensors would be.
        """
        previous, self._last_raw = self._last_raw, packet
        if packet.shapes is None or packet.sensors_x is None:
            return packet
        shapes = np.asarray(packet.shapes, float)
        xs = list(packet.sensors_x)
        found: dict[float, tuple[str, str]] = {}
        # The packet is finite here, so "every value is 0" is "no value is nonzero".
        live = [bool(v) for v in np.any(shapes, axis=0).ravel()]
        for j, x in enumerate(xs):
            # Where a model of R holds the beam, a zero in every mode is a support, not a dead sensor.
            if not live[j] and not any(abs(x - h) < 1e-9 for h in self._held_at):
                found[x] = ("dead", "its shape value is exactly 0 in every mode")
        if previous is not None and previous.shapes is not None and previous.sensors_x is not None:
            before = np.asarray(previous.shapes, float)
            n = min(shapes.shape[0], before.shape[0])
            # A column of zeros repeats under any noise: it is a support or a dead sensor (above),
            # and says nothing about whether the live sensors' data changed.
            if tuple(previous.sensors_x) == tuple(xs) and len(set(xs)) == len(xs):
                # The same sensors as before (the usual case): one comparison of the two arrays.
                known = [True] * len(xs)
                repeats: list[bool] = np.all(before[:n] == shapes[:n], axis=0).tolist()
            else:  # per position, the last column at a position standing for it
                old = {x: before[:, j] for j, x in enumerate(previous.sensors_x)}
                live_at = {x: live[j] for j, x in enumerate(xs)}
                repeats_at = {x: x in old and np.array_equal(old[x][:n], shapes[:n, j]) for j, x in enumerate(xs)}
                known = [x in old for x in xs]
                live = [live_at[x] for x in xs]
                repeats = [repeats_at[x] for x in xs]
            if any(live[j] and known[j] and not repeats[j] for j in range(len(xs))):
                for j, x in enumerate(xs):
                    if live[j] and repeats[j] and x not in found:
                        found[x] = (
                            "stuck",
                            "its column repeats the previous packet's exactly while other sensors' changed",
                        )
        self._known_sensors.update(xs)
        for x in sorted(self._known_sensors):
            if x not in xs:
                found[x] = ("missing", "in earlier packets, absent from this one")
        for x, (state, reason) in found.items():
            if self.sensor_faults.get(x) != state:
                self.log.write(
                    "sensor_fault",
                    t=t,
                    x=x,
                    state=state,
                    reason=reason,
                    action="left out of h and of identification"
                    if state != "missing"
                    else "h and identification use the sensors present",
                )
        for x in [x for x in self.sensor_faults if x not in found]:
            self.log.write(
                "sensor_recovered",
                t=t,
                x=x,
                was=self.sensor_faults[x],
                reason="its data look live again",
                action="back in h and identification",
            )
        self.sensor_faults = {x: state for x, (state, _) in found.items()}
        drop = [j for j, x in enumerate(xs) if x in found]
        if not drop:
            return packet
        keep = [j for j in range(len(xs)) if j not in drop]
        return replace(packet, shapes=shapes[:, keep], sensors_x=tuple(xs[j] for j in keep))

    def _run(self, t: float, seq: int) -> None:
        """Run the rules and log their decisions as they are made, before any work they request."""
        self.engine.run(self.step_limit)
        for d in self.engine.decisions[self._logged :]:
            self.log.write("decision", t=t, seq=seq, **d.to_dict())
        self._logged = len(self.engine.decisions)
        pending = self._fact(Pending)
        self.pending = (
            None if pending is None else self._cached(pending["model"], self._parameters_for(pending["model"]))
        )

    def _serve(self, t: float, seq: int) -> None:
        # One identification per packet: a file's rule whose conditions still hold after an
        # identification (on Tracker.bad, say) would otherwise ask again at once, forever.
        identified = False
        while requests := self._requests():
            for request in requests:
                kind = request["kind"]
                self.engine.retract(request)
                if kind in ("identify", "identify_parameters"):
                    if identified:
                        self.log.write(
                            "request_dropped",
                            t=t,
                            seq=seq,
                            kind=kind,
                            source=request.get("source", ""),
                            reason="one identification per packet",
                        )
                        # The tracker stays "identifying" for the rest of this packet (so the rule
                        # does not ask again at once); the next packet clears it.
                        self._stale_identifying = True
                        continue
                    identified = True
                if kind == "identify":
                    self._identify(t)
                elif kind == "identify_parameters":
                    self._identify_parameters(t)
                elif kind == "design":
                    self._design(request["model"], t)
                elif kind == "swap":
                    self._swap(request["model"], t)
                self._run(t, seq)

    def _begin_identification(self) -> ModalPacket | None:
        """Clear the tracker's counts for the identification now starting; the last good packet
        to identify from (None when none is held)."""
        self.engine.modify(self._fact(Tracker), suspect=0, identifying=False, drifting=0)
        return self._last_packet

    def _identify(self, t: float) -> None:
        """Identify the model of the last good packet: the one place identification happens."""
        packet = self._begin_identification()
        if packet is None:
            return
        params = self.controller.parameters
        fallback = {"astar_fallback": True} if self.astar_fallback else {}
        result = self.identify(self.kb, packet, "best-first", parameters=params, net=self.net, **fallback)
        # An identification that fits parameters too (the cycle, EST) hands them over; model
        # identification alone keeps the parameter set it searched at.
        found = dict(getattr(result, "parameters", None) or params)
        self._declare_identification(
            result.model,
            result.J,
            result.match,
            found,
            result.evaluations,
            result.models_in_space,
            t,
            fallback=bool(getattr(result, "fallback", False)),
        )

    def _identify_parameters(self, t: float) -> None:
        """Parameter identification on the form in use (the frequencies drifted, the form holds)."""
        packet = self._begin_identification()
        if packet is None:
            return
        model = self.controller.model
        fit = identify_parameters(self.kb, model, packet, prior=self.controller.parameters or None)
        self._declare_identification(
            model, fit.J, fit.J <= self.kb.header.epsilon, dict(fit.parameters), 0, self.net.models_in_space, t
        )

    def _declare_identification(
        self,
        model: str,
        J: float,
        match: bool,
        found: dict[str, float],
        evaluations: int,
        models_in_space: int,
        t: float,
        fallback: bool = False,
    ) -> None:
        self._identified[model] = found
        in_use = (
            not self.controller.off
            and model == self.controller.model
            and self._close(found, self.controller.parameters)
        )
        pending = (
            self.pending is not None and model == self.pending.model and self._close(found, self.pending.parameters)
        )
        self.identifications += 1
        self._record_change(model, match, t)
        # The log says "match" only for J <= epsilon.  An identification may still be taken without
        # one (a self-tuner takes its fit whatever J): that is logged as accepted, not as a match.
        within = bool(J <= self.kb.header.epsilon)
        taken: dict[str, bool] = {"accepted": True} if match and not within else {}
        if fallback:
            taken["fallback"] = True
        self.log.write(
            "identification",
            t=t,
            model=model,
            J=J,
            match=within,
            evaluations=evaluations,
            models_in_space=models_in_space,
            parameters=found,
            **taken,
        )
        cached = self._cached(model, found)
        self.engine.declare(
            Identification(
                model=model,
                J=J,
                match=match,
                cached=cached is not None,
                t=t,
                differs_from_in_use=not in_use,
                differs_from_pending=not pending,
                current_unstable=self._current_unstable(model, found),
            )
        )

    def _record_change(self, model: str, match: bool, t: float) -> None:
        """Note an identification within epsilon that returned another model than the last one,
        with the characteristic slots whose values differ (what came or went)."""
        if not match or model == self._last_identified:
            return
        before, after = self.kb.slot_values(self._last_identified), self.kb.slot_values(model)
        # An unset end is free and an unset tip mass 0: compare the values a model takes.
        changed = {
            slot
            for slot in self._change_slots
            if before.get(slot, _UNSET.get(slot)) != after.get(slot, _UNSET.get(slot))
        }
        self._changes.append((t, frozenset({"model", *changed})))
        self._last_identified = model
        self._count_changes(t)

    def _count_changes(self, t: float) -> None:
        """Bring the Changes fact to the counts within the change window before ``t`` (a new
        fact only when a count changes, so rules reading it fire on changes only)."""
        window = self.settings.change_window
        self._changes = [(when, what) for when, what in self._changes if t - when < window]
        counts = {key: sum(key in what for _, what in self._changes) for key in ("model", *self._change_slots)}
        fact = self._fact(Changes)
        if fact is None:
            self.engine.declare(Changes(**counts))
        elif any(fact.get(k) != v for k, v in counts.items()):
            self.engine.modify(fact, **counts)

    def _parameters_for(self, model: str) -> dict[str, float]:
        """The parameter set last identified for ``model`` (else the controller's in use)."""
        return self._identified.get(model, self.controller.parameters)

    def _close(self, a: Mapping[str, float], b: Mapping[str, float]) -> bool:
        """Two parameter sets within the cache tolerance of each other (same slots)."""
        tol = self.settings.cache_tolerance
        return set(a) == set(b) and all(abs(a[k] - v) <= tol * max(abs(v), 1e-300) for k, v in b.items())

    def _cached(self, model: str, params: Mapping[str, float]) -> ControllerInUse | None:
        """The latest stable gain designed for ``model`` at parameters within the cache tolerance."""
        for entry in reversed(self.gain_cache):
            if entry.model == model and self._close(entry.parameters, params):
                return entry
        return None

    def _current_unstable(self, model: str, params: Mapping[str, float]) -> bool:
        if self.controller.off:
            # No feedback is acting: a stable design for the identified model goes in at once,
            # as for an unstable one, without waiting for the dwell time.
            return True
        G = self.controller.G
        if G is None:
            return False
        options = {
            k: v
            for k, v in self.design_options.items()
            if k in ("sensing", "pairs", "damping_ratio", "zeta", "n_modes")
        }
        try:
            ss = design_model(self.kb, model, parameters=params, **options)
        except CmrKbError:
            return False
        if ss.B.shape[1] != G.shape[0] or ss.C.shape[0] != G.shape[1]:
            return False
        rate = self.design_options.get("rate_hz")
        if rate is not None:
            # The controller runs sampled and delayed: judge the gain so, on all the model's modes.
            delay = 1.0 if self.design_options.get("delay", True) else 0.0
            return not is_stable(evaluation_model(ss), G, 1.0 / rate, delay, rolloff_pole=self.controller.rolloff_pole)
        return spectral_abscissa(ss.A - ss.B @ G @ ss.C) >= 0

    def feedback_off(self, t: float) -> None:
        """The loop switched its feedback off at ``t`` [s] (a divergence its own signals showed,
        :class:`cmr_kb.loop.guard.DivergenceWatch`): no gain acts until the next swap, and the form
        is identified again at the next packet."""
        G = self.controller.G
        self.controller = replace(
            self.controller, G=None if G is None else np.zeros_like(G), design=None, rolloff_pole=0.0, off=True
        )
        self.engine.declare(Request(kind="identify", source="feedback_off"))
        self.log.write("controller_off", t=t, model=self.controller.model)

    def _design(self, model: str, t: float) -> None:
        params = self._parameters_for(model)
        try:
            report = design_controller(self.kb, model, parameters=params, simulate=False, **self.design_options)
        except CmrKbError as exc:
            self.log.write("design", t=t, model=model, ok=False, stable=False, reason=str(exc))
            self.engine.declare(
                DesignFact(model=model, ok=False, stable=False, current_unstable=False, t=t, reason=str(exc))
            )
            return
        stable = report.design_loop.stable
        authority = (
            {}
            if report.margins is None
            else {
                "r": report.settings["r"],
                "target_damping": report.settings["target_damping"],
                "gain_margin_db": report.margins.gain_margin_db,
                "delay_margin_samples": report.margins.delay_margin_samples,
                "first_mode_damping": report.margins.first_mode_damping,
                "margins_met": report.margins.meets_goals,
            }
        )
        self.log.write(
            "design",
            t=t,
            model=model,
            ok=True,
            stable=stable,
            J=report.feedback.J,
            converged=report.feedback.converged,
            **authority,
        )
        if stable:
            self.gain_cache.append(
                ControllerInUse(model, dict(params), report.G, design=report, rolloff_pole=report.rolloff_pole)
            )
        self.engine.declare(
            DesignFact(
                model=model,
                ok=True,
                stable=stable,
                current_unstable=self._current_unstable(model, params),
                t=t,
                reason="",
            )
        )

    def _swap(self, model: str, t: float) -> None:
        """Put the controller designed for ``model`` in use.

        A change of form is a swap (``swaps``, a "swap" event); a new gain for the form in use at
        new parameters is a retune (``retunes``, a "retune" event with the parameters before and
        after).  The same controller again is neither; a gain after the feedback was switched off
        is a swap (from no feedback).
        """
        new = self._cached(model, self._parameters_for(model))
        if new is None:
            return
        old = self.controller
        if (
            new.model == old.model
            and new.parameters == old.parameters
            and (
                (new.G is None and old.G is None)
                or (new.G is not None and old.G is not None and np.array_equal(new.G, old.G))
            )
        ):
            return  # the same controller: not a swap
        self.controller = ControllerInUse(
            new.model, dict(new.parameters), new.G, since=t, design=new.design, rolloff_pole=new.rolloff_pole
        )
        self.engine.modify(self._fact(Controller), model=self.controller.model, since=t)
        # Back on after the divergence watch switched the feedback off: a swap from no feedback.
        if new.model == old.model and not old.off:
            self.retunes += 1
            self.log.write(
                "retune",
                t=t,
                model=new.model,
                parameters_before=dict(old.parameters),
                parameters_after=dict(new.parameters),
                source="rules",
            )
            return
        self.swaps += 1
        self.log.write("swap", t=t, **{"from": old.model, "to": self.controller.model, "source": "rules"})

    @property
    def controller_changes(self) -> int:
        """Swaps and retunes: how often a new gain was put in use."""
        return self.swaps + self.retunes
