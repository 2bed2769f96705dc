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

import numpy as np

from cmr_kb.control.analysis import loop_modes
from cmr_kb.control.output_feedback import OutputFeedbackResult, output_feedback
from cmr_kb.control.statespace import ModalStateSpace
from cmr_kb.errors import DesignError

__all__ = ["TARGET_DAMPING", "R_SEARCH_DECADES", "ControlWeightChoice", "choose_control_weight",
           "first_mode_damping"]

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
            return (f"auto: the largest r whose closed loop damps the first mode to >= {self.target:g} "
                    f"(design model: {self.first_mode_damping:.4f})")
        return (f"auto: target first-mode damping {self.target:g} NOT reached for r >= "
                f"1e{R_SEARCH_DECADES[-1]}; best {self.first_mode_damping:.4f}")


def first_mode_damping(design: ModalStateSpace, G: np.ndarray) -> float:
    """Damping ratio of the closed-loop pole nearest the first elastic open-loop mode."""
    w1 = float(design.omega[design.omega > 0][0])
    s1 = complex(-design.zeta[design.omega > 0][0] * w1, w1 * np.sqrt(1 - design.zeta[design.omega > 0][0] ** 2))
    poles = loop_modes(design.A - design.B @ G @ design.C).poles
    nearest = min(poles, key=lambda p: abs(complex(p.re, p.im) - s1))
    return nearest.damping


def choose_control_weight(design: ModalStateSpace, Q: np.ndarray, target: float = TARGET_DAMPING,
                          G0: np.ndarray | None = None) -> ControlWeightChoice:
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
    if not 0 < target < 1:
        raise DesignError(f"target damping must be in (0, 1), not {target!r}")
    if not np.any(design.omega > 0):
        raise DesignError("the design model has no elastic mode to aim the control weight at")
    m = design.B.shape[1]
    count = 0

    def solve(log_r: float, G_start: np.ndarray | None) -> tuple[tuple[OutputFeedbackResult, float], np.ndarray]:
        # Any stabilizing gain is a valid warm start at any r: pass the last one on.
        nonlocal count
        count += 1
        fb = output_feedback(design.A, design.B, design.C, Q, 10.0**log_r * np.eye(m), G0=G_start)
        return (fb, first_mode_damping(design, fb.G)), fb.G

    # Decades from r = 1 (the old default) outward: up while the target is met,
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
