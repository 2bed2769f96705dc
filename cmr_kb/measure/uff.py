"""Universal file format (UFF) through pyuff: datasets 58 (time histories, FRFs), 55 (modes), 15 (nodes).

Layout the project writes and reads:

- dataset 15: one node per sensor (and the excitation point when it is not a
  sensor), ``x`` = position along the beam [m];
- dataset 58, time data: one set per channel, ``func_type`` 1; the force has
  ``ordinate_spec_data_type`` 13 (excitation force) and the responses 8, 11 or
  12 (displacement, velocity, acceleration); ``rsp_node`` is the node;
- dataset 58, FRFs: ``func_type`` 4, one set per response node, complex data,
  ``ref_node`` the excitation node;
- dataset 55: one set per mode, ``freq`` [Hz], ``modal_damp_vis`` (the viscous
  damping ratio), and the real shape as ``r3`` (transverse direction) at the
  nodes.  The shapes' scaling: ``modal_m`` is the modal mass of the shape as
  written, 1.0 for unit modal mass and 0.0 where it is not known (unit-length
  shapes: dataset 55 has no "unscaled" code, and no shape has modal mass 0); ID
  line 1 holds ``mode N`` and the compact JSON ``{"scaling": ...,
  "driving_point_x": ...}`` (the driving point is no node of dataset 15 when no
  sensor is there); ``scaling_method=`` and its text (percent-encoded) fill ID
  lines 2-5 of the last mode's set when the plant record does not (it takes the first set's).
  A file without the JSON (an older one, or another tool's) reads with the
  scaling not known.

The record of a simulated plant (:mod:`cmr_kb.modal.plant_record`) goes,
as ``plant=`` and its compact JSON, into ID lines 2-5 of the first dataset 58
or 55 set (4 x 80 characters): the whole record when it fits, else frame and
overrides only, else (overrides too long) nothing.

Files from other tools read the same way, as long as they carry dataset 15 for
the node positions.
"""

from __future__ import annotations

import json
import urllib.parse
from dataclasses import replace
from pathlib import Path
from types import ModuleType
from typing import Any, Iterable

import numpy as np

from cmr_kb.errors import CmrKbError, InputFormatError
from cmr_kb.inputs import atomic_output, check_input_file, interrupted
from cmr_kb.measure.frf import FRFData
from cmr_kb.measure.simulate import TimeData
from cmr_kb.modal.packet import ModalPacket, packet_from_mapping
from cmr_kb.modal.plant_record import PlantRecord

__all__ = ["write_uff", "read_uff"]

# The UFF function-type codes of the point sensor kinds (structures.SENSOR_KINDS); a moment-rate
# channel has no UFF code and is refused on writing.
_KIND_CODE = {"displacement": 8, "velocity": 11, "acceleration": 12}
_CODE_KIND = {v: k for k, v in _KIND_CODE.items()}
_FORCE = 13


def _pyuff() -> ModuleType:
    try:
        import pyuff
    except ImportError:  # a dependency; only a broken install lacks it
        raise InputFormatError("pyuff is not installed: pip install pyuff") from None
    return pyuff


_ID_LINES, _ID_WIDTH, _PLANT_TAG = ("id2", "id3", "id4", "id5"), 80, "plant="
_METHOD_TAG = "scaling_method="


def _text_ids(tag: str, text: str) -> dict[str, str]:
    """``tag + text`` over ID lines 2-5, cut to their 320 characters."""
    full = (tag + text)[: len(_ID_LINES) * _ID_WIDTH]
    return {
        key: full[i * _ID_WIDTH : (i + 1) * _ID_WIDTH]
        for i, key in enumerate(_ID_LINES)
        if full[i * _ID_WIDTH : (i + 1) * _ID_WIDTH]
    }


def _id_text(s: dict[str, Any]) -> str:
    # pyuff reads an unset ID line as "NONE".
    return "".join(line for line in (str(s.get(key, "")).rstrip() for key in _ID_LINES) if line.strip() != "NONE")


def _scaling_of(sets: list[dict[str, Any]], path: Path) -> dict[str, Any]:
    """The packet fields of the scaling (``scaling``, ``driving_point_x``, ``scaling_method``) in the
    dataset 55 sets' ID lines; {} when none records it."""
    out: dict[str, Any] = {}
    head = str(sets[0].get("id1", ""))
    start = head.find("{")
    if start >= 0:
        try:
            found = json.loads(head[start:])
        except ValueError:
            raise InputFormatError(f"dataset 55 ID line 1 holds no readable scaling record: {head!r}", path) from None
        if not isinstance(found, dict):
            raise InputFormatError(f"dataset 55 ID line 1 holds no readable scaling record: {head!r}", path)
        out = {k: found[k] for k in ("scaling", "driving_point_x") if k in found}
    for s in sets:
        text = _id_text(s).strip()
        if text.startswith(_METHOD_TAG):
            out["scaling_method"] = urllib.parse.unquote(text[len(_METHOD_TAG) :])
    return out


