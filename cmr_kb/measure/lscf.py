"""Least-squares complex frequency (LSCF) estimation with a stabilization diagram.

The common-denominator model of every sensor's FRF in the band [f_lo, f_hi],

    H_o(w) = N_o(z) / D(z),   z = exp(j w Ts),   Ts = 1 / (2 f_hi),

is fitted to the FRFs as measured (accelerance, mobility or receptance: the
denominator is the same) in the least-squares sense for model orders n = 2, 4, ..., n_max
(up to 80 by default: in an accelerance a low first mode spans few lines
against the noise, and on 10% sensor noise it stabilizes only above order 60;
the reduced normal equations: the numerator coefficients are eliminated,
leaving sum_o (T_o - S_o' R_o^-1 S_o) alpha = 0 with the highest denominator
coefficient fixed to 1).  The poles are the roots of D, lambda = ln(z) / Ts.

Stabilization: a pole is stable when a pole at the previous order lies within
1% in frequency and 5% in damping.  Automatic selection keeps the clusters of
stable poles (1% in frequency) that appear in at least 40% of the orders, and
takes the median of each.  The residues then follow by least squares in the
frequency domain with the selected poles fixed (LSFD), with lower and upper
residual terms, fitted in the measured form (the receptance basis times
(j w)^k for a k-th derivative sensor) and so obtained as receptance residues; the real normal modes come from the residues rotated to their
principal phase, as in :mod:`cmr_kb.measure.extraction`.

Written here rather than taken from sdypy-EMA: its LSCE method is biased when
the band does not start at 0 Hz, and its RFP method stops at order 20.  Its
LSCF is the reference the tests compare against (tests/measure).
"""

from __future__ import annotations

from typing import Sequence

import numpy as np
import scipy.linalg

from cmr_kb.errors import ModelError

# StabilizationDiagram is defined beside ModalExtraction, which holds one, and re-exported here.
from cmr_kb.measure.extraction import ExtractedMode, ModalExtraction, StabilizationDiagram, real_normal_mode
from cmr_kb.measure.frf import FRFData, remove_window_decay, resolution_warning, window_warning

__all__ = ["StabilizationDiagram", "lscf_poles", "extract_modes_lscf"]


def _poles_for_order(R: Sequence[np.ndarray], S: Sequence[np.ndarray], T: Sequence[np.ndarray], n: int) -> np.ndarray:
    M = np.zeros((n + 1, n + 1))
    for Ro, So, To in zip(R, S, T):
        Ro_n, So_n, To_n = Ro[: n + 1, : n + 1], So[: n + 1, : n + 1], To[: n + 1, : n + 1]
        M += To_n - So_n.T @ np.linalg.solve(Ro_n, So_n)
    alpha = np.append(np.linalg.solve(M[:n, :n], -M[:n, n]), 1.0)
    return np.roots(alpha[::-1])


def lscf_poles(frf: FRFData, f_lo: float, f_hi: float, max_order: int = 80) -> StabilizationDiagram:
    """The stabilization diagram of the FRFs in [f_lo, f_hi] Hz up to ``max_order``."""
    band = (frf.f >= f_lo) & (frf.f <= f_hi) & (frf.f > 0)
    if band.sum() < max_order + 2:
        raise ModelError(f"the band {f_lo:g}-{f_hi:g} Hz has too few lines for LSCF order {max_order}")
    f = frf.f[band]
    # The FRFs as measured: the common denominator is the same for any derivative of the
    # response, and dividing accelerances by w^2 would weight the low lines by 1 / w^4.
    H = frf.H[:, band]
    Ts = 1.0 / (2 * f_hi)
    z = np.exp(1j * 2 * np.pi * f * Ts)
    # With X[l, k] = z_l^k and Y = -h X, the products X^H X, X^H Y and Y^H Y have
    # entries sum_l weight_l z_l^(k - j): Toeplitz matrices built from 2 n + 1 sums.
    powers = z[:, None] ** np.arange(-max_order, max_order + 1)[None, :]  # (lines, 2 n + 1)

    def toeplitz_of(weight: np.ndarray) -> np.ndarray:
        g = np.real(weight @ powers)  # g[m + n] = Re sum_l weight_l z_l^m
        return scipy.linalg.toeplitz(g[max_order::-1], g[max_order:])

    R0 = toeplitz_of(np.ones(len(z)))
    R, S, T = [], [], []
    scale = np.abs(H).max()
    for h in H / scale:
        R.append(R0)
        S.append(toeplitz_of(-h))
        T.append(toeplitz_of(np.abs(h) ** 2))
    rows = []
    previous: list[tuple[float, float]] = []
    for n in range(2, max_order + 1, 2):
        roots = _poles_for_order(R, S, T, n)
        lam = np.log(roots.astype(complex)) / Ts
        current = []
        for s in lam:
            if s.imag <= 0:
                continue
            fr = abs(s) / (2 * np.pi)
            zeta = -s.real / abs(s)
            if not (f_lo <= fr <= f_hi and 0 < zeta < 0.3):
                continue
            stable = any(abs(fr - fp) <= 0.01 * fr and abs(zeta - zp) <= 0.05 * zeta for fp, zp in previous)
            rows.append((n, float(fr), float(zeta), stable))
            current.append((fr, zeta))
        previous = current
    return StabilizationDiagram(tuple(rows))


