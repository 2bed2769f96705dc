"""Modal state-space forms against the physical finite-element model."""

import numpy as np
import pytest

from cmr_kb.control import (
    Displacement,
    MomentPair,
    MomentRate,
    PointForce,
    Velocity,
    energy_weight,
    instrumentation,
    inverse_eigenvalue_weight,
    modal_state_space,
)
from cmr_kb.errors import DesignError
from cmr_kb.structures import BeamSpec, hermite_shape, locate, solve_modes


def all_modes(spec):
    return solve_modes(spec, 2 * (spec.elements + 1))


def physical_frf(spec, sol, omega, force_x, sensor_x, zeta):
    """Displacement at sensor_x per unit force at force_x from (K - w^2 M + j w C) u = f, physical DOFs.

    Modal damping in physical coordinates: C = M Phi diag(2 zeta w) Phi' M (all modes, mass-normalized).
    """
    asm = sol.assembly
    T = asm.T
    K, M = asm.K_free, asm.M_free
    Phi = np.linalg.lstsq(T, sol.vectors, rcond=None)[0]  # free coordinates
    Cd = M @ Phi @ np.diag(2 * zeta * sol.omega) @ Phi.T @ M

    def row(x):
        e, xi = locate(x, spec.length, spec.elements)
        N, _ = hermite_shape(xi, spec.length / spec.elements)
        r = np.zeros(asm.K.shape[0])
        r[2 * e : 2 * e + 4] = N
        return r @ T

    f, c = row(force_x), row(sensor_x)
    u = np.linalg.solve(K - omega**2 * M + 1j * omega * Cd, f)
    return c @ u


def test_modal_form_with_all_modes_equals_the_physical_model():
    spec = BeamSpec(1.0, 7.875, 0.405, 12, left="clamped", tip_mass=0.1, damping_ratio=0.02)
    sol = all_modes(spec)
    ss = modal_state_space(sol, [PointForce(0.9)], [Displacement(0.55)])
    for w in (3.0, 40.0, 333.0):
        H = (ss.C @ np.linalg.solve(1j * w * np.eye(ss.n_states) - ss.A, ss.B))[0, 0]
        assert H == pytest.approx(physical_frf(spec, sol, w, 0.9, 0.55, 0.02), rel=1e-8)


def test_eigenvalues_of_a_are_the_damped_modes():
    spec = BeamSpec(1.0, 1.0, 1.0, 20, left="clamped", damping_ratio=0.05)
    sol = solve_modes(spec, 4)
    ss = modal_state_space(sol, [PointForce(1.0)], [Velocity(1.0)])
    eig = np.sort_complex(np.linalg.eigvals(ss.A))
    w = sol.omega
    expected = np.sort_complex(
        np.concatenate([-0.05 * w + 1j * w * np.sqrt(1 - 0.05**2), -0.05 * w - 1j * w * np.sqrt(1 - 0.05**2)])
    )
    np.testing.assert_allclose(eig, expected, rtol=1e-12)


def test_moment_pair_and_moment_rate_sensor_are_collocated_and_exact_in_statics():
    # A moment pair over [0, L] on a cantilever bends it at constant curvature M / EI,
    # so the slope difference over the patch is M L / EI; Hermite elements hold that exactly.
    EI, L = 7.875, 1.0
    spec = BeamSpec(L, EI, 0.405, 10, left="clamped")
    sol = all_modes(spec)
    ss = modal_state_space(sol, [MomentPair(0.0, L)], [MomentRate(0.0, L)])
    n = ss.n_modes
    np.testing.assert_allclose(ss.C[:, n:], ss.B[n:, :].T, rtol=1e-12)  # collocated: C_v = B'
    static = np.sum(ss.B[n:, 0] ** 2 / sol.omega**2)  # slope difference per unit moment
    assert static == pytest.approx(L / EI, rel=1e-10)


def test_instrumentation_schemes():
    acts, sens = instrumentation("disp-vel", [0.9, 0.45])
    assert acts == [PointForce(0.45), PointForce(0.9)]
    assert sens == [Displacement(0.45), Velocity(0.45), Displacement(0.9), Velocity(0.9)]
    acts, sens = instrumentation("moment-rate", [0.45, 0.9], pairs=2)
    assert acts == [MomentPair(0.0, 0.45), MomentPair(0.45, 0.9)]
    assert sens == [MomentRate(0.0, 0.45), MomentRate(0.45, 0.9)]
    assert instrumentation("moment-rate", [0.45, 0.9], pairs=1)[0] == [MomentPair(0.0, 0.45)]
    with pytest.raises(DesignError, match="--pairs must be between 1 and 2"):
        instrumentation("disp-vel", [0.45, 0.9], pairs=3)
    with pytest.raises(DesignError, match="unknown sensing scheme"):
        instrumentation("strain", [0.45])


def test_energy_weight_is_the_physical_energy():
    spec = BeamSpec(1.0, 7.875, 0.405, 10, left="clamped", tip_mass=0.1)
    sol = solve_modes(spec, 5)
    Q = energy_weight(sol.omega)
    rng = np.random.default_rng(0)
    eta, eta_dot = rng.standard_normal(5), rng.standard_normal(5)
    u, u_dot = sol.vectors @ eta, sol.vectors @ eta_dot
    energy = 0.5 * u_dot @ sol.assembly.M @ u_dot + 0.5 * u @ sol.assembly.K @ u
    z = np.concatenate([eta, eta_dot])
    assert z @ Q @ z == pytest.approx(energy, rel=1e-10)


def test_inverse_eigenvalue_weight():
    w = np.array([0.0, 2.0, 4.0])
    q = np.diag(inverse_eigenvalue_weight(w))
    np.testing.assert_allclose(q, [1.0, 1.0, 1 / 16, 1.0, 1.0, 1 / 16])
