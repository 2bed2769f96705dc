"""Campaigns: thousands of independent trials on Dask, resumable, one JSON line per trial.

Each trial's random stream is ``SeedSequence(seed, spawn_key=grid coordinates +
replicate)``, so a trial's result depends on the campaign and its place in the
grid only, never on the number of workers or the order they finish in.  Trials
are sent to the workers in batches (one task costs the scheduler about a
millisecond; a packet trial costs a few): the results are written by this
process, one line per trial, as each batch comes back, and flushed, so a
campaign killed at any point loses at most the batches in flight.  A rerun reads
the file, drops a torn last line, and runs only the trials it does not hold.
A run first claims its folder (an flock on ``.campaign.lock``, so a second run on
the same folder is refused) and checks its marker, ``campaign.json``, before it
changes anything there; a results file without one is not its own.

The knowledge base, its discrimination net and the model caches live in a
per-process context keyed by the campaign's fingerprint: built once per worker,
not per trial.  BLAS is held to one thread per worker
(:func:`cmr_kb.threads.single_blas_thread`; Dask's nanny also sets
OMP_NUM_THREADS=1): these matrices are small, and two workers each spawning
threads on two cores only contend.
"""

from __future__ import annotations

import dataclasses
import json
import logging
import math
import os
import time
import traceback
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Iterable, Iterator, Sequence

import numpy as np

from cmr_kb.campaign.spec import LoadedCampaign, Trial
from cmr_kb.errors import CmrKbError, InputFormatError
from cmr_kb.inputs import json_ready
from cmr_kb.kb import DiscriminationNet, KnowledgeBase, parse_knowledge

__all__ = [
    "CampaignRun",
    "TrialRecord",
    "run_campaign",
    "run_trials",
    "read_results",
    "trial_rng",
    "local_cluster",
    "RESULTS_FILE",
    "META_FILE",
    "DASK_HINT",
]

RESULTS_FILE = "trials.jsonl"
META_FILE = "campaign.json"
DASK_HINT = (
    "dask.distributed is not installed: pip install '.[campaign]' in a checkout (pip install "
    "'cmr-kb[campaign]' from an index), or run in this process with --workers 0"
)

Progress = Callable[[int, int, int], None]  # (done, total, failed)


@dataclass(frozen=True)
class Payload:
    """What a worker needs to run a campaign's trials (small, picklable, no file access for the
    knowledge: a remote worker may not share this machine's files)."""

    fingerprint: str
    study: str
    identify: str
    seed: int
    knowledge_text: str
    knowledge_name: str
    scenario_path: str | None
    false_alarm: dict[str, Any]
    spread: float = 0.0

    @classmethod
    def of(cls, loaded: LoadedCampaign) -> "Payload":
        s = loaded.spec
        return cls(
            loaded.fingerprint,
            s.study,
            s.identify,
            s.seed,
            loaded.knowledge_text,
            str(loaded.knowledge_path),
            s.scenario,
            s.false_alarm.model_dump(),
            s.plants.spread,
        )


@dataclass
class TrialRecord:
    """One line of the results file."""

    key: str
    coordinates: dict[str, Any]
    replicate: int
    result: dict[str, Any] | None
    error: str | None
    cpu_s: float
    worker: int

    def to_json(self) -> str:
        return json.dumps(dataclasses.asdict(self), allow_nan=False, default=_jsonable)


def _jsonable(value: Any) -> Any:
    if isinstance(value, (np.floating, np.integer)):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.tolist()
    raise TypeError(f"not JSON: {type(value).__name__}")


def trial_rng(seed: int, trial: Trial) -> np.random.Generator:
    """The trial's random stream: from the campaign seed and the trial's place in the grid."""
    return np.random.default_rng(np.random.SeedSequence(seed, spawn_key=trial.spawn_key))


# --- per-process context ---------------------------------------------------------------


@dataclass
class _Context:
    kb: KnowledgeBase
    net: DiscriminationNet
    by_tolerance: dict[float, KnowledgeBase] = field(default_factory=dict)
    scenario: Any = None

    def kb_with_tolerance(self, tolerance: float) -> KnowledgeBase:
        if tolerance not in self.by_tolerance:
            monitoring = self.kb.monitoring.model_copy(update={"tolerance": float(tolerance)})
            self.by_tolerance[tolerance] = dataclasses.replace(self.kb, monitoring=monitoring)
        return self.by_tolerance[tolerance]


