"""Modes of planar frames and their shapes at sensors along members.

The generalized eigenproblem K phi = omega^2 M phi of :func:`assemble_frame` is
solved as the beam's is (structures/modal.py): the largest mu of
M q = mu (K + sigma M) q, mu = 1 / (omega^2 + sigma), dense with ``eigh`` or, on
fine meshes, sparse shift-invert Lanczos, eigenvectors mass-normalized,
phi' M phi = I. A part with zero-frequency modes (frame_kinematics) takes the
shift of the frame's eigenvalue scale

    sigma = min over members of EI / (rhoA D^4),                              (M1)

D the diagonal of the nodes' bounding box (for one member, the beam's
EI / (rhoA L^4)); a part held by its supports, springs and joints takes sigma = 0,
as a held beam does. Parts of the model that no stiffness or mass couples (the
axial and the bending DOFs of a straight member along x or y) are solved apart,
so each is solved as it would be alone. Each mode reports the share of its
strain energy stored in axial deformation,

    axial_share = phi' K_axial phi / phi' K phi,                              (M2)

1 for the axial modes of a straight member, 0 for its bending modes. A
zero-frequency mode stores no strain energy; its share is that of the members'
axial motion in its kinetic energy, phi' M_axial phi (of phi' M phi = 1): 1 for a
straight member sliding along itself, 0 for its transverse rigid motions.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from typing import Iterable

import numpy as np
import scipy.linalg
import scipy.sparse
import scipy.sparse.csgraph

from cmr_kb.errors import ModelError
from cmr_kb.structures.frame_fe import FrameAssembly, assemble_frame, member_point, number_dofs
from cmr_kb.structures.frame_kinematics import zero_frequency_modes
from cmr_kb.structures.frame_spec import FrameSensor, FrameSpec
from cmr_kb.structures.modal import (
    EIGENSOLVERS,
    LOWEST_ELASTIC_HZ,
    RIGID_BODY_TOLERANCE,
    SPARSE_FROM_ELEMENTS,
    _sparse_lowest,
)
from cmr_kb.threads import with_single_blas_thread

__all__ = [
    "FrameModes",
    "FrameResponse",
    "solve_frame_modes",
    "frame_modal_response",
    "frame_eigen_scale",
    "clear_frame_response_cache",
]


def frame_eigen_scale(spec: FrameSpec) -> float:
    """sigma of Eq. (M1) [1/s^2]."""
    D = spec.size
    return min(m.EI / (m.rhoA * D**4) for m in spec.members)


@dataclass(frozen=True)
class FrameModes:
    """Modes of a frame, all DOFs.

    Attributes
    ----------
    omega : ndarray, shape (n,)
        Natural frequencies [rad/s], ascending; zero-frequency modes are 0.
    vectors : ndarray, shape (n_dof, n)
        Mass-normalized mode shapes on all DOFs (held DOFs are 0).
    rigid_body_modes : int
        How many of the leading modes have zero frequency (rigid-body motions and mechanisms).
    axial_share : ndarray, shape (n,)
        Eq. (M2) per mode, in [0, 1].
    assembly : FrameAssembly
        The assembled model.
    """

    omega: np.ndarray
    vectors: np.ndarray
    rigid_body_modes: int
    axial_share: np.ndarray
    assembly: FrameAssembly

    @property
    def spec(self) -> FrameSpec:
        return self.assembly.spec

    def shapes_at(self, sensors: Iterable[FrameSensor]) -> np.ndarray:
        """Mode shape values at the sensors, shape (n_sensors, n).

        Displacements [m] (rotations [rad]) per unit modal coordinate, interpolated with the
        element's shape functions: linear for the axial displacement, Hermite-cubic for the
        transverse one (Eq. F2 of frame_fe), rotated to x or y where asked.
        """
        sensors = tuple(sensors)
        out = np.empty((len(sensors), self.vectors.shape[1]))
        spec, dofs = self.spec, self.assembly.dofs
        for i, sensor in enumerate(sensors):
            spec.check_position(f"sensor on member {sensor.member!r}", sensor.member, sensor.s)
            idx, rows = member_point(spec, dofs, sensor.member, sensor.s)
            local = rows @ self.vectors[idx]  # (axial, transverse, rotation) x modes
            _, c, s = spec.member_geometry(sensor.member)
            if sensor.direction == "axial":
                out[i] = local[0]
            elif sensor.direction == "transverse":
                out[i] = local[1]
            elif sensor.direction == "rotation":
                out[i] = local[2]
            elif sensor.direction == "x":
                out[i] = c * local[0] - s * local[1]
            elif sensor.direction == "y":
                out[i] = s * local[0] + c * local[1]
            else:
                raise ModelError(f"sensor direction {sensor.direction!r} is not known")
        return out

    def node_displacements(self, node: str) -> np.ndarray:
        """(u, v) of frame node ``node`` in every mode [m], shape (2, n)."""
        u, v = self.assembly.dofs.translation[node]
        return self.vectors[[u, v]]


def _components(Kf: scipy.sparse.csr_matrix, Mf: scipy.sparse.csr_matrix) -> list[np.ndarray]:
    pattern = (abs(Kf) + abs(Mf)).tocsr()
    count, labels = scipy.sparse.csgraph.connected_components(pattern, directed=False)
    return [np.flatnonzero(labels == c) for c in range(count)]


def _solve_part(
    K: scipy.sparse.csr_matrix, M: scipy.sparse.csr_matrix, n: int, sigma: float, sparse: bool
) -> tuple[np.ndarray, np.ndarray]:
    n_free = K.shape[0]
    n = min(n, n_free)
    if sparse and n >= n_free - 1:
        sparse = False  # ARPACK needs k < n_free - 1
    with np.errstate(all="ignore"):
        if sparse:
            lam, q = _sparse_lowest(K, M, n, sigma)
            Md = M
        else:
            Kd, Md = K.toarray(), M.toarray()
            mu, q = scipy.linalg.eigh(Md, Kd + sigma * Md, subset_by_index=[n_free - n, n_free - 1])
            mu, q = mu[::-1], q[:, ::-1]
            lam = 1.0 / mu - sigma
        q = q / np.sqrt(np.einsum("ij,ij->j", q, Md @ q))
    return lam, q


def _held(K: scipy.sparse.csr_matrix) -> bool:
    """Whether a part's stiffness is definite: a Cholesky factor whose least pivot is not
    lost in round-off (a rigid motion leaves a pivot of order eps times the largest)."""
    try:
        L = scipy.linalg.cholesky(K.toarray(), lower=True)
    except np.linalg.LinAlgError:
        return False
    d = np.diag(L) ** 2
    return bool(d.min() > 1e-12 * d.max())


@with_single_blas_thread
def solve_frame_modes(spec: FrameSpec, n_modes: int, eigensolver: str = "auto") -> FrameModes:
    """The first ``n_modes`` modes of a frame, zero-frequency modes included.

    Parameters
    ----------
    spec : FrameSpec
        The frame.
    n_modes : int
        How many modes (clipped to the number of free DOFs).
    eigensolver : {"auto", "dense", "sparse"}
        "auto": sparse shift-invert from :data:`~cmr_kb.structures.modal.SPARSE_FROM_ELEMENTS`
        elements in all (when at most a quarter of a part's free DOFs are asked for), dense below.

    Raises
    ------
    ModelError
        The eigen-solution failed or lost its accuracy (more zero-frequency modes than the
        frame's kinematics allow, frame_kinematics), or the first elastic frequency is
        below 1e-6 Hz.
    """
    if n_modes < 1:
        raise ModelError("n_modes must be >= 1")
    if eigensolver not in EIGENSOLVERS:
        raise ModelError(f"eigensolver must be one of {', '.join(EIGENSOLVERS)}, not {eigensolver!r}")
    scale = frame_eigen_scale(spec)
    if not (np.isfinite(scale) and scale > 0):
        raise ModelError("the frame's EI / (rhoA D^4) is beyond double precision: no eigen-solution can be computed")
    asm = assemble_frame(spec)
    Kf, Mf = asm.K_free, asm.M_free
    elements = sum(m.elements for m in spec.members)
    expected = zero_frequency_modes(spec, asm.dofs)
    lams, qs = [], []
    try:
        for part in _components(Kf, Mf):
            sub = np.ix_(part, part)
            # A massless coordinate (a joint's stator on a spring) has no finite frequency:
            # the part has as many modes as coordinates with mass.
            massive = int(np.count_nonzero(abs(Mf[sub]).sum(axis=1)))
            n = min(n_modes, massive)
            if n == 0:
                continue
            sparse = eigensolver == "sparse" or (
                eigensolver == "auto" and elements >= SPARSE_FROM_ELEMENTS and 4 * n <= len(part)
            )
            # As for the beam (structures/modal.py): a part that supports, springs and joints
            # hold (no rigid motion, no mechanism) is solved without a shift, which gives its
            # lowest modes to relative accuracy and a one-member frame the beam's very solve;
            # any other part takes the shift of Eq. (M1), which keeps K + sigma M definite.
            sigma = 0.0 if expected == 0 or (not sparse and _held(Kf[sub])) else scale
            try:
                lam, q_part = _solve_part(Kf[sub], Mf[sub], n, sigma, sparse)
            except (np.linalg.LinAlgError, ValueError, RuntimeError):
                if sigma != 0.0:
                    raise
                # K definite in exact arithmetic but not to round-off (a spring of 1e-300
                # N m/rad): the shift makes K + sigma M definite.
                lam, q_part = _solve_part(Kf[sub], Mf[sub], n, scale, sparse)
            q = np.zeros((Kf.shape[0], q_part.shape[1]))
            q[part] = q_part
            lams.append(lam)
            qs.append(q)
    except (np.linalg.LinAlgError, ValueError, RuntimeError) as exc:
        raise ModelError(f"eigenvalue problem failed: {exc}") from None
    lam, q = np.concatenate(lams), np.concatenate(qs, axis=1)
    order = np.argsort(lam, kind="stable")[:n_modes]
    lam, q = lam[order], q[:, order]
    if not (np.all(np.isfinite(lam)) and np.all(np.isfinite(q))):
        raise ModelError("the eigen-solution is not finite: the frame's values are too far apart in scale")
    rigid = lam < RIGID_BODY_TOLERANCE * scale
    lam = np.where(rigid, 0.0, lam)
    if int(rigid.sum()) > expected:
        raise ModelError(
            f"the eigen-solution has lost its accuracy: the frame has {expected} zero-frequency mode(s) but "
            f"came out with {int(rigid.sum())}; its masses or stiffnesses are too far apart in scale"
        )
    elastic = np.sqrt(lam[~rigid]) / (2 * np.pi)
    if elastic.size and elastic[0] < LOWEST_ELASTIC_HZ:
        raise ModelError(
            f"the first elastic frequency is {elastic[0]:.3g} Hz, below {LOWEST_ELASTIC_HZ:g} Hz: "
            "not a structure that vibrates"
        )
    vectors = asm.expand(q)
    # A fixed sign convention (largest nodal displacement positive) makes shapes reproducible.
    translations = np.sort(np.concatenate([nodes[:, :2].ravel() for nodes in asm.dofs.member_nodes.values()]))
    translations = np.unique(translations)
    w = vectors[translations]
    idx = np.argmax(np.abs(w), axis=0)
    signs = np.sign(w[idx, np.arange(w.shape[1])])
    signs[signs == 0] = 1.0
    vectors = vectors * signs
    with np.errstate(all="ignore"):
        strain = np.einsum("ij,ij->j", vectors, asm.K @ vectors)
        axial = np.einsum("ij,ij->j", vectors, asm.K_axial @ vectors)
        kinetic = np.einsum("ij,ij->j", vectors, asm.M_axial @ vectors)  # of phi' M phi = 1
        share = np.where(rigid | (strain <= 0), kinetic, axial / strain)
    share = np.clip(np.nan_to_num(share), 0.0, 1.0)
    return FrameModes(np.sqrt(lam), vectors, int(rigid.sum()), share, asm)


@dataclass(frozen=True)
class FrameResponse:
    """The elastic modes of a frame at its sensors.

    Attributes
    ----------
    omega : ndarray, shape (n,)
        Elastic natural frequencies [rad/s], ascending.
    shapes : ndarray, shape (n, n_sensors)
        Mass-normalized elastic mode shapes at the sensors, one row per mode.
    sensors : tuple of FrameSensor
    rigid_body_modes : int
        Zero-frequency modes left out of ``omega``.
    axial_share : ndarray, shape (n,)
        Eq. (M2) per mode.
    damping_ratio : float
    """

    omega: np.ndarray
    shapes: np.ndarray
    sensors: tuple[FrameSensor, ...]
    rigid_body_modes: int
    axial_share: np.ndarray
    damping_ratio: float

    @property
    def freq_hz(self) -> np.ndarray:
        return self.omega / (2 * np.pi)


@lru_cache(maxsize=1024)
def _cached_response(spec: FrameSpec, sensors: tuple[FrameSensor, ...], n_modes: int) -> FrameResponse:
    sol = solve_frame_modes(spec, n_modes + zero_frequency_modes(spec, number_dofs(spec)))
    r = sol.rigid_body_modes
    omega = sol.omega[r : r + n_modes]
    shapes = sol.shapes_at(sensors)[:, r : r + n_modes].T
    share = sol.axial_share[r : r + n_modes]
    for array in (omega, shapes, share):
        array.setflags(write=False)
    return FrameResponse(omega, shapes, sensors, r, share, spec.damping_ratio)


def frame_modal_response(spec: FrameSpec, n_modes: int, sensors: Iterable[FrameSensor] | None = None) -> FrameResponse:
    """The first ``n_modes`` elastic modes of a frame at the sensors, cached per (spec, sensors, n).

    Parameters
    ----------
    spec : FrameSpec
        Model and parameter set.
    n_modes : int
        Number of elastic modes.
    sensors : sequence of FrameSensor, optional
        The spec's own sensors when omitted.
    """
    chosen = tuple(spec.sensors if sensors is None else sensors)
    return _cached_response(spec, chosen, int(n_modes))


def clear_frame_response_cache() -> None:
    """Forget every cached frame response."""
    _cached_response.cache_clear()
