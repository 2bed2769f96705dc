"""Sampled-data output feedback and its margins, against independent computations.

References used here, none of them the code under test:
- the ZOH discretization by scipy.linalg.expm of the augmented [[A, B], [0, 0]];
- the discrete cost by scipy.linalg.solve_discrete_lyapunov and by summing the
  continuous cost of a fine simulation;
- the optimum by Nelder-Mead on that independent cost;
- the loop on a 4x finer FE mesh of the same form, discretized by expm
  (cmr_kb.loop.simulation.build_plant_form), with the fractional delay built here.
"""

import math

import numpy as np
import pytest
import scipy.linalg
import scipy.optimize

from cmr_kb.control import design_controller, design_model, energy_weight, output_feedback
from cmr_kb.control.margins import evaluation_model, loop_margins, sampled_loop
from cmr_kb.control.sampled import (
    discrete_output_feedback_cost,
    modal_zoh,
    sampled_output_feedback,
    sampled_problem,
)
from cmr_kb.loop.simulation import build_plant_form


def _expm_zoh(A, B, tau):
    n, m = B.shape
    F = np.zeros((n + m, n + m))
    F[:n, :n], F[:n, n:] = A, B
    E = scipy.linalg.expm(F * tau)
    return E[:n, :n], E[:n, n:]


def _stein_cost(pr, G):
    """J = tr(P X0) by scipy's discrete Lyapunov solver; inf where the loop is not Schur stable."""
    Ac = pr.A - pr.B @ G @ pr.C
    if np.abs(np.linalg.eigvals(Ac)).max() >= 1:
        return np.inf
    GC = G @ pr.C
    Qc = pr.Q - pr.N @ GC - GC.T @ pr.N.T + GC.T @ pr.R @ GC
    return float(np.trace(scipy.linalg.solve_discrete_lyapunov(Ac.T, Qc) @ pr.X0))


@pytest.fixture(scope="module")
def clmass(beams_kb):
    return design_model(beams_kb, "ClMass", "moment-rate", 2, damping_ratio=0.005)


@pytest.mark.parametrize("tau", [1e-3, 2e-3, 0.05])
def test_modal_zoh_matches_expm(clmass, tau):
    # The closed form per mode against expm of the whole model.  expm's error is of
    # order eps |A tau| relative to the largest entry: |A| ~ w_4^2 = 2.4e5, so 2.6e-12
    # at tau = 0.05 (the closed form's own, a few eps per entry, is far smaller); 1e-11
    # is four times that bound.
    Phi, Gamma = modal_zoh(clmass, tau)
    Phi_ref, Gamma_ref = _expm_zoh(clmass.A, clmass.B, tau)
    np.testing.assert_allclose(Phi, Phi_ref, rtol=0, atol=1e-11 * np.abs(Phi_ref).max())
    np.testing.assert_allclose(Gamma, Gamma_ref, rtol=0, atol=1e-11 * np.abs(Gamma_ref).max())


def test_sampled_cost_weight_is_the_integrated_continuous_cost(clmass):
    # [z; u]' Wd [z; u] = int_0^T z'Qz + u'Ru dt for a held u: compare with a
    # trapezoidal sum over 20,000 steps (its error is ~(T/20000)^2 relative, far below 1e-6).
    Q = energy_weight(clmass.omega)
    R = 0.3 * np.eye(2)
    T = 2e-3
    pr = sampled_problem(clmass, Q, R, T, delay=True)
    rng = np.random.default_rng(3)
    z0, u = rng.standard_normal(clmass.n_states), rng.standard_normal(2)
    ts = np.linspace(0, T, 20001)
    vals = []
    for t in ts:
        Phi, Gamma = _expm_zoh(clmass.A, clmass.B, t)
        z = Phi @ z0 + Gamma @ u
        vals.append(z @ Q @ z + u @ R @ u)
    integral = np.trapezoid(vals, ts)
    x = np.concatenate([z0, u])
    assert x @ pr.Q @ x == pytest.approx(integral, rel=1e-6)