_CONTEXTS: dict[str, _Context] = {}


def _context(payload: Payload) -> _Context:
    ctx = _CONTEXTS.get(payload.fingerprint)
    if ctx is None:
        kb = parse_knowledge(payload.knowledge_text, payload.knowledge_name)
        ctx = _Context(kb, DiscriminationNet.from_knowledge(kb))
        if payload.scenario_path is not None:
            from cmr_kb.loop.scenario import load_scenario

            ctx.scenario = load_scenario(payload.scenario_path)
        _CONTEXTS.clear()  # one campaign at a time per worker: keep the memory of one
        _CONTEXTS[payload.fingerprint] = ctx
    return ctx


# --- the trials --------------------------------------------------------------------------


def _plant_overrides(kb: KnowledgeBase, frame: str, offset: float, rng: np.random.Generator) -> dict[str, float]:
    """EI and rhoA of the plant drawn uniformly within +-offset of the frame's nominal values."""
    from cmr_kb.structures import spec_for_frame

    if not offset:
        return {}
    u = rng.uniform(-offset, offset, 2)
    spec = spec_for_frame(kb, frame)
    return {"EI": float(spec.EI) * (1 + float(u[0])), "rhoA": float(spec.rhoA) * (1 + float(u[1]))}


def _measured_packet(
    kb: KnowledgeBase,
    frame: str,
    overrides: dict[str, Any],
    noise: float,
    source: str,
    rng: np.random.Generator,
    modes: int | None = None,
    sensors: Sequence[float] | None = None,
) -> tuple[Any, bool]:
    """The modal data of a trial and whether its shapes are mass-normalized.

    ``packets``: the true plant's first ``modes`` (default NM) modes at its sensors,
    mass-normalized, with uniform multiplicative noise (as the loop's packets, Sec. VI's
    "10% noise").  ``signals``: a simulated random-excitation test with sensor noise (a
    fraction of each channel's RMS), H1 FRFs, and the modes extracted from them.
    ``sensors`` [m] replaces the frame's sensor positions (the models are then evaluated at
    the same positions, as for any packet).
    """
    from cmr_kb.modal import ModalPacket

    nm = modes or kb.header.modes
    if sensors is not None:
        overrides = {**overrides, "sensors_x": [float(x) for x in sensors]}
    if source == "packets":
        from cmr_kb.structures import spec_for_frame

        exact = ModalPacket.of_plant(spec_for_frame(kb, frame, overrides), nm, source=f"{frame} plant")
        return (exact.with_noise(noise, rng) if noise else exact), True
    from cmr_kb.measure.pipeline import modal_analysis, simulate_test

    data = simulate_test(kb, frame, overrides, noise=noise, seed=int(rng.integers(2**31)))
    _, extraction = modal_analysis(data)
    return extraction.packet(nm), data.excitation_x in data.sensors_x


def _trial_plant_and_packet(
    kb: KnowledgeBase, frame: str, trial: Trial, rng: np.random.Generator
) -> tuple[dict[str, float], Any, bool]:
    """A trial's plant (its drawn EI and rhoA) and the packet measured on it, at the trial's
    noise, source, modes and sensors; and whether the packet's shapes are mass-normalized."""
    overrides = _plant_overrides(kb, frame, trial.value("offset"), rng)
    packet, mass_normalized = _measured_packet(
        kb,
        frame,
        overrides,
        trial.value("noise"),
        trial.value("source"),
        rng,
        trial.value("modes"),
        trial.value("sensors"),
    )
    return overrides, packet, mass_normalized


