"""Campaign files: a study, a grid of conditions, replicates, and the metrics to summarise.

A campaign is a TOML file (docs/reference/formats.md, "Campaign")::

    name = "identification_accuracy"
    study = "identification"        # identification | false-alarm | parameters | loop | study
    knowledge = "beams.toml"        # beside the campaign file, else the shipped knowledge/
    seed = 2026                     # with each trial's grid coordinates: the trial's seed
    replicates = 20                 # trials per grid point

    [grid]
    noise = [0.0, 0.05, 0.10, 0.20] # packet (or sensor) noise, a fraction
    frames = ["ClFree", "ClMass"]   # the true plants; default: every model of the knowledge file
    offset = [0.0, 0.3]             # EI and rhoA of the plant drawn within +-offset of nominal
    search = ["best-first"]
    source = ["packets"]            # packets (modal data + noise) | signals (simulate, FRF, modes)

Every problem is reported as ``file:line: message`` (InputFormatError), before any trial runs.
"""

from __future__ import annotations

import hashlib
import itertools
import json
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Any, Iterator, Literal

from pydantic import BaseModel, ConfigDict, Field

from cmr_kb.errors import InputFormatError
from cmr_kb.identify import SEARCHES
from cmr_kb.kb import KnowledgeBase, load_knowledge
from cmr_kb.kb.paths import shipped_data_dir
from cmr_kb.loop.scenario import knowledge_path_for, load_scenario, scenario_path

__all__ = [
    "CampaignSpec",
    "LoadedCampaign",
    "Trial",
    "STUDIES",
    "SOURCES",
    "METRICS",
    "load_campaign",
    "parse_campaign",
    "shipped_campaigns_dir",
    "campaign_path",
]

#: What a campaign can measure, one trial function each (cmr_kb.campaign.run).
STUDIES = ("identification", "false-alarm", "parameters", "loop", "study")

#: Where a trial's modal data come from: the true plant's modes with multiplicative noise
#: (``packets``, as the loop's packets), or a simulated modal test with sensor noise, its
#: FRFs and the modes extracted from them (``signals``, seconds per trial).
SOURCES = ("packets", "signals")

#: The metrics each study records per trial (``metrics`` picks the ones summarised).
METRICS: dict[str, tuple[str, ...]] = {
    "identification": ("accuracy", "J", "evaluations"),
    "false-alarm": ("alarms_per_hour", "swaps_per_hour", "beyond_tolerance"),
    "parameters": ("EI_error_pct", "rhoA_error_pct", "wave_speed_error_pct", "accuracy"),
    "loop": ("first_mode_damping", "gain_error_pct", "param_error_pct"),
    "study": (
        "cmr_stable",
        "cmr_cost_below_both",
        "cmr_damping_at_least_fixed",
        "cmr_settles_faster",
        "est_or_fixed_unstable",
    ),
}

#: Axes a study takes only when the grid names them (after its own axes, so that a campaign
#: without them keeps its trials' coordinates and random streams).
OPTIONAL_AXES: dict[str, tuple[str, ...]] = {
    "identification": ("modes", "sensors"),
    "parameters": ("modes", "sensors"),
    "false-alarm": (),
    "loop": (),
    "study": (),
}

#: The grid axes each study uses, in the order of a trial's coordinates.
AXES: dict[str, tuple[str, ...]] = {
    "identification": ("noise", "frames", "offset", "search", "source"),
    "false-alarm": ("noise", "tolerance", "frames"),
    "parameters": ("noise", "frames", "offset", "source"),
    "loop": ("noise",),
    "study": (),
}


class _Closed(BaseModel):
    model_config = ConfigDict(extra="forbid")


_Fraction = Field(ge=0, lt=1, allow_inf_nan=False)


