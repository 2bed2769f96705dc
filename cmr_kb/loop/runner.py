"""Running a scenario: every method on the same plant, disturbances, noise and packets.

The disturbances, the sensor noise and the packet noise are generated once,
from independent streams of one ``numpy.random.SeedSequence`` (the scenario's
seed), and shared by every method, so the differences between methods come
from the methods alone.  An uncontrolled run (G = 0) is the reference of the
time plots.
"""

from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass, field
from typing import Any, Callable, Sequence

import numpy as np

from cmr_kb.control import DesignReport, design_controller
from cmr_kb.errors import CmrKbError
from cmr_kb.loop.faults import FaultPlan, PlantChange, plant_timeline
from cmr_kb.loop.guard import ActuatorCheck, DivergenceWatch, KnowledgeWatch, SensorGuard
from cmr_kb.loop.methods import METHODS, GainChange, LoopController, MethodContext
from cmr_kb.loop.probe import ProbePlan, probe_band, probe_waveform
from cmr_kb.loop.scenario import LoadedScenario, Scenario
from cmr_kb.loop.sensor_loss import gain_for_outputs
from cmr_kb.loop.signals import SignalPacket
from cmr_kb.loop.simulation import (
    EnergyAccount,
    PlantForm,
    build_plant_form,
    carry_over,
    discrete_loop,
    loop_poles,
    modal_energy,
)
from cmr_kb.modal import ModalPacket
from cmr_kb.rules import EventLog

__all__ = [
    "GainEpoch",
    "MethodRun",
    "LoopRun",
    "SharedInputs",
    "run_scenario",
    "design_options",
    "UNCONTROLLED",
    "DIVERGENCE_GROWTH",
    "DIVERGENCE_LIMIT",
    "input_unit",
]

#: Name of the reference run without control.
UNCONTROLLED = "uncontrolled"

#: A controlled run has diverged once its state's largest modal coordinate exceeds this many times the
#: largest the uncontrolled run reaches under the same disturbances, while the gain in the loop is
#: unstable on the plant form it acts on (the sampled, delayed loop has a pole on or outside |z| = 1).
#: Only an unstable gain counts, so a stable loop's transient never does; at 100x the uncontrolled
#: amplitude (10^4 x its energy) the controller has lost the structure, and the time an unstable loop
#: crosses the bound is set by its growth rate, not by round-off.
DIVERGENCE_GROWTH = 100.0

#: Any run whose state exceeds this (or is not finite) has diverged, whatever its gain: the check that
#: holds where the growth bound has no reference (no disturbance at all) or the loop's faults make a
#: nominally stable gain unstable.
DIVERGENCE_LIMIT = 1e12

Progress = Callable[[int, int], None]


@dataclass(frozen=True)
class GainEpoch:
    """A controller in the loop from ``t`` [s] on (decided at ``decided``).

    ``design`` is the design the gain came from (its ``settings`` hold the authority: r and the
    target damping); None for the uncontrolled run.  ``rolloff_pole`` is the pole a of the
    controller's roll-off filter (:mod:`cmr_kb.control.rolloff`; 0: G acts on the outputs).
    """

    t: float
    decided: float
    model: str
    parameters: dict[str, Any]
    G: np.ndarray | None
    design: DesignReport | None = None
    rolloff_pole: float = 0.0


