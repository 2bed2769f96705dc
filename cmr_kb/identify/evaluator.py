"""Evaluating the models of a knowledge base against one modal packet."""

from __future__ import annotations

import weakref
from dataclasses import dataclass, field
from typing import Any, Callable, Hashable, Mapping

import numpy as np

from cmr_kb.errors import ModelError, PacketError
from cmr_kb.identify.astar_bound import bracket_spread_ratios, rayleigh_bracket
from cmr_kb.identify.heuristic import (
    Evaluation,
    SubtreeSpread,
    Weights,
    evaluate_j,
    lower_bound_j,
    subtree_spread,
)
from cmr_kb.kb.frames import KnowledgeBase
from cmr_kb.kb.net import DiscriminationNet, SearchNode
from cmr_kb.modal.packet import ModalPacket
from cmr_kb.structures.beam_fe import effective_spec
from cmr_kb.structures.modal import ModalResponse, modal_response
from cmr_kb.structures.spec import spec_for_frame

__all__ = ["ModelEvaluator"]

ResponseSource = Callable[[str], ModalResponse]
#: ``(node, models below it) -> (heavy-soft, light-stiff) frequencies [rad/s]`` of the
#: family's Rayleigh bracket, or None where the theorem does not apply (astar_bound).
BracketSource = Callable[[SearchNode, frozenset[str]], "tuple[np.ndarray, np.ndarray] | None"]

# What the evaluators of one knowledge base share, kept for the life of its object:
# - the branch spreads of A*, which depend on the a-priori responses only (parameter set,
#   sensor positions, mode count), never on the packet, so the monitor's A* pays for a
#   branch once, not on every packet;
# - the shortest beam and each model's sensor count, which would cost a slot resolution
#   of every model on every packet (the figures are in CHANGELOG.md).
# A loaded KnowledgeBase is not edited in place; authoring writes a file and loads it anew.
_PER_KB: dict[int, dict[Any, Any]] = {}


def _memo(kb: KnowledgeBase) -> dict[Any, Any]:
    memo = _PER_KB.get(id(kb))
    if memo is None:
        memo = _PER_KB[id(kb)] = {}
        weakref.finalize(kb, _PER_KB.pop, id(kb), None)
    return memo


def _sensor_counts(kb: KnowledgeBase) -> dict[str, int]:
    memo = _memo(kb)
    if "sensor_counts" not in memo:
        memo["sensor_counts"] = {name: len(kb.slot_values(name)["sensors_x"]) for name in kb.candidates()}
    return memo["sensor_counts"]


def _shortest_length(kb: KnowledgeBase) -> float:
    memo = _memo(kb)
    if "shortest_length" not in memo:
        memo["shortest_length"] = min(kb.slot_values(n)["length"] for n in kb.candidates())
    return memo["shortest_length"]


