"""A planar frame's full specification: nodes, members, joints, supports, masses, sensors.

A frame lies in the (x, y) plane. Members are straight Euler-Bernoulli bars between
two named nodes; every member end at a node shares the node's displacement (u, v).
Rotations are shared too unless a :class:`Joint` at the node separates some members'
ends from the others: a joint's *first side* is the members at the node it does not
name (with the node's support, point mass and rotational spring), its *second side*
the members it names (a motor's rotor side). All values are SI.

The specification is immutable and hashable, so modes can be cached per
(model, parameter set) as for a beam, and it refuses bad input with a one-line
:class:`~cmr_kb.errors.ModelError` before anything is allocated.
"""

from __future__ import annotations

import math
from collections import Counter
from dataclasses import dataclass, replace
from functools import cached_property
from typing import Any

from cmr_kb.errors import ModelError

__all__ = [
    "FrameNode",
    "Member",
    "Joint",
    "Support",
    "PointMass",
    "FrameSensor",
    "FrameSpec",
    "JOINT_KINDS",
    "SUPPORT_KINDS",
    "SENSOR_DIRECTIONS",
    "FRAME_MAX_ELEMENTS",
    "FRAME_MAX_MEMBERS",
    "FRAME_MAX_ITEMS",
]

JOINT_KINDS = ("rigid", "hinge", "spring", "motor")
SUPPORT_KINDS = ("clamped", "pinned", "roller", "sliding", "spring")
#: "transverse" and "axial" are in the member's own axes (transverse = +90 degrees from
#: start to end); "x", "y" are global; "rotation" is the section's rotation [rad].
SENSOR_DIRECTIONS = ("transverse", "axial", "x", "y", "rotation")
#: The mesh limit of a beam's ``elements`` slot (kb/schema.py) and of the simulated
#: plant (measure/plant.py), here over all members together.
FRAME_MAX_ELEMENTS = 2000
#: The rigid-body count (frame_kinematics) is a dense rank of about 6 columns a member.
FRAME_MAX_MEMBERS = 200
#: At most this many joints, supports, point masses or sensors each.
FRAME_MAX_ITEMS = 2000


def _positive(owner: str, name: str, value: float) -> None:
    if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
        raise ModelError(f"{owner}: {name} must be a positive finite number, not {value!r}")


def _non_negative(owner: str, name: str, value: float) -> None:
    if not (isinstance(value, (int, float)) and math.isfinite(value) and value >= 0):
        raise ModelError(f"{owner}: {name} must be a non-negative finite number, not {value!r}")


@dataclass(frozen=True)
class FrameNode:
    """A node of the frame at (x, y) [m]; members start and end at nodes."""

    name: str
    x: float
    y: float


@dataclass(frozen=True)
class Member:
    """A straight member from node ``start`` to node ``end``, meshed in equal elements.

    Attributes
    ----------
    name, start, end : str
        The member's name and its end nodes' names.
    EA : float
        Axial stiffness [N].
    EI : float
        Bending stiffness [N m^2].
    rhoA : float
        Mass per unit length [kg/m].
    elements : int
        Number of elements (axial: linear; bending: Hermite cubic).
    """

    name: str
    start: str
    end: str
    EA: float
    EI: float
    rhoA: float
    elements: int


@dataclass(frozen=True)
class Joint:
    """A rotational joint at ``node`` between its first side and the ``members`` it names.

    Attributes
    ----------
    node : str
        Where the joint is.
    kind : {"rigid", "hinge", "spring", "motor"}
        "rigid": one rotation; "hinge": independent rotations; "spring": a rotational
        spring ``stiffness`` between them; "motor": rigid when ``locked``, else a hinge
        with a servo spring ``stiffness`` and the rotor's inertia.
    members : tuple of str
        The members on the second side (the motor's rotor side).
    stiffness : float
        Spring or servo stiffness [N m/rad] on the relative rotation theta_2 - theta_1.
    rotor_inertia : float
        The motor's rotor inertia J_r [kg m^2] (kind "motor", locked or not).
    gear_ratio : float
        n in the rotor angle theta_r = theta_1 + n (theta_2 - theta_1); 1 for a direct drive,
        where the rotor turns with the second side.
    locked : bool
        Whether a motor joint is locked (rigid).
    """

    node: str
    kind: str
    members: tuple[str, ...]
    stiffness: float = 0.0
    rotor_inertia: float = 0.0
    gear_ratio: float = 1.0
    locked: bool = True

    def __post_init__(self) -> None:
        if isinstance(self.members, list):
            object.__setattr__(self, "members", tuple(self.members))

    @property
    def is_rigid(self) -> bool:
        """The two sides share one rotation (a rigid joint or a locked motor)."""
        return self.kind == "rigid" or (self.kind == "motor" and self.locked)

    @property
    def coupling(self) -> float:
        """The stiffness on the relative rotation [N m/rad] (0 where it has none or is rigid)."""
        if self.kind == "spring" or (self.kind == "motor" and not self.locked):
            return self.stiffness
        return 0.0


