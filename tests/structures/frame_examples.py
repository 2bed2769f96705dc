"""Frames for the tests: aluminium strips like knowledge/beams.toml, and the beam as a one-member frame."""

from __future__ import annotations

import math

from cmr_kb.structures import BeamSpec
from cmr_kb.structures.frame_spec import FrameNode, FrameSpec, Joint, Member, PointMass, Support

#: An aluminium strip: EI = E b t^3 / 12 [N m^2], rhoA [kg/m], EA = E A with E = 70 GPa, A = 1.5e-4 m^2.
EI, RHOA, EA = 7.875, 0.405, 70e9 * 1.5e-4


def strip(name: str, start: str, end: str, elements: int) -> Member:
    return Member(name, start, end, EA, EI, RHOA, elements)


def l_frame(elements: int, angle: float = 0.0) -> FrameSpec:
    """A 1 m column clamped at its base, a 0.8 m arm rigidly on top, a 50 g mass on the arm; turned by ``angle``."""
    c, s = math.cos(angle), math.sin(angle)
    points = {"A": (0.0, 0.0), "B": (0.0, 1.0), "C": (0.8, 1.0)}
    nodes = tuple(FrameNode(n, c * x - s * y, s * x + c * y) for n, (x, y) in points.items())
    return FrameSpec(
        nodes,
        (strip("column", "A", "B", elements), strip("arm", "B", "C", elements)),
        supports=(Support("A", "clamped"),),
        masses=(PointMass(0.05, 0.0, member="arm", s=0.3),),
    )


def portal(elements: int) -> FrameSpec:
    """Two 1 m columns clamped at their feet, 1.2 m apart, a beam rigidly across their tops."""
    return FrameSpec(
        (FrameNode("A", 0.0, 0.0), FrameNode("B", 0.0, 1.0), FrameNode("C", 1.2, 1.0), FrameNode("D", 1.2, 0.0)),
        (strip("left", "A", "B", elements), strip("beam", "B", "C", elements), strip("right", "D", "C", elements)),
        supports=(Support("A", "clamped"), Support("D", "clamped")),
    )


def two_link_arm(
    elements: int, locked: bool = True, servo: float = 0.0, payload: float = 0.0, gear_ratio: float = 1.0
) -> FrameSpec:
    """Shoulder S clamped to a base, link 1 (0.6 m along x), an elbow motor E (150 g, its rotor
    2e-4 kg m^2), link 2 (0.5 m at 40 degrees), free tip T with an optional payload [kg]."""
    c, s = math.cos(math.radians(40.0)), math.sin(math.radians(40.0))
    masses = [PointMass(0.15, 1e-4, node="E")]
    if payload:
        masses.append(PointMass(payload, 2e-5, node="T"))
    return FrameSpec(
        (FrameNode("S", 0.0, 0.0), FrameNode("E", 0.6, 0.0), FrameNode("T", 0.6 + 0.5 * c, 0.5 * s)),
        (strip("link1", "S", "E", elements), strip("link2", "E", "T", elements)),
        joints=(
            Joint("E", "motor", ("link2",), stiffness=servo, rotor_inertia=2e-4, gear_ratio=gear_ratio, locked=locked),
        ),
        supports=(Support("S", "clamped"),),
        masses=tuple(masses),
    )


#: Beam end conditions as supports of a member along x. "sliding" also holds the axial
#: displacement, so the axial motion is not rigid; "spring" has no axial spring.
def _end_support(node: str, beam: BeamSpec, side: str) -> Support | None:
    end = getattr(beam, side)
    if end == "free":
        return None
    if end == "spring":
        return Support(node, "spring", ky=getattr(beam, f"{side}_k"), kr=getattr(beam, f"{side}_kr"))
    return Support(node, end, direction=(1.0, 0.0))


def frame_of_beam(beam: BeamSpec, EA: float = EA) -> FrameSpec:
    """The beam as a frame along x: one member, or one per span between its supports (at element nodes)."""
    h = beam.length / beam.elements
    cuts = [round(x / h) for x in beam.supports]
    stations = [0, *sorted(cuts), beam.elements]
    names = [f"n{k}" for k in range(len(stations))]
    nodes = tuple(
        FrameNode(n, k * h if 0 < k < beam.elements else (0.0 if k == 0 else beam.length), 0.0)
        for n, k in zip(names, stations)
    )
    members = tuple(
        Member(f"span{i}", names[i], names[i + 1], EA, beam.EI, beam.rhoA, stations[i + 1] - stations[i])
        for i in range(len(stations) - 1)
    )
    supports = [s for s in (_end_support(names[0], beam, "left"), _end_support(names[-1], beam, "right")) if s]
    supports += [Support(n, "roller", direction=(0.0, 1.0)) for n in names[1:-1]]
    masses = []
    if beam.tip_mass or beam.tip_inertia:
        masses.append(PointMass(beam.tip_mass, beam.tip_inertia, node=names[-1]))
    for x, m, J in beam.masses:
        span = max(i for i in range(len(members)) if stations[i] * h <= x)
        masses.append(PointMass(m, J, member=members[span].name, s=x - stations[span] * h))
    return FrameSpec(nodes, members, supports=tuple(supports), masses=tuple(masses))


def _portal_nodes() -> tuple[FrameNode, ...]:
    return (FrameNode("A", 0.0, 0.0), FrameNode("B", 0.0, 1.0), FrameNode("C", 1.2, 1.0), FrameNode("D", 1.2, 0.0))


def four_bar(elements: int) -> FrameSpec:
    """The portal on pinned feet with the beam hinged at both ends: a four-bar linkage (one mechanism)."""
    return FrameSpec(
        _portal_nodes(),
        (strip("left", "A", "B", elements), strip("beam", "B", "C", elements), strip("right", "D", "C", elements)),
        joints=(Joint("B", "hinge", ("beam",)), Joint("C", "hinge", ("beam",))),
        supports=(Support("A", "pinned"), Support("D", "pinned")),
    )


def portal_on_a_roller(elements: int) -> FrameSpec:
    """The portal clamped at A, on an oblique roller at D, the beam hinged to the right column
    at C and joined to the left one by a 20 N m/rad rotational spring at B."""
    return FrameSpec(
        _portal_nodes(),
        (strip("left", "A", "B", elements), strip("beam", "B", "C", elements), strip("right", "D", "C", elements)),
        joints=(Joint("C", "hinge", ("beam",)), Joint("B", "spring", ("left",), stiffness=20.0)),
        supports=(Support("A", "clamped"), Support("D", "roller", direction=(0.3, 1.0))),
    )
