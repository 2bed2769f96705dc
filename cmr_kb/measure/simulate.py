"""Time simulation of a plant, exact for the linear model.

With modal damping the plant's modes are independent: mode i obeys
eta_i'' + 2 zeta w_i eta_i' + w_i^2 eta_i = b_i f(t).  Each is discretized
exactly under a zero-order hold on the input (the matrix exponential of the
augmented 3 x 3 system), and filtered with ``scipy.signal.lfilter``.  The
outputs sum the modes.  Modes above ``0.45 fs`` are left out, as an ideal
anti-aliasing filter in the acquisition would remove them.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np
import scipy.linalg
import scipy.signal

from cmr_kb.measure.plant import Plant
from cmr_kb.structures.instruments import actuator_coefficients, sensor_coefficients, sensor_kind

__all__ = ["TimeData", "simulate_plant"]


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
    """

    fs: float
    force: np.ndarray
    responses: np.ndarray
    sensors_x: tuple[float, ...]
    sensor_kind: str
    excitation_x: float
    warnings: tuple[str, ...] = ()

    @property
    def t(self) -> np.ndarray:
        return np.arange(len(self.force)) / self.fs


def _zoh_mode(w: float, zeta: float, dt: float) -> tuple[np.ndarray, np.ndarray]:
    A = np.array([[0.0, 1.0, 0.0], [-w * w, -2 * zeta * w, 1.0], [0.0, 0.0, 0.0]])
    E = scipy.linalg.expm(A * dt)
    return E[:2, :2], E[:2, 2:]


def simulate_plant(plant: Plant, force: np.ndarray, fs: float,
                   progress: Callable[[int, int], None] | None = None) -> TimeData:
    """Responses of the plant's sensors to ``force`` [N] sampled at ``fs`` [Hz].

    ``progress(done, total)`` is called after each mode, for long runs.
    """
    sol = plant.solution
    dt = 1.0 / fs
    keep = np.nonzero(sol.omega < 2 * np.pi * 0.45 * fs)[0]
    n = sol.omega.shape[0]
    b = actuator_coefficients(sol, plant.actuator, n)
    force = np.asarray(force, dtype=float)
    out = np.zeros((len(plant.sensors), len(force)))
    coefs = [sensor_coefficients(sol, s, n) for s in plant.sensors]
    zeta = plant.spec.damping_ratio
    for done, i in enumerate(keep, start=1):
        if progress is not None:
            progress(done, len(keep))
        if b[i] == 0:
            continue
        w = float(sol.omega[i])
        Ad, Bd = _zoh_mode(w, zeta, dt)
        num, den = scipy.signal.ss2tf(Ad, Bd, np.eye(2), np.zeros((2, 1)))
        u = b[i] * force
        eta = scipy.signal.lfilter(num[0], den, u)
        eta_dot = scipy.signal.lfilter(num[1], den, u)
        derivatives = (eta, eta_dot, u - 2 * zeta * w * eta_dot - w * w * eta)
        for row, (c, order) in enumerate(coefs):
            out[row] += c[i] * derivatives[order]
    kind = sensor_kind(plant.sensors[0])
    excitation_x = getattr(plant.actuator, "x", getattr(plant.actuator, "x2", 0.0))
    return TimeData(fs, force, out, plant.sensors_x, kind, excitation_x)