@pytest.mark.parametrize("delay", [False, True])
@pytest.mark.parametrize("rate", [100.0, 500.0])
def test_discrete_optimum_matches_a_general_optimizer(clmass, rate, delay):
    Q = energy_weight(clmass.omega)
    fb, pr = sampled_output_feedback(clmass, Q, 0.05, 1 / rate, delay)
    assert fb.converged
    # The cost agrees with scipy's Stein solver at the optimum (to the solvers' ~1e-10).
    assert fb.J == pytest.approx(_stein_cost(pr, fb.G), rel=1e-8)
    J, grad = discrete_output_feedback_cost(pr, fb.G)
    assert J == pytest.approx(fb.J, rel=1e-12)
    # Nelder-Mead on the independent cost from G = 0 finds the same minimum: J to 1e-8
    # (its simplex tolerance), G to 1e-3 relative (J is flat to second order near it).
    res = scipy.optimize.minimize(
        lambda g: _stein_cost(pr, g.reshape(fb.G.shape)),
        np.zeros(fb.G.size),
        method="Nelder-Mead",
        options={"xatol": 1e-12, "fatol": 1e-14, "maxiter": 40000},
    )
    assert res.fun >= fb.J * (1 - 1e-9)
    assert res.fun == pytest.approx(fb.J, rel=1e-8)
    np.testing.assert_allclose(res.x.reshape(fb.G.shape), fb.G, rtol=0, atol=1e-3 * np.abs(fb.G).max())


def test_discrete_design_tends_to_the_continuous_one(clmass):
    # With the cost integrated exactly, J_d -> J and G_d -> G as T -> 0; the
    # difference is O(T) (the hold delays the input by T/2 on average).
    Q = energy_weight(clmass.omega)
    cont = output_feedback(clmass.A, clmass.B, clmass.C, Q, np.eye(2))
    gaps, cost_gaps = [], []
    for rate in (500.0, 5000.0, 50000.0):
        fb, _ = sampled_output_feedback(clmass, Q, 1.0, 1 / rate, delay=False)
        gaps.append(np.linalg.norm(fb.G - cont.G) / np.linalg.norm(cont.G))
        cost_gaps.append(abs(fb.J - cont.J) / cont.J)
    # First order in T: each tenfold rate divides the gain gap by about ten (measured 25x, 10.5x).
    assert 5 < gaps[0] / gaps[1] < 50 and 5 < gaps[1] / gaps[2] < 20
    assert gaps[2] < 1e-3 and cost_gaps[2] < 1e-3 and cost_gaps[0] > cost_gaps[1]


def _fine_loop(form, G, delay_samples, gain=1.0, a=0.0):
    """The sampled loop of a plant form (expm discretization) with a fractional delay and the
    controller's first-order output filter f[k] = a f[k-1] + (1 - a) y[k], v[k] = -G f[k], built
    independently of the design's code: state [z; f[k-1]; v[k-1]; ...; v[k-L]]."""
    ss, dt = form.ss, form.dt
    n2, m = ss.B.shape
    p = ss.C.shape[0]
    whole = int(math.floor(delay_samples + 1e-12))
    frac = delay_samples - whole
    Ad, Bd = form.Ad, form.Bd
    _, G0 = _expm_zoh(ss.A, ss.B, (1 - frac) * dt)
    G1 = Bd - G0
    L = whole + 1
    h = n2 + p  # first slot of the input history
    size = h + L * m
    # v[k] = -(Kz z[k] + Kf f[k-1])
    Kz = gain * G @ ((1 - a) * ss.C)
    Kf = gain * a * G
    M = np.zeros((size, size))
    M[:n2, :n2] = Ad
    M[n2:h, :n2] = (1 - a) * ss.C
    M[n2:h, n2:h] = a * np.eye(p)
    for lag, Gam in {whole: G0, whole + 1: G1}.items():
        if lag == 0:
            M[:n2, :n2] -= Gam @ Kz
            M[:n2, n2:h] -= Gam @ Kf
        else:
            M[:n2, h + (lag - 1) * m : h + lag * m] += Gam
    M[h : h + m, :n2] = -Kz
    M[h : h + m, n2:h] = -Kf
    for j in range(1, L):
        M[h + j * m : h + (j + 1) * m, h + (j - 1) * m : h + j * m] = np.eye(m)
    return np.abs(np.linalg.eigvals(M)).max() < 1 - 1e-10


def _margin(stable_at, lo, hi, steps=30):
    # stable at lo, unstable at hi: the crossing by bisection
    for _ in range(steps):
        mid = (lo + hi) / 2
        lo, hi = (mid, hi) if stable_at(mid) else (lo, mid)
    return lo