@dataclass
class MethodRun:
    """One method's run: sampled tip velocity and inputs, the controllers, the events."""

    name: str
    t: np.ndarray
    velocity: np.ndarray
    inputs: np.ndarray
    epochs: list[GainEpoch]
    energy: list[EnergyAccount]
    log: EventLog
    cpu_s: float = 0.0
    #: From each time [s] on, the outputs the loop's sensor guard kept in the loop (1) or took out (0).
    sensor_mask: list[tuple[float, np.ndarray]] = field(default_factory=list)
    #: When the run diverged [s] (the time of its last recorded sample, after which the simulation
    #: stopped: ``velocity`` and ``inputs`` are NaN from the next sample on); None when it did not.
    diverged_at: float | None = None
    #: The largest |modal coordinate| of the state over the run (up to divergence).
    peak_state: float = 0.0
    #: From each time [s] on, the gain the loop applied (m, p) and its roll-off pole: the epoch's
    #: gain, that gain degraded for the outputs in the loop (:mod:`cmr_kb.loop.sensor_loss`), or 0.
    applied: list[tuple[float, np.ndarray, float]] = field(default_factory=list)
    #: Kinetic plus potential energy [J] of the plant's kept modes at the end of the record (the
    #: last configuration's counterpart of ``energy[i].before`` at a switch); None when it diverged.
    final_energy_j: float | None = None
    #: The plant's energy [J] at each sample, kinetic and potential (Eq. 17, kept modes), when y is
    #: read: after a switch and the knocks of that sample; NaN after divergence.
    plant_energy: np.ndarray = field(default_factory=lambda: np.zeros(0))

    def applied_at(self, t: float) -> tuple[np.ndarray, float] | None:
        """The gain the loop applied at time ``t`` [s] and its roll-off pole (None for the uncontrolled run)."""
        current = None
        for start, G, a in self.applied:
            if start <= t + 1e-12:
                current = (G, a)
        return current

    def epoch_at(self, t: float) -> GainEpoch:
        """The controller in the loop at time ``t``."""
        current = self.epochs[0]
        for e in self.epochs:
            if e.t <= t:
                current = e
        return current

    @property
    def h(self) -> tuple[np.ndarray, np.ndarray]:
        """Times [s] and values of the monitoring criterion h per packet."""
        rows = [(e["t"], e["h"]) for e in self.log.events if e["type"] == "packet"]
        if not rows:
            return np.zeros(0), np.zeros(0)
        t, h = zip(*rows)
        return np.array(t, float), np.array([float(v) for v in h])


@dataclass
class SharedInputs:
    """What every method sees: random force, sensor noise and packets (generated once).

    With the ``signals`` source the packets come from each run's own sensor data at
    ``signal_steps``; ``measurement_noise`` holds the standard normal draws of the
    measurement channels' noise, the same for every method.
    """

    force: np.ndarray  # (d, k) [N]
    sensor_noise: np.ndarray  # (p, k)
    packets: list[tuple[int, ModalPacket]] = field(default_factory=list)  # (step, packet)
    signal_steps: list[int] = field(default_factory=list)
    measurement_noise: np.ndarray | None = None  # (sensors of the knowledge file, k)


@dataclass
class LoopRun:
    """A scenario run: its plant forms, the initial and ideal designs, and each method's run."""

    loaded: LoadedScenario
    forms: list[PlantForm]
    initial: DesignReport
    ideal: list[DesignReport]
    runs: dict[str, MethodRun]
    inputs: SharedInputs
    dt: float
    cpu_s: float = 0.0
    #: The plant the loop ran on, in time: the configurations and the faults that change the plant
    #: (the same as ``forms`` without such faults).
    timeline: list[PlantChange] = field(default_factory=list)
    plant_forms: list[PlantForm] = field(default_factory=list)
    faults: FaultPlan | None = None

    @property
    def scenario(self) -> Scenario:
        return self.loaded.scenario

    @property
    def methods(self) -> list[str]:
        return [m for m in self.runs if m != UNCONTROLLED]


def input_unit(sensing: str) -> str:
    """The unit of the control input u: a force [N] at each actuator of a disp-vel loop, a moment
    [N m] of each piezo pair of a moment-rate loop."""
    return "N m" if sensing == "moment-rate" else "N"


