"""Reading and validating knowledge files.

Validation runs in two passes.  The first checks each table on its own with
pydantic (types, units that must be positive, the end-condition vocabulary,
misspelled slots).  The second checks what only the whole file can tell:
unknown parents, cycles, the single root, levels that descend, slots every
model needs, and positions that must lie on the (inherited) beam length.
All problems found are reported together, each as ``file:line: message``.
"""

from __future__ import annotations

import difflib
from pathlib import Path
from typing import Any, Callable

import networkx as nx
from pydantic import BaseModel, ValidationError

from cmr_kb.errors import QUOTE_LIMIT, KnowledgeFileError, Problem
from cmr_kb.inputs import parse_toml, read_input_text
from cmr_kb.kb.frames import Frame, KnowledgeBase
from cmr_kb.kb.physics import physical_problems
from cmr_kb.kb.rulespec import RuleSpec, parse_rule_tables
from cmr_kb.kb.schema import (
    FrameSlots,
    KnowledgeHeader,
    MonitoringSettings,
    ParameterBounds,
    parameter_table_problems,
)
from cmr_kb.toml_lines import TomlLineIndex

__all__ = ["load_knowledge", "parse_knowledge", "check_knowledge", "REQUIRED_MODEL_SLOTS"]

#: Slots every candidate model must have, own or inherited.
REQUIRED_MODEL_SLOTS = ("length", "EI", "rhoA", "elements", "sensors_x")

_TOP_LEVEL = ("knowledge", "frames", "monitoring", "parameters", "rules")


def _quoted(value: Any) -> str:
    """``repr(value)``, cut to QUOTE_LIMIT characters (a text with spaces is not cut by the
    errors' own shortening, which cuts a quoted input only when it has none)."""
    text = repr(value)
    return text if len(text) <= QUOTE_LIMIT else f"{text[: QUOTE_LIMIT - 20]}... ({len(text)} characters)"


def load_knowledge(path: str | Path) -> KnowledgeBase:
    """Read, validate and return the knowledge base in ``path``.

    Raises
    ------
    InputFileNotFoundError
        The file does not exist.
    KnowledgeFileError
        The file is not valid TOML or not a valid model space; the error holds
        one :class:`~cmr_kb.errors.Problem` per problem found.
    """
    path = Path(path)
    return parse_knowledge(read_input_text(path, "knowledge file", KnowledgeFileError), path)


def check_knowledge(path: str | Path) -> list[Problem]:
    """All problems in a knowledge file; an empty list when it is valid."""
    try:
        load_knowledge(path)
    except KnowledgeFileError as exc:
        return exc.problems
    return []


def parse_knowledge(text: str, path: str | Path | None = None) -> KnowledgeBase:
    """Validate knowledge-file text; ``path`` is used only in messages."""
    where = str(path) if path is not None else "<knowledge>"
    index = TomlLineIndex.from_text(text)
    duplicates = [d for d in index.duplicate_tables if d[0][0] == "frames" and len(d[0]) == 2]
    if duplicates:
        frame_key, first, second = duplicates[0]
        raise KnowledgeFileError(f"duplicate frame '{frame_key[1]}' (first declared at line {first})", where, second)
    data, index = parse_toml(text, where, KnowledgeFileError)

    problems: list[Problem] = []

    def problem(message: str, path_: tuple[Any, ...]) -> None:
        problems.append(Problem(message, where, index.line_of(path_) or 1))

    for key in data:
        if key not in _TOP_LEVEL:
            problem(f"unknown top-level table [{key}] (expected {', '.join(_TOP_LEVEL)})", (key,))

    header: KnowledgeHeader | None = None
    raw_header = data.get("knowledge")
    if not isinstance(raw_header, dict):
        problem("missing [knowledge] table", ("knowledge",))
    else:
        header = _validate(KnowledgeHeader, raw_header, ("knowledge",), "[knowledge]", problem)

    monitoring = MonitoringSettings()
    if "monitoring" in data:
        if isinstance(data["monitoring"], dict):
            monitoring = (
                _validate(MonitoringSettings, data["monitoring"], ("monitoring",), "[monitoring]", problem)
                or monitoring
            )
        else:
            problem("[monitoring] must be a table", ("monitoring",))

    parameter_tables: dict[str | None, dict[str, ParameterBounds]] = {}
    if "parameters" in data:
        parameter_tables[None] = _parameter_table(data["parameters"], ("parameters",), "[parameters]", problem)

    raw_frames = data.get("frames")
    frames: dict[str, Frame] = {}
    if not isinstance(raw_frames, dict) or not raw_frames:
        problem("no frames: declare at least one [frames.<Name>] table", ("frames",))
    else:
        for name, table in raw_frames.items():
            if not isinstance(table, dict):
                problem(f"frames.{name} must be a table", ("frames", name))
                continue
            if "parameters" in table:
                table = dict(table)
                parameter_tables[name] = _parameter_table(
                    table.pop("parameters"), ("frames", name, "parameters"), f"frame {name}: [parameters]", problem
                )
            slots = _validate(FrameSlots, table, ("frames", name), f"frame {name}", problem)
            if slots is None:
                continue
            values = slots.model_dump(exclude_none=True, exclude={"is_a", "doc"})
            frames[name] = Frame(name, slots.is_a, values, slots.doc or "", index.line_of(("frames", name)))

    rules: list[RuleSpec] = []
    if "rules" in data and header is not None:
        slots = [s for group in header.characteristic_groups for s in group]
        rules = parse_rule_tables(
            data["rules"],
            text,
            where,
            slots,
            list(raw_frames or {}),
            lambda message, line: problems.append(Problem(message, where, line or index.line_of(("rules",)) or 1)),
        )

    if problems or header is None:
        # The tree is checked too, so one run reports a misspelled slot and an unknown
        # parent together; a frame whose slots failed is still a known name.
        if isinstance(raw_frames, dict) and raw_frames:
            _check_structure(frames, problem, declared=set(raw_frames))
        raise KnowledgeFileError(problems)

    _check_structure(frames, problem)
    if problems:
        raise KnowledgeFileError(problems)
    kb = KnowledgeBase(
        header, frames, Path(path) if path is not None else None, monitoring, parameter_tables, tuple(rules)
    )
    _check_models(kb, problem)
    _check_parameters(kb, problem)
    if problems:
        raise KnowledgeFileError(problems)
    return kb


