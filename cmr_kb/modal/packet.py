"""Modal data packets: measured natural frequencies, damping and mode shapes.

The data type and its validation from a mapping; reading and writing packet
files (TOML, JSON, UFF) is :mod:`cmr_kb.measure.packet`.

A packet is a TOML or JSON file (or mapping) with these keys:

``frequencies_hz`` or ``frequencies_rad_s``
    Natural frequencies, positive, ascending order not required.
``damping_ratios`` (optional)
    One modal damping ratio per frequency, in [0, 1).
``sensors_x`` (optional)
    Sensor positions [m] where the mode shapes were measured.
``mode_shapes`` (optional, needs ``sensors_x`` or the model's sensors)
    One list per mode, one value per sensor.
``coherence`` (optional)
    Least coherence of the FRFs over the analysis band, in [0, 1]; the
    monitor treats a packet below its ``min_coherence`` as bad.
``source`` (optional)
    Free text: where the packet came from.
``plant`` (optional)
    The simulated plant the packet was measured on (frame, overrides, true
    values; see :mod:`cmr_kb.modal.plant_record`), written by the measurement
    path so that identification can report its parameter errors.
``driving_point_x`` (optional)
    Where the measured force acted [m], the reference of the shapes.
``scaling`` (optional)
    How the shapes are scaled: ``"unit_modal_mass"`` (phi^T M phi = 1, from the
    driving-point residue A_aa = phi_a^2 of a measured force) or ``"unit_length"``
    (||phi|| = 1: no driving-point sensor, or no measured force).  Absent: not
    known (files written before it was recorded), and identification treats
    the shapes as unscaled.
``scaling_method`` (optional)
    Free text: how the scaling was obtained.

Modes are sorted by frequency on load; shapes and damping follow their mode.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any, Callable, Iterable, Mapping

import numpy as np
from numpy.typing import ArrayLike

from cmr_kb.errors import PacketError
from cmr_kb.inputs import LARGEST_VALUE
from cmr_kb.modal.plant_record import PlantRecord
from cmr_kb.structures.modal import LOWEST_ELASTIC_HZ, modal_response
from cmr_kb.toml_lines import TomlLineIndex

__all__ = ["ModalPacket", "SCALINGS", "packet_from_mapping"]

_KEYS = (
    "frequencies_hz",
    "frequencies_rad_s",
    "damping_ratios",
    "sensors_x",
    "mode_shapes",
    "coherence",
    "source",
    "plant",
    "driving_point_x",
    "scaling",
    "scaling_method",
)

#: The shape scalings a packet records (see the module docstring).
SCALINGS = ("unit_modal_mass", "unit_length")


@dataclass(frozen=True)
class ModalPacket:
    """Measured modal data.

    Attributes
    ----------
    omega : ndarray, shape (n,)
        Natural frequencies [rad/s], ascending.
    damping : ndarray or None, shape (n,)
        Modal damping ratios.
    sensors_x : tuple of float or None
        Sensor positions [m].
    shapes : ndarray or None, shape (n, n_sensors)
        Mode shapes at the sensors, one row per mode (any scaling).
    source : str
        Free text.
    path : str or None
        The file the packet was read from, for messages.
    coherence : float or None
        Least FRF coherence over the band, when known.
    plant : PlantRecord or None
        The simulated plant the packet was measured on, when known.
    driving_point_x : float or None
        Where the measured force acted [m], when known.
    scaling : str or None
        One of :data:`SCALINGS`, or None when not known.
    scaling_method : str
        How the scaling was obtained (free text).
    """

    omega: np.ndarray
    damping: np.ndarray | None = None
    sensors_x: tuple[float, ...] | None = None
    shapes: np.ndarray | None = None
    source: str = ""
    path: str | None = None
    coherence: float | None = None
    plant: PlantRecord | None = None
    driving_point_x: float | None = None
    scaling: str | None = None
    scaling_method: str = ""

    @property
    def mass_normalized(self) -> bool:
        """True when the shapes are recorded as scaled to unit modal mass."""
        return self.scaling == "unit_modal_mass"

    @property
    def freq_hz(self) -> np.ndarray:
        return self.omega / (2 * np.pi)

    @property
    def has_shapes(self) -> bool:
        return self.shapes is not None

    @classmethod
    def from_response(
        cls,
        omega: ArrayLike,
        shapes: ArrayLike | None = None,
        sensors_x: Iterable[float] | None = None,
        damping: ArrayLike | None = None,
        source: str = "",
    ) -> "ModalPacket":
        """A packet holding a model's modes (e.g. a noise-free reference), sorted by frequency."""
        omega = np.asarray(omega, dtype=float)
        order = np.argsort(omega, kind="stable")
        return cls(
            omega=omega[order],
            damping=None if damping is None else np.asarray(damping, dtype=float)[order],
            sensors_x=None if sensors_x is None else tuple(float(x) for x in sensors_x),
            shapes=None if shapes is None else np.asarray(shapes, dtype=float)[order],
            source=source,
        )

    @classmethod
    def of_plant(cls, spec: Any, n_modes: int, source: str = "") -> "ModalPacket":
        """The exact packet of a plant: its first ``n_modes`` elastic modes at its sensors,
        mass-normalized, with its modal damping (``spec``: a :class:`cmr_kb.structures.BeamSpec`)."""
        r = modal_response(spec, n_modes)
        return cls.from_response(r.omega, r.shapes, spec.sensors_x, np.full(len(r.omega), spec.damping_ratio), source)

    def with_noise(self, level: float, rng: np.random.Generator) -> "ModalPacket":
        """The packet with multiplicative noise, uniform in [-level, +level], on every
        frequency and shape value (the paper's "corrupted with 10% noise", Sec. VI)."""
        omega = self.omega * (1 + rng.uniform(-level, level, self.omega.shape))
        shapes = None if self.shapes is None else self.shapes * (1 + rng.uniform(-level, level, self.shapes.shape))
        noisy = ModalPacket.from_response(omega, shapes, self.sensors_x, self.damping, self.source)
        # The scaling stays what it was, up to the noise, as a measured packet's does.
        return replace(
            noisy,
            coherence=self.coherence,
            plant=self.plant,
            driving_point_x=self.driving_point_x,
            scaling=self.scaling,
            scaling_method=self.scaling_method,
        )

    def to_dict(self) -> dict[str, Any]:
        """The packet as a JSON-ready mapping in the file format."""
        out: dict[str, Any] = {"frequencies_hz": [float(f) for f in self.freq_hz]}
        if self.damping is not None:
            out["damping_ratios"] = [float(z) for z in self.damping]
        if self.sensors_x is not None:
            out["sensors_x"] = list(self.sensors_x)
        if self.shapes is not None:
            out["mode_shapes"] = [[float(v) for v in row] for row in self.shapes]
        if self.coherence is not None:
            out["coherence"] = self.coherence
        if self.source:
            out["source"] = self.source
        if self.plant is not None:
            out["plant"] = self.plant.to_dict()
        if self.driving_point_x is not None:
            out["driving_point_x"] = self.driving_point_x
        if self.scaling is not None:
            out["scaling"] = self.scaling
        if self.scaling_method:
            out["scaling_method"] = self.scaling_method
        return out


