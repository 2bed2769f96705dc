"""Planar frame finite elements: an axial bar plus an Euler-Bernoulli beam, rotated into the plane.

A member from (x1, y1) to (x2, y2) has length L and direction cosines

    c = (x2 - x1) / L,  s = (y2 - y1) / L.                                    (F1)

Each element node carries the global displacements (u, v) [m] and the rotation
theta [rad]. In the member's axes the element DOFs are (a1, w1, theta1, a2, w2,
theta2): a axial, w transverse (+90 degrees from the member's direction),

    (a, w) = R (u, v),  R = [[c, s], [-s, c]].                                (F2)

The local stiffness and consistent mass are the bar's,

    k_a = EA / h [[1, -1], [-1, 1]],  m_a = rhoA h / 6 [[2, 1], [1, 2]],       (F3)

on (a1, a2) and the Hermite-cubic beam's (beam_fe.element_stiffness, element_mass)
on (w1, theta1, w2, theta2); the global element matrices are T' k T with T =
diag(R, 1, R, 1) (F4). Both parts converge from above, the bending part as
O(h^4) in the eigenvalues.

Degrees of freedom are numbered member by member along each member (its start
node, the interior nodes, its end node), so a one-member frame has the beam's
DOF order. Supports and the rigid/hinged state of joints are applied through a
sparse map u = T q from free coordinates q to all DOFs.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property

import numpy as np
import scipy.sparse

from cmr_kb.errors import ModelError
from cmr_kb.structures.beam_fe import element_mass, element_stiffness, hermite_shape
from cmr_kb.structures.frame_spec import FrameSpec, Joint

__all__ = [
    "frame_element_stiffness",
    "frame_element_mass",
    "frame_element_axial_stiffness",
    "frame_element_axial_mass",
    "element_rotation",
    "FrameDofs",
    "FrameAssembly",
    "assemble_frame",
    "number_dofs",
    "member_point",
]

# Local DOF positions: axial (a1, a2) and bending (w1, theta1, w2, theta2).
_AXIAL = np.array([0, 3])
_BENDING = np.array([1, 2, 4, 5])


def element_rotation(c: float, s: float) -> np.ndarray:
    """T of Eq. (F4): local (a, w, theta) of both nodes from global (u, v, theta), shape (6, 6)."""
    R = np.array([[c, s, 0.0], [-s, c, 0.0], [0.0, 0.0, 1.0]])
    T = np.zeros((6, 6))
    T[:3, :3] = R
    T[3:, 3:] = R
    return T


def _local(axial: np.ndarray, bending: np.ndarray) -> np.ndarray:
    k = np.zeros((6, 6))
    k[np.ix_(_AXIAL, _AXIAL)] = axial
    k[np.ix_(_BENDING, _BENDING)] = bending
    return k


def frame_element_axial_stiffness(EA: float, h: float, c: float, s: float) -> np.ndarray:
    """The bar part of Eq. (F3) alone, global [N/m], shape (6, 6) (for the axial energy share)."""
    T = element_rotation(c, s)
    return T.T @ _local(EA / h * np.array([[1.0, -1.0], [-1.0, 1.0]]), np.zeros((4, 4))) @ T


def frame_element_axial_mass(rhoA: float, h: float, c: float, s: float) -> np.ndarray:
    """The bar part of the consistent mass (Eq. F3) alone, global [kg], shape (6, 6)."""
    T = element_rotation(c, s)
    return T.T @ _local(rhoA * h / 6.0 * np.array([[2.0, 1.0], [1.0, 2.0]]), np.zeros((4, 4))) @ T


def frame_element_stiffness(EA: float, EI: float, h: float, c: float, s: float) -> np.ndarray:
    """Global element stiffness T' k T of Eqs. (F3, F4) [N/m, N, N m], shape (6, 6).

    Parameters
    ----------
    EA, EI : float
        Axial [N] and bending [N m^2] stiffness.
    h : float
        Element length [m].
    c, s : float
        Direction cosines of Eq. (F1).
    """
    T = element_rotation(c, s)
    k = _local(EA / h * np.array([[1.0, -1.0], [-1.0, 1.0]]), element_stiffness(EI, h))
    return T.T @ k @ T


def frame_element_mass(rhoA: float, h: float, c: float, s: float) -> np.ndarray:
    """Global consistent element mass T' m T of Eqs. (F3, F4) [kg, kg m, kg m^2], shape (6, 6)."""
    T = element_rotation(c, s)
    m = _local(rhoA * h / 6.0 * np.array([[2.0, 1.0], [1.0, 2.0]]), element_mass(rhoA, h))
    return T.T @ m @ T