def _parameter_table(
    raw: Any, at: tuple[str, ...], label: str, problem: Callable[[str, tuple[Any, ...]], None]
) -> dict[str, ParameterBounds]:
    found = parameter_table_problems(raw)
    for message, key in found:
        problem(f"{label}: {message}", at + key)
    if found or not isinstance(raw, dict):
        return {}
    return {slot: ParameterBounds.model_validate(entry) for slot, entry in raw.items()}


def _check_parameters(kb: KnowledgeBase, problem: Callable[[str, tuple[Any, ...]], None]) -> None:
    """Parameters must act on the model: a scale needs a nonzero prior, a spring needs a spring end."""
    reported: set[tuple[str | None, str]] = set()
    for name in kb.candidates():
        slots = kb.slot_values(name)
        for slot, (bounds, origin) in kb.declared_parameters(name).items():
            if (origin, slot) in reported:
                continue
            at = ("parameters", slot) if origin is None else ("frames", origin, "parameters", slot)
            where = "[parameters]" if origin is None else f"frame {origin}: [parameters]"
            end = slot.split("_")[0] if slot.startswith(("left_", "right_")) else None
            if end is not None and slots.get(end) != "spring":
                problem(
                    f"{where}: '{slot}' is declared for frame {name}, whose {end} end is "
                    f'{slots.get(end, "free")!r}, not "spring": the slot does not enter its model',
                    at,
                )
                reported.add((origin, slot))
            elif bounds.zones is not None and bounds.zones > slots.get("elements", bounds.zones):
                problem(
                    f"{where}: '{slot}' has {bounds.zones} zones but frame {name} only {slots['elements']} elements", at
                )
                reported.add((origin, slot))
            elif (
                bounds.zones is not None and slots.get(f"{slot}_zones") and len(slots[f"{slot}_zones"]) != bounds.zones
            ):
                problem(
                    f"{where}: '{slot}' has {bounds.zones} zones but frame {name}'s {slot}_zones has "
                    f"{len(slots[f'{slot}_zones'])}",
                    at,
                )
                reported.add((origin, slot))
            elif bounds.scale is not None and not slots.get(slot):
                problem(
                    f"{where}: '{slot}' has scale bounds but its a priori value in frame {name} is "
                    f"{slots.get(slot, 0)!r}; give absolute bounds = [lo, hi] instead",
                    at,
                )
                reported.add((origin, slot))


def _validate(
    model: type[BaseModel], raw: dict[str, Any], prefix: tuple[Any, ...], label: str, problem: Callable[..., None]
) -> Any:
    try:
        return model.model_validate(raw)
    except ValidationError as exc:
        fields = list(model.model_fields)
        for err in exc.errors():
            loc = tuple(err["loc"])
            slot = ".".join(str(p) if not isinstance(p, int) else f"[{p}]" for p in loc).replace(".[", "[")
            if err["type"] == "extra_forbidden":
                close = difflib.get_close_matches(str(loc[-1]), fields, n=1)
                hint = f" (did you mean '{close[0]}'?)" if close else ""
                message = f"{label}: unknown slot '{slot}'{hint}"
            elif err["type"] == "literal_error":
                # A table or list is not echoed: nested, its text ran to a thousand characters.
                shown = (
                    f"a {'table' if isinstance(err['input'], dict) else 'list'}"
                    if isinstance(err["input"], (list, dict))
                    else _quoted(err["input"])
                )
                message = (
                    f"{label}: slot '{slot}': {err['msg'].replace('Input should be', 'must be one of')}, not {shown}"
                )
            elif not loc:
                message = f"{label}: {err['msg']}"
            else:
                text = err["msg"].replace("Input should be", "must be")
                shown = "" if isinstance(err["input"], (list, dict)) else f", not {_quoted(err['input'])}"
                message = f"{label}: slot '{slot}': {text}{shown}"
            problem(message.replace("Value error, ", ""), prefix + loc)
        return None


