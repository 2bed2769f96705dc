"""The gain the controller applies while its sensor guard has feedback outputs out of the loop.

When :class:`cmr_kb.loop.guard.SensorGuard` takes an output out of the loop (dead, stuck or
missing), its column of G acts as 0.  A gain designed with authority on all its outputs need
not be stable on the rest: an output-feedback optimum for a displacement-velocity pair
balances the two columns, and the velocity column alone (measured: r = "auto" on ClFree at
200 Hz) leaves the sampled, delayed loop with a pole at |z| = 1.0001.  So on every change of
the outputs in the loop, the controller checks the gain it would be left with on what it
knows itself -- the evaluation model of its design (all modes of the design mesh), sampled at
its own rate, with its computation delay and roll-off filter -- and degrades in steps:

1. the gain on the remaining outputs, where that loop is stable;
2. else rate feedback on the remaining velocity outputs of disp-vel pairs (each pair's own
   velocity gain, made passive), halved until that loop is stable, at most
   :data:`HALVINGS` times;
3. else no feedback until the outputs are back: the uncontrolled structure is stable or
   drifts, it never diverges.

The actual plant never enters: a real controller has only its model.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from cmr_kb.control import ModalStateSpace
from cmr_kb.control.margins import evaluation_model, is_stable

__all__ = ["SensorLossGain", "gain_for_outputs", "HALVINGS"]

#: How many times the rate-feedback gain is halved looking for a stable loop (a factor 1024).
HALVINGS = 10


@dataclass(frozen=True)
class SensorLossGain:
    """The gain for the outputs in the loop and what was done to get it.

    ``step`` is ``"columns"`` (the designed gain on the remaining outputs), ``"rate"``
    (rate feedback on the remaining velocity outputs, ``halvings`` times halved) or ``"off"``.
    """

    G: np.ndarray
    step: str
    halvings: int = 0

    @property
    def action(self) -> str:
        """The sentence the loop's event log gives for it."""
        if self.step == "columns":
            return "the gain on the outputs left in the loop: stable on the model in use"
        if self.step == "rate":
            return (
                f"rate feedback on the velocity outputs left in the loop, halved {self.halvings} times: the "
                f"gain on the outputs left is unstable on the model in use"
            )
        return "feedback off until the outputs are back: no gain on the outputs left is stable on the model in use"


def gain_for_outputs(
    G: np.ndarray,
    mask: np.ndarray,
    design: ModalStateSpace,
    dt: float,
    delay: bool,
    rolloff_pole: float,
    pairs: list[tuple[int, int]],
) -> SensorLossGain:
    """The gain to apply with only the outputs where ``mask`` is 1 (the steps of the module docstring).

    Parameters
    ----------
    G : (m, p) ndarray
        The designed gain in use.
    mask : (p,) ndarray
        1 for an output in the loop, 0 for one the guard took out.
    design : ModalStateSpace
        The design model of the gain in use; its mesh's evaluation model is the check.
    dt : float
        Sample time [s].
    delay : bool
        The one-sample computation delay (u[k] = -G f[k-1]).
    rolloff_pole : float
        Pole a of the controller's roll-off filter (0: none).
    pairs : list of (int, int)
        The (displacement, velocity) output pairs of disp-vel sensing; empty otherwise.
    """
    ev = evaluation_model(design)
    rigid = bool(np.any(ev.omega < 1e-6 * float(np.max(ev.omega))))
    delay_samples = 1.0 if delay else 0.0

    def stable(gain: np.ndarray) -> bool:
        return is_stable(ev, gain, dt, delay_samples, marginal=rigid, rolloff_pole=rolloff_pole)

    kept = np.asarray(G, float) * mask[None, :]
    if stable(kept):
        return SensorLossGain(kept, "columns")
    rate = np.zeros_like(kept)
    for i, (_, v) in enumerate(pairs):
        if i < rate.shape[0] and mask[v] > 0:
            rate[i, v] = abs(kept[i, v])
    if np.any(rate):
        for halvings in range(HALVINGS + 1):
            if stable(rate):
                return SensorLossGain(rate, "rate", halvings)
            rate = rate / 2
    return SensorLossGain(np.zeros_like(kept), "off")
