"""Measured data: plants, test simulation, excitation, FRF estimation, modal extraction, files.

The packet and plant-record types are :mod:`cmr_kb.modal`'s; packet files are read and
written here (:func:`load_packet`, :func:`write_packet`).
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from cmr_kb.lazy import export_names, load_export

# The names load on first use (PEP 562): identification reads packets only, and importing
# extraction and FRF estimation with them pulled scipy.signal, scipy.stats and
# scipy.optimize into every `cmr-kb identify` (0.55 s of its 1.05 s CPU).
# `excitation` is both a submodule and a function: loaded lazily, the submodule (set on the
# package by any import of it) would shadow the function, so these load now (numpy only).
from cmr_kb.measure.excitation import EXCITATIONS, add_noise, excitation  # noqa: F401 -- exported

_EXPORTS = {
    "ExtractedMode": "cmr_kb.measure.extraction",
    "FORCE_MODELS": "cmr_kb.measure.simulate",
    "FRFData": "cmr_kb.measure.frf",
    "EXTRACTION_METHODS": "cmr_kb.measure.pipeline",
    "ModalExtraction": "cmr_kb.measure.extraction",
    "Plant": "cmr_kb.measure.plant",
    "SAMPLES_PER_CYCLE": "cmr_kb.measure.pipeline",
    "SENSOR_KINDS": "cmr_kb.measure.plant",
    "StabilizationDiagram": "cmr_kb.measure.lscf",
    "TimeData": "cmr_kb.measure.simulate",
    "WINDOWS": "cmr_kb.measure.frf",
    "estimate_frf": "cmr_kb.measure.frf",
    "extract_modes": "cmr_kb.measure.extraction",
    "fast_segment_length": "cmr_kb.measure.frf",
    "extract_modes_lscf": "cmr_kb.measure.lscf",
    "is_impulse_record": "cmr_kb.measure.frf",
    "load_packet": "cmr_kb.measure.packet",
    "load_plant": "cmr_kb.measure.plant",
    "lscf_poles": "cmr_kb.measure.lscf",
    "make_plant": "cmr_kb.measure.plant",
    "modal_analysis": "cmr_kb.measure.pipeline",
    "mode_count_warning": "cmr_kb.measure.mode_count",
    "PacketFile": "cmr_kb.measure.packet_file",
    "packet_from_file": "cmr_kb.measure.packet_file",
    "read_measurement": "cmr_kb.measure.files",
    "remove_window_decay": "cmr_kb.measure.frf",
    "resolution_warning": "cmr_kb.measure.frf",
    "sample_rate_warning": "cmr_kb.measure.pipeline",
    "simulate_plant": "cmr_kb.measure.simulate",
    "simulate_test": "cmr_kb.measure.pipeline",
    "window_warning": "cmr_kb.measure.frf",
    "write_measurement": "cmr_kb.measure.files",
    "write_packet": "cmr_kb.measure.packet",
}

if TYPE_CHECKING:  # "X as X": re-exported for the type checker (the names load lazily at run time)
    from cmr_kb.measure.extraction import ExtractedMode as ExtractedMode
    from cmr_kb.measure.extraction import ModalExtraction as ModalExtraction
    from cmr_kb.measure.extraction import extract_modes as extract_modes
    from cmr_kb.measure.files import read_measurement as read_measurement
    from cmr_kb.measure.files import write_measurement as write_measurement
    from cmr_kb.measure.frf import WINDOWS as WINDOWS
    from cmr_kb.measure.frf import FRFData as FRFData
    from cmr_kb.measure.frf import estimate_frf as estimate_frf
    from cmr_kb.measure.frf import fast_segment_length as fast_segment_length
    from cmr_kb.measure.frf import is_impulse_record as is_impulse_record
    from cmr_kb.measure.frf import remove_window_decay as remove_window_decay
    from cmr_kb.measure.frf import resolution_warning as resolution_warning
    from cmr_kb.measure.frf import window_warning as window_warning
    from cmr_kb.measure.lscf import StabilizationDiagram as StabilizationDiagram
    from cmr_kb.measure.lscf import extract_modes_lscf as extract_modes_lscf
    from cmr_kb.measure.lscf import lscf_poles as lscf_poles
    from cmr_kb.measure.mode_count import mode_count_warning as mode_count_warning
    from cmr_kb.measure.packet import load_packet as load_packet
    from cmr_kb.measure.packet import write_packet as write_packet
    from cmr_kb.measure.packet_file import PacketFile as PacketFile
    from cmr_kb.measure.packet_file import packet_from_file as packet_from_file
    from cmr_kb.measure.pipeline import EXTRACTION_METHODS as EXTRACTION_METHODS
    from cmr_kb.measure.pipeline import SAMPLES_PER_CYCLE as SAMPLES_PER_CYCLE
    from cmr_kb.measure.pipeline import modal_analysis as modal_analysis
    from cmr_kb.measure.pipeline import sample_rate_warning as sample_rate_warning
    from cmr_kb.measure.pipeline import simulate_test as simulate_test
    from cmr_kb.measure.plant import SENSOR_KINDS as SENSOR_KINDS
    from cmr_kb.measure.plant import Plant as Plant
    from cmr_kb.measure.plant import load_plant as load_plant
    from cmr_kb.measure.plant import make_plant as make_plant
    from cmr_kb.measure.simulate import FORCE_MODELS as FORCE_MODELS
    from cmr_kb.measure.simulate import TimeData as TimeData
    from cmr_kb.measure.simulate import simulate_plant as simulate_plant

__all__ = sorted([*_EXPORTS, "EXCITATIONS", "add_noise", "excitation"])


def __getattr__(name: str) -> Any:
    return load_export(globals(), _EXPORTS, name)


def __dir__() -> list[str]:
    return export_names(globals(), _EXPORTS)
