"""Identified parameters against the true plant of a simulated measurement (``param_errors_pct``).

A measurement made by ``cmr-kb simulate`` records its plant
(:class:`~cmr_kb.modal.plant_record.PlantRecord`); the errors here are of the
identified values against that plant's true effective values, in percent.  A
zonal parameter ``EI@zoneK`` is compared with the plant's EI over zone K (its
uniform EI when the plant has no zones).
"""

from __future__ import annotations

from typing import Mapping

from cmr_kb.identify.parameters import parameter_errors
from cmr_kb.kb.frames import KnowledgeBase
from cmr_kb.modal.plant_record import RECORDED_SLOTS, PlantRecord
from cmr_kb.structures.spec import parse_zone_parameter, spec_for_frame

__all__ = ["plant_parameter_errors", "true_parameter_values"]


def _with_values(plant: PlantRecord, kb: KnowledgeBase | None) -> PlantRecord | None:
    """The record with its true values, rebuilt from the knowledge file when it holds none (UFF's brief form)."""
    if plant.values:
        return plant
    if kb is None or plant.frame not in kb.frames:
        return None
    spec = spec_for_frame(kb, plant.frame, plant.overrides)
    return PlantRecord(
        plant.frame,
        plant.overrides,
        {s: float(getattr(spec, s)) for s in RECORDED_SLOTS},
        tuple(spec.EI_zones),
        tuple(spec.rhoA_zones),
        spec.elements,
    )


def true_parameter_values(names: list[str], plant: PlantRecord, kb: KnowledgeBase | None = None) -> dict[str, float]:
    """The plant's true value of each of ``names`` that it determines, in the slots' units.

    The zone count of ``EI@zoneK`` names is the largest K among ``names`` for that slot.
    """
    full = _with_values(plant, kb)
    if full is None:
        return {}
    zones: dict[str, int] = {}
    for name in names:
        zone = parse_zone_parameter(name)
        if zone is not None:
            zones[zone[0]] = max(zones.get(zone[0], 0), zone[1])
    out = {}
    for name in names:
        zone = parse_zone_parameter(name)
        value = full.true_value(name, zones[zone[0]] if zone else 1)
        if value is not None:
            out[name] = value
    return out


def plant_parameter_errors(
    parameters: Mapping[str, float], plant: PlantRecord, kb: KnowledgeBase | None = None
) -> dict[str, float]:
    """``{name: 100 (identified - true) / true}`` for the parameters the plant gives a nonzero truth.

    Parameters
    ----------
    parameters : mapping
        Identified values in the slots' own units (``ParameterFit.parameters`` of the free ones).
    plant : PlantRecord
        The plant the measurement was simulated on.
    kb : KnowledgeBase, optional
        To rebuild the true values from frame and overrides when the record lacks them.
    """
    return parameter_errors(parameters, true_parameter_values(list(parameters), plant, kb))