def _identification(ctx: _Context, payload: Payload, trial: Trial, rng: np.random.Generator) -> dict[str, Any]:
    from cmr_kb.identify import identify_cycle, identify_model, identify_parameters

    frame = trial.value("frames")
    overrides, packet, mass_normalized = _trial_plant_and_packet(ctx.kb, frame, trial, rng)
    search = trial.value("search")
    if payload.identify == "model":
        found = identify_model(ctx.kb, packet, search, net=ctx.net)
        model, J, match, evaluations = found.model, found.J, found.match, found.evaluations
    else:
        cycle = identify_cycle(ctx.kb, packet, search=search, mass_normalized=mass_normalized)
        model, J, match = cycle.model, cycle.J, cycle.match
        evaluations = len({m for c in cycle.cycles for m in c.competing})
    out: dict[str, Any] = {
        "true": frame,
        "model": model,
        "correct": model == frame,
        "J": J,
        "match": match,
        "evaluations": evaluations,
        "modes": len(packet.omega),
    }
    if model != frame:
        # J of the true form itself on the same data: at or above the chosen model's, the data
        # cannot tell the two apart (no search could); below it, the search missed it.
        if payload.identify == "model":
            from cmr_kb.identify import ModelEvaluator

            out["J_true"] = ModelEvaluator.for_knowledge(ctx.kb, packet).J(frame)
        else:
            out["J_true"] = identify_parameters(ctx.kb, frame, packet, mass_normalized=mass_normalized).J
    return out


def _false_alarm(ctx: _Context, payload: Payload, trial: Trial, rng: np.random.Generator) -> dict[str, Any]:
    from cmr_kb.modal import ModalPacket
    from cmr_kb.rules import Monitor
    from cmr_kb.structures import spec_for_frame

    frame = trial.value("frames")
    tolerance = trial.value("tolerance")
    noise = trial.value("noise")
    kb = ctx.kb_with_tolerance(tolerance)
    exact = ModalPacket.of_plant(spec_for_frame(kb, frame), kb.header.modes)
    settings = payload.false_alarm
    monitor = Monitor(kb, frame)
    beyond = 0
    for k in range(settings["packets"]):
        monitor.process(exact.with_noise(noise, rng) if noise else exact, t=k * settings["period_s"])
    for event in monitor.log.events:
        if event["type"] == "packet" and math.isfinite(event["h"]) and event["h"] > tolerance:
            beyond += 1
    hours = settings["packets"] * settings["period_s"] / 3600.0
    return {
        "model": frame,
        "packets": settings["packets"],
        "hours": hours,
        "alarms": monitor.identifications,
        # Every new gain a false alarm put in use counts, a swap or a retune.
        "swaps": monitor.controller_changes,
        "beyond_tolerance": beyond,
    }


def _parameters(ctx: _Context, payload: Payload, trial: Trial, rng: np.random.Generator) -> dict[str, Any]:
    from cmr_kb.identify import identify_cycle, parameter_errors
    from cmr_kb.structures import spec_for_frame

    frame = trial.value("frames")
    overrides, packet, mass_normalized = _trial_plant_and_packet(ctx.kb, frame, trial, rng)
    cycle = identify_cycle(ctx.kb, packet, mass_normalized=mass_normalized)
    true_spec = spec_for_frame(ctx.kb, frame, overrides)
    found_spec = spec_for_frame(ctx.kb, cycle.model, cycle.parameters)
    names = ("EI", "rhoA")
    errors = parameter_errors({n: getattr(found_spec, n) for n in names}, {n: getattr(true_spec, n) for n in names})
    wave = math.sqrt(found_spec.EI / found_spec.rhoA) / math.sqrt(true_spec.EI / true_spec.rhoA)
    return {
        "true": frame,
        "model": cycle.model,
        "correct": cycle.model == frame,
        "J": cycle.J,
        "mass_normalized": mass_normalized,
        "EI_error_pct": errors["EI"],
        "rhoA_error_pct": errors["rhoA"],
        "wave_speed_error_pct": 100.0 * (wave - 1.0),
        "cycles": len(cycle.cycles),
    }


