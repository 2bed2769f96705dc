"""LSCF against an independent implementation (sdypy-EMA) and the finite-element truth.

Issue 13, section 4: LSCF fitted the receptance (accelerance / w^2), and on a
noise-free ClMass test mode 4 came out with MAC 0.966, so `identify` found no
model within epsilon.  Fitted in the form measured, the modes agree with
sdypy-EMA's LSCF + LSFD on the same FRFs (the issue measured frequencies within
0.05% and MACs >= 0.99997 for sdypy-EMA against the true modes).
"""

import warnings

import numpy as np
import pytest

from cmr_kb.identify import identify_model, mac
from cmr_kb.measure import make_plant, modal_analysis, simulate_test


@pytest.fixture(scope="module")
def clmass_lscf(beams_kb):
    data = simulate_test(beams_kb, "ClMass", seed=0)  # noise-free, acceleration sensors
    frf, extraction = modal_analysis(data, method="lscf")
    return frf, extraction


def test_noise_free_lscf_modes_are_the_true_modes_and_identify_matches(beams_kb, clmass_lscf):
    frf, extraction = clmass_lscf
    assert frf.sensor_kind == "acceleration"
    plant = make_plant(beams_kb, "ClMass")
    sol = plant.solution
    true_f = sol.omega[:4] / (2 * np.pi)
    true_shapes = sol.displacement_at(list(plant.sensors_x))[:, :4].T
    assert len(extraction.modes) == 4
    for m, f, shape in zip(extraction.modes, true_f, true_shapes):
        assert m.frequency_hz == pytest.approx(f, rel=5e-5)
        assert m.damping == pytest.approx(0.01, rel=0.01)
        assert mac(m.shape, shape) >= 0.9999  # before: 0.966 for mode 4
    result = identify_model(beams_kb, extraction.packet(beams_kb.header.modes))
    assert result.model == "ClMass" and result.match


def test_lscf_agrees_with_sdypy_ema(clmass_lscf):
    from sdypy import EMA

    frf, extraction = clmass_lscf
    ours = extraction.modes
    lo = 0.5 * ours[0].frequency_hz  # the band modal_analysis gives LSCF
    keep = frf.f <= 1.1 * ours[-1].frequency_hz
    hi = float(frf.f[keep][-1])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        model = EMA.Model(
            frf=frf.H[:, keep],
            freq=frf.f[keep],
            lower=lo,
            upper=hi,
            pol_order_high=20,
            frf_form="accelerance",
            driving_point=frf.sensors_x.index(frf.excitation_x),
        )
        model.get_poles(show_progress=False)
        model.select_closest_poles([m.frequency_hz for m in ours], f_window=5)
        model.get_constants(whose_poles="own", f_lower=lo, f_upper=hi)
        shapes = model.normal_mode()
    for i, m in enumerate(ours):
        assert m.frequency_hz == pytest.approx(model.nat_freq[i], rel=5e-4)  # measured: 4e-6 to 9e-6
        assert m.damping == pytest.approx(model.nat_xi[i], rel=0.01)
        assert mac(m.shape, shapes[:, i]) >= 0.99997  # measured: 0.99998 to 1.0
