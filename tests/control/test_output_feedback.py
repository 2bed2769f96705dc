"""Moerder-Calise output feedback against independent oracles."""

import numpy as np
import pytest
import scipy.linalg
import scipy.optimize

from cmr_kb.control import (
    check_design_assumptions,
    find_stabilizing_gain,
    output_feedback,
    output_feedback_cost,
    spectral_abscissa,
)
from cmr_kb.errors import DesignError, NotStabilizableError


def chain():
    """3-DOF spring-mass chain, collocated displacement and velocity sensing at the free end."""
    K = np.array([[2.0, -1.0, 0.0], [-1.0, 2.0, -1.0], [0.0, -1.0, 1.0]])
    A = np.block([[np.zeros((3, 3)), np.eye(3)], [-K, -0.01 * K]])
    B = np.vstack([np.zeros((3, 1)), [[0.0], [0.0], [1.0]]])
    C = np.array([[0, 0, 1, 0, 0, 0], [0, 0, 0, 0, 0, 1.0]])
    return A, B, C


def test_levine_athans_example():
    # J(g) = 3g/2 + 1/g: g* = sqrt(2/3), J* = sqrt(6).
    A = np.array([[0.0, 1.0], [-1.0, 0.0]])
    B = np.array([[0.0], [1.0]])
    C = np.array([[0.0, 1.0]])
    result = output_feedback(A, B, C, np.diag([1.0, 0.0]), np.eye(1), np.eye(2))
    assert result.converged
    assert result.G[0, 0] == pytest.approx(np.sqrt(2 / 3), rel=1e-9)
    assert result.J == pytest.approx(np.sqrt(6), rel=1e-12)
    for g in (0.3, 1.0, 2.0):
        assert output_feedback_cost(A, B, C, np.diag([1.0, 0.0]), np.eye(1), np.eye(2), np.array([[g]]))[
            0
        ] == pytest.approx(1.5 * g + 1 / g, rel=1e-10)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_full_state_output_feedback_is_lqr(seed):
    rng = np.random.default_rng(seed)
    n, m = 6, 2
    A = rng.standard_normal((n, n))
    B = rng.standard_normal((n, m))
    Q, R = np.diag(rng.uniform(0.5, 2, n)), np.diag(rng.uniform(0.5, 2, m))
    P = scipy.linalg.solve_continuous_are(A, B, Q, R)
    K = np.linalg.solve(R, B.T @ P)
    result = output_feedback(A, B, np.eye(n), Q, R, np.eye(n))
    assert result.converged
    np.testing.assert_allclose(result.G, K, rtol=1e-8, atol=1e-10)
    assert result.J == pytest.approx(np.trace(P), rel=1e-9)


def test_gradient_matches_finite_differences():
    A, B, C = chain()
    G = np.array([[0.4, 0.7]])
    J, grad = output_feedback_cost(A, B, C, np.eye(6), np.eye(1), np.eye(6), G)
    h = 1e-6
    for j in range(2):
        E = np.zeros_like(G)
        E[0, j] = h
        up = output_feedback_cost(A, B, C, np.eye(6), np.eye(1), np.eye(6), G + E)[0]
        down = output_feedback_cost(A, B, C, np.eye(6), np.eye(1), np.eye(6), G - E)[0]
        assert grad[0, j] == pytest.approx((up - down) / (2 * h), rel=1e-6)


