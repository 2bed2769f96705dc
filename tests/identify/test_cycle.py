"""The identification cycle (Corollary 3) and the EST baseline.

References: the truth set here (packets of the finite-element model at chosen
parameters, meshed 4x finer than the models), and the laboratory knowledge file
examples/lab_beams.toml, whose a priori EI is 1.5625 x the strip's, so every
model frequency is 25% high.
"""

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest

from cmr_kb.identify import estimate_est, identify_cycle, identify_model, parameter_errors
from cmr_kb.kb import default_knowledge_path, load_knowledge
from cmr_kb.modal.packet import ModalPacket
from cmr_kb.structures.modal import modal_response
from cmr_kb.structures.spec import spec_for_frame

ROOT = Path(__file__).resolve().parents[2]
LAB = load_knowledge(ROOT / "examples" / "lab_beams.toml")
KB = load_knowledge(default_knowledge_path())
EI0, RHOA0 = 7.875, 0.405  # knowledge/beams.toml


def packet(kb, frame, truth, shapes=True):
    r = modal_response(spec_for_frame(kb, frame, dict(truth, elements=4 * kb.slot_values(frame)["elements"])), 4)
    return ModalPacket.from_response(r.omega, r.shapes if shapes else None, r.sensors_x if shapes else None)


def test_free_free_with_a_prior_25_percent_stiff_ends_on_free_free():
    nominal = {"EI": 42.67}  # the strip's EI; the file's a priori value is 66.67
    p = packet(LAB, "FreeFree", nominal, shapes=False)
    # First elastic free-free mode: f = (4.7300)^2 / (2 pi L^2) sqrt(EI / rhoA) (Blevins, Table 8-1).
    assert p.freq_hz[0] == pytest.approx(4.7300**2 / (2 * math.pi * 0.8**2) * math.sqrt(42.67 / 1.256), rel=1e-4)
    # The trap: model identification alone picks pinned-free.
    assert identify_model(LAB, p).model == "PinnedFree"
    result = identify_cycle(LAB, p)
    assert result.model == "FreeFree" and result.match and result.converged
    assert result.cycles[0].search_model == "PinnedFree"
    assert result.cycles[0].competing["FreeFree"] < result.cycles[0].competing["PinnedFree"]
    ratio = math.sqrt(result.parameters["EI"] / result.parameters["rhoA"])
    assert ratio == pytest.approx(math.sqrt(42.67 / 1.256), rel=1e-3)
    assert not result.fit.identifiable["EI"]  # frequencies alone fix only the ratio


@pytest.mark.parametrize(
    "frame, scale_EI, scale_rhoA",
    [
        ("ClMass", 0.72, 1.25),
        ("Supported", 1.3, 0.75),
        ("SprgFree", 1.25, 1.0),
        ("SMass", 0.8, 0.8),
    ],
)
def test_cycle_converges_from_priors_30_percent_off(frame, scale_EI, scale_rhoA):
    truth = {"EI": EI0, "rhoA": RHOA0}
    prior = {"EI": EI0 * scale_EI, "rhoA": RHOA0 * scale_rhoA}
    p = packet(KB, frame, truth).with_noise(0.05, np.random.default_rng(7))
    result = identify_cycle(KB, p, prior=prior)
    assert result.model == frame
    ratio = math.sqrt(result.parameters["EI"] / result.parameters["rhoA"])
    assert ratio == pytest.approx(math.sqrt(EI0 / RHOA0), rel=0.02)
    assert 1 <= len(result.cycles) <= 5


def test_est_distorts_its_parameters_where_cmr_changes_form():
    # The cantilever's tip comes to rest on a surface: clamped-supported.
    truth = {"EI": EI0 * 1.1, "rhoA": RHOA0 * 0.95}
    p = packet(KB, "ClSupp", truth)
    cmr = identify_cycle(KB, p)
    est = estimate_est(KB, p, "ClFree")
    assert cmr.model == "ClSupp" and est.frame == "ClFree"
    est_errors = parameter_errors(est.parameters, truth)
    assert max(abs(e) for e in est_errors.values()) > 10.0  # distorted
    cmr_ratio = math.sqrt(cmr.parameters["EI"] / cmr.parameters["rhoA"])
    assert cmr_ratio == pytest.approx(math.sqrt(truth["EI"] / truth["rhoA"]), rel=1e-3)
    assert est.frequency_rms > 10 * cmr.fit.frequency_rms
    assert est.mean_mac < 0.9 < cmr.fit.mean_mac
    assert est.J > 100 * max(cmr.J, 1e-6)


def test_a_file_without_parameters_identifies_the_stiffness_scale(tmp_path):
    text = (ROOT / "examples" / "lab_beams.toml").read_text()
    start = text.index("[parameters]")
    stripped = text[:start] + text[text.index("[frames.Strip]") :]
    path = tmp_path / "lab.toml"
    path.write_text(stripped)
    kb = load_knowledge(path)
    p = packet(kb, "FreeFree", {"EI": 42.67}, shapes=False)
    result = identify_cycle(kb, p)
    assert result.model == "FreeFree" and result.fit.free == ["EI"]
    # rhoA stays at the file's 1.256, so EI itself is fixed by the frequencies.
    assert result.parameters["EI"] == pytest.approx(42.67, rel=1e-3)
    assert result.fit.identifiable["EI"]


def test_est_defaults_to_the_first_model_and_to_the_packets_scaling():
    # The a-priori form is the knowledge file's first model (ClFree in beams.toml); the CLI
    # and the TUI leave it to estimate_est.
    p = packet(KB, "ClSupp", {"EI": EI0 * 1.1})
    default = estimate_est(KB, p)
    named = estimate_est(KB, p, "ClFree", mass_normalized=False)
    assert default.frame == "ClFree" and default.parameters == named.parameters and default.J == named.J
    assert not default.mass_normalized
    # A packet that records unit modal mass is fitted as such unless told otherwise.
    scaled = dataclasses.replace(p, scaling="unit_modal_mass")
    assert (
        estimate_est(KB, scaled).mass_normalized and not estimate_est(KB, scaled, mass_normalized=False).mass_normalized
    )
    assert identify_cycle(KB, scaled, max_cycles=1).fit.mass_normalized
