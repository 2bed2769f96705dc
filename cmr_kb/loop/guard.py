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
  It comes back after ``window`` changing samples in a row;
- a collocated displacement-velocity pair is checked against itself (:class:`PairCheck`):
  the velocity is the derivative of the displacement, so a drifting gain of either shows as
  a ratio of the two away from 1 (``sensor_disagree``, an alarm: the pair cannot say which).

:class:`ActuatorCheck` compares, when the actuators' applied forces are measured (``[controller]
force_sensor = true``: a load cell in series with each actuator), what each actuator applied with
what the controller commanded: an actuator that delivers less than it was told (saturation, a
failing amplifier) is logged as ``actuator_limited`` when it starts and ``actuator_recovered``, with
the clipped samples and the peak command, after ``ACTUATOR_QUIET_S`` without it.  Without a force
measurement nothing in the loop's data shows a clipped force (it only damps less), and nothing is
flagged.  The gain is kept: the loop cannot raise an actuator's limit, and a clipped force keeps
the commanded sign (it acts like a smaller gain); the events say how much was missing, for the
engineer who sized the actuator.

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

__all__ = [
    "SensorGuard",
    "PairCheck",
    "ActuatorCheck",
    "KnowledgeWatch",
    "DivergenceWatch",
    "DIVERGENCE_FACTOR",
    "DIVERGENCE_WINDOW_PERIODS",
    "GUARD_WINDOW_S",
    "ACTUATOR_QUIET_S",
    "ACTUATOR_TOLERANCE",
    "PAIR_WINDOW_S",
    "PAIR_BAND_HZ",
    "PAIR_RATIO_LIMIT",
]