def _loop(ctx: _Context, payload: Payload, trial: Trial, rng: np.random.Generator) -> dict[str, Any]:
    from cmr_kb.loop.runner import run_scenario
    from cmr_kb.loop.study import study

    loaded = ctx.scenario
    s = loaded.scenario
    noisy = s.model_copy(update={"packets": s.packets.model_copy(update={"noise": trial.value("noise")})})
    run = run_scenario(dataclasses.replace(loaded, scenario=noisy), seed=int(rng.integers(2**31)))
    st = study(run)
    out: dict[str, Any] = {}
    for method, results in st.results.items():
        changes = results[1:] if len(results) > 1 else results
        out[method] = {
            "first_mode_damping": float(np.mean([c.first_mode_damping for c in changes])),
            "gain_error_pct": float(np.mean([c.gain_error_pct for c in changes])),
            "param_error_pct": float(np.mean([c.param_error_pct for c in changes])),
            "stable": bool(all(c.stable for c in results)),
            "identified": [c.identified_form for c in results],
        }
    return out


#: Slots of a configuration's own payload and end springs that a study draws (where the form has them).
DRAWN_SLOTS = ("tip_mass", "tip_inertia", "left_k", "left_kr", "right_k", "right_kr")


def _study(ctx: _Context, payload: Payload, trial: Trial, rng: np.random.Generator) -> dict[str, Any]:
    """One random plant of the scenario, every method on it: per configuration, what the claims compare.

    The beam is one beam: EI and rhoA take one factor each, in [1 - spread, 1 + spread], for every
    configuration; each configuration's payload and end springs take their own.  The controllers
    know only what the scenario gives them (the a priori form and its nominal parameters).
    """
    from cmr_kb.loop.runner import run_scenario
    from cmr_kb.loop.study import study
    from cmr_kb.structures import spec_for_frame

    loaded = ctx.scenario
    s = loaded.scenario
    spread = payload.spread
    beam = 1.0 + rng.uniform(-spread, spread, 2)
    configurations = []
    for cfg in s.configuration:
        spec = spec_for_frame(loaded.kb, cfg.frame, cfg.overrides)
        overrides = {**cfg.overrides, "EI": float(spec.EI * beam[0]), "rhoA": float(spec.rhoA * beam[1])}
        for slot in DRAWN_SLOTS:
            value = float(getattr(spec, slot, 0.0) or 0.0)
            if value:
                overrides[slot] = value * (1.0 + float(rng.uniform(-spread, spread)))
        configurations.append(cfg.model_copy(update={"overrides": overrides}))
    drawn = s.model_copy(update={"configuration": configurations})
    st = study(run_scenario(dataclasses.replace(loaded, scenario=drawn), seed=int(rng.integers(2**31))))
    rows = []
    for i, cfg in enumerate(s.configuration):
        row: dict[str, Any] = {"form": cfg.form_name, "t": cfg.t, "overrides": configurations[i].overrides}
        for method, results in st.results.items():
            c = results[i]
            row[method] = {
                "stable": bool(c.stable),
                "reached": bool(c.reached),
                "cost_increase_pct": c.cost_increase_pct,
                "first_mode_damping": c.first_mode_damping,
                "settling_time_s": c.settling_time_s,
                "identified": c.identified_form,
            }
        rows.append(row)
    return {"EI_factor": float(beam[0]), "rhoA_factor": float(beam[1]), "configurations": rows}


_STUDIES = {
    "identification": _identification,
    "false-alarm": _false_alarm,
    "parameters": _parameters,
    "loop": _loop,
    "study": _study,
}


def run_trials(payload: Payload, trials: Sequence[Trial]) -> list[TrialRecord]:
    """Run ``trials`` in this process (a worker's task); a trial that raises is recorded with its error."""
    from cmr_kb.threads import single_blas_thread

    # One BLAS thread per worker (a user's OMP_NUM_THREADS etc. kept; Dask's nanny sets them to 1).
    with single_blas_thread():
        ctx = _context(payload)
        out = []
        for trial in trials:
            cpu0 = time.process_time()
            result, error = None, None
            try:
                result = json_ready(_STUDIES[payload.study](ctx, payload, trial, trial_rng(payload.seed, trial)))
            except Exception as exc:  # noqa: BLE001 -- a failing trial is a result, recorded
                error = f"{type(exc).__name__}: {exc}".splitlines()[0][:300]
                logging.getLogger(__name__).debug("trial %s failed\n%s", trial.key, traceback.format_exc())
            out.append(
                TrialRecord(
                    trial.key,
                    dict(trial.coordinates),
                    trial.replicate,
                    result,
                    error,
                    time.process_time() - cpu0,
                    os.getpid(),
                )
            )
        return out


