"""Parameter identification: the a priori parameter set of one model form, corrected to fit a packet.

The second half of the paper's identification (Sec. II; MCKID's role): with the
form (a frame) fixed, find the slot values theta that best reproduce the
measured modes.  Bounded nonlinear least squares
(``scipy.optimize.least_squares``, trust-region reflective) minimizes

    sum_i a e_i^2 + b |s_i|^2 + |z_i|^2 + w_reg |x - x_prior|^2

over the modes paired by the alignment of J, Eq. (56), where

- e_i = w_i / w~_i - w~_i / w_i is J's normalized squared-frequency error;
- s_i is the shape residual: (u_i - (u_i.v_i) v_i) for unit vectors u_i, v_i of
  the measured and model shapes, whose squared length is 1 - MAC (J's shape
  term), or, when the packet's shapes are mass-normalized (a driving-point
  sensor), (sign phi_i - phi~_i) / |phi~_i|, which also sees the mass scale;
- z_i = (zeta - zeta~_i) / zeta_ref when the damping ratio is identified;
- x are the parameters divided by their a priori values (or by the width of
  their absolute bounds when the prior is 0), and the Tikhonov term with weight
  ``w_reg`` (:data:`REGULARIZATION_WEIGHT`, 1e-4 by default: a 1% pull of the
  prior costs as much as a 0.005% error in one frequency, since e ~ 2 dw/w) keeps directions the data
  cannot see at the prior instead of letting them wander.

The Jacobian is analytic (:mod:`cmr_kb.identify.sensitivity`).  Every fit comes
with an identifiability report: rank and condition number of the data
Jacobian (columns scaled to relative changes), parameter pairs whose estimates
correlate beyond 0.95, and standard errors from the residual variance.  A
parameter in the numerical null space of the data Jacobian is flagged not
identifiable and gets no standard error.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Any, Mapping, Sequence, cast

import numpy as np
import scipy.optimize

from cmr_kb.errors import CmrKbError, ModelError, PacketError
from cmr_kb.identify.evaluator import ModelEvaluator
from cmr_kb.identify.heuristic import Evaluation, Weights, evaluate_j, mac
from cmr_kb.identify.sensitivity import modal_sensitivities
from cmr_kb.kb.frames import KnowledgeBase
from cmr_kb.kb.schema import IDENTIFIABLE_SLOTS, SLOT_UNITS, ParameterBounds
from cmr_kb.modal.packet import ModalPacket
from cmr_kb.structures.modal import modal_response
from cmr_kb.structures.spec import ZONE_SLOTS, BeamSpec, parse_zone_parameter, spec_for_frame, zone_parameter

__all__ = [
    "ParameterFit",
    "Identifiability",
    "identify_parameters",
    "parameter_errors",
    "REGULARIZATION_WEIGHT",
    "CORRELATION_LIMIT",
    "PRIOR_SLOTS",
    "check_prior",
]

#: Weight of the Tikhonov term pulling the relative parameters x towards the prior.
REGULARIZATION_WEIGHT = 1e-4
#: Estimates correlated beyond this trade off against each other.
CORRELATION_LIMIT = 0.95
#: Singular values below this fraction of the largest span the numerical null space.
RANK_TOLERANCE = 1e-6
#: Slots a prior may set: numeric slots of a model (fixed ones are plain overrides).
PRIOR_SLOTS = (
    "length",
    "EI",
    "rhoA",
    "left_k",
    "right_k",
    "left_kr",
    "right_kr",
    "tip_mass",
    "tip_inertia",
    "damping_ratio",
)


@dataclass(frozen=True)
class Identifiability:
    """What the data determine: rank, conditioning, trade-offs.

    Attributes
    ----------
    rank : int
        Numerical rank of the data Jacobian (columns scaled to relative parameter changes).
    condition : float
        Ratio of its largest to smallest singular value (inf when rank-deficient).
    correlated : list of (str, str, float)
        Parameter pairs whose estimates correlate beyond :data:`CORRELATION_LIMIT`.
    notes : list of str
        Plain statements, e.g. that frequencies alone fix sqrt(EI/rhoA) only.
    combinations : dict
        Parameter combinations the data fix, ``name -> (value, standard error)``:
        ``"sqrt(EI/rhoA)"`` [m^2/s] when EI and rhoA are both free.
    """

    rank: int
    condition: float
    correlated: list[tuple[str, str, float]]
    notes: list[str] = field(default_factory=list)
    combinations: dict[str, tuple[float, float]] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        return {
            "rank": self.rank,
            "condition": self.condition if math.isfinite(self.condition) else None,
            "correlated": [[a, b, rho] for a, b, rho in self.correlated],
            "notes": list(self.notes),
            "combinations": {k: {"value": v, "stderr": e} for k, (v, e) in self.combinations.items()},
        }


# Alike in shape only to the other result records (dataclass and numpy docstring): no shared logic.
@dataclass(frozen=True)
class ParameterFit:
    """The result of parameter identification on one form.

    Attributes
    ----------
    frame : str
        The model form.
    parameters : dict
        Slot overrides in the slots' own units (EI in N m^2, ...): the identified
        free parameters and the fixed prior overrides.  ``design_controller``,
        ``design_model``, ``ModelEvaluator.for_knowledge`` and ``make_plant`` take it as-is.
    prior : dict
        The a priori value of each free parameter.
    stderr : dict
        Standard error of each free parameter [slot unit]; None where not identifiable.
    identifiable : dict
        Whether the data determine each free parameter.
    identifiability : Identifiability
        Rank, condition, correlated pairs, notes.
    J : float
        Eq. (56) of the packet against ``frame`` at ``parameters``.
    evaluation : Evaluation
        The pairing and terms of that J.
    frequency_rms : float
        RMS relative frequency error over the modes the fit paired.
    mean_mac : float or None
        Mean MAC over the modes the fit paired (None without shapes).
    mass_normalized : bool
        Whether the shapes were fitted with their amplitude (driving point).
    evaluations : int
        Model solutions (with sensitivities) the fit used.
    sensitivity_seconds, seconds : float
        CPU time in the sensitivities, and in the whole fit.
    """

    frame: str
    parameters: dict[str, float]
    prior: dict[str, float]
    stderr: dict[str, float | None]
    identifiable: dict[str, bool]
    identifiability: Identifiability
    J: float
    evaluation: Evaluation
    frequency_rms: float
    mean_mac: float | None
    mass_normalized: bool
    evaluations: int = 0
    sensitivity_seconds: float = 0.0
    seconds: float = 0.0

    @property
    def free(self) -> list[str]:
        return list(self.prior)

    def params_table(self) -> dict[str, dict[str, Any]]:
        """``{slot: {"value", "prior", "stderr", "identifiable", "unit"}}`` for the free parameters."""
        return {
            s: {
                "value": self.parameters[s],
                "prior": self.prior[s],
                "stderr": self.stderr[s],
                "identifiable": self.identifiable[s],
                "unit": SLOT_UNITS.get(s, ""),
            }
            for s in self.prior
        }

    def to_dict(self) -> dict[str, Any]:
        return {
            "model": self.frame,
            "parameters": dict(self.parameters),
            "J": self.J,
            "params": self.params_table(),
            "identifiability": self.identifiability.to_dict(),
            "frequency_rms": self.frequency_rms,
            "mean_mac": self.mean_mac,
            "mass_normalized": self.mass_normalized,
            "evaluations": self.evaluations,
        }

    def text(self, epsilon: float, method: str) -> str:
        """The readable form (``identify --est``): the form, J, the parameter table, identifiability.

        ``epsilon``: the match bound; ``method``: how the fit was reached, e.g. "EST on the a priori form".
        """
        verdict = "match" if self.J <= epsilon else f"no match within epsilon = {epsilon:g}"
        lines = [
            f"model: {self.frame}  J = {self.J:.4g}  ({verdict}; {method})",
            f"frequency error {100 * self.frequency_rms:.3g}% RMS"
            + ("" if self.mean_mac is None else f", mean MAC {self.mean_mac:.4f}")
            + (", shapes mass-normalized" if self.mass_normalized else ""),
            f"{'parameter':<14} {'value':>12} {'prior':>12} {'stderr':>11}  {'unit':<8} identifiable",
        ]
        for slot, row in self.params_table().items():
            err = "-" if row["stderr"] is None else f"{row['stderr']:.3g}"
            lines.append(
                f"{slot:<14} {row['value']:>12.6g} {row['prior']:>12.6g} {err:>11}  {row['unit']:<8} "
                f"{'yes' if row['identifiable'] else 'NO'}"
            )
        ident = self.identifiability
        correlated = "; ".join(f"{a} ~ {b} ({rho:+.3f})" for a, b, rho in ident.correlated) or "none"
        lines.append(
            f"identifiability: rank {ident.rank} of {len(self.free)}, condition "
            f"{ident.condition:.3g}; correlated above 0.95: {correlated}"
        )
        lines += [f"{name} = {value:.6g} +- {spread:.2g}" for name, (value, spread) in ident.combinations.items()]
        lines += [f"note: {note}" for note in ident.notes]
        return "\n".join(lines)


def parameter_errors(values: Mapping[str, float], truth: Mapping[str, float]) -> dict[str, float]:
    """Relative errors [%] of ``values`` against ``truth`` for the slots both give (truth nonzero)."""
    return {
        s: 100.0 * (float(values[s]) - float(truth[s])) / float(truth[s])
        for s in values
        if s in truth and float(truth[s]) != 0
    }


def check_prior(prior: Mapping[str, float]) -> dict[str, float]:
    """The prior as floats; refuses slots that are not numeric model slots and non-finite values."""
    out = {}
    for slot, value in prior.items():
        if slot not in PRIOR_SLOTS:
            raise CmrKbError(f"prior: '{slot}' is not a numeric model slot ({', '.join(PRIOR_SLOTS)})")
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
            raise CmrKbError(f"prior: '{slot}' must be a finite number, not {value!r}")
        if slot in ("length", "EI", "rhoA") and value <= 0:
            raise CmrKbError(f"prior: '{slot}' must be positive, not {value!r}")
        if value < 0:
            raise CmrKbError(f"prior: '{slot}' cannot be negative, not {value!r}")
        if slot == "damping_ratio" and value >= 1:
            raise CmrKbError(f"prior: 'damping_ratio' must be in [0, 1), not {value!r}")
        out[slot] = float(value)
    return out


@dataclass
class _Problem:
    """The least-squares problem of one fit (pairing fixed)."""

    kb: KnowledgeBase
    frame: str
    packet: ModalPacket
    fixed: dict[str, float]
    names: list[str]
    ref: np.ndarray
    x_prior: np.ndarray
    pairs: tuple[tuple[int, int], ...]
    weights: Weights
    mass_normalized: bool
    n_model: int
    zeta_ref: float
    reg: float
    evaluations: int = 0
    sensitivity_seconds: float = 0.0
    _last: tuple[bytes, np.ndarray, np.ndarray] | None = None

    def values(self, x: np.ndarray) -> dict[str, float]:
        return {**self.fixed, **{n: float(v) for n, v in zip(self.names, x * self.ref)}}

    def spec(self, x: np.ndarray) -> BeamSpec:
        return spec_for_frame(self.kb, self.frame, self.values(x))

    def data_rows(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Data residuals and their Jacobian in x."""
        key = np.asarray(x, dtype=float).tobytes()
        if self._last is not None and self._last[0] == key:
            return self._last[1], self._last[2]
        spec = self.spec(x)
        sens_slots = [n for n in self.names if n != "damping_ratio"]
        start = time.process_time()
        sens = modal_sensitivities(spec, sens_slots, self.n_model, self.packet.sensors_x)
        self.sensitivity_seconds += time.process_time() - start
        self.evaluations += 1
        col = {n: k for k, n in enumerate(sens_slots)}
        k = len(self.names)
        rows, jac = [], []
        sa, sb = math.sqrt(self.weights.a), math.sqrt(self.weights.b)
        for i, j in self.pairs:
            if j >= len(sens.omega):
                raise ModelError(f"model {self.frame} has fewer than {j + 1} elastic modes")
            wm, w = float(self.packet.omega[i]), float(sens.omega[j])
            rows.append(sa * (w / wm - wm / w))
            dj = np.zeros(k)
            for m, n in enumerate(self.names):
                if n in col:
                    dw = sens.d_lambda[j, col[n]] / (2 * w)
                    dj[m] = sa * (1 / wm + wm / w**2) * dw * self.ref[m]
            jac.append(dj)
        if self.packet.shapes is not None and self.weights.b > 0:
            for i, j in self.pairs:
                meas = np.asarray(self.packet.shapes[i], dtype=float)
                phi = sens.shapes[j]
                dphi = np.zeros((len(phi), k))
                for m, n in enumerate(self.names):
                    if n in col:
                        dphi[:, m] = sens.d_shapes[j, :, col[n]] * self.ref[m]
                norm_m = np.linalg.norm(meas)
                if self.mass_normalized:
                    s = 1.0 if phi @ meas >= 0 else -1.0
                    rows.extend(sb * (s * phi - meas) / norm_m)
                    jac.extend(sb * s * dphi / norm_m)
                else:
                    u = meas / norm_m
                    nphi = np.linalg.norm(phi)
                    v = phi / nphi
                    dv = (dphi - np.outer(v, v @ dphi)) / nphi
                    c = float(u @ v)
                    rows.extend(sb * (u - c * v))
                    jac.extend(-sb * (np.outer(v, u @ dv) + c * dv))
        if "damping_ratio" in self.names and self.packet.damping is not None:
            m = self.names.index("damping_ratio")
            zeta = float(x[m] * self.ref[m])
            for i, _ in self.pairs:
                rows.append((zeta - float(self.packet.damping[i])) / self.zeta_ref)
                dj = np.zeros(k)
                dj[m] = self.ref[m] / self.zeta_ref
                jac.append(dj)
        r, J = np.asarray(rows, dtype=float), np.asarray(jac, dtype=float).reshape(len(rows), k)
        self._last = (key, r, J)
        return r, J

    def residual(self, x: np.ndarray) -> np.ndarray:
        r, _ = self.data_rows(x)
        return np.concatenate([r, math.sqrt(self.reg) * (x - self.x_prior)])

    def jacobian(self, x: np.ndarray) -> np.ndarray:
        _, J = self.data_rows(x)
        return np.vstack([J, math.sqrt(self.reg) * np.eye(len(x))])


