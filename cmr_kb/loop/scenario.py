"""Loop scenarios: the actual plant's sequence of forms, disturbances, noise, controller, methods.

A scenario is a TOML file (docs/reference/formats.md, "Scenario")::

    name = "siso_sequence"
    knowledge = "beams.toml"       # beside the scenario, else the shipped knowledge/
    duration = 40.0                # s of simulated time
    damping_ratio = 0.005          # structural damping of plant and design models (Table 3)
    methods = ["cmr", "fixed"]
    seed = 1

    [[configuration]]              # the actual plant, from t on (the first at t = 0)
    t = 0.0
    frame = "ClFree"
    overrides = { EI = 8.5 }       # slot overrides: the plant differs from every model of R

    [controller]                   # u = -G y, sampled, optional one-sample computation delay
    sensing = "disp-vel"
    pairs = 1
    ...

Every problem is reported as ``file:line: message`` (InputFormatError).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any, Literal

from pydantic import BaseModel, ConfigDict, Field

from cmr_kb.errors import CmrKbError, DesignError, InputFormatError, ModelError
from cmr_kb.kb import KnowledgeBase, load_knowledge, shipped_knowledge_dir
from cmr_kb.kb.paths import shipped_data_dir, shipped_names
from cmr_kb.kb.schema import FrameSlots
from cmr_kb.loop.faults import Fault, check_faults
from cmr_kb.toml_lines import TomlLineIndex

if TYPE_CHECKING:  # imported where used, as the loop's other structure imports are
    from cmr_kb.structures import BeamSpec

__all__ = [
    "Scenario",
    "LoadedScenario",
    "Configuration",
    "load_scenario",
    "parse_scenario",
    "check_methods",
    "shipped_scenarios_dir",
    "default_scenario_path",
    "scenario_path",
    "knowledge_path_for",
    "ACCEPTED_METHODS",
    "PACKET_SOURCES",
]

#: Methods the loop runs (see cmr_kb.loop.methods).
ACCEPTED_METHODS = ("cmr", "est", "fixed")

#: Where packets come from: ``packets``, the true plant's modal data with noise (the paper's
#: way); ``signals``, the modes identified from a sliding window of the loop's own sensor
#: data (cmr_kb.loop.signals).
PACKET_SOURCES = ("packets", "signals")

#: The most controller samples a run may have (duration x rate_hz): each method's loop keeps its
#: states, outputs and inputs at every sample, about 16 bytes a sample per state; 3600 s at
#: 1e5 Hz (3.6e8 samples) took 5.6 GB before failing.
MAX_SAMPLES = 10_000_000


class _Closed(BaseModel):
    model_config = ConfigDict(extra="forbid")


class Configuration(_Closed):
    """One form of the actual plant, from time ``t`` on."""

    t: float = Field(ge=0)
    frame: str
    overrides: dict[str, Any] = Field(default_factory=dict)
    #: The form's name in the results; unset: ``frame``.  Name a plant that overrides put outside
    #: the model space (a boundary condition no model has) by what it is.
    name: str | None = Field(default=None, min_length=1, max_length=64, pattern=r"^[A-Za-z0-9_.+-]+$")

    @property
    def form_name(self) -> str:
        return self.name or self.frame


class ControllerSettings(_Closed):
    """The controller: sensing, weights, initial model, sampling and the time a redesign takes."""

    sensing: Literal["disp-vel", "moment-rate"] = "disp-vel"
    pairs: int | None = Field(default=None, ge=1)
    q: Literal["energy", "inverse-eig"] = "energy"
    #: R = r I; "auto": the largest r whose sampled loop damps the first mode to ``damping_target``
    #: on the evaluation model within the margins (cmr_kb.control.tuning).
    r: Annotated[float, Field(gt=0, allow_inf_nan=False)] | Literal["auto"] = Field(
        default="auto", union_mode="left_to_right"
    )
    damping_target: float = Field(default=0.05, gt=0, lt=1, allow_inf_nan=False)
    #: "sampled": the design at the controller's own rate_hz and delay (cmr_kb.control.sampled);
    #: "continuous": the continuous design of Sec. III, run sampled.
    design: Literal["sampled", "continuous"] = "sampled"
    #: Sampled designs: the roll-off filter's corner on every output, as a multiple of the design
    #: model's first elastic frequency (cmr_kb.control.rolloff); "none": G acts on the outputs.
    rolloff: Annotated[float, Field(ge=0.1, le=1000, allow_inf_nan=False)] | Literal["none"] = Field(
        default=3.0, union_mode="left_to_right"
    )
    n_modes: int | None = Field(default=None, ge=1, le=20)
    initial_model: str
    initial_parameters: dict[str, Any] = Field(default_factory=dict)
    rate_hz: float = Field(default=500.0, gt=0, le=1e5, allow_inf_nan=False)
    delay: bool = True
    #: At most the longest run: a decision applied later than the run's end never applies.
    latency_s: float = Field(default=0.5, ge=0, le=3600, allow_inf_nan=False)
    #: The actuators' applied forces are measured (a load cell in series with each), so the loop
    #: sees an actuator that delivers less than commanded (cmr_kb.loop.guard.ActuatorCheck).
    force_sensor: bool = False


class PlantSettings(_Closed):
    """The actual plant's mesh and which of its modes the time simulation keeps."""

    elements: int | None = Field(default=None, ge=1, le=400)
    modes_below_hz: float | None = Field(default=None, gt=0, allow_inf_nan=False)


