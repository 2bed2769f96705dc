"""The probing signal the actuators add to their commands when the monitor asks for one.

The monitor's ``request_probe`` rule fires once bad packets persist (``probe_after`` in a
row): the disturbances alone do not excite the structure enough to measure it.  The loop
then adds a designed excitation p to every actuator's feedback command,

    u[k] = -G f[k-1] + p[k],                                                    (1)

for ``duration_s``: a logarithmic chirp, or a burst of random noise band-passed
(4th-order Butterworth, zero phase), over the band of the first NM modes of every
model of the knowledge base (half the lowest first elastic frequency to 1.2 times the
highest NM-th: the controller knows its model space, not which form the structure has
taken), with a Tukey taper (10% each end) so that it starts and stops without a step.
p is known sample by sample, so it is part of the command the identification window
takes as a known input (:func:`cmr_kb.measure.subspace.extract_modes_time`): it
excites the structure independently of the feedback, which is what separates the
structure's own dynamics from the loop's.

Its peak amplitude is the smaller of two bounds:

- the actuator limit less the largest feedback command of the last window,
  a = min(p_max, u_limit - max |u_fb|), so that (1) stays within the limit
  while the feedback does what it did;
- the vibration budget: while the probe runs, the loop watches the controller's
  velocity outputs, and stops the probe (logged ``probe_stopped``) at the first sample
  where one exceeds ``vibration_budget`` [m/s] (a rad/s rate for moment-rate sensing).

The probe is logged as a ``probe`` event (time, signal, band, amplitude, duration).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.signal

__all__ = ["PROBE_SIGNALS", "ProbePlan", "probe_waveform", "probe_band"]

#: The probing signals (see the module docstring).
PROBE_SIGNALS = ("chirp", "burst")

#: Share of the probe tapered at each end (Tukey window of 2 x this).
_TAPER = 0.1


@dataclass(frozen=True)
class ProbePlan:
    """One probe: from sample ``start`` on, ``amplitude`` x ``waveform`` (unit peak) on every actuator."""

    start: int
    waveform: np.ndarray
    amplitude: float
    band_hz: tuple[float, float]
    signal: str

    def value(self, k: int) -> float:
        """The probe [N] at sample ``k`` (0 outside it)."""
        i = k - self.start
        return float(self.amplitude * self.waveform[i]) if 0 <= i < len(self.waveform) else 0.0

    def active(self, k: int) -> bool:
        return 0 <= k - self.start < len(self.waveform)


def probe_band(first_hz: list[float], nm_th_hz: list[float], fs: float) -> tuple[float, float]:
    """The band [Hz] of the first NM modes over the model space: half the lowest first elastic
    frequency to 1.2 x the highest NM-th, below 0.4 fs."""
    lo = 0.5 * min(first_hz)
    hi = min(1.2 * max(nm_th_hz), 0.4 * fs)
    return lo, max(hi, 1.5 * lo)


def probe_waveform(signal: str, fs: float, duration_s: float, band_hz: tuple[float, float], seed: int) -> np.ndarray:
    """The probe of unit peak, ``duration_s`` [s] at ``fs`` [Hz], over ``band_hz`` (eq. (1) of the module)."""
    n = max(8, int(round(duration_s * fs)))
    t = np.arange(n) / fs
    lo, hi = band_hz
    if signal == "chirp":
        x = scipy.signal.chirp(t, f0=lo, t1=t[-1], f1=hi, method="logarithmic")
    else:
        rng = np.random.default_rng(seed)
        sos = scipy.signal.butter(4, [lo, hi], btype="bandpass", fs=fs, output="sos")
        x = scipy.signal.sosfiltfilt(sos, rng.standard_normal(n))
    x = x * scipy.signal.windows.tukey(n, 2 * _TAPER)
    peak = float(np.abs(x).max())
    return x / peak if peak > 0 else x
