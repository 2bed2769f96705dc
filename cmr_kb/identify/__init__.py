"""Identification: the heuristic J of Eq. (56) and the searches of the discrimination net."""

from cmr_kb.identify.evaluator import ModelEvaluator
from cmr_kb.identify.astar_bound import RayleighBracket, rayleigh_bracket
from cmr_kb.identify.heuristic import (
    Evaluation,
    SubtreeSpread,
    Weights,
    align_modes,
    evaluate_j,
    frequency_error,
    lower_bound_j,
    mac,
    mac_matrix,
    pairing_costs,
    subtree_spread,
)
from cmr_kb.identify.identified import IdentifiedModel, load_identified
from cmr_kb.identify.model_identification import identify_model
from cmr_kb.identify.lint import Finding, LevelSeparation, LintReport, lint_knowledge
from cmr_kb.identify.ordering import OrderingReport, OrderingRow, check_net_ordering, check_ordering
from cmr_kb.identify.synthetic import SyntheticSpace, regular_space
from cmr_kb.identify.search import SEARCHES, QueueEntry, SearchResult, TraceStep, astar, best_first, exhaustive
# Parameter identification, the cycle of Corollary 3, EST, MCKID (issue 8).
from cmr_kb.identify.cycle import CycleRecord, CycleResult, estimate_est, identify_cycle, shared_parameters
from cmr_kb.identify.drift import FrequencyResidual, frequency_residual
from cmr_kb.identify.mckid import ReducedModel, reduced_model, write_reduced_model
from cmr_kb.identify.parameters import Identifiability, ParameterFit, identify_parameters, parameter_errors
from cmr_kb.identify.plant_errors import plant_parameter_errors, true_parameter_values
from cmr_kb.identify.robustness import ParameterBound, parameter_error_bounds
from cmr_kb.identify.sensitivity import ModalSensitivity, modal_sensitivities

__all__ = [
    "SEARCHES",
    "Evaluation",
    "IdentifiedModel",
    "ModelEvaluator",
    "QueueEntry",
    "SearchResult",
    "SubtreeSpread",
    "TraceStep",
    "Weights",
    "align_modes",
    "astar",
    "frequency_error",
    "best_first",
    "evaluate_j",
    "exhaustive",
    "identify_model",
    "check_ordering",
    "Finding",
    "LevelSeparation",
    "LintReport",
    "lint_knowledge",
    "OrderingReport",
    "OrderingRow",
    "load_identified",
    "lower_bound_j",
    "mac",
    "mac_matrix",
    "pairing_costs",
    "subtree_spread",
    "regular_space",
    "SyntheticSpace",
    "check_net_ordering",
    "CycleRecord",
    "CycleResult",
    "estimate_est",
    "identify_cycle",
    "shared_parameters",
    "ParameterBound",
    "parameter_error_bounds",
    "FrequencyResidual",
    "frequency_residual",
    "ReducedModel",
    "reduced_model",
    "write_reduced_model",
    "Identifiability",
    "ModalSensitivity",
    "ParameterFit",
    "identify_parameters",
    "modal_sensitivities",
    "parameter_errors",
    "plant_parameter_errors",
    "true_parameter_values",
    "RayleighBracket",
    "rayleigh_bracket",
]