class PacketSettings(_Closed):
    """A packet every ``period_s``: the true plant's modes with uniform multiplicative noise
    (``packets``), or the modes extracted from the last ``window_s`` of sensor data with sensor
    noise ``noise`` x each channel's RMS (``signals``)."""

    source: str = "packets"
    period_s: float = Field(default=0.5, gt=0, allow_inf_nan=False)
    noise: float = Field(default=0.10, ge=0, lt=1, allow_inf_nan=False)
    window_s: float = Field(default=10.0, gt=0, le=3600, allow_inf_nan=False)
    #: How a ``signals`` window becomes modes: ``era`` (OKID/ERA with the measured force and the
    #: controller's commands as inputs, cmr_kb.measure.subspace) or ``frf`` (H1 FRFs of the force
    #: and peak extraction, cmr_kb.measure.frf).
    method: Literal["era", "frf"] = "era"
    #: Modes per packet, the lowest first; unset: the knowledge file's NM.  The paper's packets
    #: carry the first mode only (Sec. VI), ``modes = 1``.
    modes: int | None = Field(default=None, ge=1, le=50)


class ProbeSettings(_Closed):
    """A probing signal the actuators add to their commands when the monitor requests one
    (cmr_kb.loop.probe); none unless the scenario has a ``[probe]`` table."""

    signal: Literal["chirp", "burst"] = "chirp"
    duration_s: float = Field(default=2.0, gt=0, le=60, allow_inf_nan=False)
    #: The probe's largest peak [N] (N m for moment-rate patches), at most ``actuator_limit``.
    amplitude: float = Field(gt=0, allow_inf_nan=False)
    #: The largest command an actuator takes [N]: the probe's peak is at most this less the
    #: largest feedback command of the last window.
    actuator_limit: float = Field(gt=0, allow_inf_nan=False)
    #: The largest velocity [m/s] (rad/s for moment-rate) a controller sensor may read while
    #: the probe runs; the probe stops at the first sample beyond it.
    vibration_budget: float = Field(gt=0, allow_inf_nan=False)


class Impulse(_Closed):
    """A hammer blow: ``amplitude`` [N s] at ``x`` [m] at time ``t`` [s]."""

    t: float = Field(ge=0, allow_inf_nan=False)
    x: float = Field(ge=0, allow_inf_nan=False)
    amplitude: float = Field(allow_inf_nan=False)


class RandomForce(_Closed):
    """White force, constant over each controller sample, std ``std`` [N] at ``x`` [m]."""

    x: float = Field(ge=0, allow_inf_nan=False)
    std: float = Field(ge=0, allow_inf_nan=False)
    t_start: float = Field(default=0.0, ge=0, allow_inf_nan=False)
    t_end: float | None = Field(default=None, ge=0, allow_inf_nan=False)


class Disturbances(_Closed):
    impulse: list[Impulse] = Field(default_factory=list)
    random_force: list[RandomForce] = Field(default_factory=list)


class SensorNoise(_Closed):
    """Gaussian noise added to every controller output, std in the output's own units."""

    std: float = Field(default=0.0, ge=0, allow_inf_nan=False)