def _plant_ids(plant: PlantRecord | None) -> dict[str, str]:
    """ID lines 2-5 holding the plant record (see the module docstring); {} when none fits."""
    if plant is None:
        return {}
    room = len(_ID_LINES) * _ID_WIDTH
    for record in (plant, plant.brief()):
        text = _PLANT_TAG + record.to_json()
        if len(text) <= room:
            return {key: text[i * _ID_WIDTH : (i + 1) * _ID_WIDTH] for i, key in enumerate(_ID_LINES)}
    return {}


def _plant_of(sets: list[dict[str, Any]], path: Path) -> PlantRecord | None:
    """The plant record in the ID lines of the first set that has one."""
    for s in sets:
        # pyuff reads an unset ID line as "NONE".
        text = _id_text(s).strip()
        if text.startswith(_PLANT_TAG):
            return PlantRecord.from_json(text[len(_PLANT_TAG) :], lambda message: InputFormatError(message, path))
    return None


def _nodes(sensors_x: Iterable[float], excitation_x: float | None) -> tuple[list[float], int]:
    xs = list(sensors_x)
    if excitation_x is not None and excitation_x not in xs:
        xs.append(excitation_x)
    ref = xs.index(excitation_x) + 1 if excitation_x is not None else 1
    return xs, ref


def write_uff(data: TimeData | FRFData | ModalPacket, path: str | Path) -> None:
    """Write time data or FRFs (dataset 58) or a modal packet (dataset 55), with the nodes (15)."""
    pyuff = _pyuff()
    path = Path(path)
    arrays = (
        [data.force, data.responses]
        if isinstance(data, TimeData)
        else [data.H]
        if isinstance(data, FRFData)
        else [data.omega] + ([data.shapes] if data.shapes is not None else [])
    )
    if getattr(data, "sensor_kind", None) == "moment_rate":
        raise InputFormatError("UFF has no data type for moment-rate sensors; write .npz", path)
    if getattr(data, "window_decay", 0.0) > 0:
        raise InputFormatError(
            "UFF dataset 58 has no field for the exponential window's decay rate, which "
            "modal extraction must take off the poles; write .npz",
            path,
        )
    if not all(np.all(np.isfinite(a)) for a in arrays):
        # pyuff would write NaN as 0 without a word.
        raise InputFormatError("will not write NaN or infinite values to a UFF file", path)
    if isinstance(data, ModalPacket):
        if data.shapes is None or data.sensors_x is None:
            raise InputFormatError("a packet needs mode shapes and sensors_x to go into dataset 55", path)
        xs, _ = _nodes(data.sensors_x, None)
    else:
        xs, ref = _nodes(data.sensors_x, data.excitation_x)
    n = len(xs)
    sets = [
        pyuff.prepare_15(
            node_nums=list(range(1, n + 1)),
            def_cs=[0] * n,
            disp_cs=[0] * n,
            color=[1] * n,
            x=xs,
            y=[0.0] * n,
            z=[0.0] * n,
        )
    ]
    plant_ids = _plant_ids(data.plant)
    if isinstance(data, TimeData):
        dt = 1.0 / data.fs
        t = np.arange(len(data.force)) * dt
        channels = [(ref, _FORCE, data.force, "force")]
        channels += [
            (i + 1, _KIND_CODE[data.sensor_kind], row, data.sensor_kind) for i, row in enumerate(data.responses)
        ]
        for node, code, row, label in channels:
            sets.append(
                pyuff.prepare_58(
                    func_type=1,
                    rsp_node=node,
                    rsp_dir=3,
                    ref_node=ref,
                    ref_dir=3,
                    ordinate_spec_data_type=code,
                    orddenom_spec_data_type=0,
                    abscissa_spec_data_type=17,
                    abscissa_spacing=1,
                    abscissa_min=0.0,
                    abscissa_inc=dt,
                    data=np.asarray(row, dtype=float),
                    x=t,
                    id1=label,
                    rsp_ent_name="beam",
                    ref_ent_name="beam",
                    **(plant_ids if label == "force" else {}),
                )
            )
    elif isinstance(data, FRFData):
        for i, row in enumerate(data.H):
            sets.append(
                pyuff.prepare_58(
                    func_type=4,
                    rsp_node=i + 1,
                    rsp_dir=3,
                    ref_node=ref,
                    ref_dir=3,
                    ordinate_spec_data_type=_KIND_CODE[data.sensor_kind],
                    orddenom_spec_data_type=_FORCE,
                    abscissa_spec_data_type=18,
                    abscissa_spacing=1,
                    abscissa_min=float(data.f[0]),
                    abscissa_inc=float(data.f[1] - data.f[0]),
                    data=np.asarray(row, dtype=complex),
                    x=data.f,
                    id1=f"{data.estimator} FRF",
                    rsp_ent_name="beam",
                    ref_ent_name="beam",
                    **(plant_ids if i == 0 else {}),
                )
            )
    else:
        assert data.shapes is not None  # refused above; this tells the type checker
        record = {
            k: v for k, v in (("scaling", data.scaling), ("driving_point_x", data.driving_point_x)) if v is not None
        }
        last = len(data.omega) - 1
        # Percent-encoded: pyuff strips the spaces at the ends of ID lines, which would lose
        # any space at a line boundary.
        method_ids = _text_ids(_METHOD_TAG, urllib.parse.quote(data.scaling_method)) if data.scaling_method else {}
        for i, (w, shape) in enumerate(zip(data.omega, data.shapes)):
            zeta = float(data.damping[i]) if data.damping is not None else 0.0
            ids = plant_ids if i == 0 else {}
            if i == last and not (ids and i == 0):
                ids = method_ids
            id1 = f"mode {i + 1}" + (" " + json.dumps(record, separators=(",", ":")) if record else "")
            sets.append(
                pyuff.prepare_55(
                    model_type=1,
                    analysis_type=2,
                    data_ch=2,
                    spec_data_type=8,
                    data_type=2,
                    n_data_per_node=3,
                    node_nums=np.arange(1, n + 1),
                    r1=np.zeros(n),
                    r2=np.zeros(n),
                    r3=np.asarray(shape, dtype=float),
                    load_case=1,
                    mode_n=i + 1,
                    freq=float(w / (2 * np.pi)),
                    modal_m=1.0 if data.mass_normalized else 0.0,
                    modal_damp_vis=zeta,
                    modal_damp_his=0.0,
                    id1=id1[:_ID_WIDTH],
                    **ids,
                )
            )
    with atomic_output(path) as tmp:
        try:
            pyuff.UFF(str(tmp)).write_sets(sets, mode="overwrite")
        except Exception as exc:
            # pyuff's writers turn a KeyboardInterrupt (SIGINT) into a bare Exception; give the
            # interrupt back, so the run exits 130 with the temporary removed, as for NPZ and CSV.
            if interrupted(exc):
                raise KeyboardInterrupt from None
            raise


