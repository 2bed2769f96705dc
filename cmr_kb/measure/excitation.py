"""Excitation signals and measurement noise, reproducible from a seed."""

from __future__ import annotations

import numpy as np

from cmr_kb.errors import ModelError

__all__ = ["excitation", "add_noise", "EXCITATIONS"]

EXCITATIONS = ("impulse", "random", "burst", "sweep")


def excitation(
    kind: str,
    fs: float,
    duration: float,
    band: tuple[float, float] | None = None,
    seed: int | np.random.SeedSequence = 0,
    amplitude: float = 1.0,
    hits: int = 1,
) -> np.ndarray:
    """A force signal [N] sampled at ``fs`` [Hz] for ``duration`` [s].

    ``seed`` is an integer or a ``numpy.random.SeedSequence`` (one spawned stream of a test).

    ``impulse``: ``hits`` hammer blows, each a half-sine of 3 samples, at the starts
    of equal blocks (t = 0 for one).
    ``random``: white Gaussian noise of RMS ``amplitude``.
    ``burst``: random noise during the first 60% of each of 8 equal blocks, zero after
    (so each block's response decays within it).
    ``sweep``: a linear chirp over ``band`` (default 0.5 Hz to 0.4 fs).
    """
    n = int(round(fs * duration))
    if n < 16:
        raise ModelError("duration * fs must give at least 16 samples")
    rng = np.random.default_rng(seed)
    t = np.arange(n) / fs
    if kind == "impulse":
        if not 1 <= hits <= n // 16:
            raise ModelError(f"hits must be between 1 and {n // 16} for {n} samples, not {hits}")
        f = np.zeros(n)
        for start in range(0, hits * (n // hits), n // hits):
            f[start : start + 3] = amplitude * np.sin(np.pi * (np.arange(3) + 0.5) / 3)
        return f
    if kind == "random":
        return amplitude * rng.standard_normal(n)
    if kind == "burst":
        f = amplitude * rng.standard_normal(n)
        block = n // 8
        on = (np.arange(n) % block) < 0.6 * block
        return np.where(on, f, 0.0)
    if kind == "sweep":
        lo, hi = band if band is not None else (0.5, 0.4 * fs)
        phase = 2 * np.pi * (lo * t + 0.5 * (hi - lo) / duration * t**2)
        return amplitude * np.sin(phase)
    raise ModelError(f"unknown excitation {kind!r}; choose one of {', '.join(EXCITATIONS)}")


def add_noise(signals: np.ndarray, level: float, rng: np.random.Generator) -> np.ndarray:
    """Add Gaussian noise of ``level`` times each channel's RMS to the rows of ``signals``."""
    signals = np.atleast_2d(signals)
    if level <= 0:
        return signals.copy()
    rms = np.sqrt(np.mean(signals**2, axis=1, keepdims=True))
    return signals + level * rms * rng.standard_normal(signals.shape)