@pytest.mark.parametrize("rate", [100.0, 250.0, 500.0])
@pytest.mark.parametrize("delay", [False, True])
def test_gain_holds_on_a_finer_mesh_of_the_same_form(beams_kb, rate, delay):
    """The gain is stable on a 4x finer FE model of the form, sampled and delayed, and its
    margins there match the reported ones within 10 %."""
    report = design_controller(
        beams_kb, "ClMass", "disp-vel", 1, q="energy", damping_ratio=0.005, rate_hz=rate, delay=delay, simulate=False
    )
    m = report.margins
    assert m is not None and m.stable
    form = build_plant_form(
        beams_kb, "ClMass", {}, sensing="disp-vel", pairs=1, damping_ratio=0.005, dt=1 / rate, modes_below_hz=1e9
    )
    G = report.G
    d = 1.0 if delay else 0.0
    # The controller filters its outputs with its corner at 3x the first elastic mode (Eq. 1 of
    # control.rolloff, pole exp(-omega_c T)); the corner from the design model's own omega_1.
    w1 = float(report.design.omega[report.design.omega > 0][0])
    assert report.rolloff_rad_s == pytest.approx(3 * w1, rel=1e-12)
    a = math.exp(-3 * w1 / rate)
    assert _fine_loop(form, G, d, a=a)
    if not m.gain_margin_is_bound:
        k = _margin(lambda db: _fine_loop(form, G, d, 10 ** (db / 20), a), 0.0, m.gain_margin_db * 2 + 1)
        assert k == pytest.approx(m.gain_margin_db, rel=0.10)
    if not m.delay_margin_is_bound:
        tau = _margin(lambda x: _fine_loop(form, G, d + x, a=a), 0.0, m.delay_margin_samples * 2 + 0.5)
        assert tau == pytest.approx(m.delay_margin_samples, rel=0.10)


def test_auto_r_keeps_the_margins_and_reports_them(beams_kb):
    report = design_controller(
        beams_kb, "Supported", "disp-vel", 1, q="energy", damping_ratio=0.005, rate_hz=500.0, delay=True, simulate=False
    )
    choice, m = report.r_choice, report.margins
    assert choice is not None and choice.designs <= 30
    assert m.meets_goals
    assert m.gain_margin_db >= 20 * math.log10(2) and m.delay_margin_samples >= 1
    if choice.limited_by == "target":
        assert m.first_mode_damping >= 0.05 - 1e-9
    # The loop at 2.1 G or one more sample is not always unstable, but at the reported
    # margins plus a step it must be (else they were not the boundary).
    ev = evaluation_model(report.design)
    if not m.gain_margin_is_bound:
        k = 10 ** ((m.gain_margin_db + 0.2) / 20)
        assert np.abs(np.linalg.eigvals(sampled_loop(ev, report.G, 1 / 500, 1.0, k, report.rolloff_pole))).max() >= 1
    data = report.to_dict()
    assert data["gain_margin_db"] == m.gain_margin_db
    assert data["delay_margin_samples"] == m.delay_margin_samples
    assert data["sampling"] == {"rate_hz": 500.0, "delay": True, "rolloff_rad_s": report.rolloff_rad_s}


def test_moment_rate_spillover_is_found_on_the_evaluation_model(beams_kb, clmass):
    # The continuous r = 0.0025 gain of the MIMO loaded cantilever, sampled at 500 Hz with the
    # delay: the residual mode near 196 Hz goes unstable on the evaluation model, as the loop showed.
    Q = energy_weight(clmass.omega)
    G = output_feedback(clmass.A, clmass.B, clmass.C, Q, 0.0025 * np.eye(2)).G
    ev = evaluation_model(clmass)
    assert not loop_margins(ev, G, 1 / 500, 1.0).stable
    assert loop_margins(ev, G, 1 / 500, 1.0).gain_margin_db == 0.0


