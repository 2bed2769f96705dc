"""The default control weight: the least-effort R = r I that damps the first mode to a target.

With R = I the optimal gain hardly damps the shipped beams (ClMass, zeta = 0.005,
inverse-eigenvalue Q: first mode 0.005 -> 0.006): R = I means nothing physical,
since J weighs plant energy [J] against squared moments [(N m)^2].  The default
instead searches r over decades from r = 1 (up while the target is met,
down while it is not), then bisects on log r, for the largest r
(the cheapest controller) whose closed loop on the design model damps the first
elastic mode to at least TARGET_DAMPING.  The closed-loop first-mode damping
grows monotonically as r falls on every shipped case, and saturates (0.089 for
ClMass with moment-rate sensing and inverse-eigenvalue Q, 0.455 with the
energy Q); where even the smallest r searched misses the target, the r with
the best first-mode damping is used and the choice says so.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from cmr_kb.control.analysis import loop_modes
from cmr_kb.control.output_feedback import OutputFeedbackResult, output_feedback
from cmr_kb.control.statespace import ModalStateSpace
from cmr_kb.errors import DesignError

__all__ = [
    "TARGET_DAMPING",
    "R_SEARCH_DECADES",
    "ControlWeightChoice",
    "choose_control_weight",
    "first_mode_damping",
    "SampledWeightChoice",
    "choose_sampled_control_weight",
    "MAX_SAMPLED_DESIGNS",
]

#: Closed-loop damping ratio of the first elastic mode the default r aims for (5 % of critical:
#: ten times the paper's structural 0.005, five times the shipped frames' 0.01).
TARGET_DAMPING = 0.05

#: Decades of r searched (r = 10^4 ... 10^-6), outward from r = 1.
R_SEARCH_DECADES = tuple(range(4, -7, -1))

#: Bisection steps on log10 r inside the decade that crosses the target (r to 10^(1/64), 3.7 %).
_BISECTIONS = 6


@dataclass(frozen=True)
class ControlWeightChoice:
    """The r the default picked and why.

    Attributes
    ----------
    r : float
        R = r I.
    target : float
        The first-mode damping ratio aimed for.
    reached : bool
        Whether the design model's closed loop reaches it at r.
    first_mode_damping : float
        The design model's closed-loop first elastic mode damping at r.
    designs : int
        Moerder-Calise solves the search took.
    feedback : OutputFeedbackResult
        The design at r (reused by the caller); its ``start`` says where the
        search's first gain came from (later solves warm-start from it).
    """

    r: float
    target: float
    reached: bool
    first_mode_damping: float
    designs: int
    feedback: OutputFeedbackResult

    def describe(self) -> str:
        if self.reached:
            return (
                f"auto: the largest r whose closed loop damps the first mode to >= {self.target:g} "
                f"(design model: {self.first_mode_damping:.4f})"
            )
        return (
            f"auto: target first-mode damping {self.target:g} NOT reached for r >= "
            f"1e{R_SEARCH_DECADES[-1]}; best {self.first_mode_damping:.4f}"
        )


def first_mode_damping(design: ModalStateSpace, G: np.ndarray) -> float:
    """Damping ratio of the closed-loop pole nearest the first elastic open-loop mode."""
    w1 = float(design.omega[design.omega > 0][0])
    s1 = complex(-design.zeta[design.omega > 0][0] * w1, w1 * np.sqrt(1 - design.zeta[design.omega > 0][0] ** 2))
    poles = loop_modes(design.A - design.B @ G @ design.C).poles
    nearest = min(poles, key=lambda p: abs(complex(p.re, p.im) - s1))
    return nearest.damping


def _check_target(design: ModalStateSpace, target: float) -> None:
    if not 0 < target < 1:
        raise DesignError(f"target damping must be in (0, 1), not {target!r}")
    if not np.any(design.omega > 0):
        raise DesignError("the design model has no elastic mode to aim the control weight at")


def choose_control_weight(
    design: ModalStateSpace, Q: np.ndarray, target: float = TARGET_DAMPING, G0: np.ndarray | None = None
) -> ControlWeightChoice:
    """Search r for the default R = r I (see the module docstring).

    Parameters
    ----------
    design : ModalStateSpace
        The design model.
    Q : ndarray
        The state weight.
    target : float
        First-mode closed-loop damping ratio to reach, in (0, 1).
    G0 : ndarray, optional
        A stabilizing warm start for the first solve.

    Raises
    ------
    DesignError
        ``target`` outside (0, 1), or the model has no elastic mode.
    """
    _check_target(design, target)
    m = design.B.shape[1]
    count = 0

    def solve(log_r: float, G_start: np.ndarray | None) -> tuple[tuple[OutputFeedbackResult, float], np.ndarray]:
        # Any stabilizing gain is a valid warm start at any r: pass the last one on.
        nonlocal count
        count += 1
        fb = output_feedback(design.A, design.B, design.C, Q, 10.0**log_r * np.eye(m), G0=G_start)
        return (fb, first_mode_damping(design, fb.G)), fb.G

    # Decades from r = 1 (R = I) outward: up while the target is met,
    # down while it is not; the decade that crosses it is then bisected.
    first, G = solve(0.0, G0)
    first_start = first[0].start
    best = (0.0, *first)
    step = 1 if first[1] >= target else -1
    prev = (0.0, *first)
    log_r = 0
    while R_SEARCH_DECADES[-1] <= log_r + step <= R_SEARCH_DECADES[0]:
        log_r += step
        (fb, zeta1), G = solve(float(log_r), G)
        here = (float(log_r), fb, zeta1)
        if zeta1 > best[2]:
            best = here
        if (zeta1 >= target) != (prev[2] >= target):
            lo, hi = (here, prev) if zeta1 >= target else (prev, here)  # lo reaches the target, hi does not
            for _ in range(_BISECTIONS):
                mid = (lo[0] + hi[0]) / 2
                (fb_mid, z_mid), _ = solve(mid, lo[1].G)
                if z_mid >= target:
                    lo = (mid, fb_mid, z_mid)
                else:
                    hi = (mid, fb_mid, z_mid)
            return ControlWeightChoice(10.0 ** lo[0], target, True, lo[2], count, replace(lo[1], start=first_start))
        prev = here
    if prev[2] >= target:  # met even at the largest r searched
        return ControlWeightChoice(10.0 ** prev[0], target, True, prev[2], count, replace(prev[1], start=first_start))
    return ControlWeightChoice(10.0 ** best[0], target, False, best[2], count, replace(best[1], start=first_start))


#: Most Moerder-Calise solves one sampled r search may take.
MAX_SAMPLED_DESIGNS = 30


@dataclass(frozen=True)
class SampledWeightChoice(ControlWeightChoice):
    """The r the sampled-data default picked, and the evaluation that decided it.

    Attributes
    ----------
    r, target, reached, designs, feedback :
        As for :class:`ControlWeightChoice`; ``first_mode_damping`` is on the
        sampled, delayed evaluation model (all modes of the design mesh).
    margins_met : bool
        Whether the gain at r has the margins of :data:`cmr_kb.control.margins.MARGIN_GOALS`.
    limited_by : str
        "target" (the largest r reaching the target), "margins" (the target needs more
        authority than the margins allow: the smallest r that keeps them), or
        "unstable" (no r searched keeps the margins; the largest r is used), or "floor" (the
        margins hold down to the smallest r searched and the target is still not reached).
    """

    margins_met: bool
    limited_by: str

    def describe(self) -> str:
        if self.limited_by == "target":
            return (
                f"auto: the largest r whose sampled loop on the evaluation model damps the first mode to "
                f">= {self.target:g} with the margins kept ({self.first_mode_damping:.4f})"
            )
        if self.limited_by == "margins":
            return (
                f"auto: target {self.target:g} NOT reached within the margins; the smallest r that keeps "
                f"them gives {self.first_mode_damping:.4f}"
            )
        if self.limited_by == "floor":
            return (
                f"auto: target {self.target:g} NOT reached down to r = 1e{R_SEARCH_DECADES[-1]} "
                f"(first-mode damping {self.first_mode_damping:.4f}); that r is used"
            )
        return (
            f"auto: no r from 1e{R_SEARCH_DECADES[-1]} to 1e{R_SEARCH_DECADES[0]} keeps the margins on the "
            f"evaluation model; r = 1e{R_SEARCH_DECADES[0]} (first-mode damping {self.first_mode_damping:.4f})"
        )


def choose_sampled_control_weight(
    design: ModalStateSpace,
    Q: np.ndarray,
    evaluation: ModalStateSpace,
    dt: float,
    delay: bool,
    target: float = TARGET_DAMPING,
    G0: np.ndarray | None = None,
    rolloff_pole: float = 0.0,
) -> SampledWeightChoice:
    """Search r for the sampled-data design: the largest r whose gain damps the first elastic mode of
    the evaluation model to ``target`` while keeping the margins.

    The search assumes what every shipped case shows: as r falls, the first-mode damping
    rises and the margins shrink.  It steps by decades outward from r = 1 to the decade
    where the deciding test flips, then bisects on log r (6 steps, r to 3.7 %); at most
    :data:`MAX_SAMPLED_DESIGNS` designs.

    Parameters
    ----------
    design : ModalStateSpace
        The design model.
    Q : ndarray
        The state weight.
    evaluation : ModalStateSpace
        The design mesh with all its modes (:func:`cmr_kb.control.margins.evaluation_model`).
    dt : float
        Sample time [s].
    delay : bool
        One sample of computation delay.
    target : float
        First-mode damping ratio to reach, in (0, 1).
    G0 : ndarray, optional
        Warm start.
    rolloff_pole : float
        The controller's roll-off filter pole (:mod:`cmr_kb.control.rolloff`; 0: none), in the
        design and in the evaluation.
    """
    from cmr_kb.control.margins import first_elastic_damping, meets_margins, sampled_loop_modes
    from cmr_kb.control.sampled import sampled_output_feedback

    _check_target(design, target)
    d = 1.0 if delay else 0.0
    count = 0
    cache: dict[float, tuple[OutputFeedbackResult, bool, float]] = {}
    last_G: list[np.ndarray | None] = [G0]

    def judge(log_r: float) -> tuple[OutputFeedbackResult, bool, float]:
        nonlocal count
        if log_r not in cache:
            count += 1
            fb, _ = sampled_output_feedback(design, Q, 10.0**log_r, dt, delay, G0=last_G[0], rolloff_pole=rolloff_pole)
            last_G[0] = fb.G
            ok = meets_margins(evaluation, fb.G, dt, d, rolloff_pole)
            zeta1 = first_elastic_damping(sampled_loop_modes(evaluation, fb.G, dt, d, rolloff_pole), evaluation)
            cache[log_r] = (fb, ok, zeta1)
        return cache[log_r]

    def good(log_r: float) -> bool:
        _, ok, zeta1 = judge(log_r)
        return ok and zeta1 >= target

    def bisect(holds: float, fails: float, test: Any) -> float:
        # test(holds) is true and test(fails) false; the end of the bracket where it holds, narrowed.
        a, b = holds, fails
        for _ in range(_BISECTIONS):
            if count >= MAX_SAMPLED_DESIGNS:
                break
            mid = (a + b) / 2
            if test(mid):
                a = mid
            else:
                b = mid
        return a

    def result(log_r: float, limited_by: str) -> SampledWeightChoice:
        fb, ok, zeta1 = judge(log_r)
        return SampledWeightChoice(10.0**log_r, target, ok and zeta1 >= target, zeta1, count, fb, ok, limited_by)

    top, bottom = float(R_SEARCH_DECADES[0]), float(R_SEARCH_DECADES[-1])

    def ok_at(log_r: float) -> bool:
        return judge(log_r)[1]

    log_r = 0.0
    if good(log_r):
        # Up while the target is still met; the largest r meeting it is between two decades.
        while log_r + 1 <= top and good(log_r + 1):
            log_r += 1
        if log_r + 1 > top:
            return result(log_r, "target")
        return result(bisect(log_r, log_r + 1, good), "target")
    if not ok_at(log_r):
        # Too much authority already: up until the margins hold.
        while log_r + 1 <= top and not ok_at(log_r + 1):
            log_r += 1
        if log_r + 1 > top:
            return result(top, "unstable")
        return result(bisect(log_r + 1, log_r, ok_at), "margins")
    # Margins kept, target not reached: down until it is, or the margins go.
    while log_r - 1 >= bottom:
        fb, ok, zeta1 = judge(log_r - 1)
        if not ok:
            edge = bisect(log_r, log_r - 1, ok_at)  # the most authority the margins allow
            if not good(edge):
                return result(edge, "margins")
            return result(bisect(edge, log_r, good), "target")
        if zeta1 >= target:
            return result(bisect(log_r - 1, log_r, good), "target")
        log_r -= 1
    return result(log_r, "floor")
