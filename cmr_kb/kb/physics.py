"""Physically meaningless slot values that the types and bounds of the schema let through.

The schema refuses a negative stiffness or a damping ratio of 1; what it cannot see is a
combination: an excitation at a clamped end (the response is zero), every sensor at a
constrained point, a support given twice. :func:`physical_problems` judges a frame's
effective slot values and is called by every door a model comes in by: the knowledge-file
loader, and :class:`cmr_kb.structures.BeamSpec` (``--set``, plant files, identified-model
files, scenarios and the TUI build one).
"""

from __future__ import annotations

import math
from typing import Any, Mapping

__all__ = ["physical_problems", "constrained_points", "eigen_scale_problem"]

#: Two positions closer than this fraction of the length are the same point.
_SAME_POINT = 1e-9


def constrained_points(slots: Mapping[str, Any]) -> dict[float, str]:
    """Positions [m] where the transverse displacement is held at zero, and what holds it."""
    length = float(slots["length"])
    points: dict[float, str] = {}
    for end, x in (("left", 0.0), ("right", length)):
        if slots.get(end) in ("clamped", "pinned"):
            points[x] = f"the {slots[end]} {end} end"
    for x in slots.get("supports") or ():
        points.setdefault(float(x), "a support")
    return points


def _at(x: float, points: Mapping[float, str], length: float) -> str | None:
    for p, what in points.items():
        if abs(float(x) - p) <= _SAME_POINT * length:
            return what
    return None


def eigen_scale_problem(EI: float, rhoA: float, length: float) -> tuple[str, str] | None:
    """``(slot, message)`` when a beam's eigenvalue scale EI / (rhoA L^4) is beyond double
    precision (EI = 1e308, rhoA = 1e-308): no eigen-solution of it can be computed. The slot
    named is the one farthest from 1 in its share of the scale."""
    try:
        scale = EI / (rhoA * length**4)
    except (ZeroDivisionError, OverflowError):
        scale = math.inf
    if math.isfinite(scale) and scale > 0:
        return None

    def magnitude(value: float, power: int = 1) -> float:
        return power * abs(math.log10(min(max(value, 1e-320), 1e308)))

    extreme = {"EI": magnitude(EI), "rhoA": magnitude(rhoA), "length": magnitude(length, 4)}
    slot = max(extreme, key=extreme.__getitem__)
    return slot, (
        f"EI = {EI:g}, rhoA = {rhoA:g} and length = {length:g} m give EI / (rhoA L^4) beyond double "
        "precision: no eigen-solution can be computed for these slot values"
    )


def physical_problems(slots: Mapping[str, Any]) -> list[tuple[str, str]]:
    """``(slot, message)`` for each physically meaningless combination in ``slots``.

    Parameters
    ----------
    slots : mapping
        Effective slot values of one model (``length`` present; positions in m).
    """
    if "length" not in slots:
        return []
    length = float(slots["length"])
    problems: list[tuple[str, str]] = []
    if isinstance(slots.get("EI"), (int, float)) and isinstance(slots.get("rhoA"), (int, float)):
        scale = eigen_scale_problem(float(slots["EI"]), float(slots["rhoA"]), length)
        if scale is not None:
            problems.append(scale)
    elements = slots.get("elements")
    for zones in ("EI_zones", "rhoA_zones"):
        factors = slots.get(zones)
        if isinstance(elements, int) and isinstance(factors, (list, tuple)) and len(factors) > elements:
            problems.append((zones, f"{len(factors)} zones, more than the beam's {elements} elements"))
    supports = [float(x) for x in slots.get("supports") or ()]
    seen: list[float] = []
    for x in supports:
        if any(abs(x - s) <= _SAME_POINT * length for s in seen):
            problems.append(("supports", f"a support at x = {x:g} m is given twice"))
        seen.append(x)
    ends = {p: w for p, w in constrained_points({k: v for k, v in slots.items() if k != "supports"}).items()}
    for x in supports:
        end = _at(x, ends, length)
        if end is not None:
            problems.append(("supports", f"a support at x = {x:g} m duplicates {end}, which holds it already"))
    points = constrained_points(slots)
    excitation = slots.get("excitation_x")
    if excitation is not None:
        where = _at(excitation, points, length)
        if where is not None:
            problems.append(
                (
                    "excitation_x",
                    f"the excitation at x = {float(excitation):g} m acts at {where}, "
                    "which does not move: the response is zero",
                )
            )
    sensors = [float(x) for x in slots.get("sensors_x") or ()]
    if sensors and all(_at(x, points, length) is not None for x in sensors):
        problems.append(
            (
                "sensors_x",
                "every sensor is at a point held at zero displacement "
                f"({', '.join(f'x = {x:g} m' for x in sensors)}): every response is zero",
            )
        )
    return problems
