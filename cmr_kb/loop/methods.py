"""The adaptive methods the loop compares: one constructor per method.

A method is a function ``(MethodContext) -> LoopController``.  The loop hands
every packet to the controller's ``on_packet``; a returned :class:`GainChange`
takes effect in the loop after the scenario's ``latency_s`` (the previous
controller stays active while identification and design run, as in the paper).

- ``cmr``: controller model replacement: the rules of :class:`cmr_kb.rules.Monitor`
  decide; the identification cycle of Corollary 3 (:func:`cmr_kb.identify.identify_cycle`:
  model and parameter identification in turn) finds the form and its parameters;
  redesign for them; swap.
- ``est``: the explicit self-tuning regulator, the paper's comparison: the same
  monitor, thresholds and design, but identification is parameter identification
  only, on the a-priori form (:func:`cmr_kb.identify.estimate_est`); a change of
  form can only distort its parameters.
- ``fixed``: the initial design, never changed.

The loop's ``packets`` hold the true plant's modal data, mass-normalized (with the
scenario's noise), so both fits use the mass scale of the shapes; ``signals`` packets
are mass-normalized only when the measured force acts at a sensor
(``MethodContext.mass_normalized``).
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Any, Callable, Mapping, Protocol

import numpy as np

from cmr_kb.control import DesignReport
from cmr_kb.errors import CmrKbError
from cmr_kb.identify import estimate_est, identify_cycle
from cmr_kb.kb import DiscriminationNet, KnowledgeBase
from cmr_kb.modal import ModalPacket
from cmr_kb.rules import Decision, EventLog, Monitor

__all__ = [
    "MethodContext",
    "GainChange",
    "LoopController",
    "FixedController",
    "MonitorController",
    "ParametricIdentification",
    "METHODS",
    "make_cmr",
    "make_est",
    "make_fixed",
]


@dataclass
class MethodContext:
    """What a method starts from: the model space, the initial design and its settings."""

    kb: KnowledgeBase
    initial_model: str
    initial_parameters: dict[str, Any]
    initial: DesignReport
    design_options: dict[str, Any]
    log: EventLog = field(default_factory=EventLog)
    #: Whether the packets' shapes have unit modal mass (the fits then use the mass scale).
    mass_normalized: bool = True


@dataclass(frozen=True)
class GainChange:
    """A new controller: the model and parameters it was designed for, its gain and its design."""

    model: str
    parameters: dict[str, Any]
    G: np.ndarray
    #: The design the gain came from (its settings: r, the target damping).
    design: DesignReport | None = None
    #: The controller's roll-off filter pole (cmr_kb.control.rolloff; 0: G acts on the outputs).
    rolloff_pole: float = 0.0


class LoopController(Protocol):
    """A method in the loop."""

    name: str
    log: EventLog

    def on_packet(self, packet: ModalPacket, t: float) -> GainChange | None:
        """Handle the packet that arrives at ``t`` [s]; a new controller to swap in, or None."""

    def feedback_off(self, t: float) -> None:
        """The loop switched the feedback off at ``t`` [s] (:class:`cmr_kb.loop.guard.DivergenceWatch`)."""


class FixedController:
    """The initial design, never changed (it still logs h for comparison)."""

    name = "fixed"

    def __init__(self, ctx: MethodContext):
        self.log = ctx.log
        self._ctx = ctx

    def on_packet(self, packet: ModalPacket, t: float) -> GainChange | None:
        from cmr_kb.rules import monitoring_criterion

        if len(packet.omega) == 0:
            self.log.write("packet", t=t, h=float("nan"), status="bad", reason=packet.source)
            return None
        h = monitoring_criterion(self._ctx.kb, packet, self._ctx.initial_model, self._ctx.initial_parameters)
        self.log.write("packet", t=t, h=h, status="ok", reason="")
        return None

    def feedback_off(self, t: float) -> None:
        """A fixed controller has nothing to put back: the feedback stays off."""


class MonitorController:
    """A method whose decisions the monitoring rules take (CMR; EST via ``identify``)."""

    def __init__(self, ctx: MethodContext, name: str = "cmr", identify: Callable[..., Any] | None = None):
        self.name = name
        self.log = ctx.log
        self.sensing = ctx.design_options.get("sensing", "disp-vel")
        self.monitor = Monitor(
            ctx.kb,
            ctx.initial_model,
            ctx.initial_parameters,
            G=ctx.initial.G,
            design_options=ctx.design_options,
            log=ctx.log,
            identify=identify,
        )
        self.monitor.controller.design = ctx.initial
        self.monitor.controller.rolloff_pole = ctx.initial.rolloff_pole
        #: The gain the divergence watch switched off (the rate-feedback fallback starts from it).
        self._switched_off: np.ndarray | None = None

    @property
    def probe_requested(self) -> bool:
        """Whether the monitor's rules have requested a probing signal (and no good packet answered it)."""
        from cmr_kb.rules.facts import Request

        return any(isinstance(f, Request) and f["kind"] == "probe" for f in self.monitor.engine.facts.values())

    def feedback_off(self, t: float) -> None:
        G = self.monitor.controller.G
        self._switched_off = None if G is None else np.array(G, float)
        self.monitor.feedback_off(t)

    def on_packet(self, packet: ModalPacket, t: float) -> GainChange | None:
        changes = self.monitor.controller_changes
        decisions = self.monitor.process(packet, t)
        if self.monitor.controller_changes == changes:
            return self._fallback(decisions, t)
        c = self.monitor.controller
        return GainChange(c.model, dict(c.parameters), np.array(c.G), c.design, c.rolloff_pole)

    def _fallback(self, decisions: list[Decision], t: float) -> GainChange | None:
        """Rate feedback when the plant has left the model space and the gain in use is unstable on
        the best model found.

        The rules keep the controller in use when no model matches (outside_model_space =
        "keep").  When that controller is unstable on the nearest model found, keeping it
        is the worst choice: a displacement gain designed for a clamped form can push a
        rigid-body mode of a freed one out of the unit circle.  Collocated velocity feedback
        alone (the displacement columns of G at 0) only takes energy out of any passive
        structure, whatever its boundary conditions, so the loop falls back to it until an
        identification finds a model again.  Only for ``disp-vel`` sensing (the outputs
        are displacement, velocity per pair); otherwise nothing changes.
        """
        monitor = self.monitor
        in_use = monitor.controller
        if self.sensing != "disp-vel" or in_use.G is None:
            return None
        # Switched off by the divergence watch: the fallback's velocity gains come from the gain it
        # switched off (the off controller's own G is 0).
        source = self._switched_off if in_use.off and self._switched_off is not None else in_use.G
        options = monitor.design_options
        for d in decisions:
            if d.kind != "outside_model_space" or d.details.get("action") != "keep":
                continue
            best = str(d.details.get("model"))
            if not monitor._current_unstable(best, monitor._parameters_for(best)):
                continue
            G = np.array(source, float)
            if not np.any(G[:, 0::2]):
                return None  # already rate feedback
            G = _rate_feedback(G, monitor, best, options)
            monitor.controller = replace(in_use, G=G, since=in_use.since, rolloff_pole=0.0, off=False)
            self._switched_off = None
            why = (
                "the feedback is off (the divergence watch)"
                if in_use.off
                else f"the gain in use is unstable on the best model found ({best})"
            )
            self.log.write(
                "fallback",
                t=t,
                model=in_use.model,
                best=best,
                reason=f"no model matches and {why}",
                action="rate feedback: each pair's own velocity gain, no "
                "displacement; halved until the sampled loop on the best "
                "model is stable; unfiltered",
                G=G,
            )
            # The authority reported stays that of the design the displacement columns were taken from.
            return GainChange(in_use.model, dict(in_use.parameters), G, in_use.design, 0.0)
        return None


