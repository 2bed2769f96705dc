"""Knowledge base: frames, the knowledge-file format, validation, inheritance, the discrimination net."""

from cmr_kb.kb.frames import Frame, InheritanceCount, KnowledgeBase, SlotValue
from cmr_kb.kb.loader import REQUIRED_MODEL_SLOTS, check_knowledge, load_knowledge, parse_knowledge
from cmr_kb.kb.net import DiscriminationNet, FrameSummary, SearchNode
from cmr_kb.kb.paths import default_knowledge_path, shipped_knowledge_dir
from cmr_kb.kb.rulespec import ACTIONS, FACT_FIELDS, Condition, RuleSpec
from cmr_kb.kb.schema import END_CONDITIONS, SLOT_NAMES, SLOT_UNITS, FrameSlots, KnowledgeHeader, MonitoringSettings

__all__ = [
    "ACTIONS",
    "FACT_FIELDS",
    "Condition",
    "RuleSpec",
    "END_CONDITIONS",
    "REQUIRED_MODEL_SLOTS",
    "SLOT_NAMES",
    "SLOT_UNITS",
    "DiscriminationNet",
    "Frame",
    "FrameSlots",
    "FrameSummary",
    "InheritanceCount",
    "KnowledgeBase",
    "KnowledgeHeader",
    "MonitoringSettings",
    "SearchNode",
    "SlotValue",
    "check_knowledge",
    "default_knowledge_path",
    "load_knowledge",
    "parse_knowledge",
    "shipped_knowledge_dir",
]
