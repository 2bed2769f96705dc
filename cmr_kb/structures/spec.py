"""A beam model's full specification, built from a frame's effective slots, and the check of slot overrides."""

from __future__ import annotations

import difflib
import math
import re
from dataclasses import dataclass, fields, replace
from typing import Any, Mapping

from pydantic import ValidationError

from cmr_kb.errors import ModelError
from cmr_kb.kb.frames import KnowledgeBase
from cmr_kb.kb.physics import physical_problems
from cmr_kb.kb.schema import END_CONDITIONS, FrameSlots

__all__ = [
    "BeamSpec",
    "spec_for_frame",
    "check_overrides",
    "ZONE_SLOTS",
    "zone_parameter",
    "parse_zone_parameter",
    "element_zone",
]

#: Slots that may vary along the beam in N equal zones, as factors on the uniform value.
ZONE_SLOTS = {"EI": "EI_zones", "rhoA": "rhoA_zones"}
_ZONE_KEY = re.compile(r"^(EI|rhoA)@zone([1-9][0-9]*)$")


def zone_parameter(slot: str, zone: int) -> str:
    """The name of zone ``zone`` (1-based) of ``slot``: ``EI@zone3``."""
    return f"{slot}@zone{zone}"


def parse_zone_parameter(name: str) -> tuple[str, int] | None:
    """``("EI", 3)`` for ``"EI@zone3"``; None for any other name."""
    m = _ZONE_KEY.match(name)
    return (m.group(1), int(m.group(2))) if m else None


def element_zone(element: int, elements: int, zones: int) -> int:
    """The 0-based zone of element ``element``: the one holding its midpoint (N equal zones)."""
    return min(int((element + 0.5) * zones / elements), zones - 1)


