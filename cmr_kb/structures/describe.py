"""Plain-data descriptions of frames and their modes, shared by the CLI and the TUI."""

from __future__ import annotations

import json
from dataclasses import fields
from typing import Any

import numpy as np

from cmr_kb.kb.frames import KnowledgeBase
from cmr_kb.structures.modal import modal_response
from cmr_kb.structures.spec import BeamSpec, spec_for_frame

__all__ = ["describe_frame", "describe_modes", "frame_text", "modes_text", "PHYSICS_DEFAULTS"]

#: Values the beam model uses for slots that no frame sets.
PHYSICS_DEFAULTS: dict[str, Any] = {
    f.name: f.default for f in fields(BeamSpec) if f.name in ("left", "right", "tip_mass", "tip_inertia")
}


def describe_frame(kb: KnowledgeBase, name: str) -> dict[str, Any]:
    """Every effective slot of a frame with the frame it comes from (``kb show``).

    Returns
    -------
    dict
        ``{"name", "parent", "doc", "level", "level_of_abstraction", "candidate",
        "characteristics", "slots": {slot: {"value", "from"}}, "defaults": {slot: value}}``;
        ``defaults`` lists what the model uses for slots no frame sets.
    """
    frame = kb.frame(name)
    slots = kb.effective_slots(name)
    return {
        "name": name,
        "parent": frame.parent,
        "doc": frame.doc,
        "level": kb.level(name),
        "level_of_abstraction": kb.level_of_abstraction(name),
        "candidate": kb.is_candidate(name),
        "characteristics": kb.defined_characteristics(name),
        "slots": {slot: {"value": sv.value, "from": sv.origin} for slot, sv in slots.items()},
        "defaults": {slot: value for slot, value in PHYSICS_DEFAULTS.items() if slot not in slots},
    }


def describe_modes(kb: KnowledgeBase, name: str, n_modes: int | None = None) -> dict[str, Any]:
    """Natural frequencies and mass-normalized mode shapes at the sensors (``modes``)."""
    spec = spec_for_frame(kb, name)
    n = n_modes or kb.header.modes
    r = modal_response(spec, n)
    return {
        "frame": name,
        "omega_rad_s": [float(w) for w in r.omega],
        "freq_hz": [float(f) for f in r.freq_hz],
        "damping_ratio": r.damping_ratio,
        "rigid_body_modes": r.rigid_body_modes,
        "sensors_x": list(r.sensors_x),
        "mode_shapes": [[float(v) for v in row] for row in np.asarray(r.shapes)],
        "elements": spec.elements,
    }


def frame_text(data: dict[str, Any]) -> str:
    """The readable form of :func:`describe_frame`'s description (``kb show``)."""
    lines = [
        f"{data['name']} (is_a {data['parent'] or '-'}; level {data['level']}, "
        f"level of abstraction {data['level_of_abstraction']})"
    ]
    if data["doc"]:
        lines.append(f"  {data['doc']}")
    width = max(len(s) for s in data["slots"]) if data["slots"] else 4
    for slot, sv in data["slots"].items():
        mark = "own" if sv["from"] == data["name"] else f"from {sv['from']}"
        lines.append(f"  {slot:<{width}} = {json.dumps(sv['value'])}   [{mark}]")
    for slot, value in data["defaults"].items():
        lines.append(f"  {slot:<{width}} = {json.dumps(value)}   [default]")
    return "\n".join(lines)


def modes_text(data: dict[str, Any]) -> str:
    """The readable form of :func:`describe_modes`'s description (``modes``)."""
    lines = [
        f"{data['frame']}: {data['elements']} elements"
        + (f", {data['rigid_body_modes']} rigid-body mode(s) not listed" if data["rigid_body_modes"] else ""),
        "sensors_x [m]: " + ", ".join(f"{x:g}" for x in data["sensors_x"]),
    ]
    for i, (w, f, shape) in enumerate(zip(data["omega_rad_s"], data["freq_hz"], data["mode_shapes"]), start=1):
        lines.append(f"  mode {i}: {f:10.4f} Hz  {w:10.4f} rad/s   shape: " + " ".join(f"{v:+.4f}" for v in shape))
    return "\n".join(lines)
