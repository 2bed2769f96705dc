"""A gain checked on what the controller knows: its model with every mode, sampled and delayed.

The design model keeps NM modes.  The identified model's FE mesh has more, up
to the controller's Nyquist rate and beyond it, where they alias; a gain that
damps the design modes can destabilize them through the hold and the delay
(spillover).  The evaluation model is the design model's own mesh with all of
its modes and the same instruments, sampled with a zero-order hold at the
controller's rate; it is what a real controller can know, unlike the
simulation's "actual" plant.

Margins of a gain G on the evaluation model (d design delay in samples):

- gain margin: the largest k such that k' G is stable for every k' in [1, k],
  reported as 20 log10 k [dB] (k = 2 is 6.02 dB);
- delay margin: the largest extra delay tau [samples] such that the loop is
  stable with d + tau' samples for every tau' in [0, tau].  A fractional delay
  f T splits each sample's held input: x+ = Ad x + Gamma_0 u[k - d'] +
  Gamma_1 u[k - d' - 1], Gamma_0 = int_0^((1-f)T) e^(As) ds B,
  Gamma_1 = Bd - Gamma_0 (d' = floor of the delay).

Both are found on a grid (1 dB; 1/8 sample) and refined by bisection, so a
stability pocket narrower than a grid step could be missed; the grid is the
stated resolution.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from cmr_kb.control.analysis import LoopModes, loop_modes_of
from cmr_kb.control.rolloff import filtered_blocks
from cmr_kb.control.sampled import modal_zoh
from cmr_kb.control.statespace import ModalStateSpace, modal_state_space
from cmr_kb.structures.modal import solve_modes

__all__ = [
    "LoopMargins",
    "MARGIN_GOALS",
    "evaluation_model",
    "sampled_loop",
    "sampled_loop_modes",
    "is_stable",
    "loop_margins",
    "meets_margins",
    "first_elastic_damping",
]

#: Required margins: a gain margin of 6 dB (2G stable) and one sample of delay beyond the design's.
MARGIN_GOALS = {"gain_margin_db": 20 * math.log10(2.0), "delay_margin_samples": 1.0}

#: Largest gain factor and extra delay searched [dB, samples]; beyond them the margin is reported as a bound.
_GAIN_SEARCH_DB = 40.0
_DELAY_SEARCH_SAMPLES = 8.0

#: A sampled loop is stable when its spectral radius is below 1 - this.
_STABILITY_TOL = 1e-10


def evaluation_model(design: ModalStateSpace) -> ModalStateSpace:
    """The design model's mesh with all of its modes, the same instruments and damping."""
    spec = design.solution.spec
    solution = solve_modes(spec, 2 * (spec.elements + 1))
    return modal_state_space(
        solution, list(design.actuators), list(design.sensors), damping_ratio=float(design.zeta[-1])
    )


def sampled_loop(
    ss: ModalStateSpace,
    G: np.ndarray,
    dt: float,
    delay_samples: float = 1.0,
    gain: float = 1.0,
    rolloff_pole: float = 0.0,
) -> np.ndarray:
    """State matrix of u = -gain G f sampled every ``dt`` with ``delay_samples`` of computation delay.

    f is y through the controller's roll-off filter of pole ``rolloff_pole``
    (:mod:`cmr_kb.control.rolloff`; 0: f = y).  The state is [z[k]; (f[k-1]); u[k-1]; ...;
    u[k-L]] with L the whole samples of input history the delay needs.
    """
    if delay_samples < 0:
        raise ValueError("the delay must be non-negative")
    m = ss.B.shape[1]
    whole = int(math.floor(delay_samples + 1e-12))
    frac = delay_samples - whole
    frac = 0.0 if frac < 1e-12 else frac
    Ad, Bd = modal_zoh(ss, dt)
    if frac:
        _, Gamma0 = modal_zoh(ss, (1 - frac) * dt)
        Gamma1: np.ndarray | None = Bd - Gamma0
    else:
        Gamma0, Gamma1 = Bd, None
    C = ss.C
    if rolloff_pole > 0.0:
        Ad, E, C = filtered_blocks(Ad, ss.C, rolloff_pole)
        Gamma0 = E @ Gamma0
        Gamma1 = None if Gamma1 is None else E @ Gamma1
    n2 = Ad.shape[0]
    history = whole + (1 if frac else 0)
    K = gain * np.asarray(G, dtype=float) @ C  # u[k] = -K x[k]
    size = n2 + history * m
    M = np.zeros((size, size))
    M[:n2, :n2] = Ad

    def feed(lag: int, Gamma: np.ndarray) -> None:
        # x+ gets Gamma u[k - lag]: u[k] = -K x[k]; u[k - j] is history slot j (j >= 1).
        if lag == 0:
            M[:n2, :n2] -= Gamma @ K
        else:
            M[:n2, n2 + (lag - 1) * m : n2 + lag * m] += Gamma

    feed(whole, Gamma0)
    if Gamma1 is not None:
        feed(whole + 1, Gamma1)
    if history:
        M[n2 : n2 + m, :n2] = -K
        for j in range(1, history):
            M[n2 + j * m : n2 + (j + 1) * m, n2 + (j - 1) * m : n2 + j * m] = np.eye(m)
    return M