def design_options(scenario: Scenario) -> dict[str, Any]:
    """Keyword arguments of :func:`cmr_kb.control.design_controller` for every design of the run."""
    c = scenario.controller
    out = {
        "sensing": c.sensing,
        "pairs": c.pairs,
        "q": c.q,
        "r": c.r,
        "damping_ratio": scenario.damping_ratio,
        "target_damping": c.damping_target,
    }
    if c.design == "sampled":
        out["rate_hz"], out["delay"] = c.rate_hz, c.delay
        out["rolloff"] = None if c.rolloff == "none" else c.rolloff
    if c.n_modes is not None:
        out["n_modes"] = c.n_modes
    return out


def _shared_inputs(
    loaded: LoadedScenario,
    forms: list[PlantForm],
    times: list[float],
    steps: int,
    dt: float,
    seed: int,
    plan: FaultPlan,
) -> SharedInputs:
    s = loaded.scenario
    force_ss, noise_ss, packet_ss = np.random.SeedSequence(seed).spawn(3)
    force_rng, noise_rng, packet_rng = (np.random.default_rng(x) for x in (force_ss, noise_ss, packet_ss))
    t = np.arange(steps) * dt
    force = np.zeros((len(s.disturbance.random_force), steps))
    for i, rf in enumerate(s.disturbance.random_force):
        on = (t >= rf.t_start) & (t < (rf.t_end if rf.t_end is not None else np.inf))
        force[i] = np.where(on, rf.std * force_rng.standard_normal(steps), 0.0)
    p = forms[0].ss.C.shape[0]
    noise = s.sensor_noise.std * noise_rng.standard_normal((p, steps)) if s.sensor_noise.std else np.zeros((p, steps))
    period_steps = max(1, round(s.packets.period_s / dt))
    nm = packet_modes(loaded)
    if s.packets.source == "signals":
        window = round(s.packets.window_s / dt)
        sensors = forms[0].plant.spec.sensors_x
        draws = packet_rng.standard_normal((len(sensors), steps))
        return SharedInputs(force, noise, [], list(range(window, steps, period_steps)), draws)
    packets = []
    for k in range(period_steps, steps, period_steps):
        form = forms[_form_index(times, k * dt)]
        spec = form.plant.spec
        exact = ModalPacket.of_plant(spec, nm, source=f"{form.frame} plant at t = {k * dt:.3f} s")
        packets.append((k, exact.with_noise(s.packets.noise, packet_rng) if s.packets.noise else exact))
    return SharedInputs(force, noise, plan.corrupt_packets(packets, dt))


class _SignalRecorder:
    """The measurement channels of one run (velocity at the knowledge file's sensors, the
    measured force) and the packets made from their last window (cmr_kb.loop.signals)."""

    def __init__(
        self, s: Scenario, forms: list[PlantForm], inputs: SharedInputs, dt: float, n_modes: int, min_coherence: float
    ):
        from cmr_kb.loop.signals import measurement_rows

        self.s = s
        self.dt = dt
        self.inputs = inputs
        self.sensors = forms[0].plant.spec.sensors_x
        self.rows = measurement_rows(forms[0], self.sensors)
        self.responses = np.zeros((len(self.sensors), inputs.force.shape[1]))
        self.commands = np.zeros((forms[0].Bd.shape[1], inputs.force.shape[1]))
        self.window = round(s.packets.window_s / dt)
        self.steps = set(inputs.signal_steps)
        self.n_modes = n_modes
        self.min_coherence = min_coherence

    def form_changed(self, form: PlantForm) -> None:
        from cmr_kb.loop.signals import measurement_rows

        self.rows = measurement_rows(form, self.sensors)

    def record(self, k: int, z: np.ndarray, command: np.ndarray) -> None:
        self.responses[:, k] = self.rows @ z
        self.commands[:, k] = command

    def packet(self, k: int) -> "SignalPacket":
        from cmr_kb.loop.signals import signal_packet

        assert self.inputs.measurement_noise is not None  # made with the signals source
        lo, hi = k + 1 - self.window, k + 1
        return signal_packet(
            1.0 / self.dt,
            self.inputs.force[0, lo:hi],
            self.responses[:, lo:hi],
            self.sensors,
            self.s.disturbance.random_force[0].x,
            self.n_modes,
            self.s.packets.noise,
            self.inputs.measurement_noise[:, lo:hi],
            source=f"window {lo * self.dt:.2f}-{k * self.dt:.2f} s",
            min_coherence=self.min_coherence,
            commands=self.commands[:, lo:hi],
            method=self.s.packets.method,
        )


