"""A cheap admissible A* bound for families that differ by added masses and springs.

The exact bound of :meth:`cmr_kb.identify.ModelEvaluator.lower_bound` needs the
response of every model below a node (its :class:`SubtreeSpread`): a cold A*
over a 1,099-model finite-element space solved every model (0.83 s against
best-first's 14 ms).  This module bounds a branch with two solves instead.

Rayleigh's monotonicity theorem: for K phi = lambda M phi with K, M symmetric
and M positive definite, the i-th eigenvalue lambda_i(K, M) does not decrease
when K grows and does not increase when M grows (both in the positive
semi-definite order), by the Courant-Fischer min-max characterisation,

    lambda_i = min over i-dimensional subspaces S of max over q in S of q'Kq / q'Mq.

A tip mass m adds m e_w e_w' to M and a tip inertia J adds J e_theta e_theta';
an end spring of stiffness k adds k e e' to K.  So when every model below a
node shares the node's beam, ends, supports, point masses and grounded springs
and differs only in those slots, each descendant's i-th frequency lies between
that of the *heavy-soft* extreme (largest masses, softest springs of the
family) and the *light-stiff* one (smallest masses, stiffest springs), which
need not be models of the file.  When both extremes have the same number of
rigid-body modes, every model between them has that number too (their elastic
mode j is the same eigenvalue index), so the bracket holds mode by mode for
the elastic frequencies that J pairs.

J >= its frequency terms alone (the shape terms b (1 - MAC) are >= 0), so the
least-cost alignment of the per-pair frequency gaps to the bracket is a lower
bound on J over the branch (:func:`cmr_kb.identify.heuristic.lower_bound_j`
with the shape spread set to a right angle, which makes every shape term 0).
"""

from __future__ import annotations

from dataclasses import dataclass, fields, replace
from typing import Any, Collection, Iterable, Mapping

import numpy as np

from cmr_kb.structures.spec import BeamSpec

__all__ = ["MASS_SLOTS", "SPRING_SLOTS", "RayleighBracket", "rayleigh_bracket", "bracket_spread_ratios"]

#: Slots that add to the mass matrix (a larger value lowers every eigenvalue).
MASS_SLOTS = ("tip_mass", "tip_inertia")
#: End-spring slots, per end: they add to the stiffness matrix only when that end is "spring".
SPRING_SLOTS = {"left": ("left_k", "left_kr"), "right": ("right_k", "right_kr")}
#: Slots that do not enter K or M, so family members may differ in them freely.
_NOT_IN_MATRICES = ("damping_ratio", "sensors_x", "actuators_x", "excitation_x")
#: The relative width added on each side of the bracket: the extremes are solved to
#: about 1e-13 relative (mass-normalised eigh on 20-160 elements); the margin keeps a
#: descendant's own round-off from stepping outside its family's bracket.
BRACKET_MARGIN = 1e-9


@dataclass(frozen=True)
class RayleighBracket:
    """The two extreme models of a family: every member's i-th eigenvalue lies between theirs.

    Attributes
    ----------
    heavy_soft : BeamSpec
        Largest tip mass and inertia, softest end springs of the family.
    light_stiff : BeamSpec
        Smallest tip mass and inertia, stiffest end springs.
    """

    heavy_soft: BeamSpec
    light_stiff: BeamSpec


def rayleigh_bracket(
    base: BeamSpec, set_below: Iterable[Mapping[str, Any]], overridden: Collection[str] = ()
) -> RayleighBracket | None:
    """The extremes of a family, or None when Rayleigh's theorem does not apply to it.

    Parameters
    ----------
    base : BeamSpec
        The spec of the family's own model (the search node), parameter set applied.
    set_below : iterable of mapping
        The slots each frame below it sets itself (:attr:`cmr_kb.kb.frames.Frame.slots`).
        A model's effective value of a slot is the one the nearest frame on its
        ``is_a`` path sets, or ``base``'s, so the values the family takes are
        exactly ``base``'s and those set below.
    overridden : collection of str
        Slots the parameter set replaces in every model (they do not vary).

    Returns
    -------
    RayleighBracket or None
        None when a frame below sets a slot that builds K or M other than tip
        mass, tip inertia and the springs of an end that is "spring" (an end
        condition, EI, a support, a point mass): the caller uses the exact bound.
    """
    allowed = set(MASS_SLOTS) | set(_NOT_IN_MATRICES)
    for end, slots in SPRING_SLOTS.items():
        if getattr(base, end) == "spring":
            allowed |= set(slots)
    in_spec = {f.name for f in fields(BeamSpec)}
    values: dict[str, list[float]] = {}
    for own in set_below:
        for slot, value in own.items():
            if slot not in in_spec or slot in overridden or slot in _NOT_IN_MATRICES:
                continue  # not a slot of the beam (doc, is_a), or the same in every model
            if slot not in allowed:
                return None
            values.setdefault(slot, []).append(float(value))
    heavy: dict[str, Any] = {}
    light: dict[str, Any] = {}
    for slot, found in values.items():
        found.append(float(getattr(base, slot)))
        if min(found) < 0:
            return None  # a negative mass or spring is refused on load; no monotonicity without it
        if slot in MASS_SLOTS:
            heavy[slot], light[slot] = max(found), min(found)
        else:
            heavy[slot], light[slot] = min(found), max(found)
    return RayleighBracket(replace(base, **heavy), replace(base, **light))


def bracket_spread_ratios(
    reference_omega: np.ndarray, low_omega: np.ndarray, high_omega: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """``(ratio_low, ratio_high)`` of a :class:`SubtreeSpread` from the extremes' frequencies.

    Each is widened by :data:`BRACKET_MARGIN` and includes 1 (the reference
    model lies in its own family's bracket).
    """
    w = np.asarray(reference_omega, dtype=float)
    n = len(w)
    low = np.minimum(1.0, np.asarray(low_omega, dtype=float)[:n] / w) * (1 - BRACKET_MARGIN)
    high = np.maximum(1.0, np.asarray(high_omega, dtype=float)[:n] / w) * (1 + BRACKET_MARGIN)
    return low, high
