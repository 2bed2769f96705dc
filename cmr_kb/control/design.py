"""Controller design for a model of the knowledge base, judged on the actual plant.

The design model is the identified model reformulated in modal state form with
NM elastic modes (and any rigid-body modes); the gain is the optimal output
feedback of Moerder and Calise.  The same gain is then closed around the
"actual" plant: the same family meshed finer (4x elements by default) with
all of its modes, where spillover into the residual modes and model error show.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property
from typing import Any, Mapping

import numpy as np

from cmr_kb.control.analysis import LoopModes, loop_modes, matched_poles, modal_loop_modes
from cmr_kb.control.margins import LoopMargins, evaluation_model, loop_margins, sampled_loop, sampled_loop_modes
from cmr_kb.control.output_feedback import OutputFeedbackResult, output_feedback
from cmr_kb.control.response import ImpulseResponse, impulse_response, sampled_response, settling_time
from cmr_kb.control.rolloff import ROLLOFF_FACTOR, rolloff_pole
from cmr_kb.control.sampled import sampled_output_feedback
from cmr_kb.control.statespace import ModalStateSpace, instrumentation, modal_state_space
from cmr_kb.control.tuning import (
    TARGET_DAMPING,
    ControlWeightChoice,
    SampledWeightChoice,
    choose_control_weight,
    choose_sampled_control_weight,
)
from cmr_kb.control.weights import state_weight
from cmr_kb.deprecation import renamed_keyword
from cmr_kb.errors import DesignError
from cmr_kb.kb.frames import KnowledgeBase
from cmr_kb.kb.schema import SLOT_NAMES
from cmr_kb.structures.modal import solve_modes
from cmr_kb.structures.spec import BeamSpec, spec_for_frame
from cmr_kb.threads import single_blas_thread, with_single_blas_thread

__all__ = [
    "DesignReport",
    "design_controller",
    "design_model",
    "SETTLING_LEVEL",
    "IMPULSE_BAND",
    "BARELY_DAMPED",
    "MAX_WINDOW_S",
    "R_RANGE",
    "DEFAULT_RATE_HZ",
    "rate_from_text",
]

#: Settling means |tip velocity| stays below this fraction of its peak.
SETTLING_LEVEL = 0.05

#: The impulse disturbance excites plant modes up to this multiple of the highest design frequency.
IMPULSE_BAND = 2.0

#: A closed-loop mode whose damping ratio is within this fraction of its open-loop one is "barely damped".
BARELY_DAMPED = 0.10

#: Longest simulated window [s]; a settling time beyond it is reported as a bound.
MAX_WINDOW_S = 3000.0

#: Accepted explicit r: beyond it the design is numerically meaningless (see design_controller).
R_RANGE = (1e-10, 1e10)

#: Most samples of one simulated response (bounds the time step's cost on long windows).
_MAX_SAMPLES = 2_000_000


@dataclass
class DesignReport:
    """A designed gain and how it performs on the design model and on the plant.

    Attributes
    ----------
    model : str
        The frame designed for.
    feedback : OutputFeedbackResult
        Gain, J, iterations.
    design : ModalStateSpace
        The design model.
    plant_spec : BeamSpec
        The actual plant's beam (finer mesh).
    plant : ModalStateSpace
        The actual plant (``plant_spec`` with all its modes), built on first use.
    open_loop, design_loop, plant_loop : LoopModes
        Eigenvalues of the uncontrolled design model and of both closed loops
        (``plant_loop`` computed on first use).
    plant_open_loop : LoopModes
        Eigenvalues of the uncontrolled actual plant (the "uncontrolled" column), on first use.

    The actual plant is a simulation's truth, unknown to a real controller: the gain
    does not depend on it, so it is solved only when asked for (its 320-state closed
    loop was 80 % of a design's CPU time), with one BLAS thread as the design.
    response : ImpulseResponse or None
        Plant response to a unit impulse force at ``response_x`` (band-limited
        to IMPULSE_BAND times the highest design frequency): rows are the
        velocity there [m/s] and each control input.
    response_x : float
        Where the disturbance acts and the velocity is measured [m].
    settling_time_s : float or None
        When |velocity| stays below SETTLING_LEVEL of its peak; None when it
        does not within the simulated window (then ``settling_bound_s``).
    settling_bound_s : float or None
        The simulated window [s] when the response had not settled by its end:
        the settling time is then only known to exceed it.
    r_choice : ControlWeightChoice, SampledWeightChoice or None
        How the default r was chosen (None when r was given).
    rate_hz : float or None
        The controller's sample rate [Hz] of a sampled-data design; None for the continuous design.
    delay : bool
        A sampled design's one-sample computation delay (u[k] = -G y[k-1]).
    margins : LoopMargins or None
        A sampled design's gain on its evaluation model (all modes of the design mesh,
        sampled and delayed): stability, gain and delay margins, first-mode damping.
    rolloff_rad_s : float or None
        Corner of a sampled design's roll-off filter on every output [rad/s]
        (:mod:`cmr_kb.control.rolloff`); None: the gain acts on the outputs themselves.
    """

    model: str
    feedback: OutputFeedbackResult
    design: ModalStateSpace
    plant_spec: BeamSpec
    open_loop: LoopModes
    design_loop: LoopModes
    response: ImpulseResponse | None = None
    response_x: float = 0.0
    settling_time_s: float | None = None
    settings: dict[str, Any] = field(default_factory=dict)
    settling_bound_s: float | None = None
    r_choice: ControlWeightChoice | SampledWeightChoice | None = None
    rate_hz: float | None = None
    delay: bool = False
    margins: LoopMargins | None = None
    rolloff_rad_s: float | None = None

    @property
    def dt(self) -> float | None:
        """The sample time [s] of a sampled design (None when continuous)."""
        return None if self.rate_hz is None else 1.0 / self.rate_hz

    @property
    def rolloff_pole(self) -> float:
        """The roll-off filter's discrete pole a (Eq. 1 of :mod:`cmr_kb.control.rolloff`; 0: none)."""
        return 0.0 if self.dt is None else rolloff_pole(self.rolloff_rad_s, self.dt)

    @property
    def delay_samples(self) -> float:
        return 1.0 if self.delay else 0.0

    @cached_property
    def plant(self) -> ModalStateSpace:
        """The actual plant: ``plant_spec`` with all its modes and the design's instruments."""
        with single_blas_thread():
            solution = solve_modes(self.plant_spec, 2 * (self.plant_spec.elements + 1))
            return modal_state_space(solution, list(self.design.actuators), list(self.design.sensors))

    @cached_property
    def plant_loop(self) -> LoopModes:
        """Eigenvalues of the gain's closed loop on the actual plant (sampled and delayed as designed,
        as continuous equivalents s = ln(z) / T)."""
        plant = self.plant
        with single_blas_thread():
            if self.dt is not None:
                return sampled_loop_modes(plant, self.G, self.dt, self.delay_samples, self.rolloff_pole)
            return loop_modes(plant.A - plant.B @ self.G @ plant.C)

    @cached_property
    def plant_open_loop(self) -> LoopModes:
        """Eigenvalues of the uncontrolled actual plant (in closed form from its modes)."""
        return modal_loop_modes(self.plant.omega, self.plant.zeta)

    @property
    def uncontrolled(self) -> LoopModes:
        """The uncontrolled structure the table shows: the actual plant's open loop."""
        return self.plant_open_loop

    def added_damping(self) -> list[dict[str, float]]:
        """Per design mode: open-loop and closed-loop damping on the actual plant (the closed-loop pole
        assigned to the mode, :func:`cmr_kb.control.analysis.matched_poles`) and
        the difference; ``barely`` when the closed loop is within BARELY_DAMPED of the open loop."""
        rows = []
        base = self.uncontrolled.poles
        closed = matched_poles(self.uncontrolled, self.plant_loop)
        for i in range(len(self.open_loop.poles)):
            pole = closed[i] if i < len(closed) else None
            if i >= len(base) or pole is None:
                break
            z_open, z_closed = base[i].damping, pole.damping
            rows.append(
                {
                    "order": i + 1,
                    "open_loop": z_open,
                    "closed_loop": z_closed,
                    "added": z_closed - z_open,
                    "barely": bool(abs(z_closed - z_open) <= BARELY_DAMPED * abs(z_open)),
                }
            )
        return rows

    def barely_damped_modes(self) -> list[int]:
        """Orders of the design modes whose closed-loop damping is within 10 % of open loop."""
        return [int(row["order"]) for row in self.added_damping() if row["barely"]]

    @property
    def G(self) -> np.ndarray:
        return self.feedback.G

    @property
    def peak_input(self) -> float | None:
        if self.response is None:
            return None
        return float(np.abs(self.response.outputs[1:]).max())

    @property
    def control_effort(self) -> float | None:
        """Integral of f'f dt over the simulated response [N^2 s or (N m)^2 s]."""
        if self.response is None:
            return None
        f = self.response.outputs[1:]
        return float(np.trapezoid(np.sum(f**2, axis=0), self.response.t))

    def closed_loop(self, on: str = "plant") -> dict[str, Any]:
        """Closed-loop arrays A - BGC, B, C of the plant or the design model, for export."""
        ss = self.plant if on == "plant" else self.design
        return {
            "A": (ss.A - ss.B @ self.G @ ss.C).tolist(),
            "B": ss.B.tolist(),
            "C": ss.C.tolist(),
            "inputs": [a.label() for a in ss.actuators],
            "outputs": [s.label() for s in ss.sensors],
        }

    def closed_loop_control(self, on: str = "plant") -> Any:
        """The closed loop as a python-control ``StateSpace`` (needs the ``control`` extra)."""
        ss = self.plant if on == "plant" else self.design
        try:
            import control
        except ImportError:
            raise DesignError("python-control is not installed: pip install 'cmr-kb[control]'") from None
        return control.ss(ss.A - ss.B @ self.G @ ss.C, ss.B, ss.C, np.zeros((ss.C.shape[0], ss.B.shape[1])))

    def to_dict(self) -> dict[str, Any]:
        """The ``design --json`` document."""
        n = self.design.n_states // 2
        return {
            "model": self.model,
            "G": self.G.tolist(),
            "J": self.feedback.J,
            "iterations": self.feedback.iterations,
            "converged": self.feedback.converged,
            "stalled": self.feedback.stalled,
            "gain_residual": self.feedback.residual,
            "newton_polish_steps": self.feedback.polish_steps,
            "gain_error_estimate": self.feedback.gain_error,
            "inputs": [a.label() for a in self.design.actuators],
            "outputs": [s.label() for s in self.design.sensors],
            "open_loop": self.open_loop.to_dict(),
            "design_model": self.design_loop.to_dict(),
            "actual_plant": {
                **self.plant_loop.to_dict(first=2 * n),
                "states": self.plant.n_states,
                "spectral_abscissa_all_modes": self.plant_loop.spectral_abscissa,
                "stable": self.plant_loop.stable,
            },
            "actual_plant_open_loop": self.uncontrolled.to_dict(first=2 * n),
            "added_damping": self.added_damping(),
            "barely_damped_modes": self.barely_damped_modes(),
            "settling_time_s": self.settling_time_s,
            "settling_time_exceeds_s": self.settling_bound_s,
            "settling_level": SETTLING_LEVEL,
            "response_x": self.response_x,
            "peak_input": self.peak_input,
            "control_effort": self.control_effort,
            "settings": self.settings,
            "sampling": None
            if self.rate_hz is None
            else {"rate_hz": self.rate_hz, "delay": self.delay, "rolloff_rad_s": self.rolloff_rad_s},
            "margins": None if self.margins is None else self.margins.to_dict(),
            "gain_margin_db": None if self.margins is None else self.margins.gain_margin_db,
            "delay_margin_samples": None if self.margins is None else self.margins.delay_margin_samples,
        }


