"""The three searches: cost on regular trees, agreement, and the beams model space."""

import zlib

import numpy as np
import pytest

from cmr_kb.identify import ModelEvaluator, astar, best_first, exhaustive, identify_model, regular_space
from cmr_kb.modal import ModalPacket
from cmr_kb.structures import modal_response, spec_for_frame


def run_all(space, packet):
    ev = space.evaluator(packet)
    return (
        best_first(space.net, space.evaluator(packet).J, space.epsilon),
        astar(space.net, ev.J, lambda node: ev.lower_bound(space.net, node), space.epsilon),
        exhaustive(space.net, space.evaluator(packet).J, space.epsilon),
    )


@pytest.mark.parametrize("n,k", [(2, 3), (3, 3), (4, 3), (4, 5)])
def test_best_first_cost_on_a_regular_well_ordered_tree(n, k):
    space = regular_space(n, k, seed=1)
    rng = np.random.default_rng(0)
    bottom = space.bottom_models
    for truth in rng.choice(bottom, min(5, len(bottom)), replace=False):
        bf, a, ex = run_all(space, space.packet(truth, 0.01, rng))
        # Eq. (5): C = n + (k - 1)(n - 1) for a model on the bottom level.
        assert bf.evaluations == n + (k - 1) * (n - 1)
        assert ex.evaluations == n**k == ex.models_in_space
        assert bf.model == ex.model == a.model == truth
        assert a.evaluations <= ex.evaluations


def test_best_first_recovers_every_model_of_small_synthetic_trees():
    for n, k in [(2, 3), (3, 3), (4, 2)]:
        assert regular_space(n, k, seed=2).ordering().recovers_every_model


def test_astar_returns_the_global_minimum_even_when_best_first_does_not():
    # Perturbations that grow with depth (shrink > 1) break the well-ordered condition.
    space = regular_space(3, 3, shrink=2.5, seed=4)
    assert not space.ordering().recovers_every_model
    rng = np.random.default_rng(1)
    disagreements = 0
    for _ in range(40):
        truth = rng.choice(space.net.models)
        packet = space.packet(truth, 0.01, rng)
        bf, a, ex = run_all(space, packet)
        assert a.J == pytest.approx(ex.J)
        assert bf.J >= ex.J - 1e-12
        disagreements += bf.model != ex.model
    assert disagreements > 0  # the test does exercise the hard case


def test_trace_records_queue_and_actions(beams_kb, beams_net):
    spec = spec_for_frame(beams_kb, "ClMass")
    r = modal_response(spec, beams_kb.header.modes)
    result = identify_model(beams_kb, ModalPacket(r.omega, None, spec.sensors_x, r.shapes), "best-first")
    assert [s.action.split()[0] for s in result.trace] == ["expand", "match:"]
    assert result.trace[0].queue[0].model == "ClFree"
    assert [q.J for q in result.trace[0].queue] == sorted(q.J for q in result.trace[0].queue)
    data = result.to_dict()
    assert set(data) >= {"model", "J", "match", "evaluations", "models_in_space", "search", "trace"}


def noisy_packet(kb, name, rng, level=0.10):
    spec = spec_for_frame(kb, name)
    r = modal_response(spec, kb.header.modes)
    return ModalPacket.from_response(r.omega, r.shapes, spec.sensors_x).with_noise(level, rng)


def test_every_beams_model_identified_from_noisy_packets(beams_kb, beams_net):
    """Done-when of the foundation issue: 10% multiplicative noise on frequencies and
    shapes (uniform in [-10%, +10%], as "corrupted with 10% noise" in Sec. VI), many
    seeds: each model is identified in at least 95% of trials, and best-first agrees
    with exhaustive search."""
    trials = 60
    for name in beams_net.models:
        # crc32, not hash(): str hashes are salted per process, so a failure could not be replayed.
        rng = np.random.default_rng(zlib.crc32(name.encode()))
        right = agree = 0
        for _ in range(trials):
            packet = noisy_packet(beams_kb, name, rng)
            bf = identify_model(beams_kb, packet, "best-first", net=beams_net)
            ex = identify_model(beams_kb, packet, "exhaustive", net=beams_net)
            right += bf.model == name
            agree += bf.model == ex.model
            assert bf.evaluations < ex.evaluations == 12
        assert right / trials >= 0.95, name
        assert agree / trials >= 0.95, name