def _delay_states(ss: ModalStateSpace, M: np.ndarray, rolloff_pole: float) -> int:
    """States of the delay line in a :func:`sampled_loop` matrix (the filter's are real poles and stay)."""
    return M.shape[0] - ss.n_states - (ss.C.shape[0] if rolloff_pole > 0.0 else 0)


def _radius(M: np.ndarray) -> float:
    return float(np.max(np.abs(np.linalg.eigvals(M)))) if M.size else 0.0


def is_stable(
    ss: ModalStateSpace,
    G: np.ndarray,
    dt: float,
    delay_samples: float,
    gain: float = 1.0,
    marginal: bool = False,
    rolloff_pole: float = 0.0,
) -> bool:
    """Whether the sampled loop is stable: spectral radius below 1, or with ``marginal`` at most 1
    (a rigid-body mode that the feedback leaves at z = 1, as velocity feedback leaves a free rotation)."""
    radius = _radius(sampled_loop(ss, G, dt, delay_samples, gain, rolloff_pole))
    return radius <= 1 + _STABILITY_TOL if marginal else radius < 1 - _STABILITY_TOL


def sampled_loop_modes(
    ss: ModalStateSpace, G: np.ndarray, dt: float, delay_samples: float, rolloff_pole: float = 0.0
) -> LoopModes:
    """Closed-loop poles of the sampled loop as continuous equivalents s = ln(z) / dt [1/s].

    The delay line adds one pole per input and sample of delay, at z = 0 for a zero gain; these
    (the smallest |z|) are left out, so that the poles listed are the structure's modes.
    """
    M = sampled_loop(ss, G, dt, delay_samples, rolloff_pole=rolloff_pole)
    return _structural_modes(np.linalg.eigvals(M), _delay_states(ss, M, rolloff_pole), dt)


def _structural_modes(zs: np.ndarray, extra: int, dt: float) -> LoopModes:
    """The loop's poles s = ln(z) / dt without the ``extra`` delay-line poles (the smallest |z|)."""
    if extra:
        zs = zs[np.argsort(np.abs(zs))[extra:]]
    zs = zs[np.abs(zs) > 1e-300]
    return loop_modes_of(np.log(zs.astype(complex)) / dt)


def first_elastic_damping(modes: LoopModes, ss: ModalStateSpace) -> float:
    """Damping ratio of the closed-loop pole nearest the first elastic open-loop mode."""
    elastic = ss.omega > 0
    w1, z1 = float(ss.omega[elastic][0]), float(ss.zeta[elastic][0])
    s1 = complex(-z1 * w1, w1 * math.sqrt(1 - z1**2))
    nearest = min(modes.poles, key=lambda p: abs(complex(p.re, p.im) - s1))
    return nearest.damping


def _boundary(stable_at: Any, lo: float, hi: float, step: float, steps: int = 20) -> tuple[float, bool]:
    """The first x in (lo, hi] on a grid of ``step`` where stable_at(x) fails, refined by bisection;
    (hi, True) when it holds on the whole grid (a bound)."""
    x_ok = lo
    x = lo
    while x < hi - 1e-12:
        x = min(x + step, hi)
        if not stable_at(x):
            a, b = x_ok, x
            for _ in range(steps):
                mid = (a + b) / 2
                if stable_at(mid):
                    a = mid
                else:
                    b = mid
            return a, False
        x_ok = x
    return hi, True


