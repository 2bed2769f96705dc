"""Optimal output feedback by the Moerder-Calise algorithm (Sec. III, Eqs. 16-18).

For z' = A z + B f, y = C z and the control f = -G y, the gain G minimizes

    J(G) = E[ integral of (z'Qz + f'Rf) dt ] = tr(P X0),    E[z0 z0'] = X0,

where, with A_c = A - B G C,

    A_c' P + P A_c + Q + C'G'RGC = 0        (cost Lyapunov equation)
    A_c S + S A_c' + X0 = 0                 (covariance Lyapunov equation)

and the gradient is dJ/dG = 2 (R G C S C' - B' P S C').  Setting it to zero
gives the fixed point G = G_bar = R^-1 B' P S C' (C S C')^-1.  The plain
iteration G <- G_bar (Levine-Athans, Anderson-Moore) diverges on ordinary
problems; Moerder and Calise step G <- G + alpha (G_bar - G) with alpha chosen
so that the closed loop stays stable and J decreases enough.  G_bar - G is a
descent direction: it is -(1/2) R^-1 (dJ/dG) (C S C')^-1.

References
----------
D. D. Moerder and A. J. Calise, "Convergence of a numerical algorithm for
calculating optimal output feedback gains", IEEE Trans. Automatic Control,
AC-30(9), 1985.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, field
from typing import Callable

import numpy as np
import scipy.linalg
import scipy.optimize

from cmr_kb.errors import DesignError, NotStabilizableError

__all__ = [
    "OutputFeedbackResult",
    "balance_problem",
    "output_feedback",
    "output_feedback_cost",
    "check_design_assumptions",
    "check_stabilizable",
    "find_stabilizing_gain",
    "spectral_abscissa",
]


@dataclass(frozen=True)
class OutputFeedbackResult:
    """The optimal output-feedback gain and how it was found.

    Attributes
    ----------
    G : ndarray, shape (m, p)
        Gain of f = -G y.
    J : float
        tr(P X0) at G, Eq. (16).
    iterations : int
        Moerder-Calise steps taken.
    converged : bool
        Whether the gain residual fell below the tolerance.
    residual : float
        |G_bar - G|_F / (1 + |G|_F) at the end.
    history : tuple of float
        J after each step.
    start : str
        Where the initial gain came from: "given", "zero" or "search".
    stalled : bool
        The Moerder-Calise iteration stopped because no step improved J or the
        gain residual (J is flat to round-off near the optimum); the Newton
        polish then took over.
    polish_steps : int
        Newton steps on the analytic gradient taken after Moerder-Calise
        stalled or slowed down (0 when its residual alone converged).
    gain_error : float or None
        After a polish: the length of the last Newton step |H^-1 dJ/dG|_F /
        (1 + |G|_F), an estimate of the relative distance to the optimum;
        ``converged`` then means it fell below the tolerance.  None without
        a polish.
    """

    G: np.ndarray
    J: float
    iterations: int
    converged: bool
    residual: float
    history: tuple[float, ...] = field(repr=False)
    start: str = "given"
    stalled: bool = False
    polish_steps: int = 0
    gain_error: float | None = None


def spectral_abscissa(A: np.ndarray) -> float:
    """Largest real part of the eigenvalues of A [1/s]."""
    return float(np.max(np.linalg.eigvals(A).real))


def _real_schur(M: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """M = U T U' (T quasi-triangular, U orthogonal) and M's eigenvalues, by LAPACK dgees.

    dgees returns the eigenvalues beside the form, from its diagonal blocks, as
    scipy.linalg.schur computes them internally; the workspace size per order is
    asked for once.
    """
    n = M.shape[0]
    lwork = _GEES_LWORK.get(n)
    if lwork is None:
        work = _gees(_no_sort, M, lwork=-1)[-2]
        lwork = _GEES_LWORK[n] = max(int(work[0].real), 3 * n, 1)
    T, _, wr, wi, U, _, info = _gees(_no_sort, M, lwork=lwork)
    if info != 0:
        raise DesignError(f"LAPACK dgees: the Schur form did not converge (info {info})")
    return T, U, wr + 1j * wi


def _no_sort(*_: float) -> None:
    return None


def _sylvester_schur(T: np.ndarray, F: np.ndarray, transpose: bool) -> np.ndarray:
    """Y with T' Y + Y T = F (``transpose``) or T Y + Y T' = F, T quasi-triangular (LAPACK ?trsyl).

    The Bartels-Stewart step that scipy.linalg.solve_continuous_lyapunov takes
    after its own Schur form.
    """
    Y, scale, info = _trsyl(T, T, F, trana="T", tranb="N") if transpose else _trsyl(T, T, F, trana="N", tranb="T")
    if info < 0:
        raise DesignError(f"LAPACK trsyl: illegal value in argument {-info}")
    return Y * scale


_gees, _trsyl = scipy.linalg.get_lapack_funcs(("gees", "trsyl"), (np.zeros((1, 1)),))
_GEES_LWORK: dict[int, int] = {}


@dataclass(frozen=True)
class _Point:
    """J, its gradient and the fixed-point gain G_bar at one gain, from one pair of Lyapunov solves."""

    G: np.ndarray
    J: float
    grad: np.ndarray
    G_bar: np.ndarray | None
    noise: float = 0.0

    @functools.cached_property
    def residual(self) -> float:
        if self.G_bar is None:
            return float("inf")
        return float(np.linalg.norm(self.G_bar - self.G) / (1 + np.linalg.norm(self.G)))


def _evaluate(
    A: np.ndarray,
    B: np.ndarray,
    C: np.ndarray,
    Q: np.ndarray,
    R: np.ndarray,
    X0: np.ndarray,
    G: np.ndarray,
    Rinv: np.ndarray | None = None,
) -> _Point:
    Ac = A - B @ G @ C
    if not np.all(np.isfinite(Ac)):
        return _Point(G, float("inf"), np.zeros_like(G), None)
    # One real Schur form Ac = U T U' serves the stability check (its eigenvalues
    # come with it) and both Lyapunov solves; scipy's solver and an eigvals call
    # computed three.
    T, U, lam = _real_schur(Ac)
    # A pole within round-off of the imaginary axis counts as unstable: J is
    # unbounded there, and the Lyapunov solver warns about lambda_i + lambda_j ~ 0.
    if lam.real.max() >= -1e-12 * max(1.0, float(np.abs(lam).max())):
        return _Point(G, float("inf"), np.zeros_like(G), None)
    # Everything is computed in U's basis, P = U Yp U', S = U Ys U', and never
    # transformed back: with Bu = U'B, Cu = CU, M = Q + C'G'RGC,
    #   T' Yp + Yp T = -U'MU,   T Ys + Ys T' = -U'X0U,
    #   J = tr(P X0) = tr(Yp U'X0U),   B'PSC' = Bu' Yp Ys Cu',   CSC' = Cu Ys Cu'.
    Bu, Cu = U.T @ B, C @ U
    GC = G @ Cu
    F_P = U.T @ Q @ U + GC.T @ R @ GC
    F_S = U.T @ X0 @ U
    Yp = _sylvester_schur(T, -F_P, transpose=True)
    Ys = _sylvester_schur(T, -F_S, transpose=False)
    # Symmetrize: the solver's round-off makes P and S slightly unsymmetric.
    Yp, Ys = (Yp + Yp.T) / 2, (Ys + Ys.T) / 2
    J = float(np.einsum("ij,ji->", Yp, F_S))
    # J = tr(P X0) = tr(S (Q + C'G'RGC)) exactly; the two computed forms differ
    # by the round-off of the Lyapunov solutions, which bounds what J can resolve.
    J_alt = float(np.einsum("ij,ji->", Ys, F_P))
    noise = abs(J - J_alt) + 8 * np.finfo(float).eps * abs(J)
    SC = Ys @ Cu.T
    BPSC = (Bu.T @ Yp) @ SC
    CSC = Cu @ SC
    grad = 2 * (R @ G @ CSC - BPSC)
    Rinv = np.linalg.inv(R) if Rinv is None else Rinv
    G_bar = Rinv @ BPSC @ np.linalg.inv(CSC)
    return _Point(G, J, grad, G_bar, noise)


def output_feedback_cost(
    A: np.ndarray, B: np.ndarray, C: np.ndarray, Q: np.ndarray, R: np.ndarray, X0: np.ndarray, G: np.ndarray
) -> tuple[float, np.ndarray]:
    """J(G) = tr(P X0) and its gradient 2 (R G C S C' - B' P S C'); J = inf if A - BGC is unstable."""
    point = _evaluate(A, B, C, Q, R, X0, G)
    return point.J, point.grad


def _is_positive_definite(M: np.ndarray) -> bool:
    try:
        np.linalg.cholesky((M + M.T) / 2)
    except np.linalg.LinAlgError:
        return False
    return bool(np.allclose(M, M.T, rtol=1e-10, atol=1e-12 * max(1.0, np.abs(M).max())))


def _check_shapes_and_values(
    A: np.ndarray, B: np.ndarray, C: np.ndarray, Q: np.ndarray, R: np.ndarray, X0: np.ndarray
) -> None:
    n = A.shape[0]
    if A.shape != (n, n) or B.shape[0] != n or C.shape[1] != n:
        raise DesignError(f"inconsistent shapes: A {A.shape}, B {B.shape}, C {C.shape}")
    m = B.shape[1]
    if Q.shape != (n, n) or R.shape != (m, m) or X0.shape != (n, n):
        raise DesignError(f"inconsistent weights: Q {Q.shape}, R {R.shape}, X0 {X0.shape} for n={n}, m={m}")
    for name, M in (("A", A), ("B", B), ("C", C), ("Q", Q), ("R", R), ("X0", X0)):
        if not np.all(np.isfinite(M)):
            raise DesignError(f"{name} has non-finite entries")


def check_design_assumptions(
    A: np.ndarray,
    B: np.ndarray,
    C: np.ndarray,
    Q: np.ndarray,
    R: np.ndarray,
    X0: np.ndarray,
    eigenvalues: np.ndarray | None = None,
) -> None:
    """Refuse a problem Moerder-Calise cannot solve, saying which assumption fails.

    Parameters
    ----------
    eigenvalues : ndarray, optional
        The eigenvalues of A, when the caller has them already
        (:func:`output_feedback` computes them once for this check and its start).

    Raises
    ------
    DesignError
        Shapes inconsistent; R not symmetric positive definite; X0 not
        symmetric positive definite; C not of full row rank; Q not symmetric
        positive semidefinite; (A, Q^1/2) not detectable.
    """
    _check_shapes_and_values(A, B, C, Q, R, X0)
    p = C.shape[0]
    if not _is_positive_definite(R):
        raise DesignError("R must be symmetric positive definite")
    if not _is_positive_definite(X0):
        raise DesignError("X0 = E[z0 z0'] must be symmetric positive definite")
    if np.linalg.matrix_rank(C) < p:
        raise DesignError(
            f"C must have full row rank: rank {np.linalg.matrix_rank(C)} < {p} outputs "
            "(two sensors measure the same thing)"
        )
    if not np.allclose(Q, Q.T, atol=1e-12 * max(1.0, np.abs(Q).max())):
        raise DesignError("Q must be symmetric")
    w, V = np.linalg.eigh((Q + Q.T) / 2)
    if w.min() < -1e-10 * max(1.0, w.max()):
        raise DesignError(f"Q must be positive semidefinite (least eigenvalue {w.min():.3g})")
    # PBH test: every eigenvalue of A with Re >= 0 must be seen by Q^1/2
    # (Q^1/2 formed only when there is one: a damped structure has none).
    lams = np.linalg.eigvals(A) if eigenvalues is None else np.asarray(eigenvalues)
    if any(lam.real >= -1e-9 * max(1.0, abs(lam)) for lam in lams):
        Qh = (V * np.sqrt(np.clip(w, 0.0, None))) @ V.T
        for lam in _unstable_modes_missed(A, Qh, "v", lams):
            raise DesignError(
                f"(A, Q^1/2) is not detectable: the mode at s = {lam.real:.4g}{lam.imag:+.4g}j is not "
                "weighted by Q, so the iteration would drift to the stability boundary; weight it in Q"
            )


def _unstable_modes_missed(
    A: np.ndarray, M: np.ndarray, stack: str, eigenvalues: np.ndarray | None = None
) -> list[complex]:
    """Eigenvalues with Re >= 0 that M cannot reach (columns, stack="h") or see (rows, stack="v").

    The PBH test: lam is missed when [lam I - A, M] (or its stacked form) loses rank,
    its least singular value below 1e-9 max(1, |lam|, ||M||).  Scales are per
    eigenvalue: |A| grows as the highest mode's omega^2, and measured against it a
    lightly damped first mode looked marginal and unweighted.
    """
    n = A.shape[0]
    m_scale = np.linalg.norm(M, 2)
    missed = []
    for lam in np.linalg.eigvals(A) if eigenvalues is None else eigenvalues:
        if lam.real >= -1e-9 * max(1.0, abs(lam)):
            pencil = lam * np.eye(n) - A
            block = np.hstack([pencil, M]) if stack == "h" else np.vstack([pencil, M])
            if np.linalg.svd(block, compute_uv=False)[-1] < 1e-9 * max(1.0, abs(lam), m_scale):
                missed.append(lam)
    return missed


def _describe(lam: complex) -> str:
    return f"s = {lam.real + 0.0:.4g}{lam.imag + 0.0:+.4g}j"


def check_stabilizable(A: np.ndarray, B: np.ndarray, C: np.ndarray) -> None:
    """Refuse when output feedback cannot stabilize: an unstable or undamped mode the
    actuators cannot move, (A, B) not stabilizable, or the sensors cannot see, (A, C)
    not detectable.

    Raises
    ------
    NotStabilizableError
        Naming the mode.
    """
    for lam in _unstable_modes_missed(A, B, "h"):
        raise NotStabilizableError(
            f"the mode at {_describe(lam)} is not reachable from the actuators, so no gain can stabilize it "
            "(a rigid-body mode that moment pairs cannot move, or an actuator on a node of the mode)"
        )
    for lam in _unstable_modes_missed(A, C, "v"):
        raise NotStabilizableError(
            f"the mode at {_describe(lam)} is not seen by the sensors, so no output feedback can stabilize it "
            "(a rigid-body mode that slope-difference sensors cannot see, or sensors on a node of the mode)"
        )


def _lqr_through_sensors(A: np.ndarray, B: np.ndarray, C: np.ndarray) -> np.ndarray | None:
    """The LQR gain (Q = I, R = I) seen through the sensors, K C^+; None when the Riccati
    equation has no stabilizing solution."""
    n, m = A.shape[0], B.shape[1]
    try:
        P = scipy.linalg.solve_continuous_are(A, B, np.eye(n), np.eye(m))
    except (np.linalg.LinAlgError, ValueError):
        return None
    return B.T @ P @ np.linalg.pinv(C)


def find_stabilizing_gain(
    A: np.ndarray, B: np.ndarray, C: np.ndarray, margin: float | None = None, seed: int = 0
) -> np.ndarray:
    """An output-feedback gain that makes A - BGC stable, by minimizing the spectral abscissa.

    Raises
    ------
    NotStabilizableError
        When no gain found reaches a negative spectral abscissa.
    """
    m, p = B.shape[1], C.shape[0]
    target = -(margin if margin is not None else 1e-6 * max(1.0, float(np.linalg.norm(A, 2))))

    def objective(g: np.ndarray) -> float:
        return spectral_abscissa(A - B @ g.reshape(m, p) @ C)

    # Candidates first: the LQR gain seen through the sensors, K C^+ (exact when
    # C = I), and collocated rate feedback g (CB)', which damps every mode that
    # collocated velocity sensors see.
    candidates = [np.zeros((m, p))]
    lqr = _lqr_through_sensors(A, B, C)
    if lqr is not None:
        candidates.append(lqr)
    CB = C @ B
    scale = np.linalg.norm(A, 2) / max(float(np.linalg.norm(CB, 2)), 1e-300)
    candidates += [g * scale * CB.T for g in np.logspace(-4, 1, 11)]
    values = [objective(c.ravel()) for c in candidates]
    best_i = int(np.argmin(values))
    if values[best_i] < target:
        return candidates[best_i]
    rng = np.random.default_rng(seed)
    starts = [candidates[best_i].ravel()] + [rng.standard_normal(m * p) * scale * s for s in (1e-3, 1e-2, 1e-1, 1.0)]
    best = (values[best_i], candidates[best_i].ravel())
    for g0 in starts:
        res = scipy.optimize.minimize(
            objective, g0, method="Nelder-Mead", options={"maxiter": 400 * m * p, "xatol": 1e-10, "fatol": 1e-12}
        )
        if res.fun < best[0]:
            best = (res.fun, res.x)
        if res.fun < target:
            return res.x.reshape(m, p)
    raise NotStabilizableError(
        f"no stabilizing output-feedback gain found: the least spectral abscissa reached is {best[0] + 0.0:.4g} 1/s"
    )


def balance_problem(
    A: np.ndarray, B: np.ndarray, C: np.ndarray, Q: np.ndarray, X0: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The design problem in balanced states z = T z_b, as :func:`output_feedback` solves it.

    A diagonal similarity T changes neither G (y = C T z_b) nor J = tr(P X0) of
    Eq. (16), but a structure's modal states differ in scale by omega (eta
    against eta_dot), which costs the Lyapunov solves several digits.  T is
    scipy's balancing of A in exact powers of two, so the scaling rounds nothing.

    Returns
    -------
    A_b, B_b, C_b, Q_b, X0_b : ndarray
        T^-1 A T, T^-1 B, C T, T Q T and T^-1 X0 T^-1.
    """
    _, (t, _) = scipy.linalg.matrix_balance(A, permute=False, separate=True)
    return (
        A * (1 / t)[:, None] * t[None, :],
        B / t[:, None],
        C * t[None, :],
        Q * t[:, None] * t[None, :],
        X0 / t[:, None] / t[None, :],
    )


def output_feedback(
    A: np.ndarray,
    B: np.ndarray,
    C: np.ndarray,
    Q: np.ndarray,
    R: np.ndarray,
    X0: np.ndarray | None = None,
    G0: np.ndarray | None = None,
    tol: float = 1e-10,
    max_iter: int = 2000,
    armijo: float = 0.1,
) -> OutputFeedbackResult:
    """Optimal output-feedback gain by Moerder-Calise with backtracking.

    Parameters
    ----------
    A, B, C : ndarray
        State, input and output matrices (n x n, n x m, p x n).
    Q : ndarray, shape (n, n)
        State weight, Q >= 0 with (A, Q^1/2) detectable.
    R : ndarray, shape (m, m)
        Control weight, R > 0.
    X0 : ndarray, shape (n, n), optional
        E[z0 z0'], X0 > 0; the identity when omitted.
    G0 : ndarray, shape (m, p), optional
        A stabilizing initial gain (a warm start).  When omitted, G = 0 is
        used if A is stable, else a gain is searched for.
    tol : float
        Stop when |G_bar - G|_F <= tol (1 + |G|_F).  The gain residual, not the
        change of J, decides: J is flat near the optimum.
    max_iter : int
        Most steps.
    armijo : float
        Sufficient-decrease constant of the backtracking line search: a step
        must realize this fraction of the decrease its slope predicts (large
        enough that round-off in J cannot fake it).

    Raises
    ------
    DesignError
        An assumption fails (see :func:`check_design_assumptions`), or G0 has the
        wrong shape.
    NotStabilizableError
        G0 does not stabilize, a mode with Re >= 0 is out of reach of the
        actuators or out of sight of the sensors, or no stabilizing gain was found.
    """
    A, B, C, Q, R = (np.atleast_2d(np.asarray(M, dtype=float)) for M in (A, B, C, Q, R))
    n, m, p = A.shape[0], B.shape[1], C.shape[0]
    X0 = np.eye(n) if X0 is None else np.atleast_2d(np.asarray(X0, dtype=float))
    _check_shapes_and_values(A, B, C, Q, R, X0)
    balanced = balance_problem(A, B, C, Q, X0)
    # The eigenvalues once, for the detectability check and the start.
    eigenvalues = np.linalg.eigvals(balanced[0])
    check_design_assumptions(A, B, C, Q, R, X0, eigenvalues)
    A, B, C, Q, X0 = balanced
    if G0 is not None:
        G = np.atleast_2d(np.asarray(G0, dtype=float))
        if G.shape != (m, p):
            raise DesignError(f"G0 must be {m} x {p}, not {G.shape[0]} x {G.shape[1]}")
        if spectral_abscissa(A - B @ G @ C) >= 0:
            raise NotStabilizableError(
                f"the initial gain does not stabilize the system: spectral abscissa "
                f"{spectral_abscissa(A - B @ G @ C):.4g} 1/s >= 0"
            )
        start = "given"
    elif float(np.max(eigenvalues.real)) < 0:
        G, start = np.zeros((m, p)), "zero"
    else:
        check_stabilizable(A, B, C)
        G, start = find_stabilizing_gain(A, B, C), "search"

    Rinv = np.linalg.inv(R)
    return descend(lambda gain: _evaluate(A, B, C, Q, R, X0, gain, Rinv), G, start, tol, max_iter, armijo)


def descend(
    evaluate: Callable[[np.ndarray], _Point],
    G: np.ndarray,
    start: str,
    tol: float = 1e-10,
    max_iter: int = 2000,
    armijo: float = 0.1,
) -> OutputFeedbackResult:
    """Moerder-Calise steps G <- G + alpha (G_bar - G) with backtracking, then a Newton polish.

    ``evaluate(G)`` returns J, its gradient and the fixed-point gain G_bar at G
    (J = inf where the closed loop is unstable); the continuous design of
    :func:`output_feedback` and the sampled-data design of
    :mod:`cmr_kb.control.sampled` share this iteration and differ only there.
    """
    here = evaluate(G)
    history = [here.J]
    residuals = [here.residual]
    iterations = 0
    converged = here.residual <= tol
    stalled = False
    while not converged and iterations < max_iter:
        assert here.G_bar is not None  # a finite J comes with its fixed-point gain
        D = here.G_bar - here.G
        slope = float(np.sum(here.grad * D))  # directional derivative of J along D, < 0
        alpha = 1.0
        while alpha > 1e-12:
            trial = evaluate(here.G + alpha * D)
            if -slope * alpha > 10 * here.noise:
                # J can still tell progress: Armijo sufficient decrease.
                if trial.J <= here.J + armijo * alpha * slope:
                    break
            # Near the optimum the predicted decrease (~ residual^2) is below the
            # round-off of J; then a step that keeps J within round-off and
            # shrinks the gain residual is progress.
            elif trial.J <= here.J + 10 * here.noise and trial.residual < here.residual:
                break
            alpha /= 2
        else:
            stalled = True  # J is flat to round-off and the residual no longer shrinks
            break
        here = trial
        iterations += 1
        history.append(here.J)
        residuals.append(here.residual)
        converged = here.residual <= tol
        # Moerder-Calise converges linearly, at a rate set by how well its
        # scaled gradient matches the Hessian; when that rate is poor (the
        # residual not even halved over SLOW_WINDOW steps), Newton is cheaper.
        if (
            not converged
            and iterations >= _SLOW_WINDOW
            and here.residual > 0.5 * residuals[-1 - _SLOW_WINDOW]
            and here.residual < 1e-2
        ):
            break
    polish_steps, gain_error = 0, None
    if not converged:
        here, polish_steps, gain_error, converged = _newton_polish(evaluate, here, tol)
        history.append(here.J)
    return OutputFeedbackResult(
        here.G, here.J, iterations, converged, here.residual, tuple(history), start, stalled, polish_steps, gain_error
    )


#: Moerder-Calise steps over which the residual must at least halve, else Newton takes over.
_SLOW_WINDOW = 20


def _gradient_hessian(evaluate: Callable[[np.ndarray], _Point], here: _Point) -> np.ndarray | None:
    """d2J/dG2 by central differences of the analytic gradient (2 m p evaluations); None if a
    probe leaves the stable set.  The step eps^(1/3) balances truncation and round-off."""
    g = here.G.ravel()
    k = g.size
    h = np.finfo(float).eps ** (1 / 3) * max(1.0, float(np.linalg.norm(g)))
    H = np.empty((k, k))
    for j in range(k):
        e = np.zeros(k)
        e[j] = h
        up = evaluate((g + e).reshape(here.G.shape))
        down = evaluate((g - e).reshape(here.G.shape))
        if not (np.isfinite(up.J) and np.isfinite(down.J)):
            return None
        H[:, j] = (up.grad - down.grad).ravel() / (2 * h)
    return (H + H.T) / 2


def _newton_polish(
    evaluate: Callable[[np.ndarray], _Point], here: _Point, tol: float, max_steps: int = 20
) -> tuple[_Point, int, float | None, bool]:
    """Newton's method on dJ/dG = 0 from the Moerder-Calise end point.

    Near the optimum J is flat to round-off, so J cannot rank the last steps;
    the analytic gradient still can.  A Newton step is kept when the closed
    loop stays stable and the gradient norm falls.  Returns the final point,
    the steps taken, the last step's relative length (the estimated distance to
    the optimum) and whether that is within ``tol``.  Without a positive
    definite Hessian the optimum is not well defined there: no polish, not
    converged.
    """
    steps, gain_error = 0, None
    for _ in range(max_steps):
        H = _gradient_hessian(evaluate, here)
        if H is None:
            break
        w = np.linalg.eigvalsh(H)
        if w[0] <= 1e-12 * max(abs(w[-1]), 1e-300):
            break  # not a strict local minimum to machine precision
        step = -np.linalg.solve(H, here.grad.ravel()).reshape(here.G.shape)
        gain_error = float(np.linalg.norm(step) / (1 + np.linalg.norm(here.G)))
        if gain_error <= tol:
            trial = evaluate(here.G + step)
            if np.isfinite(trial.J) and np.linalg.norm(trial.grad) <= np.linalg.norm(here.grad):
                here, steps = trial, steps + 1
            return here, steps, gain_error, True
        alpha, accepted = 1.0, False
        while alpha >= 1 / 64:
            trial = evaluate(here.G + alpha * step)
            if np.isfinite(trial.J) and np.linalg.norm(trial.grad) < np.linalg.norm(here.grad):
                accepted = True
                break
            alpha /= 2
        if not accepted:
            break  # the gradient is at its round-off floor
        here, steps = trial, steps + 1
    return here, steps, gain_error, False
