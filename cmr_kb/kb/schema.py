"""Pydantic schema of a knowledge file: the ``[knowledge]`` header and the frame slots.

The slot vocabulary is for Euler-Bernoulli beam models (SI units):

=====================  ===========  ==================================================
slot                   unit         meaning
=====================  ===========  ==================================================
``length``             m            beam length L, x runs from 0 (left) to L (right)
``EI``                 N m^2        bending stiffness
``rhoA``               kg/m         mass per unit length
``left``, ``right``    --           end condition: clamped, pinned, free, sliding, spring
``left_k``/``right_k`` N/m          translational spring at a "spring" end
``left_kr``/``right_kr`` N m/rad    rotational spring at a "spring" end
``tip_mass``           kg           point mass at x = L
``tip_inertia``        kg m^2       rotary inertia at x = L
``masses``             --           point masses, list of ``{x = m, m = kg, J = kg m^2}``
``springs``            --           grounded springs, list of ``{x = m, k = N/m, kr = N m/rad}``
``supports``           m            intermediate pinned supports (w = 0), list of x
``damping_ratio``      --           modal damping ratio zeta, 0 <= zeta < 1
``elements``           --           number of finite elements
``sensors_x``          m            sensor positions
``actuators_x``        m            actuator positions
``excitation_x``       m            where a modal test applies its force (shaker or hammer)
``EI_zones``           --           factors on EI in N equal zones along the beam
``rhoA_zones``         --           factors on rhoA in N equal zones along the beam
=====================  ===========  ==================================================

Frames are closed models (``extra="forbid"``): a misspelled slot is an error.
Checks that need inherited values (a sensor beyond the effective length, a
spring end without a spring) run in the second pass, in :mod:`cmr_kb.kb.loader`.
"""

from __future__ import annotations

import math
from typing import Annotated, Any, Literal, get_args

from pydantic import BaseModel, ConfigDict, Field, field_validator, model_validator

__all__ = [
    "END_CONDITIONS",
    "MAX_ELEMENTS",
    "SLOT_UNITS",
    "SLOT_NAMES",
    "KnowledgeHeader",
    "FrameSlots",
    "PointMass",
    "PointSpring",
    "MonitoringSettings",
    "IDENTIFIABLE_SLOTS",
    "ParameterBounds",
    "parameter_table_problems",
]

#: The end conditions of a beam, the one vocabulary of knowledge files, specs and the CLI.
EndCondition = Literal["clamped", "pinned", "free", "sliding", "spring"]
END_CONDITIONS: tuple[str, ...] = get_args(EndCondition)

#: The finest beam mesh a frame, a plant file or a command-line option may ask for: the one
#: limit of knowledge files, plants and the CLI.
MAX_ELEMENTS = 2000

Positive = Annotated[float, Field(gt=0, allow_inf_nan=False)]
NonNegative = Annotated[float, Field(ge=0, allow_inf_nan=False)]
Finite = Annotated[float, Field(allow_inf_nan=False)]

SLOT_UNITS: dict[str, str] = {
    "length": "m",
    "EI": "N m^2",
    "rhoA": "kg/m",
    "left": "",
    "right": "",
    "left_k": "N/m",
    "right_k": "N/m",
    "left_kr": "N m/rad",
    "right_kr": "N m/rad",
    "tip_mass": "kg",
    "tip_inertia": "kg m^2",
    "masses": "",
    "springs": "",
    "supports": "m",
    "damping_ratio": "",
    "elements": "",
    "sensors_x": "m",
    "actuators_x": "m",
    "excitation_x": "m",
    "EI_zones": "",
    "rhoA_zones": "",
}


