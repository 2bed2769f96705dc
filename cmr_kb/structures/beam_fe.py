"""Euler-Bernoulli beam finite elements: Hermite cubics with consistent mass.

Each node carries a transverse displacement w and a slope theta = dw/dx.  The
element interpolates w with Hermite cubics, so the consistent mass element
gives upper-bound eigenvalues converging as O(h^4) (see the references in
tests/structures/reference_values.py).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np
import scipy.linalg

from cmr_kb.errors import ModelError
from cmr_kb.structures.spec import BeamSpec

__all__ = [
    "element_stiffness",
    "element_mass",
    "hermite_shape",
    "BeamAssembly",
    "assemble",
    "locate",
    "held_dofs",
    "effective_spec",
    "BANDWIDTH",
    "assemble_banded",
    "reduce_band",
]

#: Half-bandwidth of K and M: an element couples the (w, theta) DOFs of two nodes.
BANDWIDTH = 3


def element_stiffness(EI: float, h: float) -> np.ndarray:
    """Element bending stiffness [N/m, N, N m] for DOFs (w1, theta1, w2, theta2)."""
    return (
        EI
        / h**3
        * np.array(
            [
                [12.0, 6 * h, -12.0, 6 * h],
                [6 * h, 4 * h * h, -6 * h, 2 * h * h],
                [-12.0, -6 * h, 12.0, -6 * h],
                [6 * h, 2 * h * h, -6 * h, 4 * h * h],
            ]
        )
    )


def element_mass(rhoA: float, h: float) -> np.ndarray:
    """Consistent element mass [kg, kg m, kg m^2] for DOFs (w1, theta1, w2, theta2)."""
    return (
        rhoA
        * h
        / 420.0
        * np.array(
            [
                [156.0, 22 * h, 54.0, -13 * h],
                [22 * h, 4 * h * h, 13 * h, -3 * h * h],
                [54.0, 13 * h, 156.0, -22 * h],
                [-13 * h, -3 * h * h, -22 * h, 4 * h * h],
            ]
        )
    )


def hermite_shape(xi: float | np.ndarray, h: float) -> tuple[np.ndarray, np.ndarray]:
    """Hermite shape functions and their x-derivatives at local coordinate xi in [0, 1].

    Returns
    -------
    N, dN : ndarray, shape (..., 4)
        w(x) = N @ u_e and dw/dx = dN @ u_e for element DOFs u_e.
    """
    xi = np.asarray(xi, dtype=float)
    N = np.stack(
        [
            1 - 3 * xi**2 + 2 * xi**3,
            h * (xi - 2 * xi**2 + xi**3),
            3 * xi**2 - 2 * xi**3,
            h * (-(xi**2) + xi**3),
        ],
        axis=-1,
    )
    dN = np.stack(
        [
            (-6 * xi + 6 * xi**2) / h,
            1 - 4 * xi + 3 * xi**2,
            (6 * xi - 6 * xi**2) / h,
            -2 * xi + 3 * xi**2,
        ],
        axis=-1,
    )
    return N, dN


def locate(x: float, length: float, elements: int) -> tuple[int, float]:
    """Element index and local coordinate xi of position x [m]."""
    if not -1e-12 * length <= x <= length * (1 + 1e-12):
        raise ModelError(f"position x = {x:g} m is outside the beam [0, {length:g}] m")
    h = length / elements
    e = min(int(x / h), elements - 1)
    xi = min(max((x - e * h) / h, 0.0), 1.0)
    return e, xi


@dataclass(frozen=True)
class BeamAssembly:
    """Assembled matrices of a beam.

    Attributes
    ----------
    K, M : ndarray, shape (n_dof, n_dof)
        Stiffness and mass on all 2 (elements + 1) DOFs, springs and point masses included.
    T : ndarray, shape (n_dof, n_free)
        Map from free coordinates q to all DOFs, u = T q; it enforces the end
        conditions and supports.
    spec : BeamSpec
        The specification assembled.
    free : ndarray of int or None
        When T only selects DOFs (no support between nodes), the DOFs it keeps:
        T = I[:, free].  None when T holds a null-space basis.
    """

    K: np.ndarray
    M: np.ndarray
    T: np.ndarray
    spec: BeamSpec
    free: np.ndarray | None = None

    # Cached: each is asked for more than once per modal analysis and sensitivity.
    # Where T selects DOFs, T'KT is K[free][:, free] exactly (the products only add
    # zeros), and index slicing is 0.27 ms against 3.7 ms for the dense product at
    # 160 elements (one BLAS thread; benchmarks/fe.py).
    @cached_property
    def K_free(self) -> np.ndarray:
        return self._reduce(self.K)

    @cached_property
    def M_free(self) -> np.ndarray:
        return self._reduce(self.M)

    def _reduce(self, A: np.ndarray) -> np.ndarray:
        if self.free is not None:
            return A[np.ix_(self.free, self.free)]
        return self.T.T @ A @ self.T

    def expand(self, q: np.ndarray) -> np.ndarray:
        """u = T q: free coordinates (n_free, ...) to all DOFs (n_dof, ...)."""
        if self.free is not None:
            u = np.zeros((self.T.shape[0], *q.shape[1:]), dtype=np.result_type(q, float))
            u[self.free] = q
            return u
        return self.T @ q

    def element_dofs(self, e: int) -> slice:
        return slice(2 * e, 2 * e + 4)


def _point_vectors(spec: BeamSpec, x: float) -> tuple[slice, np.ndarray, np.ndarray]:
    e, xi = locate(x, spec.length, spec.elements)
    N, dN = hermite_shape(xi, spec.length / spec.elements)
    return slice(2 * e, 2 * e + 4), N, dN


def held_dofs(spec: BeamSpec) -> set[int]:
    """The DOFs held at zero and removed from the free coordinates: those of the end
    conditions (w and theta of a clamped end, w of a pinned one, theta of a sliding one)
    and the w of a support on a node. Supports between nodes are constraints of
    :func:`assemble`'s null-space basis instead, and hold no DOF."""
    last = 2 * spec.elements
    fixed: set[int] = set()
    for end, node_dof in ((spec.left, 0), (spec.right, last)):
        if end in ("clamped", "pinned"):
            fixed.add(node_dof)
        if end in ("clamped", "sliding"):
            fixed.add(node_dof + 1)
    for x in spec.supports:
        e, xi = locate(x, spec.length, spec.elements)
        if xi < 1e-9 or xi > 1 - 1e-9:
            fixed.add(2 * (e + (1 if xi > 0.5 else 0)))
    return fixed


