"""Time simulation of a plant, exact for the linear model.

With modal damping the plant's modes are independent: mode i obeys
eta_i'' + 2 zeta w_i eta_i' + w_i^2 eta_i = b_i f(t).  The outputs sum the
modes.  Modes above ``0.45 fs`` are left out.

What f(t) is between the samples decides what the sampled record measures.
Two force models:

``"band-limited"`` (the default): the force is the continuous signal the
    samples describe, band-limited to fs / 2 (a shaker's force as an
    acquisition with an anti-aliasing filter records it), switched on at t = 0
    on the structure at rest.  The samples are then the force's exact values,
    and the response is computed exactly at the sample instants: the periodic
    (record-length) band-limited solution from the DFT, eta_p(w_k) = b_i F_k /
    (w_i^2 - w_k^2 + 2 j zeta w_i w_k), plus the free response that cancels its
    state at t = 0 (rest).  An FRF estimated from these samples has no
    hold bias.
``"zero-order-hold"``: the force is held constant over each sample (a DAC's
    output).  Each mode is discretized exactly under the hold (the matrix
    exponential of the augmented 3 x 3 system) and filtered with
    ``scipy.signal.lfilter``.  The recorded samples are then not the force the
    structure saw: the held staircase carries sinc(f / fs) e^(-j pi f / fs) of
    each sampled line, so an FRF from the samples comes out low by sinc(f/fs)
    (0.876 at fs = 2.56 f: mode shapes scaled to unit modal mass at the driving
    point come out sqrt of that low) and delayed by half a sample.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Iterator, Literal

import numpy as np
import scipy.linalg
import scipy.signal

from cmr_kb.errors import ModelError
from cmr_kb.measure.plant import Plant
from cmr_kb.modal.plant_record import PlantRecord
from cmr_kb.structures.instruments import actuator_coefficients, sensor_coefficients, sensor_kind
from cmr_kb.structures.modal import solve_modes_below

__all__ = ["TimeData", "simulate_plant", "FORCE_MODELS"]

#: How the force behaves between its samples (see the module docstring).
FORCE_MODELS = ("band-limited", "zero-order-hold")


@dataclass(frozen=True)
class TimeData:
    """Sampled input and outputs of a test.

    Attributes
    ----------
    fs : float
        Sample rate [Hz].
    force : ndarray, shape (k,)
        The input force [N].
    responses : ndarray, shape (p, k)
        One row per sensor.
    sensors_x : tuple of float
        Sensor positions [m].
    sensor_kind : str
        "displacement", "velocity" or "acceleration".
    excitation_x : float
        Where the force acts [m].
    warnings : tuple of str
        What the test cannot measure (e.g. a sample rate too low for the modes J uses);
        not stored in files.
    plant : PlantRecord or None
        The simulated plant (frame, overrides, true values); None for a real test.
    """

    fs: float
    force: np.ndarray
    responses: np.ndarray
    sensors_x: tuple[float, ...]
    sensor_kind: str
    excitation_x: float
    warnings: tuple[str, ...] = ()
    plant: PlantRecord | None = None

    @property
    def t(self) -> np.ndarray:
        return np.arange(len(self.force)) / self.fs


def _zoh_mode(w: float, zeta: float, dt: float) -> tuple[np.ndarray, np.ndarray]:
    A = np.array([[0.0, 1.0, 0.0], [-w * w, -2 * zeta * w, 1.0], [0.0, 0.0, 0.0]])
    E = scipy.linalg.expm(A * dt)
    return E[:2, :2], E[:2, 2:]


def simulate_plant(
    plant: Plant,
    force: np.ndarray,
    fs: float,
    progress: Callable[[int, int], None] | None = None,
    force_model: Literal["band-limited", "zero-order-hold"] = "band-limited",
) -> TimeData:
    """Responses of the plant's sensors to ``force`` [N] sampled at ``fs`` [Hz].

    ``force_model``: what the force is between its samples, "band-limited" (the
    continuous force the samples describe) or "zero-order-hold" (held over each
    sample); see the module docstring.  ``progress(done, total)`` is called after
    each mode, for long runs.
    """
    if force_model not in FORCE_MODELS:
        raise ModelError(f"force_model must be one of {', '.join(FORCE_MODELS)}, not {force_model!r}")
    limit = 2 * np.pi * 0.45 * fs
    # Only the modes below the limit: on a fine mesh, all of them would cost the dense solve
    # of every DOF (47 s of CPU at 2000 elements) for the few that are kept.
    sol = plant._solution or solve_modes_below(plant.spec, limit)
    keep = np.nonzero(sol.omega < limit)[0]
    n = sol.omega.shape[0]
    b = actuator_coefficients(sol, plant.actuator, n)
    force = np.asarray(force, dtype=float)
    coefs = [sensor_coefficients(sol, s, n) for s in plant.sensors]
    zeta = plant.spec.damping_ratio
    modes = [(done, int(i)) for done, i in enumerate(keep, start=1)]
    if force_model == "zero-order-hold":
        out = _zoh_responses(sol.omega, b, coefs, zeta, force, fs, modes, progress)
    else:
        out = _band_limited_responses(sol.omega, b, coefs, zeta, force, fs, modes, progress)
    kind = sensor_kind(plant.sensors[0])
    excitation_x = getattr(plant.actuator, "x", getattr(plant.actuator, "x2", 0.0))
    return TimeData(fs, force, out, plant.sensors_x, kind, excitation_x, plant=plant.record())


def _driven_modes(
    modes: list[tuple[int, int]], b: np.ndarray, progress: Callable[[int, int], None] | None
) -> Iterator[int]:
    """The indices of ``modes`` ((count so far, mode index) pairs) that the force drives
    (b_i != 0), reporting ``progress`` for every mode as it comes, driven or not."""
    for done, i in modes:
        if progress is not None:
            progress(done, len(modes))
        if b[i] != 0:
            yield i


def _zoh_responses(
    omega: np.ndarray,
    b: np.ndarray,
    coefs: list[tuple[np.ndarray, int]],
    zeta: float,
    force: np.ndarray,
    fs: float,
    modes: list[tuple[int, int]],
    progress: Callable[[int, int], None] | None,
) -> np.ndarray:
    """Sensor responses, shape (p, k), to the force held over each sample (exact ZOH discretization)."""
    dt = 1.0 / fs
    out = np.zeros((len(coefs), len(force)))
    for i in _driven_modes(modes, b, progress):
        w = float(omega[i])
        Ad, Bd = _zoh_mode(w, zeta, dt)
        num, den = scipy.signal.ss2tf(Ad, Bd, np.eye(2), np.zeros((2, 1)))
        u = b[i] * force
        eta = scipy.signal.lfilter(num[0], den, u)
        eta_dot = scipy.signal.lfilter(num[1], den, u)
        derivatives = (eta, eta_dot, u - 2 * zeta * w * eta_dot - w * w * eta)
        for row, (c, order) in enumerate(coefs):
            out[row] += c[i] * derivatives[order]
    return out


def _first_sample(spectrum: np.ndarray, n: int) -> float:
    """x[0] of ``numpy.fft.irfft(spectrum, n)`` without the transform (the mean of the real series)."""
    total = spectrum[0].real + 2 * spectrum[1:].real.sum()
    if n % 2 == 0:  # the Nyquist line counts once
        total -= spectrum[-1].real
    return float(total / n)


def _add_rigid_body_mode(
    spectra: np.ndarray,
    free: np.ndarray,
    b: float,
    F: np.ndarray,
    w_line: np.ndarray,
    powers: tuple[np.ndarray, ...],
    coefs: list[tuple[float, int]],
    t: np.ndarray,
) -> None:
    """A rigid-body mode, eta'' = b f(t), from rest, into ``spectra`` and ``free`` (in place).

    The force's mean f0 (its DC line) gives b f0 t^2 / 2; the rest has the periodic
    solution -b F_k / w_k^2; the free response A + B t cancels its state at t = 0.
    """
    k = len(t)
    eta_line = np.zeros_like(F)
    eta_line[1:] = -b * F[1:] / w_line[1:] ** 2
    f0 = float(F[0].real) / k
    eta0 = -_first_sample(eta_line, k)
    deta0 = -_first_sample(powers[1] * eta_line, k)
    derivatives = (b * f0 * t * t / 2 + eta0 + deta0 * t, b * f0 * t + deta0, np.full(k, b * f0))
    for row, (c, order) in enumerate(coefs):
        if c != 0:
            spectra[row] += c * powers[order] * eta_line
            free[row] += c * derivatives[order]


def _band_limited_responses(
    omega: np.ndarray,
    b: np.ndarray,
    coefs: list[tuple[np.ndarray, int]],
    zeta: float,
    force: np.ndarray,
    fs: float,
    modes: list[tuple[int, int]],
    progress: Callable[[int, int], None] | None,
) -> np.ndarray:
    """Sensor responses, shape (p, k), to the band-limited force of these samples, from rest at t = 0.

    Per mode: the periodic solution of the record-length band-limited force from its
    DFT (exact at every line, as the force is a finite sum of lines), and the free
    response e^(-sigma t) (A cos w_d t + B sin w_d t) that starts from minus its
    state at t = 0, so that the sum starts at rest.  The sensors see
    sum_i c_i d^k/dt^k eta_i; the periodic parts are summed per sensor in the
    frequency domain (one inverse transform per sensor).
    """
    k = len(force)
    w_line = 2 * np.pi * np.fft.rfftfreq(k, 1.0 / fs)
    F = np.fft.rfft(force)
    t = np.arange(k) / fs
    spectra = np.zeros((len(coefs), len(w_line)), dtype=complex)
    free = np.zeros((len(coefs), k))
    jw = 1j * w_line
    powers = (np.ones_like(jw), jw, jw * jw)  # d^k/dt^k on a line
    for i in _driven_modes(modes, b, progress):
        w = float(omega[i])
        if w == 0:
            _add_rigid_body_mode(spectra, free, b[i], F, w_line, powers, [(c[i], order) for c, order in coefs], t)
            continue
        den = w * w - w_line**2 + 2j * zeta * w * w_line
        if np.any(den == 0):  # an undamped mode exactly on a line has no periodic solution
            raise ModelError(
                f"an undamped mode at {w / (2 * np.pi):g} Hz lies exactly on a line of the "
                f"record ({k} samples at {fs:g} Hz); change the duration by a sample"
            )
        eta_line = b[i] * F / den
        for row, (c, order) in enumerate(coefs):
            if c[i] != 0:
                spectra[row] += c[i] * powers[order] * eta_line
        # The free response that brings the periodic solution to rest at t = 0.
        eta0 = -_first_sample(eta_line, k)
        deta0 = -_first_sample(jw * eta_line, k)
        sigma = zeta * w
        wd = w * np.sqrt(1 - zeta * zeta)
        # Beyond 40 time constants e^(-sigma t) < 4e-18: the free response is gone.
        end = k if sigma == 0 else min(k, int(np.ceil(40.0 / sigma * fs)) + 1)
        tt = t[:end]
        decay = np.exp(-sigma * tt)
        cos, sin = np.cos(wd * tt), np.sin(wd * tt)
        B = (deta0 + sigma * eta0) / wd
        eta = decay * (eta0 * cos + B * sin)
        eta_dot = decay * ((B * wd - sigma * eta0) * cos - (eta0 * wd + sigma * B) * sin)
        derivatives = (eta, eta_dot, -2 * zeta * w * eta_dot - w * w * eta)
        for row, (c, order) in enumerate(coefs):
            if c[i] != 0:
                free[row, :end] += c[i] * derivatives[order]
    return np.fft.irfft(spectra, k, axis=1) + free
