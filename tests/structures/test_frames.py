"""Planar frames: the one-member case is the beam, the exact reference on three assemblies, refusals."""

import math

import numpy as np
import pytest

from cmr_kb.errors import ModelError
from cmr_kb.structures import BeamSpec, mac, solve_modes
from cmr_kb.structures.frame_fe import assemble_frame
from cmr_kb.structures.frame_modal import frame_modal_response, solve_frame_modes
from cmr_kb.structures.frame_spec import FrameNode, FrameSensor, FrameSpec, Joint, Member, PointMass, Support
from tests.structures.dynamic_stiffness import DynamicStiffnessModel
from tests.structures.frame_examples import (
    EA,
    EI,
    RHOA,
    four_bar,
    frame_of_beam,
    l_frame,
    portal,
    portal_on_a_roller,
    strip,
    two_link_arm,
)
from tests.structures.reference_values import LAMBDA

# -- the beam as the one-member case ------------------------------------------------------

BEAMS = [BeamSpec(1.0, EI, RHOA, 40, left=left, right=right) for left, right in sorted(LAMBDA)] + [
    BeamSpec(1.0, EI, RHOA, 40, left="clamped", tip_mass=0.04, tip_inertia=1e-5),
    BeamSpec(1.0, EI, RHOA, 40, left="spring", left_k=2e4, left_kr=30.0, masses=((0.35, 0.02, 1e-6),)),
    BeamSpec(1.0, EI, RHOA, 40, left="pinned", right="spring", right_k=500.0, right_kr=0.0),
    BeamSpec(1.0, EI, RHOA, 40, left="clamped", supports=(0.5,), masses=((0.8, 0.03, 0.0),)),
    BeamSpec(1.3, EI, RHOA, 160, left="clamped", tip_mass=0.04),  # the sparse eigen-solver on both paths
]


def bending_modes(sol):
    """Indices of the modes with no axial motion (u = 0 on every DOF), and the axial ones."""
    u = np.concatenate([nodes[:, 0] for nodes in sol.assembly.dofs.member_nodes.values()])
    axial = np.any(sol.vectors[u] != 0, axis=0)
    return np.flatnonzero(~axial), np.flatnonzero(axial)


@pytest.mark.parametrize("beam", BEAMS, ids=lambda b: f"{b.left}-{b.right}-{b.elements}")
def test_a_one_member_frame_along_x_has_the_beams_modes_within_1e12(beam):
    # The members' axial and bending DOFs decouple exactly along x, and the frame solves the
    # bending part as the beam path solves the beam (same matrices, order, shift and
    # solver). The axial modes are the extra ones; the axial_share flag finds them (a rigid
    # axial slide shares its kinetic energy with the point masses: 0.95 with 20 g on 405 g).
    n = 8
    ref = solve_modes(beam, n)
    sol = solve_frame_modes(frame_of_beam(beam), n)
    bending, axial = bending_modes(sol)
    assert np.all(sol.axial_share[bending] == 0) and np.all(sol.axial_share[axial] > 0.9)
    k = len(bending)
    assert k >= n - 1
    np.testing.assert_allclose(sol.omega[bending], ref.omega[:k], rtol=1e-12, atol=0)
    free_axial = beam.left in ("free", "spring") and beam.right in ("free", "spring")
    assert sol.rigid_body_modes == ref.rigid_body_modes + int(free_axial)
    # Shapes at points along the beam: w(x) of the beam, the transverse displacement of the frame.
    x = np.linspace(0.0, beam.length, 23)
    members = sol.spec.members
    sensors = []
    for xi in x:
        offset = 0.0
        for m in members:
            length = sol.spec.member_geometry(m.name)[0]
            if xi <= offset + length * (1 + 1e-12):
                sensors.append(FrameSensor(m.name, min(xi - offset, length), "transverse"))
                break
            offset += length
    w_beam = ref.displacement_at(x)[:, :k]
    w_frame = sol.shapes_at(sensors)[:, bending]
    np.testing.assert_allclose(w_frame, w_beam, rtol=0, atol=1e-12 * np.max(np.abs(w_beam)))


