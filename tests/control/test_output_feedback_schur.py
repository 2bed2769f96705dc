"""One Schur form per evaluation (issue 12): the same J, gradient and gains as before.

The reference evaluation is the textbook one with scipy's solvers: the
eigenvalues of A - BGC by numpy, and the two Lyapunov equations by
scipy.linalg.solve_continuous_lyapunov, each with its own Schur form.  The
reference gains are the outputs of cmr_kb before the change (commit f762cea,
recorded with one BLAS thread), which the new evaluation must reproduce within
1e-9 relative.
"""

import numpy as np
import pytest
import scipy.linalg

from cmr_kb.control import (
    balance_problem,
    design_controller,
    energy_weight,
    instrumentation,
    modal_state_space,
    output_feedback,
    output_feedback_cost,
)
from cmr_kb.structures import solve_modes, spec_for_frame


def beam_problem(kb, modes):
    """The MIMO ClMass problem of benchmarks/design.py: moment-rate pairs, zeta = 0.005, Q = energy, X0 = I,
    balanced as output_feedback balances it."""
    # The same construction as benchmarks/design.py's problem(), kept here because the suite
    # does not import benchmark scripts (they are not installed; CI runs them as scripts).
    overrides = {"damping_ratio": 0.005}
    if modes > 20:
        overrides["elements"] = modes
    spec = spec_for_frame(kb, "ClMass", overrides)
    sol = solve_modes(spec, modes)
    acts, sens = instrumentation("moment-rate", spec.actuators_x)
    ss = modal_state_space(sol, acts, sens)
    A, B, C, Q, X0 = balance_problem(ss.A, ss.B, ss.C, energy_weight(ss.omega), np.eye(ss.n_states))
    return A, B, C, Q, np.eye(len(acts)), X0


def reference_cost(A, B, C, Q, R, X0, G):
    Ac = A - B @ G @ C
    if np.linalg.eigvals(Ac).real.max() >= 0:
        return float("inf"), None
    P = scipy.linalg.solve_continuous_lyapunov(Ac.T, -(Q + C.T @ G.T @ R @ G @ C))
    S = scipy.linalg.solve_continuous_lyapunov(Ac, -X0)
    P, S = (P + P.T) / 2, (S + S.T) / 2
    grad = 2 * (R @ G @ C @ S @ C.T - B.T @ P @ S @ C.T)
    return float(np.trace(P @ X0)), grad


@pytest.mark.parametrize("modes", [10, 40])
def test_cost_and_gradient_match_scipys_lyapunov_solver(beams_kb, modes):
    A, B, C, Q, R, X0 = beam_problem(beams_kb, modes)
    rng = np.random.default_rng(modes)
    for scale in (0.0, 1e-4, 1e-3):
        G = scale * (np.eye(2) + 0.3 * rng.standard_normal((2, 2)))
        J, grad = output_feedback_cost(A, B, C, Q, R, X0, G)
        J_ref, grad_ref = reference_cost(A, B, C, Q, R, X0, G)
        assert J == pytest.approx(J_ref, rel=1e-10)
        np.testing.assert_allclose(grad, grad_ref, rtol=1e-7, atol=1e-9 * np.abs(grad_ref).max())


def test_an_unstable_closed_loop_costs_infinity():
    # A stable 2-state system; a gain of the wrong sign moves a pole to +0.5.
    A = np.array([[0.0, 1.0], [-1.0, -0.5]])
    B = np.array([[0.0], [1.0]])
    C = np.array([[0.0, 1.0]])
    G = np.array([[-1.0]])  # A - BGC = [[0, 1], [-1, 0.5]]: poles 0.25 +- 0.97j
    J, grad = output_feedback_cost(A, B, C, np.eye(2), np.eye(1), np.eye(2), G)
    assert J == float("inf") and not grad.any()
    J, _ = output_feedback_cost(A, B, C, np.eye(2), np.eye(1), np.eye(2), np.array([[0.2]]))
    J_ref, _ = reference_cost(A, B, C, np.eye(2), np.eye(1), np.eye(2), np.array([[0.2]]))
    assert np.isfinite(J) and J == pytest.approx(J_ref, rel=1e-12)


# Gains before the change (one Schur form per Lyapunov solve and an eigvals call per evaluation).
BEFORE = {
    10: [[0.011033281434721888, 0.0002659098708947336], [0.0003230314338487949, 0.011515614009056756]],
    20: [[0.004037254726705844, 0.0002111268777645684], [3.3356732379197134e-05, 0.0036256276509249313]],
    40: [[0.0012157575032421828, 9.230433094702909e-05], [4.7434637027781816e-05, 0.0010846379978319799]],
    80: [[0.00030754854517427426, 7.5948416243099394e-06], [8.376398106505788e-06, 0.0003012395251913547]],
}
DESIGNS_BEFORE = {
    "ClMass": [[0.11034083546601405, 0.019254763938566205], [0.012237134607539621, 0.07471022026074609]],
    "ClSupp": [[0.029253537836471895, 0.000752784341950039], [0.00377519704126191, 0.03622768093798083]],
    "ClFree": [[0.08832103346277426, 0.012341541792077183], [0.03763757853865011, 0.06760846913643571]],
}


# At 160 states the gain before the change was itself reproducible to 1.2e-7 only: the
# same code in the same process gave 0 or 1.2e-7 relative difference depending on whether
# scipy.optimize had been imported before the problem was built (round-off of the BLAS
# kernels, amplified where J is flat).  Old and new evaluations in one process state
# agree to 4.7e-13 there; the test allows the old code's own spread.  The references were
# made at numpy 2.4 / scipy 1.17; at the floors (numpy 2.0, scipy 1.13, the CI's lowest run)
# the 80-state gain came out 6.5e-7 from them (another LAPACK build), so 80 states allow the
# spread measured across the supported versions, as 160 states allow the spread within one.
RTOL = {10: 1e-9, 20: 1e-9, 40: 1e-6, 80: 3e-7}


@pytest.mark.parametrize("modes", [10, 20, 40, 80])
def test_gains_unchanged_on_20_to_160_states(beams_kb, modes):
    A, B, C, Q, R, X0 = beam_problem(beams_kb, modes)
    result = output_feedback(A, B, C, Q, R, X0, tol=1e-10)
    assert result.converged
    np.testing.assert_allclose(result.G, BEFORE[modes], rtol=RTOL[modes], atol=0)


@pytest.mark.parametrize("frame", sorted(DESIGNS_BEFORE))
def test_designs_unchanged(beams_kb, frame):
    report = design_controller(beams_kb, frame, simulate=False)
    np.testing.assert_allclose(np.atleast_2d(report.G), DESIGNS_BEFORE[frame], rtol=1e-9, atol=0)