def test_gaussian_ten_percent_noise_still_identifies(beams_kb, beams_net):
    # A harsher reading of "10% noise": Gaussian with sigma = 10% (errors beyond 20% happen).
    rng = np.random.default_rng(11)
    right = total = 0
    for name in beams_net.models:
        for _ in range(15):
            spec = spec_for_frame(beams_kb, name)
            r = modal_response(spec, beams_kb.header.modes)
            omega = r.omega * (1 + 0.1 * rng.standard_normal(r.omega.shape))
            shapes = r.shapes * (1 + 0.1 * rng.standard_normal(r.shapes.shape))
            order = np.argsort(omega)
            result = identify_model(
                beams_kb, ModalPacket(omega[order], None, spec.sensors_x, shapes[order]), net=beams_net
            )
            right += result.model == name
            total += 1
    assert right / total >= 0.95


def test_pinned_free_and_clamped_pinned_share_frequencies_shapes_tell_them_apart(beams_kb, beams_net):
    # Reference pair: their elastic lambda_n coincide, so a frequency-only packet
    # cannot separate them; the shipped sensors span the whole link, so shapes can.
    a = modal_response(spec_for_frame(beams_kb, "PinFree"), 4)
    b = modal_response(spec_for_frame(beams_kb, "ClSupp"), 4)
    np.testing.assert_allclose(a.omega, b.omega, rtol=2e-6)  # equal up to discretization
    freq_only = ModelEvaluator.for_knowledge(beams_kb, ModalPacket(a.omega))
    assert freq_only.J("PinFree") < 1e-10 and freq_only.J("ClSupp") < 1e-10
    with_shapes = identify_model(beams_kb, ModalPacket(b.omega, None, b.sensors_x, b.shapes), net=beams_net)
    assert with_shapes.model == "ClSupp"


def test_unknown_search_is_refused(beams_kb):
    with pytest.raises(ValueError, match="unknown search"):
        identify_model(beams_kb, ModalPacket(np.array([10.0])), "dfs")


def test_packet_measured_at_other_sensor_positions(beams_kb, beams_net):
    # Models are evaluated at the packet's sensors by shape-function interpolation.
    rng = np.random.default_rng(5)
    for name in ("ClSupp", "PinFree", "SMassLg"):
        spec = spec_for_frame(beams_kb, name).with_changes(sensors_x=(0.18, 0.37, 0.61, 0.83, 0.97))
        r = modal_response(spec, beams_kb.header.modes)
        packet = ModalPacket.from_response(r.omega, r.shapes, spec.sensors_x).with_noise(0.05, rng)
        assert identify_model(beams_kb, packet, net=beams_net).model == name


def test_astar_with_spreads_kept_across_packets_still_finds_the_global_minimum(beams_kb, beams_net):
    # The branch spreads are kept for the knowledge base between packets; every later
    # packet must still get exhaustive search's answer, at least as cheaply.
    rng = np.random.default_rng(5)
    names = beams_kb.candidates()
    for _ in range(30):
        truth = names[int(rng.integers(len(names)))]
        r = modal_response(spec_for_frame(beams_kb, truth), 4, beams_kb.slot_values(truth)["sensors_x"])
        packet = ModalPacket(
            omega=r.omega * rng.uniform(0.85, 1.15, 4),
            shapes=r.shapes * rng.uniform(0.8, 1.2, r.shapes.shape),
            sensors_x=tuple(beams_kb.slot_values(truth)["sensors_x"]),
        )
        a = identify_model(beams_kb, packet, "astar", net=beams_net)
        ex = identify_model(beams_kb, packet, "exhaustive", net=beams_net)
        assert a.model == ex.model and a.J == pytest.approx(ex.J)
        assert a.evaluations <= ex.evaluations
