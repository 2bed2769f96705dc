"""Control: modal state-space forms, optimal output feedback, closed-loop analysis, time response."""

from cmr_kb.control.analysis import LoopModes, Pole, loop_modes, modal_loop_modes
from cmr_kb.control.design import (
    BARELY_DAMPED,
    MAX_WINDOW_S,
    R_RANGE,
    SETTLING_LEVEL,
    DesignReport,
    design_controller,
    design_model,
)
from cmr_kb.control.output_feedback import (
    OutputFeedbackResult,
    balance_problem,
    check_design_assumptions,
    check_stabilizable,
    find_stabilizing_gain,
    output_feedback,
    output_feedback_cost,
    spectral_abscissa,
)
from cmr_kb.control.response import ImpulseResponse, impulse_response, settling_time
from cmr_kb.control.statespace import (
    SENSING_SCHEMES,
    Displacement,
    ModalStateSpace,
    MomentPair,
    MomentRate,
    PointForce,
    Velocity,
    instrumentation,
    modal_state_space,
)
from cmr_kb.control.tuning import TARGET_DAMPING, ControlWeightChoice, choose_control_weight, first_mode_damping
from cmr_kb.control.tables import TableRow, format_loop_table, format_pole, loop_table
from cmr_kb.control.weights import Q_CHOICES, energy_weight, inverse_eigenvalue_weight, state_weight

__all__ = [
    "BARELY_DAMPED",
    "MAX_WINDOW_S",
    "R_RANGE",
    "TARGET_DAMPING",
    "ControlWeightChoice",
    "choose_control_weight",
    "first_mode_damping",
    "Q_CHOICES",
    "SENSING_SCHEMES",
    "SETTLING_LEVEL",
    "TableRow",
    "DesignReport",
    "Displacement",
    "ImpulseResponse",
    "LoopModes",
    "ModalStateSpace",
    "MomentPair",
    "MomentRate",
    "OutputFeedbackResult",
    "PointForce",
    "Pole",
    "Velocity",
    "balance_problem",
    "check_design_assumptions",
    "check_stabilizable",
    "design_controller",
    "design_model",
    "energy_weight",
    "find_stabilizing_gain",
    "format_loop_table",
    "format_pole",
    "impulse_response",
    "instrumentation",
    "inverse_eigenvalue_weight",
    "loop_modes",
    "modal_loop_modes",
    "loop_table",
    "modal_state_space",
    "output_feedback",
    "output_feedback_cost",
    "settling_time",
    "spectral_abscissa",
    "state_weight",
]