@pytest.mark.parametrize("delay", [False, True])
def test_filtered_optimum_matches_a_general_optimizer(clmass, delay):
    """The design behind the roll-off filter minimizes the cost of the filtered loop built here:
    x = [z; f[k-1]; (u_held)], f[k] = (1 - a) C z[k] + a f[k-1], v[k] = -G f[k]."""
    Q = energy_weight(clmass.omega)
    rate, r = 500.0, 0.05
    a = math.exp(-3 * float(clmass.omega[0]) / rate)
    fb, _ = sampled_output_feedback(clmass, Q, r, 1 / rate, delay, rolloff_pole=a)
    assert fb.converged
    plain = sampled_problem(clmass, Q, r * np.eye(2), 1 / rate, delay=False)  # Ad, Bd and the [z; u] weight
    n, m, p = clmass.n_states, 2, clmass.C.shape[0]
    Ad, Bd, C = plain.A, plain.B, clmass.C
    W = np.block([[plain.Q, plain.N], [plain.N.T, plain.R]])  # on [z; u]
    if delay:
        size = n + p + m
        A = np.zeros((size, size))
        A[:n, :n], A[:n, n + p :] = Ad, Bd
        A[n : n + p, :n], A[n : n + p, n : n + p] = (1 - a) * C, a * np.eye(p)
        B = np.zeros((size, m))
        B[n + p :] = np.eye(m)
        Cf = np.hstack([(1 - a) * C, a * np.eye(p), np.zeros((p, m))])
        Qx = np.zeros((size, size))
        idx = np.r_[0:n, n + p : size]
        Qx[np.ix_(idx, idx)] = W
        N, R = np.zeros((size, m)), np.zeros((m, m))
    else:
        size = n + p
        A = np.zeros((size, size))
        A[:n, :n] = Ad
        A[n:, :n], A[n:, n:] = (1 - a) * C, a * np.eye(p)
        B = np.vstack([Bd, np.zeros((p, m))])
        Cf = np.hstack([(1 - a) * C, a * np.eye(p)])
        Qx = np.zeros((size, size))
        Qx[:n, :n] = plain.Q
        N = np.vstack([plain.N, np.zeros((p, m))])
        R = plain.R
    X0 = np.zeros((size, size))
    X0[:n, :n] = np.eye(n)

    class Problem:
        pass

    pr = Problem()
    pr.A, pr.B, pr.C, pr.Q, pr.N, pr.R, pr.X0 = A, B, Cf, Qx, N, R, X0
    assert fb.J == pytest.approx(_stein_cost(pr, fb.G), rel=1e-8)
    res = scipy.optimize.minimize(
        lambda g: _stein_cost(pr, g.reshape(fb.G.shape)),
        np.zeros(fb.G.size),
        method="Nelder-Mead",
        options={"xatol": 1e-12, "fatol": 1e-14, "maxiter": 40000},
    )
    if delay:
        # Not below the iteration's J beyond the two Stein solvers' agreement (1e-8, above).
        assert res.fun >= fb.J * (1 - 1e-8)
        assert res.fun == pytest.approx(fb.J, rel=1e-8)
    else:
        # Output feedback is not convex: without the delay the filtered cost has two minima
        # here, and Nelder-Mead from G = 0 finds the lower one (J 18003 against the iteration's
        # 21749, measured).  Both are stationary: the iteration started at Nelder-Mead's point
        # stays there.
        assert res.fun <= fb.J
        there, _ = sampled_output_feedback(clmass, Q, r, 1 / rate, delay, G0=res.x.reshape(fb.G.shape), rolloff_pole=a)
        assert there.J == pytest.approx(res.fun, rel=1e-8)
        np.testing.assert_allclose(there.G, res.x.reshape(fb.G.shape), rtol=0, atol=1e-3 * np.abs(there.G).max())


def test_rolloff_lets_the_moment_rate_design_reach_the_target_within_the_margins(beams_kb):
    # Without the filter, spillover through the hold and the delay into the residual modes
    # (moment-rate sensing weighs mode n by its curvature) limits the first mode to about
    # 0.009 at the 6 dB margin (measured); with the corner at 3 omega_1 the target is met.
    kw = dict(
        sensing="moment-rate", pairs=2, q="inverse-eig", damping_ratio=0.005, rate_hz=500.0, delay=True, simulate=False
    )
    bare = design_controller(beams_kb, "ClFree", rolloff=None, **kw)
    filtered = design_controller(beams_kb, "ClFree", **kw)
    assert bare.r_choice.limited_by == "margins" and bare.margins.first_mode_damping < 0.02
    assert filtered.r_choice.limited_by == "target" and filtered.margins.meets_goals
    assert filtered.margins.first_mode_damping >= 0.05


def test_a_filter_that_costs_first_mode_damping_is_dropped_and_said_so(beams_kb):
    # Energy Q with moment-rate sensing spends the gain on the higher modes; behind the filter's
    # lag the first mode then reaches less than without it (measured 0.0043 against 0.0052).
    report = design_controller(
        beams_kb, "ClMass", "moment-rate", 2, q="energy", damping_ratio=0.005, rate_hz=500.0, delay=True, simulate=False
    )
    bare = design_controller(
        beams_kb,
        "ClMass",
        "moment-rate",
        2,
        q="energy",
        damping_ratio=0.005,
        rate_hz=500.0,
        delay=True,
        simulate=False,
        rolloff=None,
    )
    assert report.rolloff_rad_s is None and report.rolloff_pole == 0.0
    dropped = report.settings["rolloff_dropped"]
    assert dropped["factor"] == 3.0
    assert dropped["first_mode_damping"] < report.margins.first_mode_damping
    np.testing.assert_array_equal(report.G, bare.G)
