"""The measurement path end to end: plant -> signals -> FRFs -> modes -> packet."""

from __future__ import annotations

from typing import Any, Callable, Mapping

import numpy as np

from cmr_kb.errors import ModelError
from cmr_kb.kb.frames import KnowledgeBase
from cmr_kb.measure.excitation import add_noise, excitation
from cmr_kb.measure.extraction import ModalExtraction, extract_modes
from cmr_kb.measure.frf import FRFData, estimate_frf, fast_segment_length
from cmr_kb.measure.mode_count import (
    mode_count_warning,  # re-exported: defined apart, so identify loads no scipy.signal
)
from cmr_kb.measure.plant import Plant, make_plant
from cmr_kb.measure.simulate import TimeData, simulate_plant
from cmr_kb.threads import with_single_blas_thread

__all__ = [
    "simulate_test",
    "modal_analysis",
    "EXTRACTION_METHODS",
    "SAMPLES_PER_CYCLE",
    "MAX_RECORD_BYTES",
    "sample_rate_warning",
    "mode_count_warning",
]

#: Samples per period of the highest frequency a test is to measure: fs = 2.56 f_max
#: leaves room for the anti-aliasing filter's roll-off below the Nyquist frequency.
SAMPLES_PER_CYCLE = 2.56

#: Most memory a simulated record may take.  The simulation holds the force, each
#: channel's response and its noisy copy, and per mode its state (about
#: 3 x channels + 4 arrays of the record's length); a sixth of the 24 GiB machines this
#: runs on.  Beyond it the run is refused with the numbers before any work starts
#: (--fs 1e12 asked numpy for 7.7 PiB).
MAX_RECORD_BYTES = 4 * 2**30


def sample_rate_warning(fs: float, frequencies_hz: np.ndarray) -> str | None:
    """A warning when ``fs`` [Hz] is too low to measure all of ``frequencies_hz``, the modes J uses.

    A mode is measurable below fs / 2.56 (:data:`SAMPLES_PER_CYCLE`).
    """
    frequencies_hz = np.asarray(frequencies_hz, dtype=float)
    if frequencies_hz.size == 0:
        return None
    top = float(frequencies_hz.max())
    if fs >= SAMPLES_PER_CYCLE * top:
        return None
    below = int(np.sum(frequencies_hz < fs / SAMPLES_PER_CYCLE))
    return (
        f"fs = {fs:g} Hz is too low for the {frequencies_hz.size} modes J compares (up to {top:.4g} Hz): "
        f"{below} of them lie below fs / {SAMPLES_PER_CYCLE:g} = {fs / SAMPLES_PER_CYCLE:.4g} Hz; "
        f"use fs >= {SAMPLES_PER_CYCLE * top:.4g} Hz"
    )