class Scenario(_Closed):
    """A loop scenario (the validated file)."""

    name: str
    description: str = ""
    knowledge: str = "beams.toml"
    duration: float = Field(gt=0, le=3600, allow_inf_nan=False)
    damping_ratio: float = Field(default=0.005, ge=0, lt=1, allow_inf_nan=False)
    methods: list[str] = Field(default_factory=lambda: list(ACCEPTED_METHODS), min_length=1)
    seed: int = Field(default=0, ge=0)
    response_x: float | None = Field(default=None, ge=0, allow_inf_nan=False)
    configuration: list[Configuration] = Field(min_length=1)
    controller: ControllerSettings
    plant: PlantSettings = Field(default_factory=PlantSettings)
    packets: PacketSettings = Field(default_factory=PacketSettings)
    disturbance: Disturbances = Field(default_factory=Disturbances)
    sensor_noise: SensorNoise = Field(default_factory=SensorNoise)
    probe: ProbeSettings | None = None
    fault: list[Fault] = Field(default_factory=list)

    @property
    def switch_times(self) -> list[float]:
        return [c.t for c in self.configuration[1:]]


@dataclass
class LoadedScenario:
    """A validated scenario with its knowledge base and where it came from."""

    scenario: Scenario
    kb: KnowledgeBase
    path: Path | None

    @property
    def name(self) -> str:
        return self.scenario.name


def shipped_scenarios_dir() -> Path:
    """The shipped scenarios: ``cmr_kb/scenarios`` in a wheel, ``scenarios/`` in a checkout."""
    return shipped_data_dir("scenarios", "siso_sequence.toml")


def default_scenario_path() -> Path:
    """The default scenario, the paper's SISO sequence."""
    return shipped_scenarios_dir() / "siso_sequence.toml"


def scenario_path(name_or_path: str | Path) -> Path:
    """A path as given, or the shipped scenario of that name (``siso_sequence``, ``faults/crack``)."""
    path = Path(name_or_path)
    if path.exists() or path.suffix:
        return path
    shipped = shipped_scenarios_dir() / f"{path}.toml"
    return shipped if len(path.parts) == 1 or shipped.is_file() else path


def knowledge_path_for(ref: str, base: Path | None) -> Path:
    """The knowledge file an input names: absolute, beside the input (``base``), else shipped."""
    path = Path(ref)
    if path.is_absolute():
        return path
    if base is not None and (base / path).is_file():
        return base / path
    return shipped_knowledge_dir() / path


def _check_positions(spec: BeamSpec) -> None:
    """Every position of the plant or model on the beam (as the knowledge-file check does)."""
    positions = [("sensors_x", x) for x in spec.sensors_x] + [("actuators_x", x) for x in spec.actuators_x]
    positions += [("supports", x) for x in spec.supports] + [("masses", m[0]) for m in spec.masses]
    positions += [("springs", k[0]) for k in spec.springs]
    if spec.excitation_x is not None:
        positions.append(("excitation_x", spec.excitation_x))
    for slot, x in positions:
        if not 0 <= x <= spec.length:
            raise ModelError(f"{slot}: x = {x:g} m is outside the beam [0, {spec.length:g}] m")


#: Slots a scenario sets elsewhere: the mesh in [plant], the damping at the top level.
_SET_ELSEWHERE = {
    "elements": "[plant] elements",
    "damping_ratio": "the top-level damping_ratio",
    "is_a": None,
    "doc": None,
}


def _check_slots(slots: dict[str, Any], where: tuple[Any, ...], path: Path | None, lines: "_ScenarioLines") -> None:
    """Slot overrides are slots of the knowledge format, with its types and bounds."""
    from pydantic import ValidationError

    label = f"{where[0]}.{where[-1]}"
    for slot in slots:
        if slot not in FrameSlots.model_fields or (slot in _SET_ELSEWHERE and _SET_ELSEWHERE[slot] is None):
            raise InputFormatError(f"{label}: unknown slot '{slot}'", path, lines.line_of(where))
        if slot in _SET_ELSEWHERE:
            raise InputFormatError(
                f"{label}: '{slot}' is set by {_SET_ELSEWHERE[slot]}, not per configuration", path, lines.line_of(where)
            )
    try:
        FrameSlots.model_validate(slots)
    except ValidationError as exc:
        err = exc.errors()[0]
        loc = ".".join(str(p) for p in err["loc"])
        raise InputFormatError(f"{label}.{loc}: {err['msg']}", path, lines.line_of(where)) from None


