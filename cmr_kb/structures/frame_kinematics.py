"""How many zero-frequency modes a frame has: its rigid-body motions and mechanisms.

A motion stores no strain energy exactly when every member moves rigidly. Member m,
moving rigidly, displaces a point p by

    d(p) = (a_x - phi (p_y - y_0), a_y + phi (p_x - x_0)),  rotation phi,     (K1)

about its start node (x_0, y_0). The unknowns are every member's (a_x, a_y, phi),
every node's (U, V) and every rotation DOF of the finite-element model; the
constraints say that member ends move with their node and their side's rotation,
that supports hold what they hold and that springs (joints, supports) do not
stretch. The count of zero-frequency modes is the null-space dimension of this
small system, computed independently of the eigen-solution it checks.
"""

from __future__ import annotations

import numpy as np

from cmr_kb.structures.frame_fe import FrameDofs
from cmr_kb.structures.frame_spec import FrameSpec

__all__ = ["zero_frequency_modes"]


def zero_frequency_modes(spec: FrameSpec, dofs: FrameDofs) -> int:
    """The dimension of the frame's rigid-body and mechanism motions (Eq. K1).

    Parameters
    ----------
    spec : FrameSpec
        The frame.
    dofs : FrameDofs
        Its finite-element DOF map (which rotations are distinct).
    """
    ends = {int(nodes[k, 2]) for nodes in dofs.member_nodes.values() for k in (0, -1)}
    rotation = {dof: i for i, dof in enumerate(sorted(ends | set(dofs.rotation.values())))}
    node = {name: len(rotation) + 2 * i for i, name in enumerate(dofs.translation)}
    member = {m.name: len(rotation) + 2 * len(node) + 3 * i for i, m in enumerate(spec.members)}
    n = len(rotation) + 2 * len(node) + 3 * len(member)
    rows: list[dict[int, float]] = []
    D = spec.size  # lengths in units of D: every coefficient is of order 1
    for m in spec.members:
        a = spec.node(m.start)
        col = member[m.name]
        for k, name in ((0, m.start), (-1, m.end)):
            end = spec.node(name)
            U, theta = node[name], rotation[int(dofs.member_nodes[m.name][k, 2])]
            rows.append({col: 1.0, col + 2: -(end.y - a.y) / D, U: -1.0})
            rows.append({col + 1: 1.0, col + 2: (end.x - a.x) / D, U + 1: -1.0})
            rows.append({col + 2: 1.0, theta: -1.0})
    for s in spec.supports:
        U = node[s.node]
        first = dofs.rotation.get(s.node)
        if s.kind in ("clamped", "pinned"):
            rows += [{U: 1.0}, {U + 1: 1.0}]
        if s.kind in ("roller", "sliding"):
            nx, ny = s.normal
            rows.append({U: nx, U + 1: ny})
        if s.kind == "spring":
            rows += [{U + i: 1.0} for i, k in enumerate((s.kx, s.ky)) if k > 0]
        holds_rotation = s.kind in ("clamped", "sliding") or (s.kind == "spring" and s.kr > 0)
        if holds_rotation and first is not None:
            rows.append({rotation[first]: 1.0})
    for joint in spec.joints:
        if joint.is_rigid or joint.coupling == 0:
            continue
        name = joint.members[0]
        k = 0 if spec.member(name).start == joint.node else -1
        second = rotation[int(dofs.member_nodes[name][k, 2])]
        rows.append({second: 1.0, rotation[dofs.rotation[joint.node]]: -1.0})
    C = np.zeros((len(rows), n))
    for i, entries in enumerate(rows):
        for j, value in entries.items():
            C[i, j] += value
    return int(n - np.linalg.matrix_rank(C))