def simulate_test(
    kb: KnowledgeBase,
    frame: str | Plant,
    overrides: Mapping[str, Any] | None = None,
    elements: int | None = None,
    damping_ratio: float | None = None,
    kind: str = "random",
    duration: float | None = None,
    fs: float | None = None,
    noise: float = 0.0,
    seed: int = 0,
    sensor: str = "acceleration",
    input_noise: float = 0.0,
    progress: Callable[[int, int], None] | None = None,
) -> TimeData:
    """Simulate a modal test of a plant made from ``frame`` (or of a given Plant).

    Defaults choose the test from the plant: ``fs`` = 2.56 x the fourth elastic
    frequency, ``duration`` = 4.5 segments of 10 / (half-power bandwidth of the
    first mode) seconds, so the FRF resolution is a tenth of that bandwidth.
    ``warnings`` of the result says when ``fs`` is too low for the modes J
    compares (the knowledge file's ``modes``: all below fs / 2.56).
    ``noise`` is sensor noise and ``input_noise`` noise on the measured force,
    each a fraction of the channel's RMS; the plant is driven by the true force.
    """
    plant = frame if isinstance(frame, Plant) else make_plant(kb, frame, overrides, elements, damping_ratio, sensor)
    sol = plant.solution
    elastic = sol.omega[sol.rigid_body_modes :] / (2 * np.pi)
    if elastic.size == 0:
        raise ModelError("the plant has no elastic mode")
    fs = fs or max(32.0, 2.56 * float(elastic[min(3, elastic.size - 1)]))
    if fs < 2.56 * float(elastic[0]):
        raise ModelError(
            f"fs = {fs:g} Hz is too low for the band: the first mode is at {elastic[0]:.4g} Hz "
            f"(use at least 2.56 x that)"
        )
    zeta = max(plant.spec.damping_ratio, 1e-4)
    if duration is None:
        duration = 4.5 * 10 / (2 * zeta * float(elastic[0]))
    if not (fs > 0 and duration > 0):
        raise ModelError("fs and duration must be positive")
    # Independent streams for the force, the sensor noise and the force noise: seeds
    # seed and seed + 1 would make one run's noise the next run's force.
    samples = fs * duration + 1
    needed = samples * (3 * (len(plant.sensors) + 1) + 4) * 8
    if needed > MAX_RECORD_BYTES:
        raise ModelError(
            f"the record needs {samples:.3g} samples ({duration:g} s at {fs:g} Hz) x "
            f"{len(plant.sensors)} sensors, about {needed / 2**30:.3g} GiB of memory, above the "
            f"{MAX_RECORD_BYTES / 2**30:g} GiB a simulated test may take; shorten the duration or "
            "lower the sample rate"
        )
    force_stream, sensor_stream, input_stream = np.random.SeedSequence(seed).spawn(3)
    warning = sample_rate_warning(fs, elastic[: kb.header.modes])
    hits = 1
    if kind == "impulse":
        # As many blows as leave each block time for the first mode to ring down to 1e-4
        # (ln 1e4 / (zeta w_1)), at most 8: averaged, they give the coherence.
        ring_down = np.log(1e4) / (zeta * 2 * np.pi * float(elastic[0]))
        hits = int(min(8, max(1, duration // ring_down)))
    force = excitation(kind, fs, duration, seed=force_stream, hits=hits)
    data = simulate_plant(plant, force, fs, progress)
    responses = add_noise(data.responses, noise, np.random.default_rng(sensor_stream)) if noise else data.responses
    measured_force = (
        add_noise(data.force, input_noise, np.random.default_rng(input_stream))[0] if input_noise else data.force
    )
    return TimeData(
        data.fs,
        measured_force,
        responses,
        data.sensors_x,
        data.sensor_kind,
        data.excitation_x,
        warnings=(warning,) if warning else (),
        plant=data.plant,
    )


#: The extraction methods: two on FRFs, two in the time domain (:mod:`cmr_kb.measure.subspace`).
EXTRACTION_METHODS = ("circle", "lscf", "era", "ssi")


@with_single_blas_thread
def modal_analysis(
    data: TimeData | FRFData,
    n_modes: int | None = None,
    estimator: str = "H1",
    nperseg: int | None = None,
    fmax: float | None = None,
    method: str = "circle",
) -> tuple[FRFData, ModalExtraction]:
    """FRFs (when given time data) and the modes in them.

    ``method``: "circle", peak picking with a local least-squares single-mode
    fit (:func:`cmr_kb.measure.extract_modes`), "lscf", the least-squares
    complex frequency method with a stabilization diagram
    (:func:`cmr_kb.measure.lscf.extract_modes_lscf`), or on time data "era"
    (OKID and ERA) or "ssi" (covariance-driven SSI on the responses), each with
    a stabilization diagram (:func:`cmr_kb.measure.subspace.extract_modes_time`).
    The FRFs are estimated for the time-domain methods too, for the plot.
    ``n_modes``: the modes the packet is to hold (J's count, the knowledge
    file's ``modes``); fewer found adds a warning.
    """
    if method not in EXTRACTION_METHODS:
        raise ModelError(f"unknown method {method!r}; choose one of {', '.join(EXTRACTION_METHODS)}")
    if fmax is not None:
        nyquist = data.fs / 2 if isinstance(data, TimeData) else float(data.f[-1])
        if fmax > nyquist:
            raise ModelError(
                f"the sample rate is too low for the band: fmax = {fmax:g} Hz is above "
                f"{nyquist:g} Hz, the highest frequency measured"
            )
    if data.sensor_kind == "moment_rate":
        raise ModelError(
            "modal packets need displacement, velocity or acceleration sensors: moment-rate "
            "sensors measure slope differences, not the transverse mode shapes"
        )
    time_domain = method in ("era", "ssi")
    if time_domain and not isinstance(data, TimeData):
        raise ModelError(f"method {method!r} identifies modes from time data; these are FRFs (use circle or lscf)")
    if isinstance(data, TimeData):
        if nperseg is None:
            # 4.5 half-overlapping segments: 8 averages; rounded down to a fast FFT length.
            nperseg = fast_segment_length(int(len(data.force) / 4.5 * 2 / 2))
        frf = estimate_frf(data, estimator, nperseg)  # impulse records: the exponential window
    else:
        frf = data
    if time_domain:
        from cmr_kb.measure.subspace import extract_modes_time

        assert isinstance(data, TimeData)  # refused above otherwise; this tells the type checker
        extraction = extract_modes_time(data, method, fmax=fmax)
    elif method == "lscf":
        from cmr_kb.measure.lscf import extract_modes_lscf

        # The band from the peaks the circle method sees: LSCF needs one to place its poles in.
        peaks = extract_modes(frf, fmax=fmax).modes
        if not peaks:
            raise ModelError("no resonance found in the FRFs to set the LSCF band")
        lo = 0.5 * peaks[0].frequency_hz
        hi = fmax if fmax is not None else min(float(frf.f[-1]), 1.1 * peaks[-1].frequency_hz)
        extraction = extract_modes_lscf(frf, lo, hi)
    else:
        extraction = extract_modes(frf, fmax=fmax)
    if n_modes is not None:
        top = fmax if fmax is not None else float(frf.f[-1])
        warning = mode_count_warning(len(extraction.modes), n_modes, top)
        if warning:
            extraction.warnings.append(warning)
    return frf, extraction