def effective_spec(spec: BeamSpec) -> BeamSpec:
    """``spec`` with the slots that enter neither K nor M on the free DOFs set to 0.

    A tip mass [kg] adds to M at the tip's w DOF, a tip inertia [kg m^2] at its theta
    DOF (:func:`assemble`); where :func:`held_dofs` holds that DOF, the row and column
    are removed and the slot changes no mode. End-spring stiffnesses enter only an end
    of kind "spring". Two specs with the same effective spec have the same reduced K and
    M, T and sensors, so the same modes: model identification solves them once.
    """
    held = held_dofs(spec)
    last = 2 * spec.elements
    changes: dict[str, float] = {}
    if spec.tip_mass != 0 and last in held:
        changes["tip_mass"] = 0.0
    if spec.tip_inertia != 0 and last + 1 in held:
        changes["tip_inertia"] = 0.0
    for end in ("left", "right"):
        if getattr(spec, end) != "spring":
            for slot in (f"{end}_k", f"{end}_kr"):
                if getattr(spec, slot) != 0:
                    changes[slot] = 0.0
    return spec.with_changes(**changes) if changes else spec


def assemble(spec: BeamSpec) -> BeamAssembly:
    """Assemble K and M and the constraint map for a beam specification."""
    n_el = spec.elements
    h = spec.length / n_el
    n_dof = 2 * (n_el + 1)
    K = np.zeros((n_dof, n_dof))
    M = np.zeros((n_dof, n_dof))
    ke = element_stiffness(spec.EI, h)
    me = element_mass(spec.rhoA, h)
    # Zonal factors (EI_zones, rhoA_zones) scale the elements of each zone.
    fk, fm = np.asarray(spec.element_factors("EI")), np.asarray(spec.element_factors("rhoA"))
    # All elements in one scatter: np.add.at adds the contributions to an entry in
    # element order, as a loop over elements does, so K and M are the same to the bit
    # (a loop cost 1.6 ms at 160 elements).
    rows = 2 * np.arange(n_el)[:, None, None] + np.arange(4)[None, :, None]
    cols = 2 * np.arange(n_el)[:, None, None] + np.arange(4)[None, None, :]
    rows, cols = np.broadcast_arrays(rows, cols)
    np.add.at(K, (rows, cols), fk[:, None, None] * ke)
    np.add.at(M, (rows, cols), fm[:, None, None] * me)

    last = 2 * n_el
    M[last, last] += spec.tip_mass
    M[last + 1, last + 1] += spec.tip_inertia
    for x, m, J in spec.masses:
        s, N, dN = _point_vectors(spec, x)
        M[s, s] += m * np.outer(N, N) + J * np.outer(dN, dN)
    for x, k, kr in spec.springs:
        s, N, dN = _point_vectors(spec, x)
        K[s, s] += k * np.outer(N, N) + kr * np.outer(dN, dN)

    for end, node_dof, k, kr in (
        (spec.left, 0, spec.left_k, spec.left_kr),
        (spec.right, last, spec.right_k, spec.right_kr),
    ):
        if end == "spring":
            K[node_dof, node_dof] += k
            K[node_dof + 1, node_dof + 1] += kr

    # Supports on a node remove its w DOF (held_dofs); supports between nodes are linear
    # constraints N(x) u = 0, enforced through a null-space basis.
    fixed = held_dofs(spec)
    off_node: list[np.ndarray] = []
    for x in spec.supports:
        e, xi = locate(x, spec.length, n_el)
        if not (xi < 1e-9 or xi > 1 - 1e-9):
            row = np.zeros(n_dof)
            N, _ = hermite_shape(xi, h)
            row[2 * e : 2 * e + 4] = N
            off_node.append(row)

    free = np.setdiff1d(np.arange(n_dof), np.array(sorted(fixed), dtype=int))
    T = np.eye(n_dof)[:, free]
    selected: np.ndarray | None = free
    if off_node:
        C = np.array(off_node) @ T
        T = T @ scipy.linalg.null_space(C)
        selected = None
    if T.shape[1] == 0:
        raise ModelError("the constraints leave no free degree of freedom")
    return BeamAssembly(K, M, T, spec, selected)


