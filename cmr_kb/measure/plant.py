"""The "actual" plant: a frame of the knowledge file, its slots overridden, meshed finer.

The paper's actual structure is a large finite-element model, finer than the
models of R (Sec. VI).  A plant is a frame plus slot overrides (for example
EI 6% higher, a heavier tip mass), meshed at 4x the frame's elements by
default, with modal damping, a point-force actuator and sensors at the frame's
``sensors_x``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Mapping

from cmr_kb.errors import ModelError
from cmr_kb.kb.frames import KnowledgeBase
from cmr_kb.structures.instruments import Acceleration, Actuator, Displacement, PointForce, Sensor, Velocity
from cmr_kb.structures.modal import ModalSolution, solve_modes
from cmr_kb.structures.spec import BeamSpec, spec_for_frame

__all__ = ["Plant", "make_plant", "SENSOR_KINDS"]

SENSOR_KINDS = {"displacement": Displacement, "velocity": Velocity, "acceleration": Acceleration}


@dataclass
class Plant:
    """A plant to test: its finite-element model, actuator and sensors.

    Attributes
    ----------
    frame : str
        The frame it is based on.
    spec : BeamSpec
        Its full specification (fine mesh, overrides applied).
    actuator : Actuator
        Where the excitation enters (a point force).
    sensors : list of Sensor
        What is measured.
    overrides : dict
        The slot overrides applied to the frame.
    """

    frame: str
    spec: BeamSpec
    actuator: Actuator
    sensors: list[Sensor]
    overrides: dict[str, Any] = field(default_factory=dict)
    _solution: ModalSolution | None = field(default=None, repr=False)

    @property
    def solution(self) -> ModalSolution:
        """All modes of the plant (computed once)."""
        if self._solution is None:
            self._solution = solve_modes(self.spec, 2 * (self.spec.elements + 1))
        return self._solution

    @property
    def sensors_x(self) -> tuple[float, ...]:
        return tuple(s.x for s in self.sensors)


def make_plant(kb: KnowledgeBase, frame: str, overrides: Mapping[str, Any] | None = None,
               elements: int | None = None, damping_ratio: float | None = None,
               sensor: str = "acceleration", excitation_x: float | None = None) -> Plant:
    """A plant from a frame: overrides, ``elements`` (default 4x the frame's), damping and instrumentation.

    Parameters
    ----------
    kb : KnowledgeBase
        The knowledge base.
    frame : str
        Frame name.
    overrides : mapping, optional
        Slot overrides (a parameter set different from the knowledge file's).
    elements : int, optional
        Mesh of the plant.
    damping_ratio : float, optional
        Modal damping of every mode.
    sensor : {"acceleration", "velocity", "displacement"}
        Sensor type at each of the frame's ``sensors_x``.
    excitation_x : float, optional
        Where the point force acts [m] (default: the frame's ``excitation_x``,
        else the outermost actuator position).
    """
    if sensor not in SENSOR_KINDS:
        raise ModelError(f"sensor must be one of {', '.join(SENSOR_KINDS)}, not {sensor!r}")
    slots = dict(overrides or {})
    base = spec_for_frame(kb, frame, slots)
    slots["elements"] = elements or 4 * base.elements
    if damping_ratio is not None:
        slots["damping_ratio"] = damping_ratio
    spec = spec_for_frame(kb, frame, slots)
    x_exc = excitation_x if excitation_x is not None else (
        spec.excitation_x if spec.excitation_x is not None else max(spec.actuators_x or (spec.length,)))
    if not 0 <= x_exc <= spec.length:
        raise ModelError(f"excitation at x = {x_exc:g} m is outside the beam [0, {spec.length:g}] m")
    sensors = [SENSOR_KINDS[sensor](x) for x in spec.sensors_x]
    return Plant(frame, spec, PointForce(x_exc), sensors, dict(overrides or {}))