@dataclass(frozen=True)
class Support:
    """A support of ``node``'s first side.

    Attributes
    ----------
    node : str
        The supported node.
    kind : {"clamped", "pinned", "roller", "sliding", "spring"}
        "clamped": u = v = theta = 0; "pinned": u = v = 0; "roller": the displacement
        along ``direction`` is 0; "sliding": that and theta = 0; "spring": springs
        ``kx``, ``ky`` [N/m] and ``kr`` [N m/rad] to the ground.
    direction : tuple of float
        The held direction (nx, ny) of a roller or sliding support, normalized on use;
        (0, 1), vertical, unless given.
    kx, ky, kr : float
        Spring stiffnesses of kind "spring".
    """

    node: str
    kind: str
    direction: tuple[float, float] = (0.0, 1.0)
    kx: float = 0.0
    ky: float = 0.0
    kr: float = 0.0

    def __post_init__(self) -> None:
        if isinstance(self.direction, list):
            object.__setattr__(self, "direction", tuple(self.direction))

    @property
    def normal(self) -> tuple[float, float]:
        """The held direction as a unit vector."""
        nx, ny = (float(d) for d in self.direction)
        norm = math.hypot(nx, ny)
        return nx / norm, ny / norm


@dataclass(frozen=True)
class PointMass:
    """A point mass ``m`` [kg] with rotary inertia ``J`` [kg m^2].

    At ``node`` (on its first side's rotation), or on ``member`` at distance ``s`` [m]
    from its start node.
    """

    m: float
    J: float = 0.0
    node: str | None = None
    member: str | None = None
    s: float = 0.0


@dataclass(frozen=True)
class FrameSensor:
    """A measurement point on ``member`` at distance ``s`` [m] from its start, in ``direction``."""

    member: str
    s: float
    direction: str = "transverse"