def test_moerder_calise_agrees_with_bfgs_and_plain_iteration_diverges():
    A, B, C = chain()
    Q, R, X0 = np.eye(6), np.eye(1), np.eye(6)
    mc = output_feedback(A, B, C, Q, R, X0)
    assert mc.converged and mc.residual < 1e-10
    assert np.linalg.norm(output_feedback_cost(A, B, C, Q, R, X0, mc.G)[1]) < 1e-7

    def f(g):
        J, grad = output_feedback_cost(A, B, C, Q, R, X0, g.reshape(1, 2))
        return J, grad.ravel()

    bfgs = scipy.optimize.minimize(f, np.zeros(2), jac=True, method="BFGS", options={"gtol": 1e-11})
    np.testing.assert_allclose(mc.G.ravel(), bfgs.x, rtol=1e-6)
    assert mc.J == pytest.approx(bfgs.fun, rel=1e-12)

    # The plain iteration G <- G_bar (alpha = 1 always) leaves the stable set.
    G = np.zeros((1, 2))
    diverged = False
    for _ in range(50):
        Ac = A - B @ G @ C
        if spectral_abscissa(Ac) >= 0:
            diverged = True
            break
        P = scipy.linalg.solve_continuous_lyapunov(Ac.T, -(Q + C.T @ G.T @ R @ G @ C))
        S = scipy.linalg.solve_continuous_lyapunov(Ac, -X0)
        G = np.linalg.solve(R, B.T @ P @ S @ C.T) @ np.linalg.inv(C @ S @ C.T)
    assert diverged


def test_undamped_structure_needs_a_searched_start():
    A, B, C = chain()
    A = A.copy()
    A[3:, 3:] = 0.0  # no damping: G = 0 does not stabilize
    result = output_feedback(A, B, C, np.eye(6), np.eye(1))
    assert result.start == "search" and result.converged
    assert spectral_abscissa(A - B @ result.G @ C) < 0


def test_warm_start_from_a_stabilizing_gain():
    A, B, C = chain()
    cold = output_feedback(A, B, C, np.eye(6), np.eye(1))
    warm = output_feedback(A, B, C, np.eye(6), np.eye(1), G0=cold.G * 1.01)
    assert warm.start == "given" and warm.iterations < cold.iterations
    np.testing.assert_allclose(warm.G, cold.G, rtol=1e-7)


@pytest.mark.parametrize(
    "change,match",
    [
        (lambda A, B, C, Q, R, X0: (A, B, C, Q, -R, X0), "R must be symmetric positive definite"),
        (lambda A, B, C, Q, R, X0: (A, B, C, Q, R, 0 * X0), "X0"),
        (lambda A, B, C, Q, R, X0: (A, B, np.vstack([C, C[:1]]), Q, R, X0), "full row rank"),
        (lambda A, B, C, Q, R, X0: (A, B, C, -Q, R, X0), "positive semidefinite"),
    ],
)
def test_assumptions_are_checked_with_clear_messages(change, match):
    A, B, C = chain()
    args = change(A, B, C, np.eye(6), np.eye(1), np.eye(6))
    with pytest.raises(DesignError, match=match):
        output_feedback(*args)


def test_non_detectable_q_is_refused():
    # An undamped oscillator whose position and velocity Q ignores: (A, Q^1/2) not detectable.
    A = np.array([[0.0, 1.0, 0, 0], [-1.0, 0.0, 0, 0], [0, 0, 0, 1.0], [0, 0, -4.0, -0.1]])
    B = np.array([[0.0], [1.0], [0.0], [1.0]])
    C = np.array([[0.0, 1.0, 0.0, 1.0]])
    Q = np.diag([0.0, 0.0, 1.0, 1.0])
    with pytest.raises(DesignError, match="not detectable: the mode at s = .*j is not weighted by Q"):
        check_design_assumptions(A, B, C, Q, np.eye(1), np.eye(4))


def test_non_stabilizable_start_is_refused():
    A, B, C = chain()
    with pytest.raises(NotStabilizableError, match="initial gain does not stabilize"):
        output_feedback(A, B, C, np.eye(6), np.eye(1), G0=np.array([[-5.0, -5.0]]))
    # A mode no actuator reaches and no damping holds cannot be stabilized by any gain.
    A2 = np.zeros((4, 4))
    A2[0, 1] = A2[2, 3] = 1.0
    A2[1, 0], A2[3, 2] = -1.0, -4.0
    B2 = np.array([[0.0], [1.0], [0.0], [0.0]])
    C2 = np.array([[0.0, 1.0, 0.0, 0.0]])
    with pytest.raises(NotStabilizableError, match="no stabilizing output-feedback gain found"):
        find_stabilizing_gain(A2, B2, C2)
    with pytest.raises(NotStabilizableError, match=r"mode at s = 0\+2j is not reachable from the actuators"):
        output_feedback(A2, B2, C2, np.eye(4), np.eye(1))


