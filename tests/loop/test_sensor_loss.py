"""The gain applied while outputs are out of the loop (cmr_kb.loop.sensor_loss), against a loop built here.

The reference is the sampled, delayed loop assembled independently: the evaluation model's
(A, B, C) discretized by the matrix exponential of the augmented [[A, B], [0, 0]] (not the
library's modal ZOH), and the state [x[k]; f[k-1]] of the roll-off filter
f[k] = a f[k-1] + (1 - a) y[k] and the delayed law u[k] = -G f[k-1] written out by hand.
Tolerance: the loop's spectral radius is compared with 1 only where it is at least 1e-6
away (the library's own stability margin is 1e-9; radii this close to 1 would depend on
round-off).
"""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg

from cmr_kb.control import design_controller
from cmr_kb.control.margins import evaluation_model
from cmr_kb.loop import load_scenario
from cmr_kb.loop.runner import design_options
from cmr_kb.loop.scenario import scenario_path
from cmr_kb.loop.sensor_loss import HALVINGS, gain_for_outputs

DT = 1 / 200
PAIRS = [(0, 1)]


@pytest.fixture(scope="module")
def clfree():
    # The initial controller of the shipped fault cases: ClFree, one displacement-velocity pair,
    # r = "auto", 200 Hz with one sample of computation delay, the roll-off filter.
    loaded = load_scenario(scenario_path("faults/stuck_sensor"))
    c = loaded.scenario.controller
    assert c.rate_hz == 1 / DT and c.delay and c.pairs == 1 and c.sensing == "disp-vel"
    return design_controller(
        loaded.kb, c.initial_model, parameters=c.initial_parameters, simulate=False, **design_options(loaded.scenario)
    )


def _radius(design, G):
    ev = evaluation_model(design.design)
    n, m = ev.A.shape[0], ev.B.shape[1]
    aug = np.zeros((n + m, n + m))
    aug[:n, :n], aug[:n, n:] = ev.A, ev.B
    phi = scipy.linalg.expm(aug * DT)
    Ad, Bd = phi[:n, :n], phi[:n, n:]
    p = ev.C.shape[0]
    a = design.rolloff_pole
    M = np.block([[Ad, -Bd @ G], [(1 - a) * ev.C, a * np.eye(p)]])
    return float(np.max(np.abs(np.linalg.eigvals(M))))


@pytest.mark.parametrize("mask", [(1.0, 1.0), (1.0, 0.0), (0.0, 1.0), (0.0, 0.0)])
def test_the_gain_left_is_stable_on_the_model_and_the_least_degraded(clfree, mask):
    G = clfree.G
    mask = np.array(mask)
    choice = gain_for_outputs(G, mask, clfree.design, DT, True, clfree.rolloff_pole, PAIRS)
    kept = G * mask[None, :]
    r_kept = _radius(clfree, kept)
    assert abs(r_kept - 1) > 1e-6
    if r_kept < 1:
        # The designed gain on the outputs left holds: it is kept as it is.
        assert choice.step == "columns"
        np.testing.assert_array_equal(choice.G, kept)
        return
    assert choice.step in ("rate", "off")
    assert not np.any(choice.G[:, 0])  # no displacement feedback in a degraded gain
    if choice.step == "rate":
        assert mask[1] == 1 and 0 <= choice.halvings <= HALVINGS
        assert choice.G[0, 1] == pytest.approx(abs(G[0, 1]) / 2**choice.halvings, rel=1e-12)
        assert _radius(clfree, choice.G) < 1 - 1e-6
        if choice.halvings:
            assert _radius(clfree, 2 * choice.G) >= 1 - 1e-6  # one halving fewer was not stable
    else:
        assert not np.any(choice.G)


def test_both_degradations_occur_on_the_shipped_initial_controller(clfree):
    # On this design the reference loop holds with the displacement column alone (measured
    # radius 0.9959) and not with the velocity column alone (1.00017: spillover through the
    # delay), so the first keeps its column and the second falls to rate feedback.
    masks = [(1.0, 0.0), (0.0, 1.0)]
    refs = {mask: _radius(clfree, clfree.G * np.array(mask)[None, :]) for mask in masks}
    steps = {
        mask: gain_for_outputs(clfree.G, np.array(mask), clfree.design, DT, True, clfree.rolloff_pole, PAIRS).step
        for mask in masks
    }
    assert refs[(1.0, 0.0)] < 1 - 1e-6 and refs[(0.0, 1.0)] > 1 + 1e-6
    assert steps == {(1.0, 0.0): "columns", (0.0, 1.0): "rate"}
