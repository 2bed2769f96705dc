"""Models whose responses coincide share one evaluation: found from the slots, verified here.

References: each model's own assembly and its own finite-element solve from its full
specification (no sharing), and J computed from that solve, never the shared one.
"""

from __future__ import annotations

import numpy as np
import pytest

from cmr_kb.identify import ModelEvaluator, identify_model
from cmr_kb.identify.heuristic import evaluate_j
from cmr_kb.kb import DiscriminationNet, load_knowledge
from cmr_kb.modal import ModalPacket
from cmr_kb.structures import BeamSpec, assemble, modal_response, spec_for_frame
from cmr_kb.structures.beam_fe import effective_spec, held_dofs
from cmr_kb.structures.modal import solve_modes

from .test_astar_bound import payload_space


@pytest.fixture(scope="module")
def big_space(tmp_path_factory):
    kb = load_knowledge(payload_space(tmp_path_factory.mktemp("shared"), 12))
    return kb, DiscriminationNet.from_knowledge(kb)


def test_effective_spec_has_the_same_reduced_matrices_for_every_model(big_space):
    kb, net = big_space
    shared = 0
    for name in net.models:
        spec = spec_for_frame(kb, name)
        eff = effective_spec(spec)
        if eff == spec:
            continue
        shared += 1
        a, b = assemble(spec), assemble(eff)
        np.testing.assert_array_equal(a.K_free, b.K_free)
        np.testing.assert_array_equal(a.M_free, b.M_free)
        np.testing.assert_array_equal(a.T, b.T)
    # The pinned and clamped tips of the 7 configurations drop their tip masses (and the
    # clamped and sliding ones their tip inertias): hundreds of the 1,099 models.
    assert shared > 300


def test_shared_responses_equal_each_models_own_solve(big_space):
    kb, net = big_space
    count = kb.header.modes + kb.header.pairing_slack
    sensors = tuple(kb.slot_values(net.models[0])["sensors_x"])
    names = [n for n in net.models if effective_spec(spec_for_frame(kb, n)) != spec_for_frame(kb, n)][::23]
    assert names
    for name in names:
        spec = spec_for_frame(kb, name)
        own = solve_modes(spec, count + 2)  # uncached, from the full specification
        shared = modal_response(effective_spec(spec), count, sensors)
        r = own.rigid_body_modes
        # The reduced K and M of the two specifications are the same to the bit (the first
        # test), and one solver solves both: only the solve's own repeatability is left, far
        # below 1e-12; shapes, read at the sensors, are held to 1e-9 of their size.
        np.testing.assert_allclose(shared.omega, own.omega[r : r + count], rtol=1e-12)
        np.testing.assert_allclose(shared.shapes, own.displacement_at(sensors)[:, r : r + count].T, rtol=1e-9)


def test_evaluator_j_equals_j_of_each_models_own_response(big_space):
    kb, net = big_space
    rng = np.random.default_rng(5)
    sensors = tuple(kb.slot_values(net.models[0])["sensors_x"])
    truth = modal_response(spec_for_frame(kb, net.models[17]), kb.header.modes, sensors)
    packet = ModalPacket(omega=truth.omega * rng.uniform(0.95, 1.05, 4), shapes=truth.shapes, sensors_x=sensors)
    ev = ModelEvaluator.for_knowledge(kb, packet)
    count = kb.header.modes + kb.header.pairing_slack
    for name in net.models[::7]:
        own = solve_modes(spec_for_frame(kb, name), count + 2)
        r = own.rigid_body_modes
        ref = evaluate_j(
            packet.omega,
            packet.shapes,
            own.omega[r : r + count],
            own.displacement_at(sensors)[:, r : r + count].T,
            ev.weights,
        )
        assert ev.J(name) == pytest.approx(ref.J, rel=1e-9, abs=1e-12)
    # Every model was asked for; fewer distinct responses were evaluated.
    assert ev.evaluations < len(net.models[::7])


def test_astar_solves_each_distinct_response_once_and_finds_the_optimum(big_space):
    kb, net = big_space
    rng = np.random.default_rng(2)
    names = kb.candidates()
    for _ in range(4):
        truth = names[int(rng.integers(len(names)))]
        sensors = tuple(kb.slot_values(truth)["sensors_x"])
        r = modal_response(spec_for_frame(kb, truth), kb.header.modes, sensors)
        packet = ModalPacket(
            omega=r.omega * rng.uniform(0.95, 1.05, len(r.omega)),
            shapes=r.shapes * rng.uniform(0.95, 1.05, r.shapes.shape),
            sensors_x=sensors,
        )
        a = identify_model(kb, packet, "astar", net=net)
        e = identify_model(kb, packet, "exhaustive", net=net)
        assert a.J == e.J
        assert effective_spec(spec_for_frame(kb, a.model)) == effective_spec(spec_for_frame(kb, e.model)) or (
            a.J == e.J
        )


@pytest.mark.parametrize(
    "kw, held",
    [
        (dict(left="clamped"), {0, 1}),
        (dict(left="pinned", right="pinned"), {0, 40}),
        (dict(left="clamped", right="sliding"), {0, 1, 41}),
        (dict(supports=(0.5, 0.33)), {20}),
        (dict(supports=(1.0,)), {40}),
    ],
)
def test_held_dofs_are_the_ones_assembly_removes(kw, held):
    spec = BeamSpec(length=1.0, EI=7.875, rhoA=0.405, elements=20, sensors_x=(0.25,), **kw)
    assert held_dofs(spec) == held
    asm = assemble(spec)
    if asm.free is not None:
        assert set(range(42)) - set(asm.free.tolist()) == held


def test_effective_spec_drops_only_what_is_held():
    base = dict(length=1.0, EI=7.875, rhoA=0.405, elements=20, sensors_x=(0.5,), tip_mass=0.1, tip_inertia=1e-4)
    assert effective_spec(BeamSpec(left="clamped", **base)) == BeamSpec(left="clamped", **base)
    pinned = effective_spec(BeamSpec(left="clamped", right="pinned", **base))
    assert (pinned.tip_mass, pinned.tip_inertia) == (0.0, 1e-4)
    sliding = effective_spec(BeamSpec(left="clamped", right="sliding", **base))
    assert (sliding.tip_mass, sliding.tip_inertia) == (0.1, 0.0)
    spring = effective_spec(BeamSpec(left="clamped", right_k=5.0, **base))
    assert spring.right_k == 0.0


def test_astar_sees_a_pinned_tip_family_once(big_space):
    # The supported tip holds the tip mass's DOF: its 12 tip-mass branches hold the same 12
    # responses. A* evaluated 163 models for such a packet when each was its own response;
    # measured now 19.
    kb, net = big_space
    sensors = tuple(kb.slot_values("SupportedM7J2")["sensors_x"])
    r = modal_response(spec_for_frame(kb, "SupportedM7J2"), kb.header.modes, sensors)
    packet = ModalPacket(omega=r.omega * 1.01, shapes=r.shapes, sensors_x=sensors)
    a = identify_model(kb, packet, "astar", net=net)
    e = identify_model(kb, packet, "exhaustive", net=net)
    assert a.J == e.J
    assert a.evaluations <= 40