#: The controller's sample rate [Hz] and delay when none are given (a scenario's defaults).
DEFAULT_RATE_HZ = 500.0


def rate_from_text(text: str | float | None) -> float | None:
    """A sample rate as the CLI and the TUI take it: a number of Hz, or "continuous" (None).

    Raises
    ------
    DesignError
        Neither a number in (0, 1e5] nor "continuous".
    """
    if text is None or (isinstance(text, str) and text.strip() == ""):
        return DEFAULT_RATE_HZ
    if isinstance(text, str) and text.strip().lower() == "continuous":
        return None
    try:
        rate = float(text)
    except (TypeError, ValueError):
        raise DesignError(f"the sample rate must be a number of Hz or 'continuous', not {text!r}") from None
    if not (np.isfinite(rate) and 0 < rate <= 1e5):
        raise DesignError(f"the sample rate must be in (0, 1e5] Hz, not {rate:g}")
    return rate


def _response_point(spec: BeamSpec) -> float:
    # "Tip velocity", unless the tip is held; then the outermost actuator.
    if spec.right in ("pinned", "clamped"):
        return max(spec.actuators_x)
    return spec.length


def design_model(
    kb: KnowledgeBase,
    frame: str,
    sensing: str = "moment-rate",
    pairs: int | None = None,
    parameters: Mapping[str, Any] | None = None,
    damping_ratio: float | None = None,
    n_modes: int | None = None,
    *,
    zeta: float | None = None,
) -> ModalStateSpace:
    """The design model of a frame: NM elastic modes (plus rigid-body modes) in modal state form.

    Parameters are as for :func:`design_controller` (``zeta`` is the deprecated
    spelling of ``damping_ratio``).
    """
    damping_ratio = renamed_keyword("design_model", "zeta", zeta, "damping_ratio", damping_ratio)
    overrides = dict(parameters or {})
    if damping_ratio is not None:
        overrides["damping_ratio"] = damping_ratio
    spec = spec_for_frame(kb, frame, overrides)
    nm = n_modes or kb.header.modes
    probe = solve_modes(spec, nm + 2)
    actuators, sensors = instrumentation(sensing, spec.actuators_x, pairs)
    return modal_state_space(probe, actuators, sensors, n_modes=probe.rigid_body_modes + nm)