def _add_band(ab: np.ndarray, rows: np.ndarray, cols: np.ndarray, values: np.ndarray) -> None:
    """A[rows, cols] += values into band storage ab[w + i - j, j] (LAPACK general band layout)."""
    np.add.at(ab, (BANDWIDTH + rows - cols, cols), values)


def assemble_banded(spec: BeamSpec) -> tuple[np.ndarray, np.ndarray]:
    """K and M on all DOFs in band storage, shape (2 w + 1, n_dof), w = :data:`BANDWIDTH`:
    ab[w + i - j, j] = A[i, j], as ``scipy.linalg.solve_banded`` takes them.

    The same contributions as :func:`assemble`, added in the same order, so every entry is
    the dense one to the bit; O(n) in memory and time where the dense matrices are O(n^2)
    (2.8 ms for the dense pair at 160 elements, most of it in touching 0.8 MB arrays).
    """
    n_el = spec.elements
    h = spec.length / n_el
    n_dof = 2 * (n_el + 1)
    Kb = np.zeros((2 * BANDWIDTH + 1, n_dof))
    Mb = np.zeros((2 * BANDWIDTH + 1, n_dof))
    ke = element_stiffness(spec.EI, h)
    me = element_mass(spec.rhoA, h)
    fk, fm = np.asarray(spec.element_factors("EI")), np.asarray(spec.element_factors("rhoA"))
    rows = 2 * np.arange(n_el)[:, None, None] + np.arange(4)[None, :, None]
    cols = 2 * np.arange(n_el)[:, None, None] + np.arange(4)[None, None, :]
    rows, cols = np.broadcast_arrays(rows, cols)
    _add_band(Kb, rows, cols, fk[:, None, None] * ke)
    _add_band(Mb, rows, cols, fm[:, None, None] * me)
    last = 2 * n_el
    w = BANDWIDTH
    Mb[w, last] += spec.tip_mass
    Mb[w, last + 1] += spec.tip_inertia
    block_r, block_c = np.meshgrid(np.arange(4), np.arange(4), indexing="ij")
    for x, m, J in spec.masses:
        s, N, dN = _point_vectors(spec, x)
        _add_band(Mb, s.start + block_r, s.start + block_c, m * np.outer(N, N) + J * np.outer(dN, dN))
    for x, k, kr in spec.springs:
        s, N, dN = _point_vectors(spec, x)
        _add_band(Kb, s.start + block_r, s.start + block_c, k * np.outer(N, N) + kr * np.outer(dN, dN))
    for end, node_dof, k, kr in (
        (spec.left, 0, spec.left_k, spec.left_kr),
        (spec.right, last, spec.right_k, spec.right_kr),
    ):
        if end == "spring":
            Kb[w, node_dof] += k
            Kb[w, node_dof + 1] += kr
    return Kb, Mb


def reduce_band(ab: np.ndarray, free: np.ndarray) -> np.ndarray:
    """The band storage of ``A[free][:, free]`` from that of ``A`` (``free`` ascending).

    Removing DOFs keeps the half-bandwidth: |free[i] - free[j]| >= |i - j|.
    """
    w = (ab.shape[0] - 1) // 2
    m = len(free)
    out = np.zeros((2 * w + 1, m))
    j = np.arange(m)
    for r in range(2 * w + 1):
        i = j + r - w
        ok = (i >= 0) & (i < m)
        full_r = w + free[i[ok]] - free[j[ok]]
        inside = (full_r >= 0) & (full_r <= 2 * w)
        cols = j[ok][inside]
        out[r, cols] = ab[full_r[inside], free[cols]]
    return out
