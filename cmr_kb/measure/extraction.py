"""Modal extraction from FRFs: peak picking and a local single-mode fit around each peak.

Peaks of the sensor-summed |H|^2 of the FRFs as measured locate the modes.
For exponentially windowed (impulse) FRFs the window's decay rate comes off
each fitted pole (:func:`cmr_kb.measure.frf.remove_window_decay`).
Around each peak, every sensor's FRF, turned into a receptance (displacement
per force), is fitted jointly with one mode and a residual constant,

    H_s(w) = A_s / (w_r^2 - w^2 + 2 j zeta w_r w) + C_s + D_s (w / w_r)^2,

with w_r and zeta shared by all sensors; C_s + D_s (w / w_r)^2 stands for the
other modes over the window.  For fixed (w_r, zeta) the residues A_s, C_s and
D_s follow by linear least squares, so only the two modal parameters
are searched (variable projection).  This is the least-squares form of the
classical circle fit: near resonance each mode traces a circle in the Nyquist
plane, and the fit finds it from all sensors at once.

The residues of a proportionally damped structure are real up to noise: the
real normal mode is the residue vector rotated to its principal phase.  With a
sensor at the excitation point (the driving point) A_aa = phi_a^2 scales the
mode to unit modal mass; otherwise shapes are scaled to unit length.  Quality
indicators: the mode phase collinearity (MPC, 1 for a real mode) and the
largest MAC against the other extracted modes.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import scipy.optimize
import scipy.signal

from cmr_kb.errors import ModelError
from cmr_kb.measure.frf import FRFData, remove_window_decay, resolution_warning, window_warning
from cmr_kb.modal.packet import ModalPacket
from cmr_kb.modal.plant_record import PlantRecord
from cmr_kb.structures.mac import mac_matrix

__all__ = ["ExtractedMode", "ModalExtraction", "StabilizationDiagram", "extract_modes", "real_normal_mode"]


@dataclass(frozen=True)
class StabilizationDiagram:
    """Poles per model order: rows of (order, frequency [Hz], damping, stable)."""

    rows: tuple[tuple[int, float, float, bool], ...]

    def at_order(self, order: int) -> list[tuple[float, float, bool]]:
        return [(f, z, s) for o, f, z, s in self.rows if o == order]


@dataclass(frozen=True)
class ExtractedMode:
    """One mode found in the FRFs: frequency [Hz], damping ratio, real shape, quality."""

    frequency_hz: float
    damping: float
    shape: np.ndarray
    mpc: float
    coherence: float


@dataclass
class ModalExtraction:
    """The extracted modes, the packet built from them, and warnings."""

    modes: list[ExtractedMode]
    sensors_x: tuple[float, ...]
    warnings: list[str] = field(default_factory=list)
    stabilization: StabilizationDiagram | None = None  # the stabilization diagram of LSCF, ERA or SSI
    plant: PlantRecord | None = None  # the simulated plant the FRFs came from, when known
    driving_point_x: float | None = None  # where the measured force acted [m]
    mass_scaled: bool = False  # shapes at unit modal mass (a measured force and a driving-point sensor)
    method: str = "circle"  # the extraction method, recorded with the scaling

    @property
    def neighbour_mac(self) -> list[float]:
        """Per mode, the largest MAC against another extracted mode (near 1: the same mode twice)."""
        if len(self.modes) < 2:
            return [0.0] * len(self.modes)
        M = mac_matrix(np.array([m.shape for m in self.modes]), np.array([m.shape for m in self.modes]))
        np.fill_diagonal(M, 0.0)
        return [float(v) for v in M.max(axis=1)]

    def packet(self, n_modes: int | None = None, source: str = "") -> ModalPacket:
        """A modal packet of the first ``n_modes`` modes."""
        modes = self.modes[:n_modes] if n_modes else self.modes
        if not modes:
            raise ModelError("no modes were found in the FRFs")
        omega = np.array([2 * np.pi * m.frequency_hz for m in modes])
        packet = ModalPacket.from_response(
            omega, np.array([m.shape for m in modes]), self.sensors_x, np.array([m.damping for m in modes]), source
        )
        coherence = min(m.coherence for m in modes)
        return ModalPacket(
            packet.omega,
            packet.damping,
            packet.sensors_x,
            packet.shapes,
            packet.source,
            coherence=None if np.isnan(coherence) else float(coherence),
            plant=self.plant,
            driving_point_x=self.driving_point_x,
            scaling=self.scaling,
            scaling_method=self.scaling_method,
        )

    @property
    def scaling(self) -> str:
        """The packet's ``scaling``: "unit_modal_mass" or "unit_length"."""
        return "unit_modal_mass" if self.mass_scaled else "unit_length"

    @property
    def scaling_method(self) -> str:
        """How the shapes were scaled, in words, for the packet's ``scaling_method``."""
        x = self.driving_point_x
        if self.mass_scaled:
            return (
                f"{self.method}: residues A_aa = phi_a^2 of the sensor at the driving point x = {x:g} m, "
                "per unit measured force"
            )
        if x is None:
            return f"{self.method}: no measured force, shapes scaled to unit length"
        return f"{self.method}: no sensor at the driving point x = {x:g} m, shapes scaled to unit length"


