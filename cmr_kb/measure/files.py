"""Time-data and FRF files: NPZ, or UFF dataset 58 (see :mod:`cmr_kb.measure.uff`).

Time data (``.npz``): ``fs`` [Hz] (scalar), ``force`` (k,) [N], ``responses``
(p, k), ``sensors_x`` (p,) [m], ``sensor_kind`` ("displacement", "velocity" or
"acceleration"), ``excitation_x`` [m].

FRF data (``.npz``): ``f`` (k,) [Hz], ``H`` (p, k) complex, ``coherence`` (p, k),
``sensors_x``, ``sensor_kind``, ``excitation_x``, ``estimator``, and optionally
``window`` ("hann" or "exponential"), ``window_decay`` [1/s] (the exponential
window's decay rate, taken off every fitted pole) and ``transient``.

A file holding ``force`` is time data; one holding ``H`` is FRF data.
Either may hold ``plant``, the JSON record of the simulated plant it came from
(:mod:`cmr_kb.modal.plant_record`); ``cmr-kb simulate`` writes it.

Time data (``.csv``): comment lines ``# fs = 256``, ``# sensor_kind =
acceleration``, ``# excitation_x = 0.4``, ``# sensors_x = 0.1, 0.25, ...``,
optionally ``# plant = {...}`` (the plant record as JSON), then a header line
``t,force,<one column per sensor>`` and one row per sample.

Files are written atomically.
"""

from __future__ import annotations

import math
import warnings
import zipfile
from pathlib import Path
from typing import Any, Union

import numpy as np

from cmr_kb.errors import InputFormatError
from cmr_kb.inputs import LARGEST_VALUE, atomic_output, check_input_file
from cmr_kb.measure.frf import WINDOWS, FRFData
from cmr_kb.measure.simulate import TimeData
from cmr_kb.modal.plant_record import PlantRecord
from cmr_kb.structures.instruments import SENSOR_KIND_NAMES

__all__ = ["write_measurement", "read_measurement", "check_measurement_values"]

Measurement = Union[TimeData, FRFData]


_UFF = (".uff", ".unv")


def write_measurement(data: Measurement, path: str | Path) -> None:
    """Write time data or FRFs to an ``.npz`` or UFF (``.uff``, ``.unv``: dataset 58) file."""
    path = Path(path)
    if path.suffix.lower() in _UFF:
        from cmr_kb.measure.uff import write_uff

        write_uff(data, path)
        return
    if path.suffix.lower() == ".csv":
        _write_csv(data, path)
        return
    if path.suffix.lower() != ".npz":
        raise InputFormatError(f"unknown measurement format '{path.suffix}' (use .npz, .csv or .uff)", path)
    # Any: np.savez's stubs would match a dict of arrays against its allow_pickle keyword.
    common: dict[str, Any] = dict(
        sensors_x=np.array(data.sensors_x),
        sensor_kind=np.array(data.sensor_kind),
        excitation_x=np.array(data.excitation_x),
    )
    if data.plant is not None:
        common["plant"] = np.array(data.plant.to_json())
    with atomic_output(path, ".npz") as tmp:
        if isinstance(data, TimeData):
            np.savez(tmp, fs=np.array(data.fs), force=data.force, responses=data.responses, **common)
        else:
            np.savez(
                tmp,
                f=data.f,
                H=data.H,
                coherence=data.coherence,
                estimator=np.array(data.estimator),
                window=np.array(data.window),
                window_decay=np.array(data.window_decay),
                transient=np.array(float(data.transient)),
                **common,
            )


def read_measurement(path: str | Path) -> Measurement:
    """Read an ``.npz``, CSV or UFF measurement, checking every field; errors name the file and field."""
    return check_measurement_values(_read_measurement(Path(path)), path)


def check_measurement_values(data: Measurement, path: str | Path) -> Measurement:
    """``data`` itself, when no array holds a value beyond :data:`~cmr_kb.inputs.LARGEST_VALUE`.

    For a measurement read by another reader (a UFF file read once for whatever it holds).
    """
    arrays = {"sensors_x": np.asarray(data.sensors_x), "excitation_x": np.asarray(data.excitation_x)}
    if isinstance(data, TimeData):
        arrays |= {"fs": np.asarray(data.fs), "force": data.force, "responses": data.responses}
    else:
        arrays |= {"f": data.f, "H": data.H}
    for name, values in arrays.items():
        if values.size and np.max(np.abs(values)) > LARGEST_VALUE:
            raise InputFormatError(f"'{name}' holds values beyond {LARGEST_VALUE:g} in magnitude", path)
    return data


