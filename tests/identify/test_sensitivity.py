"""Analytic eigenvalue and eigenvector sensitivities against independent references.

References: the homogeneity of the beam eigenproblem (K is proportional to EI,
the element mass to rhoA, so omega^2 is proportional to EI / rhoA and the
mass-normalized shapes to rhoA^-1/2), and sixth-order central differences
of the eigensolution for slots that break homogeneity (tip mass, end springs).
"""

import numpy as np
import pytest

from cmr_kb.identify.sensitivity import modal_sensitivities
from cmr_kb.structures.modal import solve_modes
from cmr_kb.structures.spec import BeamSpec

SENSORS = (0.1, 0.25, 0.4, 0.55, 0.7, 0.85, 1.0)


def spec(**changes):
    base = BeamSpec(length=1.0, EI=7.875, rhoA=0.405, elements=40, left="clamped", sensors_x=SENSORS)
    return base.with_changes(**changes)


def eig(s, n=4):
    sol = solve_modes(s, n + 2)
    r = sol.rigid_body_modes
    return sol.omega[r : r + n] ** 2, sol.displacement_at(SENSORS)[:, r : r + n].T


def sixth_order(s, slot, h):
    """Sixth-order central difference of (omega^2, shapes) in one slot."""
    coef = {-3: -1 / 60, -2: 3 / 20, -1: -3 / 4, 1: 3 / 4, 2: -3 / 20, 3: 1 / 60}
    p = getattr(s, slot)
    _, ref = eig(s)
    dl, dphi = 0.0, 0.0
    for k, c in coef.items():
        lam, phi = eig(s.with_changes(**{slot: p + k * h}))
        # A symmetric beam's shapes tie in the solver's sign convention: follow the reference.
        phi = phi * np.sign(np.sum(phi * ref, axis=1))[:, None]
        dl, dphi = dl + c * lam / h, dphi + c * phi / h
    return dl, dphi


def test_stiffness_and_mass_scale_follow_homogeneity():
    s = spec(elements=60)  # a fine mesh, where eigenvalue differences lose accuracy
    sens = modal_sensitivities(s, ["EI", "rhoA"], 4)
    lam = sens.omega**2
    np.testing.assert_allclose(sens.d_lambda[:, 0], lam / s.EI, rtol=1e-7)
    np.testing.assert_allclose(sens.d_lambda[:, 1], -lam / s.rhoA, rtol=1e-7)
    scale = np.abs(sens.shapes).max()
    np.testing.assert_allclose(sens.d_shapes[:, :, 0], 0.0, atol=1e-9 * scale / s.EI)
    np.testing.assert_allclose(sens.d_shapes[:, :, 1], -sens.shapes / (2 * s.rhoA), atol=1e-9 * scale / s.rhoA)


@pytest.mark.parametrize(
    "changes, slot, h",
    [
        ({"tip_mass": 0.05}, "tip_mass", 1e-3),
        ({"left": "spring", "left_k": 2e4, "left_kr": 40.0}, "left_kr", 0.5),
        ({"left": "spring", "left_k": 2e4, "left_kr": 40.0}, "left_k", 500.0),
        ({"right": "spring", "right_k": 400.0}, "right_k", 5.0),
        ({"left": "pinned", "tip_mass": 0.02}, "tip_mass", 1e-3),
        ({"left": "free", "right": "free"}, "rhoA", 1e-3),
    ],
)
def test_against_sixth_order_differences(changes, slot, h):
    s = spec(**changes)
    sens = modal_sensitivities(s, [slot], 4)
    dl, dphi = sixth_order(s, slot, h)
    np.testing.assert_allclose(sens.d_lambda[:, 0], dl, rtol=2e-6, atol=1e-10)
    np.testing.assert_allclose(sens.d_shapes[:, :, 0], dphi, atol=2e-6 * np.abs(dphi).max() + 1e-12)


def test_slots_that_do_not_enter_have_zero_sensitivity():
    sens = modal_sensitivities(spec(), ["right_k", "damping_ratio"], 3)
    assert not sens.d_lambda.any() and not sens.d_shapes.any()