def _numbers(value: Any, field: str, fail: Callable[..., None]) -> list[float]:
    if not isinstance(value, list) or not value:
        fail(f"'{field}' must be a non-empty list of numbers", field)
    out = []
    for i, v in enumerate(value):
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            fail(f"'{field}[{i}]' must be a number, not {v!r}", field)
        try:
            v = float(v)
        except OverflowError:  # an integer with hundreds of digits
            fail(f"'{field}[{i}]' is an integer too large for a number", field)
        if not math.isfinite(v):
            fail(f"'{field}[{i}]' is {v!r}; values must be finite", field)
        if abs(v) > LARGEST_VALUE:
            fail(f"'{field}[{i}]' is {v:g}; values beyond {LARGEST_VALUE:g} in magnitude are not measurements", field)
        out.append(float(v))
    return out


def packet_from_mapping(
    data: Mapping[str, Any], path: str | Path | None = None, lines: TomlLineIndex | None = None
) -> ModalPacket:
    """Validate a packet mapping; errors name ``path``, the line (TOML) and the field."""
    where = str(path) if path is not None else "<packet>"

    def fail(message: str, field: str | None = None) -> None:
        line = lines.line_of((field,)) if (lines is not None and field) else None
        raise PacketError(message, where, line)

    if not isinstance(data, Mapping):
        fail("a packet must be a table/object of fields")
    for key in data:
        if key not in _KEYS:
            fail(f"unknown field '{key}' (fields: {', '.join(_KEYS)})", key)
    has_hz, has_rad = "frequencies_hz" in data, "frequencies_rad_s" in data
    if has_hz == has_rad:
        fail("give exactly one of 'frequencies_hz' or 'frequencies_rad_s'")
    field = "frequencies_hz" if has_hz else "frequencies_rad_s"
    freqs = np.array(_numbers(data[field], field, fail))
    if np.any(freqs <= 0):
        fail(f"'{field}' must be positive, got {freqs[freqs <= 0][0]:g}", field)
    omega = freqs * (2 * np.pi) if has_hz else freqs
    # The floor the modal solver holds models to (structures.LOWEST_ELASTIC_HZ): below it a
    # "frequency" is no elastic mode, and 1e-320 Hz overflowed J's relative errors.
    if np.any(omega < 2 * np.pi * LOWEST_ELASTIC_HZ):
        low = float(omega[omega < 2 * np.pi * LOWEST_ELASTIC_HZ][0] / (2 * np.pi))
        fail(f"'{field}': {low:.3g} Hz is below {LOWEST_ELASTIC_HZ:g} Hz, not an elastic mode of a structure", field)
    n = len(omega)

    damping = None
    if "damping_ratios" in data:
        damping = np.array(_numbers(data["damping_ratios"], "damping_ratios", fail))
        if len(damping) != n:
            fail(f"'damping_ratios' has {len(damping)} values for {n} frequencies", "damping_ratios")
        if np.any((damping < 0) | (damping >= 1)):
            fail("'damping_ratios' must lie in [0, 1)", "damping_ratios")

    sensors = None
    if "sensors_x" in data:
        sensors = tuple(_numbers(data["sensors_x"], "sensors_x", fail))
        if np.any(np.array(sensors) < 0):
            fail("'sensors_x' must be >= 0", "sensors_x")

    shapes = None
    if "mode_shapes" in data:
        rows = data["mode_shapes"]
        if not isinstance(rows, list) or len(rows) != n:
            count = len(rows) if isinstance(rows, list) else "no list of"
            fail(f"'mode_shapes' must hold one list per mode: {count} lists for {n} frequencies", "mode_shapes")
        arr = [_numbers(row, f"mode_shapes[{i}]", fail) for i, row in enumerate(rows)]
        widths = {len(r) for r in arr}
        if len(widths) != 1:
            fail("'mode_shapes' rows differ in length", "mode_shapes")
        shapes = np.array(arr)
        if sensors is not None and shapes.shape[1] != len(sensors):
            fail(f"'mode_shapes' rows have {shapes.shape[1]} values but 'sensors_x' has {len(sensors)}", "mode_shapes")
        zero = np.where(~np.any(shapes != 0, axis=1))[0]
        if len(zero):
            fail(f"'mode_shapes[{zero[0]}]' is all zeros", "mode_shapes")

    source = data.get("source", "")
    if not isinstance(source, str):
        fail("'source' must be text", "source")
    coherence = None
    if "coherence" in data:
        coherence = _numbers([data["coherence"]], "coherence", fail)[0]
        if not 0.0 <= coherence <= 1.0:
            fail("'coherence' must lie in [0, 1]", "coherence")

    plant = None
    if "plant" in data:

        def bad(message: str) -> PacketError:
            line = lines.line_of(("plant",)) if lines is not None else None
            return PacketError(message, where, line)

        plant = PlantRecord.from_mapping(data["plant"], bad)

    driving_point_x = None
    if "driving_point_x" in data:
        driving_point_x = _numbers([data["driving_point_x"]], "driving_point_x", fail)[0]
        if driving_point_x < 0:
            fail("'driving_point_x' must be >= 0", "driving_point_x")
    scaling = data.get("scaling")
    if scaling is not None and scaling not in SCALINGS:
        fail(f"'scaling' must be one of {', '.join(SCALINGS)}, not {scaling!r}", "scaling")
    if scaling == "unit_modal_mass" and shapes is None:
        fail("'scaling' = \"unit_modal_mass\" needs 'mode_shapes'", "scaling")
    scaling_method = data.get("scaling_method", "")
    if not isinstance(scaling_method, str):
        fail("'scaling_method' must be text", "scaling_method")

    order = np.argsort(omega, kind="stable")
    return ModalPacket(
        omega=omega[order],
        damping=None if damping is None else damping[order],
        sensors_x=sensors,
        shapes=None if shapes is None else shapes[order],
        source=source,
        path=None if path is None else str(path),
        coherence=coherence,
        plant=plant,
        driving_point_x=driving_point_x,
        scaling=scaling,
        scaling_method=scaling_method,
    )