def check_methods(
    methods: list[str], origin: str = "methods", path: Path | None = None, line: int | None = None
) -> list[str]:
    """The method names, each accepted once; a one-line error otherwise.

    From a file (``path``) the error is an InputFormatError at ``path:line``; from
    the command line (``origin="--method"``) a CmrKbError naming the option.
    """

    def fail(message: str) -> CmrKbError:
        if path is None:
            return CmrKbError(f"{origin}: {message}")
        return InputFormatError(f"{origin}: {message}", path, line)

    for method in methods:
        if method not in ACCEPTED_METHODS:
            raise fail(f"unknown method '{method}' (choose from {', '.join(ACCEPTED_METHODS)})")
    if len(set(methods)) != len(methods):
        raise fail("a method is listed twice")
    if not methods:
        raise fail("no method given")
    return list(methods)


def parse_scenario(text: str, path: Path | None = None, knowledge: str | Path | None = None) -> LoadedScenario:
    """Validate scenario text (``path`` for messages and for a relative knowledge file).

    ``knowledge`` replaces the scenario's knowledge file (``cmr-kb --kb``).
    """
    from cmr_kb.control import instrumentation
    from cmr_kb.inputs import parse_toml, validate_file_model
    from cmr_kb.structures import spec_for_frame

    data, index = parse_toml(text, path, InputFormatError)
    lines = _ScenarioLines(index, text)
    scenario = validate_file_model(Scenario, data, path or "<scenario>", lines, InputFormatError)
    times = [c.t for c in scenario.configuration]
    if times[0] != 0:
        raise InputFormatError(
            "configuration: the first configuration must start at t = 0", path, lines.line_of(("configuration", 0, "t"))
        )
    for i, (a, b) in enumerate(zip(times, times[1:]), start=1):
        if b <= a:
            raise InputFormatError(
                f"configuration: times must increase ({b:g} s after {a:g} s)",
                path,
                lines.line_of(("configuration", i, "t")),
            )
    rate = scenario.controller.rate_hz
    samples = scenario.duration * rate
    if samples > MAX_SAMPLES:
        raise InputFormatError(
            f"duration: {scenario.duration:g} s at controller.rate_hz = {rate:g} Hz is "
            f"{samples:.4g} samples, more than a run may have ({MAX_SAMPLES:,}; every "
            "sample of every method's loop is kept for the report)",
            path,
            lines.line_of(("duration",)),
        )
    for i, (a, b) in enumerate(zip(times, times[1:]), start=1):
        # The runner switches the plant at the nearest sample: two changes on one sample
        # would leave the first one no time at all.
        if round(b * rate) <= round(a * rate):
            raise InputFormatError(
                f"configuration: t = {b:g} s is not one controller sample (1/{rate:g} Hz = "
                f"{1 / rate:g} s) after the configuration before it ({a:g} s)",
                path,
                lines.line_of(("configuration", i, "t")),
            )
    if times[-1] >= scenario.duration:
        raise InputFormatError(
            f"configuration: the last one starts at t = {times[-1]:g} s, not before the end "
            f"of the run (duration = {scenario.duration:g} s)",
            path,
            lines.line_of(("configuration", len(times) - 1, "t")),
        )
    check_methods(scenario.methods, "methods", path or Path("<scenario>"), lines.line_of(("methods",)))
    if scenario.packets.source not in PACKET_SOURCES:
        raise InputFormatError(
            f"packets.source: '{scenario.packets.source}' is not available (only "
            f"{', '.join(PACKET_SOURCES)}: modal data of the true plant, or the loop's own sensor data)",
            path,
            lines.line_of(("packets", "source")),
        )
    if scenario.packets.source == "signals":
        if not scenario.disturbance.random_force:
            raise InputFormatError(
                "packets.source: 'signals' measures the response to a random force: add a "
                "[[disturbance.random_force]] (the first one is the measured excitation)",
                path,
                lines.line_of(("packets", "source")),
            )
        if scenario.packets.window_s >= scenario.duration:
            raise InputFormatError(
                f"packets.window_s: {scenario.packets.window_s:g} s is not shorter than the run "
                f"(duration = {scenario.duration:g} s): no window would ever fill",
                path,
                lines.line_of(("packets", "window_s")),
            )
        if scenario.packets.window_s < scenario.packets.period_s:
            raise InputFormatError(
                "packets.window_s: shorter than packets.period_s (data between windows would never be measured)",
                path,
                lines.line_of(("packets", "window_s")),
            )
    kb = load_knowledge(
        Path(knowledge)
        if knowledge is not None
        else knowledge_path_for(scenario.knowledge, path.parent if path else None)
    )
    modes = scenario.packets.modes
    if modes is not None and modes < kb.monitoring.min_modes:
        raise InputFormatError(
            f"packets.modes: {modes} mode(s) per packet, fewer than the knowledge file's "
            f"[monitoring] min_modes = {kb.monitoring.min_modes}: the monitor would refuse "
            "every packet",
            path,
            lines.line_of(("packets", "modes")),
        )
    c = scenario.controller
    checks: list[tuple[tuple[str | int, ...], Any, tuple[str | int, ...], Any]] = [
        (("configuration", i, "frame"), cfg.frame, ("configuration", i, "overrides"), cfg.overrides)
        for i, cfg in enumerate(scenario.configuration)
    ]
    checks.append(
        (("controller", "initial_model"), c.initial_model, ("controller", "initial_parameters"), c.initial_parameters)
    )
    for key, frame, slots_where, overrides in checks:
        if frame not in kb.frames or frame not in kb.candidates():
            raise InputFormatError(
                f"{key[0]}.{key[-1]}: unknown model '{frame}' (models: {', '.join(kb.candidates())})",
                path,
                lines.line_of(key),
            )
        _check_slots(overrides, slots_where, path, lines)
        try:
            spec = spec_for_frame(kb, frame, overrides)
            _check_positions(spec)
            instrumentation(c.sensing, spec.actuators_x, c.pairs)
        except (ModelError, DesignError) as exc:
            raise InputFormatError(
                f"{slots_where[0]}.{slots_where[-1]}: {exc}", path, lines.line_of(slots_where)
            ) from None
        if key[0] == "configuration":
            shape = (spec.length, spec.elements)
            if key[1] == 0:
                first_shape = shape
            elif shape != first_shape:
                raise InputFormatError(
                    f"configuration.overrides: length {spec.length:g} m and {spec.elements} "
                    f"elements differ from the first configuration's ({first_shape[0]:g} m, "
                    f"{first_shape[1]}): the fields carry over only on one beam and mesh",
                    path,
                    lines.line_of(slots_where),
                )
        for label, x in (("response_x", scenario.response_x),):
            if x is not None and x > spec.length:
                raise InputFormatError(
                    f"{label}: x = {x:g} m is beyond the beam length {spec.length:g} m", path, lines.line_of((label,))
                )
    length = spec_for_frame(kb, scenario.configuration[0].frame, scenario.configuration[0].overrides).length
    for kind, items in (("impulse", scenario.disturbance.impulse), ("random_force", scenario.disturbance.random_force)):
        for item in items:
            if item.x > length:
                raise InputFormatError(
                    f"disturbance.{kind}: x = {item.x:g} m is beyond the beam length {length:g} m",
                    path,
                    lines.line_of(("disturbance", kind)),
                )
            start = item.t if kind == "impulse" else item.t_start
            if start >= scenario.duration:
                raise InputFormatError(
                    f"disturbance.{kind}: starts at t = {start:g} s, after the end of the run "
                    f"({scenario.duration:g} s)",
                    path,
                    lines.line_of(("disturbance", kind)),
                )
            if kind == "random_force" and item.t_end is not None and item.t_end <= item.t_start:
                raise InputFormatError(
                    f"disturbance.random_force: t_end = {item.t_end:g} s is not after t_start = {item.t_start:g} s",
                    path,
                    lines.line_of(("disturbance", kind)),
                )
    if scenario.plant.modes_below_hz is not None and scenario.plant.modes_below_hz > 0.5 * c.rate_hz:
        raise InputFormatError(
            f"plant.modes_below_hz: {scenario.plant.modes_below_hz:g} Hz is above the Nyquist "
            f"frequency of the controller ({0.5 * c.rate_hz:g} Hz)",
            path,
            lines.line_of(("plant", "modes_below_hz")),
        )
    if scenario.packets.period_s < 1.0 / c.rate_hz:
        raise InputFormatError(
            "packets.period_s: shorter than one controller sample", path, lines.line_of(("packets", "period_s"))
        )
    probe = scenario.probe
    if probe is not None and probe.amplitude > probe.actuator_limit:
        raise InputFormatError(
            f"probe.amplitude: {probe.amplitude:g} is above probe.actuator_limit = {probe.actuator_limit:g}",
            path,
            lines.line_of(("probe", "amplitude")),
        )
    if scenario.fault:
        _check_fault_tables(scenario, kb, path, lines)
    return LoadedScenario(scenario, kb, path)