# --- the results file --------------------------------------------------------------------


def read_results(directory: str | Path) -> list[dict[str, Any]]:
    """Every complete record of a results directory (a torn last line is left out)."""
    path = Path(directory) / RESULTS_FILE
    if not path.exists():
        return []
    out = []
    with open(path, "rb") as fh:
        for number, raw in enumerate(fh, start=1):
            if not raw.endswith(b"\n"):
                break  # a torn last line: the trial was not recorded, it runs again
            try:
                record = json.loads(raw)
            except ValueError:  # not UTF-8, not JSON, an integer beyond the digit limit
                raise InputFormatError(f"line {number} is not a JSON record", path, number) from None
            if not isinstance(record, dict) or not isinstance(record.get("key"), str):
                raise InputFormatError(f"line {number} is not a trial record", path, number)
            out.append(record)
    return out


#: The lock file a running campaign holds (flock) on its results folder.
LOCK_FILE = ".campaign.lock"


def _refuse_link(path: Path) -> None:
    if path.is_symlink():
        raise InputFormatError(
            "is a symbolic link; a campaign writes only files of its own folder, "
            "never through a link: choose another --out",
            path,
        )


def _claim(directory: Path) -> int:
    """Lock ``directory`` for one campaign run; returns the lock's file descriptor (closing it
    releases the lock, as does the process's end, a kill included).

    Raises
    ------
    InputFormatError
        Another run holds the folder, or the lock file is not a plain file of its own.
    """
    import fcntl

    lock = directory / LOCK_FILE
    _refuse_link(lock)
    try:
        # O_NOFOLLOW: a link planted at the lock's name is refused, never opened.
        fd = os.open(lock, os.O_RDWR | os.O_CREAT | os.O_NOFOLLOW | os.O_NONBLOCK, 0o644)
    except OSError as exc:
        from cmr_kb.inputs import os_error_reason

        raise InputFormatError(f"{os_error_reason(exc)} (the campaign's lock file)", lock) from None
    try:
        import stat

        if not stat.S_ISREG(os.fstat(fd).st_mode):
            raise InputFormatError("is not a plain file (the campaign's lock file)", lock)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            raise InputFormatError(
                "another campaign run is writing into this folder; wait for it to end, or choose another --out",
                directory,
            ) from None
    except BaseException:
        os.close(fd)
        raise
    return fd


def _prepare(directory: Path, loaded: LoadedCampaign) -> dict[str, dict[str, Any]]:
    """The results directory, checked against the campaign; the records it holds by key.

    Called with the folder claimed (:func:`_claim`). Nothing in it is changed until the
    folder is known to be this campaign's: its ``campaign.json`` (the marker) names this
    campaign, or the folder holds no results file yet. A ``trials.jsonl`` without a
    marker is someone else's file and is refused untouched; so is any link.
    """
    meta_path = directory / META_FILE
    path = directory / RESULTS_FILE
    _refuse_link(meta_path)
    _refuse_link(path)
    meta = {
        "name": loaded.spec.name,
        "study": loaded.spec.study,
        "fingerprint": loaded.fingerprint,
        "trials": loaded.trial_count,
    }
    if meta_path.exists():
        try:
            held = json.loads(meta_path.read_text())
        except (ValueError, OSError):  # not UTF-8, not JSON, an integer beyond the digit limit
            raise InputFormatError("not a campaign's metadata file", meta_path) from None
        if not isinstance(held, dict) or held.get("fingerprint") != loaded.fingerprint:
            raise InputFormatError(
                f"holds the results of another campaign ({held.get('name') if isinstance(held, dict) else '?'}, "
                "or this one before its file or knowledge changed): choose another --out",
                meta_path,
            )
    elif path.exists():
        raise InputFormatError(
            f"has no {META_FILE} beside it, so it is not a campaign's results file; it is "
            "left untouched: choose another --out",
            path,
        )
    else:
        from cmr_kb.inputs import atomic_write

        atomic_write(meta_path, json.dumps(meta, indent=2) + "\n")
    if path.exists():
        if not path.is_file():
            raise InputFormatError("is not a plain file (the campaign's results)", path)
        data = path.read_bytes()
        if data and not data.endswith(b"\n"):
            # Drop the torn line a kill left, so the next record starts on its own line.
            with open(path, "r+b") as fh:
                fh.truncate(data.rfind(b"\n") + 1)
    keys = {t.key for t in loaded.trials()}
    return {r["key"]: r for r in read_results(directory) if r["key"] in keys}


