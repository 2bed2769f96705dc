"""Model identification: the search of R for the form that best matches a packet."""

from __future__ import annotations

from dataclasses import replace
from typing import Any, Callable, Mapping

from cmr_kb.errors import InvalidArgumentError
from cmr_kb.identify.evaluator import ModelEvaluator
from cmr_kb.identify.search import SEARCHES, SearchResult, TraceStep, astar, best_first, exhaustive
from cmr_kb.kb.frames import KnowledgeBase
from cmr_kb.kb.net import DiscriminationNet
from cmr_kb.modal.packet import ModalPacket

__all__ = ["identify_model"]


def identify_model(
    kb: KnowledgeBase,
    packet: ModalPacket,
    search: str = "best-first",
    parameters: Mapping[str, Any] | None = None,
    net: DiscriminationNet | None = None,
    astar_fallback: bool = False,
) -> SearchResult:
    """Find the model of ``kb`` that best matches ``packet``.

    Parameters
    ----------
    kb : KnowledgeBase
        The model space R.
    packet : ModalPacket
        Measured modes.
    search : {"best-first", "astar", "exhaustive"}
        Which search to run.
    parameters : mapping, optional
        A parameter set theta_i: slot values applied to every model.
    net : DiscriminationNet, optional
        A net already built from ``kb``.
    astar_fallback : bool
        With ``search="best-first"``: when best-first ends with no model within
        epsilon, continue with A* before declaring the data outside the model space.
        Best-first finds the optimum only in a tree well ordered for the packet (Eqs.
        22-24); a frame added where the ordering does not hold for it (a heavy payload
        under ClFree, closer in J to ClSupp's branch than to its own) is reached by A*,
        which returns the least J in R.  The result is the better of the two searches,
        with ``fallback`` set and both traces; ``evaluations`` counts distinct models.

    Notes
    -----
    A packet with fewer modes than NM gives a *weak* result (``weak``, ``modes_used``):
    every search compares the modes present, and best-first is answered by A* (see
    the comment in the code), so the three searches agree; a caller should warn.
    """
    if search not in SEARCHES:
        raise InvalidArgumentError(f"unknown search {search!r}; choose one of {', '.join(SEARCHES)}")
    net = net or DiscriminationNet.from_knowledge(kb)
    evaluator = ModelEvaluator.for_knowledge(kb, packet, parameters)
    epsilon = kb.header.epsilon
    used = min(evaluator.n_modes, len(packet.omega))
    weak = used < kb.header.modes
    if search == "best-first" and not weak:
        evaluated: set[str] = set()

        def J(name: str) -> float:
            evaluated.add(name)
            return evaluator.J(name)

        result = best_first(net, J, epsilon)
        if astar_fallback and not result.match:
            result = _continue_with_astar(result, net, evaluator, J, epsilon, len(evaluated))
            result = replace(result, evaluations=len(evaluated))
    elif search in ("best-first", "astar"):
        result = astar(
            net,
            evaluator.J,
            lambda node: evaluator.lower_bound(net, node),
            epsilon,
            refine=lambda node: evaluator.refined_bound(net, node),
            response_key=evaluator.response_key,
        )
        if search == "best-first":
            # Best-first finds the optimum only in a tree well ordered for the J it uses
            # (Eqs. 22-24); the shipped tree is ordered for J on NM modes, not on fewer
            # (on 1-3 of the 4 modes of beams.toml, best-first missed the least J in 12 of
            # 108 packets, 3 even without its early stop at epsilon). So on fewer modes
            # best-first is answered by A*, which returns the least J for any packet: the
            # three searches then agree.
            note = TraceStep(
                0,
                (),
                f"{used} of the {kb.header.modes} modes J compares: best-first's "
                "ordering does not hold, A* searches for the least J instead",
            )
            result = replace(result, search="best-first", trace=(note, *result.trace))
    else:
        result = exhaustive(net, evaluator.J, epsilon)
    return replace(result, modes_used=used, weak=weak)


def _continue_with_astar(
    first: SearchResult,
    net: DiscriminationNet,
    evaluator: ModelEvaluator,
    J: Callable[[str], float],
    epsilon: float,
    evaluated_before: int,
) -> SearchResult:
    """A* after a best-first search that found no model within epsilon: the better result,
    with both traces and ``fallback`` set."""
    second = astar(
        net,
        J,
        lambda node: evaluator.lower_bound(net, node),
        epsilon,
        refine=lambda node: evaluator.refined_bound(net, node),
        response_key=evaluator.response_key,
    )
    steps = len(first.trace)
    note = TraceStep(
        steps + 1,
        (),
        f"no model within epsilon after {evaluated_before} evaluations: A* continues the search",
    )
    continued = tuple(replace(s, step=s.step + steps + 1) for s in second.trace)
    better = second if second.J < first.J else first
    verdict = TraceStep(
        steps + len(continued) + 2,
        (),
        f"A* found {second.model} (J {second.J:.4g})"
        + ("" if better is second else f"; best-first's {first.model} (J {first.J:.4g}) is kept"),
    )
    return replace(
        first,
        model=better.model,
        J=better.J,
        match=better.match,
        trace=(*first.trace, note, *continued, verdict),
        fallback=True,
    )
