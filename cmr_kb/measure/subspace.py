"""Time-domain modal identification: ERA and covariance-driven SSI, with a stabilization diagram.

Two ways to the system matrices of the sampled structure, x_{k+1} = A x_k + B u_k,
y_k = C x_k + D u_k (sample time dt = 1 / fs):

``"era"``, the eigensystem realization algorithm (Juang & Pappa 1985) on the
    Markov parameters (the sampled impulse response) Y_0 = D, Y_k = C A^(k-1) B.
    From measured force and responses they come from an ARX model with an
    observer (OKID: Juang, Phan, Horta & Longman 1993),
    y_k = D u_k + sum_{i=1..p} (a_i y_{k-i} + b_i u_{k-i}), by least squares, whose
    impulse response is Y_k = b_k + sum_{i=1..min(k,p)} a_i Y_{k-i} (eq. (4));
    the observer's poles decay within p samples whatever the structure's damping,
    so a 5 s record at zeta = 0.005 (time constant 15 s for a 2 Hz mode) suffices.
    ERA: the block Hankel matrices H_0[j, k] = Y_{1+j+k} and H_1[j, k] = Y_{2+j+k},
    H_0 = U S V^T; at order n, A = S_n^(-1/2) U_n^T H_1 V_n S_n^(-1/2) and
    C = first block row of U_n S_n^(1/2) (eq. (1)).
``"ssi"``, covariance-driven stochastic subspace identification (Peeters & De
    Roeck 1999) on the outputs only: the covariances R_i = E[y_{k+i} y_k^T] of a
    structure driven by white noise are R_i = C A^(i-1) G, so the block Toeplitz
    T[j, k] = R_{i+j-k} (j, k = 0..i-1) is observability times controllability,
    T = U S V^T, O_n = U_n S_n^(1/2), C = first block row of O_n and A = O_n^up+ O_n^down
    (eq. (2)).  White sensor noise adds to R_0 only, which T does not contain:
    the poles are unbiased by it.

For both, the poles at every order n = 2, 4, ..., n_max come from one SVD;
mu = eig(A), lambda = ln(mu) fs [rad/s], f = |lambda| / 2 pi, zeta = -Re lambda / |lambda|,
and the complex shape C psi (psi the eigenvector).  A pole is *stable* when a pole
at the previous order agrees within 1% in frequency, 20% in damping and 0.95 in
MAC, and is *physical* when 0 < zeta < 0.2, its shape's MPC is at least 0.8 and it
lies in the band.  Automatic selection clusters the stable physical poles by
frequency (1%) and keeps the clusters present in at least 40% of the orders, at
the pole nearest their median frequency and damping (eq. (3)).

Residues, shapes and scaling: with the selected poles fixed, each sensor's response
is, for a measured force u,

    y_o[k] = d_o u[k] + sum_r 2 Re(rho_{o r} g_r[k] + xi_{o r} mu_r^k),
    g_r[k] = sum_{j<k} mu_r^(k-1-j) u[j],                                  (5)

linear in the discrete residues rho and the initial-state terms xi, so they follow
by least squares (the force is known exactly, sensor noise is output error: no
bias).  The continuous residue of the pole is rho / (mu dt) (the discrete model's
resonance, e^(j w dt) - mu ~ mu dt (j w - lambda)), divided by lambda^k for a
k-th derivative sensor to give the receptance residue a = phi_o phi_a / (2 j w_d)
of a mass-normalized mode; :func:`cmr_kb.measure.extraction.real_normal_mode`
then scales to unit modal mass at the driving point.  Without a driving-point
sensor, or with ``"ssi"`` on outputs only, the shapes are unit length.

Written here rather than taken from a library.  Measured on the project's simulated
5 s windows at zeta = 0.005 (ClMass, 7 velocity sensors, random force, seeds 0-2, one
model of order 40 and 20 block rows each, worst error of the four modes):
strid 0.4.3 (combined deterministic-stochastic SSI; last release 2022, needs
matplotlib) 0.002% / 6% in frequency / damping without noise, but at 5% noise the
first mode was lost (off by 550%) and its damping off by 93%; nfoursid 1.0.2
(N4SID, needs pandas) exact without noise, 0.14% / 213% at 5% noise, 1.3-2.1 s
CPU; strid's and koma-python 1.3.6's SSI-cov (outputs only) lost the first mode
at every noise level.  None selects modes from a stabilization diagram or scales
shapes from the measured force.  This module, with the stabilization diagram, the
decimated stages and the output-error refinement, on seeds 0-4: at 0 / 5 / 10%
noise, frequency within 0.005 / 0.13 / 0.27% and damping within 1.6 / 8.6 / 16%,
0.2-0.3 s CPU; tests/measure/test_subspace.py checks it against the eigenvalues
of the plant's state matrix.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Iterator

import numpy as np
import scipy.optimize
import scipy.signal

from cmr_kb.errors import ModelError
from cmr_kb.measure.extraction import ExtractedMode, ModalExtraction, StabilizationDiagram, real_normal_mode
from cmr_kb.measure.frf import is_impulse_record
from cmr_kb.measure.simulate import TimeData
from cmr_kb.structures.instruments import SENSOR_DERIVATIVE

__all__ = [
    "TIME_METHODS",
    "MAX_ORDER",
    "era",
    "okid_markov",
    "ssi_cov_models",
    "era_models",
    "modal_poles",
    "stabilization",
    "time_domain_residues",
    "extract_modes_time",
]

#: The time-domain methods of :func:`extract_modes_time`.
TIME_METHODS = ("era", "ssi")

#: Largest model order (states) a diagram may go to: the SVD and the eigenvalue
#: problems grow as its cube, and 200 states hold 100 modes, far more than a record
#: of a few sensors resolves.
MAX_ORDER = 200

#: Largest side of the Hankel / Toeplitz matrix (block rows x sensors): its SVD
#: takes (side)^3 flops, 2000^3 = 8e9, a few seconds.
MAX_HANKEL_SIDE = 2000

# Stabilization criteria between consecutive orders, the physical range, and the share
# of orders a mode must be stable in (see the module docstring).
_DF, _DZ, _MAC, _MPC, _ZETA_MAX, _SHARE = 0.01, 0.20, 0.95, 0.8, 0.2, 0.4

#: MAC above which two selected clusters are one mode (see :func:`stabilization`).
_MAC_SAME = 0.95

#: Ridge weights OKID tries, smallest first (see :func:`era_models`), and the largest of
#: the small ones, tried at every lag count before any larger one.
_RIDGES = (0.0, 1e-8, 1e-6, 1e-4, 1e-2)
_SMALL_RIDGE = 1e-6

#: Reference channels of SSI-cov (principal components of the outputs), at least.
_REFERENCES = 7


def _check_order(max_order: int, rows: int, outputs: int) -> None:
    if not isinstance(max_order, (int, np.integer)) or not 2 <= max_order <= MAX_ORDER:
        raise ModelError(f"max_order must be an integer in [2, {MAX_ORDER}], not {max_order!r}")
    if not isinstance(rows, (int, np.integer)) or rows < 2:
        raise ModelError(f"block_rows must be an integer >= 2, not {rows!r}")
    if rows * outputs > MAX_HANKEL_SIDE:
        raise ModelError(
            f"block_rows = {rows} x {outputs} sensors exceeds the {MAX_HANKEL_SIDE} rows a "
            "Hankel matrix may have; use fewer block rows"
        )
    if rows * outputs < max_order:
        raise ModelError(
            f"max_order = {max_order} exceeds block_rows x sensors = {rows * outputs}, "
            "the rank the Hankel matrix can have; use more block rows"
        )


def era(markov: np.ndarray, order: int, block_rows: int | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """ERA realization (A, B, C) of order ``order`` from Markov parameters (eq. (1)).

    Parameters
    ----------
    markov : ndarray, shape (K, p, m)
        Y_1, Y_2, ..., Y_K = C A^(k-1) B (Y_0 = D not included), outputs per input.
    order : int
        States of the realization.
    block_rows : int, optional
        Block rows (and columns) of the Hankel matrix, 2 block_rows + 1 <= K
        (default (K - 1) // 2).

    Returns
    -------
    A : ndarray (order, order), B : ndarray (order, m), C : ndarray (p, order)
        The discrete-time realization, balanced (H_0's singular vectors).
    """
    markov = np.asarray(markov, dtype=float)
    if markov.ndim != 3:
        raise ModelError("markov must have shape (K, outputs, inputs)")
    K, p, m = markov.shape
    rows = (K - 1) // 2 if block_rows is None else block_rows
    if 2 * rows + 1 > K:
        raise ModelError(f"block_rows = {rows} needs {2 * rows + 1} Markov parameters, {K} given")
    _check_order(order, rows, min(p, m))
    H0, H1 = _hankels(markov, rows)
    U, s, Vt = np.linalg.svd(H0, full_matrices=False)
    A, C = _era_at(U, s, Vt, H1, order, p)
    root = np.sqrt(s[:order])
    B = (root[:, None] * Vt[:order])[:, :m]
    return A, B, C


def _hankels(markov: np.ndarray, rows: int) -> tuple[np.ndarray, np.ndarray]:
    K, p, m = markov.shape
    H0 = np.empty((rows * p, rows * m))
    H1 = np.empty((rows * p, rows * m))
    for j in range(rows):
        for k in range(rows):
            H0[j * p : (j + 1) * p, k * m : (k + 1) * m] = markov[j + k]
            H1[j * p : (j + 1) * p, k * m : (k + 1) * m] = markov[j + k + 1]
    return H0, H1


def _era_at(
    U: np.ndarray, s: np.ndarray, Vt: np.ndarray, H1: np.ndarray, n: int, p: int
) -> tuple[np.ndarray, np.ndarray]:
    inv_root = 1.0 / np.sqrt(np.maximum(s[:n], 1e-300))
    A = (inv_root[:, None] * (U[:, :n].T @ H1 @ Vt[:n].T)) * inv_root[None, :]
    C = U[:p, :n] * np.sqrt(s[:n])[None, :]
    return A, C


class _UnstableARX(ModelError):
    """The least-squares ARX model has a pole outside the unit circle."""


def okid_markov(
    u: np.ndarray, y: np.ndarray, lags: int, count: int, ridge: float = 0.0, direct: int | None = None
) -> np.ndarray:
    """Markov parameters Y_0 .. Y_{count-1}, shape (count, p, m), of the ARX model of order ``lags``
    fitted to inputs ``u`` (m, N) and outputs ``y`` (p, N) by least squares (eq. (4)).

    ``ridge``: Tikhonov weight on the coefficients of the unit-norm regressor columns
    (0: plain least squares).  ``direct``: how many of the leading inputs have a
    feedthrough D (default all); the others enter y[k] only through the state, as a
    sampled feedback command u[k] = -G y[k-1] does (fitting a D to it would let
    u[k]'s own dependence on the noise in y into the estimate).  Raises ``_UnstableARX``
    when the fitted ARX model has a pole on or outside the unit circle.
    """
    u = np.atleast_2d(np.asarray(u, dtype=float))
    y = np.atleast_2d(np.asarray(y, dtype=float))
    m, N = u.shape
    p = y.shape[0]
    d = m if direct is None else int(direct)
    width = d + lags * (m + p)
    if not 1 <= lags or N - lags < 2 * width:
        raise ModelError(
            f"{N} samples are too few for an ARX model of {lags} lags on {p} sensors (needs {lags + 2 * width})"
        )
    rows = N - lags
    X = np.empty((rows, width))
    X[:, :d] = u[:d, lags:].T
    for i in range(1, lags + 1):
        col = d + (i - 1) * (m + p)
        X[:, col : col + m] = u[:, lags - i : N - i].T
        X[:, col + m : col + m + p] = y[:, lags - i : N - i].T
    # Columns scaled to unit norm: force [N] and responses [m/s^2] differ by decades.
    norm = np.linalg.norm(X, axis=0)
    norm[norm == 0] = 1.0
    Xn, target = X / norm, y[:, lags:].T
    if ridge > 0:
        Xn = np.vstack([Xn, np.sqrt(ridge) * np.eye(width)])
        target = np.vstack([target, np.zeros((width, p))])
    theta, *_ = np.linalg.lstsq(Xn, target, rcond=None)
    theta = (theta / norm[:, None]).T  # (p, width)
    D = np.zeros((p, m))
    D[:, :d] = theta[:, :d]
    b = [theta[:, d + i * (m + p) : d + i * (m + p) + m] for i in range(lags)]
    a = [theta[:, d + i * (m + p) + m : d + (i + 1) * (m + p)] for i in range(lags)]
    # The ARX's own poles (its companion matrix): an unstable one, fitted to noise or to what
    # no finite discrete model holds (a band-limited force between samples), makes the
    # impulse response grow without bound past the lags.
    companion = np.zeros((lags * p, lags * p))
    companion[:p] = np.hstack(a)
    companion[p:, :-p] = np.eye((lags - 1) * p)
    if lags * p <= MAX_HANKEL_SIDE and np.abs(np.linalg.eigvals(companion)).max() >= 1.0:
        raise _UnstableARX
    Y = np.zeros((count, p, m))
    Y[0] = D
    for k in range(1, count):
        Yk = b[k - 1].copy() if k <= lags else np.zeros((p, m))
        for i in range(1, min(k, lags) + 1):
            Yk += a[i - 1] @ Y[k - i]
        Y[k] = Yk
    return Y


def era_models(
    u: np.ndarray,
    y: np.ndarray,
    max_order: int,
    block_rows: int,
    lags: int,
    direct: int | None = None,
    small_ridges_first: bool = False,
) -> Iterator[tuple[int, np.ndarray, np.ndarray]]:
    """(order, A, C) for orders 2, 4, ..., max_order by OKID and ERA from one SVD
    (``direct``: see :func:`okid_markov`; ``small_ridges_first``: see below)."""
    p = y.shape[0]
    _check_order(max_order, block_rows, p)
    # An exact record (noise-free simulation) leaves the ARX model's extra poles free to
    # fit what no finite discrete model holds, and some land outside the unit circle; a
    # small ridge pulls them in, as sensor noise does.  The smallest ridge that gives a
    # stable model, then fewer lags.  With ``small_ridges_first``, every lag count is tried
    # with the small ridges before any large one: a large ridge shrinks the coefficients
    # of weak regressors, and on a 5 s window of closed-loop data (decimated to 125 Hz,
    # the controller's command an input) ridge 1e-2 at 7 lags lost the first mode
    # (2.56 Hz, damped to 0.048 by the loop) and put the second's damping at 0.0077
    # (true 0.005), where 5 lags and no ridge found both within 0.1% / 4%.  On an exact
    # modal-test record (a band-limited force) it is the other way round: 1 lag at a
    # small ridge lost the first two ClMass modes that 3 lags at 1e-8 found.
    if small_ridges_first:
        small = [r for r in _RIDGES if r <= _SMALL_RIDGE]
        large = [r for r in _RIDGES if r > _SMALL_RIDGE]
        tries = [(n, r) for ridges in (small, large) for n in range(lags, 0, -1) for r in ridges]
    else:
        tries = [(n, r) for n in range(lags, 0, -1) for r in _RIDGES]
    for tried, ridge in tries:
        try:
            markov = okid_markov(u, y, tried, 2 * block_rows + 2, ridge, direct)
            break
        except _UnstableARX:
            continue
    else:
        raise ModelError(
            "OKID: the ARX model is unstable at every lag count; the record does not determine "
            "the structure's Markov parameters (try ssi)"
        )
    H0, H1 = _hankels(markov[1:], block_rows)
    U, s, Vt = np.linalg.svd(H0, full_matrices=False)
    for n in range(2, max_order + 1, 2):
        A, C = _era_at(U, s, Vt, H1, n, p)
        yield n, A, C


def ssi_cov_models(y: np.ndarray, max_order: int, block_rows: int) -> Iterator[tuple[int, np.ndarray, np.ndarray]]:
    """(order, A, C) for orders 2, 4, ..., max_order by covariance-driven SSI (eq. (2))."""
    y = np.atleast_2d(np.asarray(y, dtype=float))
    p, N = y.shape
    _check_order(max_order, block_rows, p)
    if N < 8 * block_rows:
        raise ModelError(f"{N} samples are too few for {block_rows} block rows (needs {8 * block_rows})")
    y = y - y.mean(axis=1, keepdims=True)
    # References: the leading principal components of the outputs, a few combinations of
    # all sensors (no single sensor, which may sit at a node of a mode).  T is then
    # (p i) x (r i): at 7 sensors and 124 block rows its SVD took 2.9 s with all sensors
    # as references and 0.1 s with three.
    refs = min(p, max(_REFERENCES, -(-max_order // block_rows)))
    W = np.linalg.svd(y, full_matrices=False)[0][:, :refs]
    y_ref = W.T @ y
    # R_i = E[y_{k+i} y_ref_k^T] for i = 0 .. 2 block_rows, each the mean over its lag's samples.
    R = np.array([y[:, i:] @ y_ref[:, : N - i].T / (N - i) for i in range(2 * block_rows + 1)])
    i = block_rows
    # T[j, k] = R_{i + j - k}: lags 1 .. 2i - 1 (R_0, which sensor noise biases, is absent).
    T = np.block([[R[i + j - k] for k in range(i)] for j in range(i)])
    T_shift = np.block([[R[i + j - k + 1] for k in range(i)] for j in range(i)])
    U, s, Vt = np.linalg.svd(T, full_matrices=False)
    for n in range(2, max_order + 1, 2):
        # The shifted Toeplitz form, A = S^-1/2 U^T T_shift V S^-1/2, is ERA on the covariances;
        # it uses the lags T holds and one more, and is as accurate as the observability shift.
        A, C = _era_at(U, s, Vt, T_shift, n, p)
        yield n, A, C


@dataclass(frozen=True)
class Pole:
    """One pole of an identified model: frequency [Hz], damping ratio, continuous pole
    lambda [rad/s], discrete pole mu, complex shape at the sensors, its MPC."""

    frequency_hz: float
    damping: float
    lam: complex
    mu: complex
    shape: np.ndarray
    mpc: float


def complex_mac(a: np.ndarray, b: np.ndarray) -> float:
    """MAC of two complex shapes, |a^H b|^2 / (a^H a b^H b) (1: the same shape up to a complex factor)."""
    return float(abs(np.vdot(a, b)) ** 2 / max(np.vdot(a, a).real * np.vdot(b, b).real, 1e-300))


def modal_poles(A: np.ndarray, C: np.ndarray, fs: float) -> list[Pole]:
    """The poles of (A, C) with positive imaginary part, with their shapes C psi."""
    mu, psi = np.linalg.eig(A)
    out = []
    for k in np.nonzero(mu.imag > 0)[0]:
        lam = complex(np.log(mu[k]) * fs)
        shape = C @ psi[:, k]
        squares = np.sum(shape**2)
        mpc = float(abs(squares) / max(np.sum(np.abs(shape) ** 2), 1e-300))
        out.append(Pole(abs(lam) / (2 * np.pi), -lam.real / abs(lam), lam, complex(mu[k]), shape, mpc))
    return out


def stabilization(
    models: Iterator[tuple[int, np.ndarray, np.ndarray]], fs: float, f_lo: float, f_hi: float
) -> tuple[StabilizationDiagram, list[Pole]]:
    """The stabilization diagram of a sequence of models, and the selected poles (eq. (3))."""
    rows: list[tuple[int, float, float, bool]] = []
    stable_poles: list[tuple[int, Pole]] = []
    previous: list[Pole] = []
    orders = []
    for n, A, C in models:
        orders.append(n)
        current = [
            q
            for q in modal_poles(A, C, fs)
            if f_lo <= q.frequency_hz <= f_hi and 0 < q.damping < _ZETA_MAX and q.mpc >= _MPC
        ]
        for q in current:
            stable = any(
                abs(q.frequency_hz - r.frequency_hz) <= _DF * q.frequency_hz
                and abs(q.damping - r.damping) <= _DZ * q.damping
                and complex_mac(q.shape, r.shape) >= _MAC
                for r in previous
            )
            rows.append((n, q.frequency_hz, q.damping, stable))
            if stable:
                stable_poles.append((n, q))
        previous = current
    stable_poles.sort(key=lambda item: item[1].frequency_hz)
    clusters: list[list[tuple[int, Pole]]] = []
    for n, q in stable_poles:
        if (
            clusters
            and abs(q.frequency_hz - np.median([c.frequency_hz for _, c in clusters[-1]])) <= _DF * q.frequency_hz
        ):
            clusters[-1].append((n, q))
        else:
            clusters.append([(n, q)])
    chosen: list[tuple[int, Pole]] = []
    for cluster in clusters:
        # A share of all the orders, as LSCF counts: counted from a cluster's first order,
        # two noise poles that agreed at the last two orders made a "mode".
        present = len({n for n, _ in cluster})
        if present >= max(2, _SHARE * len(orders)):
            f_med = float(np.median([q.frequency_hz for _, q in cluster]))
            z_med = float(np.median([q.damping for _, q in cluster]))
            # The cluster's pole nearest its median frequency and damping stands for it.
            _, best = min(
                cluster, key=lambda item: abs(item[1].frequency_hz / f_med - 1) + abs(item[1].damping / z_med - 1)
            )
            chosen.append((present, best))
    # Clusters with one shape are one mode split by noise (the distinct modes of a
    # structure seen by enough sensors have MACs far below 1): the one stable at the most
    # orders stays.  From responses alone, a 240 s record gave the 2.09 Hz mode as four
    # clusters between 2.02 and 2.39 Hz, each of MAC 0.99 or more with the others.
    selected: list[Pole] = []
    for _, pole in sorted(chosen, key=lambda item: -item[0]):
        if all(complex_mac(pole.shape, other.shape) < _MAC_SAME for other in selected):
            selected.append(pole)
    selected.sort(key=lambda q: q.frequency_hz)
    return StabilizationDiagram(tuple(rows)), selected


#: Shifts of the force, besides u[k], in the feedthrough of eq. (5): the response to a
#: band-limited force at a sample depends on the force's neighbours (its interpolation
#: between samples), which no causal discrete modal filter holds.  With u[k-2 .. k+2]
#: the fit to a noise-free simulated record (ClMass, velocity sensors, true poles) leaves
#: 0.1% of the response instead of 2.1%, and the damping it refines comes out right.
_FEEDTHROUGH_SHIFTS = (-2, -1, 0, 1, 2)


def _inputs(u: np.ndarray) -> np.ndarray:
    """Known inputs as rows (q, N): the measured force first, then any other known input."""
    return np.atleast_2d(np.asarray(u, dtype=float))


def _columns_per_mode(inputs: int, free: bool) -> int:
    return 2 * inputs + (2 if free else 0)


def _regressors(mu: np.ndarray, u: np.ndarray, free: bool = True) -> np.ndarray:
    u = _inputs(u)
    N = u.shape[1]
    k = np.arange(N)
    columns = []
    for m in mu:
        columns += list(_mode_columns(m, u, free).T)
    # The feedthrough of the force only: a sampled command enters through the state alone.
    for shift in _FEEDTHROUGH_SHIFTS:
        columns.append(np.roll(u[0], -shift) * ((k + shift >= 0) & (k + shift < N)))
    return np.array(columns).T


def _solve(X: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    norm = np.linalg.norm(X, axis=0)
    norm[norm == 0] = 1.0
    coef, *_ = np.linalg.lstsq(X / norm, y.T, rcond=None)
    coef = coef / norm[:, None]
    return coef, y.T - X @ coef


def time_domain_residues(mu: np.ndarray, u: np.ndarray, y: np.ndarray, free: bool = True) -> tuple[np.ndarray, float]:
    """Discrete residues rho (p, r) of poles ``mu`` (r,) in outputs ``y`` (p, N) for the force
    ``u[0]``, by least squares on eq. (5) with every known input ``u`` ((N,) or (q, N)), a
    feedthrough of the force and (``free``) the initial state; and the fit's relative residual RMS."""
    q = _inputs(u).shape[0]
    w = _columns_per_mode(q, free)
    coef, residual = _solve(_regressors(mu, u, free), y)
    rel = float(np.sqrt(np.mean(residual**2)) / max(np.sqrt(np.mean(y**2)), 1e-300))
    # 2 Re(rho g) = 2 Re(rho) Re(g) - 2 Im(rho) Im(g): coef = (2 Re rho, 2 Im rho).
    rho = 0.5 * (coef[0 : w * len(mu) : w] + 1j * coef[1 : w * len(mu) : w]).T
    return rho, rel


def _mode_columns(m: complex, u: np.ndarray, free: bool = True) -> np.ndarray:
    """The columns of one pole in eq. (5): its forced response g to each known input, and
    (``free``) its free response."""
    u = _inputs(u)
    g = scipy.signal.lfilter([0.0, 1.0], [1.0, -m], u.astype(complex), axis=1)
    columns = [c for row in g for c in (row.real, -row.imag)]
    if free:
        decay = m ** np.arange(u.shape[1])
        columns += [decay.real, -decay.imag]
    return np.array(columns).T


def refine_poles(
    lam: np.ndarray, u: np.ndarray, y: np.ndarray, fs: float, sweeps: int = 2, free: bool = True
) -> np.ndarray:
    """The poles ``lam`` [rad/s] refined by output-error least squares on eq. (5) (variable projection).

    The residues are linear given the poles, so only the poles' natural frequencies
    and damping ratios are searched, each pole in turn with the others held
    (``sweeps`` passes), within 5% of the start in frequency and (1e-5, 0.3) in
    damping.  With a measured force and white sensor noise this is the
    maximum-likelihood estimate; the subspace poles, from Hankel matrices a few
    hundred samples long, carry the noise's bias on damping.  One pole at a time:
    all at once, eight poles took 9 s (a numerical Jacobian of 16 columns, each a
    full refit).
    """
    lam = np.array(lam, dtype=complex)
    scale = max(float(np.sqrt(np.mean(y**2))), 1e-300)
    X = _regressors(np.exp(lam / fs), u, free)
    w = _columns_per_mode(_inputs(u).shape[0], free)
    for _ in range(sweeps):
        for r in range(len(lam)):
            w0 = abs(lam[r])
            z0 = float(np.clip(-lam[r].real / w0, 2e-5, 0.29))
            # The other poles' columns are fixed while this one moves: project them out once,
            # leaving a 4-column least squares per evaluation.
            others = np.delete(X, np.s_[w * r : w * r + w], axis=1)
            norm = np.linalg.norm(others, axis=0)
            Q, _ = np.linalg.qr(others / np.where(norm == 0, 1.0, norm))
            y_perp = y.T - Q @ (Q.T @ y.T)

            def pole(x: np.ndarray) -> complex:
                w, z = x[0] * w0, x[1]
                return complex(-z * w + 1j * w * np.sqrt(1 - z * z))

            def residual(x: np.ndarray) -> np.ndarray:
                c = _mode_columns(np.exp(pole(x) / fs), u, free)
                c_perp = c - Q @ (Q.T @ c)
                coef, *_ = np.linalg.lstsq(c_perp, y_perp, rcond=None)
                return (y_perp - c_perp @ coef).ravel() / scale

            res = scipy.optimize.least_squares(
                residual,
                [1.0, z0],
                bounds=([0.95, 1e-5], [1.05, 0.3]),
                x_scale=[1e-3, max(z0, 1e-4)],
                xtol=1e-10,
                ftol=1e-12,
                max_nfev=200,
            )
            lam[r] = pole(res.x)
            X[:, w * r : w * r + w] = _mode_columns(np.exp(lam[r] / fs), u, free)
    return lam


#: Side of the Hankel matrix the default block rows stop at: SSI's SVD at 1000 takes
#: about 0.3 s, and past it long records gained no accuracy (lags of 0.7 s at 200 Hz
#: already span one period of a 1.4 Hz mode).
DEFAULT_HANKEL_SIDE = 1000


def default_block_rows(samples: int, sensors: int, max_order: int) -> int:
    """Block rows: an eighth of the record (lags up to a quarter of it), at least enough
    for ``max_order`` states, bounded by :data:`DEFAULT_HANKEL_SIDE`."""
    rows = min(samples // 8, DEFAULT_HANKEL_SIDE // sensors)
    return int(max(2, rows, int(np.ceil(max_order / sensors)) + 1))


#: Fewest samples a decimated stage of :func:`extract_modes_time` may have.
_MIN_STAGE_SAMPLES = 200
#: Decimation factor between stages, and the share of a stage's sample rate it covers
#: (below the decimation filter's cut-off, 0.4 of the rate).
_STAGE_FACTOR, _STAGE_TOP = 4, 0.35


def _stages(fs: float, samples: int, f_lo: float, f_hi: float) -> list[tuple[int, float, float]]:
    """(decimation q, lowest, highest frequency [Hz]) of each stage, highest band first."""
    out = []
    q = 1
    hi = f_hi
    while True:
        nxt = q * _STAGE_FACTOR
        deeper = samples // nxt >= _MIN_STAGE_SAMPLES and _STAGE_TOP * fs / nxt > f_lo
        lo = _STAGE_TOP * fs / nxt if deeper else f_lo
        out.append((q, lo, hi))
        if not deeper:
            return out
        q, hi = nxt, lo


def extract_modes_time(
    data: TimeData,
    method: str = "era",
    fmin: float | None = None,
    fmax: float | None = None,
    max_order: int = 30,
    block_rows: int | None = None,
    known_inputs: np.ndarray | None = None,
) -> ModalExtraction:
    """Modes from time data by ERA (OKID Markov parameters) or SSI-cov, selected automatically.

    The band is split into stages: the full rate for its top, then the record
    low-pass filtered and decimated by 4, 16, ... (zero-phase FIR, the same filter on
    force and responses, so the structure's poles in the passband are kept) while a
    stage keeps at least 200 samples.  A decimated stage sees its low modes over
    Hankel lags four times as long, and without the high modes, which in
    acceleration or velocity dominate the record: on a 5 s ClMass record at 5%
    sensor noise ERA found the 2.09 Hz mode only at a quarter of the rate.  Each
    stage has its own stabilization diagram over its own band; the diagram
    returned holds the rows of all.  Where the force is measured the selected
    poles are refined at the full rate (:func:`refine_poles`), and poles whose
    refined damping leaves the physical range, or whose residues are not a real
    mode (MPC < 0.8), are dropped.

    Parameters
    ----------
    data : TimeData
        Force [N] and responses at the sensors.
    method : {"era", "ssi"}
        ``"era"`` uses the measured force; ``"ssi"`` the responses only, for the poles
        (the force, when it is measured, still refines them and scales the shapes).
    fmin, fmax : float, optional
        Band [Hz] (default: two periods in the record to 0.45 fs).
    max_order : int
        Highest model order (states) of each stabilization diagram, at most :data:`MAX_ORDER`.
    block_rows : int, optional
        Block rows of the Hankel (ERA) or Toeplitz (SSI) matrix at every stage
        (default :func:`default_block_rows` of the stage's samples).
    known_inputs : ndarray, shape (q, k), optional
        Inputs besides the force that are known sample by sample and act on the
        structure through its state only (no feedthrough): a controller's commands
        [N] at its actuators, with any probe it adds.  OKID takes them as inputs
        beside the force, so the model is the structure's own, from all its inputs
        (open loop), not the loop's from the force; the refinement and the residues
        fit their responses too.  The shapes are the force's residues.

    Returns
    -------
    ModalExtraction
        The selected modes, shapes scaled to unit modal mass when a sensor is at
        the driving point and the force is measured, and the stabilization diagram.
    """
    if method not in TIME_METHODS:
        raise ModelError(f"unknown time-domain method {method!r}; choose one of {', '.join(TIME_METHODS)}")
    fs = data.fs
    N = len(data.force)
    p = len(data.sensors_x)
    f_lo = fmin if fmin is not None else 2 * fs / N
    f_hi = min(fmax, 0.45 * fs) if fmax is not None else 0.45 * fs
    if not f_lo < f_hi:
        raise ModelError(f"the band {f_lo:g}-{f_hi:g} Hz is empty")
    y = data.responses
    u = data.force
    measured = bool(np.any(u != 0))
    known = np.zeros((0, N)) if known_inputs is None else np.atleast_2d(np.asarray(known_inputs, dtype=float))
    if known.shape[1] != N:
        raise ModelError(f"known_inputs has {known.shape[1]} samples, the force {N}")
    u_all = np.vstack([u[None, :], known])
    if method == "era" and not measured:
        raise ModelError("ERA needs the measured force: the record's force channel is zero (use ssi)")
    rows_all: list[tuple[int, float, float, bool]] = []
    poles: list[Pole] = []
    for q, lo, hi in _stages(fs, N, f_lo, f_hi):
        if q > 1:
            u_q = scipy.signal.decimate(u_all, q, ftype="fir", axis=1, zero_phase=True)
            y_q = scipy.signal.decimate(y, q, ftype="fir", axis=1, zero_phase=True)
        else:
            u_q, y_q = u_all, y
        rows = default_block_rows(u_q.shape[1], p, max_order) if block_rows is None else block_rows
        if method == "era":
            lags = int(np.ceil(max_order / p)) + 2
            models = era_models(u_q, y_q, max_order, rows, lags, direct=1, small_ridges_first=known.shape[0] > 0)
        else:
            models = ssi_cov_models(y_q, max_order, rows)
        diagram, found = stabilization(models, fs / q, lo, hi)
        rows_all += diagram.rows
        poles += found
    poles.sort(key=lambda q_: q_.frequency_hz)
    warnings: list[str] = []
    modes: list[tuple[ExtractedMode, float]] = []
    k = SENSOR_DERIVATIVE[data.sensor_kind]
    if poles and measured:
        # After a hammer blow the response is the free decay from the blow: the same
        # sequence as a decay from an initial state, so the two cannot be told apart, and a
        # record of a blow starts at rest (its pre-trigger).  Fitted with both, the 77.7 Hz
        # mode of a ClMass impulse record got residues of MPC 0.68 and was dropped.
        free = not is_impulse_record(u)
        lam = refine_poles(np.array([q.lam for q in poles]), u_all, y, fs, free=free)
        keep = [r for r, l in enumerate(lam) if 0 < -l.real / abs(l) < _ZETA_MAX]
        lam = lam[keep]
        mu = np.exp(lam / fs)
        rho, rel = time_domain_residues(mu, u_all, y, free)
        # The share of the response power the modes explain, the time-domain counterpart
        # of the coherence (the share an FRF explains).
        explained = float(np.clip(1 - rel**2, 0.0, 1.0))
        if rel > 0.3:
            warnings.append(f"the selected modes leave {100 * rel:.0f}% of the response unexplained")
        candidates = []
        for r, l in enumerate(lam):
            receptance = rho[:, r] / (mu[r] / fs) / l**k  # eq. (5): continuous residue, then receptance
            shape, mpc = real_normal_mode(2j * l.imag * receptance, data.sensors_x, data.excitation_x)
            if mpc >= _MPC:
                candidates.append(
                    (abs(l) / (2 * np.pi), -l.real / abs(l), shape, mpc, float(np.linalg.norm(receptance)))
                )
        for f, z, shape, mpc, size in candidates:
            if modes and abs(f - modes[-1][0].frequency_hz) <= _DF * f:
                # Two poles refined to one mode (from two stages, or a spurious pole beside a
                # physical one): the one with the larger residues is the mode.
                if size <= modes[-1][1]:
                    continue
                modes.pop()
            modes.append((ExtractedMode(f, z, shape, mpc, explained), size))
    else:
        for pole in poles:
            # No force: no residues to scale by; NaN is no sensor position, so unit length.
            shape, mpc = real_normal_mode(pole.shape, data.sensors_x, float("nan"))
            modes.append((ExtractedMode(pole.frequency_hz, pole.damping, shape, mpc, float("nan")), 0.0))
    return ModalExtraction(
        [m for m, _ in modes],
        data.sensors_x,
        warnings,
        stabilization=StabilizationDiagram(tuple(rows_all)),
        plant=data.plant,
        driving_point_x=data.excitation_x if measured else None,
        mass_scaled=measured and data.excitation_x in data.sensors_x,
        method=method,
    )
