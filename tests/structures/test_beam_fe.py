"""Beam finite elements against analytic Euler-Bernoulli results."""

import math

import numpy as np
import pytest
from scipy.optimize import brentq

from cmr_kb.errors import ModelError
from cmr_kb.structures import BeamSpec, assemble, hermite_shape, modal_response, solve_modes
from tests.structures.reference_values import (
    CANTILEVER_S,
    CONSISTENT_CLAMPED_FREE,
    CONSISTENT_PINNED_PINNED,
    LAMBDA,
    RIGID_BODY_MODES,
)


def elastic_lambdas(spec, n=3):
    sol = solve_modes(spec, n + 2)
    omega = sol.omega[sol.rigid_body_modes :][:n]
    scale = math.sqrt(spec.EI / spec.rhoA) / spec.length**2
    return np.sqrt(omega / scale), sol.rigid_body_modes


@pytest.mark.parametrize("ends", sorted(LAMBDA))
def test_first_three_eigenvalues_match_analytic(ends):
    # 40 elements reach 1e-6 on lambda for the cantilever; for end conditions
    # whose third lambda is 8.6-11 the O(h^4) error of 40 elements is 0.8-2e-6,
    # so they are checked at 50 (below 8e-7 by the h^4 law).
    elements = 40 if ends == ("clamped", "free") else 50
    lam, rigid = elastic_lambdas(BeamSpec(1.0, 1.0, 1.0, elements, left=ends[0], right=ends[1]))
    assert rigid == RIGID_BODY_MODES.get(ends, 0)
    np.testing.assert_allclose(lam, LAMBDA[ends][:3], rtol=1e-6)


def test_forty_elements_within_1e6_for_the_cantilever_and_2e6_for_all():
    for ends, ref in LAMBDA.items():
        lam, _ = elastic_lambdas(BeamSpec(1.0, 1.0, 1.0, 40, left=ends[0], right=ends[1]))
        err = np.max(np.abs(lam / ref[:3] - 1))
        assert err < (1e-6 if ends == ("clamped", "free") else 2.1e-6), ends


@pytest.mark.parametrize(
    "table,ends", [(CONSISTENT_CLAMPED_FREE, ("clamped", "free")), (CONSISTENT_PINNED_PINNED, ("pinned", "pinned"))]
)
def test_consistent_mass_element_reproduces_published_convergence_table(table, ends):
    for elements, ref in table.items():
        spec = BeamSpec(1.0, 1.0, 1.0, elements, left=ends[0], right=ends[1])
        sol = solve_modes(spec, len(ref))
        np.testing.assert_allclose(np.sqrt(sol.omega[: len(ref)]), ref, rtol=2e-8)


def test_consistent_mass_converges_as_h4_from_above():
    exact = np.array(LAMBDA[("clamped", "free")][:3])
    errors = []
    for elements in (4, 8, 16, 32):
        lam, _ = elastic_lambdas(BeamSpec(1.0, 1.0, 1.0, elements, left="clamped"))
        assert np.all(lam > exact)  # consistent mass: upper bounds
        errors.append(lam - exact)
    errors = np.array(errors)
    rates = np.log2(errors[:-1] / errors[1:])
    # Asymptotic O(h^4): halving h divides the error by ~16.  Mode 1 reaches
    # the 1e-9 digits of the reference by 16 elements, so its rate is taken at 4 -> 8.
    assert 3.9 < rates[0, 0] < 4.1
    assert np.all(rates[-1, 1:] > 3.9) and np.all(rates[-1, 1:] < 4.1)


def test_physical_units_scale_as_sqrt_ei_over_rhoa():
    spec = BeamSpec(1.3, 7.875, 0.405, 40, left="clamped")
    r = modal_response(spec, 3)
    expected = (np.array(LAMBDA[("clamped", "free")][:3]) / 1.3) ** 2 * math.sqrt(7.875 / 0.405)
    np.testing.assert_allclose(r.omega, expected, rtol=2e-6)


def test_modes_are_mass_normalized_and_m_orthogonal():
    sol = solve_modes(BeamSpec(1.0, 2.0, 0.5, 30, left="pinned", tip_mass=0.2), 5)
    M = sol.assembly.M
    np.testing.assert_allclose(sol.vectors.T @ M @ sol.vectors, np.eye(5), atol=1e-10)
    K = sol.assembly.K
    np.testing.assert_allclose(sol.vectors.T @ K @ sol.vectors, np.diag(sol.omega**2), atol=1e-8 * sol.omega[-1] ** 2)


def test_cantilever_shape_matches_analytic_between_nodes():
    L, rhoA = 1.0, 1.0
    sol = solve_modes(BeamSpec(L, 1.0, rhoA, 40, left="clamped"), 3)
    x = np.array([0.137, 0.5, 0.733, 1.0])  # off-node positions too
    w = sol.displacement_at(x)
    for n in range(3):
        b = LAMBDA[("clamped", "free")][n] / L
        phi = np.cosh(b * x) - np.cos(b * x) - CANTILEVER_S[n] * (np.sinh(b * x) - np.sin(b * x))
        phi = phi / math.sqrt(rhoA * L)  # unit mass normalization of the analytic shape
        sign = np.sign(w[-1, n] * phi[-1])
        np.testing.assert_allclose(sign * w[:, n], phi, rtol=2e-4, atol=2e-5)
    # |phi(L)| = 2 for the analytic normalization.
    np.testing.assert_allclose(np.abs(w[-1]), 2.0, rtol=1e-5)


