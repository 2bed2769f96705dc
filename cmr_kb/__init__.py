"""cmr-kb: controller model replacement (CMR) for flexible structures.

Model families live as frames in a knowledge file, loaded into a discrimination
net with slot inheritance (:mod:`cmr_kb.kb`); beam finite elements give each
model's modal response (:mod:`cmr_kb.structures`); modal packets
(:mod:`cmr_kb.modal`) measured on the structure (:mod:`cmr_kb.measure`) drive a
heuristic search of the net for the model form that matches best
(:mod:`cmr_kb.identify`).

Reference: S. Hanagud, B. J. Glass and A. J. Calise, "Artificial
Intelligence-Based Model-Adaptive Approach to Flexible Structure Control",
J. Guidance, Control, and Dynamics.

The main entry points are importable from ``cmr_kb`` itself (loaded on first
use, so ``import cmr_kb`` stays light).  A clamped-free beam with EI = rhoA =
L = 1 has the first natural frequency omega_1 = (beta_1 L)^2 sqrt(EI / (rhoA
L^4)), beta_1 L = 1.8751 (the first root of 1 + cos x cosh x = 0); the second
root is 4.6941:

>>> import numpy as np
>>> import cmr_kb
>>> beam = cmr_kb.BeamSpec(length=1.0, EI=1.0, rhoA=1.0, elements=40, left="clamped")
>>> modes = cmr_kb.solve_modes(beam, 2)
>>> [round(float(w / beta**2), 4) for w, beta in zip(modes.omega, (1.8751, 4.6941))]
[1.0, 1.0]

The shipped knowledge file (the paper's manipulator link): a clamped link with
a tip mass, ClMass (EI = 7.875 N m^2, rhoA = 0.405 kg/m, L = 1 m, 0.04 kg at the
tip).  Its first frequency against the root of the tip-mass frequency equation
1 + cos x cosh x + mu x (cos x sinh x - sin x cosh x) = 0, mu = m / (rhoA L):

>>> from scipy.optimize import brentq
>>> kb = cmr_kb.load_knowledge(cmr_kb.default_knowledge_path())
>>> response = cmr_kb.modal_response(cmr_kb.spec_for_frame(kb, "ClMass"), kb.header.modes)
>>> mu = 0.04 / 0.405
>>> x = brentq(lambda x: 1 + np.cos(x) * np.cosh(x)
...            + mu * x * (np.cos(x) * np.sinh(x) - np.sin(x) * np.cosh(x)), 1.0, 2.0)
>>> round(float(response.omega[0] / (x**2 * np.sqrt(7.875 / 0.405))), 4)
1.0

A packet measured on that form is identified as that form, by the paper's
best-first search of the discrimination net (J of Eq. (56) at rounding level):

>>> packet = cmr_kb.ModalPacket.from_response(response.omega, response.shapes, response.sensors_x)
>>> found = cmr_kb.identify_model(kb, packet, "best-first")
>>> found.model, found.match, found.J < 1e-10
('ClMass', True, True)

and the output-feedback design for it (moment-rate sensing, energy weight, r =
1, 0.5 % structural damping) stabilizes the actual plant and damps its first
elastic mode beyond the open loop's 0.005:

>>> report = cmr_kb.design_controller(kb, "ClMass", damping_ratio=0.005, r=1.0, simulate=False)
>>> max(p.re for p in report.plant_loop.poles) < 0, report.plant_loop.poles[0].damping > 0.01
(True, True)
"""

from typing import TYPE_CHECKING, Any

from cmr_kb.errors import (
    CmrKbError,
    DesignError,
    InputFileNotFoundError,
    InputFormatError,
    KnowledgeFileError,
    ModelError,
    NotStabilizableError,
    PacketError,
    UnknownFrameError,
)
from cmr_kb.lazy import export_names, load_export

__version__ = "0.1.0"

