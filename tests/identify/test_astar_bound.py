"""The Rayleigh bracket of A*: admissible by brute force, and A* still finds exhaustive's optimum.

References are brute force: every model's J (exhaustive evaluation) and every
model's frequencies from its own finite-element solve, never the bound's formula.
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest

from cmr_kb.identify import ModelEvaluator, identify_model
from cmr_kb.identify.astar_bound import rayleigh_bracket
from cmr_kb.kb import DiscriminationNet, default_knowledge_path, load_knowledge
from cmr_kb.modal import ModalPacket
from cmr_kb.structures import BeamSpec, modal_response, spec_for_frame


def payload_space(folder: Path, payloads: int) -> Path:
    """The shipped model space with P tip masses, then P tip inertias below each
    configuration (7 + 7P + 7P^2 models), as ``benchmarks/search.py --fe-payloads P``."""
    text = default_knowledge_path().read_text()
    head = text[: text.index("# ---- level 2")]
    head = head.replace(
        'characteristics = [["left", "right"], "tip_mass"]',
        'characteristics = [["left", "right"], "tip_mass", "tip_inertia"]',
    )
    parts = [head]
    for config in re.findall(r'\[frames\.(\w+)\]\nis_a = "Beam"', head):
        for i in range(payloads):
            parts.append(f'[frames.{config}M{i}]\nis_a = "{config}"\ntip_mass = {0.01 * (i + 1):.3f}\n')
            for j in range(payloads):
                parts.append(f'[frames.{config}M{i}J{j}]\nis_a = "{config}M{i}"\ntip_inertia = {1e-5 * (j + 1):.6f}\n')
    path = folder / f"payloads_{payloads}.toml"
    path.write_text("\n".join(parts))
    return path


@pytest.fixture(scope="module")
def big_space(tmp_path_factory):
    kb = load_knowledge(payload_space(tmp_path_factory.mktemp("astar"), 12))
    return kb, DiscriminationNet.from_knowledge(kb)


@pytest.fixture(scope="module")
def shipped():
    kb = load_knowledge(default_knowledge_path())
    return kb, DiscriminationNet.from_knowledge(kb)


def _packets(kb, count, seed):
    """Noisy responses of random models, and packets of random frequencies and shapes."""
    rng = np.random.default_rng(seed)
    names = kb.candidates()
    sensors = tuple(kb.slot_values(names[0])["sensors_x"])
    out = []
    for k in range(count):
        if k % 4 == 3:
            # Not any model's response: J can be large everywhere, the bound must still hold.
            omega = np.sort(rng.uniform(5.0, 800.0, kb.header.modes))
            shapes = rng.normal(size=(kb.header.modes, len(sensors)))
        else:
            r = modal_response(spec_for_frame(kb, names[int(rng.integers(len(names)))]), kb.header.modes, sensors)
            noise = rng.choice([0.0, 0.02, 0.1, 0.3])
            omega = r.omega * rng.uniform(1 - noise, 1 + noise, len(r.omega))
            shapes = r.shapes * rng.uniform(1 - noise, 1 + noise, r.shapes.shape)
        out.append(ModalPacket(omega=omega, shapes=shapes, sensors_x=sensors))
    return out


def _branch_nodes(net):
    return [node for node in net.search_graph.nodes if node[1] > 0 and net.descendants_below(node)]


def _rayleigh_bound(evaluator, net, node):
    """The cheap bound alone: as A* gets it before any model below is known."""
    saved = set(evaluator.known)
    evaluator.known.clear()
    spread = evaluator.spreads.pop(node, None)
    try:
        return evaluator.lower_bound(net, node)
    finally:
        evaluator.known.update(saved)
        if spread is not None:
            evaluator.spreads[node] = spread


@pytest.mark.parametrize("space", ["shipped", "big_space"])
def test_bound_below_least_j_of_every_branch(space, request):
    kb, net = request.getfixturevalue(space)
    nodes = _branch_nodes(net)
    checked = 0
    for packet in _packets(kb, 6 if space == "big_space" else 40, seed=7):
        ev = ModelEvaluator.for_knowledge(kb, packet)
        J = {name: ev.J(name) for name in net.models}  # brute force: every model
        for node in nodes:
            least = min(J[d] for d in net.descendants_below(node))
            cheap = _rayleigh_bound(ev, net, node)
            assert cheap <= least + 1e-12 * max(1.0, least), (node, cheap, least)
            refined = ev.refined_bound(net, node)
            if refined is not None:
                assert refined <= least + 1e-12 * max(1.0, least), (node, refined, least)
            checked += 1
    assert checked > 0


def test_bracket_holds_every_descendants_frequencies(big_space):
    """Rayleigh's theorem checked against each descendant's own solve (1,099 models)."""
    kb, net = big_space
    count = kb.header.modes + kb.header.pairing_slack
    for node in net.first_level() + [n for n in _branch_nodes(net) if n[1] == 2][::9]:
        below = net.descendants_below(node)
        bracket = rayleigh_bracket(spec_for_frame(kb, node[0]), (kb.frames[d].slots for d in below))
        assert bracket is not None, node
        low = modal_response(bracket.heavy_soft, count, ()).omega
        high = modal_response(bracket.light_stiff, count, ()).omega
        for d in below | {node[0]}:
            w = modal_response(spec_for_frame(kb, d), count, ()).omega
            assert np.all(w >= low * (1 - 1e-12)) and np.all(w <= high * (1 + 1e-12)), (node, d)


def test_astar_returns_exhaustives_optimum(big_space):
    kb, net = big_space
    for packet in _packets(kb, 8, seed=11):
        a = identify_model(kb, packet, "astar", net=net)
        e = identify_model(kb, packet, "exhaustive", net=net)
        assert a.J == pytest.approx(e.J, rel=1e-12, abs=0.0)
        assert a.model == e.model or a.J == e.J
        assert a.evaluations < e.evaluations


def test_astar_returns_exhaustives_optimum_shipped(shipped):
    kb, net = shipped
    for packet in _packets(kb, 40, seed=3):
        a = identify_model(kb, packet, "astar", net=net)
        e = identify_model(kb, packet, "exhaustive", net=net)
        assert (a.model, a.J) == (e.model, e.J)


def _spec(**changes):
    return BeamSpec(length=1.0, EI=7.875, rhoA=0.405, elements=20, **changes)


def test_bracket_extremes_and_preconditions():
    base = _spec(left="clamped", right="spring", right_k=400.0, tip_mass=0.02)
    bracket = rayleigh_bracket(base, [{"tip_mass": 0.1, "doc": "x"}, {"right_k": 40.0}, {"tip_inertia": 1e-4}])
    assert bracket is not None
    assert (bracket.heavy_soft.tip_mass, bracket.heavy_soft.tip_inertia, bracket.heavy_soft.right_k) == (
        0.1,
        1e-4,
        40.0,
    )
    assert (bracket.light_stiff.tip_mass, bracket.light_stiff.tip_inertia, bracket.light_stiff.right_k) == (
        0.02,
        0.0,
        400.0,
    )
    # Anything else that builds K or M below the node: no bracket (the exact bound is used).
    assert rayleigh_bracket(base, [{"right": "pinned"}]) is None
    assert rayleigh_bracket(base, [{"EI": 8.0}]) is None
    assert rayleigh_bracket(base, [{"masses": [{"x": 0.5, "m": 0.1}]}]) is None
    # A spring slot of an end that is not "spring" is refused, not silently used.
    assert rayleigh_bracket(base, [{"left_k": 10.0}]) is None
    # A slot the parameter set overrides is the same in every model.
    assert rayleigh_bracket(base, [{"EI": 8.0}], overridden={"EI"}) is not None


def test_spring_family_bracket_against_member_solves():
    """A family of end springs (stiffness raises every eigenvalue): members inside the bracket."""
    base = _spec(left="clamped", right="spring", right_k=40.0, right_kr=0.0)
    stiffness = [40.0, 400.0, 4000.0, 4e4]
    bracket = rayleigh_bracket(base, [{"right_k": k} for k in stiffness[1:]])
    low = modal_response(bracket.heavy_soft, 6, ()).omega
    high = modal_response(bracket.light_stiff, 6, ()).omega
    assert np.all(low < high)
    for k in np.geomspace(40.0, 4e4, 9):
        w = modal_response(base.with_changes(right_k=float(k)), 6, ()).omega
        assert np.all(w >= low * (1 - 1e-12)) and np.all(w <= high * (1 + 1e-12))


def test_astar_with_a_loose_bound_refined_on_demand():
    """A* given the trivial bound 0 and the exact bound as refinement: exhaustive's optimum,
    with refinements in the trace and fewer evaluations than exhaustive (synthetic tree)."""
    from cmr_kb.identify import astar, exhaustive, regular_space

    space = regular_space(3, 4, seed=2)
    rng = np.random.default_rng(5)
    for truth in space.bottom_models[::9]:
        packet = space.packet(truth, 0.02, rng)
        ev = space.evaluator(packet)
        result = astar(
            space.net, ev.J, lambda node: 0.0, space.epsilon, refine=lambda node: ev.lower_bound(space.net, node)
        )
        reference = exhaustive(space.net, space.evaluator(packet).J, space.epsilon)
        assert (result.model, result.J) == (reference.model, reference.J)
        assert any(step.action.startswith("refine the bound") for step in result.trace)
        assert result.evaluations < reference.evaluations
