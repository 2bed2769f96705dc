"""The frequency-only residual: a uniform stiffness change scales every frequency by sqrt(s)."""

import math

import numpy as np
import pytest

from cmr_kb.identify import evaluate_j
from cmr_kb.identify.drift import frequency_residual
from cmr_kb.kb import default_knowledge_path, load_knowledge
from cmr_kb.modal.packet import ModalPacket
from cmr_kb.structures.modal import modal_response
from cmr_kb.structures.spec import spec_for_frame

KB = load_knowledge(default_knowledge_path())


def test_half_the_stiffness_shows_as_sqrt_half():
    r = modal_response(spec_for_frame(KB, "ClMass", {"EI": 7.875 * 0.5}), 4)
    packet = ModalPacket.from_response(r.omega, r.shapes, r.sensors_x)
    res = frequency_residual(KB, "ClMass", packet)
    assert res.mean == pytest.approx(math.sqrt(0.5) - 1, rel=1e-9)
    assert res.stiffness_scale == pytest.approx(0.5, rel=1e-9)
    # J of the same packet stays below the shipped tolerance 3 (issue 8: h = 2.0).
    nominal = modal_response(spec_for_frame(KB, "ClMass"), 6)
    from cmr_kb.identify import Weights

    h = evaluate_j(packet.omega, packet.shapes, nominal.omega, nominal.shapes, Weights(1.0, 60.0, 50.0)).J
    assert h < KB.monitoring.tolerance


def test_noise_averages_out():
    r = modal_response(spec_for_frame(KB, "ClFree"), 4)
    packet = ModalPacket.from_response(r.omega, r.shapes, r.sensors_x)
    rng = np.random.default_rng(0)
    means = [frequency_residual(KB, "ClFree", packet.with_noise(0.10, rng)).mean for _ in range(200)]
    # measured / model - 1 = u, uniform in +-0.1: the mean of 4 has standard deviation 0.1 / sqrt(3 * 4).
    assert np.std(means) == pytest.approx(0.1 / math.sqrt(12), rel=0.15)
    assert abs(np.mean(means)) < 0.01