class Grid(_Closed):
    """The conditions; the campaign runs every combination the study uses, ``replicates`` times."""

    noise: list[float] = Field(default_factory=lambda: [0.1], min_length=1, max_length=100)
    frames: list[str] | None = Field(default=None, min_length=1, max_length=1000)
    offset: list[float] = Field(default_factory=lambda: [0.0], min_length=1, max_length=100)
    search: list[str] = Field(default_factory=lambda: ["best-first"], min_length=1)
    source: list[str] = Field(default_factory=lambda: ["packets"], min_length=1)
    tolerance: list[float] | None = Field(default=None, min_length=1, max_length=100)
    #: Modes per packet (the lowest first); unset: the knowledge file's NM.
    modes: list[Annotated[int, Field(ge=1, le=50)]] | None = Field(default=None, min_length=1, max_length=50)
    #: Sensor sets [m], one per grid point: the packet's shapes at these positions only; unset:
    #: each model's own sensors_x.
    sensors: (
        list[Annotated[list[Annotated[float, Field(allow_inf_nan=False)]], Field(min_length=1, max_length=100)]] | None
    ) = Field(default=None, min_length=1, max_length=100)


class FalseAlarmSettings(_Closed):
    """A false-alarm trial: ``packets`` packets of the unchanged plant, one every ``period_s``."""

    packets: int = Field(default=120, ge=1, le=100_000)
    period_s: float = Field(default=0.5, gt=0, le=3600, allow_inf_nan=False)


class PlantSpread(_Closed):
    """A study's random plants: each factor drawn uniformly within +-``spread`` of the scenario's value."""

    #: EI and rhoA (one beam: one factor each per plant, every configuration), and each
    #: configuration's own payload and end springs (tip_mass, tip_inertia, left_k, left_kr,
    #: right_k, right_kr where the form has them).
    spread: float = Field(default=0.20, ge=0, lt=1, allow_inf_nan=False)


class CampaignSpec(_Closed):
    """A campaign (the validated file)."""

    name: str = Field(min_length=1, max_length=200, pattern=r"^[A-Za-z0-9_.-]+$")
    description: str = ""
    study: Literal["identification", "false-alarm", "parameters", "loop", "study"]
    knowledge: str = "beams.toml"
    seed: int = Field(default=0, ge=0, lt=2**63)
    replicates: int = Field(default=10, ge=1, le=1_000_000)
    identify: Literal["model", "cycle"] = "cycle"
    metrics: list[str] | None = None
    scenario: str | None = None
    grid: Grid = Field(default_factory=Grid)
    false_alarm: FalseAlarmSettings = Field(default_factory=FalseAlarmSettings)
    plants: PlantSpread = Field(default_factory=PlantSpread)


@dataclass(frozen=True)
class Trial:
    """One trial: its grid coordinates (axis -> value), replicate, and stable identity."""

    coordinates: tuple[tuple[str, Any], ...]
    indices: tuple[int, ...]
    replicate: int

    @property
    def key(self) -> str:
        """The trial's identity in the results file (stable across runs and worker counts)."""
        parts = [f"{axis}={value}" for axis, value in self.coordinates]
        return "|".join(parts + [f"rep={self.replicate}"])

    @property
    def spawn_key(self) -> tuple[int, ...]:
        """The trial's place in the grid: with the campaign seed, its SeedSequence."""
        return self.indices + (self.replicate,)

    def value(self, axis: str, default: Any = None) -> Any:
        """The trial's value on ``axis``; ``default`` where the campaign has no such axis."""
        return dict(self.coordinates).get(axis, default)