def _rate_feedback(G: np.ndarray, monitor: Monitor, best: str, options: Mapping[str, Any]) -> np.ndarray:
    """Collocated rate feedback from a disp-vel gain: pair i's velocity gain |G[i, 2i+1]| alone.

    Continuous collocated velocity feedback with a positive gain only takes energy out of
    a passive structure.  Sampled and delayed it can pump a mode near the Nyquist rate,
    and an optimal sampled gain may carry a negative velocity term that its displacement
    term compensates; so the sign is made passive and, for a sampled controller, the gain
    is halved until the sampled, delayed loop on the best model's evaluation model (all its
    modes) has no pole outside the unit circle (a rigid-body mode may stay on it), at most 10 times.
    """
    from cmr_kb.control import design_model
    from cmr_kb.control.margins import evaluation_model, is_stable

    rate = np.zeros_like(G)
    for i in range(G.shape[0]):
        rate[i, 2 * i + 1] = abs(G[i, 2 * i + 1])
    if options.get("rate_hz") is None:
        return rate
    keys = ("sensing", "pairs", "damping_ratio", "n_modes")
    try:
        ev = evaluation_model(
            design_model(
                monitor.kb,
                best,
                parameters=monitor._parameters_for(best),
                **{k: v for k, v in options.items() if k in keys},
            )
        )
    except CmrKbError:
        return rate
    dt, delay = 1.0 / float(options["rate_hz"]), 1.0 if options.get("delay", True) else 0.0
    for _ in range(10):
        if is_stable(ev, rate, dt, delay, marginal=True):
            break
        rate = rate / 2
    return rate


