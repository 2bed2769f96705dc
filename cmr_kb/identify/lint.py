"""Lint of a model space: the checks the paper says a good knowledge base needs.

- **Ordering** (Eqs. 22-24): best-first must find every model from its own
  response (the recovery check; an error where it does not), and in a well-ordered tree the
  separations Delta h between the models of a branch shrink level by level: the
  largest on level k + 1 is no greater than the smallest on level k (Eq. 23,
  a sufficient condition; a warning where it fails).
- **Distinct responses**: R must be chosen so that the model responses are
  distinct at the sensors.  A pair the model evaluation J cannot separate (J
  within epsilon both ways) is an error; a pair whose first NM frequencies
  coincide, so that only the mode shapes at the sensors tell them apart, is a
  warning, since a packet without shapes cannot.  Each says what would separate
  the pair: a mode beyond NM whose frequencies differ, or a sensor position
  where the shapes differ most.
- **Epsilon** against half the least separation (Eq. 26): an error when larger.
- The inheritance memory figures (Eqs. 6 and 7) and the level of abstraction of
  each frame (Eq. 3), for information.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from itertools import combinations
from typing import Any

import numpy as np

from cmr_kb.identify.evaluator import ModelEvaluator
from cmr_kb.identify.ordering import check_ordering
from cmr_kb.kb.frames import KnowledgeBase
from cmr_kb.kb.net import DiscriminationNet
from cmr_kb.modal.packet import ModalPacket
from cmr_kb.structures.modal import ModalResponse, modal_response
from cmr_kb.structures.spec import spec_for_frame

__all__ = ["SEVERITIES", "Finding", "LevelSeparation", "LintReport", "lint_knowledge", "shared_frequency_equation"]

#: Finding severities, most severe first.
SEVERITIES = ("error", "warning", "info")

#: Relative frequency difference below which two modes count as coinciding.
COINCIDENT_FREQUENCY = 0.01

#: Points of the grid on which shapes are compared to suggest a sensor position.
_GRID_POINTS = 81


@dataclass(frozen=True)
class Finding:
    """One result of the lint.

    Attributes
    ----------
    severity : {"error", "warning", "info"}
    check : str
        ``ordering``, ``level-separation``, ``distinct``, ``epsilon``,
        ``inheritance`` or ``abstraction``.
    models : tuple of str
        The models concerned (empty for a finding about the whole space).
    message : str
        What was found, with its numbers.
    remedy : str
        What would fix it ("" when nothing needs fixing).
    """

    severity: str
    check: str
    models: tuple[str, ...]
    message: str
    remedy: str = ""

    def to_dict(self) -> dict[str, Any]:
        return {
            "severity": self.severity,
            "check": self.check,
            "models": list(self.models),
            "message": self.message,
            "remedy": self.remedy,
        }


@dataclass(frozen=True)
class LevelSeparation:
    """Delta h of Eq. (22) between the models of each branch on one level.

    ``smallest`` and ``largest`` are over pairs of models with the same parent
    (a model counts among its own children, as in the search).
    """

    level: int
    pairs: int
    smallest: float
    smallest_pair: tuple[str, str]
    largest: float
    largest_pair: tuple[str, str]


@dataclass(frozen=True)
class LintReport:
    """Every finding, and the per-level separation table."""

    findings: tuple[Finding, ...]
    levels: tuple[LevelSeparation, ...]
    epsilon: float
    least_separation: float
    models: int
    frames_la: dict[str, int] = field(default_factory=dict)

    @property
    def errors(self) -> int:
        return sum(f.severity == "error" for f in self.findings)

    @property
    def warnings(self) -> int:
        return sum(f.severity == "warning" for f in self.findings)

    def text(self) -> str:
        """The readable form (``kb lint``): the separations per level, then each finding."""
        lines = [
            "separation between the models of each branch, Delta h (J, Eq. 22); "
            "Eq. 23 wants each level's largest <= the smallest above it",
            f"{'level':>5} {'pairs':>5} {'smallest':>9}  {'pair':<24} {'largest':>9}  {'pair':<24}",
        ]
        for s in self.levels:
            lines.append(
                f"{s.level:>5} {s.pairs:>5} {s.smallest:>9.3g}  {' vs '.join(s.smallest_pair):<24} "
                f"{s.largest:>9.3g}  {' vs '.join(s.largest_pair):<24}"
            )
        for f in self.findings:
            lines.append(f"{f.severity}: [{f.check}] {f.message}")
            if f.remedy:
                lines.append(f"    {f.remedy}")
        lines.append(f"{self.errors} errors, {self.warnings} warnings")
        return "\n".join(lines)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready form (``kb lint --json``)."""
        return {
            "models": self.models,
            "epsilon": self.epsilon,
            "least_separation": self.least_separation,
            "errors": self.errors,
            "warnings": self.warnings,
            "levels": [
                {
                    "level": s.level,
                    "pairs": s.pairs,
                    "smallest": s.smallest,
                    "smallest_pair": list(s.smallest_pair),
                    "largest": s.largest,
                    "largest_pair": list(s.largest_pair),
                }
                for s in self.levels
            ],
            "level_of_abstraction": self.frames_la,
            "findings": [f.to_dict() for f in self.findings],
        }


