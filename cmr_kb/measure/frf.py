"""FRF estimation from input and output signals: H1, H2 and coherence (Eq. 1).

With S_xy = E[X* Y] (``scipy.signal.csd(x, y)``), for input force f and
response y:

    H1 = S_fy / S_ff        (unbiased by output noise)
    H2 = S_yy / S_yf        (unbiased by input noise)
    gamma^2 = |S_fy|^2 / (S_ff S_yy)

Welch averaging with a Hann window for steady excitation.  The resolution
check warns when the frequency step is coarser than 0.2 x the half-power
bandwidth 2 zeta f of a mode: with a Hann window and a step near the bandwidth
the H1 peak comes out ~30% low and the fitted damping ~30% high.

Impulse (hammer) records are transients: under Welch's Hann window the rising
edge of each segment hides the decay, and damping comes out LOW (0.0028 for a
plant at 0.01).  They are processed whole instead: a force window keeps the
pulse and zeroes the rest of the force channel (its noise), and an exponential
window w(t) = exp(-d t), t from the hit, makes the response decay within the
record, so the transform has no leakage.  The window multiplies every mode
exp(lambda t) by exp(-d t): each pole moves left by d, lambda' = lambda - d,
with the damped frequency unchanged and the residues untouched.  The fitted
poles are corrected exactly by :func:`remove_window_decay`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.fft
import scipy.signal
from numpy.lib.stride_tricks import sliding_window_view

from cmr_kb.errors import ModelError
from cmr_kb.measure.simulate import TimeData
from cmr_kb.modal.plant_record import PlantRecord
from cmr_kb.structures.instruments import SENSOR_DERIVATIVE

__all__ = [
    "FRFData",
    "estimate_frf",
    "fast_segment_length",
    "resolution_warning",
    "is_impulse_record",
    "remove_window_decay",
    "window_warning",
    "WINDOWS",
]

WINDOWS = ("hann", "exponential")


# Its docstring repeats TimeData's (simulate.py) for the fields both measurements carry: text, not logic.
@dataclass(frozen=True)
class FRFData:
    """FRFs of every sensor to one input.

    Attributes
    ----------
    f : ndarray, shape (k,)
        Frequencies [Hz].
    H : ndarray, shape (p, k)
        Complex FRFs, response per unit force.
    coherence : ndarray, shape (p, k)
        Ordinary coherence.
    sensors_x : tuple of float
        Sensor positions [m].
    sensor_kind : str
        "displacement", "velocity" or "acceleration".
    excitation_x : float
        Where the force acts [m].
    estimator : str
        "H1" or "H2".
    window : str
        The response window: "hann" (Welch averaging) or "exponential" (an impulse record).
    window_decay : float
        d [1/s], the decay rate the exponential window added to every pole (0 for Hann).
    transient : bool
        The force was a pulse (an impulse record), whatever the window.
    plant : PlantRecord or None
        The simulated plant the test came from, when known.
    """

    f: np.ndarray
    H: np.ndarray
    coherence: np.ndarray
    sensors_x: tuple[float, ...]
    sensor_kind: str
    excitation_x: float
    estimator: str = "H1"
    window: str = "hann"
    window_decay: float = 0.0
    transient: bool = False
    plant: PlantRecord | None = None

    @property
    def df(self) -> float:
        return float(self.f[1] - self.f[0])

    @property
    def derivative_order(self) -> int:
        """k, the time derivative the sensors measure: H = (j w)^k times the receptance."""
        return SENSOR_DERIVATIVE[self.sensor_kind]

    def receptance(self) -> np.ndarray:
        """The FRFs converted to displacement per force, H / (j w)^k."""
        jw = 2j * np.pi * self.f
        order = self.derivative_order
        with np.errstate(divide="ignore", invalid="ignore"):
            out = self.H / jw[None, :] ** order
        out[:, self.f == 0] = 0
        return out


def is_impulse_record(force: np.ndarray) -> bool:
    """True when 95% of the force's energy lies in at most 1% of the samples: a hammer blow.

    The largest 1% of the squared samples are found by a partition, not a sort
    (the sort was a tenth of the FRF estimation of a long record).
    """
    energy = np.asarray(force, dtype=float) ** 2
    total = energy.sum()
    if total == 0:
        return False
    most = int(max(0.01 * len(energy), 1))  # the most samples a blow may take
    largest = np.partition(energy, len(energy) - most)[len(energy) - most :]
    return bool(largest.sum() >= 0.95 * total)


def _hits(force: np.ndarray) -> list[int]:
    """Sample indices of the hammer blows: local peaks of |force| above half the largest."""
    a = np.abs(force)
    above = np.nonzero(a >= 0.5 * a.max())[0]
    hits: list[int] = []
    for k in above:
        if hits and k - hits[-1] <= 8:  # the same pulse
            if a[k] > a[hits[-1]]:
                hits[-1] = int(k)
            continue
        hits.append(int(k))
    return hits


def _impulse_frf(data: TimeData, estimator: str, end_level: float) -> FRFData:
    """FRFs of an impulse record: per blow, a force window and an exponential window; H1 over the blows.

    The record is cut into blocks of equal length starting at each blow (the shortest
    spacing); with two blows or more the coherence is estimated as usual, with one it is
    1 by construction and says nothing.
    """
    force = np.asarray(data.force, dtype=float)
    n = len(force)
    hits = _hits(force)
    spacing = np.diff(hits + [n])
    block = int(spacing.min())
    if block < 16:
        raise ModelError("the blows of the impulse record are fewer than 16 samples apart")
    t = np.arange(block) / data.fs
    decay = np.log(1 / end_level) / t[-1]  # the window falls to end_level at the end of each block
    exp_window = np.exp(-decay * t)
    S_ff: float | np.ndarray = 0.0  # the force's auto-spectrum, summed over the hits
    S_fy = np.zeros((data.responses.shape[0], block // 2 + 1), dtype=complex)
    S_yy = np.zeros(S_fy.shape)
    for start in hits:
        f = force[start : start + block]
        y = data.responses[:, start : start + block]
        # The pulse: samples from the blow above 5% of it, and as many again after;
        # the force channel holds only noise elsewhere.
        above = np.abs(f) >= 0.05 * abs(f[0])
        width = 1
        while width < block and above[width]:
            width += 1
        force_window = np.zeros(block)
        force_window[: min(2 * width + 1, block)] = 1.0
        F = np.fft.rfft(f * force_window * exp_window)
        Y = np.fft.rfft(y * exp_window[None, :], axis=1)
        S_ff = S_ff + np.abs(F) ** 2
        S_fy += np.conj(F)[None, :] * Y
        S_yy += np.abs(Y) ** 2
    if np.max(S_ff) == 0:
        raise ModelError("the force signal is zero")
    with np.errstate(divide="ignore", invalid="ignore"):
        H = S_fy / S_ff if estimator == "H1" else S_yy / np.conj(S_fy)
        coh = np.abs(S_fy) ** 2 / (S_ff * S_yy) if len(hits) > 1 else np.ones(S_fy.shape)
    freq = np.fft.rfftfreq(block, 1 / data.fs)
    return FRFData(
        freq,
        np.nan_to_num(H),
        np.nan_to_num(coh),
        data.sensors_x,
        data.sensor_kind,
        data.excitation_x,
        estimator,
        window="exponential",
        window_decay=float(decay),
        transient=True,
        plant=data.plant,
    )


def fast_segment_length(target: int) -> int:
    """The largest segment length <= ``target`` whose prime factors are 2, 3 and 5 only.

    An FFT of a length with a large prime factor is slower: the FRFs of
    benchmarks/measure.py took 1.4-1.6x longer at 13333 = 67 x 199 than at
    13122 = 2 x 3^8.  Rounding down keeps at least the Welch averages
    ``target`` gives.  5-smooth numbers lie within
    a few percent of each other from 100 on, so the scan is short.
    """
    k = int(target)
    while k > 1 and scipy.fft.next_fast_len(k, real=True) != k:
        k -= 1
    return max(k, 1)


#: Segment transforms held at once by :func:`_welch_spectra` [bytes].
_BATCH_BYTES = 256 * 2**20


def _welch_spectra(
    force: np.ndarray, responses: np.ndarray, nperseg: int, window: str
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Welch auto- and cross-spectra from one short-time FFT of all channels.

    The segments are those of ``scipy.signal.csd`` / ``welch`` with their
    defaults (50% overlap, the segments that fit whole, each segment's mean
    removed before the window): one real FFT of every segment of the stacked
    force and responses replaces the 2p + 1 transforms of the force that p
    calls of ``csd`` and ``welch`` repeat.  The segments are strided views of
    the record (numpy's sliding_window_view), detrended and windowed in one
    array per batch of channels.  The spectra are returned unscaled (sums over
    segments): H1, H2 and the coherence are ratios, in which the density
    scaling and the one-sided doubling cancel.

    Returns
    -------
    S_ff : ndarray, shape (k,)
    S_fy, S_yy : ndarray, shape (p, k)
        sum over segments of |F|^2, conj(F) Y and |Y|^2.
    """
    win = scipy.signal.get_window(window, nperseg)
    hop = nperseg - nperseg // 2

    def transform(channels: np.ndarray) -> np.ndarray:
        segments = sliding_window_view(channels, nperseg, axis=-1)[:, ::hop]  # (channels, segments, nperseg)
        detrended = segments - segments.mean(axis=-1, keepdims=True)
        detrended *= win
        return scipy.fft.rfft(detrended, axis=-1)

    F = transform(force[None, :])[0]
    S_ff = np.sum(np.abs(F) ** 2, axis=0)
    p = responses.shape[0]
    S_fy = np.empty((p, F.shape[1]), dtype=complex)
    S_yy = np.empty((p, F.shape[1]))
    # Channels in batches of about _BATCH_BYTES of segments, so a long record's
    # transforms never take much more memory than the record.
    batch = max(1, int(_BATCH_BYTES // (16 * F.size)))
    for start in range(0, p, batch):
        Y = transform(responses[start : start + batch])
        S_fy[start : start + batch] = np.sum(np.conj(F)[None, :, :] * Y, axis=1)
        S_yy[start : start + batch] = np.sum(np.abs(Y) ** 2, axis=1)
    return S_ff, S_fy, S_yy


def estimate_frf(
    data: TimeData,
    estimator: str = "H1",
    nperseg: int | None = None,
    window: str | None = None,
    end_level: float = 0.01,
) -> FRFData:
    """Estimate the FRFs of a test: Welch averaging, or for an impulse record the exponential window.

    Parameters
    ----------
    data : TimeData
        Force and responses.
    estimator : {"H1", "H2"}
        H1 when output noise dominates, H2 when input noise does.
    nperseg : int, optional
        Samples per Welch segment (default: about an eighth of the record, rounded down
        to a length of prime factors 2, 3 and 5 by :func:`fast_segment_length`; 50% overlap).
    window : str, optional
        "exponential": the whole record, a force window and an exponential
        response window (for impulse records; ``nperseg`` is not used);
        "hann" or another scipy.signal window name: Welch averaging.  Default:
        "exponential" when the force is a pulse (:func:`is_impulse_record`),
        else "hann".
    end_level : float
        The exponential window's value at the end of the record (0 < end_level < 1).
    """
    if estimator not in ("H1", "H2"):
        raise ModelError(f"estimator must be H1 or H2, not {estimator!r}")
    f_in = np.asarray(data.force, dtype=float)
    if not np.all(np.isfinite(f_in)) or not np.all(np.isfinite(data.responses)):
        raise ModelError("the time data hold NaN or infinite samples")
    n = len(f_in)
    transient = is_impulse_record(f_in)
    window = window or ("exponential" if transient else "hann")
    if window == "exponential":
        if not 0 < end_level < 1:
            raise ModelError(f"end_level must be between 0 and 1, not {end_level:g}")
        return _impulse_frf(data, estimator, end_level)
    nperseg = nperseg or fast_segment_length(max(64, n // 8))
    if nperseg > n:
        raise ModelError(f"nperseg = {nperseg} is longer than the record ({n} samples)")
    S_ff, S_fy, S_yy = _welch_spectra(f_in, np.asarray(data.responses, dtype=float), nperseg, window)
    if np.max(S_ff) == 0:
        raise ModelError("the force signal is zero")
    freq = scipy.fft.rfftfreq(nperseg, 1 / data.fs)
    with np.errstate(divide="ignore", invalid="ignore"):
        H = S_fy / S_ff if estimator == "H1" else S_yy / np.conj(S_fy)
        coh = np.abs(S_fy) ** 2 / (S_ff * S_yy)
    return FRFData(
        freq,
        H,
        np.nan_to_num(coh),
        data.sensors_x,
        data.sensor_kind,
        data.excitation_x,
        estimator,
        window=window,
        transient=transient,
        plant=data.plant,
    )


def resolution_warning(
    df: float, frequency_hz: float, damping: float, transient: bool = False, window: str = "hann"
) -> str | None:
    """A warning when the step df [Hz] is coarser than 0.2 x the half-power bandwidth of a mode.

    The bias has a direction: for steady excitation under Welch's Hann window the
    peak is smeared and damping comes out high; for a transient (an impulse record)
    under the Hann window the rising window edge hides the decay and damping comes
    out low.  An exponentially windowed record has no leakage: no warning (see
    :func:`window_warning`).
    """
    if window == "exponential":
        return None
    bandwidth = 2 * damping * frequency_hz
    if df > 0.2 * bandwidth:
        head = (
            f"frequency resolution {df:.4g} Hz is coarser than 0.2 x the half-power bandwidth "
            f"{bandwidth:.4g} Hz of the mode at {frequency_hz:.4g} Hz: damping will be "
        )
        if transient:
            return head + (
                "underestimated: the Hann window's rising edge hides the decay of a transient; "
                "use the exponential window (the default for impulse records)"
            )
        # A fitted damping of 0 has no bandwidth to resolve: no segment length helps.
        hint = f"; use segments of at least {5 / bandwidth:.3g} s" if bandwidth > 0 else ""
        return head + "overestimated" + hint
    return None


def remove_window_decay(omega: float, zeta: float, decay: float) -> tuple[float, float]:
    """The pole before the exponential window: (w_r [rad/s], zeta) from the fitted ones.

    The window moves the pole lambda = -zeta w_r + j w_d to lambda - d: the decay
    rate sigma = zeta w_r loses d, the damped frequency w_d stays.  A zero or
    negative sigma (the window's decay swamped the mode's) gives zeta = 0.
    """
    sigma = zeta * omega - decay
    wd = omega * np.sqrt(max(1 - zeta * zeta, 0.0))
    sigma = max(sigma, 0.0)
    w = float(np.hypot(sigma, wd))
    return w, float(sigma / w) if w > 0 else 0.0


def window_warning(frequency_hz: float, fitted_damping: float, decay: float) -> str | None:
    """A warning when the exponential window's damping, d / w, exceeds 3 x the mode's own.

    The corrected damping is then a small difference of large numbers, sensitive to noise.
    """
    w = 2 * np.pi * frequency_hz
    added = decay / w
    own = fitted_damping - added
    if added <= 3 * own:
        return None
    advice = (
        f"record at least {np.log(100) / (3 * own * w):.3g} s per blow"
        if own > 0
        else "the mode's decay is lost in the window's; record longer"
    )
    return (
        f"the exponential window added damping {added:.3g} to the mode at {frequency_hz:.4g} Hz, more "
        f"than 3 x its own ({max(own, 0.0):.3g}): the corrected damping is uncertain; {advice}"
    )