@dataclass(frozen=True)
class ParametricIdentification:
    """An identification that fits parameters too, in the form the monitor logs and uses.

    ``evaluations`` counts the distinct models the searches evaluated (over all cycles of
    the cycle; none for EST, which does not search).
    """

    model: str
    J: float
    match: bool
    parameters: dict[str, float]
    evaluations: int
    models_in_space: int


def _cycle_for(mass_normalized: bool) -> Callable[..., ParametricIdentification]:
    def cycle(
        kb: KnowledgeBase,
        packet: ModalPacket,
        search: str,
        parameters: Mapping[str, Any] | None = None,
        net: DiscriminationNet | None = None,
    ) -> ParametricIdentification:
        # The a-priori parameters of the knowledge file start each cycle: those of the controller
        # in use belong to the old form, which the structure may have left.
        result = identify_cycle(kb, packet, search=search, mass_normalized=mass_normalized)
        return ParametricIdentification(
            result.model,
            result.J,
            result.match,
            dict(result.parameters),
            len({m for c in result.cycles for m in c.competing}),
            (net or DiscriminationNet.from_knowledge(kb)).models_in_space,
        )

    return cycle


def make_cmr(ctx: MethodContext) -> LoopController:
    """CMR: the monitor with the identification cycle (form and parameters)."""
    return MonitorController(ctx, "cmr", identify=_cycle_for(ctx.mass_normalized))


def make_est(ctx: MethodContext) -> LoopController:
    """EST: the monitor with parameter identification only, on the a-priori form."""
    form = ctx.initial_model

    def est(
        kb: KnowledgeBase,
        packet: ModalPacket,
        search: str,
        parameters: Mapping[str, Any] | None = None,
        net: DiscriminationNet | None = None,
    ) -> ParametricIdentification:
        fit = estimate_est(kb, packet, form, mass_normalized=ctx.mass_normalized)
        # A self-tuner has no model space to fall outside of: it takes its fit whatever J
        # (logged), where CMR would keep its controller and raise the alarm.
        return ParametricIdentification(
            form, fit.J, True, dict(fit.parameters), 0, (net or DiscriminationNet.from_knowledge(kb)).models_in_space
        )

    return MonitorController(ctx, "est", identify=est)


def make_fixed(ctx: MethodContext) -> LoopController:
    """Fixed: the initial design for the whole run."""
    return FixedController(ctx)


#: Method name -> constructor.  The scenario validation accepts exactly these names.
METHODS: Mapping[str, Callable[[MethodContext], LoopController]] = {
    "cmr": make_cmr,
    "est": make_est,
    "fixed": make_fixed,
}