class _Responses:
    """Each model's response at the knowledge base's sensors, and J between models."""

    def __init__(self, kb: KnowledgeBase):
        self.kb = kb
        self.count = kb.header.modes + kb.header.pairing_slack
        self._evaluators: dict[str, ModelEvaluator] = {}

    def response(self, name: str, sensors_x: tuple[float, ...] | None = None) -> ModalResponse:
        return modal_response(spec_for_frame(self.kb, name), self.count, sensors_x)

    def J(self, measured: str, model: str) -> float:
        """J of ``model`` against ``measured``'s own noise-free response."""
        if measured not in self._evaluators:
            r = self.response(measured)
            nm = self.kb.header.modes
            packet = ModalPacket.from_response(r.omega[:nm], r.shapes[:nm], r.sensors_x)
            self._evaluators[measured] = ModelEvaluator.for_knowledge(self.kb, packet)
        return self._evaluators[measured].J(model)

    def separation(self, a: str, b: str) -> float:
        """Delta h between two models: the lesser J of each against the other's response."""
        return min(self.J(a, b), self.J(b, a))


def _what_separates(res: _Responses, a: str, b: str) -> str:
    """A mode beyond NM whose frequencies differ, or where a sensor would see the shapes differ."""
    nm = res.kb.header.modes
    ra, rb = res.response(a), res.response(b)
    hints = []
    for j in range(nm, min(len(ra.omega), len(rb.omega))):
        rel = abs(ra.omega[j] - rb.omega[j]) / max(ra.omega[j], rb.omega[j])
        if rel > COINCIDENT_FREQUENCY:
            hints.append(f"mode {j + 1} (beyond NM = {nm}) differs by {100 * rel:.1f}% in frequency")
            break
    length = min(res.kb.slot_values(a)["length"], res.kb.slot_values(b)["length"])
    grid = tuple(float(x) for x in np.linspace(0.0, length, _GRID_POINTS))
    ga, gb = res.response(a, grid).shapes[:nm], res.response(b, grid).shapes[:nm]
    best_x, best_gap = None, 0.0
    for sa, sb in zip(ga, gb):
        sa = sa / (np.linalg.norm(sa) or 1.0)
        sb = sb / (np.linalg.norm(sb) or 1.0)
        sb = sb if sa @ sb >= 0 else -sb
        gap = np.abs(sa - sb)
        i = int(np.argmax(gap))
        if gap[i] > best_gap:
            best_x, best_gap = grid[i], float(gap[i])
    if best_x is not None and best_gap > 0.05:
        hints.append(
            f"sensors that see the shapes where they differ most, near x = {best_x:.2f} m "
            f"(unit-norm shapes {best_gap:.2f} apart)"
        )
    return "; ".join(hints) or "nothing within the first modes: the two models are alike; merge or drop one"


