"""The heuristic J of Eq. (56), the mode alignment and the A* lower bound."""

import numpy as np
import pytest

from cmr_kb.identify import Weights, align_modes, evaluate_j, lower_bound_j, mac, subtree_spread
from cmr_kb.identify.heuristic import frequency_error, mac_matrix


def test_mac_is_scale_invariant_and_bounded():
    u = np.array([1.0, 2.0, -1.0])
    assert mac(u, -3 * u) == pytest.approx(1.0)
    assert mac(u, np.array([2.0, -1.0, 0.0])) == pytest.approx(0.0)
    M = mac_matrix(np.eye(3), np.array([[1.0, 1.0, 0.0]]))
    np.testing.assert_allclose(M[:, 0], [0.5, 0.5, 0.0])


def test_frequency_error_is_antisymmetric_and_2dw_for_small_errors():
    assert frequency_error(2.0, 1.0) == pytest.approx(-frequency_error(1.0, 2.0))
    assert frequency_error(1.001, 1.0) == pytest.approx(0.002, rel=1e-3)


def test_j_is_zero_on_the_model_itself_and_sums_terms():
    omega = np.array([10.0, 40.0, 90.0])
    shapes = np.array([[1.0, 2.0, 3.0], [1.0, -1.0, 1.0], [2.0, 0.0, -1.0]])
    w = Weights(a=2.0, b=5.0, skip=100.0)
    assert evaluate_j(omega, shapes, omega, shapes, w).J == pytest.approx(0.0, abs=1e-12)
    measured = omega * np.array([1.1, 1.0, 1.0])
    ev = evaluate_j(measured, shapes, omega, shapes, w)
    e = (10.0**2 - 11.0**2) / (10.0 * 11.0)
    assert ev.J == pytest.approx(2.0 * e**2)
    assert ev.pairs == ((0, 0), (1, 1), (2, 2))


def test_frequency_only_packet():
    omega = np.array([10.0, 40.0])
    ev = evaluate_j(omega * 1.05, None, np.array([10.0, 40.0, 90.0]), None, Weights(1.0, 1.0, 10.0))
    assert ev.shape_terms == () and ev.pairs == ((0, 0), (1, 1))


def test_a_missed_mode_does_not_shift_every_pair():
    model = np.array([10.0, 40.0, 90.0, 160.0, 250.0])
    rng = np.random.default_rng(0)
    shapes = rng.standard_normal((5, 6))
    measured = model[[0, 2, 3]]  # mode 2 was not seen
    ev = evaluate_j(measured, shapes[[0, 2, 3]], model, shapes, Weights(1.0, 10.0, 3.0))
    assert ev.pairs == ((0, 0), (1, 2), (2, 3))
    assert ev.J == pytest.approx(3.0)  # one skipped model mode


def test_an_extra_measured_mode_spoils_one_pair_only():
    model = np.array([10.0, 40.0, 90.0, 160.0])
    measured = np.array([10.0, 25.0, 40.0, 90.0])  # a spurious peak at 25
    ev = evaluate_j(measured, None, model, None, Weights(1.0, 0.0, 2.0))
    assert (0, 0) in ev.pairs and (2, 1) in ev.pairs and (3, 2) in ev.pairs
    assert ev.J == pytest.approx(2.0)


def test_alignment_against_brute_force():
    from itertools import combinations

    rng = np.random.default_rng(3)
    for _ in range(200):
        n, m = rng.integers(1, 4), rng.integers(1, 6)
        cost = rng.uniform(0, 3, (n, m))
        skip = rng.uniform(0.1, 2.0)
        best = np.inf
        # enumerate order-preserving partial matchings
        for k in range(0, min(n, m) + 1):
            for rows in combinations(range(n), k):
                for cols in combinations(range(m), k):
                    top = max(cols) + 1 if cols else 0
                    total = sum(cost[r, c] for r, c in zip(rows, cols)) + skip * (n - k) + skip * (top - k)
                    best = min(best, total)
        assert align_modes(cost, skip)[0] == pytest.approx(best)


def test_lower_bound_never_exceeds_j_of_any_model_in_the_spread():
    rng = np.random.default_rng(7)
    w = Weights(1.0, 20.0, 5.0)
    for _ in range(300):
        ref_omega = np.sort(rng.uniform(1, 100, 5))
        ref_shapes = rng.standard_normal((5, 4))
        others = []
        for _ in range(rng.integers(1, 5)):
            omega = ref_omega * np.exp(rng.normal(0, 0.3, 5))
            others.append((omega, ref_shapes + rng.normal(0, 0.5, ref_shapes.shape)))
        spread = subtree_spread(ref_omega, ref_shapes, others)
        measured = np.sort(rng.uniform(1, 100, 3))
        meas_shapes = rng.standard_normal((3, 4))
        bound = lower_bound_j(measured, meas_shapes, ref_omega, ref_shapes, spread, w)
        for omega, shapes in others:
            assert bound <= evaluate_j(measured, meas_shapes, omega, shapes, w).J + 1e-9
        assert (
            lower_bound_j(measured, None, ref_omega, None, spread, w)
            <= min(evaluate_j(measured, None, o, None, w).J for o, _ in others) + 1e-9
        )


def test_subtree_spread_matches_a_model_by_model_reference():
    # Reference: the ratios and the angle arccos(sqrt(MAC)) of each model taken one at a time.
    rng = np.random.default_rng(11)
    for _ in range(50):
        ref_omega = np.sort(rng.uniform(1, 100, 6))
        ref_shapes = rng.standard_normal((6, 7))
        others = [
            (ref_omega * np.exp(rng.normal(0, 0.2, 6)), ref_shapes + rng.normal(0, 0.4, (6, 7)))
            for _ in range(rng.integers(1, 30))
        ]
        spread = subtree_spread(ref_omega, ref_shapes, others)
        ratios = np.array([o / ref_omega for o, _ in others])
        angles = np.array([[np.arccos(np.sqrt(mac(ref_shapes[j], s[j]))) for j in range(6)] for _, s in others])
        assert np.allclose(spread.ratio_low, np.minimum(1.0, ratios.min(axis=0)), rtol=0, atol=1e-15)
        assert np.allclose(spread.ratio_high, np.maximum(1.0, ratios.max(axis=0)), rtol=0, atol=1e-15)
        assert np.allclose(spread.angle, angles.max(axis=0), rtol=0, atol=1e-7)
