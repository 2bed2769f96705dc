"""Identification: the heuristic J of Eq. (56) and the searches of the discrimination net."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from cmr_kb.identify.astar_bound import RayleighBracket, rayleigh_bracket
from cmr_kb.identify.evaluator import ModelEvaluator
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
from cmr_kb.identify.search import SEARCHES, QueueEntry, SearchResult, TraceStep, astar, best_first, exhaustive
from cmr_kb.lazy import export_names, load_export

# The rest loads on first use (PEP 562): `cmr-kb identify PACKET` needs the searches above only,
# and importing parameter identification with them pulled scipy.optimize (through
# `parameters`, `cycle`, `plant_errors`) into every start-up.
_EXPORTS = {
    "Finding": "cmr_kb.identify.lint",
    "LevelSeparation": "cmr_kb.identify.lint",
    "LintReport": "cmr_kb.identify.lint",
    "lint_knowledge": "cmr_kb.identify.lint",
    "OrderingReport": "cmr_kb.identify.ordering",
    "OrderingRow": "cmr_kb.identify.ordering",
    "check_net_ordering": "cmr_kb.identify.ordering",
    "check_ordering": "cmr_kb.identify.ordering",
    "SyntheticSpace": "cmr_kb.identify.synthetic",
    "regular_space": "cmr_kb.identify.synthetic",
    "CycleRecord": "cmr_kb.identify.cycle",
    "CycleResult": "cmr_kb.identify.cycle",
    "estimate_est": "cmr_kb.identify.cycle",
    "identify_cycle": "cmr_kb.identify.cycle",
    "shared_parameters": "cmr_kb.identify.cycle",
    "FrequencyResidual": "cmr_kb.identify.drift",
    "frequency_residual": "cmr_kb.identify.drift",
    "ReducedModel": "cmr_kb.identify.mckid",
    "reduced_model": "cmr_kb.identify.mckid",
    "write_reduced_model": "cmr_kb.identify.mckid",
    "Identifiability": "cmr_kb.identify.parameters",
    "ParameterFit": "cmr_kb.identify.parameters",
    "identify_parameters": "cmr_kb.identify.parameters",
    "parameter_errors": "cmr_kb.identify.parameters",
    "plant_parameter_errors": "cmr_kb.identify.plant_errors",
    "true_parameter_values": "cmr_kb.identify.plant_errors",
    "ParameterBound": "cmr_kb.identify.robustness",
    "parameter_error_bounds": "cmr_kb.identify.robustness",
    "ModalSensitivity": "cmr_kb.identify.sensitivity",
    "modal_sensitivities": "cmr_kb.identify.sensitivity",
}

if TYPE_CHECKING:
    from cmr_kb.identify.cycle import CycleRecord, CycleResult, estimate_est, identify_cycle, shared_parameters
    from cmr_kb.identify.drift import FrequencyResidual, frequency_residual
    from cmr_kb.identify.lint import Finding, LevelSeparation, LintReport, lint_knowledge
    from cmr_kb.identify.mckid import ReducedModel, reduced_model, write_reduced_model
    from cmr_kb.identify.ordering import OrderingReport, OrderingRow, check_net_ordering, check_ordering
    from cmr_kb.identify.parameters import Identifiability, ParameterFit, identify_parameters, parameter_errors
    from cmr_kb.identify.plant_errors import plant_parameter_errors, true_parameter_values
    from cmr_kb.identify.robustness import ParameterBound, parameter_error_bounds
    from cmr_kb.identify.sensitivity import ModalSensitivity, modal_sensitivities
    from cmr_kb.identify.synthetic import SyntheticSpace, regular_space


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


def __getattr__(name: str) -> Any:
    return load_export(globals(), _EXPORTS, name)


def __dir__() -> list[str]:
    return export_names(globals(), _EXPORTS)
