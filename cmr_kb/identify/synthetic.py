"""Synthetic regular model spaces, for testing and timing the searches.

A regular tree with branching n and depth k (Fig. 2): n models on level 1; each
model on level l < k has n children on level l + 1, itself (model
propagation) and n - 1 new ones, so there are N = n^k models in all.  A model
is named by its code of characteristic values, ``m2-0-3``: value 0 on a level
means the characteristic is not set there (the model is a propagated copy of
its parent on that level).

Responses are built so that the tree is well ordered: a child differs from
its parent by perturbations that shrink geometrically with depth (factor
``shrink`` per level), so differences between models diminish as k grows,
Eqs. (22)-(24).
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np

from cmr_kb.errors import InvalidArgumentError
from cmr_kb.identify.evaluator import ModelEvaluator
from cmr_kb.identify.heuristic import Weights
from cmr_kb.identify.ordering import OrderingReport, check_net_ordering
from cmr_kb.kb.net import DiscriminationNet
from cmr_kb.modal.packet import ModalPacket
from cmr_kb.structures.modal import ModalResponse

__all__ = ["SyntheticSpace", "regular_space"]


@dataclass
class SyntheticSpace:
    """A synthetic model space: the net and each model's response.

    Attributes
    ----------
    net : DiscriminationNet
        The regular tree.
    responses : dict
        ``name -> ModalResponse`` with ``n_modes + slack`` modes.
    n_modes : int
        NM.
    weights : Weights
        a, b, skip penalty.
    epsilon : float
        The match bound.
    """

    net: DiscriminationNet
    responses: dict[str, ModalResponse]
    n_modes: int
    weights: Weights
    epsilon: float

    def evaluator(self, packet: ModalPacket) -> ModelEvaluator:
        return ModelEvaluator(packet, self.responses.__getitem__, self.n_modes, self.weights)

    def packet(self, name: str, noise: float = 0.0, rng: np.random.Generator | None = None) -> ModalPacket:
        """A model's response as a packet, with optional uniform multiplicative noise."""
        r = self.responses[name]
        packet = ModalPacket.from_response(r.omega[: self.n_modes], r.shapes[: self.n_modes], r.sensors_x)
        return packet.with_noise(noise, rng or np.random.default_rng()) if noise else packet

    def ordering(self, separations: bool = True) -> OrderingReport:
        """The well-orderedness check of the space (see :func:`check_net_ordering`)."""
        return check_net_ordering(self.net, self.packet, self.evaluator, self.epsilon, separations)

    @property
    def bottom_models(self) -> list[str]:
        depth = self.net.depth
        return [n for n in self.net.models if self.net.level(n) == depth or not self.net.children(n)]


def _name(code: tuple[int, ...]) -> str:
    return "m" + "-".join(str(v) for v in code)


def _parent(code: tuple[int, ...]) -> tuple[int, ...] | None:
    last = max(i for i, v in enumerate(code) if v)
    if last == 0:
        return None
    return code[:last] + (0,) * (len(code) - last)


def regular_space(
    branching: int, depth: int, n_modes: int = 3, sensors: int = 6, slack: int = 2, shrink: float = 0.3, seed: int = 0
) -> SyntheticSpace:
    """A regular, well-ordered synthetic model space.

    Parameters
    ----------
    branching, depth : int
        n >= 2 and k >= 1: N = n^k models.
    n_modes : int
        NM, modes used in J.
    sensors : int
        Sensor count of the synthetic shapes.
    slack : int
        Extra model modes for the pairing.
    shrink : float
        Ratio of the perturbation size on level l + 1 to that on level l.
    seed : int
        Random seed.
    """
    if branching < 2 or depth < 1:
        raise InvalidArgumentError("branching must be >= 2 and depth >= 1")
    rng = np.random.default_rng(seed)
    n_resp = n_modes + slack
    x = tuple(float(v) for v in np.linspace(1.0 / sensors, 1.0, sensors))
    codes = [(c[0] + 1,) + c[1:] for c in itertools.product(range(branching), repeat=depth)]
    responses: dict[str, ModalResponse] = {}
    raw: dict[tuple[int, ...], tuple[np.ndarray, np.ndarray]] = {}
    # Level-1 models: well-separated frequency ladders and unrelated shapes.
    for v in range(1, branching + 1):
        ladder = np.cumsum(rng.uniform(1.0, 3.0, n_resp)) * (1 + 0.6 * v)
        raw[(v,) + (0,) * (depth - 1)] = (ladder, rng.standard_normal((n_resp, sensors)))
    for code in sorted(codes, key=lambda c: max(i for i, v in enumerate(c) if v)):
        if code in raw:
            continue
        parent = _parent(code)
        assert parent is not None  # every level-1 code is in raw already
        level = max(i for i, v in enumerate(code) if v)
        omega_p, shapes_p = raw[parent]
        size = 0.5 * shrink**level
        direction = rng.choice([-1.0, 1.0], n_resp) * rng.uniform(0.5, 1.0, n_resp)
        omega = omega_p * np.exp(size * direction * code[level] / branching)
        shapes = shapes_p + 2 * size * rng.standard_normal(shapes_p.shape)
        raw[code] = (np.sort(omega), shapes)
    parents: dict[str, str | None] = {"root": None}
    levels = {"root": 0}
    for code in sorted(codes, key=lambda c: (max(i for i, v in enumerate(c) if v), c)):
        p = _parent(code)
        parents[_name(code)] = "root" if p is None else _name(p)
        levels[_name(code)] = max(i for i, v in enumerate(code) if v) + 1
        omega, shapes = raw[code]
        responses[_name(code)] = ModalResponse(omega, shapes, x, 0, 0.0)
    net = DiscriminationNet(parents, levels)
    return SyntheticSpace(net, responses, n_modes, Weights(1.0, 10.0, 50.0), epsilon=1e-3)
