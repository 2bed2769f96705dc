"""The real normal mode in complex residues, shared by peak fitting and LSCF."""

import numpy as np

from cmr_kb.measure.extraction import real_normal_mode


def test_a_mass_normalized_mode_comes_back_from_rotated_driving_point_residues():
    # Residues of a proportionally damped mode: A_s = phi_s phi_a times one complex
    # factor (here e^{0.7j}, the same for every sensor); phi is unit modal mass.
    phi = np.array([0.3, -0.8, 1.25])
    sensors = (0.5, 1.0, 2.0)
    residues = phi * phi[2] * np.exp(0.7j)
    shape, mpc = real_normal_mode(residues, sensors, excitation_x=2.0)
    np.testing.assert_allclose(shape, phi, rtol=1e-12)
    assert abs(mpc - 1.0) < 1e-12


def test_without_a_driving_point_the_shape_has_unit_length_and_scattered_phases_lower_mpc():
    residues = np.array([3.0, 4.0j])  # phases 90 degrees apart: sum A^2 = 9 - 16 = -7
    shape, mpc = real_normal_mode(residues, (1.0, 2.0), excitation_x=0.0)
    assert abs(np.linalg.norm(shape) - 1.0) < 1e-12
    # MPC = |sum A^2| / sum |A|^2 = 7 / 25 by hand.
    assert abs(mpc - 7 / 25) < 1e-12