def _check_slots(parameters: Mapping[str, Any] | None, what: str) -> dict[str, Any]:
    out = dict(parameters or {})
    for slot in out:
        if slot not in SLOT_NAMES:
            raise DesignError(f"{what}: unknown slot '{slot}' (slots: {', '.join(SLOT_NAMES)})")
    return out


def check_control_weight(r: float | str | None) -> float | None:
    """The control weight r as :func:`design_controller` takes it: a number, or None for "auto".

    Raises
    ------
    DesignError
        Neither "auto" nor a positive number inside :data:`R_RANGE`.
    """
    if r is None or (isinstance(r, str) and r == "auto"):
        return None
    try:
        value = float(r)
    except (TypeError, ValueError):
        raise DesignError(f"r must be a positive number or 'auto', not {r!r}") from None
    if not (np.isfinite(value) and value > 0):
        raise DesignError(f"r must be a positive number, not {value!r}")
    if not R_RANGE[0] <= value <= R_RANGE[1]:
        raise DesignError(
            f"r = {value:g} is outside [{R_RANGE[0]:g}, {R_RANGE[1]:g}], where the fixed-point gain (which "
            "scales as 1/r) and its Lyapunov solutions lose their digits; use r = auto or a value inside"
        )
    return value


@with_single_blas_thread
def design_controller(
    kb: KnowledgeBase,
    frame: str,
    sensing: str = "moment-rate",
    pairs: int | None = None,
    q: str = "energy",
    r: float | str | None = None,
    damping_ratio: float | None = None,
    parameters: Mapping[str, Any] | None = None,
    n_modes: int | None = None,
    plant_frame: str | None = None,
    plant_parameters: Mapping[str, Any] | None = None,
    plant_elements: int | None = None,
    G0: np.ndarray | None = None,
    simulate: bool = True,
    target_damping: float = TARGET_DAMPING,
    *,
    rate_hz: float | None = None,
    delay: bool = True,
    rolloff: float | None = ROLLOFF_FACTOR,
    zeta: float | None = None,
) -> DesignReport:
    """Design the optimal output-feedback gain for a model and evaluate it on the plant.

    Parameters
    ----------
    kb : KnowledgeBase
        The model space.
    frame : str
        The (identified) model.
    sensing : {"moment-rate", "disp-vel"}
        Instrumentation (see :func:`cmr_kb.control.instrumentation`).
    pairs : int, optional
        Number of collocated sensor-actuator pairs (1: SISO).
    q : {"energy", "inverse-eig"}
        State weight.
    r : float or "auto", optional
        R = r I.  None or "auto" (the default): the largest r whose closed loop
        on the design model damps the first elastic mode to ``target_damping``
        (see :mod:`cmr_kb.control.tuning`).  A number is used as given.
    damping_ratio : float, optional
        Modal damping ratio zeta of design model and plant (default: the frame's).
    parameters : mapping, optional
        Identified parameter set (slot overrides) of the design model only.
    n_modes : int, optional
        Elastic modes in the design model (default NM of the knowledge file).
    plant_frame, plant_parameters, plant_elements : optional
        The actual plant, the truth the gain is judged on: by default
        ``plant_frame`` (else ``frame``) with its own slot values and no
        identified parameters, ``plant_parameters`` its slot overrides, at 4x
        the design model's elements.
    G0 : ndarray, optional
        Warm start, e.g. the previous controller's gain.
    simulate : bool
        Compute the impulse response and settling time.
    target_damping : float
        First-mode closed-loop damping ratio the default r aims for.
    rate_hz : float, optional
        The controller's sample rate [Hz]: a sampled-data design (the model sampled
        with a zero-order hold, see :mod:`cmr_kb.control.sampled`), checked on the
        evaluation model (all modes of the design mesh, sampled and delayed; see
        :mod:`cmr_kb.control.margins`); r = auto then aims ``target_damping`` at
        that model's first elastic mode, keeping a 6 dB gain margin and one sample
        of delay margin.  None: the continuous design of Sec. III.
    delay : bool
        With ``rate_hz``: one sample of computation delay, u[k] = -G y[k-1].
    rolloff : float or None
        With ``rate_hz``: the controller filters every output with a first-order low-pass
        whose corner is ``rolloff`` times the design model's first elastic frequency, and
        the gain acts on the filtered outputs (:mod:`cmr_kb.control.rolloff`); None: no filter.

    Raises
    ------
    DesignError
        A bad r or damping_ratio, an unknown slot, or an r so small that Moerder-Calise
        cannot converge (the message names r and what it did).
    """
    r_given = check_control_weight(r)  # the control weight asked for; None for r = auto
    damping_ratio = renamed_keyword("design_controller", "zeta", zeta, "damping_ratio", damping_ratio)
    if damping_ratio is not None and not 0 <= damping_ratio < 1:
        raise DesignError(f"damping_ratio must be in [0, 1), not {damping_ratio!r}")
    design_parameters = _check_slots(parameters, "parameters")
    plant_overrides = _check_slots(plant_parameters, "plant parameters")
    design = design_model(kb, frame, sensing, pairs, design_parameters, damping_ratio, n_modes)
    spec = design.solution.spec
    actuators = list(design.actuators)
    kept = design.n_modes
    Q = state_weight(q, design.omega)
    choice: ControlWeightChoice | SampledWeightChoice | None = None
    margins = None
    residual_in_design = 0
    rolloff_rad_s: float | None = None
    rolloff_tried: tuple[float, float] | None = None  # a roll-off factor tried and dropped, its zeta_1
    if rate_hz is not None:
        if not (np.isfinite(rate_hz) and 0 < rate_hz <= 1e5):
            raise DesignError(f"rate_hz must be in (0, 1e5] Hz, not {rate_hz!r}")
        dt, d = 1.0 / rate_hz, (1.0 if delay else 0.0)
        if rolloff is not None:
            if not (np.isfinite(rolloff) and rolloff > 0):
                raise DesignError(f"the roll-off factor must be a positive number or none, not {rolloff!r}")
            rolloff_rad_s = float(rolloff * design.omega[design.omega > 0][0])
        a = rolloff_pole(rolloff_rad_s, dt)
        evaluation = evaluation_model(design)
        if r_given is not None:
            r_used = r_given
            feedback, _ = sampled_output_feedback(design, Q, r_used, dt, delay, G0=G0, rolloff_pole=a)
            _refuse_unconverged(feedback, r_used)
        else:
            choice = choose_sampled_control_weight(
                design, Q, evaluation, dt, delay, target_damping, G0=G0, rolloff_pole=a
            )
            below_nyquist = int(np.count_nonzero(evaluation.omega < np.pi * rate_hz))
            if choice.limited_by == "unstable" and below_nyquist > design.n_modes:
                # The design modes alone leave a residual mode below the Nyquist rate
                # destabilized at every r (collocated feedback through the hold and the
                # delay): those modes join the design model, weighted by Q like the rest.
                wider = design_model(
                    kb,
                    frame,
                    sensing,
                    pairs,
                    design_parameters,
                    damping_ratio,
                    below_nyquist - design.solution.rigid_body_modes,
                )
                second = choose_sampled_control_weight(
                    wider, state_weight(q, wider.omega), evaluation, dt, delay, target_damping, rolloff_pole=a
                )
                if second.limited_by != "unstable":
                    residual_in_design = wider.n_modes - design.n_modes
                    design, Q, choice = wider, state_weight(q, wider.omega), second
            if a > 0 and not choice.reached:
                # The filter's lag can cost more first-mode damping than its roll-off buys (energy Q
                # with moment-rate sensing spends the gain on the higher modes: ClMass 0.0043 with
                # the filter, 0.0052 without, measured); where the target is missed the unfiltered
                # design is searched too and the one that damps the first mode more is kept.
                bare = choose_sampled_control_weight(design, Q, evaluation, dt, delay, target_damping, G0=G0)
                if bare.margins_met and (not choice.margins_met or bare.first_mode_damping > choice.first_mode_damping):
                    assert rolloff is not None  # a > 0 only with a roll-off factor
                    rolloff_tried = (rolloff, choice.first_mode_damping)
                    choice, a, rolloff_rad_s = bare, 0.0, None
            r_used, feedback = choice.r, choice.feedback
        margins = loop_margins(evaluation, feedback.G, dt, d, a)
        kept = design.n_modes
    elif r_given is not None:
        r_used = r_given
        R = r_used * np.eye(design.B.shape[1])
        feedback = output_feedback(design.A, design.B, design.C, Q, R, G0=G0)
        _refuse_unconverged(feedback, r_used)
    else:
        choice = choose_control_weight(design, Q, target_damping, G0=G0)
        r_used, feedback = choice.r, choice.feedback

    if damping_ratio is not None:
        plant_overrides["damping_ratio"] = damping_ratio
    plant_overrides["elements"] = plant_elements or 4 * spec.elements
    plant_spec = spec_for_frame(kb, plant_frame or frame, plant_overrides)

    G = feedback.G
    report = DesignReport(
        model=frame,
        feedback=feedback,
        design=design,
        plant_spec=plant_spec,
        open_loop=modal_loop_modes(design.omega, design.zeta),
        design_loop=(
            loop_modes(design.A - design.B @ G @ design.C)
            if rate_hz is None
            else sampled_loop_modes(
                design, G, 1.0 / rate_hz, 1.0 if delay else 0.0, rolloff_pole(rolloff_rad_s, 1.0 / rate_hz)
            )
        ),
        settings={
            "sensing": sensing,
            "pairs": len(actuators),
            "q": q,
            "r": r_used,
            "r_choice": choice.describe() if choice else "given",
            "target_damping": choice.target if choice else None,
            "zeta": float(design.zeta[0]),
            "design_modes": kept,
            "design_parameters": {k: v for k, v in design_parameters.items()},
            "plant_frame": plant_frame or frame,
            "plant_elements": plant_spec.elements,
            "plant_parameters": {k: v for k, v in plant_overrides.items() if k != "elements"},
            "rate_hz": rate_hz,
            "delay": bool(delay) if rate_hz is not None else None,
            "residual_modes_in_design": residual_in_design,
            "rolloff_factor": rolloff if rate_hz is not None and rolloff_rad_s is not None else None,
            "rolloff_dropped": None
            if rolloff_tried is None
            else {"factor": rolloff_tried[0], "first_mode_damping": rolloff_tried[1]},
        },
        r_choice=choice,
        rate_hz=rate_hz,
        delay=bool(delay) if rate_hz is not None else False,
        margins=margins,
        rolloff_rad_s=rolloff_rad_s,
    )
    if simulate:
        _simulate(report, plant_spec)
    return report