def read_uff(path: str | Path) -> TimeData | FRFData | ModalPacket:
    """Read a UFF file: time data or FRFs from dataset 58, or a packet from dataset 55."""
    pyuff = _pyuff()
    path = Path(path)
    check_input_file(path, "UFF file", InputFormatError)
    try:
        with path.open("rb") as handle:
            handle.seek(max(0, path.stat().st_size - 256))
            tail = handle.read().decode("ascii", "replace").split()
    except OSError as exc:
        raise InputFormatError(f"cannot read ({exc.__class__.__name__})", path) from None
    # Every dataset ends with a "-1" line; pyuff silently drops a set cut short.
    if not tail or tail[-1] != "-1":
        raise InputFormatError("truncated UFF file: the last dataset is not closed by -1", path)
    try:
        uff = pyuff.UFF(str(path))
        sets = uff.read_sets()
    except Exception as exc:  # pyuff raises bare Exceptions and parse errors of every kind
        if interrupted(exc):  # its readers, too, turn an interrupt into a bare Exception
            raise KeyboardInterrupt from None
        raise InputFormatError(f"not a readable UFF file ({exc.__class__.__name__}: {str(exc)[:80]})", path) from None
    try:
        return _interpret(sets, path)
    except (ValueError, OverflowError, TypeError, KeyError, IndexError) as exc:
        # Values pyuff read but that mean nothing: an infinite node or mode number, a
        # missing field, a text where a number belongs.
        if isinstance(exc, CmrKbError):  # a located error of the project's own: as it is
            raise
        raise InputFormatError(
            f"a dataset holds a value that cannot be used ({exc.__class__.__name__}: {str(exc)[:80]})", path
        ) from None