def _check_structure(frames: dict[str, Frame], problem: Callable[..., None], declared: set[str] | None = None) -> None:
    """Parents, cycles and the root. ``declared``: every frame name of the file, when some
    frames failed validation and are missing from ``frames`` (the root checks are left to
    the run that has them all)."""
    known = set(frames) if declared is None else declared
    roots = [f.name for f in frames.values() if f.parent is None]
    for frame in frames.values():
        if frame.parent is not None and frame.parent not in known:
            close = difflib.get_close_matches(frame.parent, list(frames), n=1)
            hint = f" (did you mean '{close[0]}'?)" if close else ""
            problem(
                f"frame {frame.name}: is_a names unknown frame '{frame.parent}'{hint}", ("frames", frame.name, "is_a")
            )
    graph = nx.DiGraph()
    graph.add_nodes_from(frames)
    graph.add_edges_from((f.parent, f.name) for f in frames.values() if f.parent in frames)
    try:
        cycle = nx.find_cycle(graph)
    except nx.NetworkXNoCycle:
        cycle = []
    if cycle:
        names = [u for u, _ in cycle] + [cycle[0][0]]
        problem(f"frame {cycle[0][1]}: is_a cycle {' -> '.join(reversed(names))}", ("frames", cycle[0][1], "is_a"))
    if declared is not None:
        return
    if len(roots) > 1:
        for extra in roots[1:]:
            problem(f"frame {extra}: a second root (no is_a); '{roots[0]}' is already the root", ("frames", extra))
    elif not roots and not cycle:
        problem("no root frame: exactly one frame must have no is_a", ("frames",))
    elif len(roots) == 1 and len(frames) == 1:
        # Only the root: a model space without a model, which every search would fail on.
        problem(
            f'frame {roots[0]} is the root and there is no model: add a frame with is_a = "{roots[0]}"',
            ("frames", roots[0]),
        )


def _check_models(kb: KnowledgeBase, problem: Callable[..., None]) -> None:
    physical_seen: set[tuple[str, str]] = set()
    for name in kb.frames:
        frame = kb.frames[name]
        slots = kb.effective_slots(name)
        at = ("frames", name)
        if frame.parent is not None:
            parent_level = kb.level(frame.parent)
            if kb.level(name) <= parent_level:
                problem(
                    f"frame {name}: sets no distinguishing characteristic after those of "
                    f"'{frame.parent}' (level {parent_level}); characteristics in order: "
                    f"{', '.join(kb.characteristics)}",
                    at,
                )
            for slot in REQUIRED_MODEL_SLOTS:
                if slot not in slots:
                    problem(f"frame {name}: slot '{slot}' is set neither by the frame nor by its ancestors", at)
        length = slots["length"].value if "length" in slots else None
        for end in ("left", "right"):
            if end in slots and slots[end].value == "spring":
                k = slots.get(f"{end}_k")
                kr = slots.get(f"{end}_kr")
                if not ((k and k.value > 0) or (kr and kr.value > 0)):
                    problem(
                        f'frame {name}: {end} = "spring" needs {end}_k or {end}_kr > 0',
                        at + ((end,) if end in frame.slots else ()),
                    )
        if length is None:
            continue
        if frame.parent is not None:  # a model, not the root's partial description
            values = {slot: sv.value for slot, sv in slots.items()}
            for slot, message in physical_problems(values):
                if (slot, message) in physical_seen:  # inherited: the first model with it reports it
                    continue
                physical_seen.add((slot, message))
                problem(f"frame {name}: slot '{slot}': {message}", at + ((slot,) if slot in frame.slots else ()))
        for slot, positions in _positions(slots):
            # Report where the problem arises: the frame that sets the positions or the length.
            if slot not in frame.slots and "length" not in frame.slots:
                continue
            for x in positions:
                if not 0.0 <= x <= length:
                    culprit = slot if slot in frame.slots else "length"
                    origin = slots[slot].origin
                    src = "" if origin == name else f" (from {origin})"
                    problem(
                        f"frame {name}: slot '{slot}'{src}: x = {x:g} m is outside the beam [0, {length:g}] m",
                        at + (culprit,),
                    )
                    break


def _positions(slots: Any) -> list[tuple[str, list[float]]]:
    out = []
    for slot in ("sensors_x", "actuators_x", "supports"):
        if slot in slots:
            out.append((slot, list(slots[slot].value)))
    if "excitation_x" in slots:
        out.append(("excitation_x", [slots["excitation_x"].value]))
    for slot in ("masses", "springs"):
        if slot in slots:
            out.append((slot, [item["x"] for item in slots[slot].value]))
    return out
