"""A frequency-only residual against the model in use: what J's shape term hides.

J, Eq. (56), weights shapes heavily (b = 60 in the shipped file) so that it tells
boundary conditions apart; a uniform loss of stiffness leaves the shapes
unchanged and moves every frequency by one factor, sqrt(EI / EI_0), which J
sees only through its smaller frequency term (a 50% EI loss gives h = 2.0 on
the shipped file, below its tolerance 3).  The mean signed relative frequency
error over J's pairs isolates that drift, and noise averages out of it: for
NM modes with independent uniform +-10% noise its standard deviation is
0.1 / sqrt(3 NM).  The monitoring rules may compare it with a tolerance of their
own and request parameter identification (not a model search) when it persists.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Mapping

import numpy as np

from cmr_kb.identify.evaluator import ModelEvaluator
from cmr_kb.kb.frames import KnowledgeBase
from cmr_kb.modal.packet import ModalPacket

__all__ = ["FrequencyResidual", "frequency_residual"]


# Alike in shape only to the other result records (dataclass and numpy docstring): no shared logic.
@dataclass(frozen=True)
class FrequencyResidual:
    """Frequency-only residual of a packet against one model.

    Attributes
    ----------
    mean : float
        Mean signed relative error (measured / model - 1) over the paired modes:
        a uniform stiffness change EI -> s EI gives sqrt(s) - 1.
    rms : float
        RMS relative error over the paired modes.
    per_mode : tuple of float
        measured / model - 1 per pair.
    pairs : tuple of (int, int)
        J's pairing (measured, model mode).
    stiffness_scale : float
        (1 + mean)^2: the EI factor a uniform stiffness change would need.
    """

    mean: float
    rms: float
    per_mode: tuple[float, ...]
    pairs: tuple[tuple[int, int], ...]

    @property
    def stiffness_scale(self) -> float:
        return (1.0 + self.mean) ** 2

    def to_dict(self) -> dict[str, Any]:
        return {
            "mean": self.mean,
            "rms": self.rms,
            "per_mode": list(self.per_mode),
            "stiffness_scale": self.stiffness_scale,
        }


def frequency_residual(
    kb: KnowledgeBase,
    frame: str,
    packet: ModalPacket,
    parameters: Mapping[str, Any] | None = None,
    evaluator: ModelEvaluator | None = None,
) -> FrequencyResidual:
    """The frequency-only residual of ``packet`` against ``frame`` at ``parameters``.

    The modes are paired as J pairs them (so a missed mode does not shift the
    others); the first NM measured modes are used.  ``evaluator``, one already made
    for this packet and parameter set (the monitor's, which computed h), saves
    evaluating the model again.
    """
    evaluator = evaluator or ModelEvaluator.for_knowledge(kb, packet, parameters)
    evaluation = evaluator.evaluate(frame)
    model = evaluator.response_of(frame).omega
    rel = np.array([packet.omega[i] / model[j] - 1.0 for i, j in evaluation.pairs])
    if rel.size == 0:
        return FrequencyResidual(float("inf"), float("inf"), (), ())
    return FrequencyResidual(
        float(rel.mean()), float(np.sqrt(np.mean(rel**2))), tuple(float(v) for v in rel), evaluation.pairs
    )
