"""Fault injection for the adaptive loop: the scenario's ``[[fault]]`` tables and what they do.

A fault is a scenario option::

    [[fault]]
    kind = "stuck_sensor"     # what goes wrong
    t = 1.0                   # from t [s] ...
    t_end = 2.5               # ... to t_end [s] (omitted: to the end of the run)
    target = "feedback"       # the controller's measured output y[output], or "packet" (sensor at x)
    output = 1

Kinds:

``sensor_dropout``
    The sensor reads 0 (``reads = "zero"``) or nothing (``"missing"``: a NaN sample in the
    feedback path, the sensor absent from the packet's ``sensors_x``).
``stuck_sensor``
    The sensor holds the value it had at ``t`` (in packets: the column of the last packet before ``t``).
``sensor_drift``
    The sensor's gain drifts, 1 + ``rate_per_s`` (t' - t); refused when it would reach 0 within the run.
``nan_packets``
    Packets arriving in the window hold NaN ``frequencies``, ``shapes`` or ``both``.
``actuator_saturation``
    Every actuator force is clipped to |u| <= ``limit`` [N] (a moment [N m] for moment-rate patches).
``structural_change``
    The plant takes another form (``frame``, ``overrides``) at ``t``: placed inside the latency
    window of a pending redesign it is a change during an identification.
``crack``
    A crack-like local stiffness loss: EI times ``ei_factor`` over the zone of width ``width`` [m]
    holding ``x`` (the plant's EI in equal zones; outside the model space, whose EI is uniform).
``free_free``
    From ``t`` both ends of the plant are free (the link came loose; no model of the shipped space
    is free-free).
``knowledge_edit``
    The knowledge file is edited on disk at ``t``: ``edit = "tolerance"`` sets
    ``[monitoring] tolerance = value``, ``edit = "corrupt"`` truncates the file mid-table.  The
    injector edits a private copy, never the user's file, and the loop watches that copy.

The injector only corrupts data and logs what it did (``fault`` events, ``source = "injector"``);
detecting a fault is the loop's job (:mod:`cmr_kb.loop.guard`, :class:`cmr_kb.rules.Monitor`), from
the data alone.
"""

from __future__ import annotations

import hashlib
import shutil
import tempfile
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Annotated, Any, Callable, Literal, Sequence, Union

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from cmr_kb.modal import ModalPacket
from cmr_kb.rules import EventLog

__all__ = [
    "Fault",
    "FAULT_KINDS",
    "PlantChange",
    "FaultPlan",
    "FaultInjector",
    "check_faults",
    "plant_timeline",
    "crack_zones",
    "SensorDropout",
    "StuckSensor",
    "SensorDrift",
    "NanPackets",
    "ActuatorSaturation",
    "StructuralChange",
    "Crack",
    "FreeFree",
    "KnowledgeEdit",
]


class _Closed(BaseModel):
    model_config = ConfigDict(extra="forbid")


class _Timed(_Closed):
    t: float = Field(ge=0, allow_inf_nan=False)
    t_end: float | None = Field(default=None, gt=0, allow_inf_nan=False)

    def active(self, t: float) -> bool:
        return self.t <= t + 1e-12 and (self.t_end is None or t < self.t_end - 1e-12)


class _SensorFault(_Timed):
    target: Literal["feedback", "packet"] = "feedback"
    output: int | None = Field(default=None, ge=0)
    x: float | None = Field(default=None, ge=0, allow_inf_nan=False)


class SensorDropout(_SensorFault):
    """The sensor reads 0 (``reads = "zero"``) or nothing (``"missing"``)."""

    kind: Literal["sensor_dropout"]
    reads: Literal["zero", "missing"] = "zero"


class StuckSensor(_SensorFault):
    """The sensor holds the value it had at ``t``."""

    kind: Literal["stuck_sensor"]


class SensorDrift(_SensorFault):
    """The sensor's gain drifts: 1 + ``rate_per_s`` (t' - t) [1/s] while active."""

    kind: Literal["sensor_drift"]
    rate_per_s: float = Field(allow_inf_nan=False)

    def gain(self, t: float) -> float:
        return 1.0 + self.rate_per_s * (t - self.t) if self.active(t) else 1.0


class NanPackets(_Timed):
    """Packets arriving in the window hold NaN ``frequencies``, ``shapes`` or ``both``."""

    kind: Literal["nan_packets"]
    fields: Literal["frequencies", "shapes", "both"] = "both"