def _read_measurement(path: Path) -> Measurement:
    check_input_file(path, "measurement file", InputFormatError)
    if path.suffix.lower() == ".csv":
        return _read_csv(path)
    if path.suffix.lower() in _UFF:
        from cmr_kb.measure.uff import read_uff
        from cmr_kb.modal.packet import ModalPacket

        read = read_uff(path)
        if isinstance(read, ModalPacket):
            raise InputFormatError("holds modal data (dataset 55), not time data or FRFs", path)
        return read
    try:
        with np.load(path, allow_pickle=False) as z:
            # Only the fields a measurement has are read (another member, however large, is
            # left in the file), each after its header's shape is checked.
            wanted = [k for k in z.files if k in _NPZ_FIELDS]
            for k in wanted:
                _check_member_size(z, k, path)
            data = {k: z[k] for k in wanted}
    except InputFormatError:  # a member too large, said as such (it is a ValueError too)
        raise
    except (OSError, ValueError, zipfile.BadZipFile, EOFError) as exc:
        raise InputFormatError(f"not a readable .npz file ({exc.__class__.__name__})", path) from None

    fields = _NpzFields(data, path)
    sensors_x = tuple(float(x) for x in fields.real("sensors_x", ndims=(0, 1)).ravel())
    if not sensors_x:
        raise InputFormatError("'sensors_x' is empty", path)
    kind = fields.string("sensor_kind")
    if kind not in SENSOR_KIND_NAMES:
        raise InputFormatError(f"'sensor_kind' must be one of {', '.join(SENSOR_KIND_NAMES)}, not {kind!r}", path)
    excitation_x = fields.scalar("excitation_x")
    plant = (
        PlantRecord.from_json(fields.string("plant"), lambda message: InputFormatError(message, path))
        if "plant" in data
        else None
    )
    if "force" in data:
        fs = fields.scalar("fs")
        force = fields.real("force", ndims=(1,))
        responses = np.atleast_2d(fields.real("responses", ndims=(1, 2)))
        if not fs > 0:
            raise InputFormatError(f"'fs' must be positive, not {fs:g}", path)
        if responses.shape != (len(sensors_x), len(force)):
            raise InputFormatError(
                f"'responses' has shape {responses.shape}, expected ({len(sensors_x)}, "
                f"{len(force)}) for the sensors and samples",
                path,
            )
        return TimeData(fs, force, responses, sensors_x, kind, excitation_x, plant=plant)
    if "H" in data:
        f = fields.real("f", ndims=(1,))
        H = np.atleast_2d(fields.complex("H", ndims=(1, 2)))
        coherence = np.atleast_2d(fields.real("coherence", ndims=(1, 2))) if "coherence" in data else np.ones(H.shape)
        if H.shape != (len(sensors_x), len(f)) or coherence.shape != H.shape:
            raise InputFormatError(f"'H' has shape {H.shape}, expected ({len(sensors_x)}, {len(f)})", path)
        estimator = fields.string("estimator") if "estimator" in data else "H1"
        window = fields.string("window") if "window" in data else "hann"
        if window not in WINDOWS:
            raise InputFormatError(f"'window' must be one of {', '.join(WINDOWS)}, not {window!r}", path)
        decay = fields.scalar("window_decay") if "window_decay" in data else 0.0
        if decay < 0:
            raise InputFormatError(f"'window_decay' must be a rate >= 0, not {decay:g}", path)
        transient = bool(fields.scalar("transient")) if "transient" in data else False
        return FRFData(
            f,
            H,
            coherence,
            sensors_x,
            kind,
            excitation_x,
            estimator,
            window=window,
            window_decay=decay,
            transient=transient,
            plant=plant,
        )
    raise InputFormatError("neither time data ('force') nor FRFs ('H')", path)


#: The members of a measurement's .npz file; any other is not read.
_NPZ_FIELDS = frozenset(
    {
        "sensors_x",
        "sensor_kind",
        "excitation_x",
        "plant",
        "fs",
        "force",
        "responses",
        "f",
        "H",
        "coherence",
        "estimator",
        "window",
        "window_decay",
        "transient",
    }
)

#: The most values one member of a measurement's .npz may hold (responses: sensors x samples):
#: beyond it the arrays the FRF estimate and the extraction make from it no longer fit in memory.
MAX_NPZ_VALUES = 50_000_000


def _check_member_size(z: Any, key: str, path: Path) -> None:
    """Refuse member ``key`` of the open NpzFile ``z`` when its header claims more than
    MAX_NPZ_VALUES values, before numpy allocates an array of that size."""
    names = z.zip.namelist()
    name = key + ".npy" if key + ".npy" in names else key
    with z.zip.open(name) as fh:
        version = np.lib.format.read_magic(fh)
        if version == (1, 0):
            shape, _, dtype = np.lib.format.read_array_header_1_0(fh)
        elif version == (2, 0):
            shape, _, dtype = np.lib.format.read_array_header_2_0(fh)
        else:  # a format numpy has no public header reader for: numpy reads it as it would
            return
    values = math.prod(int(n) for n in shape)
    if values > MAX_NPZ_VALUES:
        raise InputFormatError(
            f"'{key}' has shape {tuple(shape)}, {values:.4g} values, more than a measurement "
            f"may hold ({MAX_NPZ_VALUES:,})",
            path,
        )