def test_the_beam_path_itself_is_unchanged():
    # The frame modules add to structures; the cantilever's published table still holds.
    sol = solve_modes(BeamSpec(1.0, 1.0, 1.0, 8, left="clamped"), 3)
    np.testing.assert_allclose(np.sqrt(sol.omega), [1.87510602, 4.69427880, 7.85714587], rtol=2e-8)


# -- the exact reference on assemblies -----------------------------------------------------

# (name, builder, zero-frequency modes). The unlocked elbow without a servo is a hinge: link 2
# swings freely about it, one zero-frequency mode.
ASSEMBLIES = [
    ("L-frame", l_frame, 0),
    ("portal", portal, 0),
    ("arm, elbow locked", lambda n: two_link_arm(n), 0),
    ("arm, elbow unlocked", lambda n: two_link_arm(n, locked=False), 1),
    ("arm, unlocked with servo, payload, gear", lambda n: two_link_arm(n, False, 2.0, 0.05, gear_ratio=3.0), 0),
    ("four-bar", four_bar, 1),
    ("portal on a roller, hinge and spring joints", portal_on_a_roller, 0),
]
SPLIT = 4  # reference pieces per member: the shapes are compared at their ends


@pytest.fixture(scope="module")
def references():
    out = {}
    for name, build, _ in ASSEMBLIES:
        model = DynamicStiffnessModel(build(SPLIT), SPLIT)
        # Zero frequencies are those below 0.01 rad/s, 1/600 of the lowest elastic one here.
        omega, zero = model.frequencies(6, omega_low=1e-2)
        out[name] = (model, omega, zero)
    return out


@pytest.mark.parametrize("name,build,zero", ASSEMBLIES, ids=[a[0] for a in ASSEMBLIES])
def test_first_six_frequencies_within_half_a_percent_and_mac_above_099(references, name, build, zero):
    # 12 elements a member. The goal is 0.5 %; the consistent-mass FE is an upper bound and
    # converges as O(h^4) in omega (next test). At 12 elements its worst error over the first
    # six modes is 1.7e-4 (L-frame), 1.1e-4 (portal), 1.2e-4, 1.8e-4 and 6.4e-5 (arm locked,
    # unlocked, unlocked with servo), 5.2e-5 and 5.7e-5 (four-bar, portal on a roller), so
    # 3e-4 is asserted besides the goal, with room for another BLAS. MAC on (u, v) at the reference's nodes (member ends and quarter points,
    # the L-frame's mass point) is above 0.9999999 in every mode; 0.9999 is asserted.
    model, omega, expected_zero = references[name]
    assert expected_zero == zero
    sol = solve_frame_modes(build(12), 6 + zero)
    assert sol.rigid_body_modes == zero
    fe = sol.omega[zero:]
    # Upper bounds, to the round-off of the solve: a held frame is solved without a shift,
    # whose Cholesky of K carries K's conditioning. Where a soft servo or spring joint holds
    # the frame (least pivot of K 3.7e-9 and 1.2e-9 of the largest: the arm with servo, the
    # portal on a roller) mode 1 comes out 3.4e-10 and 3.0e-9 below the exact value, on a
    # discretization error of 6e-5; elsewhere above it. 1e-8 bounds that round-off.
    assert np.all(fe >= omega * (1 - 1e-8))
    error = np.max(fe / omega - 1)
    assert error < 5e-3 and error < 3e-4, error
    points = [FrameSensor(member, s, d) for member, s, _ in model.points for d in ("x", "y")]
    shapes = sol.shapes_at(points)[:, zero:]
    macs = [mac(shapes[:, k], model.shape(omega[k])) for k in range(6)]
    assert min(macs) >= 0.99 and min(macs) > 0.9999, macs