class ActuatorSaturation(_Timed):
    """Every actuator force clipped to |u| <= ``limit`` [N] while active."""

    kind: Literal["actuator_saturation"]
    limit: float = Field(gt=0, allow_inf_nan=False)


class StructuralChange(_Timed):
    """Another form of the plant (``frame``, ``overrides``) from ``t`` on."""

    kind: Literal["structural_change"]
    frame: str
    overrides: dict[str, Any] = Field(default_factory=dict)


class Crack(_Timed):
    """EI times ``ei_factor`` over the zone of width ``width`` [m] holding ``x`` [m], from ``t`` on."""

    kind: Literal["crack"]
    x: float = Field(gt=0, allow_inf_nan=False)
    width: float = Field(gt=0, allow_inf_nan=False)
    ei_factor: float = Field(gt=0, lt=1, allow_inf_nan=False)


class FreeFree(_Timed):
    """Both ends of the plant free from ``t`` on."""

    kind: Literal["free_free"]


class KnowledgeEdit(_Timed):
    """The knowledge file edited on disk at ``t``: ``tolerance`` set to ``value``, or ``corrupt``."""

    kind: Literal["knowledge_edit"]
    edit: Literal["tolerance", "corrupt"]
    value: float | None = Field(default=None, gt=0, allow_inf_nan=False)


Fault = Annotated[
    Union[
        SensorDropout,
        StuckSensor,
        SensorDrift,
        NanPackets,
        ActuatorSaturation,
        StructuralChange,
        Crack,
        FreeFree,
        KnowledgeEdit,
    ],
    Field(discriminator="kind"),
]

#: The fault kinds a scenario accepts.
FAULT_KINDS = (
    "sensor_dropout",
    "stuck_sensor",
    "sensor_drift",
    "nan_packets",
    "actuator_saturation",
    "structural_change",
    "crack",
    "free_free",
    "knowledge_edit",
)

#: Kinds that change the plant for good: a t_end makes no sense for them.
_PERMANENT = ("structural_change", "crack", "free_free", "knowledge_edit")


def crack_zones(length: float, x: float, width: float, elements: int) -> tuple[int, int, tuple[float, float]]:
    """Where a crack goes: N = round(length / width) equal EI zones (at most one per plant element),
    the 0-based zone j holding ``x``, and that zone's span [m] (the cracked length actually modelled)."""
    zones = max(1, min(elements, round(length / width)))
    j = min(int(x / length * zones), zones - 1)
    return zones, j, (j * length / zones, (j + 1) * length / zones)


def _crack_overrides(base: dict[str, Any], crack: Crack, length: float, elements: int) -> dict[str, Any]:
    zones, j, _ = crack_zones(length, crack.x, crack.width, elements)
    factors = [1.0] * zones
    factors[j] = crack.ei_factor
    out = dict(base)
    out["EI_zones"] = factors
    return out


@dataclass(frozen=True)
class PlantChange:
    """The actual plant from ``t`` on: a frame and slot overrides, and what brought it (``cause``)."""

    t: float
    frame: str
    overrides: dict[str, Any]
    cause: str
    #: The form's name in the results: the configuration's (its ``name``, else its frame).
    name: str = ""


def plant_timeline(scenario: Any, length: float, plant_elements: int) -> list[PlantChange]:
    """The scenario's configurations merged with the faults that change the plant, in time order.

    A crack or a release (free-free) applies to the configuration in effect at its time and to
    every later one; a ``structural_change`` is a configuration of its own.
    """
    events: list[tuple[float, int, Any]] = [(c.t, 0, c) for c in scenario.configuration]
    events += [(f.t, 1, f) for f in scenario.fault if f.kind in ("structural_change", "crack", "free_free")]
    events.sort(key=lambda e: (e[0], e[1]))
    out: list[PlantChange] = []
    frame, base, name = "", {}, ""
    crack: Crack | None = None
    free = False
    for t, _, item in events:
        cause = "configuration"
        if getattr(item, "kind", None) == "crack":
            crack, cause = item, "crack"
        elif getattr(item, "kind", None) == "free_free":
            free, cause = True, "free_free"
        else:
            frame, base = item.frame, dict(item.overrides)
            name = getattr(item, "form_name", None) or item.frame
            cause = "configuration" if not hasattr(item, "kind") else "structural_change"
        overrides = dict(base)
        if crack is not None:
            overrides = _crack_overrides(overrides, crack, length, plant_elements)
        if free:
            overrides.update(left="free", right="free")
        change = PlantChange(t, frame, overrides, cause, name)
        if out and abs(out[-1].t - t) < 1e-12:
            out[-1] = change
        else:
            out.append(change)
    return out


