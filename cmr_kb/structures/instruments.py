"""Instrumentation of a beam: actuators and sensors, and their modal coefficients.

- :class:`PointForce` at x: modal force phi_i(x) f [N].
- :class:`MomentPair` between x1 and x2 (a piezo patch: equal and opposite
  moments at its ends): modal force (phi_i'(x2) - phi_i'(x1)) M [N m].
- :class:`Displacement`, :class:`Velocity`, :class:`Acceleration` at x:
  phi(x) times eta, eta_dot or eta_ddot [m, m/s, m/s^2], Eq. (9).
- :class:`MomentRate` over [x1, x2]: P (phi'(x2) - phi'(x1)) eta_dot, the
  difference of the slope rates over the sensor length, Eq. (63) [rad/s].
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal, Union, get_args

import numpy as np

from cmr_kb.structures.modal import ModalSolution

__all__ = [
    "PointForce",
    "MomentPair",
    "Displacement",
    "Velocity",
    "Acceleration",
    "MomentRate",
    "Actuator",
    "Sensor",
    "SensorKind",
    "SENSOR_KIND_NAMES",
    "SENSOR_KINDS",
    "SENSOR_DERIVATIVE",
    "sensor_kind",
    "actuator_coefficients",
    "sensor_coefficients",
]


@dataclass(frozen=True)
class PointForce:
    """A point force actuator at x [m]; input in N."""

    x: float

    def label(self) -> str:
        return f"force@{self.x:g}"


@dataclass(frozen=True)
class MomentPair:
    """Equal and opposite moments at x1 and x2 [m] (a piezo patch); input in N m."""

    x1: float
    x2: float

    def label(self) -> str:
        return f"moment[{self.x1:g},{self.x2:g}]"


# The sensors below are declared like the actuators above (a position and a label): alike in
# shape, each its own kind (one vocabulary: SENSOR_KINDS).
@dataclass(frozen=True)
class Displacement:
    """Displacement sensor at x [m]; output in m."""

    x: float

    def label(self) -> str:
        return f"w@{self.x:g}"


@dataclass(frozen=True)
class Velocity:
    """Velocity sensor at x [m]; output in m/s."""

    x: float

    def label(self) -> str:
        # w_dot, not w': in beam notation w' is the slope dw/dx.
        return f"w_dot@{self.x:g}"


@dataclass(frozen=True)
class MomentRate:
    """Moment-rate sensor on the segment from x1 to x2: P times the difference of the slope rates, Eq. (63).

    Attributes
    ----------
    x1, x2 : float
        The ends of the sensed segment [m].
    P : float
        The sensor gain.
    """

    x1: float
    x2: float
    P: float = 1.0

    def label(self) -> str:
        return f"mrate[{self.x1:g},{self.x2:g}]"


@dataclass(frozen=True)
class Acceleration:
    """Acceleration sensor at x [m]; output in m/s^2."""

    x: float

    def label(self) -> str:
        # w_ddot, not w'': in beam notation w'' is the curvature.
        return f"w_ddot@{self.x:g}"


Actuator = Union[PointForce, MomentPair]
Sensor = Union[Displacement, Velocity, Acceleration, MomentRate]

#: The sensor kinds, the one vocabulary of plants, time and FRF files, UFF records,
#: scenarios and the CLI.
SensorKind = Literal["displacement", "velocity", "acceleration", "moment_rate"]
SENSOR_KIND_NAMES: tuple[str, ...] = get_args(SensorKind)
#: The kinds read at one point x, by their sensor class (moment_rate spans [x1, x2]).
SENSOR_KINDS: dict[str, type] = {"displacement": Displacement, "velocity": Velocity, "acceleration": Acceleration}
#: k, the time derivative each kind reads: its FRF is (j w)^k times the receptance
#: (moment_rate reads the slope rate).
SENSOR_DERIVATIVE: dict[str, int] = {"displacement": 0, "velocity": 1, "acceleration": 2, "moment_rate": 1}

_KIND_OF_CLASS: dict[type, str] = {**{cls: kind for kind, cls in SENSOR_KINDS.items()}, MomentRate: "moment_rate"}


def sensor_kind(sensor: Sensor) -> str:
    """The kind name (one of :data:`SENSOR_KIND_NAMES`) of a sensor object."""
    try:
        return _KIND_OF_CLASS[type(sensor)]
    except KeyError:
        raise TypeError(f"unknown sensor {sensor!r}") from None


def actuator_coefficients(solution: ModalSolution, actuator: Actuator, n: int) -> np.ndarray:
    """Modal force per unit input of an actuator, for the first n modes."""
    if isinstance(actuator, PointForce):
        return solution.displacement_at([actuator.x])[0, :n]
    if isinstance(actuator, MomentPair):
        return solution.slope_at([actuator.x2])[0, :n] - solution.slope_at([actuator.x1])[0, :n]
    raise TypeError(f"unknown actuator {actuator!r}")


def sensor_coefficients(solution: ModalSolution, sensor: Sensor, n: int) -> tuple[np.ndarray, int]:
    """Modal coefficients of a sensor and the time derivative of eta it reads (0, 1 or 2)."""
    if isinstance(sensor, Displacement):
        return solution.displacement_at([sensor.x])[0, :n], 0
    if isinstance(sensor, Velocity):
        return solution.displacement_at([sensor.x])[0, :n], 1
    if isinstance(sensor, Acceleration):
        return solution.displacement_at([sensor.x])[0, :n], 2
    if isinstance(sensor, MomentRate):
        return sensor.P * (solution.slope_at([sensor.x2])[0, :n] - solution.slope_at([sensor.x1])[0, :n]), 1
    raise TypeError(f"unknown sensor {sensor!r}")
