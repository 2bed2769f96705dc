"""How well the identification cycle recovers form and parameters through the measurement path.

For each family (frame) and trial: a plant of the frame at the knowledge file's
values (4x finer mesh) is tested by simulation (random force, sensor noise),
its FRFs estimated and its modes extracted; the identification cycle then
starts from a priori EI and rhoA scales drawn uniformly within +-``spread``
and must find the frame and its parameters.  The truth is the knowledge file's
slot values, which the cycle never sees (its prior is the drawn one).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Any, Sequence

import numpy as np

from cmr_kb.identify.cycle import identify_cycle
from cmr_kb.identify.parameters import parameter_errors
from cmr_kb.kb.frames import KnowledgeBase

__all__ = ["AccuracyTrial", "accuracy_study", "summarize_accuracy"]


@dataclass(frozen=True)
class AccuracyTrial:
    """One trial: the family, the drawn prior, what the cycle found, and the errors [%]."""

    family: str
    seed: int
    prior: dict[str, float]
    model: str
    cycles: int
    J: float
    errors_pct: dict[str, float]
    ratio_error_pct: float
    identifiable: dict[str, bool]
    mass_normalized: bool

    @property
    def correct_form(self) -> bool:
        return self.model == self.family


def accuracy_study(
    kb: KnowledgeBase,
    families: Sequence[str] | None = None,
    trials: int = 1,
    noise: float = 0.10,
    spread: float = 0.30,
    seed: int = 0,
    fs_factor: float | None = None,
) -> list[AccuracyTrial]:
    """Run the study (see the module docstring).

    Parameters
    ----------
    kb : KnowledgeBase
        The model space; its frames are the families.
    families : sequence of str, optional
        Frames to test (default every model).
    trials : int
        Trials per family (each a new noise seed and prior draw).
    noise : float
        Sensor noise, a fraction of each channel's RMS.
    spread : float
        A priori EI and rhoA scales are drawn uniformly in [1 - spread, 1 + spread].
    seed : int
        Base seed.
    fs_factor : float, optional
        Sample rate as a multiple of the plant's fourth elastic frequency
        (default that of :func:`cmr_kb.measure.simulate_test`, 2.56).
    """
    from cmr_kb.measure.pipeline import modal_analysis, simulate_test
    from cmr_kb.measure.plant import make_plant

    out = []
    for f_index, family in enumerate(families or kb.candidates()):
        truth_slots = kb.slot_values(family)
        for t in range(trials):
            s = seed + 1000 * f_index + t
            rng = np.random.default_rng(s)
            prior = {p: float(truth_slots[p]) * float(rng.uniform(1 - spread, 1 + spread)) for p in ("EI", "rhoA")}
            fs = None
            if fs_factor is not None:
                plant = make_plant(kb, family)
                sol = plant.solution
                elastic = sol.omega[sol.rigid_body_modes :] / (2 * math.pi)
                fs = fs_factor * float(elastic[min(3, len(elastic) - 1)])
            data = simulate_test(kb, family, noise=noise, seed=s, fs=fs)
            _, extraction = modal_analysis(data)
            packet = extraction.packet(kb.header.modes)
            mass_normalized = data.excitation_x in data.sensors_x
            result = identify_cycle(kb, packet, prior=prior, mass_normalized=mass_normalized)
            truth = {k: float(truth_slots.get(k, 0.0)) for k in result.fit.free}
            errors = parameter_errors(result.parameters, truth) if result.model == family else {}
            ratio = (
                math.sqrt(result.parameters["EI"] / result.parameters["rhoA"])
                if "rhoA" in result.parameters
                else math.nan
            )
            true_ratio = math.sqrt(truth_slots["EI"] / truth_slots["rhoA"])
            out.append(
                AccuracyTrial(
                    family,
                    s,
                    prior,
                    result.model,
                    len(result.cycles),
                    result.J,
                    errors,
                    100 * (ratio / true_ratio - 1),
                    dict(result.fit.identifiable),
                    mass_normalized,
                )
            )
    return out


def summarize_accuracy(trials: Sequence[AccuracyTrial]) -> dict[str, Any]:
    """Shares of the study's goals met, and the worst errors, as a JSON-ready mapping.

    Goals: the true form in >= 95% of trials; sqrt(EI/rhoA) within 2%;
    EI and rhoA each within 3% with mass-normalized shapes; tip mass and
    springs within 10% where the report calls them identifiable.
    """
    n = len(trials)
    right = [t for t in trials if t.correct_form]

    def share(flags: list[bool]) -> float | None:
        return None if not flags else sum(flags) / len(flags)

    ratio = [abs(t.ratio_error_pct) <= 2.0 for t in right]
    scale = [
        abs(t.errors_pct.get(p, 0.0)) <= 3.0
        for t in right
        if t.mass_normalized
        for p in ("EI", "rhoA")
        if p in t.errors_pct
    ]
    local = [
        abs(e) <= 10.0
        for t in right
        for p, e in t.errors_pct.items()
        if p not in ("EI", "rhoA", "damping_ratio") and t.identifiable.get(p)
    ]
    worst: dict[str, float] = {}
    for t in right:
        for p, e in [*t.errors_pct.items(), ("sqrt(EI/rhoA)", t.ratio_error_pct)]:
            if math.isfinite(e) and abs(e) > abs(worst.get(p, 0.0)):
                worst[p] = e
    return {
        "trials": n,
        "true_form": share([t.correct_form for t in trials]),
        "ratio_within_2pct": share(ratio),
        "EI_rhoA_within_3pct": share(scale),
        "local_within_10pct": share(local),
        "worst_error_pct": worst,
        "wrong_forms": [[t.family, t.model] for t in trials if not t.correct_form],
        "mean_cycles": float(np.mean([t.cycles for t in trials])) if trials else None,
    }


def trial_dict(trial: AccuracyTrial) -> dict[str, Any]:
    """A trial as a JSON-ready mapping."""
    return asdict(trial)
