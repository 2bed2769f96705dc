"""Controller design for a model of the knowledge base, judged on the actual plant.

The design model is the identified model reformulated in modal state form with
NM elastic modes (and any rigid-body modes); the gain is the optimal output
feedback of Moerder and Calise.  The same gain is then closed around the
"actual" plant: the same family meshed finer (4x elements by default) with
all of its modes, where spillover into the residual modes and model error show.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Mapping

import numpy as np

from cmr_kb.control.analysis import LoopModes, loop_modes
from cmr_kb.control.output_feedback import OutputFeedbackResult, output_feedback, spectral_abscissa
from cmr_kb.control.response import ImpulseResponse, impulse_response, settling_time
from cmr_kb.control.statespace import ModalStateSpace, instrumentation, modal_state_space
from cmr_kb.control.weights import state_weight
from cmr_kb.errors import DesignError
from cmr_kb.kb.frames import KnowledgeBase
from cmr_kb.structures.modal import solve_modes
from cmr_kb.structures.spec import BeamSpec, spec_for_frame

__all__ = ["DesignReport", "design_controller", "design_model", "SETTLING_LEVEL", "IMPULSE_BAND"]

#: Settling means |tip velocity| stays below this fraction of its peak.
SETTLING_LEVEL = 0.05

#: The impulse disturbance excites plant modes up to this multiple of the highest design frequency.
IMPULSE_BAND = 2.0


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
    plant : ModalStateSpace
        The actual plant (finer mesh, all modes).
    open_loop, design_loop, plant_loop : LoopModes
        Eigenvalues of the uncontrolled design model and of both closed loops.
    response : ImpulseResponse or None
        Plant response to a unit impulse force at ``response_x`` (band-limited
        to IMPULSE_BAND times the highest design frequency): rows are the
        velocity there [m/s] and each control input.
    response_x : float
        Where the disturbance acts and the velocity is measured [m].
    settling_time_s : float or None
        When |velocity| stays below SETTLING_LEVEL of its peak.
    """

    model: str
    feedback: OutputFeedbackResult
    design: ModalStateSpace
    plant: ModalStateSpace
    open_loop: LoopModes
    design_loop: LoopModes
    plant_loop: LoopModes
    response: ImpulseResponse | None = None
    response_x: float = 0.0
    settling_time_s: float | None = None
    settings: dict[str, Any] = field(default_factory=dict)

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
        return {"A": (ss.A - ss.B @ self.G @ ss.C).tolist(), "B": ss.B.tolist(), "C": ss.C.tolist(),
                "inputs": [a.label() for a in ss.actuators], "outputs": [s.label() for s in ss.sensors]}

    def closed_loop_control(self, on: str = "plant"):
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
            "inputs": [a.label() for a in self.design.actuators],
            "outputs": [s.label() for s in self.design.sensors],
            "open_loop": self.open_loop.to_dict(),
            "design_model": self.design_loop.to_dict(),
            "actual_plant": {**self.plant_loop.to_dict(first=2 * n), "states": self.plant.n_states,
                             "spectral_abscissa_all_modes": self.plant_loop.spectral_abscissa,
                             "stable": self.plant_loop.stable},
            "settling_time_s": self.settling_time_s,
            "settling_level": SETTLING_LEVEL,
            "response_x": self.response_x,
            "peak_input": self.peak_input,
            "control_effort": self.control_effort,
            "settings": self.settings,
        }


def _response_point(spec: BeamSpec) -> float:
    # "Tip velocity", unless the tip is held; then the outermost actuator.
    if spec.right in ("pinned", "clamped"):
        return max(spec.actuators_x)
    return spec.length


def design_model(kb: KnowledgeBase, frame: str, sensing: str = "moment-rate", pairs: int | None = None,
                 parameters: Mapping[str, Any] | None = None, zeta: float | None = None,
                 n_modes: int | None = None) -> ModalStateSpace:
    """The design model of a frame: NM elastic modes (plus rigid-body modes) in modal state form.

    Parameters are as for :func:`design_controller`.
    """
    overrides = dict(parameters or {})
    if zeta is not None:
        overrides["damping_ratio"] = zeta
    spec = spec_for_frame(kb, frame, overrides)
    nm = n_modes or kb.header.modes
    probe = solve_modes(spec, nm + 2)
    actuators, sensors = instrumentation(sensing, spec.actuators_x, pairs)
    return modal_state_space(probe, actuators, sensors, n_modes=probe.rigid_body_modes + nm)


