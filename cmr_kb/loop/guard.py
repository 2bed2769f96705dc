"""The loop's own checks on its data: dead, stuck or missing feedback sensors; the knowledge file on disk.

Nothing here is told about a fault; it judges the samples and the file it sees.

:class:`SensorGuard` screens every sample of the controller's measured outputs y before
u = -G y uses it:

- a non-finite sample (NaN, inf: a sample that did not arrive) never reaches u: the output
  is taken out of the loop at once;
- an output that repeats the same value exactly for ``window`` samples in a row while another
  output changes is dead (it reads 0) or stuck (it holds another value).  A real sensor on a
  vibrating structure never repeats a floating-point reading exactly (its noise alone
  changes it every sample); when every output is constant (a structure at rest, noise-free
  sensors) nothing can be told and nothing is flagged;
- a flagged output is taken out of the loop: its column of G acts as 0, so a stuck value
  does not push a constant force and a dead one is not mistaken for a structure at rest.
  It comes back after ``window`` changing samples in a row.

:class:`KnowledgeWatch` notices an edit of the knowledge file while the loop runs.  The
loop keeps working from the knowledge it loaded (the rules' thresholds and the model
space do not change under a pending identification, and every method of a run is judged
against the same knowledge); the event says so, with both hashes and whether the edited
file is valid (what the next run would load).
"""

from __future__ import annotations

import hashlib
import math
from pathlib import Path

import numpy as np

from cmr_kb.errors import CmrKbError
from cmr_kb.rules import EventLog

__all__ = ["SensorGuard", "KnowledgeWatch", "GUARD_WINDOW_S"]

#: Length of the constant-reading test [s] (at least 5 samples): 10 samples at 200 Hz.
GUARD_WINDOW_S = 0.05


class SensorGuard:
    """Screen the controller's measured outputs sample by sample (see the module doc).

    Parameters
    ----------
    outputs : int
        Number of measured outputs (rows of C).
    rate_hz : float
        Controller sample rate [Hz].
    log : EventLog
        Where ``sensor_fault`` and ``sensor_recovered`` events go.
    window_s : float
        Length of the constant-reading test [s].

    Attributes
    ----------
    history : list of (t, mask)
        From time t [s] on, mask[i] = 0 for an output taken out of the loop.
    """

    def __init__(self, outputs: int, rate_hz: float, log: EventLog, window_s: float = GUARD_WINDOW_S):
        self.window = max(5, math.ceil(window_s * rate_hz - 1e-9))
        self.log = log
        self.last = np.full(outputs, np.nan)
        self.same = np.zeros(outputs, int)
        self.changing = np.zeros(outputs, int)
        self.flagged: dict[int, str] = {}
        self.mask = np.ones(outputs)
        self.history: list[tuple[float, np.ndarray]] = [(0.0, self.mask.copy())]

    def screen(self, t: float, y: np.ndarray) -> np.ndarray:
        """The outputs the controller may use at ``t``: flagged ones and non-finite samples as 0."""
        finite = np.isfinite(y)
        changed = finite & (y != self.last)
        n = len(y)
        for i in range(n):
            others_moving = bool(np.any(np.delete(changed, i)))
            if not finite[i]:
                self.same[i] = self.changing[i] = 0
                self._flag(t, i, "missing", f"non-finite sample ({y[i]}): the sample did not arrive")
            elif changed[i]:
                self.same[i] = 0
                self.changing[i] += 1
                if i in self.flagged and self.changing[i] >= self.window:
                    self._recover(t, i)
            else:
                self.changing[i] = 0
                if others_moving:
                    self.same[i] += 1
                if self.same[i] >= self.window and i not in self.flagged:
                    if y[i] == 0:
                        self._flag(t, i, "dead", f"reads 0 for {self.same[i]} samples while other outputs move")
                    else:
                        self._flag(t, i, "stuck", f"holds {y[i]:.6g} for {self.same[i]} samples while other "
                                                  f"outputs move")
        self.last = np.where(finite, y, self.last)
        if not self.flagged and bool(np.all(finite)):
            return y
        return np.where(finite & (self.mask > 0), y, 0.0)

    def _flag(self, t: float, i: int, state: str, reason: str) -> None:
        if i in self.flagged:
            return
        self.flagged[i] = state
        self.mask[i] = 0.0
        self.history.append((t, self.mask.copy()))
        self.log.write("sensor_fault", t=t, output=i, state=state, reason=reason,
                       action="output taken out of the loop (its column of G acts as 0)")

    def _recover(self, t: float, i: int) -> None:
        state = self.flagged.pop(i)
        self.mask[i] = 1.0
        self.history.append((t, self.mask.copy()))
        self.log.write("sensor_recovered", t=t, output=i, was=state,
                       reason=f"{self.changing[i]} changing samples in a row", action="output back in the loop")

    def mask_at(self, t: float) -> np.ndarray:
        """The mask in force at time ``t`` [s]."""
        current = self.history[0][1]
        for start, mask in self.history:
            if start <= t + 1e-12:
                current = mask
        return current


def _sha256(path: Path) -> str | None:
    try:
        return hashlib.sha256(path.read_bytes()).hexdigest()
    except OSError:
        return None


class KnowledgeWatch:
    """Notice, at each check, that the knowledge file changed on disk since the loop loaded it.

    The loop keeps the knowledge it loaded; each new content of the file is logged once
    (``knowledge_changed``), with whether it is valid.
    """

    def __init__(self, path: Path | None, log: EventLog):
        self.path = path
        self.log = log
        self.loaded = _sha256(path) if path is not None else None
        self.seen = self.loaded

    def check(self, t: float) -> None:
        if self.path is None:
            return
        sha = _sha256(self.path)
        if sha == self.seen:
            return
        self.seen = sha
        from cmr_kb.kb import load_knowledge

        valid, error = True, ""
        if sha is None:
            valid, error = False, "the file is gone"
        else:
            try:
                load_knowledge(self.path)
            except CmrKbError as exc:
                valid, error = False, str(exc).replace(str(self.path.parent) + "/", "")
        self.log.write("knowledge_changed", t=t, file=self.path.name, loaded_sha256=(self.loaded or "")[:16],
                       new_sha256=(sha or "")[:16], valid=valid, error=error,
                       action="kept the knowledge loaded at the start of the run; the file as edited applies "
                              "from the next run")