# The API a user starts from, name -> the package that defines it (PEP 562: loaded
# on first use, so `import cmr_kb` and the lower layers' `from cmr_kb.errors import
# ...` stay light).
_EXPORTS = {
    # the knowledge base
    "KnowledgeBase": "cmr_kb.kb",
    "DiscriminationNet": "cmr_kb.kb",
    "load_knowledge": "cmr_kb.kb",
    "default_knowledge_path": "cmr_kb.kb",
    # beam models and their modes
    "BeamSpec": "cmr_kb.structures",
    "spec_for_frame": "cmr_kb.structures",
    "solve_modes": "cmr_kb.structures",
    "modal_response": "cmr_kb.structures",
    # modal data: the packet of measured modes
    "ModalPacket": "cmr_kb.modal",
    # measurement: packet files, plants, simulated tests, FRFs, modal extraction
    "load_packet": "cmr_kb.measure",
    "make_plant": "cmr_kb.measure",
    "simulate_test": "cmr_kb.measure",
    "estimate_frf": "cmr_kb.measure",
    "extract_modes": "cmr_kb.measure",
    # identification
    "SearchResult": "cmr_kb.identify",
    "identify_model": "cmr_kb.identify",
    "CycleResult": "cmr_kb.identify",
    "ParameterFit": "cmr_kb.identify",
    "estimate_est": "cmr_kb.identify",
    "identify_cycle": "cmr_kb.identify",
    "identify_parameters": "cmr_kb.identify",
    # controller design
    "DesignReport": "cmr_kb.control",
    "design_controller": "cmr_kb.control",
    "design_model": "cmr_kb.control",
    "output_feedback": "cmr_kb.control",
    # the rule-based monitor and the adaptive loop
    "Monitor": "cmr_kb.rules",
    "load_scenario": "cmr_kb.loop",
    "default_scenario_path": "cmr_kb.loop",
    "run_scenario": "cmr_kb.loop",
    "comparison_table": "cmr_kb.loop",
}

if TYPE_CHECKING:  # "X as X": re-exported for the type checker (the names load lazily at run time)
    from cmr_kb.control import DesignReport as DesignReport
    from cmr_kb.control import design_controller as design_controller
    from cmr_kb.control import design_model as design_model
    from cmr_kb.control import output_feedback as output_feedback
    from cmr_kb.identify import CycleResult as CycleResult
    from cmr_kb.identify import ParameterFit as ParameterFit
    from cmr_kb.identify import SearchResult as SearchResult
    from cmr_kb.identify import estimate_est as estimate_est
    from cmr_kb.identify import identify_cycle as identify_cycle
    from cmr_kb.identify import identify_model as identify_model
    from cmr_kb.identify import identify_parameters as identify_parameters
    from cmr_kb.kb import DiscriminationNet as DiscriminationNet
    from cmr_kb.kb import KnowledgeBase as KnowledgeBase
    from cmr_kb.kb import default_knowledge_path as default_knowledge_path
    from cmr_kb.kb import load_knowledge as load_knowledge
    from cmr_kb.loop import comparison_table as comparison_table
    from cmr_kb.loop import default_scenario_path as default_scenario_path
    from cmr_kb.loop import load_scenario as load_scenario
    from cmr_kb.loop import run_scenario as run_scenario
    from cmr_kb.measure import estimate_frf as estimate_frf
    from cmr_kb.measure import extract_modes as extract_modes
    from cmr_kb.measure import load_packet as load_packet
    from cmr_kb.measure import make_plant as make_plant
    from cmr_kb.measure import simulate_test as simulate_test
    from cmr_kb.modal import ModalPacket as ModalPacket
    from cmr_kb.rules import Monitor as Monitor
    from cmr_kb.structures import BeamSpec as BeamSpec
    from cmr_kb.structures import modal_response as modal_response
    from cmr_kb.structures import solve_modes as solve_modes
    from cmr_kb.structures import spec_for_frame as spec_for_frame

__all__ = [
    "CmrKbError",
    "DesignError",
    "InputFileNotFoundError",
    "InputFormatError",
    "KnowledgeFileError",
    "ModelError",
    "NotStabilizableError",
    "PacketError",
    "UnknownFrameError",
    "__version__",
    *_EXPORTS,
]


def __getattr__(name: str) -> Any:
    return load_export(globals(), _EXPORTS, name)


def __dir__() -> list[str]:
    return export_names(globals(), _EXPORTS)