def real_normal_mode(
    residues: np.ndarray, sensors_x: tuple[float, ...], excitation_x: float
) -> tuple[np.ndarray, float]:
    """The real normal mode in one mode's complex residues, and their phase collinearity.

    Parameters
    ----------
    residues : ndarray of complex, shape (n_sensors,)
        The mode's residue per sensor (any common complex factor).
    sensors_x : tuple of float
        Sensor positions [m], in the order of ``residues``.
    excitation_x : float
        The excitation position [m].

    Returns
    -------
    shape : ndarray of float
        The residues rotated by their principal phase theta = arg(sum A^2) / 2, real
        part; with a sensor at the excitation point (driving point) A_aa = phi_a^2, so
        the shape is divided by sqrt|A_aa| (unit modal mass) and signed to make the
        driving-point entry positive; otherwise scaled to unit length.
    mpc : float
        The mode phase collinearity |sum A^2| / sum |A|^2: 1 for residues that share
        one phase (a real mode), lower the more they scatter.
    """
    squares = np.sum(residues**2)
    theta = 0.5 * np.angle(squares)
    shape = (residues * np.exp(-1j * theta)).real
    mpc = float(np.abs(squares) / max(np.sum(np.abs(residues) ** 2), 1e-300))
    if excitation_x in sensors_x:
        a = sensors_x.index(excitation_x)
        shape = shape / (np.sqrt(abs(shape[a])) or 1.0) * np.sign(shape[a] or 1.0)
    else:
        shape = shape / (np.linalg.norm(shape) or 1.0)
    return shape, mpc


