"""Packets from the loop's own sensor signals: a sliding window -> FRFs -> modal extraction.

The ``signals`` packet source measures the structure as it runs, under control:
the knowledge file's sensors (velocity at its ``sensors_x``, as a laser vibrometer
reads it: with displacement the higher modes sank below 2% noise on an RMS
the first mode dominates, and only the first was extracted) and the first
random disturbance force, which plays the measured excitation (a shaker or
the operating loads, measured by a load cell).  Every packet period the last
``window_s`` seconds of force and responses go through the measurement path of
:mod:`cmr_kb.measure` (H1 FRFs by Welch averaging, the modal extraction), and the
first NM modes found are the packet.

Under control the structure is also driven by the actuators, u = -G y, and u
carries the controller's sensor noise fed back: an input the FRF of the
measured force does not see, which lowers the coherence exactly at the
resonances (the shipped SISO sequence's 1e-5 sensor noise gave coherence
0.30-0.47 at the first cantilever resonance with noise-free measurement
channels, and the extraction dropped the mode).  The FRF is the closed loop's
(its poles are the closed-loop poles: damping raised by the controller,
frequencies moved a little).  Estimating with u as a second measured input
(multiple-input H1) does not rescue the open-loop FRF: near a resonance u is
almost a function of the force (u = -G y and y is dominated by the resonant
response to it), the 2x2 input spectral matrix is nearly singular, and the
estimate lost the first resonance altogether (|H| 0.014 where the single-input
estimate peaks at 0.68) -- the classic closed-loop identification problem.
Sensor noise is a fraction ``noise`` of each channel's RMS over the window, as
:func:`cmr_kb.measure.simulate_test` adds it.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Sequence

import numpy as np

from cmr_kb.errors import CmrKbError
from cmr_kb.measure import ModalPacket
from cmr_kb.measure.extraction import extract_modes
from cmr_kb.measure.frf import estimate_frf
from cmr_kb.measure.simulate import TimeData
from cmr_kb.measure.subspace import extract_modes_time
from cmr_kb.structures.threads import with_single_blas_thread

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
        among the first NM.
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
