"""The recovery check: does best-first search find every model from its own response?

Best-first search finds the right model without backtracking when, at every
level, the branch that holds a model is closer to that model's response, in J,
than every other branch.  The paper's well-ordered tree (Eq. 23: each level's
largest separation no greater than the smallest of the level above) is a
sufficient condition for it, which :mod:`cmr_kb.identify.lint` checks; this
module checks the property itself.  It runs best-first on each model's own
noise-free response and reports, per model, the smallest margin by which the
right branch won along the way.  A negative margin means best-first loses that
model; a margin small against the spread of J under measurement noise means it
will lose it sometimes.  The check also tests Eq. (26): epsilon should not
exceed half the least separation between models.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Callable, Mapping

from cmr_kb.identify.evaluator import ModelEvaluator
from cmr_kb.identify.search import best_first
from cmr_kb.kb.frames import KnowledgeBase
from cmr_kb.kb.net import DiscriminationNet
from cmr_kb.modal.packet import ModalPacket
from cmr_kb.structures.modal import modal_response
from cmr_kb.structures.spec import spec_for_frame

__all__ = ["OrderingRow", "OrderingReport", "check_ordering", "check_net_ordering"]


# Its docstring opens as PlantRecord's and every record's does (numpy style): shape, not shared logic.
@dataclass(frozen=True)
class OrderingRow:
    """Best-first on one model's own response.

    Attributes
    ----------
    model : str
        The model whose response was the packet.
    found : str
        What best-first returned.
    margin : float
        Least J(best rival outside the model's branch) - J(the model's branch) over the steps.
    rival : str
        The rival at that least margin.
    nearest : str
        The other model with the least J against this response.
    separation : float
        That J: the model's separation from its nearest neighbour, Delta h of Eq. (22).
    """

    model: str
    found: str
    margin: float
    rival: str
    nearest: str
    separation: float

    @property
    def ok(self) -> bool:
        return self.found == self.model and self.margin > 0


@dataclass(frozen=True)
class OrderingReport:
    """The check over every model of R."""

    rows: tuple[OrderingRow, ...]
    epsilon: float

    @property
    def recovers_every_model(self) -> bool:
        """Best-first finds every model from its own response, each with a positive margin."""
        return all(r.ok for r in self.rows)

    @property
    def least_separation(self) -> float:
        return min(r.separation for r in self.rows)

    @property
    def epsilon_ok(self) -> bool:
        """Eq. (26): epsilon <= (least separation) / 2."""
        return self.epsilon <= self.least_separation / 2

    def text(self) -> str:
        """The readable form (``kb order``): one row per model, then the verdict and epsilon's check."""
        lines = [f"{'model':<12} {'found':<12} {'margin':>8} {'rival':<12} {'nearest':<12} {'separation':>10}"]
        for r in self.rows:
            lines.append(
                f"{r.model:<12} {r.found:<12} {r.margin:>8.3f} {r.rival:<12} {r.nearest:<12} {r.separation:>10.3f}"
            )
        verdict = (
            "recovery check passed: best-first finds every model from its own response"
            if self.recovers_every_model
            else "recovery check FAILED: best-first misses the models above"
        )
        lines.append(
            f"{verdict}; least separation (J between two models) {self.least_separation:.3f}, epsilon "
            f"{self.epsilon:g} ({'<=' if self.epsilon_ok else '>'} half of it; at most half is the paper's "
            f"condition, Eq. 26, for a packet to match one model only)"
        )
        return "\n".join(lines)

    def to_dict(self) -> dict[str, Any]:
        return {
            "recovers_every_model": self.recovers_every_model,
            "epsilon": self.epsilon,
            "least_separation": self.least_separation,
            "epsilon_ok": self.epsilon_ok,
            "models": [
                {
                    "model": r.model,
                    "found": r.found,
                    "margin": r.margin,
                    "rival": r.rival,
                    "nearest": r.nearest,
                    "separation": r.separation,
                }
                for r in self.rows
            ],
        }


def check_net_ordering(
    net: DiscriminationNet,
    packet_of: Callable[[str], ModalPacket],
    evaluator_for: Callable[[ModalPacket], ModelEvaluator],
    epsilon: float,
    separations: bool = True,
) -> OrderingReport:
    """The ordering check for any net whose models have responses.

    Parameters
    ----------
    net : DiscriminationNet
        The tree.
    packet_of : callable
        ``name -> ModalPacket``, the model's own noise-free response.
    evaluator_for : callable
        ``packet -> ModelEvaluator`` that evaluates the models of ``net``.
    epsilon : float
        The match bound to test against Eq. (26).
    separations : bool
        Also find each model's nearest neighbour (N^2 evaluations of J); without
        it ``nearest`` is empty and ``separation`` is NaN.
    """
    rows = []
    for model in net.models:
        evaluator = evaluator_for(packet_of(model))
        # J >= 0, so a negative bound makes best-first walk to the bottom of the tree.
        walk = best_first(net, evaluator.J, epsilon=-1.0)
        on_path = {model, *net.ancestors(model)}
        margin, rival = float("inf"), ""
        for step in walk.trace:
            mine = [q for q in step.queue if q.model in on_path]
            others = [q for q in step.queue if q.model not in on_path]
            if mine and others and others[0].J - mine[0].J < margin:
                margin, rival = others[0].J - mine[0].J, others[0].model
        rest = [n for n in net.models if n != model]
        if separations and rest:
            nearest = min(rest, key=evaluator.J)
            separation = evaluator.J(nearest)
        elif separations:
            # A space of one model: nothing to confuse it with.
            nearest, separation = "", float("inf")
        else:
            nearest, separation = "", float("nan")
        rows.append(OrderingRow(model, walk.model, margin, rival, nearest, separation))
    return OrderingReport(tuple(rows), epsilon)


def check_ordering(
    kb: KnowledgeBase, parameters: Mapping[str, Any] | None = None, net: DiscriminationNet | None = None
) -> OrderingReport:
    """The ordering check of a knowledge base, each model at its own sensors (``kb order``).

    Parameters
    ----------
    kb : KnowledgeBase
        The model space.
    parameters : mapping, optional
        A parameter set applied to every model.
    net : DiscriminationNet, optional
        The net of ``kb``, if already built.
    """
    net = net or DiscriminationNet.from_knowledge(kb)
    params = dict(parameters or {})

    def packet_of(name: str) -> ModalPacket:
        spec = spec_for_frame(kb, name, params)
        r = modal_response(spec, kb.header.modes)
        return ModalPacket.from_response(r.omega, r.shapes, spec.sensors_x)

    return check_net_ordering(net, packet_of, lambda p: ModelEvaluator.for_knowledge(kb, p, params), kb.header.epsilon)
