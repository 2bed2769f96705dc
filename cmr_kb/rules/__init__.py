"""Monitoring and decision rules (experta).  So far: the import shim that makes experta load."""

from cmr_kb.rules.compat import import_experta

__all__ = ["import_experta"]