#: End conditions (left, right) whose elastic frequency equations coincide for a uniform beam
#: (Blevins, Formulas for Natural Frequency and Mode Shape, Table 8-1): any two of one class.
#: A pinned-free beam's rigid-body mode comes on top of its elastic ones.
_SHARED_EQUATIONS: tuple[tuple[frozenset[tuple[str, str]], str], ...] = (
    (frozenset({("clamped", "clamped"), ("free", "free")}), "cos(bL) cosh(bL) = 1"),
    (
        frozenset({("clamped", "pinned"), ("pinned", "clamped"), ("free", "pinned"), ("pinned", "free")}),
        "tan(bL) = tanh(bL)",
    ),
)

#: Relative mismatch of kr L / EI against 1 / mu within which the tip-mass dual is named.
_DUAL_TOLERANCE = 0.01


def _plain_beam(slots: dict[str, Any]) -> bool:
    """A uniform beam with nothing on it but what the known pairs allow."""
    return not any(slots.get(k) for k in ("masses", "supports", "EI_zones", "rhoA_zones", "tip_inertia"))


def _root_rotational_spring(slots: dict[str, Any]) -> float | None:
    """kr [N m/rad] of a pinned root held by a rotational spring alone (free tip), else None."""
    if slots.get("left") != "pinned" or slots.get("right", "free") != "free" or slots.get("tip_mass"):
        return None
    springs = slots.get("springs") or []
    if len(springs) != 1 or springs[0]["x"] != 0.0 or springs[0].get("k", 0.0) or not springs[0].get("kr"):
        return None
    return float(springs[0]["kr"])


def shared_frequency_equation(kb: KnowledgeBase, a: str, b: str) -> str:
    """Why two models share their (elastic) frequencies, when they are a known case; else "".

    The known cases: end conditions whose frequency equations coincide (clamped-clamped and
    free-free; clamped-pinned and free-pinned; pinned-free and clamped-pinned), and a
    cantilever with tip-mass ratio mu = m / (rhoA L) against a pinned root held by a
    rotational spring kr with a free tip: both have 1 + cos(bL) cosh(bL) +
    mu bL (cos(bL) sinh(bL) - sin(bL) cosh(bL)) = 0 when kr L / EI = 1 / mu.
    """
    sa, sb = kb.slot_values(a), kb.slot_values(b)
    if any(sa.get(k) != sb.get(k) for k in ("length", "EI", "rhoA")) or not (_plain_beam(sa) and _plain_beam(sb)):
        return ""
    ends = {(sa.get("left", "free"), sa.get("right", "free")), (sb.get("left", "free"), sb.get("right", "free"))}
    if not (sa.get("tip_mass") or sb.get("tip_mass") or sa.get("springs") or sb.get("springs")):
        for group, equation in _SHARED_EQUATIONS:
            if len(ends) == 2 and ends <= group:
                return f"the frequency equations coincide: {equation}"
    for mass, spring in ((sa, sb), (sb, sa)):
        kr = _root_rotational_spring(spring)
        m = mass.get("tip_mass")
        if (
            kr is None
            or not m
            or mass.get("left") != "clamped"
            or mass.get("right", "free") != "free"
            or mass.get("springs")
        ):
            continue
        L, EI, rhoA = mass["length"], mass["EI"], mass["rhoA"]
        mu, K = m / (rhoA * L), kr * L / EI
        if abs(mu * K - 1.0) <= _DUAL_TOLERANCE:
            return (
                f"the frequency equations coincide: a cantilever with tip-mass ratio mu = {mu:.4g} and a "
                f"pinned root with a rotational spring kr L / EI = {K:.4g} = 1 / mu share "
                f"1 + cos(bL) cosh(bL) + mu bL (cos(bL) sinh(bL) - sin(bL) cosh(bL)) = 0"
            )
    return ""


def _level_separations(net: DiscriminationNet, res: _Responses) -> list[LevelSeparation]:
    rows = []
    for level in range(1, net.depth + 1):
        pairs = []
        for parent in [net.root, *net.models]:
            group = [c for c in net.children(parent) if net.level(c) == level]
            if parent != net.root and group:
                group.append(parent)
            pairs += [(res.separation(a, b), (a, b)) for a, b in combinations(group, 2)]
        if pairs:
            small, large = min(pairs), max(pairs)
            rows.append(LevelSeparation(level, len(pairs), small[0], small[1], large[0], large[1]))
    return rows


