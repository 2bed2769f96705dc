"""The exact reference (dynamic stiffness, Wittrick-Williams) against analytic beam and bar values."""

import math

import numpy as np
import pytest

from cmr_kb.structures.frame_fe import frame_element_mass, frame_element_stiffness
from cmr_kb.structures.frame_spec import FrameNode, FrameSpec, Member, Support
from tests.structures.dynamic_stiffness import DynamicStiffnessModel, member_dynamic_stiffness
from tests.structures.reference_values import LAMBDA

EI, RHOA = 7.875, 0.405
SUPPORT = {"clamped": "clamped", "pinned": "pinned", "sliding": "sliding"}


def one_member(left, right, EA, length=1.0):
    supports = tuple(
        Support(node, SUPPORT[end], direction=(1.0, 0.0)) for node, end in (("A", left), ("B", right)) if end != "free"
    )
    return FrameSpec(
        (FrameNode("A", 0.0, 0.0), FrameNode("B", length, 0.0)),
        (Member("m", "A", "B", EA, EI, RHOA, 1),),
        supports=supports,
    )


@pytest.mark.parametrize("ends", sorted(LAMBDA))
@pytest.mark.parametrize("split", [1, 3])
def test_bending_frequencies_are_the_analytic_beta_n_l_roots(ends, split):
    # EA so large that the first axial mode lies far above the fifth bending mode: the
    # count then holds bending roots only. The roots are given to 10 digits, the
    # bisection brackets to 1e-13, so 3e-9 is the reference's own rounding (lambda_n to
    # 1e-10, omega ~ lambda^2) with room; split pieces must give the same roots. Zero
    # frequencies are counted at omega_low = 1 rad/s, 1% of the lowest elastic one: a rigid
    # motion's eigenvalue -omega^2 m must stand clear of the round-off of EA / L (at 0.01
    # rad/s the axial one of a free-free member cut in three does not). Free-free has the
    # axial rigid motion besides the beam's two.
    spec = one_member(*ends, EA=1e6 * EI)
    omega, zero = DynamicStiffnessModel(spec, split).frequencies(5, omega_low=1.0)
    lam = np.sqrt(omega / math.sqrt(EI / RHOA))
    assert zero == {("free", "free"): 3, ("pinned", "free"): 1}.get(ends, 0)
    # A free-free member's roots are its clamped-clamped ones: uncut, D(omega) has its
    # pole at the root and delta = 1 - cos cosh is found there only to its cancellation.
    rtol = 1e-8 if (ends, split) == (("free", "free"), 1) else 3e-9
    np.testing.assert_allclose(lam, LAMBDA[ends], rtol=rtol)


def test_axial_and_bending_roots_interleave_in_one_count():
    # A clamped-free member: the bar's omega_k = (2k - 1) pi / 2 sqrt(EA / rhoA) / L join
    # the bending roots; EA here puts the first axial mode between bending modes 2 and 3.
    EA = 40.0 * EI
    omega, _ = DynamicStiffnessModel(one_member("clamped", "free", EA), 2).frequencies(6, omega_low=1e-2)
    bending = (np.array(LAMBDA[("clamped", "free")])) ** 2 * math.sqrt(EI / RHOA)
    axial = (2 * np.arange(1, 4) - 1) * math.pi / 2 * math.sqrt(EA / RHOA)
    expected = np.sort(np.concatenate([bending, axial]))[:6]
    np.testing.assert_allclose(omega, expected, rtol=3e-9)


def test_the_member_matrix_tends_to_the_fe_stiffness_and_consistent_mass():
    # D(omega) = K - omega^2 M + O(omega^4) with M the consistent mass, exactly, for the
    # bar and the Hermite beam (both interpolate the static solution): a check of Eqs.
    # (R1, R2) and their sign convention against the element the project uses. Below
    # omega ~ 0.3 the O(omega^4) term is under the cancellation of Eq. (R2).
    EA, L = 1.05e7, 0.3
    K = frame_element_stiffness(EA, EI, L, 1.0, 0.0)
    M = frame_element_mass(RHOA, L, 1.0, 0.0)
    gaps = []
    for omega in (1.0, 2.0):
        D = member_dynamic_stiffness(EA, EI, RHOA, L, omega)
        gaps.append(np.max(np.abs((K - D) / omega**2 - M)) / np.max(np.abs(M)))
    assert gaps[0] < 1e-6
    assert 3.5 < gaps[1] / gaps[0] < 4.5  # the next term is O(omega^2)
    np.testing.assert_allclose(member_dynamic_stiffness(EA, EI, RHOA, L, 1e-8), K, rtol=1e-12, atol=1e-9)
