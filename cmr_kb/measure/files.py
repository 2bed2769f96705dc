"""Time-data and FRF files: NPZ, or UFF dataset 58 (see :mod:`cmr_kb.measure.uff`).

Time data (``.npz``): ``fs`` [Hz] (scalar), ``force`` (k,) [N], ``responses``
(p, k), ``sensors_x`` (p,) [m], ``sensor_kind`` ("displacement", "velocity" or
"acceleration"), ``excitation_x`` [m].

FRF data (``.npz``): ``f`` (k,) [Hz], ``H`` (p, k) complex, ``coherence`` (p, k),
``sensors_x``, ``sensor_kind``, ``excitation_x``, ``estimator``.

A file holding ``force`` is time data; one holding ``H`` is FRF data.  Files
are written atomically.
"""

from __future__ import annotations

import zipfile
from pathlib import Path
from typing import Union

import numpy as np

from cmr_kb.errors import InputFileNotFoundError, InputFormatError
from cmr_kb.measure.frf import FRFData
from cmr_kb.measure.simulate import TimeData

__all__ = ["write_measurement", "read_measurement"]

Measurement = Union[TimeData, FRFData]
_KINDS = ("displacement", "velocity", "acceleration")


_UFF = (".uff", ".unv")


def write_measurement(data: Measurement, path: str | Path) -> None:
    """Write time data or FRFs to an ``.npz`` or UFF (``.uff``, ``.unv``: dataset 58) file."""
    path = Path(path)
    if path.suffix.lower() in _UFF:
        from cmr_kb.measure.uff import write_uff

        write_uff(data, path)
        return
    if path.suffix.lower() != ".npz":
        raise InputFormatError(f"unknown measurement format '{path.suffix}' (use .npz or .uff)", path)
    common = dict(sensors_x=np.array(data.sensors_x), sensor_kind=np.array(data.sensor_kind),
                  excitation_x=np.array(data.excitation_x))
    tmp = path.with_name(path.name + ".tmp.npz")
    if isinstance(data, TimeData):
        np.savez(tmp, fs=np.array(data.fs), force=data.force, responses=data.responses, **common)
    else:
        np.savez(tmp, f=data.f, H=data.H, coherence=data.coherence, estimator=np.array(data.estimator), **common)
    tmp.replace(path)


def read_measurement(path: str | Path) -> Measurement:
    """Read an ``.npz`` or UFF measurement, checking every field; errors name the file and field."""
    path = Path(path)
    if not path.exists():
        raise InputFileNotFoundError(path, "measurement file")
    if path.suffix.lower() in _UFF:
        from cmr_kb.measure.packet import ModalPacket
        from cmr_kb.measure.uff import read_uff

        data = read_uff(path)
        if isinstance(data, ModalPacket):
            raise InputFormatError("holds modal data (dataset 55), not time data or FRFs", path)
        return data
    try:
        with np.load(path, allow_pickle=False) as z:
            data = {k: z[k] for k in z.files}
    except (OSError, ValueError, zipfile.BadZipFile, EOFError) as exc:
        raise InputFormatError(f"not a readable .npz file ({exc.__class__.__name__})", path) from None

    def need(key: str) -> np.ndarray:
        if key not in data:
            raise InputFormatError(f"missing field '{key}'", path)
        return data[key]

    sensors_x = tuple(float(x) for x in np.atleast_1d(need("sensors_x")))
    kind = str(need("sensor_kind"))
    if kind not in _KINDS:
        raise InputFormatError(f"'sensor_kind' must be one of {', '.join(_KINDS)}, not {kind!r}", path)
    excitation_x = float(need("excitation_x"))
    if "force" in data:
        fs = float(need("fs"))
        force = np.asarray(need("force"), dtype=float)
        responses = np.atleast_2d(np.asarray(need("responses"), dtype=float))
        if not fs > 0:
            raise InputFormatError(f"'fs' must be positive, not {fs:g}", path)
        if responses.shape != (len(sensors_x), len(force)):
            raise InputFormatError(f"'responses' has shape {responses.shape}, expected ({len(sensors_x)}, "
                                   f"{len(force)}) for the sensors and samples", path)
        for name, arr in (("force", force), ("responses", responses)):
            if not np.all(np.isfinite(arr)):
                raise InputFormatError(f"'{name}' holds NaN or infinite samples", path)
        return TimeData(fs, force, responses, sensors_x, kind, excitation_x)
    if "H" in data:
        f = np.asarray(need("f"), dtype=float)
        H = np.atleast_2d(need("H"))
        coherence = np.atleast_2d(np.asarray(data.get("coherence", np.ones(H.shape)), dtype=float))
        if H.shape != (len(sensors_x), len(f)) or coherence.shape != H.shape:
            raise InputFormatError(f"'H' has shape {H.shape}, expected ({len(sensors_x)}, {len(f)})", path)
        if not np.all(np.isfinite(H)):
            raise InputFormatError("'H' holds NaN or infinite values", path)
        return FRFData(f, H.astype(complex), coherence, sensors_x, kind, excitation_x,
                       str(data.get("estimator", "H1")))
    raise InputFormatError("neither time data ('force') nor FRFs ('H')", path)