def lint_knowledge(kb: KnowledgeBase, net: DiscriminationNet | None = None) -> LintReport:
    """Run every check on a knowledge base (``cmr-kb kb lint``).

    Costs J of every ordered pair of models (N^2 evaluations) and one
    best-first walk per model.
    """
    net = net or DiscriminationNet.from_knowledge(kb)
    res = _Responses(kb)
    eps = kb.header.epsilon
    findings: list[Finding] = []

    ordering = check_ordering(kb, net=net)
    for row in ordering.rows:
        if not row.ok:
            findings.append(
                Finding(
                    "error",
                    "ordering",
                    (row.model, row.rival),
                    f"best-first search on {row.model}'s own response ends on {row.found} "
                    f"(least margin {row.margin:.3g} against {row.rival})",
                    "reorder the characteristics, or move the model to the branch it resembles",
                )
            )

    levels = _level_separations(net, res)
    verdict = (
        "best-first still finds every model from its own response"
        if ordering.recovers_every_model
        else "best-first misses the models named above"
    )
    for upper, lower in zip(levels, levels[1:]):
        if lower.largest > upper.smallest:
            findings.append(
                Finding(
                    "warning",
                    "level-separation",
                    (*lower.largest_pair, *upper.smallest_pair),
                    f"Eq. 23 does not hold: the largest separation on level {lower.level} "
                    f"({lower.largest:.3g}, {' vs '.join(lower.largest_pair)}) exceeds the smallest on level "
                    f"{upper.level} ({upper.smallest:.3g}, {' vs '.join(upper.smallest_pair)}); the condition is "
                    f"sufficient, not necessary: {verdict}",
                )
            )

    nm = kb.header.modes
    for a, b in combinations(net.models, 2):
        ra, rb = res.response(a), res.response(b)
        n = min(nm, len(ra.omega), len(rb.omega))
        rel = np.abs(ra.omega[:n] - rb.omega[:n]) / np.maximum(ra.omega[:n], rb.omega[:n])
        sep = res.separation(a, b)
        reason = shared_frequency_equation(kb, a, b)
        because = f"; {reason}" if reason else ""
        if sep <= eps:
            findings.append(
                Finding(
                    "error",
                    "distinct",
                    (a, b),
                    f"the sensors cannot separate {a} and {b}: J = {sep:.3g} <= epsilon = {eps:g} "
                    f"(frequencies within {100 * rel.max():.2f}%{because})",
                    "would separate them: " + _what_separates(res, a, b),
                )
            )
        elif rel.max() <= COINCIDENT_FREQUENCY:
            findings.append(
                Finding(
                    "warning",
                    "distinct",
                    (a, b),
                    f"{a} and {b} share their first {n} elastic frequencies (within {100 * rel.max():.2f}%): only "
                    f"the mode shapes at the sensors separate them (J = {sep:.3g}{because}); a packet without shapes "
                    "cannot",
                    "keep mode shapes in every packet; " + _what_separates(res, a, b),
                )
            )

    least = ordering.least_separation
    if not ordering.epsilon_ok:
        findings.append(
            Finding(
                "error",
                "epsilon",
                (),
                f"epsilon = {eps:g} exceeds half the least separation ({least:.3g} / 2, Eq. 26): "
                "a match may be the wrong model",
                f"set epsilon <= {least / 2:.3g}",
            )
        )
    else:
        findings.append(
            Finding("info", "epsilon", (), f"epsilon = {eps:g} <= half the least separation ({least:.3g} / 2, Eq. 26)")
        )
    count = kb.inheritance_count()
    findings.append(
        Finding(
            "info",
            "inheritance",
            (),
            f"{count.without_inheritance} slot values stored without inheritance (Eq. 6), "
            f"{count.with_inheritance} with (Eq. 7): {100 * count.saved_fraction:.0f}% saved",
        )
    )
    la = {r.name: r.level_of_abstraction for r in net.summary()}
    findings.append(
        Finding(
            "info", "abstraction", (), "level of abstraction (Eq. 3): " + ", ".join(f"{k} {v}" for k, v in la.items())
        )
    )
    findings.sort(key=lambda f: SEVERITIES.index(f.severity))
    return LintReport(tuple(findings), tuple(levels), eps, least, net.models_in_space, la)
