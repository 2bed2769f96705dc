"""Packets from the loop's own sensor signals: a sliding window -> OKID/ERA -> the structure's modes.

The ``signals`` packet source measures the structure as it runs, under control:
the knowledge file's sensors (velocity at its ``sensors_x``, as a laser vibrometer
reads it, with noise ``noise`` x each channel's RMS over the window, as
:func:`cmr_kb.measure.simulate_test` adds it), the first random disturbance force,
which plays the measured excitation (a shaker or the operating loads, measured by a
load cell), and the controller's own commands.  Every packet period the last
``window_s`` seconds go through :func:`cmr_kb.measure.subspace.extract_modes_time`
(``method = "era"``, the default) or through H1 FRFs of the force and the peak
extraction (``"frf"``), and the first NM modes found are the packet.

The loop, sampled at dt with the structure's state z, the measurement channels y_m
(noise v), the controller's outputs y (noise n), its roll-off filter f and its
one-sample delay:

    z[k+1] = A z[k] + B u[k] + W w[k],      y_m[k] = C_m z[k] + v[k],
    u[k] = -G f[k-1] + p[k],                f[k] = a f[k-1] + (1 - a)(C z[k] + n[k]),   (1)

w the measured force, p the probe (:mod:`cmr_kb.loop.probe`; 0 unless the monitor
requested one).  Two systems can be identified from a window:

- with the force as the only input, the closed loop: (1) with u eliminated has the
  state [z; f] and the poles of [[A, -B G], [(1 - a) C, a I]] (the controller's
  damping raised and its displacement gain moving the frequencies: the cantilever's
  first mode at 2.56 Hz, zeta 0.005 open loop, is at 2.29 Hz, zeta 0.048 under the
  initial gain); the controller's sensor noise n enters it as an unmeasured input
  through B G, independent of w, which OKID's ARX model (a predictor of many lags)
  takes as process noise;
- with the force and the commands u as inputs, the structure itself, (A, [W B], C_m):
  u is known sample by sample (it is the controller's own output), so the
  controller's sensor noise fed back through it is part of a known input and
  excites the structure like the force does, not noise.  u[k] depends on the data
  only up to y[k-1] (the delay; with a zero-order hold y[k] never depends on u[k]),
  so the ARX model has no feedthrough from u (``direct = 1`` in
  :func:`cmr_kb.measure.subspace.okid_markov`): with one, u[k]'s dependence on the
  noise of the same sample would enter the estimate.  The ARX model is then the
  direct prediction-error method of closed-loop identification, consistent when its
  noise model (the lags) is rich enough and an input independent of the feedback
  (w, n, p) excites the loop; the measurement noise v of the packet's channels is
  output noise, independent of u.

The packet carries the second: the models of the knowledge base predict the
structure's own modes (:func:`cmr_kb.structures.modal_response`: a frame's free
vibration, no controller), and the monitor's h and the identification compare the
packet with them, so closed-loop poles would read the controller's own stiffness
and damping as a change of the structure.  Tested against eigenvalues computed
from the plant's sampled state matrices and the gain
(tests/loop/test_signals_closed_loop.py): from one 5 s window of the SISO
sequence's cantilever at zeta = 0.005, the first four modes within 1% in
frequency and 25% in damping of the closed loop's with the force alone (0, 5 and 10%
measurement noise), and of the open loop's with the commands as inputs (5 and 10%).
Below 5% noise the latter loses the first modes: the record decimated for the low
stage is then nearly no finite-order system (the anti-aliasing filter's stopband),
and the only stable ARX models are those with a large ridge or one lag.

With ``"frf"``, the FRF is the closed loop's (its poles the closed-loop poles), and
the controller's sensor noise fed back through u lowers the coherence exactly at the
resonances (the shipped SISO sequence's 1e-5 sensor noise gave coherence 0.30-0.47
at the first cantilever resonance); a multiple-input H1 with u did not rescue the
open-loop FRF (near a resonance u is almost a function of the force, and the 2x2
input spectral matrix is nearly singular).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Sequence

import numpy as np

from cmr_kb.errors import CmrKbError
from cmr_kb.measure.extraction import extract_modes
from cmr_kb.measure.frf import estimate_frf
from cmr_kb.measure.simulate import TimeData
from cmr_kb.measure.subspace import extract_modes_time
from cmr_kb.modal import ModalPacket
from cmr_kb.threads import with_single_blas_thread

if TYPE_CHECKING:
    from cmr_kb.loop.simulation import PlantForm

__all__ = ["SignalPacket", "measurement_rows", "signal_packet", "SEGMENTS_PER_WINDOW"]

#: Welch segments (50% overlap) per window: the FRF resolution is about
#: SEGMENTS_PER_WINDOW / (2 window_s).  Four keeps a 10 s window at 0.2 Hz lines,
#: a twelfth of the shipped cantilever's first frequency.
SEGMENTS_PER_WINDOW = 4


@dataclass(frozen=True)
class SignalPacket:
    """A packet from a window of sensor data, or the reason there is none."""

    packet: ModalPacket | None
    reason: str
    modes_found: int


def measurement_rows(form: "PlantForm", sensors_x: Sequence[float]) -> np.ndarray:
    """Velocity at each of ``sensors_x`` per state of ``form`` (shape (p, 2n)): dw/dt(x) = phi(x) eta_dot."""
    return np.array([form.ss.velocity_row(x) for x in sensors_x]).reshape(len(sensors_x), -1)


def signal_packet(
    fs: float,
    force: np.ndarray,
    responses: np.ndarray,
    sensors_x: Sequence[float],
    excitation_x: float,
    n_modes: int,
    noise: float,
    noise_draw: np.ndarray,
    source: str = "",
    min_coherence: float = 0.8,
    commands: np.ndarray | None = None,
    method: str = "era",
) -> SignalPacket:
    """The packet of one window of closed-loop data.

    Parameters
    ----------
    fs : float
        Sample rate [Hz] (the controller's).
    force : ndarray, shape (k,)
        The measured excitation [N] at ``excitation_x`` [m].
    responses : ndarray, shape (p, k)
        Velocities [m/s] at ``sensors_x``.
    n_modes : int
        NM, the modes the packet holds (the knowledge file's ``modes``).
    noise : float
        Sensor noise, a fraction of each channel's RMS over the window.
    noise_draw : ndarray, shape (p, k)
        Standard normal draws for that noise (shared by the methods of a run).
    min_coherence : float
        A peak counts as a mode only where the sensor-mean coherence reaches this: the
        monitor's own ``min_coherence``, since it refuses a packet whose weakest mode is
        below it.  With the extraction's default (0.6) noise peaks at coherence 0.60-0.68
        came in beside the true modes (0.87-0.95 with 2% noise) and took their places
        among the first NM (``"frf"``; ERA's counterpart, the share of the response the
        modes explain, is the packet's coherence, which the monitor checks).
    commands : ndarray, shape (m, k), optional
        The controller's commands [N] over the window (feedback and probe), known inputs
        of ERA (eq. (1)); None: the force alone (the closed loop).
    method : {"era", "frf"}
        OKID/ERA, or H1 FRFs of the force and peak extraction.
    """
    responses = np.asarray(responses, dtype=float)
    if noise:
        rms = np.sqrt(np.mean(responses**2, axis=1, keepdims=True))
        responses = responses + noise * rms * noise_draw
    if not np.any(force):
        return SignalPacket(None, "no excitation in the window (the measured force is zero)", 0)
    data = TimeData(
        fs,
        np.asarray(force, dtype=float),
        responses,
        tuple(float(x) for x in sensors_x),
        "velocity",
        float(excitation_x),
    )
    try:
        if method == "frf":
            frf = estimate_frf(data, nperseg=max(16, 2 * len(force) // (SEGMENTS_PER_WINDOW + 1)), window="hann")
            extraction = extract_modes(frf, min_coherence=min_coherence)
        else:
            extraction = with_single_blas_thread(extract_modes_time)(data, "era", known_inputs=commands)
    except CmrKbError as exc:
        return SignalPacket(None, f"the modal extraction failed: {str(exc).splitlines()[0]}", 0)
    found = len(extraction.modes)
    if found == 0:
        return SignalPacket(None, "no modes found in the window's FRFs", 0)
    return SignalPacket(extraction.packet(n_modes, source), "", found)