def _interpret(sets: Any, path: Path) -> TimeData | FRFData | ModalPacket:
    """Time data, FRFs or a packet from the datasets pyuff read from ``path``."""
    if isinstance(sets, dict):
        sets = [sets]
    nodes: dict[int, float] = {}
    for s in sets:
        if s.get("type") in (15, 2411):
            for num, x in zip(np.atleast_1d(s["node_nums"]), np.atleast_1d(s["x"])):
                nodes[int(num)] = float(x)
    d58 = [s for s in sets if s.get("type") == 58]
    d55 = [s for s in sets if s.get("type") == 55]
    if not d58 and not d55:
        kinds = sorted({str(s.get("type")) for s in sets})
        raise InputFormatError(f"no dataset 58 or 55 (found {', '.join(kinds) or 'none'})", path)
    if not nodes:
        raise InputFormatError("no node positions: the file needs dataset 15 (or 2411)", path)

    def x_of(node: int) -> float:
        if node not in nodes:
            raise InputFormatError(f"node {node} has no position in dataset 15", path)
        return nodes[node]

    if d55:
        d55.sort(key=lambda s: int(s.get("mode_n", 0)))
        order = [int(n) for n in np.atleast_1d(d55[0]["node_nums"])]
        sensors = tuple(x_of(n) for n in order)
        omega = np.array([2 * np.pi * float(s["freq"]) for s in d55])
        damping = np.array([float(s.get("modal_damp_vis", 0.0)) for s in d55])
        if any(np.size(s["r3"]) != len(order) for s in d55):
            raise InputFormatError(f"mode shapes differ in length from the {len(order)} nodes", path)
        shapes = np.array([np.real(np.atleast_1d(s["r3"])) for s in d55])
        packet = ModalPacket.from_response(omega, shapes, sensors, damping, source=str(path))
        plant = _plant_of(d55, path)
        scaling = _scaling_of(d55, path)
        if scaling:
            # Checked as a TOML or JSON packet's fields are, with the file's values.
            checked = packet_from_mapping({**packet.to_dict(), **scaling}, path)
            packet = replace(
                packet,
                driving_point_x=checked.driving_point_x,
                scaling=checked.scaling,
                scaling_method=checked.scaling_method,
            )
        return packet if plant is None else replace(packet, plant=plant)
    func = {int(s.get("func_type", 0)) for s in d58}
    if func == {4}:
        d58.sort(key=lambda s: x_of(int(s["rsp_node"])))
        f = np.asarray(d58[0]["x"], dtype=float)
        if any(len(s["data"]) != len(f) for s in d58):
            raise InputFormatError("FRF sets differ in length", path)
        H = np.array([np.asarray(s["data"], dtype=complex) for s in d58])
        if not np.all(np.isfinite(H)):
            raise InputFormatError("the FRFs hold NaN or infinite values", path)
        kind = _CODE_KIND.get(int(d58[0].get("ordinate_spec_data_type", 12)), "acceleration")
        return FRFData(
            f,
            H,
            np.ones(H.shape),
            tuple(x_of(int(s["rsp_node"])) for s in d58),
            kind,
            x_of(int(d58[0]["ref_node"])),
            "H1",
            plant=_plant_of(d58, path),
        )
    if func == {1}:
        forces = [s for s in d58 if int(s.get("ordinate_spec_data_type", 0)) == _FORCE]
        responses = sorted(
            (s for s in d58 if int(s.get("ordinate_spec_data_type", 0)) != _FORCE),
            key=lambda s: x_of(int(s["rsp_node"])),
        )
        if len(forces) != 1 or not responses:
            raise InputFormatError("time data need one force channel (spec type 13) and responses", path)
        t = np.asarray(forces[0]["x"], dtype=float)
        if len(t) < 2 or not np.all(np.diff(t) > 0):
            raise InputFormatError("the time axis is not increasing", path)
        fs = 1.0 / float(t[1] - t[0])
        force = np.asarray(forces[0]["data"], dtype=float)
        if any(np.size(s["data"]) != len(force) for s in responses) or len(t) != len(force):
            raise InputFormatError("channels differ in length", path)
        rows = np.array([np.asarray(s["data"], dtype=float) for s in responses])
        if not (np.all(np.isfinite(force)) and np.all(np.isfinite(rows))):
            raise InputFormatError("the time data hold NaN or infinite samples", path)
        kind = _CODE_KIND.get(int(responses[0].get("ordinate_spec_data_type", 12)), "acceleration")
        return TimeData(
            fs,
            force,
            rows,
            tuple(x_of(int(s["rsp_node"])) for s in responses),
            kind,
            x_of(int(forces[0]["rsp_node"])),
            plant=_plant_of(forces, path),
        )
    raise InputFormatError(f"dataset 58 function types {sorted(func)}: expected 1 (time) or 4 (FRF)", path)