def _slot_value(spec: BeamSpec, name: str) -> float:
    """A slot's value in ``spec``; for ``EI@zoneK`` the zone's EI, EI times its factor."""
    zone = parse_zone_parameter(name)
    if zone is None:
        return float(getattr(spec, name))
    slot, k = zone
    factors = getattr(spec, ZONE_SLOTS[slot])
    return float(getattr(spec, slot)) * (factors[k - 1] if k <= len(factors) else 1.0)


def _bounds_of(slot: str, bounds: ParameterBounds, ref: float, prior: float) -> tuple[float, float]:
    if bounds.scale is not None:
        return bounds.scale[0] * prior / ref, bounds.scale[1] * prior / ref
    lo, hi = cast(list[float], bounds.bounds)  # a free parameter has scale or bounds (ParameterBounds checks)
    return lo / ref, hi / ref


def _report(
    problem: _Problem, x: np.ndarray, r: np.ndarray, J: np.ndarray, values: dict[str, float]
) -> tuple[dict[str, float | None], dict[str, bool], Identifiability]:
    names = problem.names
    k = len(names)
    scale = np.where(np.abs(x) > 1e-12, np.abs(x), 1.0)
    Jrel = J * scale[None, :]
    s, V = (np.linalg.svd(Jrel, full_matrices=False)[1:]) if Jrel.size else (np.zeros(0), np.zeros((0, k)))
    smax = float(s[0]) if s.size else 0.0
    significant = s > RANK_TOLERANCE * smax if smax > 0 else np.zeros_like(s, dtype=bool)
    rank = int(significant.sum())
    condition = float(smax / s[-1]) if s.size == k and s[-1] > RANK_TOLERANCE * smax else math.inf
    null = V[~significant] if V.size else np.zeros((0, k))
    if len(s) < k:  # fewer data than parameters: the missing directions are null too
        full = np.linalg.svd(Jrel, full_matrices=True)[2] if Jrel.size else np.eye(k)
        null = full[rank:]
    participation = (null**2).sum(axis=0) if null.size else np.zeros(k)
    dof = max(len(r) - rank, 1)
    sigma2 = float(r @ r) / dof
    info = J.T @ J + problem.reg * np.eye(k)
    cov = sigma2 * np.linalg.inv(info)
    d = np.sqrt(np.maximum(np.diag(cov), 0.0))
    identifiable = {n: bool(participation[m] < 0.05) for m, n in enumerate(names)}
    stderr = {n: (float(d[m] * problem.ref[m]) if identifiable[n] else None) for m, n in enumerate(names)}
    correlated = []
    # Correlations from the regularized information: finite even in the null space,
    # where they show which parameters trade off (EI against rhoA from frequencies).
    cinv = np.linalg.inv(info)
    cd = np.sqrt(np.diag(cinv))
    for a in range(k):
        for b in range(a + 1, k):
            rho = float(cinv[a, b] / (cd[a] * cd[b]))
            if abs(rho) > CORRELATION_LIMIT:
                correlated.append((names[a], names[b], rho))
    notes = []
    combinations: dict[str, tuple[float, float]] = {}
    if "EI" in names and "rhoA" in names:
        # g = ln sqrt(EI / rhoA) lies in the row space of the data Jacobian (it is what
        # the frequencies see), so its variance from the pseudo-inverse is meaningful.
        a, b = names.index("EI"), names.index("rhoA")
        grad = np.zeros(k)
        grad[a], grad[b] = 0.5 / x[a], -0.5 / x[b]
        var = sigma2 * float(grad @ np.linalg.pinv(J.T @ J, rcond=RANK_TOLERANCE**2) @ grad)
        ratio = math.sqrt(values["EI"] / values["rhoA"])
        combinations["sqrt(EI/rhoA)"] = (ratio, ratio * math.sqrt(max(var, 0.0)))
    if "EI" in names and "rhoA" in names and not problem.mass_normalized:
        ratio = math.sqrt(values["EI"] / values["rhoA"])
        notes.append(
            f"frequencies (and unscaled shapes) fix sqrt(EI/rhoA) = {ratio:.5g} m^2/s, not EI and rhoA "
            "apart: mass-normalized shapes (a driving-point sensor) would fix the mass scale"
        )
    for n in names:
        if not identifiable[n]:
            notes.append(f"{n} is not determined by the data; it stays near its prior through the regularization")
    if "damping_ratio" in names and problem.packet.damping is None:
        notes.append("the packet has no damping ratios: damping_ratio keeps its prior")
    return stderr, identifiable, Identifiability(rank, condition, correlated, notes, combinations)