def test_slope_interpolation_is_the_derivative_of_displacement():
    sol = solve_modes(BeamSpec(1.0, 1.0, 1.0, 10, left="clamped", right="spring", right_k=30.0), 3)
    x, h = 0.4567, 1e-6
    fd = (sol.displacement_at([x + h]) - sol.displacement_at([x - h])) / (2 * h)
    np.testing.assert_allclose(sol.slope_at([x]), fd, rtol=1e-6)


def test_hermite_shape_functions_interpolate_nodal_values():
    N0, dN0 = hermite_shape(0.0, 0.3)
    N1, dN1 = hermite_shape(1.0, 0.3)
    np.testing.assert_allclose(N0, [1, 0, 0, 0], atol=1e-15)
    np.testing.assert_allclose(N1, [0, 0, 1, 0], atol=1e-15)
    np.testing.assert_allclose(dN0, [0, 1, 0, 0], atol=1e-15)
    np.testing.assert_allclose(dN1, [0, 0, 0, 1], atol=1e-15)


def test_tip_mass_matches_frequency_equation():
    # Cantilever with tip mass ratio mu = M / (rhoA L):
    # 1 + cos l cosh l + mu l (cos l sinh l - sin l cosh l) = 0  (Blevins, Table 8-1)
    mu = 0.74
    f = lambda l: 1 + math.cos(l) * math.cosh(l) + mu * l * (math.cos(l) * math.sinh(l) - math.sin(l) * math.cosh(l))
    grid = np.linspace(0.5, 12, 2000)
    roots = [brentq(f, a, b) for a, b in zip(grid[:-1], grid[1:]) if f(a) * f(b) < 0][:3]
    lam, _ = elastic_lambdas(BeamSpec(1.0, 1.0, 1.0, 40, left="clamped", tip_mass=mu))
    np.testing.assert_allclose(lam, roots, rtol=1e-6)


def test_tip_mass_and_rotational_spring_root_share_frequencies():
    # Reference: a cantilever with tip mass ratio mu and a pinned root with a
    # rotational spring R = kr L / EI = 1 / mu (free tip) have the same lambda_n.
    mu = 0.5
    a, _ = elastic_lambdas(BeamSpec(1.0, 1.0, 1.0, 60, left="clamped", tip_mass=mu))
    b, _ = elastic_lambdas(BeamSpec(1.0, 1.0, 1.0, 60, left="pinned", springs=((0.0, 0.0, 1 / mu),)))
    np.testing.assert_allclose(a, b, rtol=1e-6)


def test_point_mass_at_the_tip_equals_tip_mass():
    a = modal_response(BeamSpec(1.0, 1.0, 1.0, 16, left="clamped", tip_mass=0.3), 4)
    b = modal_response(BeamSpec(1.0, 1.0, 1.0, 16, left="clamped", masses=((1.0, 0.3, 0.0),)), 4)
    np.testing.assert_allclose(a.omega, b.omega, rtol=1e-12)


def test_support_between_nodes_equals_support_on_a_node():
    # A pinned support at x = L makes a clamped-pinned beam whether it is the
    # end condition or a support constraint; off-node supports use N(x) u = 0.
    ref, _ = elastic_lambdas(BeamSpec(1.0, 1.0, 1.0, 40, left="clamped", right="pinned"))
    sup, _ = elastic_lambdas(BeamSpec(1.0, 1.0, 1.0, 40, left="clamped", supports=(1.0,)))
    np.testing.assert_allclose(sup, ref, rtol=1e-12)
    # Pinned-pinned with a support at mid-span: the first mode is the second of the full span.
    mid, _ = elastic_lambdas(BeamSpec(1.0, 1.0, 1.0, 41, left="pinned", right="pinned", supports=(0.5,)), 1)
    np.testing.assert_allclose(mid[0], 2 * math.pi, rtol=1e-5)


def test_stiff_spring_end_approaches_clamped():
    # k L^3 / EI = kr L / EI = 1e10: the spring's own flexibility moves lambda by
    # ~1e-10, so what is left is the discretization error of 40 elements (5e-7).
    lam, _ = elastic_lambdas(BeamSpec(1.0, 1.0, 1.0, 40, left="spring", left_k=1e10, left_kr=1e10))
    np.testing.assert_allclose(lam, LAMBDA[("clamped", "free")][:3], rtol=1e-6)


def test_response_is_cached_per_model_and_parameter_set():
    spec = BeamSpec(1.0, 1.0, 1.0, 12, left="clamped", sensors_x=(0.5, 1.0))
    assert modal_response(spec, 3) is modal_response(spec, 3)
    other = spec.with_changes(EI=1.1)
    assert modal_response(other, 3) is not modal_response(spec, 3)
    np.testing.assert_allclose(modal_response(other, 3).omega, modal_response(spec, 3).omega * math.sqrt(1.1))


def test_invalid_specs_are_refused():
    with pytest.raises(ModelError, match="EI"):
        BeamSpec(1.0, -1.0, 1.0, 4)
    with pytest.raises(ModelError, match="end condition"):
        BeamSpec(1.0, 1.0, 1.0, 4, left="glued")
    with pytest.raises(ModelError, match="outside the beam"):
        assemble(BeamSpec(1.0, 1.0, 1.0, 4, masses=((2.0, 1.0, 0.0),)))