@dataclass(frozen=True)
class BeamSpec:
    """Everything needed to build the finite-element model of one beam (SI units).

    Immutable and hashable, so a response can be cached per (model, parameter set).
    An end no frame sets is ``"free"``; an unset tip mass, inertia or spring is 0.

    Attributes
    ----------
    length : float
        L [m].
    EI : float
        Bending stiffness [N m^2].
    rhoA : float
        Mass per unit length [kg/m].
    elements : int
        Number of Hermite-cubic elements.
    left, right : str
        End conditions at x = 0 and x = L.
    left_k, right_k : float
        Translational end springs [N/m] (used when the end is "spring").
    left_kr, right_kr : float
        Rotational end springs [N m/rad] (used when the end is "spring").
    tip_mass, tip_inertia : float
        Point mass [kg] and rotary inertia [kg m^2] at x = L.
    masses : tuple of (x, m, J)
        Point masses [m, kg, kg m^2].
    springs : tuple of (x, k, kr)
        Grounded springs [m, N/m, N m/rad].
    supports : tuple of float
        Intermediate pinned supports, w(x) = 0 [m].
    damping_ratio : float
        Modal damping ratio zeta of every mode.
    sensors_x, actuators_x : tuple of float
        Positions [m].
    excitation_x : float or None
        Where a modal test applies its force [m].
    EI_zones, rhoA_zones : tuple of float
        Factors on EI and rhoA in N equal zones along the beam (empty: uniform);
        an element belongs to the zone that holds its midpoint.
    """

    length: float
    EI: float
    rhoA: float
    elements: int
    left: str = "free"
    right: str = "free"
    left_k: float = 0.0
    right_k: float = 0.0
    left_kr: float = 0.0
    right_kr: float = 0.0
    tip_mass: float = 0.0
    tip_inertia: float = 0.0
    masses: tuple[tuple[float, float, float], ...] = ()
    springs: tuple[tuple[float, float, float], ...] = ()
    supports: tuple[float, ...] = ()
    damping_ratio: float = 0.0
    sensors_x: tuple[float, ...] = ()
    actuators_x: tuple[float, ...] = ()
    excitation_x: float | None = None
    EI_zones: tuple[float, ...] = ()
    rhoA_zones: tuple[float, ...] = ()

    def __post_init__(self) -> None:
        for name in ("length", "EI", "rhoA"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ModelError(f"{name} must be a positive finite number, not {value!r}")
        if self.elements < 1:
            raise ModelError(f"elements must be >= 1, not {self.elements}")
        for end in (self.left, self.right):
            if end not in END_CONDITIONS:
                raise ModelError(f"end condition {end!r} is not one of {', '.join(END_CONDITIONS)}")
        if not 0.0 <= self.damping_ratio < 1.0:
            raise ModelError(f"damping_ratio must be in [0, 1), not {self.damping_ratio}")
        for name in ZONE_SLOTS.values():
            factors = getattr(self, name)
            if any(not (math.isfinite(f) and f > 0) for f in factors):
                raise ModelError(f"{name} must hold positive finite factors, not {list(factors)!r}")
            if len(factors) > self.elements:
                raise ModelError(f"{name} has {len(factors)} zones but the beam only {self.elements} elements")
        # The same judgement as the knowledge-file loader's, for a spec built from overrides.
        problems = physical_problems(
            {
                "length": self.length,
                "EI": self.EI,
                "rhoA": self.rhoA,
                "left": self.left,
                "right": self.right,
                "supports": self.supports,
                "sensors_x": self.sensors_x,
                "excitation_x": self.excitation_x,
            }
        )
        if problems:
            raise ModelError("; ".join(f"slot '{slot}': {message}" for slot, message in problems))

    def element_factors(self, slot: str) -> list[float]:
        """Per element, the zone factor on ``slot`` ("EI" or "rhoA"); all 1 when uniform."""
        factors = getattr(self, ZONE_SLOTS[slot])
        if not factors:
            return [1.0] * self.elements
        return [factors[element_zone(e, self.elements, len(factors))] for e in range(self.elements)]

    @classmethod
    def from_slots(cls, slots: Mapping[str, Any]) -> "BeamSpec":
        """Build from effective slot values (lists of tables become tuples)."""
        known = {f.name for f in fields(cls)}
        args: dict[str, Any] = {}
        for key, value in slots.items():
            if key not in known:
                continue
            if key == "masses":
                value = tuple((float(m["x"]), float(m["m"]), float(m.get("J", 0.0))) for m in value)
            elif key == "springs":
                value = tuple((float(s["x"]), float(s.get("k", 0.0)), float(s.get("kr", 0.0))) for s in value)
            elif key in ("supports", "sensors_x", "actuators_x", *ZONE_SLOTS.values()):
                value = tuple(float(v) for v in value)
            elif key == "elements":
                value = int(value)
            elif key not in ("left", "right"):
                value = float(value)
            args[key] = value
        missing = [k for k in ("length", "EI", "rhoA", "elements") if k not in args]
        if missing:
            raise ModelError(f"missing slot(s): {', '.join(missing)}")
        return cls(**args)

    def with_changes(self, **changes: Any) -> "BeamSpec":
        """A copy with some slots replaced (a new parameter set)."""
        return replace(self, **changes)


def spec_for_frame(kb: KnowledgeBase, name: str, overrides: Mapping[str, Any] | None = None) -> BeamSpec:
    """The beam specification of frame ``name``, with optional slot overrides.

    ``overrides`` is a parameter set: slot values that replace the frame's
    own or inherited ones (e.g. ``{"EI": 8.3}`` after parameter identification).
    A zonal value ``"EI@zoneK"`` (or ``"rhoA@zoneK"``) is the bending stiffness
    [N m^2] (mass per length [kg/m]) of zone K of ``N`` equal zones, N the
    largest K given or the length of the frame's ``EI_zones``; it sets
    ``EI_zones[K-1]`` = value / EI.
    """
    slots = kb.slot_values(name)
    if overrides:
        plain = {k: v for k, v in overrides.items() if parse_zone_parameter(k) is None}
        slots.update(plain)
        zonal = [(zone, float(v)) for k, v in overrides.items() if (zone := parse_zone_parameter(k)) is not None]
        for slot, list_slot in ZONE_SLOTS.items():
            mine = [(z, v) for (s_, z), v in zonal if s_ == slot]
            if not mine:
                continue
            if slot not in slots:
                raise ModelError(f"frame {name}: slot '{slot}' is not set, so '{slot}@zone' values have no base")
            base = float(slots[slot])
            factors = list(slots.get(list_slot) or [])
            n = max(len(factors), max(z for z, _ in mine))
            factors = factors + [1.0] * (n - len(factors))
            for z, v in mine:
                factors[z - 1] = v / base
            slots[list_slot] = factors
    try:
        return BeamSpec.from_slots(slots)
    except ModelError as exc:
        raise ModelError(f"frame {name}: {exc}") from None


def check_overrides(overrides: Mapping[str, Any]) -> None:
    """Refuse an override of a slot that frames do not have (a misspelling would be ignored silently).

    The one check behind ``simulate --set``, the Measure tab and plant files.  Zonal
    parameters (``EI@zone3``) are overrides too, as :func:`spec_for_frame` takes them.

    Values are checked as the knowledge file checks them (a scalar for the list slot
    ``sensors_x``, EI <= 0, inf, more elements than the mesh limit).

    Raises
    ------
    ModelError
        ``unknown slot 'EJ' (did you mean 'EI'?)`` for the first unknown slot, or
        ``slot 'sensors_x': Input should be a valid list`` for the first bad value.
    """
    known = [name for name in FrameSlots.model_fields if name not in ("is_a", "doc")]
    for slot in overrides:
        if slot not in known and parse_zone_parameter(str(slot)) is None:
            close = difflib.get_close_matches(str(slot), known, n=1)
            hint = f" (did you mean '{close[0]}'?)" if close else ""
            raise ModelError(f"unknown slot '{slot}'{hint}")
        value = overrides[slot]
        if parse_zone_parameter(str(slot)) is not None and (
            isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) or value <= 0
        ):
            # A zone's EI or rhoA, in the slot's own unit, as the knowledge file's EI_zones factors.
            raise ModelError(f"slot '{slot}': must be a positive finite number, not {value!r}")
    try:
        FrameSlots.model_validate({k: v for k, v in overrides.items() if k in known})
    except ValidationError as exc:
        err = exc.errors()[0]
        where = ".".join(str(p) for p in err["loc"])
        raise ModelError(f"slot '{where}': {err['msg']}, not {overrides.get(str(err['loc'][0]))!r}") from None
