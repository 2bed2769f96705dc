"""The record of the plant a simulated measurement came from: its frame, overrides and true values.

``cmr-kb simulate`` writes it into every measurement (NPZ field ``plant``, a CSV
header line ``# plant = {...}``, UFF ID lines where it fits), FRF estimation
and modal extraction carry it on to the FRFs and the packet, and packet files
keep it (key ``plant``).  ``identify --params`` then reports the identified
parameters' errors against it (``param_errors_pct``).

In a file it is one JSON object::

    {"frame": "ClFree", "overrides": {"EI": 9.05625},
     "values": {"length": 1.0, "EI": 9.05625, "rhoA": 0.405, "damping_ratio": 0.01},
     "EI_zones": [], "rhoA_zones": [], "elements": 40}

``values`` are the plant's effective slot values in the slots' own units (EI
[N m^2], rhoA [kg/m], tip_mass [kg], springs [N/m], [N m/rad], ...), so the
truth does not depend on the knowledge file the measurement is later read
with; a UFF file too small for them keeps frame and overrides only.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from typing import Any, Callable, Mapping

from cmr_kb.structures.spec import element_zone, parse_zone_parameter

__all__ = ["PlantRecord", "RECORDED_SLOTS"]

#: The numeric slots whose effective values a record keeps.
RECORDED_SLOTS = (
    "length",
    "EI",
    "rhoA",
    "tip_mass",
    "tip_inertia",
    "left_k",
    "left_kr",
    "right_k",
    "right_kr",
    "damping_ratio",
)

_FIELDS = ("frame", "overrides", "values", "EI_zones", "rhoA_zones", "elements")


@dataclass(frozen=True)
class PlantRecord:
    """The plant behind a simulated measurement.

    Attributes
    ----------
    frame : str
        The frame the plant was made from.
    overrides : dict of str to float
        The slot overrides applied to it (zonal ones as ``EI@zoneK``), in slot units.
    values : dict of str to float
        Its effective slot values (:data:`RECORDED_SLOTS`); empty when not recorded.
    EI_zones, rhoA_zones : tuple of float
        Its zone factors on EI and rhoA (empty: uniform).
    elements : int or None
        Its mesh (the zones' element partition).
    """

    frame: str
    overrides: dict[str, float] = field(default_factory=dict)
    values: dict[str, float] = field(default_factory=dict)
    EI_zones: tuple[float, ...] = ()
    rhoA_zones: tuple[float, ...] = ()
    elements: int | None = None

    def to_dict(self) -> dict[str, Any]:
        """The record as a JSON-ready mapping (the file form)."""
        out: dict[str, Any] = {"frame": self.frame, "overrides": dict(self.overrides)}
        if self.values:
            out["values"] = dict(self.values)
        if self.EI_zones:
            out["EI_zones"] = list(self.EI_zones)
        if self.rhoA_zones:
            out["rhoA_zones"] = list(self.rhoA_zones)
        if self.elements is not None:
            out["elements"] = self.elements
        return out

    def to_json(self) -> str:
        """Compact JSON (no spaces: it survives being cut into fixed-width lines)."""
        return json.dumps(self.to_dict(), separators=(",", ":"))

    def brief(self) -> "PlantRecord":
        """Frame and overrides only (for a file with little room)."""
        return PlantRecord(self.frame, dict(self.overrides))

    @classmethod
    def from_mapping(cls, data: Any, fail: Callable[[str], Exception]) -> "PlantRecord":
        """Validate a record mapping; ``fail(message)`` builds the exception raised for a bad field.

        Messages name the field, e.g. ``plant.values.EI must be a finite number``.
        """
        if not isinstance(data, Mapping):
            raise fail("plant must be an object of fields")
        for key in data:
            if key not in _FIELDS:
                raise fail(f"plant: unknown field '{key}' (fields: {', '.join(_FIELDS)})")
        frame = data.get("frame")
        if not isinstance(frame, str) or not frame:
            raise fail("plant.frame must be a frame name")

        def numbers(name: str) -> dict[str, float]:
            table = data.get(name, {})
            if not isinstance(table, Mapping):
                raise fail(f"plant.{name} must be an object of slot = number")
            out = {}
            for slot, value in table.items():
                if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
                    raise fail(f"plant.{name}.{slot} must be a finite number, not {value!r}")
                out[str(slot)] = float(value)
            return out

        def factors(name: str) -> tuple[float, ...]:
            values = data.get(name, [])
            if not isinstance(values, list) or any(
                isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or v <= 0 for v in values
            ):
                raise fail(f"plant.{name} must be a list of positive numbers")
            return tuple(float(v) for v in values)

        overrides, values = numbers("overrides"), numbers("values")
        for slot in values:
            if slot not in RECORDED_SLOTS:
                raise fail(f"plant.values: unknown slot '{slot}' ({', '.join(RECORDED_SLOTS)})")
        elements = data.get("elements")
        if elements is not None and (isinstance(elements, bool) or not isinstance(elements, int) or elements < 1):
            raise fail(f"plant.elements must be a positive integer, not {elements!r}")
        return cls(frame, overrides, values, factors("EI_zones"), factors("rhoA_zones"), elements)

    @classmethod
    def from_json(cls, text: str, fail: Callable[[str], Exception]) -> "PlantRecord":
        try:
            data = json.loads(text)
        except json.JSONDecodeError as exc:
            raise fail(f"plant is not valid JSON ({exc.msg} at character {exc.pos})") from None
        except (ValueError, RecursionError):  # an integer beyond the digit limit, or too deep
            raise fail(
                "plant is JSON this reader does not take (an integer of thousands of digits, or nested too deeply)"
            ) from None
        return cls.from_mapping(data, fail)

    def true_value(self, name: str, zones: int = 1) -> float | None:
        """The plant's true effective value of parameter ``name``, in the slot's units; None if unknown.

        A plain slot: its recorded value.  ``EI@zoneK`` of an identified model with
        ``zones`` equal zones: the plant's EI averaged over the plant elements whose
        midpoints lie in zone K (the plant's own EI there when its zones are the
        identified ones or it is uniform).
        """
        zone = parse_zone_parameter(name)
        if zone is None:
            return self.values.get(name)
        slot, k = zone
        base = self.values.get(slot)
        if base is None or not 1 <= k <= zones:
            return None
        factors = self.EI_zones if slot == "EI" else self.rhoA_zones
        if not factors:
            return base
        elements = self.elements or len(factors)
        inside = [
            factors[element_zone(e, elements, len(factors))]
            for e in range(elements)
            if element_zone(e, elements, zones) == k - 1
        ]
        return base * sum(inside) / len(inside) if inside else None