@dataclass(frozen=True)
class FrameSpec:
    """Everything needed to build the finite-element model of a planar frame.

    Attributes
    ----------
    nodes : tuple of FrameNode
    members : tuple of Member
    joints : tuple of Joint
        Nodes without a joint are rigid.
    supports : tuple of Support
        At most one a node.
    masses : tuple of PointMass
    sensors : tuple of FrameSensor
    damping_ratio : float
        Modal damping ratio zeta of every mode.
    """

    nodes: tuple[FrameNode, ...]
    members: tuple[Member, ...]
    joints: tuple[Joint, ...] = ()
    supports: tuple[Support, ...] = ()
    masses: tuple[PointMass, ...] = ()
    sensors: tuple[FrameSensor, ...] = ()
    damping_ratio: float = 0.0

    def __post_init__(self) -> None:
        # Sizes first, so nothing below (nor the assembly) runs on an unbounded input.
        for name in ("nodes", "members", "joints", "supports", "masses", "sensors"):
            value = getattr(self, name)
            if not isinstance(value, tuple):
                if not isinstance(value, (list, tuple)):
                    raise ModelError(f"{name} must be a sequence, not {type(value).__name__}")
                object.__setattr__(self, name, tuple(value))  # hashable, for the response cache
        if not self.members:
            raise ModelError("the frame has no member")
        if len(self.members) > FRAME_MAX_MEMBERS:
            raise ModelError(f"the frame has {len(self.members)} members, more than {FRAME_MAX_MEMBERS}")
        for name in ("joints", "supports", "masses", "sensors"):
            if len(getattr(self, name)) > FRAME_MAX_ITEMS:
                raise ModelError(f"the frame has {len(getattr(self, name))} {name}, more than {FRAME_MAX_ITEMS}")
        if len(self.nodes) > 2 * len(self.members):
            raise ModelError(
                f"the frame has {len(self.nodes)} nodes for {len(self.members)} members: some are not connected"
            )
        for member in self.members:
            if isinstance(member.elements, bool) or not isinstance(member.elements, int) or member.elements < 1:
                raise ModelError(f"member {member.name!r}: elements must be an integer >= 1, not {member.elements!r}")
        total = sum(m.elements for m in self.members)
        if total > FRAME_MAX_ELEMENTS:
            raise ModelError(f"the frame has {total} elements, more than the mesh limit {FRAME_MAX_ELEMENTS}")
        if not 0.0 <= self.damping_ratio < 1.0:
            raise ModelError(f"damping_ratio must be in [0, 1), not {self.damping_ratio}")
        self._check_nodes_and_members()
        self._check_joints()
        self._check_supports()
        self._check_masses_and_sensors()

    # -- lookups ---------------------------------------------------------------------
    def node(self, name: str) -> FrameNode:
        """The node called ``name``."""
        return self._nodes[name]

    def member(self, name: str) -> Member:
        """The member called ``name``."""
        return self._members[name]

    @cached_property
    def _nodes(self) -> dict[str, FrameNode]:
        return {n.name: n for n in self.nodes}

    @cached_property
    def _members(self) -> dict[str, Member]:
        return {m.name: m for m in self.members}

    def member_geometry(self, name: str) -> tuple[float, float, float]:
        """Length L [m] and direction cosines (c, s) of member ``name`` (Eq. F1 of frame_fe)."""
        member = self.member(name)
        a, b = self.node(member.start), self.node(member.end)
        dx, dy = b.x - a.x, b.y - a.y
        length = math.hypot(dx, dy)
        return length, dx / length, dy / length

    @property
    def size(self) -> float:
        """The diagonal of the nodes' bounding box D [m], the frame's length scale."""
        xs = [n.x for n in self.nodes]
        ys = [n.y for n in self.nodes]
        return math.hypot(max(xs) - min(xs), max(ys) - min(ys))

    def members_at(self, node: str) -> list[str]:
        """The members with an end at ``node``, in member order."""
        return [m.name for m in self.members if node in (m.start, m.end)]

    def with_changes(self, **changes: Any) -> "FrameSpec":
        """A copy with some fields replaced (a new parameter set)."""
        return replace(self, **changes)

    # -- validation ------------------------------------------------------------------
    def _check_nodes_and_members(self) -> None:
        for name, count in Counter(n.name for n in self.nodes).items():
            if count > 1:
                raise ModelError(f"node {name!r} is declared {count} times")
        for name, count in Counter(m.name for m in self.members).items():
            if count > 1:
                raise ModelError(f"member {name!r} is declared {count} times")
        for n in self.nodes:
            if not all(isinstance(v, (int, float)) and math.isfinite(v) for v in (n.x, n.y)):
                raise ModelError(f"node {n.name!r}: coordinates must be finite numbers, not ({n.x!r}, {n.y!r})")
        nodes = self._nodes
        for m in self.members:
            owner = f"member {m.name!r}"
            for end in (m.start, m.end):
                if end not in nodes:
                    raise ModelError(f"{owner}: node {end!r} is not declared")
            for name in ("EA", "EI", "rhoA"):
                _positive(owner, name, getattr(m, name))
        size = self.size
        for m in self.members:
            a, b = nodes[m.start], nodes[m.end]
            length = math.hypot(b.x - a.x, b.y - a.y)
            if m.start == m.end or not length > 1e-9 * size:
                raise ModelError(
                    f"member {m.name!r} has no length: its nodes {m.start!r} and {m.end!r} are at one point"
                )
            if not math.isfinite(m.EI / (m.rhoA * length**4)) or not math.isfinite(m.EA / (m.rhoA * length**2)):
                raise ModelError(f"member {m.name!r}: EA, EI and rhoA are too far apart in scale for double precision")
        used = {end for m in self.members for end in (m.start, m.end)}
        for n in self.nodes:
            if n.name not in used:
                raise ModelError(f"node {n.name!r} is not connected: no member starts or ends there")
        # One connected assembly: joints are rotational, so members meeting at a node connect.
        reached = {self.members[0].start}
        frontier = [self.members[0].start]
        adjacent: dict[str, list[str]] = {n.name: [] for n in self.nodes}
        for m in self.members:
            adjacent[m.start].append(m.end)
            adjacent[m.end].append(m.start)
        while frontier:
            for other in adjacent[frontier.pop()]:
                if other not in reached:
                    reached.add(other)
                    frontier.append(other)
        apart = [n.name for n in self.nodes if n.name not in reached]
        if apart:
            raise ModelError(
                f"the assembly is disconnected: node(s) {', '.join(map(repr, apart))} are not joined to node "
                f"{self.members[0].start!r} by members"
            )

    def _check_joints(self) -> None:
        nodes = self._nodes
        second_side: set[tuple[str, str]] = set()
        for j in self.joints:
            owner = f"joint at node {j.node!r}"
            if j.node not in nodes:
                raise ModelError(f"{owner}: the node is not declared")
            if j.kind not in JOINT_KINDS:
                raise ModelError(f"{owner}: kind {j.kind!r} is not one of {', '.join(JOINT_KINDS)}")
            if not j.members:
                raise ModelError(f"{owner}: names no member for its second side")
            here = self.members_at(j.node)
            for name in j.members:
                if name not in here:
                    raise ModelError(f"{owner}: member {name!r} does not end at that node")
                if (j.node, name) in second_side:
                    raise ModelError(f"{owner}: member {name!r} is on the second side of two joints")
                second_side.add((j.node, name))
            for name in ("stiffness", "rotor_inertia"):
                _non_negative(owner, name, getattr(j, name))
            if not (isinstance(j.gear_ratio, (int, float)) and math.isfinite(j.gear_ratio) and j.gear_ratio != 0):
                raise ModelError(f"{owner}: gear_ratio must be a non-zero finite number, not {j.gear_ratio!r}")
            if j.stiffness and j.kind in ("rigid", "hinge"):
                raise ModelError(f"{owner}: a {j.kind} joint has no stiffness; a rotational spring is kind 'spring'")
            if j.rotor_inertia and j.kind != "motor":
                raise ModelError(f"{owner}: only a motor joint has a rotor inertia")
            if not isinstance(j.locked, bool):
                raise ModelError(f"{owner}: locked must be true or false, not {j.locked!r}")

    def _check_supports(self) -> None:
        nodes = self._nodes
        for node, count in Counter(s.node for s in self.supports).items():
            if count > 1:
                raise ModelError(f"node {node!r} has {count} supports; at most one a node")
        for s in self.supports:
            owner = f"support at node {s.node!r}"
            if s.node not in nodes:
                raise ModelError(f"{owner}: the node is not declared")
            if s.kind not in SUPPORT_KINDS:
                raise ModelError(f"{owner}: kind {s.kind!r} is not one of {', '.join(SUPPORT_KINDS)}")
            for name in ("kx", "ky", "kr"):
                _non_negative(owner, name, getattr(s, name))
            if s.kind in ("roller", "sliding"):
                d = s.direction
                if not (len(d) == 2 and all(math.isfinite(v) for v in d) and math.hypot(*d) > 0):
                    raise ModelError(f"{owner}: direction must be a non-zero finite (nx, ny), not {d!r}")

    def _check_masses_and_sensors(self) -> None:
        nodes = self._nodes
        for pm in self.masses:
            owner = "point mass at " + (f"node {pm.node!r}" if pm.node is not None else f"member {pm.member!r}")
            _non_negative(owner, "m", pm.m)
            _non_negative(owner, "J", pm.J)
            if (pm.node is None) == (pm.member is None):
                raise ModelError(f"{owner}: give either a node or a member, not {'both' if pm.node else 'neither'}")
            if pm.node is not None and pm.node not in nodes:
                raise ModelError(f"{owner}: the node is not declared")
            if pm.member is not None:
                self.check_position(owner, pm.member, pm.s)
        for sensor in self.sensors:
            owner = f"sensor on member {sensor.member!r}"
            if sensor.direction not in SENSOR_DIRECTIONS:
                raise ModelError(
                    f"{owner}: direction {sensor.direction!r} is not one of {', '.join(SENSOR_DIRECTIONS)}"
                )
            self.check_position(owner, sensor.member, sensor.s)

    def check_position(self, owner: str, member: str, s: float) -> None:
        """Refuse a position ``s`` [m] that is not on ``member`` (``owner`` names who asks)."""
        if member not in self._members:
            raise ModelError(f"{owner}: the member is not declared")
        length, _, _ = self.member_geometry(member)
        if not (isinstance(s, (int, float)) and -1e-12 * length <= s <= length * (1 + 1e-12)):
            raise ModelError(f"{owner}: position s = {s!r} m is outside the member [0, {length:g}] m")