class _Closed(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class PointMass(_Closed):
    """A point mass ``m`` [kg] with rotary inertia ``J`` [kg m^2] at ``x`` [m]."""

    x: Finite
    m: NonNegative
    J: NonNegative = 0.0


class PointSpring(_Closed):
    """A grounded spring at ``x`` [m]: translational ``k`` [N/m], rotational ``kr`` [N m/rad]."""

    x: Finite
    k: NonNegative = 0.0
    kr: NonNegative = 0.0


class FrameSlots(_Closed):
    """The keys a ``[frames.<Name>]`` table may hold; every slot is optional (inherited)."""

    is_a: str | None = None
    doc: str | None = None
    length: Positive | None = None
    EI: Positive | None = None
    rhoA: Positive | None = None
    left: EndCondition | None = None
    right: EndCondition | None = None
    left_k: NonNegative | None = None
    right_k: NonNegative | None = None
    left_kr: NonNegative | None = None
    right_kr: NonNegative | None = None
    tip_mass: NonNegative | None = None
    tip_inertia: NonNegative | None = None
    masses: list[PointMass] | None = None
    springs: list[PointSpring] | None = None
    supports: list[Finite] | None = None
    damping_ratio: Annotated[float, Field(ge=0, lt=1, allow_inf_nan=False)] | None = None
    elements: Annotated[int, Field(ge=1, le=MAX_ELEMENTS)] | None = None
    sensors_x: Annotated[list[Finite], Field(min_length=1)] | None = None
    actuators_x: list[Finite] | None = None
    excitation_x: Finite | None = None
    EI_zones: Annotated[list[Positive], Field(min_length=1)] | None = None
    rhoA_zones: Annotated[list[Positive], Field(min_length=1)] | None = None

    @field_validator("elements", mode="before")
    @classmethod
    def _integer_elements(cls, value: object) -> object:
        # TOML distinguishes 40 from 40.0; pydantic would silently accept 40.0.
        if isinstance(value, float):
            raise ValueError("must be an integer")
        return value


SLOT_NAMES: tuple[str, ...] = tuple(n for n in FrameSlots.model_fields if n not in ("is_a", "doc"))


class KnowledgeHeader(_Closed):
    """The ``[knowledge]`` table: one model space R.

    Attributes
    ----------
    name, description : str
        Identify the model space.
    characteristics : list of str or list of list of str
        The distinguishing characteristics v, in order: the i-th one defines
        level i of the discrimination net (Sec. II, "Organizing the Model Space").
        A characteristic is one slot or a group of slots that together make one
        attribute, e.g. ``["left", "right"]``, the boundary conditions.
    modes : int
        NM, the number of modes used in the model evaluation J, Eq. (56).
    frequency_weight, shape_weight : float
        The weights a and b of Eq. (56).
    epsilon : float
        The error bound on J that counts as a match.
    pairing_slack : int
        How many model modes beyond NM may be paired with measured modes, so a
        missed mode does not shift every pair.
    skip_penalty : float
        What J adds for each mode left unpaired (a missed or a spurious mode).
    """

    name: str
    description: str = ""
    characteristics: Annotated[list[str | Annotated[list[str], Field(min_length=1)]], Field(min_length=1)]
    modes: Annotated[int, Field(ge=1, le=50)]
    frequency_weight: NonNegative = 1.0
    shape_weight: NonNegative = 1.0
    epsilon: Positive
    pairing_slack: Annotated[int, Field(ge=0, le=10)] = 2
    skip_penalty: NonNegative = 1.0

    @field_validator("characteristics")
    @classmethod
    def _known_unique(cls, value: list[Any]) -> list[Any]:
        slots = [s for group in value for s in ([group] if isinstance(group, str) else group)]
        unknown = [v for v in slots if v not in SLOT_NAMES]
        if unknown:
            raise ValueError(f"characteristic {unknown[0]!r} is not a slot (slots: {', '.join(SLOT_NAMES)})")
        if len(set(slots)) != len(slots):
            raise ValueError("a slot appears in more than one characteristic")
        return value

    @property
    def characteristic_groups(self) -> list[tuple[str, ...]]:
        """Each characteristic as the tuple of slots that make it."""
        return [(c,) if isinstance(c, str) else tuple(c) for c in self.characteristics]

    @property
    def characteristic_names(self) -> list[str]:
        """Display names: the slot, or the slots of a group joined by '+'."""
        return ["+".join(g) for g in self.characteristic_groups]

    @model_validator(mode="after")
    def _weights_not_both_zero(self) -> "KnowledgeHeader":
        if self.frequency_weight == 0 and self.shape_weight == 0:
            raise ValueError("frequency_weight and shape_weight cannot both be 0")
        if not math.isfinite(self.epsilon):
            raise ValueError("epsilon must be finite")
        return self


class MonitoringSettings(_Closed):
    """The ``[monitoring]`` table: thresholds of the monitoring and decision rules (Sec. III).

    Attributes
    ----------
    tolerance : float
        Bound on the monitoring criterion h (Eq. 56 against the current model):
        a packet with h above it is beyond tolerance.
    persistence : int
        Consecutive packets beyond tolerance before a model change is suspected
        and identification is requested.
    hysteresis : float
        Fraction of the tolerance by which h must fall below it to clear a
        suspicion: the counter resets only when h <= tolerance (1 - hysteresis).
    dwell_time : float
        Least time between two controller swaps [s], unless instability is detected.
    outlier_bound : float
        h above which a single packet is a gross outlier: no identification on it alone.
    cache_tolerance : float
        Relative parameter difference within which a cached gain is reused.
    probe_after : int
        Bad packets in a row (NaN, missing modes, low coherence) before a probing signal is requested.
    min_coherence : float
        A packet whose coherence is below this is bad.
    min_modes : int
        A packet with fewer modes is bad.
    outside_model_space : {"keep", "best"}
        What an identification that finds no model within epsilon leads to:
        "keep" (the default) keeps the controller in use and raises the alarm,
        since a controller designed for a model the data do not match may be
        worse than the one in use; "best" designs for the best model found,
        with a warning (unless it is the model in use).
    frequency_tolerance : float
        Bound on the mean relative frequency residual against the model in use
        (``cmr_kb.identify.frequency_residual``): beyond it for ``persistence``
        packets in a row, with h within tolerance, the parameters have drifted
        within the same form, and parameter identification (not a model search)
        runs, then a redesign.
    change_window : float
        The time window [s] over which the ``Changes`` fact counts changes of the identified
        model and of each characteristic slot (for declarative rules such as "the tip support
        comes and goes more than N times in a minute").
    """

    tolerance: Positive = 2.0
    persistence: Annotated[int, Field(ge=1, le=1000)] = 3
    hysteresis: Annotated[float, Field(ge=0, lt=1, allow_inf_nan=False)] = 0.2
    dwell_time: NonNegative = 5.0
    outlier_bound: Positive = 50.0
    cache_tolerance: NonNegative = 0.02
    probe_after: Annotated[int, Field(ge=1, le=1000)] = 3
    min_coherence: Annotated[float, Field(ge=0, le=1, allow_inf_nan=False)] = 0.8
    min_modes: Annotated[int, Field(ge=1, le=50)] = 2
    outside_model_space: Literal["keep", "best"] = "keep"
    frequency_tolerance: Annotated[float, Field(gt=0, lt=1, allow_inf_nan=False)] = 0.1
    change_window: Positive = 60.0

    @model_validator(mode="after")
    def _outliers_beyond_tolerance(self) -> "MonitoringSettings":
        if self.outlier_bound <= self.tolerance:
            raise ValueError("outlier_bound must exceed tolerance")
        return self


# ---- [parameters]: the slots parameter identification may change ------------------------------

#: Slots that parameter identification may change, with the reason they enter the model.
IDENTIFIABLE_SLOTS: tuple[str, ...] = (
    "EI",
    "rhoA",
    "tip_mass",
    "tip_inertia",
    "left_k",
    "left_kr",
    "right_k",
    "right_kr",
    "damping_ratio",
)


class ParameterBounds(_Closed):
    """One entry of a ``[parameters]`` table: a slot that parameter identification may change.

    Exactly one of ``scale`` and ``bounds`` gives the admissible range:

    ``scale = [lo, hi]``
        Factors on the a priori value (the frame's effective slot, or ``--prior``):
        ``EI = { scale = [0.5, 2.0] }`` lets EI range over half to twice its prior.
    ``bounds = [lo, hi]``
        Absolute values in the slot's own unit: ``tip_mass = { bounds = [0.0, 0.3] }`` [kg].
        Needed for slots whose a priori value may be 0.
    ``free = false``
        Removes a parameter a parent frame declared (the frame keeps the slot's
        a priori value).
    ``zones = N`` (EI and rhoA only)
        Identify the slot in N equal zones along the beam instead of as one
        value: parameters ``EI@zone1`` ... ``EI@zoneN`` [N m^2], each within
        the range; the model takes them as ``EI_zones`` factors.
    """

    scale: Annotated[list[Positive], Field(min_length=2, max_length=2)] | None = None
    bounds: Annotated[list[NonNegative], Field(min_length=2, max_length=2)] | None = None
    free: bool = True
    zones: Annotated[int, Field(ge=2, le=50)] | None = None

    @model_validator(mode="after")
    def _one_range(self) -> "ParameterBounds":
        if not self.free:
            if self.scale is not None or self.bounds is not None:
                raise ValueError("a parameter with free = false takes no scale or bounds")
            return self
        if (self.scale is None) == (self.bounds is None):
            raise ValueError(
                "give exactly one of scale = [lo, hi] (factors on the prior) or bounds = [lo, hi] (slot units)"
            )
        span = self.scale if self.scale is not None else self.bounds
        assert span is not None  # exactly one of the two is given (checked above)
        lo, hi = span
        if not lo < hi:
            raise ValueError(f"the lower bound {lo:g} must be below the upper bound {hi:g}")
        if self.scale is not None and not lo <= 1.0 <= hi:
            raise ValueError(f"scale [{lo:g}, {hi:g}] must contain 1 (the a priori value)")
        return self


def parameter_table_problems(raw: object) -> list[tuple[str, tuple[str, ...]]]:
    """Problems in one raw ``[parameters]`` table: (message, key path inside the table)."""
    if not isinstance(raw, dict):
        return [("must be a table of slot = { scale = [lo, hi] } or { bounds = [lo, hi] }", ())]
    problems: list[tuple[str, tuple[str, ...]]] = []
    for slot, entry in raw.items():
        if slot not in IDENTIFIABLE_SLOTS:
            import difflib

            close = difflib.get_close_matches(slot, IDENTIFIABLE_SLOTS, n=1)
            hint = f" (did you mean '{close[0]}'?)" if close else ""
            problems.append(
                (f"'{slot}' cannot be identified{hint}; identifiable slots: {', '.join(IDENTIFIABLE_SLOTS)}", (slot,))
            )
            continue
        if not isinstance(entry, dict):
            problems.append((f"'{slot}' must be a table such as {{ scale = [0.5, 2.0] }}", (slot,)))
            continue
        try:
            bounds = ParameterBounds.model_validate(entry)
        except Exception as exc:  # pydantic.ValidationError: one line per error
            message = str(exc)
            failures: list[Any] = getattr(exc, "errors", lambda: [{"loc": (), "msg": message}])()
            for err in failures:
                where = ".".join(str(p) for p in err["loc"] if not isinstance(p, int))
                key = f"{slot}.{where}" if where else slot
                problems.append(
                    (
                        f"'{key}': {err['msg'].replace('Value error, ', '').replace('Input should be', 'must be')}",
                        (slot,),
                    )
                )
            continue
        if bounds.zones is not None and slot not in ("EI", "rhoA"):
            problems.append((f"'{slot}': zones apply to EI and rhoA only", (slot,)))
        if slot == "damping_ratio" and bounds.bounds is not None and bounds.bounds[1] >= 1.0:
            problems.append(("'damping_ratio': bounds must lie in [0, 1)", (slot,)))
    return problems
