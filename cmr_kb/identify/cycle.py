"""The identification cycle of Corollary 3: model identification and parameter identification in turn.

Sec. IV, Corollary 3: with an uncertain a priori parameter set theta_0, identify
the model form at theta_i, identify the parameters of that form (theta_{i+1}),
and repeat until the form no longer changes and the parameters settle.

One cycle here:

1. Model identification: the knowledge base's search at theta_i (the
   parameters every form shares: those of the top-level ``[parameters]``
   table, or EI alone).
2. Competing forms: every form the search evaluated is refitted at its own
   stiffness scale (EI alone, from theta_i), and the form with the least J at
   its own scale is taken.  A wrong a priori stiffness shifts every frequency
   by one factor; frequency *ratios* do not depend on it, so comparing forms
   at their own scales lets the ratios decide.  Without this step a free-free
   beam whose prior is 25% stiff is identified as pinned-free, whose elastic
   modes sit one index lower and fit the shifted frequencies better.
3. Parameter identification on that form, from theta_i, regularized towards
   the prior.

The cycle stops when the form is the one of the previous cycle and no
identified parameter moved by more than ``tolerance`` (relative), or after
``max_cycles``.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Any, Mapping

from cmr_kb.identify.model_identification import identify_model
from cmr_kb.identify.parameters import ParameterFit, check_prior, identify_parameters
from cmr_kb.identify.search import SearchResult
from cmr_kb.kb.frames import KnowledgeBase
from cmr_kb.modal.packet import ModalPacket
from cmr_kb.structures.spec import parse_zone_parameter

__all__ = ["CycleRecord", "CycleResult", "identify_cycle", "estimate_est", "shared_parameters"]


@dataclass(frozen=True)
class CycleRecord:
    """One cycle: what the search chose, the competing forms at their own scale, the fit.

    Attributes
    ----------
    cycle : int
        1-based.
    model : str
        The form chosen in this cycle.
    J : float
        Its J, Eq. (56), at the identified parameters.
    params : dict
        theta_{i+1}: the identified parameters (slot units).
    search_model : str
        What the search alone chose at theta_i.
    search_J : float
        Its J at theta_i.
    competing : dict
        J of each form the search evaluated, at its own fitted stiffness scale.
    change : float
        Largest relative change of a parameter from theta_i (inf on a form change).
    """

    cycle: int
    model: str
    J: float
    params: dict[str, float]
    search_model: str
    search_J: float
    competing: dict[str, float]
    change: float

    def to_dict(self) -> dict[str, Any]:
        return {
            "cycle": self.cycle,
            "model": self.model,
            "J": self.J,
            "params": dict(self.params),
            "search_model": self.search_model,
            "search_J": self.search_J,
            "competing": dict(self.competing),
            "change": self.change if math.isfinite(self.change) else None,
        }


# Alike in shape only to the other result records (dataclass and numpy docstring): no shared logic.
@dataclass(frozen=True)
class CycleResult:
    """The outcome of the identification cycle.

    Attributes
    ----------
    model : str
        The final form.
    parameters : dict
        Its identified parameters (slot overrides, slot units).
    J : float
        J of the packet against ``model`` at ``parameters``.
    match : bool
        J <= epsilon.
    cycles : list of CycleRecord
        The trace.
    fit : ParameterFit
        The last parameter identification (standard errors, identifiability).
    converged : bool
        Whether form and parameters settled within ``max_cycles``.
    epsilon : float
        The match bound.
    seconds, sensitivity_seconds : float
        CPU time of the whole cycle and of the analytic sensitivities in it.
    """

    model: str
    parameters: dict[str, float]
    J: float
    match: bool
    cycles: list[CycleRecord]
    fit: ParameterFit
    converged: bool
    epsilon: float = 0.0
    seconds: float = 0.0
    sensitivity_seconds: float = 0.0

    def to_dict(self) -> dict[str, Any]:
        out = self.fit.to_dict()
        out.update(
            {
                "model": self.model,
                "parameters": dict(self.parameters),
                "J": self.J,
                "match": self.match,
                "converged": self.converged,
                "epsilon": self.epsilon,
                "cycles": [c.to_dict() for c in self.cycles],
            }
        )
        return out

    def text(self) -> str:
        """The readable form (``identify --params``): each cycle, then the last fit (:meth:`ParameterFit.text`)."""
        lines = []
        for c in self.cycles:
            competing = ", ".join(f"{m} {j:.3g}" for m, j in sorted(c.competing.items(), key=lambda kv: kv[1]))
            lines.append(
                f"cycle {c.cycle}: search chose {c.search_model} (J = {c.search_J:.4g}); at their own stiffness "
                f"scale: {competing}\n    -> {c.model}, J = {c.J:.4g} after parameter identification"
                + ("" if c.change == float("inf") else f", largest parameter change {c.change:.2e}")
            )
        method = f"{len(self.cycles)} cycle(s), {'converged' if self.converged else 'NOT converged'}"
        lines.append(self.fit.text(self.epsilon, method))
        return "\n".join(lines)


def shared_parameters(kb: KnowledgeBase) -> list[str]:
    """Parameters every form shares: the top-level ``[parameters]`` table, or EI alone."""
    top = kb.parameter_tables.get(None)
    if top:
        return [s for s, b in top.items() if b.free]
    return ["EI"]


def _evaluated(result: SearchResult) -> list[str]:
    seen: list[str] = []
    for step in result.trace:
        for entry in step.queue:
            if not entry.bound and entry.model not in seen:
                seen.append(entry.model)
    if result.model not in seen:
        seen.append(result.model)
    return seen


def _change(old: Mapping[str, float], new: Mapping[str, float]) -> float:
    worst = 0.0
    for slot, value in new.items():
        before = old.get(slot)
        if before is None:
            continue
        scale = abs(before) if before else 1.0
        worst = max(worst, abs(value - before) / scale)
    return worst


def identify_cycle(
    kb: KnowledgeBase,
    packet: ModalPacket,
    *,
    search: str = "best-first",
    prior: Mapping[str, float] | None = None,
    max_cycles: int = 5,
    tolerance: float = 1e-3,
    mass_normalized: bool | None = None,
    astar_fallback: bool = False,
) -> CycleResult:
    """Model and parameter identification in turn until both settle (Corollary 3).

    Parameters
    ----------
    kb : KnowledgeBase
        The model space R with its ``[parameters]`` tables.
    packet : ModalPacket
        Measured modes.
    search : {"best-first", "astar", "exhaustive"}
        The model search of each cycle.
    prior : mapping, optional
        A priori slot values replacing the knowledge file's, theta_0.
    max_cycles : int
        Cycle limit.
    tolerance : float
        Largest relative parameter change that counts as settled.
    mass_normalized : bool, optional
        Whether the packet's shapes have unit modal mass (driving point); by
        default what the packet records (:attr:`ModalPacket.mass_normalized`).
    astar_fallback : bool
        Each cycle's best-first search continues with A* when it finds no model within
        epsilon (:func:`cmr_kb.identify.identify_model`).
    """
    if max_cycles < 1:
        raise ValueError("max_cycles must be >= 1")
    mass_normalized = _packet_scaling(packet, mass_normalized)
    started = time.process_time()
    sensitivity = 0.0
    prior = check_prior(prior or {})
    shared = shared_parameters(kb)
    theta: dict[str, float] = dict(prior)
    previous_model: str | None = None
    records: list[CycleRecord] = []
    fit: ParameterFit | None = None
    converged = False
    for i in range(1, max_cycles + 1):
        # Zone values (EI@zoneK) of a shared slot are shared too.
        at = {
            s: v
            for s, v in theta.items()
            if s in shared or s in prior or (parse_zone_parameter(s) or ("",))[0] in shared
        }
        found = identify_model(kb, packet, search, parameters=at, astar_fallback=astar_fallback)
        competing: dict[str, float] = {}
        for form in _evaluated(found):
            scale_fit = identify_parameters(
                kb, form, packet, prior=prior, free=["EI"], start=at, mass_normalized=mass_normalized
            )
            competing[form] = scale_fit.J
            sensitivity += scale_fit.sensitivity_seconds
        # The search's own choice wins ties.
        model = min(competing, key=lambda f: (competing[f], f != found.model))
        start = theta if model == previous_model else at
        fit = identify_parameters(kb, model, packet, prior=prior, start=start, mass_normalized=mass_normalized)
        sensitivity += fit.sensitivity_seconds
        change = _change(theta, fit.parameters) if model == previous_model else math.inf
        records.append(CycleRecord(i, model, fit.J, dict(fit.parameters), found.model, found.J, competing, change))
        settled = model == previous_model and change <= tolerance
        theta = dict(fit.parameters)
        previous_model = model
        if settled:
            converged = True
            break
    assert fit is not None and previous_model is not None  # the loop runs at least once
    return CycleResult(
        previous_model,
        dict(fit.parameters),
        fit.J,
        fit.J <= kb.header.epsilon,
        records,
        fit,
        converged,
        kb.header.epsilon,
        time.process_time() - started,
        sensitivity,
    )


def estimate_est(
    kb: KnowledgeBase,
    packet: ModalPacket,
    form: str | None = None,
    *,
    prior: Mapping[str, float] | None = None,
    mass_normalized: bool | None = None,
) -> ParameterFit:
    """EST, the explicit self-tuning baseline: parameter identification only, on the fixed form ``form``.

    The same code and free parameters as the cycle's parameter identification,
    but the form never changes: when the structure changes form, EST can only
    distort its parameters to fit (the paper saw "a widespread reduction in
    model stiffness"), and its residual stays larger than that of the cycle.

    Parameters
    ----------
    kb : KnowledgeBase
        The model space with its ``[parameters]`` tables.
    packet : ModalPacket
        Measured modes.
    form : str, optional
        The a-priori form; by default the knowledge file's first model
        (:meth:`KnowledgeBase.candidates`), the one form the CLI and the TUI use.
    prior : mapping, optional
        A priori slot values replacing the knowledge file's.
    mass_normalized : bool, optional
        Whether the packet's shapes have unit modal mass; by default what the packet records.
    """
    form = kb.candidates()[0] if form is None else form
    return identify_parameters(kb, form, packet, prior=prior, mass_normalized=_packet_scaling(packet, mass_normalized))


def _packet_scaling(packet: ModalPacket, mass_normalized: bool | None) -> bool:
    """Whether to fit the shapes as unit-modal-mass: as given, or else as the packet records it."""
    return packet.mass_normalized if mass_normalized is None else bool(mass_normalized)