@dataclass
class ModelEvaluator:
    """J of each model of R against one packet, counted and memoized.

    Parameters
    ----------
    packet : ModalPacket
        The measured modes.
    response_of : callable
        ``name -> ModalResponse`` with at least ``n_modes + slack`` modes at the
        packet's sensors.
    n_modes : int
        NM, how many measured modes J uses (fewer if the packet has fewer).
    weights : Weights
        a and b of Eq. (56).
    spreads : dict, optional
        Branch spreads for :meth:`lower_bound`; evaluators over the same
        a-priori responses may share one.
    bracket_of : callable, optional
        A branch's Rayleigh bracket (:mod:`cmr_kb.identify.astar_bound`): with it,
        :meth:`lower_bound` bounds a branch whose responses are not all known
        with two solves instead of one per model below it.
    known : set, optional
        Names whose responses ``response_of`` has given already (shared like
        ``spreads``): a branch made of known models gets the exact bound.  Only a
        cost estimate: after ``clear_response_cache`` it may name models whose
        responses are solved again, never a wrong bound.
    response_key : callable, optional
        ``name -> key`` equal for two models exactly when their responses at the packet's
        sensors are the same (the same effective specification, ``effective_spec``):
        they then share one evaluation. Without it every name is its own response.

    Attributes
    ----------
    evaluations : int
        How many distinct responses had J computed: the search cost C of Eqs. (4)-(5),
        less the models that share a response with one evaluated before.
    """

    packet: ModalPacket
    response_of: ResponseSource
    n_modes: int
    weights: Weights
    evaluations: int = 0
    _cache: dict[str, Evaluation] = field(default_factory=dict, repr=False)
    spreads: dict[SearchNode, SubtreeSpread] = field(default_factory=dict, repr=False)
    bracket_of: BracketSource | None = field(default=None, repr=False)
    known: set[str] = field(default_factory=set, repr=False)
    response_key: Callable[[str], Hashable] | None = field(default=None, repr=False)
    _by_key: dict[Hashable, Evaluation] = field(default_factory=dict, repr=False)

    @classmethod
    def for_knowledge(
        cls,
        kb: KnowledgeBase,
        packet: ModalPacket,
        parameters: Mapping[str, Any] | None = None,
        n_modes: int | None = None,
    ) -> "ModelEvaluator":
        """Evaluator for the frames of ``kb`` with an optional parameter set.

        The models are evaluated at the packet's ``sensors_x``; a packet with
        shapes but no positions is taken at each model's own sensors.
        """
        nm = n_modes or kb.header.modes
        count = nm + kb.header.pairing_slack
        params = dict(parameters or {})
        if packet.shapes is not None and packet.sensors_x is None:
            for name, sensors in _sensor_counts(kb).items():
                if sensors != packet.shapes.shape[1]:
                    raise PacketError(
                        f"mode shapes have {packet.shapes.shape[1]} values per mode but model {name} has "
                        f"{sensors} sensors; add 'sensors_x' to the packet",
                        packet.path,
                    )
        length = _shortest_length(kb)
        if packet.sensors_x is not None and max(packet.sensors_x) > length:
            raise PacketError(
                f"'sensors_x' reaches {max(packet.sensors_x):g} m, beyond the beam length "
                f"{length:g} m of the knowledge base",
                packet.path,
            )

        response_set = (repr(sorted(params.items())), packet.sensors_x, count)
        known: set[str] = _memo(kb).setdefault(("known", response_set), set())
        brackets: dict[SearchNode, tuple[np.ndarray, np.ndarray] | None] = _memo(kb).setdefault(
            ("brackets", response_set), {}
        )

        effective: dict[str, Any] = _memo(kb).setdefault(("effective", repr(sorted(params.items()))), {})

        def effective_of(name: str) -> Any:
            # A pinned tip holds the tip mass's DOF: the 12 payloads of such a family are one
            # model for the sensors, solved and evaluated once (effective_spec).
            if name not in effective:
                effective[name] = effective_spec(spec_for_frame(kb, name, params))
            return effective[name]

        def response_of(name: str) -> ModalResponse:
            response = modal_response(effective_of(name), count, packet.sensors_x)
            known.add(name)
            return response

        def bracket_of(node: SearchNode, below: frozenset[str]) -> tuple[np.ndarray, np.ndarray] | None:
            # Solved at the packet's sensors, so that an extreme that is a model of the
            # file (the heaviest payload) shares that model's cached response.
            if node not in brackets:
                bracket = rayleigh_bracket(
                    spec_for_frame(kb, node[0], params), (kb.frames[name].slots for name in below), params.keys()
                )
                omegas = None
                try:
                    if bracket is not None:
                        low = modal_response(bracket.heavy_soft, count, packet.sensors_x)
                        high = modal_response(bracket.light_stiff, count, packet.sensors_x)
                        # Elastic mode j is the same eigenvalue index in every member only when
                        # both extremes have as many rigid-body modes (astar_bound's notes).
                        if (
                            low.rigid_body_modes == high.rigid_body_modes
                            and min(len(low.omega), len(high.omega)) >= count
                        ):
                            omegas = (low.omega, high.omega)
                except ModelError:
                    pass  # an extreme the solver refuses: the exact bound instead
                brackets[node] = omegas
            return brackets[node]

        return cls(
            packet,
            response_of,
            nm,
            Weights(kb.header.frequency_weight, kb.header.shape_weight, kb.header.skip_penalty),
            spreads=_memo(kb).setdefault(("spreads", response_set), {}),
            bracket_of=bracket_of,
            known=known,
            response_key=effective_of,
        )

    @property
    def measured(self) -> tuple[np.ndarray, np.ndarray | None]:
        n = min(self.n_modes, len(self.packet.omega))
        shapes = None if self.packet.shapes is None else self.packet.shapes[:n]
        return self.packet.omega[:n], shapes

    def evaluate(self, name: str) -> Evaluation:
        """The full evaluation of one model (pairs and terms)."""
        if name not in self._cache:
            key = self.response_key(name) if self.response_key is not None else ("name", name)
            if key not in self._by_key:
                omega, shapes = self.measured
                r = self.response_of(name)
                self._by_key[key] = evaluate_j(
                    omega, shapes, r.omega, r.shapes if shapes is not None else None, self.weights
                )
                self.evaluations += 1
            self._cache[name] = self._by_key[key]
        return self._cache[name]

    def J(self, name: str) -> float:
        """Eq. (56) for model ``name``."""
        return self.evaluate(name).J

    def lower_bound(self, net: DiscriminationNet, node: SearchNode) -> float:
        """A* bound on J over the models below ``node`` other than its own.

        The exact bound needs the a-priori responses of those models (not their
        J); they are solved once per parameter set and cached, so repeated
        identifications at one parameter set pay for them once.  A branch with
        a model not solved yet gets the frequency-only Rayleigh bound of
        :mod:`cmr_kb.identify.astar_bound` instead where its family admits one
        (two solves); :meth:`refined_bound` gives the exact one when A* needs it.
        """
        below = net.descendants_below(node)
        if not below:
            return float("inf")
        if node not in self.spreads and self.bracket_of is not None and not below <= self.known:
            bound = self._rayleigh_bound(node, below)
            if bound is not None:
                return bound
        return self._exact_bound(node, below)

    def refined_bound(self, net: DiscriminationNet, node: SearchNode) -> float | None:
        """The exact bound of a branch that :meth:`lower_bound` bounded by Rayleigh's theorem,
        when it costs no more solves than expanding the branch would (the models below not
        solved yet are at most its children); None otherwise (A* then expands the branch).

        The exact bound adds the shape terms, which the Rayleigh bound leaves out: on the
        1,099-model space of ``benchmarks/search.py`` it prunes the payload branches of the
        right configuration that the frequencies alone cannot tell apart.
        """
        below = net.descendants_below(node)
        if not below:
            return None
        if node in self.spreads or len(below - self.known) <= len(net.expand(node)):
            return self._exact_bound(node, below)
        return None

    def _rayleigh_bound(self, node: SearchNode, below: frozenset[str]) -> float | None:
        assert self.bracket_of is not None
        omegas = self.bracket_of(node, below)
        if omegas is None:
            return None
        ref = self.response_of(node[0])
        low, high = bracket_spread_ratios(ref.omega, *omegas)
        omega, _ = self.measured
        # The shape spread at a right angle makes every shape term 0: J >= its frequency terms.
        return lower_bound_j(
            omega, None, ref.omega, None, SubtreeSpread(low, high, np.full(len(low), np.pi / 2)), self.weights
        )

    def _exact_bound(self, node: SearchNode, below: frozenset[str]) -> float:
        ref = self.response_of(node[0])
        spread = self.spreads.get(node)
        if spread is None:
            others = [self.response_of(d) for d in sorted(below)]
            spread = self.spreads[node] = subtree_spread(ref.omega, ref.shapes, [(r.omega, r.shapes) for r in others])
        omega, shapes = self.measured
        return lower_bound_j(omega, shapes, ref.omega, ref.shapes if shapes is not None else None, spread, self.weights)