def _select(diagram: StabilizationDiagram, orders: int, share: float = 0.4) -> list[tuple[float, float]]:
    stable = sorted((f, z) for _, f, z, s in diagram.rows if s)
    clusters: list[list[tuple[float, float]]] = []
    for f, z in stable:
        if clusters and abs(f - np.median([c[0] for c in clusters[-1]])) <= 0.01 * f:
            clusters[-1].append((f, z))
        else:
            clusters.append([(f, z)])
    return [
        (float(np.median([c[0] for c in cl])), float(np.median([c[1] for c in cl])))
        for cl in clusters
        if len(cl) >= share * orders
    ]


def extract_modes_lscf(
    frf: FRFData, fmin: float | None = None, fmax: float | None = None, max_order: int = 80
) -> ModalExtraction:
    """Modes by LSCF, automatic stable-pole selection and LSFD residues."""
    f_lo = fmin if fmin is not None else 4 * frf.df
    f_hi = fmax if fmax is not None else float(frf.f[-1])
    diagram = lscf_poles(frf, f_lo, f_hi, max_order)
    selected = _select(diagram, max_order // 2)
    band = (frf.f >= f_lo) & (frf.f <= f_hi) & (frf.f > 0)
    w = 2 * np.pi * frf.f[band]
    H = frf.H[:, band]
    jw = 1j * w
    lam = [(-z * 2 * np.pi * f) + 1j * (2 * np.pi * f) * np.sqrt(1 - z * z) for f, z in selected]
    columns = []
    for l in lam:
        columns += [1 / (jw - l) + 1 / (jw - np.conj(l)), 1j / (jw - l) - 1j / (jw - np.conj(l))]
    columns += [np.ones_like(jw), 1 / jw**2]  # upper and lower residuals
    # Fitted in the form measured: the receptance model times (j w)^k, so the residues
    # come out as the receptance residues (phi_o phi_a / (2 j w_d)) and the least squares
    # weighs every line as it was measured.
    B = np.array(columns).T * (jw**frf.derivative_order)[:, None]
    A = np.vstack([B.real, B.imag])
    modes = []
    if lam:
        coef, *_ = np.linalg.lstsq(A, np.vstack([H.real.T, H.imag.T]), rcond=None)
        for r, ((f, z), l) in enumerate(zip(selected, lam)):
            a = coef[2 * r] + 1j * coef[2 * r + 1]  # residue of the pole l, per sensor
            v = 2j * l.imag * a  # phi_o phi_a for a mass-normalized mode
            shape, mpc = real_normal_mode(v, frf.sensors_x, frf.excitation_x)
            line = int(np.argmin(np.abs(frf.f - f)))
            modes.append(ExtractedMode(f, z, shape, mpc, float(frf.coherence[:, line].mean())))
    warnings = []
    if frf.window_decay > 0:  # the exponential window's damping comes off each pole
        corrected = []
        for m in modes:
            message = window_warning(m.frequency_hz, m.damping, frf.window_decay)
            if message:
                warnings.append(message)
            w_r, z_r = remove_window_decay(2 * np.pi * m.frequency_hz, m.damping, frf.window_decay)
            corrected.append(ExtractedMode(w_r / (2 * np.pi), z_r, m.shape, m.mpc, m.coherence))
        modes = corrected
    for m in modes:
        message = resolution_warning(frf.df, m.frequency_hz, m.damping, frf.transient, frf.window)
        if message:
            warnings.append(message)
            break
    return ModalExtraction(
        modes,
        frf.sensors_x,
        warnings,
        stabilization=diagram,
        plant=frf.plant,
        driving_point_x=frf.excitation_x,
        mass_scaled=frf.excitation_x in frf.sensors_x,
        method="lscf",
    )