def model_space_band(loaded: LoadedScenario, fs: float) -> tuple[float, float]:
    """The band [Hz] of the first NM modes over every model of the knowledge base
    (:func:`cmr_kb.loop.probe.probe_band`): what the controller knows before it knows the form."""
    from cmr_kb.structures import solve_modes, spec_for_frame

    nm = packet_modes(loaded)
    first, last = [], []
    for frame in loaded.kb.candidates():
        sol = solve_modes(spec_for_frame(loaded.kb, frame), nm + 3)
        elastic = sol.omega[sol.omega > 1e-6 * max(float(sol.omega.max()), 1.0)] / (2 * np.pi)
        first.append(float(elastic[0]))
        last.append(float(elastic[min(nm, len(elastic)) - 1]))
    return probe_band(first, last, fs)


def packet_modes(loaded: LoadedScenario) -> int:
    """Modes per packet: the scenario's ``[packets] modes``, else the knowledge file's NM."""
    return loaded.scenario.packets.modes or loaded.kb.header.modes


def _mass_normalized(s: Scenario, form: PlantForm) -> bool:
    """Whether the packets' shapes have unit modal mass: the true plant's modes do; shapes from
    FRFs do where the measured force acts at a sensor (a driving point)."""
    if s.packets.source != "signals":
        return True
    x = s.disturbance.random_force[0].x
    return any(abs(x - xs) <= 1e-9 * max(1.0, abs(x)) for xs in form.plant.spec.sensors_x)


def _form_index(times: list[float], t: float) -> int:
    return max(i for i, start in enumerate(times) if start <= t + 1e-12)