def check_faults(
    scenario: Any,
    *,
    length: float,
    packet_sensors: Sequence[float],
    outputs: int,
    plant_elements: int,
    fail: Callable[[str, tuple[Any, ...]], Exception],
    check_form: Callable[[int, str, dict[str, Any]], None],
) -> None:
    """Refuse impossible faults: times outside the run, unknown sensors, a gain through zero, ...

    ``fail(message, key_path)`` makes the located error; ``check_form(i, frame, overrides)``
    validates a plant the faults lead to (raising its own located error).
    """
    for i, f in enumerate(scenario.fault):
        key = ("fault", i)
        label = f"fault[{i}] ({f.kind})"
        if f.t >= scenario.duration:
            raise fail(
                f"{label}: t = {f.t:g} s is not before the end of the run ({scenario.duration:g} s)", key + ("t",)
            )
        if f.t_end is not None:
            if f.kind in _PERMANENT:
                raise fail(f"{label}: t_end makes no sense, the change is permanent", key + ("t_end",))
            if f.t_end <= f.t:
                raise fail(f"{label}: t_end = {f.t_end:g} s is not after t = {f.t:g} s", key + ("t_end",))
        if isinstance(f, _SensorFault):
            if f.target == "feedback":
                if f.output is None or f.x is not None:
                    raise fail(
                        f"{label}: a feedback fault names the controller output (output = 0..{outputs - 1}), not x",
                        key + ("output",),
                    )
                if f.output >= outputs:
                    raise fail(
                        f"{label}: output = {f.output} but the controller measures {outputs} outputs "
                        f"(0..{outputs - 1})",
                        key + ("output",),
                    )
            else:
                if f.x is None or f.output is not None:
                    raise fail(
                        f"{label}: a packet fault names the sensor position x (one of "
                        f"{', '.join(f'{v:g}' for v in packet_sensors)} m), not output",
                        key + ("x",),
                    )
                if not any(abs(f.x - v) < 1e-9 for v in packet_sensors):
                    raise fail(
                        f"{label}: no packet sensor at x = {f.x:g} m (sensors_x: "
                        f"{', '.join(f'{v:g}' for v in packet_sensors)})",
                        key + ("x",),
                    )
        if isinstance(f, SensorDrift):
            end = f.t_end if f.t_end is not None else scenario.duration
            if f.gain(min(end, scenario.duration) - 1e-12) <= 0 or 1 + f.rate_per_s * (end - f.t) <= 0:
                raise fail(
                    f"{label}: the gain 1 + {f.rate_per_s:g}/s (t - {f.t:g} s) reaches 0 before "
                    f"t = {end:g} s: a sign flip is not a drift",
                    key + ("rate_per_s",),
                )
        if isinstance(f, Crack):
            if f.x >= length:
                raise fail(f"{label}: x = {f.x:g} m is not inside the beam (0, {length:g}) m", key + ("x",))
            if f.width > length / 2:
                raise fail(
                    f"{label}: width = {f.width:g} m is half the beam or more: not a local stiffness loss",
                    key + ("width",),
                )
            if f.width < length / plant_elements:
                raise fail(
                    f"{label}: width = {f.width:g} m is below one plant element ({length / plant_elements:g} m)",
                    key + ("width",),
                )
        if isinstance(f, KnowledgeEdit) and (f.edit == "tolerance") != (f.value is not None):
            raise fail(
                f'{label}: edit = "tolerance" needs value (the new tolerance), edit = "corrupt" none', key + ("value",)
            )
        if isinstance(f, StructuralChange):
            if any(abs(c.t - f.t) < 1e-12 for c in scenario.configuration):
                raise fail(f"{label}: a configuration already starts at t = {f.t:g} s", key + ("t",))
            check_form(i, f.frame, f.overrides)
    for change in plant_timeline(scenario, length, plant_elements):
        if change.cause in ("crack", "free_free"):
            check_form(-1, change.frame, change.overrides)


