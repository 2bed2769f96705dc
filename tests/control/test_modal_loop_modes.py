"""The uncontrolled poles of a modal state space in closed form, against numpy's eigenvalues."""

import numpy as np
import pytest

from cmr_kb.control import loop_modes, modal_loop_modes


@pytest.mark.parametrize(
    "omega, zeta",
    [
        ([0.0, 0.0, 13.1, 82.0, 230.5], 0.005),  # two rigid-body modes, light damping
        ([2.0, 15.0, 40.0], [0.02, 0.7, 1.5]),  # one overdamped mode: two real poles
        (np.linspace(1.0, 5000.0, 160), 0.01),  # a fine mesh's spread of frequencies
    ],
)
def test_closed_form_poles_match_the_eigenvalues_of_A(omega, zeta):
    w = np.asarray(omega, dtype=float)
    z = np.broadcast_to(np.asarray(zeta, dtype=float), w.shape)
    n = len(w)
    A = np.block([[np.zeros((n, n)), np.eye(n)], [-np.diag(w**2), -np.diag(2 * z * w)]])
    ref, got = loop_modes(A).poles, modal_loop_modes(w, z).poles
    assert len(got) == len(ref)
    for a, b in zip(ref, got):
        assert b.re == pytest.approx(a.re, abs=1e-9 * max(1.0, a.frequency))
        assert b.im == pytest.approx(a.im, abs=1e-9 * max(1.0, a.frequency))
