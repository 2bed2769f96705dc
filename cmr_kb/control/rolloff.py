"""The controller's roll-off filter: a first-order digital low-pass on every measured output.

A static gain on collocated rate or velocity signals passes every mode up to the
Nyquist rate and beyond it (aliased) at full strength.  Behind the hold and the
computation delay, a mode whose phase lag passes 90 degrees is fed energy instead of
damped, and its modal gain (the moment-rate sensors' curvature, growing with the mode
number) makes it the first to go unstable as the gain grows: on the shipped
moment-rate beams the static design reached a first-mode damping of only 0.009 with
the 6 dB gain margin.  The controller therefore filters each output,

    f[k] = a f[k-1] + (1 - a) y[k],     a = exp(-omega_c T),            (1)

the zero-order-hold pole match of omega_c / (s + omega_c), with unit gain at
zero frequency, and feeds back v[k] = -G f[k].  The corner is
``ROLLOFF_FACTOR`` times the design model's first elastic frequency: the filter
lags the first mode by atan(1/3) = 18 degrees and halves a mode at 6 times its
frequency.  The filter is part of the controller: the sampled design includes it as
state (:func:`filtered_blocks`), so the gain is optimal for the filtered loop, and
the evaluation model and the loop run it as the controller does.

Measured on the shipped beams at 500 Hz with the one-sample delay (first-mode
damping at the smallest r of a quarter-decade grid that keeps a 6 dB gain margin;
without the filter, the r = auto design, which stops at the same margin):
moment-rate, 2 pairs, ClFree: 0.009 without the filter, 0.088 / 0.079 / 0.058 with
corners at 1.5 / 2 / 3 omega_1; disp-vel, 1 pair, ClFree: 0.032 without, 0.097 at
3 omega_1.  The corner was chosen for the first mode's lag, not tuned on a study.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["ROLLOFF_FACTOR", "rolloff_pole", "filtered_blocks", "rolloff_from_text"]

#: Corner of the roll-off filter as a multiple of the design model's first elastic frequency.
ROLLOFF_FACTOR = 3.0


def rolloff_pole(corner_rad_s: float | None, dt: float) -> float:
    """The discrete filter pole a of Eq. (1) for a corner [rad/s] and sample time [s]; 0 (no filter) for None."""
    if corner_rad_s is None:
        return 0.0
    return math.exp(-corner_rad_s * dt)


def filtered_blocks(Ad: np.ndarray, C: np.ndarray, a: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The plant with the filter as state, x = [z; f[k-1]], and what the gain sees.

    Returns ``(A, E, F)``: x+ = A x + E (plant input terms), with
    A = [[Ad, 0], [(1 - a) C, a I]] and E = [I; 0] mapping plant-state rows into x,
    and the filtered output f[k] = F x, F = [(1 - a) C, a I].
    """
    n, p = Ad.shape[0], C.shape[0]
    A = np.zeros((n + p, n + p))
    A[:n, :n] = Ad
    A[n:, :n] = (1 - a) * C
    A[n:, n:] = a * np.eye(p)
    E = np.vstack([np.eye(n), np.zeros((p, n))])
    F = np.hstack([(1 - a) * C, a * np.eye(p)])
    return A, E, F


def rolloff_from_text(text: str | float | None) -> float | None:
    """A roll-off setting as given on the command line or in a scenario: a factor > 0, or None for "none".

    Raises ValueError on anything else (the callers name the field).
    """
    if text is None or (isinstance(text, str) and text.strip().lower() == "none"):
        return None
    value = float(text)
    if not (math.isfinite(value) and 0.1 <= value <= 1000.0):
        raise ValueError(f"the roll-off factor must be in [0.1, 1000] or 'none', not {text!r}")
    return value