def _simulate(
    name: str,
    loaded: LoadedScenario,
    forms: list[PlantForm],
    times: list[float],
    inputs: SharedInputs,
    dt: float,
    controller: LoopController | None,
    initial: GainEpoch,
    log: EventLog,
    progress: Callable[[int], None] | None,
    plan: FaultPlan,
    reference_state: float | None = None,
    form_names: Sequence[str] | None = None,
) -> MethodRun:
    """Step the sampled loop of one method over the whole record.

    ``reference_state`` is the uncontrolled run's largest |modal coordinate|; the run stops as
    diverged when its state exceeds :data:`DIVERGENCE_GROWTH` times it with an unstable gain in
    the loop, or :data:`DIVERGENCE_LIMIT` whatever the gain.
    """
    s = loaded.scenario
    steps = inputs.force.shape[1]
    switch_steps = {round(t / dt): i for i, t in enumerate(times) if i > 0}
    impulses: dict[int, list[Any]] = {}
    for imp in s.disturbance.impulse:
        impulses.setdefault(round(imp.t / dt), []).append(imp)
    packets = dict(inputs.packets)
    signals = (
        _SignalRecorder(s, forms, inputs, dt, packet_modes(loaded), loaded.kb.monitoring.min_coherence)
        if inputs.signal_steps and controller is not None
        else None
    )
    latency = math.ceil(s.controller.latency_s / dt - 1e-9)
    form = forms[0]
    z = np.zeros(form.Ad.shape[0])
    m = form.Bd.shape[1]
    G = np.zeros((m, form.ss.C.shape[0])) if initial.G is None else initial.G
    a = initial.rolloff_pole
    pending: list[tuple[int, GainChange, float]] = []
    epochs = [initial]
    energy: list[EnergyAccount] = []
    velocity = np.empty(steps)
    plant_energy = np.empty(steps)
    u_log = np.empty((m, steps))
    f_prev = np.zeros(form.ss.C.shape[0])  # the filtered outputs of the last sample (Eq. 1 of control.rolloff)
    delay = s.controller.delay
    # Faults corrupt the data; the guard and the watch judge it without being told (cmr_kb.loop.guard).
    faults = plan.injector(log)
    p = form.ss.C.shape[0]
    pairs = [(i, i + 1) for i in range(0, p, 2)] if s.controller.sensing == "disp-vel" else []
    guard = SensorGuard(p, s.controller.rate_hz, log, pairs=pairs)
    divergence = DivergenceWatch(pairs, dt, log) if controller is not None else None
    if divergence is not None:
        divergence.arm(_first_elastic_omega(initial))
    watch = KnowledgeWatch(plan.watched_knowledge, log) if controller is not None else None
    forces = (
        ActuatorCheck(m, s.controller.rate_hz, log, input_unit(s.controller.sensing))
        if s.controller.force_sensor
        else None
    )
    # The loop's verification of each gain on the actual plant it enters (a simulation's truth, which
    # the controller never sees: the monitor's design step does not check it), per (form, G).
    verified: dict[tuple[int, bytes, float], float] = {}

    def actual_abscissa(form: PlantForm, G: np.ndarray, a: float) -> float:
        # The loop as it runs, sampled and delayed: the largest real part of s = ln(z) / dt.
        key = (id(form), G.tobytes(), a)
        if key not in verified:
            verified[key] = float(np.max(loop_poles(form, G, delay, a).real))
        return verified[key]

    # Whether the sampled loop (with its delay) of a gain on a form has a pole on or outside |z| = 1,
    # per (form, G): what makes growth over the uncontrolled run a divergence and not a transient.
    sampled_unstable: dict[tuple[int, bytes, float], bool] = {}

    def unstable_in_loop(form: PlantForm, G: np.ndarray, a: float) -> bool:
        key = (id(form), G.tobytes(), a)
        if key not in sampled_unstable:
            sampled_unstable[key] = bool(np.max(np.abs(np.linalg.eigvals(discrete_loop(form, G, delay, a)))) >= 1.0)
        return sampled_unstable[key]

    # The gain applied: the epoch's G (``G``), or that gain degraded while outputs are out of the loop.
    G_applied = G
    mask_in_use = np.ones(p)
    applied: list[tuple[float, np.ndarray, float]] = [(0.0, G_applied, a)]
    recheck = False

    # A probe on the monitor's request (cmr_kb.loop.probe): one per request, while it stands.
    probe_settings = s.probe if controller is not None else None
    band = model_space_band(loaded, 1.0 / dt) if probe_settings is not None else (0.0, 0.0)
    probe: ProbePlan | None = None
    probed = False
    rate_outputs = [i for i, _ in enumerate(range(p)) if s.controller.sensing != "disp-vel" or i % 2 == 1]
    window = round(s.packets.window_s / dt)

    growth_bound = DIVERGENCE_GROWTH * reference_state if reference_state else math.inf
    peak_state = 0.0
    diverged_at: float | None = None

    cpu0 = time.process_time()
    for k in range(steps):
        t = k * dt
        faults.step(k, t)
        if k in switch_steps:
            new = forms[switch_steps[k]]
            z, account = carry_over(form, z, new, t)
            if form_names is not None:
                # A configuration may be named apart from its frame (a plant outside R).
                account = dataclasses.replace(
                    account, from_form=form_names[switch_steps[k] - 1], to_form=form_names[switch_steps[k]]
                )
            energy.append(account)
            form = new
            if signals is not None:
                signals.form_changed(form)
            log.write("switch", **account.to_dict(), overrides=new.overrides)
        for imp in impulses.get(k, ()):
            z[form.n_modes :] += imp.amplitude * form.ss.modal_vector("displacement", imp.x)
            log.write("impulse", t=t, x=imp.x, amplitude=imp.amplitude)
        while pending and pending[0][0] <= k:
            _, change, decided = pending.pop(0)
            G, a = change.G, change.rolloff_pole
            recheck = True
            epochs.append(GainEpoch(t, decided, change.model, change.parameters, change.G, change.design, a))
            if divergence is not None:
                divergence.arm(_first_elastic_omega(epochs[-1]))
            abscissa = actual_abscissa(form, G, a)
            log.write(
                "gain_active",
                t=t,
                model=change.model,
                decided=decided,
                G=change.G,
                rolloff_rad_s=-math.log(a) / dt if a > 0 else None,
                actual_stable=abscissa < 0,
                actual_abscissa=abscissa,
            )
        y = guard.screen(t, faults.sense(t, form.ss.C @ z + inputs.sensor_noise[:, k]))
        if divergence is not None and divergence.runaway(t, y) is not None:
            # Feedback off at once: the uncontrolled structure is stable or drifts, never diverges.
            G, a = np.zeros_like(G), 0.0
            epochs.append(GainEpoch(t, t, epochs[-1].model, dict(epochs[-1].parameters), G, None, 0.0))
            recheck = True
            assert controller is not None
            controller.feedback_off(t)
        if recheck or not np.array_equal(guard.mask, mask_in_use):
            mask_in_use = guard.mask.copy()
            G_applied = _gain_for_mask(G, mask_in_use, epochs[-1], s, dt, a, pairs, t, log)
            recheck = False
            if not np.array_equal(G_applied, applied[-1][1]) or a != applied[-1][2]:
                applied.append((t, G_applied, a))
        f = a * f_prev + (1.0 - a) * y
        commanded = -G_applied @ (f_prev if delay else f)
        if probe is not None and probe.active(k) and probe_settings is not None:
            reading = float(np.nanmax(np.abs(y[rate_outputs]))) if rate_outputs else 0.0
            if reading > probe_settings.vibration_budget:
                log.write(
                    "probe_stopped",
                    t=t,
                    velocity=reading,
                    budget=probe_settings.vibration_budget,
                    reason="a controller sensor's velocity passed the vibration budget",
                )
                probe = None
            else:
                commanded = commanded + probe.value(k)
        u = faults.actuate(t, commanded)
        if forces is not None:
            forces.check(t, commanded, u)
        f_prev = f
        velocity[k] = form.velocity_row @ z
        plant_energy[k] = sum(modal_energy(form, z))
        u_log[:, k] = u
        if signals is not None:
            signals.record(k, z, commanded)
            if k in signals.steps:
                made = signals.packet(k)
                if made.packet is not None:
                    packets[k] = made.packet
                else:
                    log.write("no_packet", t=t, reason=made.reason)
                    # A window without modes is a bad packet to the monitor (its rules count them).
                    packets[k] = ModalPacket(np.zeros(0), source=made.reason)
        z = form.Ad @ z + form.Bd @ u
        if inputs.force.shape[0]:
            z += form.Wd @ inputs.force[:, k]
        if controller is not None and k in packets:
            if watch is not None:
                watch.check(t)
            decided_change = controller.on_packet(packets[k], t)
            if decided_change is not None:
                pending.append((k + latency, decided_change, t))
            if probe_settings is not None:
                requested = bool(getattr(controller, "probe_requested", False))
                if not requested:
                    probed = False
                elif not probed and (probe is None or not probe.active(k)):
                    probed = True
                    headroom = probe_settings.actuator_limit - float(
                        np.nanmax(np.abs(u_log[:, max(0, k + 1 - window) : k + 1]))
                    )
                    amplitude = min(probe_settings.amplitude, headroom)
                    if amplitude <= 0:
                        probe = None
                        log.write(
                            "probe_refused", t=t, reason="no headroom below the actuator limit", headroom=headroom
                        )
                    else:
                        shape = probe_waveform(probe_settings.signal, 1.0 / dt, probe_settings.duration_s, band, k)
                        probe = ProbePlan(k + 1, shape, amplitude, band, probe_settings.signal)
                        log.write(
                            "probe",
                            t=t,
                            signal=probe_settings.signal,
                            band_hz=list(band),
                            amplitude=amplitude,
                            duration_s=probe_settings.duration_s,
                            headroom=headroom,
                        )
            if progress is not None:
                progress(k)
        size = float(np.abs(z).max()) if np.all(np.isfinite(z)) else math.inf
        if size > DIVERGENCE_LIMIT or (
            size > growth_bound and controller is not None and unstable_in_loop(form, G_applied, a)
        ):
            # An unstable loop: stop integrating, the rest of the record is not physical.
            diverged_at = t
            log.write(
                "diverged",
                t=t,
                state=size,
                uncontrolled_peak=reference_state,
                reason=(
                    f"the state passed {DIVERGENCE_LIMIT:g}"
                    if size > DIVERGENCE_LIMIT
                    else f"the state grew past {DIVERGENCE_GROWTH:g} x the uncontrolled run's peak "
                    "with a gain unstable on the plant"
                ),
            )
            velocity[k + 1 :] = np.nan
            plant_energy[k + 1 :] = np.nan
            u_log[:, k + 1 :] = np.nan
            break
        peak_state = max(peak_state, size)
    faults.finish(t)
    if forces is not None:
        forces.finish(t)
    final_energy = None if diverged_at is not None else float(sum(modal_energy(form, z)))
    return MethodRun(
        name,
        np.arange(steps) * dt,
        velocity,
        u_log,
        epochs,
        energy,
        log,
        time.process_time() - cpu0,
        guard.history,
        diverged_at,
        peak_state,
        applied,
        final_energy,
        plant_energy,
    )