# --- running -----------------------------------------------------------------------------


@dataclass
class CampaignRun:
    """A campaign's outcome: every record (the ones held before and the new ones) and the cost."""

    loaded: LoadedCampaign
    directory: Path
    records: list[dict[str, Any]]
    ran: int
    skipped: int
    failed: int
    wall_s: float
    trials_cpu_s: float
    workers: int

    @property
    def complete(self) -> bool:
        return len(self.records) == self.loaded.trial_count


def _batches(trials: list[Trial], size: int) -> Iterator[list[Trial]]:
    for i in range(0, len(trials), size):
        yield trials[i : i + size]


def _batch_size(todo: int, workers: int) -> int:
    # About 32 batches per worker, at most 20 trials each: the last batches decide when a
    # campaign ends, and with 8 per worker (32 cycle trials, 15 s each) 504 trials took
    # 156 s on 2 workers against 236 s in one process (1.52x); the scheduler's cost per
    # task (about a millisecond) stays small beside a batch's work either way.
    return max(1, min(20, math.ceil(todo / max(1, 32 * workers))))


def _interleaved(trials: list[Trial]) -> list[Trial]:
    """The trials in a fixed shuffled order, so each batch mixes the grid's plants and noise levels
    (in grid order a batch held one plant's trials, and plants differ 2x in cost).  Results do
    not depend on the order: each trial's seed comes from its place in the grid."""
    order = np.random.default_rng(0).permutation(len(trials))
    return [trials[i] for i in order]


def run_campaign(
    loaded: LoadedCampaign,
    directory: str | Path,
    workers: int = 2,
    scheduler: str | None = None,
    progress: Progress | None = None,
    batch_size: int | None = None,
) -> CampaignRun:
    """Run every trial of the campaign not yet in ``directory``'s results file.

    Parameters
    ----------
    loaded : LoadedCampaign
        The validated campaign.
    directory : path
        Where ``trials.jsonl`` and ``campaign.json`` live; a rerun resumes there.
    workers : int
        Worker processes of a LocalCluster (one thread each); 0 runs in this process without Dask.
    scheduler : str, optional
        ``tcp://HOST:PORT`` of a running Dask scheduler to use instead of a LocalCluster.
    progress : callable, optional
        ``progress(done, total, failed)`` after each batch.
    batch_size : int, optional
        Trials per task (default: about 8 tasks per worker, at most 50 trials each).
    """
    if workers < 0:
        raise CmrKbError(f"--workers: {workers} is negative (0 runs in this process)")
    directory = Path(directory)
    if directory.is_symlink() or (directory.exists() and not directory.is_dir()):
        raise InputFormatError("--out: exists and is not a directory of its own (a file or a link)", directory)
    directory.mkdir(parents=True, exist_ok=True)
    lock = _claim(directory)
    try:
        return _run_claimed(loaded, directory, workers, scheduler, progress, batch_size)
    finally:
        os.close(lock)