@pytest.mark.parametrize("name,build", [ASSEMBLIES[1][:2], ASSEMBLIES[2][:2]], ids=["portal", "arm locked"])
def test_frame_frequencies_converge_as_h4(references, name, build):
    # Halving h divides the error in omega by ~16. Masses at nodes only: the L-frame's mass
    # inside an element puts a jump of shear force where the cubic has none, and its rates
    # at 6 -> 12 elements are 3.3-3.9.
    _, omega, _ = references[name]
    errors = np.array([solve_frame_modes(build(n), 6).omega / omega - 1 for n in (6, 12)])
    rates = np.log2(errors[0] / errors[1])
    assert np.all(rates > 3.7) and np.all(rates < 4.3), rates


# -- frame properties ----------------------------------------------------------------------


def test_modes_are_mass_normalized_and_orthogonal():
    sol = solve_frame_modes(two_link_arm(8, locked=False, servo=1.0, payload=0.1), 8)
    M, K = sol.assembly.M, sol.assembly.K
    np.testing.assert_allclose(sol.vectors.T @ (M @ sol.vectors), np.eye(8), atol=1e-10)
    np.testing.assert_allclose(sol.vectors.T @ (K @ sol.vectors), np.diag(sol.omega**2), atol=1e-8 * sol.omega[-1] ** 2)


def test_turning_the_frame_in_the_plane_changes_no_frequency():
    a = solve_frame_modes(l_frame(8), 8).omega
    b = solve_frame_modes(l_frame(8, angle=0.7), 8).omega
    np.testing.assert_allclose(b, a, rtol=1e-9)


def test_an_oblique_roller_holds_only_its_direction():
    # A member at 30 degrees, pinned at A, on a roller at B that holds the transverse
    # direction: the bending modes are the pinned-pinned beam's (the axial ones are a
    # clamped-free bar's, extra).
    c, s = math.cos(math.radians(30.0)), math.sin(math.radians(30.0))
    spec = FrameSpec(
        (FrameNode("A", 0.0, 0.0), FrameNode("B", c, s)),
        (Member("m", "A", "B", 1e4 * EI, EI, RHOA, 30),),
        supports=(Support("A", "pinned"), Support("B", "roller", direction=(-s, c))),
    )
    sol = solve_frame_modes(spec, 6)
    bending = sol.omega[sol.axial_share < 1e-6]
    ref = solve_modes(BeamSpec(1.0, EI, RHOA, 30, left="pinned", right="pinned"), len(bending)).omega
    np.testing.assert_allclose(bending, ref, rtol=1e-9)
    assert np.all(sol.axial_share[sol.axial_share >= 1e-6] > 1 - 1e-9)


def test_zero_frequency_modes_of_a_free_frame_and_a_hinge():
    free = FrameSpec((FrameNode("A", 0, 0), FrameNode("B", 1, 0.5)), (strip("m", "A", "B", 10),))
    sol = solve_frame_modes(free, 5)
    assert sol.rigid_body_modes == 3 and np.all(sol.omega[:3] == 0) and sol.omega[3] > 0
    hinged = two_link_arm(8, locked=False)
    assert solve_frame_modes(hinged, 4).rigid_body_modes == 1
    assert solve_frame_modes(two_link_arm(8, locked=False, servo=0.5), 4).rigid_body_modes == 0


def test_a_locked_elbow_is_the_rigid_frame_with_the_rotor_on_its_rotation():
    # Locked, the motor joint is rigid and its rotor's inertia sits on the elbow's one rotation:
    # the same as a rigid elbow with that rotary inertia added to the elbow's point mass.
    locked = two_link_arm(10)
    rigid = locked.with_changes(joints=(), masses=(PointMass(0.15, 1e-4 + 2e-4, node="E"),))
    np.testing.assert_allclose(solve_frame_modes(locked, 6).omega, solve_frame_modes(rigid, 6).omega, rtol=1e-12)