def _gain_for_mask(
    G: np.ndarray,
    mask: np.ndarray,
    epoch: GainEpoch,
    s: Scenario,
    dt: float,
    a: float,
    pairs: list[tuple[int, int]],
    t: float,
    log: EventLog,
) -> np.ndarray:
    """The gain to apply with the outputs ``mask`` keeps, logged where it differs from G on those outputs.

    All outputs in: G itself.  Otherwise the degraded gain of :func:`cmr_kb.loop.sensor_loss.gain_for_outputs`,
    checked on the epoch's own design model; a gain without a design (feedback off) is only masked.
    """
    if bool(np.all(mask > 0)):
        return G
    if epoch.design is None or not np.any(G):
        return G * mask[None, :]
    choice = gain_for_outputs(G, mask, epoch.design.design, dt, s.controller.delay, a, pairs)
    log.write(
        "sensor_loss_gain",
        t=t,
        model=epoch.model,
        outputs_in=[int(i) for i in np.flatnonzero(mask)],
        step=choice.step,
        halvings=choice.halvings,
        action=choice.action,
        G=choice.G,
    )
    return choice.G


def _first_elastic_omega(epoch: GainEpoch) -> float | None:
    """The first elastic frequency [rad/s] of the model an epoch's gain was designed for (None: no design)."""
    if epoch.design is None or epoch.G is None or not np.any(epoch.G):
        return None
    omega = epoch.design.design.omega
    return float(omega[omega > 0][0])