def _run_claimed(
    loaded: LoadedCampaign,
    directory: Path,
    workers: int,
    scheduler: str | None,
    progress: Progress | None,
    batch_size: int | None,
) -> CampaignRun:
    """:func:`run_campaign` on a folder this run has claimed."""
    held = _prepare(directory, loaded)
    todo = _interleaved([t for t in loaded.trials() if t.key not in held])
    total = loaded.trial_count
    records = list(held.values())
    failed = sum(1 for r in records if r.get("error"))
    done = len(records)
    wall0 = time.perf_counter()
    payload = Payload.of(loaded)
    size = batch_size or _batch_size(len(todo), workers if (workers or scheduler) else 1)
    cpu = 0.0
    ran = 0
    if progress is not None:
        progress(done, total, failed)
    # O_NOFOLLOW: the results file was checked to be a plain file of this folder; a link put
    # there since is refused, not written through.
    append = os.open(directory / RESULTS_FILE, os.O_WRONLY | os.O_APPEND | os.O_CREAT | os.O_NOFOLLOW, 0o644)
    with open(append, "a", encoding="utf-8") as out:

        def write(batch_records: Iterable[TrialRecord]) -> None:
            nonlocal done, failed, cpu, ran
            for rec in batch_records:
                out.write(rec.to_json() + "\n")
                records.append(json.loads(rec.to_json()))
                done += 1
                ran += 1
                failed += rec.error is not None
                cpu += rec.cpu_s
            out.flush()
            if progress is not None:
                progress(done, total, failed)

        if todo and workers == 0 and scheduler is None:
            for batch in _batches(todo, size):
                write(run_trials(payload, batch))
        elif todo:
            _run_on_dask(payload, list(_batches(todo, size)), workers, scheduler, write)
    return CampaignRun(loaded, directory, records, ran, len(held), failed, time.perf_counter() - wall0, cpu, workers)


# The LocalCluster's housekeeping, slowed to what a campaign needs.  At Dask's defaults the
# scheduler, each nanny and each worker's event loop together used 0.15 of a core per second
# of a campaign (measured with 2 workers on 2 cores: worker threads besides the task 2.8%,
# each nanny 3.2%, the scheduler 3.3% of a core), CPU that a 2-worker campaign on 2 cores takes
# from its trials; with these settings 0.03 (0.5%, 0.6%, 0.7%).  The statistical profiler
# (every 10 ms) and the system monitor only feed the dashboard, which is not started; the
# event-loop health tick (20 ms) only warns; memory limits are still checked every second.
# Work stealing off made no measurable difference and stays on.  A running scheduler given
# by --scheduler keeps its owner's settings.
#: What Dask's nannies write into the environment of the process that starts them.
_NANNY_ENVIRONMENT = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "MALLOC_TRIM_THRESHOLD_")

_QUIET_CLUSTER = {
    "distributed.worker.profile.enabled": False,
    "distributed.admin.tick.interval": "1s",
    "distributed.admin.system-monitor.interval": "5s",
    "distributed.worker.memory.monitor-interval": "1s",
}


def local_cluster(workers: int) -> Any:
    """A LocalCluster for campaigns: ``workers`` processes of one thread, no dashboard, quiet
    housekeeping (``_QUIET_CLUSTER``; the nannies hand the configuration to their workers)."""
    import dask
    from dask.distributed import LocalCluster

    # The nannies set OMP_NUM_THREADS and the like to 1 in this process's environment for the
    # workers they spawn; put back what the user had, so that processes this one starts later
    # inherit the user's settings, not Dask's.
    held = {name: os.environ.get(name) for name in _NANNY_ENVIRONMENT}
    try:
        with dask.config.set(_QUIET_CLUSTER):
            return LocalCluster(
                n_workers=workers,
                threads_per_worker=1,
                processes=True,
                dashboard_address=None,
                silence_logs=logging.ERROR,
            )
    finally:
        for name, value in held.items():
            if value is None:
                os.environ.pop(name, None)
            else:
                os.environ[name] = value


def _run_on_dask(
    payload: Payload,
    batches: list[list[Trial]],
    workers: int,
    scheduler: str | None,
    write: Callable[[Iterable[TrialRecord]], None],
) -> None:
    try:
        from dask.distributed import Client, as_completed
    except ImportError:
        raise CmrKbError(DASK_HINT) from None
    cluster = None
    try:
        if scheduler is not None:
            try:
                client = Client(scheduler, timeout="10s")
            except (OSError, TimeoutError) as exc:
                raise CmrKbError(f"--scheduler: cannot reach {scheduler} ({exc})") from None
        else:
            if workers < 1:
                raise CmrKbError("--workers: a LocalCluster needs at least 1 worker (0 runs in this process)")
            cluster = local_cluster(workers)
            client = Client(cluster)
        try:
            shared = client.scatter(payload, broadcast=True)
            futures = [client.submit(run_trials, shared, batch, pure=False) for batch in batches]
            for future in as_completed(futures):
                write(future.result())
        finally:
            client.close()
    finally:
        if cluster is not None:
            cluster.close()