@dataclass
class FaultPlan:
    """The scenario's faults, ready to run: packet corruption (shared by every method), a private
    copy of the knowledge file when it is to be edited, and a fresh injector per method run."""

    faults: list[Any]  # the scenario's Fault models
    knowledge_source: Path | None
    workdir: Path | None = None

    @classmethod
    def from_scenario(cls, scenario: Any, knowledge_path: Path | None) -> "FaultPlan":
        faults = list(scenario.fault)
        workdir = None
        if any(f.kind == "knowledge_edit" for f in faults) and knowledge_path is not None:
            workdir = Path(tempfile.mkdtemp(prefix="cmr-kb-faults-"))
        return cls(faults, knowledge_path, workdir)

    @property
    def watched_knowledge(self) -> Path | None:
        """The knowledge file the loop watches: the private copy when an edit is injected."""
        if self.workdir is not None and self.knowledge_source is not None:
            return self.workdir / self.knowledge_source.name
        return self.knowledge_source

    def close(self) -> None:
        if self.workdir is not None:
            shutil.rmtree(self.workdir, ignore_errors=True)

    def corrupt_packets(self, packets: list[tuple[int, ModalPacket]], dt: float) -> list[tuple[int, ModalPacket]]:
        """The packets as the faulty sensors and data link deliver them (the same for every method)."""
        out = []
        last_clean: ModalPacket | None = None
        held: dict[int, np.ndarray] = {}
        for k, packet in packets:
            t = k * dt
            clean = packet
            for i, f in enumerate(self.faults):
                if isinstance(f, _SensorFault) and f.target == "packet" and f.active(t):
                    packet = _sensor_packet_fault(f, i, packet, last_clean, held)
                elif isinstance(f, NanPackets) and f.active(t):
                    omega = np.full_like(packet.omega, np.nan) if f.fields != "shapes" else packet.omega
                    shapes = packet.shapes
                    if shapes is not None and f.fields != "frequencies":
                        shapes = np.full_like(shapes, np.nan)
                    packet = replace(packet, omega=omega, shapes=shapes)
            for i, f in enumerate(self.faults):
                if isinstance(f, StuckSensor) and f.target == "packet" and not f.active(t):
                    held.pop(i, None)
            last_clean = clean
            out.append((k, packet))
        return out

    def injector(self, log: EventLog) -> "FaultInjector":
        return FaultInjector(self, log)

    def dynamic_gain(self, t: float, outputs: int) -> np.ndarray:
        """Per measured output, the factor on its dynamic part at ``t`` (0: dead, stuck or missing;
        the drift gain): what the closed loop's poles see."""
        g = np.ones(outputs)
        for f in self.faults:
            if isinstance(f, _SensorFault) and f.target == "feedback" and f.active(t):
                assert f.output is not None
                g[f.output] *= f.gain(t) if isinstance(f, SensorDrift) else 0.0
        return g


def _column(packet: ModalPacket, x: float) -> int:
    xs = packet.sensors_x
    assert xs is not None
    return min(range(len(xs)), key=lambda j: abs(xs[j] - x))


def _sensor_packet_fault(
    f: Any, i: int, packet: ModalPacket, last: ModalPacket | None, held: dict[int, np.ndarray]
) -> ModalPacket:
    if packet.shapes is None or packet.sensors_x is None:
        return packet
    assert f.x is not None
    j = _column(packet, f.x)
    shapes = np.array(packet.shapes, float)
    if isinstance(f, SensorDropout) and f.reads == "missing":
        keep = [c for c in range(shapes.shape[1]) if c != j]
        return replace(packet, shapes=shapes[:, keep], sensors_x=tuple(packet.sensors_x[c] for c in keep))
    if isinstance(f, SensorDropout):
        shapes[:, j] = 0.0
    elif isinstance(f, StuckSensor):
        if i not in held:
            source = last if last is not None and last.shapes is not None else packet
            held[i] = np.take(np.asarray(source.shapes, dtype=float), _column(source, f.x), axis=1)
        column = held[i]
        n = min(len(column), shapes.shape[0])
        shapes[:n, j] = column[:n]
    elif isinstance(f, SensorDrift):
        # The packet's shapes are the modal amplitudes the sensor reported at the packet time.
        shapes[:, j] *= f.gain(_packet_time(packet, f))
    return replace(packet, shapes=shapes)


def _packet_time(packet: ModalPacket, f: Any) -> float:
    # The truth packets carry their time in the source text ("... plant at t = 1.250 s").
    try:
        return float(packet.source.rsplit("t = ", 1)[1].split(" ")[0])
    except (IndexError, ValueError):
        return f.t


