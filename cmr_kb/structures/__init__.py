"""Beam finite elements, modal analysis and responses at sensors."""

from cmr_kb.structures.beam_fe import (
    BeamAssembly,
    assemble,
    element_mass,
    element_stiffness,
    hermite_shape,
    locate,
)
from cmr_kb.structures.describe import PHYSICS_DEFAULTS, describe_frame, describe_modes
from cmr_kb.structures.instruments import (
    SENSOR_DERIVATIVE,
    SENSOR_KIND_NAMES,
    SENSOR_KINDS,
    Acceleration,
    Actuator,
    Displacement,
    MomentPair,
    MomentRate,
    PointForce,
    Sensor,
    SensorKind,
    Velocity,
    actuator_coefficients,
    sensor_coefficients,
    sensor_kind,
)
from cmr_kb.structures.mac import mac, mac_matrix
from cmr_kb.structures.modal import (
    EIGENSOLVERS,
    RIGID_BODY_TOLERANCE,
    SPARSE_FROM_ELEMENTS,
    ModalResponse,
    ModalSolution,
    check_solvable,  # noqa: F401 -- exported
    clear_response_cache,
    modal_response,
    solve_modes,
)
from cmr_kb.structures.spec import BeamSpec, check_overrides, spec_for_frame

__all__ = [
    "Acceleration",
    "Actuator",
    "Displacement",
    "MomentPair",
    "MomentRate",
    "PointForce",
    "Sensor",
    "SensorKind",
    "SENSOR_DERIVATIVE",
    "SENSOR_KIND_NAMES",
    "SENSOR_KINDS",
    "Velocity",
    "actuator_coefficients",
    "sensor_coefficients",
    "sensor_kind",
    "PHYSICS_DEFAULTS",
    "RIGID_BODY_TOLERANCE",
    "EIGENSOLVERS",
    "SPARSE_FROM_ELEMENTS",
    "BeamAssembly",
    "BeamSpec",
    "ModalResponse",
    "ModalSolution",
    "assemble",
    "clear_response_cache",
    "describe_frame",
    "describe_modes",
    "element_mass",
    "element_stiffness",
    "hermite_shape",
    "locate",
    "mac",
    "mac_matrix",
    "modal_response",
    "solve_modes",
    "spec_for_frame",
    "check_overrides",
]

# Planar frames: members, joints and supports (frame_spec), their elements (frame_fe) and modes (frame_modal).
from cmr_kb.structures.frame_fe import FrameAssembly, assemble_frame
from cmr_kb.structures.frame_modal import (
    FrameModes,
    FrameResponse,
    clear_frame_response_cache,
    frame_modal_response,
    solve_frame_modes,
)
from cmr_kb.structures.frame_spec import FrameNode, FrameSensor, FrameSpec, Joint, Member, PointMass, Support

__all__ += [
    "FrameAssembly",
    "FrameModes",
    "FrameNode",
    "FrameResponse",
    "FrameSensor",
    "FrameSpec",
    "Joint",
    "Member",
    "PointMass",
    "Support",
    "assemble_frame",
    "clear_frame_response_cache",
    "frame_modal_response",
    "solve_frame_modes",
]