@dataclass(frozen=True)
class LoopMargins:
    """A gain on the sampled, delayed evaluation model.

    Attributes
    ----------
    stable : bool
        The loop at the design gain and delay.
    spectral_radius : float
        Its largest |z|.
    gain_margin_db : float
        20 log10 of the largest gain factor the loop tolerates [dB] (0 when unstable).
    gain_margin_is_bound : bool
        Stable up to the largest factor searched: the margin is at least ``gain_margin_db``.
    delay_margin_samples : float
        Extra delay beyond the design's the loop tolerates [samples] (0 when unstable).
    delay_margin_is_bound : bool
        As ``gain_margin_is_bound``, for the delay.
    first_mode_damping : float
        Closed-loop damping ratio of the first elastic mode.
    poles : LoopModes
        Continuous-equivalent closed-loop poles.
    states, modes : int
        Size of the evaluation model.
    rate_hz : float
        The controller's sample rate [Hz].
    delay_samples : float
        The design delay [samples].
    rolloff_pole : float
        The controller's roll-off filter pole a (Eq. 1 of :mod:`cmr_kb.control.rolloff`; 0: none).
    """

    stable: bool
    spectral_radius: float
    gain_margin_db: float
    gain_margin_is_bound: bool
    delay_margin_samples: float
    delay_margin_is_bound: bool
    first_mode_damping: float
    poles: LoopModes
    states: int
    modes: int
    rate_hz: float
    delay_samples: float
    rolloff_pole: float = 0.0

    @property
    def meets_goals(self) -> bool:
        """Stable with at least the margins of MARGIN_GOALS."""
        return (
            self.stable
            and self.gain_margin_db >= MARGIN_GOALS["gain_margin_db"] - 1e-9
            and self.delay_margin_samples >= MARGIN_GOALS["delay_margin_samples"] - 1e-9
        )

    def to_dict(self) -> dict[str, Any]:
        return {
            "stable": self.stable,
            "spectral_radius": self.spectral_radius,
            "gain_margin_db": self.gain_margin_db,
            "gain_margin_is_bound": self.gain_margin_is_bound,
            "delay_margin_samples": self.delay_margin_samples,
            "delay_margin_is_bound": self.delay_margin_is_bound,
            "first_mode_damping": self.first_mode_damping,
            "meets_goals": self.meets_goals,
            "goals": dict(MARGIN_GOALS),
            "evaluation_modes": self.modes,
            "evaluation_states": self.states,
            "rate_hz": self.rate_hz,
            "delay_samples": self.delay_samples,
            "rolloff_pole": self.rolloff_pole,
        }


def meets_margins(
    ss: ModalStateSpace, G: np.ndarray, dt: float, delay_samples: float, rolloff_pole: float = 0.0
) -> bool:
    """A quick test of MARGIN_GOALS: stable at G, 1.5 G and 2 G, and with 0.5 and 1 extra samples."""
    k2 = 10 ** (MARGIN_GOALS["gain_margin_db"] / 20)
    extra = MARGIN_GOALS["delay_margin_samples"]
    a = rolloff_pole
    return all(is_stable(ss, G, dt, delay_samples, k, rolloff_pole=a) for k in (1.0, (1 + k2) / 2, k2)) and all(
        is_stable(ss, G, dt, delay_samples + e, rolloff_pole=a) for e in (extra / 2, extra)
    )


def loop_margins(
    ss: ModalStateSpace, G: np.ndarray, dt: float, delay_samples: float, rolloff_pole: float = 0.0
) -> LoopMargins:
    """Stability, gain margin, delay margin and first-mode damping of G on the sampled model ``ss``."""
    M = sampled_loop(ss, G, dt, delay_samples, rolloff_pole=rolloff_pole)
    zs = np.linalg.eigvals(M)
    radius = float(np.max(np.abs(zs)))
    stable = radius < 1 - _STABILITY_TOL
    poles = _structural_modes(zs, _delay_states(ss, M, rolloff_pole), dt)
    damping = first_elastic_damping(poles, ss)
    if stable:
        gm, gm_bound = _boundary(
            lambda db: is_stable(ss, G, dt, delay_samples, 10 ** (db / 20), rolloff_pole=rolloff_pole),
            0.0,
            _GAIN_SEARCH_DB,
            1.0,
        )
        dm, dm_bound = _boundary(
            lambda tau: is_stable(ss, G, dt, delay_samples + tau, rolloff_pole=rolloff_pole),
            0.0,
            _DELAY_SEARCH_SAMPLES,
            0.125,
        )
    else:
        gm, gm_bound, dm, dm_bound = 0.0, False, 0.0, False
    return LoopMargins(
        stable,
        radius,
        gm,
        gm_bound,
        dm,
        dm_bound,
        damping,
        poles,
        M.shape[0],
        ss.n_modes,
        1.0 / dt,
        delay_samples,
        rolloff_pole,
    )