class FaultInjector:
    """The faults of one method run, applied sample by sample in the loop.

    ``sense`` corrupts the controller's measured outputs, ``actuate`` the forces it commands,
    ``step`` does what happens at a time (a knowledge-file edit).  Each fault's start and end is
    logged as a ``fault`` event with ``source = "injector"``: the ground truth the loop's own
    detection is compared with.
    """

    def __init__(self, plan: FaultPlan, log: EventLog):
        self.plan = plan
        self.log = log
        self._held: dict[int, float] = {}
        self._started: set[int] = set()
        self._ended: set[int] = set()
        self._saturated: dict[int, list[float]] = {}
        watched = plan.watched_knowledge
        if plan.workdir is not None and plan.knowledge_source is not None and watched is not None:
            # Each method run starts from the knowledge file as the loop loaded it.
            shutil.copyfile(plan.knowledge_source, watched)

    def _announce(self, i: int, f: Any, t: float) -> None:
        if i not in self._started and f.t <= t + 1e-12:
            self._started.add(i)
            detail = {k: v for k, v in f.model_dump().items() if k not in ("t", "t_end", "kind") and v is not None}
            self.log.write("fault", t=t, kind=f.kind, phase="start", source="injector", **detail)
        if f.t_end is not None and i in self._started and i not in self._ended and t >= f.t_end - 1e-12:
            self._end(i, f, t)

    def _end(self, i: int, f: Any, t: float) -> None:
        """Log the end of fault ``i`` at ``t`` [s], with its saturation summary when it clipped."""
        self._ended.add(i)
        extra = {}
        if i in self._saturated:
            n, total, peak = self._saturated.pop(i)
            extra = {"saturated_samples": int(n), "samples": int(total), "peak_commanded": peak}
        self.log.write("fault", t=t, kind=f.kind, phase="end", source="injector", **extra)

    def step(self, k: int, t: float) -> None:
        """Time events: log starts and ends, edit the knowledge file."""
        for i, f in enumerate(self.plan.faults):
            new = i not in self._started and f.t <= t + 1e-12
            self._announce(i, f, t)
            if new and isinstance(f, KnowledgeEdit):
                self._edit_knowledge(f, t)

    def _edit_knowledge(self, f: KnowledgeEdit, t: float) -> None:
        path = self.plan.watched_knowledge
        if path is None or self.plan.workdir is None:
            return
        text = path.read_text(encoding="utf-8")
        if f.edit == "tolerance":
            lines = text.splitlines(keepends=True)
            section = ""
            for n, line in enumerate(lines):
                stripped = line.strip()
                if stripped.startswith("["):
                    section = stripped
                elif section == "[monitoring]" and stripped.split("=")[0].strip() == "tolerance":
                    lines[n] = f"tolerance = {f.value!r}  # edited while the loop runs\n"
                    break
            text = "".join(lines)
        else:
            cut = text.index("[monitoring]") + len("[monitoring]\ntoler")
            text = text[:cut]
        path.write_text(text, encoding="utf-8")
        self.log.write(
            "fault",
            t=t,
            kind=f.kind,
            phase="edit",
            source="injector",
            file=path.name,
            sha256=hashlib.sha256(text.encode("utf-8")).hexdigest()[:16],
        )

    def sense(self, t: float, y: np.ndarray) -> np.ndarray:
        """The measured outputs as the faulty sensors deliver them."""
        out = y
        for i, f in enumerate(self.plan.faults):
            if not (isinstance(f, _SensorFault) and f.target == "feedback"):
                continue
            j = f.output
            assert j is not None
            if f.active(t):
                if out is y:
                    out = np.array(y, float)
                if isinstance(f, SensorDropout):
                    out[j] = 0.0 if f.reads == "zero" else np.nan
                elif isinstance(f, StuckSensor):
                    out[j] = self._held.setdefault(i, float(y[j]))
                elif isinstance(f, SensorDrift):
                    out[j] = f.gain(t) * y[j]
            else:
                self._held.pop(i, None)
        return out

    def actuate(self, t: float, u: np.ndarray) -> np.ndarray:
        """The forces the actuators apply: clipped to |u| <= limit while saturation is active."""
        for i, f in enumerate(self.plan.faults):
            if isinstance(f, ActuatorSaturation) and f.active(t):
                stats = self._saturated.setdefault(i, [0, 0, 0.0])
                peak = float(np.max(np.abs(u))) if u.size else 0.0
                stats[0] += int(peak > f.limit)
                stats[1] += 1
                stats[2] = max(stats[2], peak)
                u = np.clip(u, -f.limit, f.limit)
        return u

    def finish(self, t: float) -> None:
        """Close the faults still active at the end of the run (their summaries go to the log)."""
        for i, f in enumerate(self.plan.faults):
            if i in self._started and i not in self._ended and f.kind not in _PERMANENT:
                self._end(i, f, t)
