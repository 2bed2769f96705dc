"""The second shipped model space, knowledge/lab_beams.toml: it loads, lints clean, its frames
follow the analytic beam frequencies, and identification finds the family of simulated packets."""

import contextlib
import io

import numpy as np
import pytest

from cmr_kb.cli import main
from cmr_kb.identify import identify_model
from cmr_kb.identify.lint import lint_knowledge
from cmr_kb.kb import DiscriminationNet, load_knowledge, shipped_knowledge_dir
from cmr_kb.modal import ModalPacket
from cmr_kb.structures import modal_response, spec_for_frame

LAB = shipped_knowledge_dir() / "lab_beams.toml"
EI, RHOA, L = 42.67, 1.256, 0.8  # the strip of the file's header: 0.8 m x 40 mm x 4 mm steel


@pytest.fixture(scope="module")
def lab():
    return load_knowledge(LAB)


def test_it_loads_with_two_levels_and_its_thresholds(lab):
    net = DiscriminationNet.from_knowledge(lab)
    assert net.models_in_space == 8 and net.depth == 2
    assert sorted(n for n in lab.candidates() if lab.level(n) == 1) == ["ClampFree", "FreeFree", "PinPin", "Suspended"]
    assert lab.monitoring.tolerance == 3.0 and lab.monitoring.min_modes == 3
    assert set(lab.declared_parameters("SuspendedMass")) == {"EI", "rhoA", "damping_ratio", "left_k", "right_k"}
    assert set(lab.declared_parameters("PinPin")) == {"EI", "rhoA", "damping_ratio"}


def test_frames_follow_the_analytic_frequencies(lab):
    """Blevins, Table 8-1: f_n = (beta_n L)^2 / (2 pi) sqrt(EI / (rhoA L^4)); beta L = n pi for
    pinned-pinned, 4.7300, 7.8532 for free-free, 1.8751, 4.6941 for clamped-free."""
    scale = np.sqrt(EI / (RHOA * L**4)) / (2 * np.pi)
    expected = {"PinPin": [np.pi, 2 * np.pi], "FreeFree": [4.7300, 7.8532], "ClampFree": [1.8751, 4.6941]}
    for frame, betas in expected.items():
        f = modal_response(spec_for_frame(lab, frame), 4).omega[:2] / (2 * np.pi)
        assert f == pytest.approx(np.array(betas) ** 2 * scale, rel=2e-3), frame
    # The suspension: bounce at sqrt(2 k / m) for a rigid strip of mass rhoA L on two 200 N/m springs.
    bounce = modal_response(spec_for_frame(lab, "Suspended"), 4).omega[0] / (2 * np.pi)
    assert bounce == pytest.approx(np.sqrt(2 * 200.0 / (RHOA * L)) / (2 * np.pi), rel=0.03)


def test_lint_is_clean_as_the_file_says(lab):
    report = lint_knowledge(lab)
    assert (report.errors, report.warnings) == (0, 0)
    assert report.least_separation == pytest.approx(6.78, abs=0.01)
    assert [s.level for s in report.levels] == [1, 2]
    assert report.levels[0].smallest_pair == ("FreeFree", "Suspended")
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        assert main(["--kb", str(LAB), "kb", "lint"]) == 0
    assert out.getvalue().splitlines()[-1] == "0 errors, 0 warnings"


@pytest.mark.parametrize("frame", ["Suspended", "PinPinMass", "ClampFreeMass"])
def test_identify_finds_the_family_of_a_simulated_packet(lab, frame):
    """Packets from a 96-element model of the frame (four times the file's mesh, so not the
    models' own discretization), 5% uniform noise on frequencies and shapes."""
    spec = spec_for_frame(lab, frame, {"elements": 96})
    r = modal_response(spec, lab.header.modes)
    rng = np.random.default_rng(7)
    for _ in range(3):
        packet = ModalPacket.from_response(r.omega, r.shapes, spec.sensors_x).with_noise(0.05, rng)
        result = identify_model(lab, packet, "best-first")
        assert result.model == frame and result.match, (frame, result.model, result.J)


def test_the_monitor_runs_on_it(lab):
    from cmr_kb.rules import Monitor

    spec = spec_for_frame(lab, "PinPin")
    r = modal_response(spec, lab.header.modes)
    packet = ModalPacket.from_response(r.omega, r.shapes, spec.sensors_x)
    monitor = Monitor(lab, "PinPin")
    assert [d.kind for d in monitor.process(packet, 0.0)] == ["healthy"]