def test_the_response_at_sensors_is_cached_and_leaves_zero_frequency_modes_out():
    spec = two_link_arm(8, locked=False).with_changes(
        sensors=(
            FrameSensor("link2", 0.5, "transverse"),
            FrameSensor("link1", 0.3, "y"),
            FrameSensor("link2", 0.5, "rotation"),
        )
    )
    r = frame_modal_response(spec, 4)
    assert r.rigid_body_modes == 1 and r.shapes.shape == (4, 3) and np.all(r.omega > 0)
    assert frame_modal_response(spec, 4) is r
    sol = solve_frame_modes(spec, 5)
    np.testing.assert_allclose(r.shapes, sol.shapes_at(spec.sensors)[:, 1:].T, rtol=1e-12)
    # A tip sensor along y: x of the tip is c * axial - s * transverse in link 2's axes.
    tip = [FrameSensor("link2", 0.5, d) for d in ("axial", "transverse", "x", "y")]
    a, w, x, y = sol.shapes_at(tip)
    c, s = math.cos(math.radians(40.0)), math.sin(math.radians(40.0))
    np.testing.assert_allclose(x, c * a - s * w, atol=1e-14)
    np.testing.assert_allclose(y, s * a + c * w, atol=1e-14)
    np.testing.assert_allclose(np.stack([x, y]), sol.node_displacements("T"), atol=1e-14)


# -- refusals ------------------------------------------------------------------------------


def _two(**changes):
    base = dict(
        nodes=(FrameNode("A", 0.0, 0.0), FrameNode("B", 1.0, 0.0)),
        members=(strip("m", "A", "B", 4),),
        supports=(Support("A", "clamped"),),
    )
    base.update(changes)
    return base


REFUSED = [
    (_two(nodes=(FrameNode("A", 0.0, 0.0), FrameNode("B", 0.0, 0.0))), "member 'm' has no length"),
    (
        _two(
            nodes=(FrameNode("A", 0, 0), FrameNode("B", 1, 0), FrameNode("C", 2, 0), FrameNode("D", 3, 0)),
            members=(strip("m", "A", "B", 4), strip("n", "B", "C", 4)),
        ),
        "node 'D' is not connected",
    ),
    (
        _two(
            nodes=(FrameNode("A", 0, 0), FrameNode("B", 1, 0), FrameNode("C", 2, 0), FrameNode("D", 3, 0)),
            members=(strip("m", "A", "B", 4), strip("n", "C", "D", 4)),
        ),
        "the assembly is disconnected: node(s) 'C', 'D'",
    ),
    (_two(members=(Member("m", "A", "B", EA, 0.0, RHOA, 4),)), "member 'm': EI must be a positive"),
    (_two(members=(Member("m", "A", "B", -1.0, EI, RHOA, 4),)), "member 'm': EA must be a positive"),
    (_two(members=(Member("m", "A", "B", EA, EI, float("nan"), 4),)), "member 'm': rhoA must be a positive"),
    (_two(members=(Member("m", "A", "B", EA, EI, RHOA, 0),)), "elements must be an integer >= 1"),
    (_two(members=(Member("m", "A", "B", EA, EI, RHOA, 2001),)), "more than the mesh limit 2000"),
    (_two(members=(Member("m", "A", "X", EA, EI, RHOA, 4),)), "node 'X' is not declared"),
    (_two(members=(strip("m", "A", "B", 4), strip("m", "B", "A", 4))), "member 'm' is declared 2 times"),
    (_two(joints=(Joint("B", "weld", ("m",)),)), "kind 'weld' is not one of"),
    (_two(joints=(Joint("B", "hinge", ()),)), "names no member"),
    (_two(joints=(Joint("A", "hinge", ("x",)),)), "member 'x' does not end at that node"),
    (_two(joints=(Joint("B", "hinge", ("m",), rotor_inertia=1.0),)), "only a motor joint has a rotor inertia"),
    (_two(joints=(Joint("B", "hinge", ("m",), stiffness=5.0),)), "a hinge joint has no stiffness"),
    (_two(joints=(Joint("B", "motor", ("m",), gear_ratio=0.0),)), "gear_ratio must be a non-zero"),
    (_two(supports=(Support("A", "clamped"), Support("A", "pinned"))), "node 'A' has 2 supports"),
    (_two(supports=(Support("A", "roller", direction=(0.0, 0.0)),)), "direction must be a non-zero"),
    (_two(supports=(Support("A", "spring", kx=-1.0),)), "kx must be a non-negative"),
    (_two(masses=(PointMass(1.0, node="A", member="m"),)), "give either a node or a member, not both"),
    (_two(masses=(PointMass(1.0, member="m", s=1.5),)), "position s = 1.5 m is outside the member"),
    (_two(sensors=(FrameSensor("m", 0.5, "z"),)), "direction 'z' is not one of"),
    (_two(damping_ratio=1.0), "damping_ratio must be in [0, 1)"),
]


