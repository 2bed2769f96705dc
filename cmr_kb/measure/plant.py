"""The "actual" plant: a frame of the knowledge file, its slots overridden, meshed finer.

The paper's actual structure is a large finite-element model, finer than the
models of R (Sec. VI).  A plant is a frame plus slot overrides (for example
EI 6% higher, a heavier tip mass), meshed at 4x the frame's elements by
default, with modal damping, a point-force actuator and sensors at the frame's
``sensors_x``.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Annotated, Any, Iterable, Literal, Mapping

from pydantic import BaseModel, ConfigDict, Field

from cmr_kb.errors import InputFormatError, ModelError, Problem
from cmr_kb.kb.frames import KnowledgeBase
from cmr_kb.kb.schema import MAX_ELEMENTS
from cmr_kb.modal.plant_record import RECORDED_SLOTS, PlantRecord
from cmr_kb.structures.instruments import (
    SENSOR_KINDS,
    Actuator,
    MomentPair,
    MomentRate,
    PointForce,
    Sensor,
    SensorKind,
)
from cmr_kb.structures.modal import ModalSolution, solve_modes
from cmr_kb.structures.spec import BeamSpec, check_overrides, spec_for_frame

__all__ = [
    "Plant",
    "make_plant",
    "load_plant",
    "parse_assignments",
    "parse_overrides",
    "split_overrides",
    "SENSOR_KINDS",
]


@dataclass
class Plant:
    """A plant to test: its finite-element model, actuator and sensors.

    Attributes
    ----------
    frame : str
        The frame it is based on.
    spec : BeamSpec
        Its full specification (fine mesh, overrides applied).
    actuator : Actuator
        Where the excitation enters (a point force).
    sensors : list of Sensor
        What is measured.
    overrides : dict
        The slot overrides applied to the frame.
    """

    frame: str
    spec: BeamSpec
    actuator: Actuator
    sensors: list[Sensor]
    overrides: dict[str, Any] = field(default_factory=dict)
    _solution: ModalSolution | None = field(default=None, repr=False)

    @property
    def solution(self) -> ModalSolution:
        """All modes of the plant (computed once)."""
        if self._solution is None:
            self._solution = solve_modes(self.spec, 2 * (self.spec.elements + 1))
        return self._solution

    def record(self) -> PlantRecord:
        """What a simulated measurement records of this plant: frame, overrides, true slot values."""
        values = {slot: float(getattr(self.spec, slot)) for slot in RECORDED_SLOTS}
        return PlantRecord(
            self.frame,
            {
                str(k): float(v)
                for k, v in self.overrides.items()
                if isinstance(v, (int, float)) and not isinstance(v, bool)
            },
            values,
            tuple(self.spec.EI_zones),
            tuple(self.spec.rhoA_zones),
            self.spec.elements,
        )

    @property
    def sensors_x(self) -> tuple[float, ...]:
        """Sensor positions [m] (a moment-rate sensor: the outer end of its segment)."""
        return tuple(getattr(s, "x", getattr(s, "x2", 0.0)) for s in self.sensors)


def parse_assignments(items: Iterable[str]) -> dict[str, float]:
    """``["EI=8.27", "tip_mass=0.05"]`` as a mapping of numbers, unchecked.

    Raises
    ------
    ModelError
        ``'EI': expected SLOT=NUMBER`` for an item without ``=`` or a number.
    """
    out: dict[str, float] = {}
    for item in items:
        slot, sep, value = item.partition("=")
        try:
            number = float(value)
        except ValueError:
            number = None
        if not sep or not slot.strip() or number is None:
            raise ModelError(f"{item!r}: expected SLOT=NUMBER")
        out[slot.strip()] = number
    return out


def parse_overrides(items: Iterable[str]) -> dict[str, Any]:
    """``["EI=8.27", "supports=[0.6]"]`` as a checked override mapping.

    A value is a number, or a list of numbers in TOML's brackets for a list slot
    (``supports``, ``sensors_x``, ``actuators_x``), as a knowledge file or a scenario
    writes it.

    Raises
    ------
    ModelError
        ``'EI': expected SLOT=NUMBER`` for an item without ``=``, a value that is neither a
        number nor a list of numbers, or an unknown slot or impossible value (see
        :func:`~cmr_kb.structures.spec.check_overrides`).
    """
    out: dict[str, Any] = {}
    for item in items:
        slot, sep, value = item.partition("=")
        if not sep or not slot.strip():
            raise ModelError(f"{item!r}: expected SLOT=NUMBER or SLOT=[NUMBER, ...]")
        out[slot.strip()] = _override_value(item, value.strip())
    check_overrides(out)
    return out


def _override_value(item: str, value: str) -> float | list[float]:
    try:
        return float(value)
    except ValueError:
        pass
    if value.startswith("[") and len(value) <= _MAX_OVERRIDE_TEXT:
        import tomllib

        try:
            parsed = tomllib.loads(f"value = {value}")["value"]
        except tomllib.TOMLDecodeError:
            parsed = None
        if isinstance(parsed, list) and all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in parsed):
            return [float(v) for v in parsed]
    raise ModelError(f"{item!r}: expected SLOT=NUMBER or SLOT=[NUMBER, ...]")


#: Longest list value ``parse_overrides`` reads [characters]: far beyond any slot's list (the
#: mesh limit bounds supports and sensors), read before anything is parsed.
_MAX_OVERRIDE_TEXT = 100_000


def split_overrides(text: str) -> list[str]:
    """``"EI=8.27 supports=[0.6, 0.8]"`` as its items, a bracketed list kept whole."""
    return re.findall(r"[^\s=]+=\[[^\]]*\]|\S+", text)


def make_plant(
    kb: KnowledgeBase,
    frame: str,
    overrides: Mapping[str, Any] | None = None,
    elements: int | None = None,
    damping_ratio: float | None = None,
    sensor: str = "acceleration",
    excitation_x: float | None = None,
) -> Plant:
    """A plant from a frame: overrides, ``elements`` (default 4x the frame's), damping and instrumentation.

    Parameters
    ----------
    kb : KnowledgeBase
        The knowledge base.
    frame : str
        Frame name.
    overrides : mapping, optional
        Slot overrides (a parameter set different from the knowledge file's).
    elements : int, optional
        Mesh of the plant.
    damping_ratio : float, optional
        Modal damping of every mode.
    sensor : {"acceleration", "velocity", "displacement"}
        Sensor type at each of the frame's ``sensors_x``.
    excitation_x : float, optional
        Where the point force acts [m] (default: the frame's ``excitation_x``,
        else the outermost actuator position).
    """
    if sensor not in SENSOR_KINDS:
        raise ModelError(f"sensor must be one of {', '.join(SENSOR_KINDS)}, not {sensor!r}")
    check_overrides(overrides or {})
    slots = dict(overrides or {})
    base = spec_for_frame(kb, frame, slots)
    slots["elements"] = elements or 4 * base.elements
    if damping_ratio is not None:
        slots["damping_ratio"] = damping_ratio
    spec = spec_for_frame(kb, frame, slots)
    x_exc = (
        excitation_x
        if excitation_x is not None
        else (spec.excitation_x if spec.excitation_x is not None else max(spec.actuators_x or (spec.length,)))
    )
    if not 0 <= x_exc <= spec.length:
        raise ModelError(f"excitation at x = {x_exc:g} m is outside the beam [0, {spec.length:g}] m")
    sensors = [SENSOR_KINDS[sensor](x) for x in spec.sensors_x]
    return Plant(frame, spec, PointForce(x_exc), sensors, dict(overrides or {}))


class _Closed(BaseModel):
    model_config = ConfigDict(extra="forbid")


class _Excitation(_Closed):
    kind: Literal["point_force", "moment_pair"] = "point_force"
    x: float | None = None
    x1: float | None = None
    x2: float | None = None


class _Sensors(_Closed):
    kind: SensorKind = "acceleration"
    x: Annotated[list[float], Field(min_length=1)] | None = None


class _PlantFile(_Closed):
    frame: str
    elements: int | None = Field(default=None, ge=1, le=MAX_ELEMENTS)
    damping_ratio: float | None = Field(default=None, ge=0, lt=1)
    # Any value: check_overrides judges each slot with one located line, as the knowledge file does.
    overrides: dict[str, Any] = Field(default_factory=dict)
    excitation: _Excitation = Field(default_factory=_Excitation)
    sensors: _Sensors = Field(default_factory=_Sensors)


def load_plant(path: str | Path, kb: KnowledgeBase) -> Plant:
    """A plant from a plant TOML file::

    frame = "ClMass"            # the frame it is made from
    elements = 80               # optional: the mesh (default 4x the frame's)
    damping_ratio = 0.01        # optional
    [overrides]                 # optional slot overrides
    EI = 8.27
    [excitation]                # optional: point_force at x (default the frame's
    kind = "point_force"        # excitation_x), or moment_pair between x1 and x2
    x = 0.4
    [sensors]                   # optional: displacement, velocity, acceleration
    kind = "acceleration"       # at x (default the frame's sensors_x), or moment_rate
    x = [0.25, 0.5, 1.0]        # over the segments between consecutive x, from 0
    """
    from cmr_kb.inputs import parse_toml, read_input_text, validate_file_model

    path = Path(path)
    data, lines = parse_toml(read_input_text(path, "plant file", InputFormatError), path, InputFormatError)
    spec = validate_file_model(_PlantFile, data, path, lines, InputFormatError)
    if spec.frame not in kb.frames:
        raise InputFormatError(f"frame: unknown frame '{spec.frame}'", path, lines.line_of(("frame",)))
    problems = []  # every override's problem, not only the first
    for slot in spec.overrides:
        try:
            check_overrides({slot: spec.overrides[slot]})
        except ModelError as exc:
            problems.append(Problem(f"overrides: {exc}", path, lines.line_of(("overrides", slot))))
    if problems:
        raise InputFormatError(problems)
    try:
        plant = make_plant(
            kb,
            spec.frame,
            spec.overrides,
            spec.elements,
            spec.damping_ratio,
            "acceleration" if spec.sensors.kind == "moment_rate" else spec.sensors.kind,
            spec.excitation.x,
        )
    except ModelError as exc:
        raise InputFormatError(str(exc), path) from None
    length = plant.spec.length
    if spec.excitation.kind == "moment_pair":
        if spec.excitation.x1 is None or spec.excitation.x2 is None:
            raise InputFormatError("excitation: a moment_pair needs x1 and x2", path, lines.line_of(("excitation",)))
        x1, x2 = spec.excitation.x1, spec.excitation.x2
        if not (0 <= x1 < x2 <= length):
            # Equal moments at x1 = x2 cancel (the response is zero); x1 > x2 is the pair
            # reversed, almost surely a slip; either end off the beam acts on nothing.
            why = (
                "x1 must be below x2 (equal x cancel, the response is zero)"
                if x1 >= x2
                else f"x1 and x2 must lie on the beam [0, {length:g}] m"
            )
            raise InputFormatError(
                f"excitation: a moment pair between x1 = {x1:g} and x2 = {x2:g} m: {why}",
                path,
                lines.line_of(("excitation", "x1")),
            )
        plant.actuator = MomentPair(spec.excitation.x1, spec.excitation.x2)
    xs = spec.sensors.x if spec.sensors.x is not None else list(plant.spec.sensors_x)
    if any(not 0 <= x <= length for x in xs):
        raise InputFormatError(
            f"sensors: positions must lie on the beam [0, {length:g}] m", path, lines.line_of(("sensors", "x"))
        )
    if spec.sensors.kind == "moment_rate":
        ends = [0.0] + sorted(xs)
        plant.sensors = [MomentRate(a, b) for a, b in zip(ends, ends[1:])]
    else:
        plant.sensors = [SENSOR_KINDS[spec.sensors.kind](x) for x in xs]
    return plant
