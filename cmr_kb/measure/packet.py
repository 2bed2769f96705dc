"""Packet files: the one reader and writer of modal packets in every format.

TOML and JSON files are parsed here and validated by
:func:`~cmr_kb.modal.packet.packet_from_mapping`; UFF files (dataset 55)
go through :mod:`cmr_kb.measure.uff`. The packet type itself is
:class:`cmr_kb.modal.ModalPacket`, in the layer below measurement (so that this
module and the UFF module do not import each other, and identification reads
packets without importing measurement). The file keys are described in
:mod:`cmr_kb.modal.packet`.
"""

from __future__ import annotations

import json
from pathlib import Path

from cmr_kb.errors import PacketError
from cmr_kb.inputs import atomic_output, parse_json, parse_toml, read_input_text
from cmr_kb.modal.packet import ModalPacket, packet_from_mapping

__all__ = ["load_packet", "write_packet"]


def load_packet(path: str | Path) -> ModalPacket:
    """Read a packet from a ``.toml``, ``.json`` or UFF (dataset 55) file."""
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix in (".uff", ".unv"):
        # Imported here: uff pulls FRF estimation (scipy.signal), which TOML/JSON reading does not need.
        from cmr_kb.measure.uff import read_uff

        found = read_uff(path)
        if not isinstance(found, ModalPacket):
            raise PacketError("holds time data or FRFs (dataset 58), not modal data (dataset 55)", path)
        return found
    if suffix not in (".json", ".toml"):
        raise PacketError(f"unknown packet format '{path.suffix}' (use .toml, .json or .uff)", path)
    text = read_input_text(path, "packet file", PacketError)
    lines = None
    if suffix == ".json":
        data = parse_json(text, path, PacketError)
    else:
        data, lines = parse_toml(text, path, PacketError)
    return packet_from_mapping(data, path, lines)


def _toml_value(value: object) -> str:
    """A TOML value: JSON's form for numbers, strings and lists; an inline table for a mapping."""
    if isinstance(value, dict):
        return "{" + ", ".join(f"{json.dumps(str(k))} = {_toml_value(v)}" for k, v in value.items()) + "}"
    if isinstance(value, list):
        return "[" + ", ".join(_toml_value(v) for v in value) + "]"
    return json.dumps(value)


def write_packet(packet: ModalPacket, path: str | Path) -> None:
    """Write a packet as JSON (``.json``), TOML (``.toml``) or UFF dataset 55 (``.uff``), atomically."""
    path = Path(path)
    if path.suffix.lower() in (".uff", ".unv"):
        from cmr_kb.measure.uff import write_uff

        write_uff(packet, path)
        return
    data = packet.to_dict()
    if path.suffix.lower() == ".json":
        text = json.dumps(data, indent=2) + "\n"
    elif path.suffix.lower() == ".toml":
        text = "".join(f"{k} = {_toml_value(v)}\n" for k, v in data.items())
    else:
        raise PacketError(f"unknown packet format '{path.suffix}' (use .toml, .json or .uff)", path)
    with atomic_output(path) as tmp:
        tmp.write_text(text, encoding="utf-8")