@pytest.mark.parametrize("fields,message", REFUSED, ids=[m for _, m in REFUSED])
def test_bad_frames_are_refused_in_one_line_naming_the_problem(fields, message):
    with pytest.raises(ModelError) as info:
        FrameSpec(**fields)
    assert message in str(info.value) and "\n" not in str(info.value)


def test_sizes_are_bounded_before_anything_is_built():
    nodes = tuple(FrameNode(f"n{i}", float(i), 0.0) for i in range(202))
    members = tuple(strip(f"m{i}", f"n{i}", f"n{i + 1}", 1) for i in range(201))
    with pytest.raises(ModelError, match="201 members, more than 200"):
        FrameSpec(nodes, members)
    with pytest.raises(ModelError, match="3 nodes for 1 members"):
        FrameSpec((FrameNode("A", 0, 0), FrameNode("B", 1, 0), FrameNode("C", 2, 0)), (strip("m", "A", "B", 1),))
    with pytest.raises(ModelError, match="2100 elements, more than the mesh limit 2000"):
        FrameSpec(nodes[:4], tuple(strip(f"m{i}", f"n{i}", f"n{i + 1}", 700) for i in range(3)))


def test_a_mechanism_with_no_mass_is_refused():
    # The hinge at the pinned node A puts the member on its second side; its first side
    # then turns with nothing on it.
    spec = FrameSpec(**_two(supports=(Support("A", "pinned"),), joints=(Joint("A", "hinge", ("m",)),)))
    with pytest.raises(ModelError, match="a mechanism with no mass at node 'A'"):
        assemble_frame(spec)
    # With the stator clamped (a shoulder motor), the same joint is a model.
    clamped = FrameSpec(**_two(joints=(Joint("A", "motor", ("m",), stiffness=3.0, locked=False),)))
    assert solve_frame_modes(clamped, 3).rigid_body_modes == 0


def test_a_massless_stator_on_a_spring_has_no_mode():
    # The member hinged at A to a stator held by a rotational spring only: the stator's
    # rotation has stiffness but no mass, so it has no finite frequency and no mode.
    spec = FrameSpec(
        **_two(
            joints=(Joint("A", "hinge", ("m",)),),
            supports=(Support("A", "spring", kx=1e5, ky=1e5, kr=3.0), Support("B", "pinned")),
        )
    )
    sol = solve_frame_modes(spec, 40)
    assert len(sol.omega) == sol.assembly.K_free.shape[0] - 1 and np.all(np.isfinite(sol.omega))


def test_a_sensor_off_its_member_is_refused():
    sol = solve_frame_modes(FrameSpec(**_two()), 2)
    with pytest.raises(ModelError, match="outside the member"):
        sol.shapes_at([FrameSensor("m", 2.0)])