class _NpzFields:
    """Typed access to the arrays of an .npz measurement; each refusal names the field.

    np.load hands back whatever the file holds: a string where a number belongs,
    a 2-D array for a position, complex samples.  Converting those with float()
    raised TypeError/ValueError tracebacks, and astype warned (ComplexWarning).
    """

    def __init__(self, data: dict[str, np.ndarray], path: Path):
        self.data, self.path = data, path

    def _need(self, key: str) -> np.ndarray:
        if key not in self.data:
            raise InputFormatError(f"missing field '{key}'", self.path)
        return self.data[key]

    def _checked(self, key: str, kinds: str, what: str, ndims: tuple[int, ...]) -> np.ndarray:
        arr = self._need(key)
        if arr.dtype.kind not in kinds:
            raise InputFormatError(f"'{key}' must hold {what}, not {arr.dtype}", self.path)
        if arr.ndim not in ndims:
            raise InputFormatError(
                f"'{key}' must have {' or '.join(map(str, ndims))} dimension(s), not shape {arr.shape}", self.path
            )
        if not np.all(np.isfinite(arr)):
            raise InputFormatError(f"'{key}' holds NaN or infinite values", self.path)
        return arr

    def scalar(self, key: str) -> float:
        arr = self._checked(key, "iuf", "a real number", (0, 1))
        if arr.size != 1:
            raise InputFormatError(f"'{key}' must be one number, not {arr.size}", self.path)
        return float(arr.reshape(()))

    def real(self, key: str, ndims: tuple[int, ...]) -> np.ndarray:
        return self._checked(key, "iuf", "real numbers", ndims).astype(float)

    def complex(self, key: str, ndims: tuple[int, ...]) -> np.ndarray:
        return self._checked(key, "iufc", "numbers", ndims).astype(complex)

    def string(self, key: str) -> str:
        arr = self._need(key)
        if arr.dtype.kind != "U" or arr.ndim != 0:
            raise InputFormatError(f"'{key}' must be one text value, not {arr.dtype} of shape {arr.shape}", self.path)
        return str(arr)


def _write_csv(data: Measurement, path: Path) -> None:
    if not isinstance(data, TimeData):
        raise InputFormatError("CSV holds time data only; write FRFs to .npz or .uff", path)
    header = "\n".join(
        [
            f"# fs = {data.fs!r}",
            f"# sensor_kind = {data.sensor_kind}",
            f"# excitation_x = {data.excitation_x!r}",
            "# sensors_x = " + ", ".join(repr(x) for x in data.sensors_x),
            *([f"# plant = {data.plant.to_json()}"] if data.plant is not None else []),
            ",".join(["t", "force"] + [f"s{i + 1}" for i in range(len(data.sensors_x))]),
        ]
    )
    table = np.column_stack([data.t, data.force, data.responses.T])
    with atomic_output(path) as tmp:
        np.savetxt(tmp, table, delimiter=",", header=header, comments="", fmt="%.17g")


def _read_csv(path: Path) -> TimeData:
    meta: dict[str, str] = {}
    meta_lines: dict[str, int] = {}
    header_line = None
    with path.open(encoding="utf-8", errors="replace") as handle:
        for number, line in enumerate(handle, start=1):
            if line.startswith("#"):
                key, _, value = line[1:].partition("=")
                meta[key.strip()] = value.strip()
                meta_lines[key.strip()] = number
                continue
            header_line = number
            break
    for key in ("fs", "sensor_kind", "excitation_x", "sensors_x"):
        if key not in meta:
            raise InputFormatError(f"missing '# {key} = ...' line", path)
    try:
        fs = float(meta["fs"])
        excitation_x = float(meta["excitation_x"])
        sensors_x = tuple(float(v) for v in meta["sensors_x"].split(","))
    except ValueError as exc:
        raise InputFormatError(f"bad header value ({exc})", path) from None
    if meta["sensor_kind"] not in SENSOR_KIND_NAMES:
        raise InputFormatError(f"sensor_kind must be one of {', '.join(SENSOR_KIND_NAMES)}", path)
    try:
        with warnings.catch_warnings():
            # numpy warns "input contained no data" for a header without rows: refused below.
            warnings.simplefilter("ignore", UserWarning)
            table = np.loadtxt(path, delimiter=",", skiprows=header_line or 0, ndmin=2)
    except ValueError as exc:
        raise InputFormatError(f"bad data row ({str(exc)[:60]})", path) from None
    if table.shape[0] < 2:
        raise InputFormatError(f"{table.shape[0]} data row(s): time data need at least 2 samples", path)
    if table.shape[1] != 2 + len(sensors_x):
        raise InputFormatError(f"{table.shape[1]} columns, expected t, force and {len(sensors_x)} sensors", path)
    if not np.all(np.isfinite(table)):
        row = int(np.nonzero(~np.all(np.isfinite(table), axis=1))[0][0])
        raise InputFormatError("NaN or infinite sample", path, (header_line or 0) + 1 + row)
    if not fs > 0:
        raise InputFormatError(f"fs must be positive, not {fs:g}", path)
    plant = None
    if "plant" in meta:
        plant = PlantRecord.from_json(
            meta["plant"], lambda message: InputFormatError(message, path, meta_lines["plant"])
        )
    return TimeData(
        fs, table[:, 1].copy(), table[:, 2:].T.copy(), sensors_x, meta["sensor_kind"], excitation_x, plant=plant
    )