def _check_fault_tables(scenario: Scenario, kb: KnowledgeBase, path: Path | None, lines: "_ScenarioLines") -> None:
    """The ``[[fault]]`` tables against the plant: sensors that exist, times in the run, forms that exist."""
    from cmr_kb.control import instrumentation
    from cmr_kb.structures import spec_for_frame

    first = scenario.configuration[0]
    spec = spec_for_frame(kb, first.frame, first.overrides)
    c = scenario.controller
    outputs = len(instrumentation(c.sensing, spec.actuators_x, c.pairs)[1])
    elements = scenario.plant.elements or 4 * spec.elements

    def fail(message: str, key: tuple[Any, ...]) -> InputFormatError:
        return InputFormatError(message, path, lines.line_of(key))

    def check_form(i: int, frame: str, overrides: dict[str, Any]) -> None:
        key = ("fault", max(i, 0))
        label = f"fault[{i}]" if i >= 0 else "fault"
        if frame not in kb.frames or frame not in kb.candidates():
            raise fail(f"{label}: unknown model '{frame}' (models: {', '.join(kb.candidates())})", key + ("frame",))
        if i >= 0:
            _check_slots(overrides, key + ("overrides",), path, lines)
        try:
            new = spec_for_frame(kb, frame, overrides)
            _check_positions(new)
            instrumentation(c.sensing, new.actuators_x, c.pairs)
        except (ModelError, DesignError) as exc:
            raise fail(f"{label}: {exc}", key) from None
        if (new.length, new.elements) != (spec.length, spec.elements):
            raise fail(
                f"{label}: length {new.length:g} m and {new.elements} elements differ from the first "
                f"configuration's: the fields carry over only on one beam and mesh",
                key,
            )

    check_faults(
        scenario,
        length=spec.length,
        packet_sensors=spec.sensors_x,
        outputs=outputs,
        plant_elements=elements,
        fail=fail,
        check_form=check_form,
    )


