"""One vocabulary per quantity: sensor kinds, end conditions and the damping ratio.

Each is defined once (cmr_kb.structures.instruments, cmr_kb.kb.schema) and every
door that takes one checks it against that definition; ``damping_ratio`` is the
one public name of the modal damping ratio, the old ``zeta``/``--damping``
spellings still work with a deprecation warning.
"""

import argparse
import typing
import warnings

import numpy as np
import pytest

from cmr_kb.cli import build_parser
from cmr_kb.control import PointForce, Velocity, design_model, modal_state_space
from cmr_kb.errors import ModelError
from cmr_kb.kb.schema import END_CONDITIONS, FrameSlots
from cmr_kb.measure import SENSOR_KINDS
from cmr_kb.measure.frf import FRFData
from cmr_kb.structures import BeamSpec, solve_modes
from cmr_kb.structures.instruments import (
    SENSOR_DERIVATIVE,
    SENSOR_KIND_NAMES,
    Acceleration,
    Displacement,
    MomentRate,
    sensor_kind,
)


def _choices(parser: argparse.ArgumentParser, command: str, option: str) -> tuple:
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    action = next(a for a in sub.choices[command]._actions if option in a.option_strings)
    return tuple(action.choices)


def test_the_sensor_kinds_are_one_list_that_every_door_uses():
    assert SENSOR_KIND_NAMES == ("displacement", "velocity", "acceleration", "moment_rate")
    assert set(SENSOR_KINDS) == set(SENSOR_KIND_NAMES) - {"moment_rate"}
    # The CLI keeps its own tuple (importing the structures at parse time costs 1.8 s
    # of start-up); it must name the same kinds.
    assert set(_choices(build_parser(), "simulate", "--sensor")) == set(SENSOR_KINDS)
    assert [sensor_kind(s) for s in (Displacement(1.0), Acceleration(1.0), MomentRate(0.0, 1.0))] == [
        "displacement",
        "acceleration",
        "moment_rate",
    ]
    # k of H = (j w)^k times the receptance: 0, 1, 2 for w, w_dot, w_ddot; 1 for the slope rate.
    assert SENSOR_DERIVATIVE == {"displacement": 0, "velocity": 1, "acceleration": 2, "moment_rate": 1}
    frf = FRFData(np.array([0.0, 1.0]), np.ones((1, 2)), np.ones((1, 2)), (1.0,), "velocity", 1.0)
    assert frf.derivative_order == 1


def test_the_end_conditions_are_one_list_for_knowledge_files_and_specs():
    assert END_CONDITIONS == ("clamped", "pinned", "free", "sliding", "spring")
    assert typing.get_args(typing.get_args(FrameSlots.model_fields["left"].annotation)[0]) == END_CONDITIONS
    with pytest.raises(ModelError, match="is not one of clamped, pinned, free, sliding, spring"):
        BeamSpec(1.0, 1.0, 1.0, 4, left="welded")


def test_damping_ratio_is_the_keyword_and_zeta_a_deprecated_alias():
    sol = solve_modes(BeamSpec(1.0, 1.0, 1.0, 10, left="clamped"), 3)
    ss = modal_state_space(sol, [PointForce(1.0)], [Velocity(1.0)], damping_ratio=0.02)
    # The damping block of A = [[0, I], [-Omega^2, -2 zeta Omega]], Eq. (13).
    np.testing.assert_allclose(np.diag(ss.A[3:, 3:]), -2 * 0.02 * sol.omega[:3], rtol=1e-14)
    with pytest.warns(DeprecationWarning, match="'zeta' is deprecated, use 'damping_ratio'"):
        old = modal_state_space(sol, [PointForce(1.0)], [Velocity(1.0)], zeta=0.02)
    np.testing.assert_array_equal(old.A, ss.A)
    with pytest.raises(TypeError, match="both 'damping_ratio' and its deprecated spelling 'zeta'"):
        modal_state_space(sol, [PointForce(1.0)], [Velocity(1.0)], damping_ratio=0.02, zeta=0.02)


def test_design_model_takes_damping_ratio(beams_kb):
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        ss = design_model(beams_kb, "ClMass", damping_ratio=0.005)
    assert np.allclose(ss.zeta, 0.005)


def test_the_cli_spells_it_damping_ratio_and_still_reads_the_old_flags():
    parser = build_parser()
    assert parser.parse_args(["design", "ClMass", "--damping-ratio", "0.01"]).damping_ratio == 0.01
    assert parser.parse_args(["design", "ClMass", "--zeta", "0.01"]).damping_ratio == 0.01
    args = parser.parse_args(["simulate", "ClMass", "--damping", "0.02", "-o", "x.npz"])
    assert args.damping_ratio == 0.02
