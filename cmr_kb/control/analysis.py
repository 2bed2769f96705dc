"""Closed-loop eigenvalues and damping ratios (the paper's Tables 2 and 3)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

__all__ = ["Pole", "LoopModes", "loop_modes", "loop_modes_of", "modal_loop_modes"]


@dataclass(frozen=True)
class Pole:
    """One eigenvalue s = re + j im [1/s] (one per conjugate pair, im >= 0) and its damping ratio."""

    re: float
    im: float

    @property
    def damping(self) -> float:
        """zeta = -re / |s|; 1 for a stable real pole, -1 for an unstable one."""
        mag = float(np.hypot(self.re, self.im))
        return 1.0 if mag == 0 else -self.re / mag

    @property
    def frequency(self) -> float:
        """|s| [rad/s]."""
        return float(np.hypot(self.re, self.im))


@dataclass(frozen=True)
class LoopModes:
    """Eigenvalues of a (closed or open) loop, sorted by |s|."""

    poles: tuple[Pole, ...]

    @property
    def stable(self) -> bool:
        return self.spectral_abscissa < 0

    @property
    def spectral_abscissa(self) -> float:
        return max(p.re for p in self.poles)

    @property
    def least_damping(self) -> float:
        return min(p.damping for p in self.poles)

    def to_dict(self, first: int | None = None) -> dict[str, Any]:
        poles = self.poles if first is None else self.poles[:first]
        return {
            "eigenvalues": [[p.re, p.im] for p in poles],
            "damping": [p.damping for p in poles],
            "stable": self.stable,
            "spectral_abscissa": self.spectral_abscissa,
        }


def loop_modes(A: np.ndarray) -> LoopModes:
    """Eigenvalues of A, one per conjugate pair, sorted by |s| then by real part."""
    return loop_modes_of(np.linalg.eigvals(A))


def modal_loop_modes(omega: np.ndarray, zeta: np.ndarray) -> LoopModes:
    """The uncontrolled modes of a modal state space, s^2 + 2 zeta w s + w^2 = 0 per mode.

    The same poles as :func:`loop_modes` of A = [[0, I], [-W^2, -2 Z W]] (to
    round-off), without its eigenvalue solve: the open loop of a 320-state
    plant cost 5.5 ms of a 39 ms design.
    """
    w = np.asarray(omega, dtype=float)
    z = np.broadcast_to(np.asarray(zeta, dtype=float), w.shape)
    root = w * np.sqrt(z * z - 1 + 0j)
    eig = np.concatenate([-z * w + root, -z * w - root])
    return loop_modes_of(eig)


def loop_modes_of(eig: np.ndarray) -> LoopModes:
    """Poles from eigenvalues [1/s]: one per conjugate pair, sorted by |s| then by real part."""
    scale = max(1.0, float(np.abs(eig).max()))
    kept = [s for s in eig if s.imag > 1e-12 * scale or abs(s.imag) <= 1e-12 * scale]
    poles = sorted(
        (Pole(float(s.real), abs(float(s.imag)) if abs(s.imag) > 1e-12 * scale else 0.0) for s in kept),
        key=lambda p: (p.frequency, p.re),
    )
    return LoopModes(tuple(poles))


def matched_poles(reference: LoopModes, loop: LoopModes) -> list[Pole | None]:
    """For each pole of ``reference``, the pole of ``loop`` assigned to it (None when none is left).

    The assignment is one-to-one and minimizes the summed distance |s - s_ref| / |s_ref|
    (Hungarian method), so a mode the feedback moves keeps its row while a pole the
    controller adds (a filter's, an aliased one) stays out of it, where matching by
    order of |s| shifts every later row.
    """
    from scipy.optimize import linear_sum_assignment

    ref, got = reference.poles, loop.poles
    if not ref or not got:
        return [None] * len(ref)
    a = np.array([complex(p.re, p.im) for p in ref])
    b = np.array([complex(p.re, p.im) for p in got])
    cost = np.abs(a[:, None] - b[None, :]) / np.maximum(np.abs(a), 1e-12)[:, None]
    rows, cols = linear_sum_assignment(cost)
    out: list[Pole | None] = [None] * len(ref)
    for i, j in zip(rows, cols):
        out[int(i)] = got[int(j)]
    return out
