"""Nelson's sensitivities in band storage against the dense solve of the same matrices.

References: the dense assembly (every entry of the band assembly is the dense one to
the bit), and the dense Nelson solve with the row and column of the held component
removed (``_dense_derivatives``, the method before band storage).
"""

import numpy as np
import pytest

from cmr_kb.identify import sensitivity
from cmr_kb.structures import BeamSpec, assemble
from cmr_kb.structures.beam_fe import assemble_banded, reduce_band
from cmr_kb.structures.modal import expected_rigid_body_modes, solve_modes

FAMILIES = [
    dict(left="clamped", tip_mass=0.04, tip_inertia=1e-4),
    dict(left="spring", left_k=2e4, left_kr=40.0, right="pinned"),
    dict(left="pinned"),
    dict(),
    dict(left="clamped", right="spring", right_k=400.0, EI_zones=(1.0, 0.5, 2.0), rhoA_zones=(1.0, 1.5)),
    dict(left="clamped", masses=((0.5, 0.1, 1e-4),), springs=((0.3, 10.0, 1.0),), supports=(0.75,)),
]
TOL_L, TOL_S = 3e-11, 1e-7
SLOTS = ["EI", "rhoA", "tip_mass", "tip_inertia", "left_k", "left_kr", "right_k", "damping_ratio"]


def _spec(elements, **kw):
    return BeamSpec(length=1.0, EI=7.875, rhoA=0.405, elements=elements, sensors_x=(0.1, 0.4, 0.7, 1.0), **kw)


def _dense_band(A, w=3):
    n = A.shape[0]
    ab = np.zeros((2 * w + 1, n))
    for i in range(n):
        for j in range(max(0, i - w), min(n, i + w + 1)):
            ab[w + i - j, j] = A[i, j]
    return ab


@pytest.mark.parametrize("family", range(len(FAMILIES)))
def test_band_assembly_is_the_dense_one(family):
    spec = _spec(20, **FAMILIES[family])
    asm = assemble(spec)
    Kb, Mb = assemble_banded(spec)
    np.testing.assert_array_equal(Kb, _dense_band(asm.K))
    np.testing.assert_array_equal(Mb, _dense_band(asm.M))
    # Nothing of K or M lies outside the band.
    assert np.count_nonzero(asm.K) == np.count_nonzero(Kb) and np.count_nonzero(asm.M) == np.count_nonzero(Mb)
    if asm.free is not None:
        np.testing.assert_array_equal(reduce_band(Kb, asm.free), _dense_band(asm.K_free))
        np.testing.assert_array_equal(reduce_band(Mb, asm.free), _dense_band(asm.M_free))


@pytest.mark.parametrize("elements", [20, 160])
@pytest.mark.parametrize("family", range(len(FAMILIES)))
def test_banded_nelson_against_the_dense_solve(elements, family):
    spec = _spec(elements, **FAMILIES[family])
    slots = SLOTS + (["EI@zone2", "rhoA@zone1"] if "EI_zones" in FAMILIES[family] else [])
    banded = sensitivity.modal_sensitivities(spec, slots, 6)
    # The dense method on the same modes (modal_sensitivities asks for as many).
    sol = solve_modes(spec, 6 + expected_rigid_body_modes(spec))
    asm, r = sol.assembly, sol.rigid_body_modes
    Q = asm.T.T @ sol.vectors[:, r : r + 6]
    lam = sol.omega[r : r + 6] ** 2
    S = sensitivity.sensor_matrix(spec, spec.sensors_x) @ asm.T
    d_lambda, d_shapes = sensitivity._dense_derivatives(spec, slots, asm, Q, lam, S)
    # Per slot (their units differ), against the larger of the column's largest entry and the
    # natural scale, the quantity over the slot's value (a relative change of the slot): where
    # the exact derivative is 0 (shapes do not depend on a uniform EI) both are round-off.
    # d lambda is a quadratic form of K's size with cancellation: the two summation orders differ
    # by up to 2.8e-12 of that scale (measured). The eigenvector derivatives carry the conditioning of
    # K - lambda M: both solves are backward stable and differ by up to 8.2e-9 (measured, 160 elements; 1e-12 at 20).
    shapes_max = np.abs(banded.shapes).max()
    for j, slot in enumerate(slots):
        step = abs(sensitivity._moved(spec, slot)[1]) or 1.0
        scale_l = max(np.abs(d_lambda[:, j]).max(), lam.max() / step)
        scale_s = max(np.abs(d_shapes[:, :, j]).max(), shapes_max / step)
        assert np.abs(banded.d_lambda[:, j] - d_lambda[:, j]).max() <= TOL_L * scale_l, slot
        assert np.abs(banded.d_shapes[:, :, j] - d_shapes[:, :, j]).max() <= TOL_S * scale_s, slot
