"""Modal state-space forms of a structural model (Sec. III, Eqs. 8-15 and 63).

With mass-normalized modes u = Phi eta, Phi' M Phi = I and Phi' K Phi = Lambda,
and modal damping 2 zeta Lambda^1/2, the first n modes give

    z = [eta; eta_dot],   A = [[0, I], [-Lambda, -2 zeta Lambda^1/2]],
    B = [[0], [Phi_a']],  y = C z,

where Phi_a' maps the actuator inputs to modal forces.  The design model stays
in modal coordinates: a beam in physical coordinates is badly conditioned
(cond(A) ~ 1e8 for 10 elements) and its Lyapunov solutions lose digits.

The instrumentation types live in :mod:`cmr_kb.structures.instruments`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Sequence

import numpy as np

from cmr_kb.deprecation import renamed_keyword
from cmr_kb.errors import DesignError
from cmr_kb.structures.instruments import (
    Acceleration,
    Actuator,
    Displacement,
    MomentPair,
    MomentRate,
    PointForce,
    Sensor,
    Velocity,
    actuator_coefficients,
    sensor_coefficients,
)
from cmr_kb.structures.modal import ModalSolution

__all__ = [
    "PointForce",
    "MomentPair",
    "Displacement",
    "Velocity",
    "MomentRate",
    "Acceleration",
    "Actuator",
    "Sensor",
    "ModalStateSpace",
    "modal_state_space",
    "instrumentation",
    "SENSING_SCHEMES",
]

SENSING_SCHEMES = ("disp-vel", "moment-rate")


@dataclass(frozen=True)
class ModalStateSpace:
    """z' = A z + B f, y = C z in modal coordinates z = [eta; eta_dot].

    Attributes
    ----------
    A, B, C : ndarray
        (2n x 2n), (2n x m), (p x 2n).
    omega : ndarray, shape (n,)
        Natural frequencies of the modes kept [rad/s] (0 for rigid-body modes).
    zeta : ndarray, shape (n,)
        Their damping ratios.
    actuators, sensors : tuple
        The instrumentation, in input and output order.
    Phi_dof : ndarray
        The modes kept on all DOFs (for physical outputs such as tip velocity).
    solution : ModalSolution
        The model the modes come from.
    """

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    omega: np.ndarray
    zeta: np.ndarray
    actuators: tuple[Any, ...]  # MomentPair or PointForce
    sensors: tuple[Any, ...]  # MomentRate, Velocity or Displacement
    solution: ModalSolution

    @property
    def n_modes(self) -> int:
        return len(self.omega)

    @property
    def n_states(self) -> int:
        return self.A.shape[0]

    def modal_vector(self, kind: str, x: float) -> np.ndarray:
        """Row of modal coefficients of w(x) ("displacement") or dw/dx (x) ("slope")."""
        n = self.n_modes
        if kind == "displacement":
            return self.solution.displacement_at([x])[0, :n]
        return self.solution.slope_at([x])[0, :n]

    def velocity_row(self, x: float) -> np.ndarray:
        """Output row of the transverse velocity at x [m/s per state]."""
        return np.concatenate([np.zeros(self.n_modes), self.modal_vector("displacement", x)])

    def force_column(self, x: float) -> np.ndarray:
        """Input column of a point force at x (a disturbance, not an actuator)."""
        return np.concatenate([np.zeros(self.n_modes), self.modal_vector("displacement", x)])

    def to_dict(self) -> dict[str, Any]:
        """Plain arrays for JSON."""
        return {
            "A": self.A.tolist(),
            "B": self.B.tolist(),
            "C": self.C.tolist(),
            "omega_rad_s": self.omega.tolist(),
            "zeta": self.zeta.tolist(),
            "inputs": [a.label() for a in self.actuators],
            "outputs": [s.label() for s in self.sensors],
        }

    def to_control(self) -> Any:
        """The model as a python-control ``StateSpace`` (needs the ``control`` extra)."""
        try:
            import control
        except ImportError:
            raise DesignError("python-control is not installed: pip install 'cmr-kb[control]'") from None
        return control.ss(self.A, self.B, self.C, np.zeros((self.C.shape[0], self.B.shape[1])))


def modal_state_space(
    solution: ModalSolution,
    actuators: Sequence[Actuator],
    sensors: Sequence[Sensor],
    n_modes: int | None = None,
    damping_ratio: float | Sequence[float] | None = None,
    *,
    zeta: float | Sequence[float] | None = None,
) -> ModalStateSpace:
    """Build the modal state-space form of the first modes of a model, Eqs. (13)-(15).

    Parameters
    ----------
    solution : ModalSolution
        Modes of the model (mass-normalized).
    actuators, sensors : sequence
        Instrumentation.
    n_modes : int, optional
        How many modes to keep (rigid-body modes count); all when omitted.
    damping_ratio : float or sequence, optional
        Modal damping ratios zeta; the model's own when omitted.
    zeta : float or sequence, optional
        Deprecated spelling of ``damping_ratio``.
    """
    damping_ratio = renamed_keyword("modal_state_space", "zeta", zeta, "damping_ratio", damping_ratio)
    n = solution.omega.shape[0] if n_modes is None else int(n_modes)
    if not 1 <= n <= solution.omega.shape[0]:
        raise DesignError(f"n_modes must be between 1 and {solution.omega.shape[0]}, not {n}")
    if not actuators or not sensors:
        raise DesignError("a design needs at least one actuator and one sensor")
    omega = solution.omega[:n]
    z = solution.spec.damping_ratio if damping_ratio is None else damping_ratio
    zeta_v = np.broadcast_to(np.asarray(z, dtype=float), (n,)).copy()
    A = np.block([[np.zeros((n, n)), np.eye(n)], [-np.diag(omega**2), -np.diag(2 * zeta_v * omega)]])

    B = np.zeros((2 * n, len(actuators)))
    for j, act in enumerate(actuators):
        try:
            B[n:, j] = actuator_coefficients(solution, act, n)
        except TypeError as exc:
            raise DesignError(str(exc)) from None
    C = np.zeros((len(sensors), 2 * n))
    for i, sen in enumerate(sensors):
        try:
            coef, order = sensor_coefficients(solution, sen, n)
        except TypeError as exc:
            raise DesignError(str(exc)) from None
        if order == 2:
            raise DesignError("acceleration sensors need a feedthrough term; use velocity or displacement for design")
        C[i, order * n : (order + 1) * n] = coef
    return ModalStateSpace(A, B, C, omega.copy(), zeta_v, tuple(actuators), tuple(sensors), solution)


def instrumentation(
    scheme: str, actuators_x: Sequence[float], pairs: int | None = None
) -> tuple[list[Actuator], list[Sensor]]:
    """Collocated sensor-actuator pairs at the model's actuator positions.

    Parameters
    ----------
    scheme : {"disp-vel", "moment-rate"}
        ``disp-vel``: a point force with a displacement and a velocity sensor
        at each position (Eq. 9).  ``moment-rate``: a piezo patch with a
        collocated moment-rate sensor on each segment between consecutive
        positions, the first from x = 0 (Eq. 63), as in the paper's MIMO
        loaded-cantilever example.
    actuators_x : sequence of float
        Positions [m], ascending.
    pairs : int, optional
        Use the first N positions (1: SISO); all when omitted.
    """
    xs = sorted(float(x) for x in actuators_x)
    if pairs is not None:
        if not 1 <= pairs <= len(xs):
            raise DesignError(f"--pairs must be between 1 and {len(xs)} (the model's actuators_x), not {pairs}")
        xs = xs[:pairs]
    if not xs:
        raise DesignError("the model has no actuators_x")
    if scheme == "disp-vel":
        acts: list[Actuator] = [PointForce(x) for x in xs]
        sens: list[Sensor] = [s for x in xs for s in (Displacement(x), Velocity(x))]
    elif scheme == "moment-rate":
        ends = [0.0] + xs
        if any(b <= a for a, b in zip(ends, ends[1:])):
            raise DesignError("moment-rate patches need distinct positive actuators_x")
        acts = [MomentPair(a, b) for a, b in zip(ends, ends[1:])]
        sens = [MomentRate(a, b) for a, b in zip(ends, ends[1:])]
    else:
        raise DesignError(f"unknown sensing scheme {scheme!r}; choose one of {', '.join(SENSING_SCHEMES)}")
    return acts, sens