@dataclass(frozen=True)
class FrameDofs:
    """Where each node's degrees of freedom are.

    Attributes
    ----------
    n_dof : int
        All DOFs.
    member_nodes : dict of str to ndarray
        Per member, shape (elements + 1, 3): the (u, v, theta) DOFs of its element nodes
        from start to end; theta is the rotation of the member's own side of a joint.
    translation : dict of str to (int, int)
        Per frame node, its (u, v) DOFs.
    rotation : dict of str to int
        Per frame node, the rotation DOF of its first side (absent when nothing rotates
        with it: every member at the node is on a joint's second side and no support,
        spring, inertia or joint acts on it).
    """

    n_dof: int
    member_nodes: dict[str, np.ndarray]
    translation: dict[str, tuple[int, int]]
    rotation: dict[str, int]


def number_dofs(spec: FrameSpec) -> FrameDofs:
    """The DOF map of a frame: along each member in member order, joints' sides apart."""
    # A member end's rotation is its node's first side (key (node, -1)) or the second side
    # of the joint that names it (key (node, joint index)).
    side: dict[tuple[str, str], int] = {}
    for i, joint in enumerate(spec.joints):
        if not joint.is_rigid:
            side.update({(joint.node, name): i for name in joint.members})
    translation: dict[str, tuple[int, int]] = {}
    rotations: dict[tuple[str, int], int] = {}
    counter = 0

    def new() -> int:
        nonlocal counter
        counter += 1
        return counter - 1

    def end_dofs(node: str, member: str) -> list[int]:
        if node not in translation:
            translation[node] = (new(), new())
        key = (node, side.get((node, member), -1))
        if key not in rotations:
            rotations[key] = new()
        return [*translation[node], rotations[key]]

    member_nodes: dict[str, np.ndarray] = {}
    for m in spec.members:
        rows = [end_dofs(m.start, m.name)]
        rows += [[new(), new(), new()] for _ in range(m.elements - 1)]
        rows.append(end_dofs(m.end, m.name))
        member_nodes[m.name] = np.array(rows, dtype=int)
    # A first side with no member still has a rotation when a joint, a rotational spring or
    # a rotary inertia acts on it (a joint's other side, such as a motor's stator).
    acted = {j.node for j in spec.joints if not j.is_rigid}
    acted |= {s.node for s in spec.supports if s.kind == "spring" and s.kr > 0}
    acted |= {p.node for p in spec.masses if p.node is not None and p.J > 0}
    for node in (n.name for n in spec.nodes):
        if node in acted and (node, -1) not in rotations:
            rotations[(node, -1)] = new()
    rotation = {node: dof for (node, joint), dof in rotations.items() if joint < 0}
    return FrameDofs(counter, member_nodes, translation, rotation)


def member_point(spec: FrameSpec, dofs: FrameDofs, member: str, s: float) -> tuple[np.ndarray, np.ndarray]:
    """Global DOFs and interpolation rows of the point at ``s`` [m] along ``member``.

    Returns
    -------
    dofs : ndarray of int, shape (6,)
        The (u, v, theta) DOFs of the element's two nodes.
    rows : ndarray, shape (3, 6)
        Axial displacement a(s), transverse w(s) (Eq. F2) and rotation theta(s) = dw/ds
        as rows on those DOFs: linear in a, Hermite-cubic in w.
    """
    m = spec.member(member)
    length, c, sn = spec.member_geometry(member)
    h = length / m.elements
    e = min(int(s / h), m.elements - 1)
    xi = min(max((s - e * h) / h, 0.0), 1.0)
    N, dN = hermite_shape(xi, h)
    local = np.zeros((3, 6))
    local[0, _AXIAL] = (1.0 - xi, xi)
    local[1, _BENDING] = N
    local[2, _BENDING] = dN
    return dofs.member_nodes[member][e : e + 2].reshape(6), local @ element_rotation(c, sn)