def run_scenario(
    loaded: LoadedScenario,
    methods: Sequence[str] | None = None,
    seed: int | None = None,
    progress: Progress | None = None,
    log_for: Callable[[str], EventLog] | None = None,
) -> LoopRun:
    """Run every method of the scenario (or ``methods``) on the same plant and inputs.

    Parameters
    ----------
    loaded : LoadedScenario
        The validated scenario.
    methods : sequence of str, optional
        Override the scenario's methods (names of :data:`cmr_kb.loop.methods.METHODS`).
    seed : int, optional
        Override the scenario's seed.
    progress : callable, optional
        ``progress(done, total)`` in packets handled over all methods.
    log_for : callable, optional
        ``method -> EventLog`` (e.g. a live log for the TUI); in memory by default.
    """
    cpu0 = time.process_time()
    s = loaded.scenario
    kb = loaded.kb
    names = list(methods if methods is not None else s.methods)
    for name in names:
        if name not in METHODS:
            raise CmrKbError(f"unknown method '{name}' (choose from {', '.join(METHODS)})")
    dt = 1.0 / s.controller.rate_hz
    steps = int(round(s.duration / dt))
    c = s.controller
    modes_below = s.plant.modes_below_hz or 0.45 * c.rate_hz
    dist_x = [rf.x for rf in s.disturbance.random_force]
    built: dict[str, PlantForm] = {}

    def form_of(frame: str, overrides: dict[str, Any]) -> PlantForm:
        # A plant form is built once per (frame, overrides): the faults' timeline reuses the configurations'.
        key = repr((frame, sorted(overrides.items())))
        if key not in built:
            built[key] = build_plant_form(
                kb,
                frame,
                overrides,
                sensing=c.sensing,
                pairs=c.pairs,
                damping_ratio=s.damping_ratio,
                dt=dt,
                modes_below_hz=modes_below,
                elements=s.plant.elements,
                disturbance_x=dist_x,
                response_x=s.response_x,
            )
        return built[key]

    forms = [form_of(cfg.frame, cfg.overrides) for cfg in s.configuration]
    plan = FaultPlan.from_scenario(s, kb.path)
    timeline = plant_timeline(s, forms[0].plant.spec.length, forms[0].plant.spec.elements)
    try:
        plant_forms = [form_of(ch.frame, ch.overrides) for ch in timeline]
        times = [ch.t for ch in timeline]
        options = design_options(s)
        initial = design_controller(kb, c.initial_model, parameters=c.initial_parameters, simulate=False, **options)
        ideal = [
            design_controller(kb, cfg.frame, parameters=cfg.overrides, simulate=False, **options)
            for cfg in s.configuration
        ]
        inputs = _shared_inputs(loaded, plant_forms, times, steps, dt, s.seed if seed is None else seed, plan)
        packet_steps = [k for k, _ in inputs.packets] or list(inputs.signal_steps)
        total = len(packet_steps) * len(names)
        runs: dict[str, MethodRun] = {}
        first = GainEpoch(
            0.0, 0.0, c.initial_model, dict(c.initial_parameters), initial.G, initial, initial.rolloff_pole
        )
        form_names = [ch.name or ch.frame for ch in timeline]
        runs[UNCONTROLLED] = _simulate(
            UNCONTROLLED,
            loaded,
            plant_forms,
            times,
            inputs,
            dt,
            None,
            GainEpoch(0.0, 0.0, "none", {}, None),
            EventLog(),
            None,
            plan,
            form_names=form_names,
        )
        reference = runs[UNCONTROLLED].peak_state
        per_packet = {k: i for i, k in enumerate(packet_steps)}
        for j, name in enumerate(names):
            log = log_for(name) if log_for is not None else EventLog()
            ctx = MethodContext(
                kb,
                c.initial_model,
                dict(c.initial_parameters),
                initial,
                options,
                log,
                mass_normalized=_mass_normalized(s, plant_forms[0]),
            )
            controller = METHODS[name](ctx)
            tick = None
            if progress is not None:

                def tick(k: int, j: int = j) -> None:
                    progress(j * len(packet_steps) + per_packet[k] + 1, total)

            runs[name] = _simulate(
                name, loaded, plant_forms, times, inputs, dt, controller, first, log, tick, plan, reference, form_names
            )
            if progress is not None:
                progress((j + 1) * len(packet_steps), total)
        return LoopRun(
            loaded, forms, initial, ideal, runs, inputs, dt, time.process_time() - cpu0, timeline, plant_forms, plan
        )
    finally:
        plan.close()
