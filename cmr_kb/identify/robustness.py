"""The parameter-error bound delta of Theorem 2, estimated per model.

Theorem 2 (Sec. IV): when the parameter error |theta_i - theta| stays below a
bound delta, an incorrect model cannot be selected; Corollary 3's cycle
converges when the initial error satisfies it.  The paper leaves delta to the
chosen J (Corollary 2: it is finite).  Here it is measured: for each model,
its own response at the knowledge file's parameters is the packet, and model
identification runs with one parameter (by default EI, every model's
stiffness) scaled by 1 - d and 1 + d for d on a grid; delta_low and delta_high
are the largest grid values below the first d at which the search returns
another model.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from cmr_kb.errors import CmrKbError
from cmr_kb.identify.model_identification import identify_model
from cmr_kb.kb.frames import KnowledgeBase
from cmr_kb.kb.net import DiscriminationNet
from cmr_kb.modal.packet import ModalPacket
from cmr_kb.structures.modal import modal_response
from cmr_kb.structures.spec import spec_for_frame

__all__ = ["ParameterBound", "parameter_error_bounds", "bounds_text"]


# Alike in shape only to the other result records (dataclass and numpy docstring): no shared logic.
@dataclass(frozen=True)
class ParameterBound:
    """delta of Theorem 2 for one model, each side, and the model taken beyond it.

    Attributes
    ----------
    model : str
        The true model.
    delta_low, delta_high : float
        Largest relative error below / above the true value with the true model
        still selected (``max_delta`` when no error on the grid changes it).
    beyond_low, beyond_high : str or None
        The model selected just beyond each bound (None when none within ``max_delta``).
    """

    model: str
    delta_low: float
    delta_high: float
    beyond_low: str | None
    beyond_high: str | None

    @property
    def delta(self) -> float:
        """The symmetric bound: the smaller side."""
        return min(self.delta_low, self.delta_high)

    @property
    def beyond(self) -> str | None:
        """The model selected just beyond the smaller side (the one that bounds ``delta``)."""
        return self.beyond_low if self.delta_low <= self.delta_high else self.beyond_high

    def to_dict(self) -> dict[str, Any]:
        return {
            "model": self.model,
            "delta": self.delta,
            "delta_low": self.delta_low,
            "delta_high": self.delta_high,
            "beyond_low": self.beyond_low,
            "beyond_high": self.beyond_high,
        }


def parameter_error_bounds(
    kb: KnowledgeBase,
    slot: str = "EI",
    search: str = "best-first",
    max_delta: float = 0.9,
    step: float = 0.01,
    shapes: bool = True,
) -> list[ParameterBound]:
    """delta of Theorem 2 per model, for errors in ``slot`` (see the module docstring).

    Parameters
    ----------
    kb : KnowledgeBase
        The model space.
    slot : str
        The parameter in error (applied to every model, as a shared a priori value).
    search : str
        The model search.
    max_delta : float
        Largest relative error tried (< 1).
    step : float
        Grid spacing of the relative error.
    shapes : bool
        Whether the packets carry mode shapes (False: frequencies only, where
        J has no shape term and delta is much smaller).
    """
    if not 0 < step <= max_delta < 1:
        raise CmrKbError("need 0 < step <= max_delta < 1")
    net = DiscriminationNet.from_knowledge(kb)
    grid = np.arange(step, max_delta + step / 2, step)
    rows = []
    for model in kb.candidates():
        slots = kb.slot_values(model)
        if slot not in slots or not slots[slot]:
            raise CmrKbError(f"model {model} has no nonzero '{slot}' to put in error")
        r = modal_response(spec_for_frame(kb, model), kb.header.modes)
        packet = (
            ModalPacket.from_response(r.omega, r.shapes, r.sensors_x) if shapes else ModalPacket.from_response(r.omega)
        )
        bounds, beyond = [], []
        for sign in (-1.0, 1.0):
            last, other = float(max_delta), None
            for d in grid:
                found = identify_model(kb, packet, search, {slot: float(slots[slot]) * (1 + sign * d)}, net)
                if found.model != model:
                    last, other = float(d - step), found.model
                    break
            bounds.append(last)
            beyond.append(other)
        rows.append(ParameterBound(model, bounds[0], bounds[1], beyond[0], beyond[1]))
    return rows


def bounds_text(shapes: list[ParameterBound], frequencies_only: list[ParameterBound]) -> str:
    """The readable form of the two bound tables (``kb check --deep``): with shapes, and frequencies only."""
    lines = [
        "parameter-error bound delta (Theorem 2): the largest relative error in every model's EI with "
        "which best-first\nstill selects the model from its own response (0.9: none within +-90%; 0: not selected "
        "even at the file's EI)",
        f"{'model':<12} {'with shapes':>12}  {'taken beyond':<14} {'frequencies only':>16}  {'taken beyond':<14}",
    ]
    for a, b in zip(shapes, frequencies_only):
        lines.append(f"{a.model:<12} {a.delta:>12.2f}  {a.beyond or '-':<14} {b.delta:>16.2f}  {b.beyond or '-':<14}")
    return "\n".join(lines)