class _ScenarioLines:
    """Line numbers for scenario keys, numbering the ``[[configuration]]`` tables.

    TomlLineIndex maps each key path to its first line; in an array of tables the
    i-th table's keys need the i-th header and the keys below it.
    """

    def __init__(self, index: TomlLineIndex, text: str):
        self.index = index
        self.arrays: dict[str, list[tuple[int, dict[str, int]]]] = {"configuration": [], "fault": []}
        self.blocks = self.arrays["configuration"]
        current: dict[str, int] | None = None
        for number, line in enumerate(text.splitlines(), start=1):
            stripped = line.split("#")[0].strip()
            if stripped.startswith("["):
                current = None
                name = stripped.replace(" ", "")[2:-2] if stripped.replace(" ", "").startswith("[[") else ""
                if name in self.arrays:
                    current = {}
                    self.arrays[name].append((number, current))
            elif current is not None and "=" in stripped:
                current.setdefault(stripped.split("=")[0].strip(), number)

    def line_of(self, path: tuple[Any, ...]) -> int | None:
        blocks = self.arrays.get(str(path[0])) if path else None
        if blocks is not None and len(path) >= 2 and isinstance(path[1], int) and path[1] < len(blocks):
            header, keys = blocks[path[1]]
            # A [[fault]] error's location holds the kind (the union's tag) before the key.
            for key in path[2:]:
                if str(key) in keys:
                    return keys[str(key)]
            return header
        return self.index.line_of(path)


def load_scenario(path: str | Path, knowledge: str | Path | None = None) -> LoadedScenario:
    """Read and validate a scenario file (a path, or the name of a shipped scenario).

    ``knowledge`` replaces the knowledge file the scenario names.
    """
    from cmr_kb.inputs import read_input_text

    given = Path(path)
    path = scenario_path(path)
    if not path.exists() and not given.suffix and len(given.parts) == 1:
        # A name that is no shipped scenario: say which names there are.
        names = ", ".join(shipped_names(shipped_scenarios_dir()))
        raise InputFormatError(f"no shipped scenario '{given}' and no such file (shipped: {names})", path)
    return parse_scenario(read_input_text(path, "scenario file", InputFormatError), path, knowledge)
