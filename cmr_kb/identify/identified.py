"""Identified-model files: which model, with which parameter set.

A JSON object with ``"model"`` (a frame name) and optional ``"parameters"``
(slot -> number, the identified parameter set theta; a zonal value is named
``EI@zoneK`` or ``rhoA@zoneK``, in N m^2 or kg/m).  The output of
``cmr-kb identify --json`` is such a file (its other keys are ignored).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from cmr_kb.errors import InputFormatError, ModelError, UnknownFrameError
from cmr_kb.inputs import parse_json, read_input_text
from cmr_kb.kb.frames import KnowledgeBase
from cmr_kb.kb.schema import SLOT_NAMES
from cmr_kb.structures.spec import check_overrides, parse_zone_parameter

__all__ = ["IdentifiedModel", "load_identified"]

_NUMERIC_PARAMETERS = tuple(
    s
    for s in SLOT_NAMES
    if s
    not in (
        "left",
        "right",
        "masses",
        "springs",
        "supports",
        "sensors_x",
        "actuators_x",
        "elements",
        "EI_zones",
        "rhoA_zones",
    )
)


@dataclass(frozen=True)
class IdentifiedModel:
    """A model form and its parameter set."""

    model: str
    parameters: dict[str, float] = field(default_factory=dict)


def load_identified(path: str | Path, kb: KnowledgeBase) -> IdentifiedModel:
    """Read an identified-model JSON file and check it against ``kb``."""
    path = Path(path)
    data: Any = parse_json(read_input_text(path, "identified-model file", InputFormatError), path, InputFormatError)
    if not isinstance(data, dict) or not isinstance(data.get("model"), str):
        raise InputFormatError('an identified model needs a "model" field naming a frame', path)
    if data["model"] not in kb.frames:
        raise UnknownFrameError(data["model"], list(kb.frames))
    params = data.get("parameters", {})
    if not isinstance(params, dict):
        raise InputFormatError('"parameters" must be an object of slot: number', path)
    for key, value in params.items():
        if key not in _NUMERIC_PARAMETERS and parse_zone_parameter(key) is None:
            raise InputFormatError(
                f"\"parameters\": '{key}' is not a numeric slot ({', '.join(_NUMERIC_PARAMETERS)})", path
            )
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
            raise InputFormatError(f"\"parameters\": '{key}' must be a finite number, not {value!r}", path)
    values = {k: float(v) for k, v in params.items()}
    try:
        # The same types and bounds as the knowledge file's, so that a negative tip mass or
        # spring is refused here with its key, not deep inside the design.
        check_overrides(values)
    except ModelError as exc:
        raise InputFormatError(f'"parameters": {exc}', path) from None
    return IdentifiedModel(data["model"], values)
