"""A conflict-resolution strategy without experta 1.9.4's cancellation bug.

experta's ``DepthStrategy`` keeps the agenda sorted by (salience, fact ids)
and, to remove an activation that is no longer valid, bisects to the first
activation with an equal key and looks only there and at its two neighbours.
When three or more activations share salience and facts, the one to remove can
sit further along the run of equal keys; it stays on the agenda, and a rule
whose ``NOT(...)`` has become false still fires.  This strategy searches the
whole run of equal keys.
"""

from __future__ import annotations

import bisect
from typing import Any

from cmr_kb.rules.experta_adapter import DepthStrategy

__all__ = ["CompleteDepthStrategy"]


class CompleteDepthStrategy(DepthStrategy):
    """Depth-first conflict resolution, as experta's, with a complete removal search."""

    def _update_agenda(self, agenda: Any, added: Any, removed: Any) -> None:
        activations = agenda.activations
        for act in removed:
            act.key = self.get_key(act)
            lo = bisect.bisect_left(activations, act)
            hi = bisect.bisect_right(activations, act)
            for i in range(lo, hi):
                if activations[i] == act:
                    del activations[i]
                    break
        for act in added:
            act.key = self.get_key(act)
            bisect.insort(activations, act)