class _Triplets:
    """Sparse entries summed per (row, col) in the order they were added, as dense += does."""

    def __init__(self) -> None:
        self.rows: list[np.ndarray] = []
        self.cols: list[np.ndarray] = []
        self.vals: list[np.ndarray] = []

    def add(self, dofs: np.ndarray, block: np.ndarray) -> None:
        dofs = np.asarray(dofs)
        r, c = np.broadcast_arrays(dofs[..., :, None], dofs[..., None, :])
        self.rows.append(r.ravel())
        self.cols.append(c.ravel())
        self.vals.append(np.broadcast_to(block, r.shape).ravel())

    def matrix(self, n: int) -> scipy.sparse.csr_matrix:
        if not self.rows:
            return scipy.sparse.csr_matrix((n, n))
        rows, cols, vals = (np.concatenate(x) for x in (self.rows, self.cols, self.vals))
        order = np.lexsort((cols, rows))  # stable: equal keys keep the order added
        rows, cols, vals = rows[order], cols[order], vals[order]
        new_key = np.r_[True, (np.diff(rows) != 0) | (np.diff(cols) != 0)]
        segment = np.cumsum(new_key) - 1
        rank = np.arange(len(vals)) - np.flatnonzero(new_key)[segment]
        # Summed one addend after the other ((0 + a) + b) + c, as a dense M[i, j] += does:
        # a one-member frame then has the beam's matrices to the bit.
        sums = np.zeros(int(segment[-1]) + 1)
        for level in range(int(rank.max()) + 1):
            at = rank == level
            sums[segment[at]] += vals[at]
        keep = sums != 0  # exact zeros (the c s terms of an axis-parallel member) couple nothing
        first = np.flatnonzero(new_key)
        return scipy.sparse.csr_matrix((sums[keep], (rows[first][keep], cols[first][keep])), shape=(n, n))


@dataclass(frozen=True)
class FrameAssembly:
    """Assembled matrices of a frame.

    Attributes
    ----------
    K, M : scipy.sparse.csr_matrix, shape (n_dof, n_dof)
        Stiffness and mass on all DOFs, joints, springs and point masses included.
    K_axial, M_axial : scipy.sparse.csr_matrix
        The members' bar stiffness and mass alone (Eq. F3), for the axial share of a mode.
    T : scipy.sparse.csr_matrix, shape (n_dof, n_free)
        u = T q: supports removed, roller directions rotated out.
    spec : FrameSpec
    dofs : FrameDofs
    """

    K: scipy.sparse.csr_matrix
    M: scipy.sparse.csr_matrix
    K_axial: scipy.sparse.csr_matrix
    M_axial: scipy.sparse.csr_matrix
    T: scipy.sparse.csr_matrix
    spec: FrameSpec
    dofs: FrameDofs = field(repr=False)

    @cached_property
    def K_free(self) -> scipy.sparse.csr_matrix:
        return (self.T.T @ self.K @ self.T).tocsr()

    @cached_property
    def M_free(self) -> scipy.sparse.csr_matrix:
        return (self.T.T @ self.M @ self.T).tocsr()

    def expand(self, q: np.ndarray) -> np.ndarray:
        """u = T q: free coordinates (n_free, ...) to all DOFs (n_dof, ...)."""
        return np.asarray(self.T @ q)


def _joint_sides(spec: FrameSpec, dofs: FrameDofs) -> list[tuple[int, int, Joint]]:
    """Per joint that is not rigid: (first side's rotation DOF or -1, second side's, the joint)."""
    out = []
    for joint in spec.joints:
        if joint.is_rigid:
            continue
        name = joint.members[0]
        row = 0 if spec.member(name).start == joint.node else -1
        out.append((dofs.rotation.get(joint.node, -1), int(dofs.member_nodes[name][row, 2]), joint))
    return out


