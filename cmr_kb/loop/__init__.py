"""The adaptive loop in time: scenarios, the sampled plant with form switches, methods, studies, reports."""

from cmr_kb.loop.fault_cases import FaultOutcome, fault_outcomes, fault_table
from cmr_kb.loop.faults import FAULT_KINDS, FaultInjector, FaultPlan, plant_timeline
from cmr_kb.loop.guard import KnowledgeWatch, SensorGuard
from cmr_kb.loop.methods import METHODS, GainChange, LoopController, MethodContext, make_cmr, make_fixed
from cmr_kb.loop.report import (
    ReportFiles,
    comparison_table,
    decision_lines,
    format_loop_event,
    is_notable,
    results_document,
    write_report,
)
from cmr_kb.loop.runner import UNCONTROLLED, GainEpoch, LoopRun, MethodRun, run_scenario
from cmr_kb.loop.scenario import (
    ACCEPTED_METHODS,
    LoadedScenario,
    Scenario,
    check_methods,
    default_scenario_path,
    load_scenario,
    parse_scenario,
    shipped_scenarios_dir,
)
from cmr_kb.loop.simulation import EnergyAccount, PlantForm, build_plant_form, carry_over, loop_poles
from cmr_kb.loop.study import ChangeResult, Study, gain_error_pct, study
from cmr_kb.loop.verdict import ChangeVerdict, MetricVerdict, verdict, verdict_table

__all__ = [
    "ACCEPTED_METHODS",
    "FAULT_KINDS",
    "FaultInjector",
    "FaultOutcome",
    "FaultPlan",
    "KnowledgeWatch",
    "SensorGuard",
    "fault_outcomes",
    "fault_table",
    "plant_timeline",
    "METHODS",
    "UNCONTROLLED",
    "EnergyAccount",
    "GainChange",
    "GainEpoch",
    "LoadedScenario",
    "LoopController",
    "LoopRun",
    "MethodContext",
    "MethodRun",
    "PlantForm",
    "Scenario",
    "ChangeResult",
    "ChangeVerdict",
    "MetricVerdict",
    "ReportFiles",
    "Study",
    "build_plant_form",
    "check_methods",
    "comparison_table",
    "decision_lines",
    "format_loop_event",
    "gain_error_pct",
    "is_notable",
    "study",
    "results_document",
    "verdict",
    "verdict_table",
    "write_report",
    "carry_over",
    "default_scenario_path",
    "load_scenario",
    "loop_poles",
    "make_cmr",
    "make_fixed",
    "parse_scenario",
    "run_scenario",
    "shipped_scenarios_dir",
]