def design_controller(kb: KnowledgeBase, frame: str, sensing: str = "moment-rate", pairs: int | None = None,
                      q: str = "energy", r: float = 1.0, zeta: float | None = None,
                      parameters: Mapping[str, Any] | None = None, n_modes: int | None = None,
                      plant_frame: str | None = None, plant_parameters: Mapping[str, Any] | None = None,
                      plant_elements: int | None = None, G0: np.ndarray | None = None,
                      simulate: bool = True) -> DesignReport:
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
    r : float
        R = r I.
    zeta : float, optional
        Modal damping ratio of design model and plant (default: the frame's).
    parameters : mapping, optional
        Identified parameter set (slot overrides) of the design model.
    n_modes : int, optional
        Elastic modes in the design model (default NM of the knowledge file).
    plant_frame, plant_parameters, plant_elements : optional
        The actual plant: by default the same frame and parameters at 4x the elements.
    G0 : ndarray, optional
        Warm start, e.g. the previous controller's gain.
    simulate : bool
        Compute the impulse response and settling time.
    """
    if not (np.isfinite(r) and r > 0):
        raise DesignError(f"r must be a positive number, not {r!r}")
    if zeta is not None and not 0 <= zeta < 1:
        raise DesignError(f"zeta must be in [0, 1), not {zeta!r}")
    design = design_model(kb, frame, sensing, pairs, parameters, zeta, n_modes)
    spec = design.solution.spec
    actuators, sensors = list(design.actuators), list(design.sensors)
    kept = design.n_modes
    Q = state_weight(q, design.omega)
    R = r * np.eye(design.B.shape[1])
    feedback = output_feedback(design.A, design.B, design.C, Q, R, G0=G0)

    plant_overrides = dict(plant_parameters if plant_parameters is not None else parameters or {})
    if zeta is not None:
        plant_overrides["damping_ratio"] = zeta
    plant_overrides["elements"] = plant_elements or 4 * spec.elements
    plant_spec = spec_for_frame(kb, plant_frame or frame, plant_overrides)
    plant_solution = solve_modes(plant_spec, 2 * (plant_spec.elements + 1))
    plant = modal_state_space(plant_solution, actuators, sensors)

    G = feedback.G
    report = DesignReport(
        model=frame,
        feedback=feedback,
        design=design,
        plant=plant,
        open_loop=loop_modes(design.A),
        design_loop=loop_modes(design.A - design.B @ G @ design.C),
        plant_loop=loop_modes(plant.A - plant.B @ G @ plant.C),
        settings={"sensing": sensing, "pairs": len(actuators), "q": q, "r": r,
                  "zeta": float(design.zeta[0]), "design_modes": kept,
                  "plant_frame": plant_frame or frame, "plant_elements": plant_spec.elements},
    )
    if simulate:
        _simulate(report, plant_spec)
    return report


def _simulate(report: DesignReport, plant_spec: BeamSpec) -> None:
    plant, G = report.plant, report.G
    A_c = plant.A - plant.B @ G @ plant.C
    x = _response_point(plant_spec)
    w_top = float(report.design.omega.max())
    # A unit impulse force [N s] at x, band-limited to twice the design band: a
    # true impulse puts the velocity peak at t = 0 in modes far above any sensor
    # band (a hammer's contact time filters them out the same way).
    z0 = plant.force_column(x)
    n = plant.n_modes
    z0[n:][plant.omega > IMPULSE_BAND * w_top] = 0.0
    dt = 2 * np.pi / w_top / 20
    abscissa = spectral_abscissa(report.design.A - report.design.B @ G @ report.design.C)
    w1 = float(report.design.omega[report.design.omega > 0][0])
    period = 2 * np.pi / w1
    if report.plant_loop.stable and abscissa < 0:
        t_end = 1.5 * np.log(1 / SETTLING_LEVEL) / -abscissa
    else:
        t_end = 20 * period
    t_end = float(np.clip(t_end, 10 * period, 300.0))
    t = np.arange(0.0, t_end, dt)
    rows = np.vstack([plant.velocity_row(x), -G @ plant.C])
    report.response = impulse_response(A_c, z0, rows, t)
    report.response_x = x
    report.settling_time_s = settling_time(t, report.response.outputs[0], SETTLING_LEVEL) \
        if report.plant_loop.stable else None