def _fit_mode(w: np.ndarray, H: np.ndarray, w0: float, zeta0: float) -> tuple[float, float, np.ndarray, float]:
    """Variable-projection fit of one mode + constant on a window; returns w_r, zeta, residues, cost."""

    def solve(params: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        wr, z = params
        # One mode, and the other modes as a residual C + D (w / w_r)^2 over the window.
        basis = np.stack(
            [1.0 / (wr**2 - w**2 + 2j * z * wr * w), np.ones_like(w, dtype=complex), (w / wr) ** 2 + 0j], axis=1
        )
        coef, *_ = np.linalg.lstsq(basis, H.T, rcond=None)  # (3, p)
        return coef, H.T - basis @ coef

    def residual(params: np.ndarray) -> np.ndarray:
        _, r = solve(params)
        return np.concatenate([r.real.ravel(), r.imag.ravel()]) / max(np.abs(H).max(), 1e-300)

    lo = [w.min(), 1e-5]
    hi = [w.max(), 0.5]
    x0 = [min(max(w0, lo[0] * 1.0001), hi[0] * 0.9999), min(max(zeta0, 2e-5), 0.4)]
    res = scipy.optimize.least_squares(
        residual, x0, bounds=(lo, hi), x_scale=[w0 * 0.01, zeta0], xtol=1e-12, ftol=1e-12
    )
    coef, _ = solve(res.x)
    return float(res.x[0]), float(res.x[1]), coef[0], float(res.cost)


def extract_modes(
    frf: FRFData,
    fmin: float | None = None,
    fmax: float | None = None,
    max_modes: int = 12,
    prominence: float = 0.5,
    min_coherence: float = 0.6,
    min_mpc: float = 0.8,
) -> ModalExtraction:
    """Find the modes in a set of FRFs.

    Parameters
    ----------
    frf : FRFData
        FRFs of all sensors to one input.
    fmin, fmax : float, optional
        Band [Hz] (default: above the first few bins, up to the last bin).
    max_modes : int
        Most modes to return, lowest first.
    prominence : float
        Peak prominence in decades of the summed |H|^2.
    min_coherence : float
        A peak counts only where the sensor-mean coherence reaches this:
        where the response is buried in noise, H1 fluctuates by decades and
        makes false peaks.
    min_mpc : float
        A fitted mode whose residues are far from collinear (MPC below this)
        is not a normal mode of the structure; it is discarded with a warning.
    """
    R = frf.receptance()
    f = frf.f
    lo = fmin if fmin is not None else 4 * frf.df
    hi = fmax if fmax is not None else f[-1]
    band = np.nonzero((f >= lo) & (f <= hi))[0]
    if band.size < 8:
        raise ModelError(f"the band {lo:g}-{hi:g} Hz holds fewer than 8 frequency lines")
    # Peaks are picked on the FRFs as measured: turning accelerances into
    # receptances divides by w^2 and lifts the low-frequency noise into peaks.
    H = frf.H
    power = np.sum(np.abs(H[:, band]) ** 2, axis=0)
    level = np.log10(power + 1e-300 * power.max())
    peaks, _ = scipy.signal.find_peaks(level, prominence=prominence)
    # The sensor-mean coherence: the maximum, or a power-weighted mean, let the
    # spikes of noisy coherence estimates through as false peaks.
    mean_coherence = frf.coherence[:, band].mean(axis=0)
    peaks = peaks[mean_coherence[peaks] >= min_coherence]
    modes: list[ExtractedMode] = []
    warnings: list[str] = []
    w_all = 2 * np.pi * f
    for p in band[peaks]:
        if len(modes) >= max_modes:
            break
        half = power[p - band[0]] / 2
        # Half-power width of the peak, for the starting damping and the fit window.
        left = p
        while left > band[0] and np.sum(np.abs(H[:, left]) ** 2) > half:
            left -= 1
        right = p
        while right < band[-1] and np.sum(np.abs(H[:, right]) ** 2) > half:
            right += 1
        width = max(f[right] - f[left], 2 * frf.df)
        zeta0 = max(width / (2 * f[p]), 1e-4)
        span = max(3 * width, 6 * frf.df)
        win = np.nonzero((f >= f[p] - span) & (f <= f[p] + span) & (f > 0))[0]
        wr, zeta, A, _ = _fit_mode(w_all[win], R[:, win], w_all[p], zeta0)
        shape, mpc = real_normal_mode(A, frf.sensors_x, frf.excitation_x)
        if mpc < min_mpc:
            warnings.append(
                f"discarded a peak at {wr / (2 * np.pi):.4g} Hz: its residues are complex "
                f"(MPC {mpc:.2f} < {min_mpc:g}), not a normal mode"
            )
            continue
        # Coherence at the resonance line, the sensor mean: anti-resonances in the
        # window have low coherence by nature and say nothing about the mode.
        coh = float(frf.coherence[:, p].mean())
        if frf.window_decay > 0:  # the exponential window's damping comes off the pole
            message = window_warning(wr / (2 * np.pi), zeta, frf.window_decay)
            if message:
                warnings.append(message)
            wr, zeta = remove_window_decay(wr, zeta, frf.window_decay)
        modes.append(ExtractedMode(wr / (2 * np.pi), zeta, shape, mpc, coh))
        message = resolution_warning(frf.df, wr / (2 * np.pi), zeta, frf.transient, frf.window)
        if message and not any(w.startswith("frequency resolution") for w in warnings):
            warnings.append(message)
    return ModalExtraction(
        modes,
        frf.sensors_x,
        warnings,
        plant=frf.plant,
        driving_point_x=frf.excitation_x,
        mass_scaled=frf.excitation_x in frf.sensors_x,
        method="circle",
    )
