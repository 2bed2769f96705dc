"""Closed-loop time response after an impulse disturbance (Figs. 8-11).

The response of z' = A_c z from z(0) = z0 is exactly z(t) = expm(A_c t) z0.
It is evaluated by modal superposition, z(t) = V exp(Lambda t) V^-1 z0, at
every sample: exact at any step and cheap for the hundreds of states of a
fine plant (a discrete-time loop with Ad = expm(A_c dt) would be exact too,
but needs a step short enough for the highest plant mode).  When V is too
badly conditioned for that (a nearly defective A_c), it falls back to stepping
with Ad = expm(A_c dt).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg

__all__ = ["ImpulseResponse", "impulse_response", "settling_time"]


@dataclass(frozen=True)
class ImpulseResponse:
    """Sampled outputs of a free closed-loop response.

    Attributes
    ----------
    t : ndarray, shape (k,)
        Times [s].
    outputs : ndarray, shape (q, k)
        One row per requested output row.
    """

    t: np.ndarray
    outputs: np.ndarray


def impulse_response(A_c: np.ndarray, z0: np.ndarray, rows: np.ndarray, t: np.ndarray) -> ImpulseResponse:
    """Outputs ``rows @ z(t)`` of z' = A_c z, z(0) = z0, at times t (uniform, from 0)."""
    rows = np.atleast_2d(rows)
    lam, V = np.linalg.eig(A_c)
    if np.linalg.cond(V) < 1e10:
        coef = np.linalg.solve(V, z0.astype(complex))
        RV = rows @ V  # (q, n)
        out = np.empty((rows.shape[0], len(t)))
        chunk = max(1, 2_000_000 // max(1, len(lam)))
        for start in range(0, len(t), chunk):
            tt = t[start:start + chunk]
            E = np.exp(np.outer(lam, tt)) * coef[:, None]  # (n, k)
            out[:, start:start + chunk] = (RV @ E).real
        return ImpulseResponse(t, out)
    dt = t[1] - t[0]
    Ad = scipy.linalg.expm(A_c * dt)
    z = z0.astype(float).copy()
    out = np.empty((rows.shape[0], len(t)))
    for k in range(len(t)):
        out[:, k] = rows @ z
        z = Ad @ z
    return ImpulseResponse(t, out)


def settling_time(t: np.ndarray, signal: np.ndarray, level: float = 0.05) -> float | None:
    """Time after which |signal| stays below ``level`` times its peak [s]; None if it never does."""
    a = np.abs(signal)
    peak = a.max()
    if peak == 0:
        return 0.0
    above = np.nonzero(a > level * peak)[0]
    last = above[-1]
    if last == len(t) - 1:
        return None
    return float(t[last + 1])
