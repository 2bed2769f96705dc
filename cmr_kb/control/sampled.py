"""Sampled-data optimal output feedback: the design a digital controller can run.

A controller samples y every T and holds its command (zero-order hold); with a
one-sample computation delay it applies at step k the command computed from
y[k-1].  The design model z' = A z + B u is discretized exactly,

    z[k+1] = Ad z[k] + Bd u[k],    Ad = e^(A T),  Bd = int_0^T e^(A s) ds B,

and the continuous cost of Eq. (16), integrated over each sample with the held
input (Van Loan's method),

    int_kT^(k+1)T (z'Qz + u'Ru) dt = [z; u]' Wd [z; u],
    Wd = int_0^T e^(F' t) diag(Q, R) e^(F t) dt,   F = [[A, B], [0, 0]],

so the discrete design minimizes the same quadratic cost as the continuous
one, and tends to it as T -> 0.

Without the delay, u[k] = -G C z[k] and the cost per step has the cross term
2 z'Wzu u.  With the delay the held input is state, x = [z; u_held],

    x[k+1] = [[Ad, Bd], [0, 0]] x[k] + [0; I] v[k],   v[k] = -G [C, 0] x[k],

and all of the cost is a state weight (Wd itself); the initial held input is
zero, so X0 = diag(I, 0).

The discrete Moerder-Calise conditions: for x+ = A x + B v, v = -G C x and a
cost per step x'Qx + 2 x'N v + v'R v, with A_c = A - B G C and
Q_c = Q - N G C - C'G'N' + C'G'RGC,

    P = A_c' P A_c + Q_c,     S = A_c S A_c' + X0,     J = tr(P X0),
    dJ/dG = 2 [(R + B'PB) G C S C' - (B'P A + N') S C'],
    G_bar = (R + B'PB)^-1 (B'P A + N') S C' (C S C')^-1,

and G_bar - G = -1/2 (R + B'PB)^-1 dJ/dG (C S C')^-1 is a descent direction,
as in continuous time (Moerder and Calise 1985; the discrete form as in
Makila and Toivonen, "Computational methods for parametric LQ problems - a
survey", IEEE Trans. AC-32(8), 1987).  R may be zero where B'PB is positive
definite (the delayed form: P >= Wd, whose input block is at least R T).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg

from cmr_kb.control.output_feedback import (
    OutputFeedbackResult,
    _Point,
    _real_schur,
    _sylvester_schur,
    descend,
    output_feedback,
)
from cmr_kb.control.rolloff import filtered_blocks
from cmr_kb.control.statespace import ModalStateSpace
from cmr_kb.errors import DesignError, NotStabilizableError

__all__ = [
    "SampledProblem",
    "modal_zoh",
    "sampled_cost_weight",
    "sampled_problem",
    "discrete_output_feedback",
    "discrete_output_feedback_cost",
    "sampled_output_feedback",
    "spectral_radius",
]


def spectral_radius(A: np.ndarray) -> float:
    """Largest |eigenvalue| of A (a sampled loop is stable when it is below 1)."""
    return float(np.max(np.abs(np.linalg.eigvals(A))))


def modal_zoh(ss: ModalStateSpace, tau: float) -> tuple[np.ndarray, np.ndarray]:
    """e^(A tau) and int_0^tau e^(A s) ds B of a modal state space, in closed form per mode.

    Each mode eta'' + 2 zeta w eta' + w^2 eta = b'u is a 2x2 block; with
    sigma = zeta w and w_d = w (1 - zeta^2)^1/2 its transition matrix is
    e^(-sigma t) [[c + sigma/w_d s, s/w_d], [-w^2 s/w_d, c - sigma/w_d s]]
    (c, s = cos, sin of w_d t) and the held input's response is the step
    response [(1 - e^(-sigma t)(c + sigma/w_d s)) / w^2; e^(-sigma t) s / w_d];
    a rigid-body mode (w = 0) gives [[1, t], [0, 1]] and [t^2/2; t].  Exact
    at any w tau, so modes far beyond the Nyquist rate cost nothing (expm of
    a 320-state plant does).

    Returns
    -------
    Phi, Gamma : ndarray
        (2n x 2n) and (2n x m) in the state order z = [eta; eta_dot].
    """
    n = ss.n_modes
    w = np.asarray(ss.omega, dtype=float)
    zeta = np.asarray(ss.zeta, dtype=float)
    if not np.all(zeta < 1):
        raise DesignError("modal damping ratios must be below 1 for the sampled design")
    elastic = w > 0
    wd = np.where(elastic, w * np.sqrt(1 - zeta**2), 1.0)
    sigma = zeta * w
    decay = np.exp(-sigma * tau)
    c, s = np.cos(wd * tau), np.sin(wd * tau)
    w2 = np.where(elastic, w**2, 1.0)
    e11 = np.where(elastic, decay * (c + sigma / wd * s), 1.0)
    e12 = np.where(elastic, decay * s / wd, tau)
    e21 = np.where(elastic, -(w**2) * decay * s / wd, 0.0)
    e22 = np.where(elastic, decay * (c - sigma / wd * s), 1.0)
    g1 = np.where(elastic, (1 - e11) / w2, tau**2 / 2)
    g2 = np.where(elastic, decay * s / wd, tau)
    Phi = np.zeros((2 * n, 2 * n))
    idx = np.arange(n)
    Phi[idx, idx], Phi[idx, n + idx], Phi[n + idx, idx], Phi[n + idx, n + idx] = e11, e12, e21, e22
    b = ss.B[n:]
    Gamma = np.vstack([g1[:, None] * b, g2[:, None] * b])
    return Phi, Gamma


def sampled_cost_weight(A: np.ndarray, B: np.ndarray, Q: np.ndarray, R: np.ndarray, dt: float) -> np.ndarray:
    """Wd = int_0^dt e^(F't) diag(Q, R) e^(Ft) dt, F = [[A, B], [0, 0]], by Van Loan's method.

    C. F. Van Loan, "Computing integrals involving the matrix exponential",
    IEEE Trans. AC-23(3), 1978: the upper-right block of expm([[-F', W], [0, F]] dt)
    times e^(F dt)'.
    """
    n, m = B.shape
    k = n + m
    F = np.zeros((k, k))
    F[:n, :n], F[:n, n:] = A, B
    W = scipy.linalg.block_diag(Q, R)
    H = np.zeros((2 * k, 2 * k))
    H[:k, :k], H[:k, k:], H[k:, k:] = -F.T, W, F
    E = scipy.linalg.expm(H * dt)
    Wd = E[k:, k:].T @ E[:k, k:]
    return (Wd + Wd.T) / 2


@dataclass(frozen=True)
class SampledProblem:
    """A sampled-data output-feedback problem x+ = A x + B v, v = -G C x, cost x'Qx + 2x'Nv + v'Rv per step.

    Attributes
    ----------
    A, B, C, Q, N, R, X0 : ndarray
        As in the module docstring (x includes the held input under a delay).
    dt : float
        Sample time [s].
    delay : bool
        Whether the command of step k is applied at step k + 1.
    n_plant : int
        States of the design model (the first n_plant of x).
    """

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    Q: np.ndarray
    N: np.ndarray
    R: np.ndarray
    X0: np.ndarray
    dt: float
    delay: bool
    n_plant: int

    def closed_loop(self, G: np.ndarray) -> np.ndarray:
        """x+ = (A - B G C) x."""
        return self.A - self.B @ G @ self.C


def sampled_problem(
    design: ModalStateSpace, Q: np.ndarray, R: np.ndarray, dt: float, delay: bool, rolloff_pole: float = 0.0
) -> SampledProblem:
    """The design model sampled every ``dt`` [s] with a zero-order hold, with or without the delay.

    With ``rolloff_pole`` a > 0 the controller's roll-off filter (:mod:`cmr_kb.control.rolloff`,
    Eq. 1) is state after the plant's, x = [z; f[k-1]; (u_held)], the gain acts on the
    filtered outputs f[k] = (1 - a) C z[k] + a f[k-1], and the filter's states carry
    no cost and start at zero.
    """
    if not (np.isfinite(dt) and dt > 0):
        raise DesignError(f"the sample time must be positive, not {dt!r}")
    if not 0.0 <= rolloff_pole < 1.0:
        raise DesignError(f"the roll-off filter pole must be in [0, 1), not {rolloff_pole!r}")
    n, m = design.B.shape
    Ad, Bd = modal_zoh(design, dt)
    Wd = sampled_cost_weight(design.A, design.B, Q, R, dt)
    C_plant = design.C
    Bd_plant = Bd
    if rolloff_pole > 0.0:
        Ad, E, C_plant = filtered_blocks(Ad, design.C, rolloff_pole)
        Bd_plant = E @ Bd
        p = design.C.shape[0]
        Wd = _pad_weight(Wd, n, p)
    nx = Ad.shape[0]
    X0_plant = scipy.linalg.block_diag(np.eye(n), np.zeros((nx - n, nx - n)))
    if not delay:
        return SampledProblem(
            Ad, Bd_plant, C_plant.copy(), Wd[:nx, :nx], Wd[:nx, nx:], Wd[nx:, nx:], X0_plant, dt, False, n
        )
    A = np.block([[Ad, Bd_plant], [np.zeros((m, nx)), np.zeros((m, m))]])
    B = np.vstack([np.zeros((nx, m)), np.eye(m)])
    C = np.hstack([C_plant, np.zeros((C_plant.shape[0], m))])
    X0 = scipy.linalg.block_diag(X0_plant, np.zeros((m, m)))
    return SampledProblem(A, B, C, Wd, np.zeros((nx + m, m)), np.zeros((m, m)), X0, dt, True, n)


def _pad_weight(Wd: np.ndarray, n: int, p: int) -> np.ndarray:
    """The [z; u] cost weight on [z; f; u]: zero rows and columns for the filter's p states."""
    m = Wd.shape[0] - n
    out = np.zeros((n + p + m, n + p + m))
    keep = np.r_[0:n, n + p : n + p + m]
    out[np.ix_(keep, keep)] = Wd
    return out


def _evaluate_discrete(
    A: np.ndarray,
    B: np.ndarray,
    C: np.ndarray,
    Q: np.ndarray,
    N: np.ndarray,
    R: np.ndarray,
    X0: np.ndarray,
    G: np.ndarray,
) -> _Point:
    n = A.shape[0]
    Ac = A - B @ G @ C
    if not np.all(np.isfinite(Ac)):
        return _Point(G, float("inf"), np.zeros_like(G), None)
    # Both Stein equations by the Cayley transform M = (Ac - I)(Ac + I)^-1, which maps
    # |z| < 1 to Re < 0: X = a X a' + q  <=>  M X + X M' = -2 (a + I)^-1 q (a + I)^-T
    # (a = Ac for S; a = Ac' for P, whose M is M').  One real Schur form of M then
    # serves the stability check and both solves, as in the continuous design.
    I = np.eye(n)
    try:
        inv_plus = np.linalg.inv(Ac + I)
    except np.linalg.LinAlgError:
        return _Point(G, float("inf"), np.zeros_like(G), None)  # a pole at z = -1
    M = (Ac - I) @ inv_plus
    T, U, lam = _real_schur(M)
    if lam.real.max() >= -1e-12 * max(1.0, float(np.abs(lam).max())):
        return _Point(G, float("inf"), np.zeros_like(G), None)
    GC = G @ C
    Qc = Q - N @ GC - GC.T @ N.T + GC.T @ R @ GC
    F_P = 2 * U.T @ (inv_plus.T @ Qc @ inv_plus) @ U
    F_S = 2 * U.T @ (inv_plus @ X0 @ inv_plus.T) @ U
    Yp = _sylvester_schur(T, -F_P, transpose=True)
    Ys = _sylvester_schur(T, -F_S, transpose=False)
    Yp, Ys = (Yp + Yp.T) / 2, (Ys + Ys.T) / 2
    P, S = U @ Yp @ U.T, U @ Ys @ U.T
    J = float(np.einsum("ij,ji->", P, X0))
    J_alt = float(np.einsum("ij,ji->", S, Qc))
    noise = abs(J - J_alt) + 8 * np.finfo(float).eps * abs(J)
    SC = S @ C.T
    CSC = C @ SC
    BP = B.T @ P
    H = R + BP @ B
    L = (BP @ A + N.T) @ SC
    grad = 2 * (H @ G @ CSC - L)
    try:
        G_bar = np.linalg.solve(H, L) @ np.linalg.inv(CSC)
    except np.linalg.LinAlgError:
        return _Point(G, float("inf"), np.zeros_like(G), None)
    return _Point(G, J, grad, G_bar, noise)


def discrete_output_feedback_cost(problem: SampledProblem, G: np.ndarray) -> tuple[float, np.ndarray]:
    """J(G) = tr(P X0) of the sampled problem and its gradient; J = inf where A - BGC is not Schur stable."""
    p = _balanced(problem)
    point = _evaluate_discrete(p.A, p.B, p.C, p.Q, p.N, p.R, p.X0, np.asarray(G, dtype=float))
    return point.J, point.grad


def _balanced(problem: SampledProblem) -> SampledProblem:
    # The modal states differ in scale by omega (eta against eta_dot); a diagonal
    # similarity in powers of two, from the discrete plant block, changes neither G nor J.
    n = problem.n_plant
    _, (t_plant, _) = scipy.linalg.matrix_balance(problem.A[:n, :n], permute=False, separate=True)
    t = np.concatenate([t_plant, np.ones(problem.A.shape[0] - n)])
    return SampledProblem(
        problem.A * (1 / t)[:, None] * t[None, :],
        problem.B / t[:, None],
        problem.C * t[None, :],
        problem.Q * t[:, None] * t[None, :],
        problem.N * t[:, None],
        problem.R,
        problem.X0 / t[:, None] / t[None, :],
        problem.dt,
        problem.delay,
        n,
    )


def discrete_output_feedback(
    problem: SampledProblem,
    G0: np.ndarray | None = None,
    tol: float = 1e-10,
    max_iter: int = 2000,
    fallback: np.ndarray | None = None,
) -> OutputFeedbackResult:
    """The optimal sampled-data output-feedback gain by the discrete Moerder-Calise iteration.

    Parameters
    ----------
    problem : SampledProblem
        From :func:`sampled_problem`.
    G0 : ndarray, optional
        Warm start; used when it makes the sampled design model stable.
    tol, max_iter :
        As for :func:`cmr_kb.control.output_feedback`.
    fallback : ndarray, optional
        A gain to try (scaled down by halves) when neither G0 nor G = 0 is
        stabilizing, e.g. the continuous design's.

    Raises
    ------
    NotStabilizableError
        No stabilizing start was found.
    """
    p = _balanced(problem)
    m, q = problem.B.shape[1], problem.C.shape[0]

    def evaluate(G: np.ndarray) -> _Point:
        return _evaluate_discrete(p.A, p.B, p.C, p.Q, p.N, p.R, p.X0, G)

    def stabilizes(G: np.ndarray) -> bool:
        return spectral_radius(problem.closed_loop(G)) < 1 - 1e-12

    start, G = "zero", np.zeros((m, q))
    if G0 is not None and np.shape(G0) == (m, q) and stabilizes(np.asarray(G0, dtype=float)):
        start, G = "given", np.asarray(G0, dtype=float)
    elif not stabilizes(G):
        for k in range(12):
            if fallback is not None and stabilizes(fallback * 0.5**k):
                start, G = "search", fallback * 0.5**k
                break
        else:
            raise NotStabilizableError(
                "no stabilizing start for the sampled design: the sampled model is unstable open loop and the "
                "continuous design's gain, scaled down, does not stabilize it"
            )
    if not np.isfinite(evaluate(G).J):
        raise NotStabilizableError("the sampled design's cost is unbounded at its start")
    return descend(evaluate, G, start, tol, max_iter)


def sampled_output_feedback(
    design: ModalStateSpace,
    Q: np.ndarray,
    r: float,
    dt: float,
    delay: bool,
    G0: np.ndarray | None = None,
    rolloff_pole: float = 0.0,
) -> tuple[OutputFeedbackResult, SampledProblem]:
    """The sampled-data design of a modal model for R = r I (continuous weights, sampled exactly),
    on the outputs through the roll-off filter of pole ``rolloff_pole`` (0: unfiltered)."""
    m = design.B.shape[1]
    R = r * np.eye(m)
    problem = sampled_problem(design, Q, R, dt, delay, rolloff_pole)
    zero = np.zeros((m, problem.C.shape[0]))
    fallback = None
    if spectral_radius(problem.closed_loop(zero)) >= 1 - 1e-12 and (
        G0 is None or spectral_radius(problem.closed_loop(np.asarray(G0, dtype=float))) >= 1 - 1e-12
    ):
        # Rigid-body modes: the continuous design's gain is the natural start at a fast rate.
        fallback = output_feedback(design.A, design.B, design.C, Q, R).G
    return discrete_output_feedback(problem, G0=G0, fallback=fallback), problem