@dataclass
class LoadedCampaign:
    """A validated campaign with its knowledge base, where it came from and its fingerprint."""

    spec: CampaignSpec
    kb: KnowledgeBase
    knowledge_text: str
    knowledge_path: Path
    path: Path | None
    scenario_text: str | None = None

    @property
    def axes(self) -> tuple[str, ...]:
        study = self.spec.study
        return AXES[study] + tuple(a for a in OPTIONAL_AXES[study] if getattr(self.spec.grid, a) is not None)

    def axis_values(self, axis: str) -> list[Any]:
        g = self.spec.grid
        if axis == "frames":
            return list(g.frames) if g.frames is not None else self.kb.candidates()
        if axis == "tolerance":
            return list(g.tolerance) if g.tolerance is not None else [self.kb.monitoring.tolerance]
        return list(getattr(g, axis))

    def trials(self) -> Iterator[Trial]:
        """Every trial, in grid order (replicates innermost)."""
        axes = self.axes
        values = [self.axis_values(a) for a in axes]
        for indices in itertools.product(*(range(len(v)) for v in values)):
            coords = tuple((a, values[i][j]) for i, (a, j) in enumerate(zip(axes, indices)))
            for rep in range(self.spec.replicates):
                yield Trial(coords, tuple(indices), rep)

    @property
    def trial_count(self) -> int:
        n = self.spec.replicates
        for a in self.axes:
            n *= len(self.axis_values(a))
        return n

    @property
    def metrics(self) -> list[str]:
        return list(self.spec.metrics) if self.spec.metrics is not None else list(METRICS[self.spec.study])

    @property
    def fingerprint(self) -> str:
        """What a results file belongs to: the spec and the knowledge (and scenario) text."""
        payload = json.dumps(
            [self.spec.model_dump(mode="json"), self.knowledge_text, self.scenario_text], sort_keys=True
        )
        return hashlib.sha256(payload.encode()).hexdigest()[:16]


def shipped_campaigns_dir() -> Path:
    """The folder of shipped campaign files (``campaigns/``; ``cmr_kb/campaigns`` in a wheel)."""
    return shipped_data_dir("campaigns", "identification_accuracy.toml")


def campaign_path(name_or_path: str | Path) -> Path:
    """A path as given, or the shipped campaign of that name (``false_alarms``)."""
    path = Path(name_or_path)
    if path.exists() or path.suffix or len(path.parts) > 1:
        return path
    return shipped_campaigns_dir() / f"{path}.toml"