def identify_parameters(
    kb: KnowledgeBase,
    frame: str,
    packet: ModalPacket,
    *,
    prior: Mapping[str, float] | None = None,
    free: Sequence[str] | None = None,
    start: Mapping[str, float] | None = None,
    mass_normalized: bool = False,
    regularization: float = REGULARIZATION_WEIGHT,
    max_pairing_rounds: int = 3,
) -> ParameterFit:
    """Identify the free parameters of model form ``frame`` from ``packet``.

    Parameters
    ----------
    kb : KnowledgeBase
        The model space; its ``[parameters]`` tables say which slots are free and their bounds.
    frame : str
        The model form (fixed).
    packet : ModalPacket
        Measured modes (frequencies; shapes and damping when present).
    prior : mapping, optional
        A priori slot values replacing the knowledge file's (slot units).  A
        slot that is not free is a fixed override.
    free : sequence of str, optional
        Which parameters to identify (default: those the knowledge file
        declares for the frame; a slot not declared gets scale bounds [0.25, 4]).
    start : mapping, optional
        Starting values (default the prior), e.g. theta_i of the identification cycle.
    mass_normalized : bool
        Whether the packet's shapes are scaled to unit modal mass (a
        driving-point sensor); then their amplitude is fitted too.
    regularization : float
        Weight of the Tikhonov term (see the module docstring).
    max_pairing_rounds : int
        The modes are paired as J pairs them at the start values; when the
        pairing differs at the fitted values, the fit is repeated from there.

    Returns
    -------
    ParameterFit
    """
    started = time.process_time()
    kb.frame(frame)
    if not kb.is_candidate(frame):
        raise CmrKbError(f"frame {frame} is the root of the knowledge base, not a model")
    if len(packet.omega) == 0:
        raise PacketError("the packet has no modes", packet.path)
    if not regularization >= 0:
        raise CmrKbError("regularization must be >= 0")
    prior = check_prior(prior or {})
    slots = kb.slot_values(frame)
    declared = kb.declared_parameters(frame)
    names = (
        list(free) if free is not None else [s for s in declared if s != "damping_ratio" or packet.damping is not None]
    )
    for n in names:
        if n not in IDENTIFIABLE_SLOTS and parse_zone_parameter(n) is None:
            raise CmrKbError(f"'{n}' cannot be identified ({', '.join(IDENTIFIABLE_SLOTS)}, EI@zoneK, rhoA@zoneK)")
    if not names:
        raise CmrKbError(f"frame {frame} has no free parameter")

    def declared_bounds(n: str) -> ParameterBounds:
        zone = parse_zone_parameter(n)
        slot = zone[0] if zone else n
        return declared[slot][0] if slot in declared else ParameterBounds(scale=[0.25, 4.0])

    # A slot declared with zones = N is identified as N zone values EI@zone1 ... EI@zoneN.
    expanded: list[str] = []
    for n in names:
        zones = declared_bounds(n).zones
        if zones and parse_zone_parameter(n) is None:
            expanded.extend(zone_parameter(n, k) for k in range(1, zones + 1))
        else:
            expanded.append(n)
    names = expanded
    base = spec_for_frame(kb, frame, prior)
    prior_values = {n: _slot_value(base, n) for n in names}
    bounds_of = {n: declared_bounds(n) for n in names}
    for n in names:
        if bounds_of[n].scale is not None and prior_values[n] == 0:
            raise CmrKbError(f"'{n}' has scale bounds but its a priori value in frame {frame} is 0")
    # A parameter without a prior value has bounds (scale bounds on 0 were refused above).
    spans = {n: cast(list[float], bounds_of[n].bounds) for n in names if prior_values[n] == 0}
    ref = np.array([prior_values[n] if prior_values[n] != 0 else (spans[n][1] - spans[n][0]) for n in names])
    lo, hi = np.array([_bounds_of(n, bounds_of[n], ref[m], prior_values[n]) for m, n in enumerate(names)]).T
    if packet.shapes is not None and packet.sensors_x is None:
        # As model identification does: shapes without positions are at the model's sensors.
        if len(base.sensors_x) != packet.shapes.shape[1]:
            raise PacketError(
                f"mode shapes have {packet.shapes.shape[1]} values per mode but model {frame} has "
                f"{len(base.sensors_x)} sensors; add 'sensors_x' to the packet",
                packet.path,
            )
        packet = ModalPacket(
            packet.omega,
            packet.damping,
            tuple(base.sensors_x),
            packet.shapes,
            packet.source,
            packet.path,
            packet.coherence,
        )
    fixed = {s: v for s, v in prior.items() if s not in names}
    x_prior = np.array([prior_values[n] for n in names]) / ref
    x0 = np.array([float(start.get(n, prior_values[n])) if start else prior_values[n] for n in names]) / ref
    x0 = np.clip(x0, lo + 1e-9 * (hi - lo), hi - 1e-9 * (hi - lo))
    weights = Weights(kb.header.frequency_weight, kb.header.shape_weight, kb.header.skip_penalty)
    nm = min(kb.header.modes, len(packet.omega))
    n_model = nm + kb.header.pairing_slack
    measured = ModalPacket(
        packet.omega[:nm],
        None if packet.damping is None else packet.damping[:nm],
        packet.sensors_x,
        None if packet.shapes is None else packet.shapes[:nm],
        packet.source,
        packet.path,
        packet.coherence,
    )
    zeta_ref = max(float(slots.get("damping_ratio", 0.0) or 0.0), 1e-3)

    def pairing(x: np.ndarray) -> tuple[tuple[int, int], ...]:
        values = {**fixed, **{n: float(v) for n, v in zip(names, x * ref)}}
        resp = modal_response(spec_for_frame(kb, frame, values), n_model, packet.sensors_x)
        ev = evaluate_j(
            measured.omega, measured.shapes, resp.omega, resp.shapes if measured.shapes is not None else None, weights
        )
        return ev.pairs

    pairs = pairing(x0)
    x = x0
    total_evals, total_sens = 0, 0.0
    for _ in range(max(1, max_pairing_rounds)):
        if not pairs:
            # J leaves every mode unpaired (the model is far off): pair in frequency order.
            pairs = tuple((i, i) for i in range(nm))
        problem = _Problem(
            kb,
            frame,
            measured,
            fixed,
            names,
            ref,
            x_prior,
            pairs,
            weights,
            mass_normalized,
            n_model,
            zeta_ref,
            regularization,
        )
        sol = scipy.optimize.least_squares(
            problem.residual,
            x,
            jac=problem.jacobian,
            bounds=(lo, hi),
            method="trf",
            x_scale="jac",
            xtol=1e-12,
            ftol=1e-12,
            gtol=1e-12,
            max_nfev=200,
        )
        x = sol.x
        total_evals += problem.evaluations
        total_sens += problem.sensitivity_seconds
        new_pairs = pairing(x)
        if new_pairs == pairs:
            break
        pairs = new_pairs
    r, J = problem.data_rows(x)
    values = problem.values(x)
    stderr, identifiable, report = _report(problem, x, r, J, values)
    evaluator = ModelEvaluator.for_knowledge(kb, packet, values)
    evaluation = evaluator.evaluate(frame)
    resp = modal_response(spec_for_frame(kb, frame, values), n_model, packet.sensors_x)
    # Over the modes the fit paired (J's alignment may leave far-off modes unpaired).
    rel = [resp.omega[j] / measured.omega[i] - 1 for i, j in problem.pairs]
    freq_rms = float(np.sqrt(np.mean(np.square(rel)))) if rel else math.inf
    mean_mac = (
        float(np.mean([mac(measured.shapes[i], resp.shapes[j]) for i, j in problem.pairs]))
        if measured.shapes is not None
        else None
    )
    return ParameterFit(
        frame,
        values,
        prior_values,
        stderr,
        identifiable,
        report,
        evaluation.J,
        evaluation,
        freq_rms,
        mean_mac,
        mass_normalized,
        total_evals,
        total_sens,
        time.process_time() - started,
    )
