"""Parameter identification recovers the parameters of a plant it did not see.

The independent reference is the truth set here: packets are made from the
finite-element model at chosen slot values (exact, or with the paper's 10%
multiplicative noise) and the fit starts from the knowledge file's values.
"""

import math

import numpy as np
import pytest

from cmr_kb.errors import CmrKbError
from cmr_kb.identify.parameters import identify_parameters, parameter_errors
from cmr_kb.kb import default_knowledge_path, load_knowledge
from cmr_kb.modal.packet import ModalPacket
from cmr_kb.structures.modal import modal_response
from cmr_kb.structures.spec import spec_for_frame

KB = load_knowledge(default_knowledge_path())
EI0, RHOA0 = 7.875, 0.405  # knowledge/beams.toml, frames.Beam


def packet(frame, truth, elements=None, damping=None):
    overrides = dict(truth, **({"elements": elements} if elements else {}))
    r = modal_response(spec_for_frame(KB, frame, overrides), 4)
    return ModalPacket.from_response(r.omega, r.shapes, r.sensors_x, None if damping is None else [damping] * 4)


@pytest.mark.parametrize(
    "frame, truth",
    [
        ("ClFree", {"EI": EI0 * 1.25, "rhoA": RHOA0 * 0.8}),
        ("ClMass", {"EI": EI0 * 0.75, "rhoA": RHOA0 * 1.2, "tip_mass": 0.06}),
        ("SprgFree", {"EI": EI0 * 1.1, "rhoA": RHOA0 * 0.9, "left_k": 3.0e4, "left_kr": 60.0}),
        ("PinFree", {"EI": EI0 * 0.7, "rhoA": RHOA0 * 1.3}),
    ],
)
def test_exact_mass_normalized_packets_give_the_truth(frame, truth):
    fit = identify_parameters(KB, frame, packet(frame, truth), mass_normalized=True)
    errors = parameter_errors(fit.parameters, truth)
    assert max(abs(e) for e in errors.values()) < 0.05, errors
    assert all(fit.identifiable.values())
    assert fit.identifiability.rank == len(fit.free)
    assert fit.J < 1e-6


def test_frequencies_and_unscaled_shapes_fix_only_the_ratio():
    truth = {"EI": EI0 * 1.3, "rhoA": RHOA0 * 0.9}
    fit = identify_parameters(KB, "ClFree", packet("ClFree", truth))
    ratio = math.sqrt(fit.parameters["EI"] / fit.parameters["rhoA"])
    assert ratio == pytest.approx(math.sqrt(truth["EI"] / truth["rhoA"]), rel=1e-5)
    assert fit.identifiability.rank == 1
    assert not fit.identifiable["EI"] and not fit.identifiable["rhoA"]
    assert fit.stderr["EI"] is None
    ((a, b, rho),) = fit.identifiability.correlated
    assert {a, b} == {"EI", "rhoA"} and rho > 0.95
    assert any("sqrt(EI/rhoA)" in note for note in fit.identifiability.notes)
    # Along the direction the data do not see, the Tikhonov term picks the point of the
    # line EI / rhoA = c (relative values a = c b) closest to the prior (1, 1):
    # minimizing (a - 1)^2 + (b - 1)^2 gives b = (c + 1) / (c^2 + 1).
    c = 1.3 / 0.9
    assert fit.parameters["rhoA"] / RHOA0 == pytest.approx((c + 1) / (c**2 + 1), rel=1e-3)


def test_noisy_packets_of_a_finer_mesh():
    rng = np.random.default_rng(3)
    truth = {"EI": EI0 * 1.2, "rhoA": RHOA0 * 0.85, "tip_mass": 0.03}
    exact = packet("ClMass", truth, elements=80)
    ratios, masses = [], []
    for _ in range(5):
        fit = identify_parameters(KB, "ClMass", exact.with_noise(0.02, rng), mass_normalized=True)
        ratios.append(math.sqrt(fit.parameters["EI"] / fit.parameters["rhoA"]))
        masses.append(fit.parameters["tip_mass"])
        assert fit.stderr["EI"] > 0
    true_ratio = math.sqrt(truth["EI"] / truth["rhoA"])
    assert np.mean(ratios) == pytest.approx(true_ratio, rel=0.02)
    assert np.mean(masses) == pytest.approx(0.03, rel=0.10)


def test_damping_is_identified_from_the_packet():
    fit = identify_parameters(KB, "ClFree", packet("ClFree", {}, damping=0.02))
    assert fit.parameters["damping_ratio"] == pytest.approx(0.02, rel=1e-4)  # the Tikhonov pull is 1e-5
    assert fit.identifiable["damping_ratio"]


def test_bounds_hold_and_bad_requests_are_refused():
    # A plant 3x stiffer than the prior: EI stops at its upper bound (2x).
    fit = identify_parameters(KB, "ClFree", packet("ClFree", {"EI": EI0 * 3}), free=["EI"])
    assert fit.parameters["EI"] == pytest.approx(2 * EI0, rel=1e-6)
    with pytest.raises(CmrKbError, match="cannot be identified"):
        identify_parameters(KB, "ClFree", packet("ClFree", {}), free=["length"])
    with pytest.raises(CmrKbError, match="not a numeric model slot"):
        identify_parameters(KB, "ClFree", packet("ClFree", {}), prior={"left": 1.0})
    with pytest.raises(CmrKbError, match="scale bounds but its a priori value"):
        identify_parameters(KB, "ClFree", packet("ClFree", {}), free=["tip_mass"])


def test_prior_overrides_the_knowledge_file():
    truth = {"EI": EI0 * 1.25}
    fit = identify_parameters(
        KB, "ClFree", packet("ClFree", truth), prior={"EI": EI0 * 1.2, "rhoA": RHOA0}, free=["EI"]
    )
    assert fit.prior["EI"] == pytest.approx(EI0 * 1.2)
    assert fit.parameters["EI"] == pytest.approx(EI0 * 1.25, rel=1e-4)
    assert fit.parameters["rhoA"] == RHOA0