def assemble_frame(spec: FrameSpec) -> FrameAssembly:
    """Assemble K and M (Eqs. F3, F4) and the constraint map of a frame.

    Joint springs and servos add k (e2 - e1)(e2 - e1)' on the two sides' rotations;
    a rotor adds J_r r r' with r = (1 - n) e1 + n e2 (the rotor angle of
    :class:`~cmr_kb.structures.frame_spec.Joint`). A locked motor's rotor turns with
    the joint's one rotation.
    """
    dofs = number_dofs(spec)
    K, M, Ka, Ma = _Triplets(), _Triplets(), _Triplets(), _Triplets()
    for m in spec.members:
        length, c, s = spec.member_geometry(m.name)
        h = length / m.elements
        nodes = dofs.member_nodes[m.name]
        element = np.concatenate([nodes[:-1], nodes[1:]], axis=1)  # (elements, 6)
        K.add(element, frame_element_stiffness(m.EA, m.EI, h, c, s))
        M.add(element, frame_element_mass(m.rhoA, h, c, s))
        Ka.add(element, frame_element_axial_stiffness(m.EA, h, c, s))
        Ma.add(element, frame_element_axial_mass(m.rhoA, h, c, s))
    for first, second, joint in _joint_sides(spec, dofs):
        # The first side exists whenever a joint acts on it (number_dofs), so first >= 0 here.
        if joint.coupling > 0:
            K.add(np.array([first, second]), joint.coupling * np.array([[1.0, -1.0], [-1.0, 1.0]]))
        if joint.rotor_inertia > 0:
            r = np.array([1.0 - joint.gear_ratio, joint.gear_ratio])
            M.add(np.array([first, second]), joint.rotor_inertia * np.outer(r, r))
    for joint in spec.joints:
        # A locked motor's rotor turns with the one rotation its sides share.
        if joint.is_rigid and joint.rotor_inertia > 0:
            M.add(np.array([dofs.rotation[joint.node]]), np.array([[joint.rotor_inertia]]))
    for pm in spec.masses:
        if pm.node is not None:
            u, v = dofs.translation[pm.node]
            M.add(np.array([u]), np.array([[pm.m]]))
            M.add(np.array([v]), np.array([[pm.m]]))
            if pm.J > 0:
                M.add(np.array([dofs.rotation[pm.node]]), np.array([[pm.J]]))
        else:
            assert pm.member is not None
            idx, rows = member_point(spec, dofs, pm.member, pm.s)
            M.add(
                idx,
                pm.m * (np.outer(rows[0], rows[0]) + np.outer(rows[1], rows[1])) + pm.J * np.outer(rows[2], rows[2]),
            )
    fixed, rotated = _supports(spec, dofs, K)
    T = _constraint_map(dofs.n_dof, fixed, rotated)
    n = dofs.n_dof
    asm = FrameAssembly(K.matrix(n), M.matrix(n), Ka.matrix(n), Ma.matrix(n), T, spec, dofs)
    _refuse_massless_mechanisms(asm)
    return asm


def _supports(spec: FrameSpec, dofs: FrameDofs, K: _Triplets) -> tuple[set[int], list[tuple[int, int, float, float]]]:
    fixed: set[int] = set()
    rotated: list[tuple[int, int, float, float]] = []  # (u, v, nx, ny): the displacement along n is held
    for sup in spec.supports:
        u, v = dofs.translation[sup.node]
        theta = dofs.rotation.get(sup.node)
        if sup.kind in ("clamped", "pinned"):
            fixed |= {u, v}
        if sup.kind in ("clamped", "sliding") and theta is not None:
            fixed.add(theta)
        if sup.kind in ("roller", "sliding"):
            nx, ny = sup.normal
            if ny == 0.0:
                fixed.add(u)
            elif nx == 0.0:
                fixed.add(v)
            else:
                rotated.append((u, v, nx, ny))
        if sup.kind == "spring":
            for dof, k in ((u, sup.kx), (v, sup.ky), (theta, sup.kr)):
                if k > 0 and dof is not None:
                    K.add(np.array([dof]), np.array([[k]]))
    return fixed, rotated


def _constraint_map(
    n_dof: int, fixed: set[int], rotated: list[tuple[int, int, float, float]]
) -> scipy.sparse.csr_matrix:
    """u = T q. Fixed DOFs have no column; an oblique roller keeps one column, the tangent (-ny, nx)."""
    tangent = {u: (v, nx, ny) for u, v, nx, ny in rotated}
    dropped = set(fixed) | {v for _, v, _, _ in rotated}
    rows, cols, vals = [], [], []
    col = 0
    for dof in range(n_dof):
        if dof in dropped:
            continue
        if dof in tangent:
            v, nx, ny = tangent[dof]
            rows += [dof, v]
            cols += [col, col]
            vals += [-ny, nx]
        else:
            rows.append(dof)
            cols.append(col)
            vals.append(1.0)
        col += 1
    if col == 0:
        raise ModelError("the supports leave no free degree of freedom")
    return scipy.sparse.csr_matrix((vals, (rows, cols)), shape=(n_dof, col))


def _refuse_massless_mechanisms(asm: FrameAssembly) -> None:
    """A free coordinate with neither stiffness nor mass moves without cause: refuse it."""
    Kf, Mf = abs(asm.K_free), abs(asm.M_free)
    empty = np.flatnonzero((np.asarray(Kf.sum(axis=1)).ravel() == 0) & (np.asarray(Mf.sum(axis=1)).ravel() == 0))
    if empty.size:
        dof = int(asm.T[:, [int(empty[0])]].nonzero()[0][0])
        node = next((n for n, r in asm.dofs.rotation.items() if r == dof), "?")
        raise ModelError(
            f"a mechanism with no mass at node {node!r}: the first side of its joint turns with no member, "
            "support, spring or inertia on it"
        )
