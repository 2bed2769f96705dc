"""Monitoring and decision-making: experta rules, explanations, the event log, scripted rule tests."""

from cmr_kb.rules.declarative import engine_class_for, rule_table
from cmr_kb.rules.engine import (
    DEFAULT_STEP_LIMIT,
    RULE_NAMES,
    Decision,
    FiredRule,
    MonitorRules,
    RuleLoopError,
    rule_names,
)
from cmr_kb.rules.eventlog import EventLog, format_event, read_events
from cmr_kb.rules.experta_adapter import import_experta
from cmr_kb.rules.monitor import ControllerInUse, Monitor, monitoring_criterion
from cmr_kb.rules.strategy import CompleteDepthStrategy

__all__ = [
    "DEFAULT_STEP_LIMIT",
    "RULE_NAMES",
    "CompleteDepthStrategy",
    "ControllerInUse",
    "Decision",
    "EventLog",
    "FiredRule",
    "Monitor",
    "MonitorRules",
    "RuleLoopError",
    "engine_class_for",
    "format_event",
    "import_experta",
    "monitoring_criterion",
    "read_events",
    "rule_names",
    "rule_table",
]
