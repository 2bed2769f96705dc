"""One Schur form per evaluation: the same J, gradient and gains as the textbook evaluation.

The reference evaluation is the textbook one with scipy's solvers: the
eigenvalues of A - BGC by numpy, and the two Lyapunov equations by
scipy.linalg.solve_continuous_lyapunov, each with its own Schur form.  The
reference gain is where that evaluation's gradient vanishes (Newton's method on
it), and the designed gain must lie within the distance the design's stopping
rule and the problem's curvature allow.  The gains recorded from an earlier
implementation are compared as recorded only under ``--golden``.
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
    state_weight,
)
from cmr_kb.structures import solve_modes, spec_for_frame


def beam_problem(kb, modes, perturb=None):
    """The MIMO ClMass problem of benchmarks/design.py: moment-rate pairs, zeta = 0.005, Q = energy, X0 = I,
    balanced as output_feedback balances it."""
    # The same construction as benchmarks/design.py's problem(), kept here because the suite
    # does not import benchmark scripts (they are not installed; CI runs them as scripts).
    overrides = {"damping_ratio": 0.005}
    if modes > 20:
        overrides["elements"] = modes
    if perturb:
        slots = kb.slot_values("ClMass")
        overrides |= {"EI": perturb(float(slots["EI"])), "rhoA": perturb(float(slots["rhoA"]))}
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
def test_cost_and_gradient_match_scipys_lyapunov_solver(beams_kb, modes, perturb):
    A, B, C, Q, R, X0 = beam_problem(beams_kb, modes, perturb)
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


# Gains of an earlier implementation (one Schur form per Lyapunov solve and an eigvals call per
# evaluation), by number of modes; the start of the reference's Newton iteration.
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

#: output_feedback's default stopping tolerance, which the designs below use.
TOL = 1e-10
EPS = np.finfo(float).eps


def reference_hessian(A, B, C, Q, R, X0, G):
    """d2J/dG2 (G flattened row by row) by central differences of the textbook gradient;
    the step eps^(1/3) |G| balances truncation against round-off."""
    g = G.ravel()
    h = EPS ** (1 / 3) * np.linalg.norm(g)
    H = np.empty((g.size, g.size))
    for j in range(g.size):
        e = np.zeros(g.size)
        e[j] = h
        up = reference_cost(A, B, C, Q, R, X0, (g + e).reshape(G.shape))[1]
        down = reference_cost(A, B, C, Q, R, X0, (g - e).reshape(G.shape))[1]
        H[:, j] = (up - down).ravel() / (2 * h)
    return (H + H.T) / 2


def reference_optimum(A, B, C, Q, R, X0, G0):
    """The gain where the textbook gradient vanishes, by Newton's method from G0, and the
    Hessian of J at G0, which serves every step (G0 is within 1e-9 of the optimum)."""
    G = np.array(G0, dtype=float)
    H = reference_hessian(A, B, C, Q, R, X0, G)
    last = np.inf
    for _ in range(6):
        step = -np.linalg.solve(H, reference_cost(A, B, C, Q, R, X0, G)[1].ravel()).reshape(G.shape)
        if np.linalg.norm(step) >= last / 2:
            break  # at the gradient's round-off floor
        G, last = G + step, np.linalg.norm(step)
    return G, H


def gain_bound(A, B, C, Q, R, X0, G, H):
    """How far from the optimum G* a gain may lie that output_feedback accepts with TOL.

    It stops when |G_bar - G|_F <= TOL (1 + |G|_F), and G_bar - G = -R^-1 grad (C S C')^-1 / 2,
    so the gradient left is at most 2 |R|_2 |C S C'|_2 TOL (1 + |G|_F); near the optimum
    grad = H (G - G*), so |G - G*|_F <= |grad|_F / lambda_min(H).  (2 |R|_2 |C S C'|_2 /
    lambda_min(H) is close to cond(H), 1.8 to 20 for these problems: the Moerder-Calise step
    is the gradient scaled by R and C S C'.)  The Newton polish stops instead when its step,
    |G - G*| to first order, is below TOL (1 + |G|_F).  A factor 2 covers the second-order
    terms.  Added: the round-off of the reference itself, its gradient's error
    eps kappa_L |2 R G C S C'|_2 over lambda_min(H), where kappa_L = |Ac|_2 / min |lambda_i +
    lambda_j| is the condition number of the Lyapunov operator of the (nearly normal) closed
    loop Ac.  That is 2e-14..1e-12 here, against 4e-10..4e-9 for the stopping rule: the gains
    are limited by the design's tolerance, not by round-off, and the bound does not depend on
    the machine's BLAS (gains of two builds differ by about 1e-13).
    """
    Ac = A - B @ G @ C
    S = scipy.linalg.solve_continuous_lyapunov(Ac, -X0)
    CSC = C @ S @ C.T
    lam_min = float(np.linalg.eigvalsh(H)[0])
    assert lam_min > 0, "the reference is not a strict minimum"
    size = 1 + np.linalg.norm(G)
    stopping = 2 * TOL * size * max(2 * np.linalg.norm(R, 2) * np.linalg.norm(CSC, 2) / lam_min, 1.0)
    poles = np.linalg.eigvals(Ac)
    kappa_lyapunov = np.linalg.norm(Ac, 2) / np.abs(poles[:, None] + poles[None, :]).min()
    roundoff = EPS * kappa_lyapunov * 2 * np.linalg.norm(R @ G @ CSC, 2) / lam_min
    return stopping + roundoff


def assert_optimal(A, B, C, Q, R, X0, G, start):
    G_ref, H = reference_optimum(A, B, C, Q, R, X0, start)
    bound = gain_bound(A, B, C, Q, R, X0, G_ref, H)
    # The bound must say something: well below the gain itself.
    assert bound < 1e-5 * np.linalg.norm(G_ref)
    assert np.linalg.norm(G - G_ref) <= bound, (
        f"|G - G*|_F = {np.linalg.norm(G - G_ref):.3g} > {bound:.3g} (|G*|_F = {np.linalg.norm(G_ref):.3g})"
    )


# Two states per mode: 20 to 160 states.
@pytest.mark.parametrize("states", [20, 40, 80, 160])
def test_gains_are_optimal_on_20_to_160_states(beams_kb, states, perturb):
    A, B, C, Q, R, X0 = beam_problem(beams_kb, states // 2, perturb)
    assert A.shape == (states, states)
    result = output_feedback(A, B, C, Q, R, X0, tol=TOL)
    assert result.converged
    assert_optimal(A, B, C, Q, R, X0, result.G, BEFORE[states // 2])


@pytest.mark.parametrize("frame", sorted(DESIGNS_BEFORE))
def test_designs_are_optimal(beams_kb, frame, perturb):
    slots = beams_kb.slot_values(frame)
    parameters = {"EI": perturb(float(slots["EI"])), "rhoA": perturb(float(slots["rhoA"]))} if perturb else None
    report = design_controller(beams_kb, frame, parameters=parameters, simulate=False)
    assert report.feedback.converged
    design = report.design
    Q = state_weight(report.settings["q"], design.omega)
    R = report.settings["r"] * np.eye(design.B.shape[1])
    # The problem as output_feedback solves it: balancing changes neither G nor J, only round-off.
    A, B, C, Q, X0 = balance_problem(design.A, design.B, design.C, Q, np.eye(design.n_states))
    assert_optimal(A, B, C, Q, R, X0, np.atleast_2d(report.G), DESIGNS_BEFORE[frame])


# The recorded gains themselves, entry by entry, to the spread the recording machine showed:
# 1e-9 up to 40 states; at 80 and 160 states 1e-6 and 3e-7, where the same code gave gains
# 1.2e-7 apart depending on whether scipy.optimize had been imported before the problem was
# built.  Another BLAS build moves small entries further (3e-9 at 40 states): only --golden runs these.
GOLDEN_RTOL = {10: 1e-9, 20: 1e-9, 40: 1e-6, 80: 3e-7}


@pytest.mark.golden
@pytest.mark.parametrize("modes", sorted(BEFORE))
def test_gains_as_recorded(beams_kb, modes):
    A, B, C, Q, R, X0 = beam_problem(beams_kb, modes)
    result = output_feedback(A, B, C, Q, R, X0, tol=TOL)
    np.testing.assert_allclose(result.G, BEFORE[modes], rtol=GOLDEN_RTOL[modes], atol=0)


@pytest.mark.golden
@pytest.mark.parametrize("frame", sorted(DESIGNS_BEFORE))
def test_designs_as_recorded(beams_kb, frame):
    report = design_controller(beams_kb, frame, simulate=False)
    np.testing.assert_allclose(np.atleast_2d(report.G), DESIGNS_BEFORE[frame], rtol=1e-9, atol=0)