def _kron_lyapunov(M, W):
    """X with M'X + XM + W = 0, by the Kronecker (vec) form: independent of scipy's Bartels-Stewart."""
    n = M.shape[0]
    L = np.kron(np.eye(n), M.T) + np.kron(M.T, np.eye(n))
    return np.linalg.solve(L, -W.reshape(-1, order="F")).reshape((n, n), order="F")


def test_slow_scalar_case_is_polished_to_the_independent_optimum():
    """A 3-DOF chain, force and velocity sensor collocated on the first mass, energy weight: plain
    Moerder-Calise crawled for 2000 steps and reported converged = False.  The reference optimum is
    the root of dJ/dg found by brentq, with dJ/dg from the *forward* sensitivity of the Lyapunov
    equation (dP solves Ac'dP + dP Ac + dQc - dAc'P - P dAc = 0), not the adjoint formula the code uses."""
    K = np.array([[2.0, -1.0, 0.0], [-1.0, 2.0, -1.0], [0.0, -1.0, 1.0]])
    A = np.block([[np.zeros((3, 3)), np.eye(3)], [-K, -0.1 * K]])
    B = np.zeros((6, 1))
    B[3, 0] = 1.0
    C = np.zeros((1, 6))
    C[0, 3] = 1.0
    Q = 0.5 * scipy.linalg.block_diag(K, np.eye(3))
    r = 0.1

    def dJ(g):
        Ac = A - g * B @ C
        P = _kron_lyapunov(Ac, Q + r * g**2 * C.T @ C)
        dAc = -B @ C
        dP = _kron_lyapunov(Ac, 2 * r * g * C.T @ C + dAc.T @ P + P @ dAc)
        return np.trace(dP)

    g_star = scipy.optimize.brentq(dJ, 1.0, 2.5, xtol=1e-15, rtol=1e-15)
    result = output_feedback(A, B, C, Q, r * np.eye(1))
    assert result.converged
    assert result.polish_steps >= 1 and result.gain_error < 1e-10
    assert result.G[0, 0] == pytest.approx(g_star, rel=1e-11)
    assert result.iterations < 200  # Newton takes over from the slow linear rate


@pytest.mark.filterwarnings("ignore:invalid value encountered")
def test_stalled_mimo_case_converges_to_the_optimum_from_many_starts():
    """The shipped spring-supported beam with tip mass, two force actuators with collocated displacement
    and velocity sensors (2 x 4 gain): Moerder-Calise stalled at gain residual 4e-7.  Reference: scipy
    BFGS (3-point finite-difference gradient) on the cost (Kronecker Lyapunov solves here, not the
    code's) from 4 starts around the result, best of them."""
    from cmr_kb.control import design_model, energy_weight
    from cmr_kb.kb import default_knowledge_path, load_knowledge

    kb = load_knowledge(default_knowledge_path())
    ss = design_model(kb, "SprgMass", "disp-vel", 2)
    A, B, C, Q = ss.A, ss.B, ss.C, energy_weight(ss.omega)
    result = output_feedback(A, B, C, Q, np.eye(2))
    assert result.converged and result.gain_error < 1e-9
    m, p = result.G.shape

    def cost(g):
        G = g.reshape(m, p)
        Ac = A - B @ G @ C
        if np.max(np.linalg.eigvals(Ac).real) >= 0:
            return np.inf
        return np.trace(_kron_lyapunov(Ac, Q + C.T @ G.T @ G @ C))

    rng = np.random.default_rng(4)
    best = None
    for _ in range(4):
        g0 = result.G.ravel() * (1 + 0.05 * rng.standard_normal(m * p))
        res = scipy.optimize.minimize(cost, g0, method="BFGS", jac="3-point", options={"gtol": 1e-9})
        if best is None or res.fun < best.fun:
            best = res
    assert result.J <= best.fun * (1 + 1e-12)
    np.testing.assert_allclose(result.G.ravel(), best.x, rtol=0, atol=2e-5 * np.abs(best.x).max())