def parse_campaign(text: str, path: Path | None = None, knowledge: str | Path | None = None) -> LoadedCampaign:
    """Validate campaign text (``path`` for messages and for a relative knowledge file).

    ``knowledge`` replaces the campaign's knowledge file (``cmr-kb --kb``).
    """
    from cmr_kb.inputs import parse_toml, read_input_text, validate_file_model

    where = path or Path("<campaign>")
    data, lines = parse_toml(text, path, InputFormatError)
    spec = validate_file_model(CampaignSpec, data, where, lines, InputFormatError)

    def fail(message: str, *key: Any) -> InputFormatError:
        return InputFormatError(message, where, lines.line_of(tuple(key)))

    g = spec.grid
    for axis in ("noise", "offset"):
        for v in getattr(g, axis):
            if not 0 <= v < 1:
                raise fail(f"grid.{axis}: {v:g} is not a fraction in [0, 1)", "grid", axis)
    for s in g.search:
        if s not in SEARCHES:
            raise fail(f"grid.search: unknown search '{s}' (choose from {', '.join(SEARCHES)})", "grid", "search")
    for s in g.source:
        if s not in SOURCES:
            raise fail(f"grid.source: unknown source '{s}' (choose from {', '.join(SOURCES)})", "grid", "source")
    for axis in ("noise", "offset", "search", "source", "frames", "tolerance"):
        values = getattr(g, axis)
        if values is not None and len(set(values)) != len(values):
            raise fail(f"grid.{axis}: a value is listed twice (the trials would repeat)", "grid", axis)
    if g.tolerance is not None:
        for v in g.tolerance:
            if not (v > 0 and v < 1e6):
                raise fail(f"grid.tolerance: {v:g} is not a positive tolerance on h", "grid", "tolerance")
    unused = [
        a
        for a in ("offset", "search", "source", "tolerance", "modes", "sensors")
        if a not in AXES[spec.study] + OPTIONAL_AXES[spec.study] and a in data.get("grid", {})
    ]
    if unused:
        raise fail(
            f"grid.{unused[0]}: not an axis of the {spec.study} study (its axes: "
            f"{', '.join(AXES[spec.study] + OPTIONAL_AXES[spec.study])})",
            "grid",
            unused[0],
        )
    for axis in ("modes", "sensors"):
        values = getattr(g, axis)
        if values is not None and len({repr(v) for v in values}) != len(values):
            raise fail(f"grid.{axis}: a value is listed twice (the trials would repeat)", "grid", axis)
    if spec.metrics is not None:
        for m in spec.metrics:
            if m not in METRICS[spec.study]:
                raise fail(
                    f"metrics: '{m}' is not a metric of the {spec.study} study (choose from "
                    f"{', '.join(METRICS[spec.study])})",
                    "metrics",
                )
    if "plants" in data and spec.study != "study":
        raise fail(f"plants: only a study campaign draws plants (this campaign's study is {spec.study})", "plants")
    scenario_text = None
    if spec.study in ("loop", "study"):
        if spec.scenario is None:
            raise fail(f"scenario: a {spec.study} campaign names its scenario (a file or a shipped name)", "study")
        if spec.identify != "cycle" or "frames" in data.get("grid", {}):
            raise fail(f"grid.frames: a {spec.study} campaign's plants are its scenario's", "grid")
        if spec.study == "study" and data.get("grid"):
            raise fail("grid: a study campaign has no grid (its plants are drawn: [plants] spread, replicates)", "grid")
        scenario_file = scenario_path(spec.scenario)
        if not scenario_file.is_absolute() and path is not None and (path.parent / scenario_file).is_file():
            scenario_file = path.parent / scenario_file
        loaded = load_scenario(scenario_file, knowledge)
        scenario_text = read_input_text(scenario_file, "scenario file", InputFormatError)
        if spec.study == "study" and sorted(loaded.scenario.methods) != ["cmr", "est", "fixed"]:
            raise fail(
                "scenario: a study compares CMR, EST and Fixed; its scenario must run all three "
                f"(it runs {', '.join(loaded.scenario.methods)})",
                "scenario",
            )
        spec = spec.model_copy(update={"scenario": str(scenario_file)})
        kb_path = (
            Path(knowledge)
            if knowledge is not None
            else knowledge_path_for(loaded.scenario.knowledge, scenario_file.parent)
        )
    else:
        if spec.scenario is not None:
            raise fail(
                f"scenario: only a loop or study campaign runs a scenario (this campaign's study is {spec.study})",
                "scenario",
            )
        kb_path = (
            Path(knowledge)
            if knowledge is not None
            else knowledge_path_for(spec.knowledge, path.parent if path else None)
        )
    knowledge_text = read_input_text(kb_path, "knowledge file", InputFormatError)
    kb = load_knowledge(kb_path)
    models = kb.candidates()
    for frame in g.frames or ():
        if frame not in models:
            raise fail(f"grid.frames: unknown model '{frame}' (models: {', '.join(models)})", "grid", "frames")
    for i, sensor_set in enumerate(g.sensors or ()):
        for frame in g.frames or models:
            length = float(kb.slot_values(frame)["length"])
            outside = [x for x in sensor_set if not 0 <= x <= length]
            if outside:
                raise fail(
                    f"grid.sensors[{i}]: x = {outside[0]:g} m is outside {frame}'s beam [0, {length:g}] m",
                    "grid",
                    "sensors",
                )
        if len(set(sensor_set)) != len(sensor_set):
            raise fail(f"grid.sensors[{i}]: a position is listed twice", "grid", "sensors")
    if spec.study == "false-alarm" and g.frames is None:
        raise fail("grid.frames: a false-alarm study names the model in use (its plant is that model)", "grid")
    loaded_campaign = LoadedCampaign(spec, kb, knowledge_text, kb_path, path, scenario_text)
    if loaded_campaign.trial_count > 10_000_000:
        raise fail(f"{loaded_campaign.trial_count} trials: more than 10,000,000 (split the campaign)", "replicates")
    return loaded_campaign


def load_campaign(path: str | Path, knowledge: str | Path | None = None) -> LoadedCampaign:
    """Read and validate a campaign file (a path, or the name of a shipped campaign)."""
    from cmr_kb.inputs import read_input_text

    path = campaign_path(path)
    return parse_campaign(read_input_text(path, "campaign file", InputFormatError), path, knowledge)