def _refuse_unconverged(feedback: OutputFeedbackResult, r: float) -> None:
    # A gain Moerder-Calise could not move, or left far from stationary, is no
    # design: with a tiny r the fixed-point gain R^-1 B'PSC'(CSC')^-1 is huge
    # and every step leaves the stable set (r = 1e-12 returned G = 0, exit 0).
    if feedback.converged:
        return
    if feedback.iterations == 0 or feedback.residual > 1e-6:
        raise DesignError(
            f"r = {r:g}: Moerder-Calise did not converge (gain residual {feedback.residual:.1e} after "
            f"{feedback.iterations} steps and {feedback.polish_steps} Newton steps); the control weight is "
            f"too ill-conditioned against Q; use a larger r, or r = auto"
        )


def _simulate(report: DesignReport, plant_spec: BeamSpec) -> None:
    plant, G = report.plant, report.G
    A_c = plant.A - plant.B @ G @ plant.C if report.dt is None else np.zeros((0, 0))
    x = _response_point(plant_spec)
    w_top = float(report.design.omega.max())
    # A unit impulse force [N s] at x, band-limited to twice the design band: a
    # true impulse puts the velocity peak at t = 0 in modes far above any sensor
    # band (a hammer's contact time filters them out the same way).
    z0 = plant.force_column(x)
    n = plant.n_modes
    z0[n:][plant.omega > IMPULSE_BAND * w_top] = 0.0
    dt = 2 * np.pi / w_top / 20
    w1 = float(report.design.omega[report.design.omega > 0][0])
    period = 2 * np.pi / w1
    # The window follows the slowest closed-loop pole of the PLANT (the truth
    # being simulated), not of the design model: 1.5 times the time its
    # envelope takes to fall to the settling level.
    abscissa = report.plant_loop.spectral_abscissa
    if report.plant_loop.stable:
        t_end = 1.5 * np.log(1 / SETTLING_LEVEL) / -abscissa
    else:
        t_end = 20 * period
    t_end = float(min(max(t_end, 10 * period), MAX_WINDOW_S, _MAX_SAMPLES * dt))
    if report.dt is not None:
        # The sampled loop itself: outputs at the controller's samples, thinned to about dt.
        T = report.dt
        a = report.rolloff_pole
        M = sampled_loop(plant, G, T, report.delay_samples, rolloff_pole=a)
        x0 = np.concatenate([z0, np.zeros(M.shape[0] - z0.shape[0])])
        every = max(1, int(dt // T))
        steps = int(min(t_end, _MAX_SAMPLES * every * T) / T)
        n2, m, size = plant.n_states, G.shape[0], M.shape[0]
        nx = n2 + (plant.C.shape[0] if a > 0 else 0)  # plant and filter states
        rows_d = np.zeros((1 + m, size))
        rows_d[0, :n2] = plant.velocity_row(x)
        if report.delay:
            rows_d[1:, nx : nx + m] = np.eye(m)  # the held command applied in this sample
        elif a > 0:
            rows_d[1:, :nx] = -G @ np.hstack([(1 - a) * plant.C, a * np.eye(plant.C.shape[0])])
        else:
            rows_d[1:, :n2] = -G @ plant.C
        report.response = sampled_response(M, x0, rows_d, T, steps, every)
        t = report.response.t
    else:
        t = np.arange(0.0, t_end, dt)
        rows = np.vstack([plant.velocity_row(x), -G @ plant.C])
        report.response = impulse_response(A_c, z0, rows, t)
    report.response_x = x
    report.settling_time_s = (
        settling_time(t, report.response.outputs[0], SETTLING_LEVEL) if report.plant_loop.stable else None
    )
    report.settling_bound_s = float(t[-1]) if report.settling_time_s is None else None