#: Length of the constant-reading test [s] (at least 5 samples): 10 samples at 200 Hz.
GUARD_WINDOW_S = 0.05
#: The displacement-velocity consistency test: windows [s], low-pass corner [Hz], and the gain ratio
#: beyond which (or below its inverse) the pair disagrees, in two informative windows in a row.
PAIR_WINDOW_S = 0.25
PAIR_BAND_HZ = 5.0
PAIR_RATIO_LIMIT = 1.25
#: An applied force below the commanded one by more than this fraction of it is limited.  A load
#: cell reads to better than 0.1% of its range; 1% leaves room for its calibration.
ACTUATOR_TOLERANCE = 0.01
#: How long [s] an actuator must apply what it is told before it counts as recovered: the clipping
#: of a vibrating structure comes and goes with each half-cycle, one episode is one event pair.
ACTUATOR_QUIET_S = 0.5
#: A window is informative when the two filtered signals correlate at least this well.
PAIR_MIN_CORRELATION = 0.95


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
    pairs : list of (int, int), optional
        Collocated (displacement, velocity) output pairs to check against each other
        (:class:`PairCheck`; ``disp-vel`` sensing).

    Attributes
    ----------
    history : list of (t, mask)
        From time t [s] on, mask[i] = 0 for an output taken out of the loop.
    """

    def __init__(
        self,
        outputs: int,
        rate_hz: float,
        log: EventLog,
        window_s: float = GUARD_WINDOW_S,
        pairs: list[tuple[int, int]] | None = None,
    ):
        self.window = max(5, math.ceil(window_s * rate_hz - 1e-9))
        self.pairs = [PairCheck(d, v, 1.0 / rate_hz, log) for d, v in (pairs or [])]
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
        moving = int(np.count_nonzero(changed))
        for i in range(len(y)):
            others_moving = moving - int(changed[i]) > 0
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
                        self._flag(
                            t, i, "stuck", f"holds {y[i]:.6g} for {self.same[i]} samples while other outputs move"
                        )
        self.last = np.where(finite, y, self.last)
        for pair in self.pairs:
            pair.update(
                t,
                float(y[pair.disp]),
                float(y[pair.vel]),
                pair.disp not in self.flagged and pair.vel not in self.flagged,
            )
        if not self.flagged and bool(np.all(finite)):
            return y
        return np.where(finite & (self.mask > 0), y, 0.0)

    def _flag(self, t: float, i: int, state: str, reason: str) -> None:
        if i in self.flagged:
            return
        self.flagged[i] = state
        self.mask[i] = 0.0
        self.history.append((t, self.mask.copy()))
        self.log.write(
            "sensor_fault",
            t=t,
            output=i,
            state=state,
            reason=reason,
            action="output taken out of the loop (its column of G acts as 0)",
        )

    def _recover(self, t: float, i: int) -> None:
        state = self.flagged.pop(i)
        self.mask[i] = 1.0
        self.history.append((t, self.mask.copy()))
        self.log.write(
            "sensor_recovered",
            t=t,
            output=i,
            was=state,
            reason=f"{self.changing[i]} changing samples in a row",
            action="output back in the loop",
        )

    def mask_at(self, t: float) -> np.ndarray:
        """The mask in force at time ``t`` [s]."""
        current = self.history[0][1]
        for start, mask in self.history:
            if start <= t + 1e-12:
                current = mask
        return current


class PairCheck:
    """Analytic redundancy of a collocated displacement-velocity pair: the velocity is the derivative
    of the displacement, so over a window the two agree up to the ratio of their gains.

    Every sample, the displacement increment d[k] - d[k-1] and the trapezoid dt (v[k] + v[k-1]) / 2
    of the velocity pass the same causal first-order low-pass (corner ``PAIR_BAND_HZ``): filters
    commute with the derivative, the trapezoid's error (tan(w dt / 2) / (w dt / 2) - 1) is 0.05% at
    the first mode of the shipped beam at 200 Hz and 2% at the second, and the higher modes, where it
    is 19% and more, are filtered out.  Over each window of ``PAIR_WINDOW_S`` the
    least-squares ratio r (displacement gain over velocity gain) and the correlation are computed;
    a window whose correlation is below ``PAIR_MIN_CORRELATION`` (a quiet structure, noise) tells
    nothing.  Two informative windows in a row with r beyond ``PAIR_RATIO_LIMIT`` (or below its
    inverse) raise ``sensor_disagree``: one of the two has drifted, and the pair alone cannot say
    which, so both stay in the loop and the alarm is logged; two within the limit clear it.
    """

    def __init__(self, disp: int, vel: int, dt: float, log: EventLog):
        self.disp, self.vel, self.dt, self.log = disp, vel, dt, log
        self.window = max(5, math.ceil(PAIR_WINDOW_S / dt - 1e-9))
        self.alpha = math.exp(-2 * math.pi * PAIR_BAND_HZ * dt)
        self.prev: tuple[float, float] | None = None
        self.fa = self.fb = 0.0
        self.sab = self.saa = self.sbb = 0.0
        self.count = 0
        self.bad = self.good = 0
        self.alarm = False
        self.ratios: list[tuple[float, float, float]] = []  # (t, r, correlation) per window

    def update(self, t: float, d: float, v: float, usable: bool) -> None:
        if not usable or not (math.isfinite(d) and math.isfinite(v)):
            self.prev = None
            return
        if self.prev is not None:
            a = d - self.prev[0]
            b = 0.5 * self.dt * (v + self.prev[1])
            self.fa = self.alpha * self.fa + (1 - self.alpha) * a
            self.fb = self.alpha * self.fb + (1 - self.alpha) * b
            self.sab += self.fa * self.fb
            self.saa += self.fa * self.fa
            self.sbb += self.fb * self.fb
            self.count += 1
        self.prev = (d, v)
        if self.count >= self.window:
            self._judge(t)
            self.sab = self.saa = self.sbb = 0.0
            self.count = 0

    def _judge(self, t: float) -> None:
        if self.saa <= 0 or self.sbb <= 0:
            return
        corr = self.sab / math.sqrt(self.saa * self.sbb)
        r = self.sab / self.sbb
        self.ratios.append((t, r, corr))
        if corr < PAIR_MIN_CORRELATION:
            return
        if r > PAIR_RATIO_LIMIT or r < 1 / PAIR_RATIO_LIMIT:
            self.bad, self.good = self.bad + 1, 0
        else:
            self.bad, self.good = 0, self.good + 1
        if not self.alarm and self.bad >= 2:
            self.alarm = True
            self.log.write(
                "sensor_disagree",
                t=t,
                outputs=[self.disp, self.vel],
                ratio=r,
                correlation=corr,
                reason=f"displacement and velocity at one point disagree: gain ratio {r:.3g} (limit "
                f"{PAIR_RATIO_LIMIT:g}) in two windows of {PAIR_WINDOW_S:g} s",
                action="alarm; the pair cannot tell which sensor drifted, both stay in the loop",
            )
        elif self.alarm and self.good >= 2:
            self.alarm = False
            self.log.write(
                "sensor_agree",
                t=t,
                outputs=[self.disp, self.vel],
                ratio=r,
                correlation=corr,
                reason="the pair agrees again in two windows",
            )


def _sha256(path: Path) -> str | None:
    try:
        return hashlib.sha256(path.read_bytes()).hexdigest()
    except OSError:
        return None


class ActuatorCheck:
    """Applied against commanded actuator forces, sample by sample (see the module doc).

    Parameters
    ----------
    actuators : int
        Number of actuators (columns of B).
    rate_hz : float
        Controller sample rate [Hz].
    log : EventLog
        Where ``actuator_limited`` and ``actuator_recovered`` events go.
    unit : str
        The actuators' unit in the events' reasons: "N" (forces) or "N m" (moment-rate patches).
    """

    def __init__(self, actuators: int, rate_hz: float, log: EventLog, unit: str = "N"):
        self.log, self.unit = log, unit
        self.quiet = max(1, math.ceil(ACTUATOR_QUIET_S * rate_hz - 1e-9))
        self.limited: dict[int, list[float]] = {}  # actuator -> [clipped samples, peak command, since]
        self.calm = np.zeros(actuators, int)

    def check(self, t: float, commanded: np.ndarray, applied: np.ndarray) -> None:
        """Judge one sample: ``commanded`` and measured ``applied`` forces [N] (moments [N m])."""
        short = np.abs(applied) < np.abs(commanded) * (1.0 - ACTUATOR_TOLERANCE)
        for i in range(len(commanded)):
            if short[i]:
                self.calm[i] = 0
                held = self.limited.get(i)
                if held is None:
                    self.limited[i] = [1, abs(float(commanded[i])), t]
                    self.log.write(
                        "actuator_limited",
                        t=t,
                        actuator=i,
                        commanded=float(commanded[i]),
                        applied=float(applied[i]),
                        reason=f"applied {abs(float(applied[i])):.3g} of the {abs(float(commanded[i])):.3g} "
                        f"{self.unit} commanded",
                        action="gain kept: the loop cannot raise the actuator's limit",
                    )
                else:
                    held[0] += 1
                    held[1] = max(held[1], abs(float(commanded[i])))
            elif i in self.limited:
                self.calm[i] += 1
                if self.calm[i] >= self.quiet:
                    clipped, peak, since = self.limited.pop(i)
                    self.log.write(
                        "actuator_recovered",
                        t=t,
                        actuator=i,
                        clipped_samples=int(clipped),
                        peak_commanded=peak,
                        since=since,
                        reason=f"{self.calm[i]} samples applied as commanded",
                    )

    def finish(self, t: float) -> None:
        """At the end of a run: an actuator still limited gets its summary (``actuator_limited_end``)."""
        for i, (clipped, peak, since) in sorted(self.limited.items()):
            self.log.write(
                "actuator_limited_end",
                t=t,
                actuator=i,
                clipped_samples=int(clipped),
                peak_commanded=peak,
                since=since,
                reason="still limited at the end of the run",
            )
        self.limited.clear()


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
        self.log.write(
            "knowledge_changed",
            t=t,
            file=self.path.name,
            loaded_sha256=(self.loaded or "")[:16],
            new_sha256=(sha or "")[:16],
            valid=valid,
            error=error,
            action="kept the knowledge loaded at the start of the run; the file as edited applies from the next run",
        )


#: The divergence watch: growth factor of both signals of a displacement-velocity pair over its
#: window, and the window as a fraction of the period of the first elastic mode of the model in use.
DIVERGENCE_FACTOR = 4.0
DIVERGENCE_WINDOW_PERIODS = 0.125


class DivergenceWatch:
    """A collocated displacement-velocity pair running away from rest: the loop's feedback is
    switched off before a real unstable pole carries the structure away.

    A real closed-loop pole s = sigma > 0 (a softening displacement feedback on a form whose
    stiffness no longer holds it, a joint released) drives every signal as e^(sigma t): the
    displacement w and the velocity v = sigma w keep one sign together and both grow.  Nothing
    a stable loop does looks like that for long: after a knock the velocity jumps and then
    falls while the displacement rises (a quarter period), an oscillation turns the sign of
    w v every quarter period, and a drift after a knock has a falling velocity.  The watch
    trips when w and v of one pair have kept one common sign, with neither |w| nor |v| falling
    from one sample to the next, for at least ``window`` samples (an eighth of the first
    elastic period of the model in use) and both have grown to ``DIVERGENCE_FACTOR`` times
    their recent peak (a peak-hold envelope decaying over the first elastic period) since
    that run began: a forced transient of a stable loop does not outgrow its own vibration.  For one lightly damped mode |w| and |v| never grow together (w v > 0
    and v a = -omega^2 w v < 0), so a stable loop meets the test only where several modes
    beat; a divergence at sigma meets it ln 4 / sigma after it starts, or after the window.
    """

    def __init__(self, pairs: list[tuple[int, int]], dt: float, log: EventLog, factor: float = DIVERGENCE_FACTOR):
        self.pairs, self.dt, self.log, self.factor = list(pairs), dt, log, factor
        self.window = 0
        self._decay = 0.0
        self._reset()

    def _reset(self) -> None:
        # Per pair: the samples of the current run (one common sign, |w| and |v| not falling),
        # the last sample, the level the run has to grow from, and a peak-hold envelope of |w|
        # and |v| decaying with the first elastic period (the recent vibration level).
        self._run = [0] * len(self.pairs)
        self._last = [(0.0, 0.0)] * len(self.pairs)
        self._start = [(0.0, 0.0)] * len(self.pairs)
        self._envelope = [(0.0, 0.0)] * len(self.pairs)

    def arm(self, first_elastic_omega: float | None) -> None:
        """Watch the loop of a gain for a model whose first elastic mode is ``first_elastic_omega``
        [rad/s]; None (no gain, feedback off): nothing to watch."""
        if first_elastic_omega is None or not self.pairs or not first_elastic_omega > 0:
            self.window = 0
        else:
            period = 2 * math.pi / first_elastic_omega
            self.window = max(4, int(round(DIVERGENCE_WINDOW_PERIODS * period / self.dt)))
            self._decay = math.exp(-self.dt / period)
        self._reset()

    def runaway(self, t: float, y: np.ndarray) -> int | None:
        """The pair index that runs away at this sample (logged once; the watch then disarms), else None."""
        if not self.window:
            return None
        for index, (d, v) in enumerate(self.pairs):
            w_now, v_now = float(y[d]), float(y[v])
            w_last, v_last = self._last[index]
            self._last[index] = (w_now, v_now)
            ew, ev = self._envelope[index]
            self._envelope[index] = (max(abs(w_now), ew * self._decay), max(abs(v_now), ev * self._decay))
            if w_now * v_now > 0 and w_now * w_last > 0 and abs(w_now) >= abs(w_last) and abs(v_now) >= abs(v_last):
                self._run[index] += 1
            else:
                # The run starts here, and has to grow beyond the vibration the pair has just had.
                self._run[index] = 0
                self._start[index] = (max(abs(w_now), ew), max(abs(v_now), ev))
                continue
            w0, v0 = self._start[index]
            if self._run[index] < self.window or not (w0 > 0 and v0 > 0):
                continue
            if abs(w_now) >= self.factor * abs(w0) and abs(v_now) >= self.factor * abs(v0):
                span = self._run[index] * self.dt
                rate = math.log(abs(w_now) / w0) / span
                self.log.write(
                    "feedback_off",
                    t=t,
                    pair=index,
                    displacement=w_now,
                    velocity=v_now,
                    growth_rate=rate,
                    run_s=span,
                    reason=f"displacement and velocity of pair {index} grew together to "
                    f"{abs(w_now) / w0:.3g} and {abs(v_now) / v0:.3g} times their recent peaks "
                    f"in {span:.3g} s "
                    f"with one sign (a real unstable pole, about {rate:.3g} 1/s): feedback "
                    "switched off",
                )
                self.window = 0
                return index
        return None
