"""Analytic eigenvalue and eigenvector sensitivities of the beam model.

For the generalized eigenproblem K phi_i = lambda_i M phi_i with mass-normalized
modes (phi_i' M phi_i = 1) and a parameter p on which K and M depend:

- Fox and Kapoor (1968), eigenvalue derivative::

      d lambda_i / dp = phi_i' (dK/dp - lambda_i dM/dp) phi_i

- Nelson (1976), eigenvector derivative of a distinct eigenvalue::

      (K - lambda_i M) v = -(dK/dp - lambda_i dM/dp - dlambda_i/dp M) phi_i

  solved with the component k of largest |phi_i| held at v_k = 0 (which makes
  the reduced matrix nonsingular), then d phi_i / dp = v + c phi_i with
  c = -phi_i' M v - phi_i' (dM/dp) phi_i / 2, which keeps the mass normalization.

The finite-element model is linear in each identified slot: EI multiplies every
element stiffness, rhoA every element mass, a tip mass and an end spring enter
one diagonal term each.  So dK/dp and dM/dp are exact differences of two
assemblies, (K(p + dp) - K(p)) / dp, with no truncation error at any step;
finite differences of the *eigenvalues* are not (their error grows with the
mesh, which is why the Jacobian of parameter identification is built here).

Where the constraints only select DOFs (every support on a node), K, M and their
derivatives on the free DOFs are banded, half-bandwidth 3 (an element couples two
nodes of two DOFs each), and Nelson's system is solved in band storage
(``scipy.linalg.solve_banded``, one LU of 7 diagonals per mode for every slot at
once): O(n) per mode instead of the O(n^3) dense solve and projections T'dK T.  A
support between nodes gives a null-space basis T whose reduced matrices are full;
those models keep the dense solve.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np
import scipy.linalg

from cmr_kb.errors import ModelError
from cmr_kb.structures.beam_fe import (
    BANDWIDTH,
    BeamAssembly,
    assemble,
    assemble_banded,
    hermite_shape,
    locate,
    reduce_band,
)
from cmr_kb.structures.modal import expected_rigid_body_modes, solve_modes
from cmr_kb.structures.spec import ZONE_SLOTS, BeamSpec, parse_zone_parameter

__all__ = ["ModalSensitivity", "matrix_derivatives", "modal_sensitivities", "sensor_matrix", "SENSITIVE_SLOTS"]

#: Slots whose matrix derivatives this module knows (damping_ratio enters neither K nor M).
SENSITIVE_SLOTS = ("EI", "rhoA", "tip_mass", "tip_inertia", "left_k", "left_kr", "right_k", "right_kr", "damping_ratio")


@dataclass(frozen=True)
class ModalSensitivity:
    """Elastic modes at the sensors and their derivatives with respect to slot values.

    Attributes
    ----------
    omega : ndarray, shape (n,)
        Elastic natural frequencies [rad/s].
    shapes : ndarray, shape (n, p)
        Mass-normalized mode shapes at the p sensors [m / (kg^0.5 m)].
    d_lambda : ndarray, shape (n, k)
        d(omega_i^2)/d(slot_j) [rad^2/s^2 per slot unit].
    d_shapes : ndarray, shape (n, p, k)
        d(shape_i at the sensors)/d(slot_j).
    parameters : tuple of str
        The slots j, in column order.
    rigid_body_modes : int
        Rigid-body modes left out.
    """

    omega: np.ndarray
    shapes: np.ndarray
    d_lambda: np.ndarray
    d_shapes: np.ndarray
    parameters: tuple[str, ...]
    rigid_body_modes: int

    @property
    def d_omega(self) -> np.ndarray:
        """d(omega_i)/d(slot_j) = d(lambda)/dp / (2 omega) [rad/s per slot unit]."""
        return self.d_lambda / (2.0 * self.omega[:, None])


def matrix_derivatives(
    spec: BeamSpec, slot: str, assembly: BeamAssembly | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """dK/d(slot) and dM/d(slot) on all DOFs, exact for the (linear) assembly.

    Parameters
    ----------
    spec : BeamSpec
        The model at the parameter values.
    slot : str
        One of :data:`SENSITIVE_SLOTS`, or a zone value ``EI@zoneK`` / ``rhoA@zoneK``
        (the derivative with respect to that zone's EI [N m^2] or rhoA [kg/m]).
    assembly : BeamAssembly, optional
        ``assemble(spec)``, if already built.
    """
    zone = parse_zone_parameter(slot)
    if slot not in SENSITIVE_SLOTS and zone is None:
        raise ModelError(
            f"no sensitivity for slot '{slot}' (known: {', '.join(SENSITIVE_SLOTS)}, EI@zoneK, rhoA@zoneK)"
        )
    base = assembly or assemble(spec)
    moved, step = _moved(spec, slot)
    if moved is None:
        zero = np.zeros_like(base.K)
        return zero, zero
    other = assemble(moved)
    return (other.K - base.K) / step, (other.M - base.M) / step


def _moved(spec: BeamSpec, slot: str) -> tuple[BeamSpec | None, float]:
    """The model with ``slot`` moved by a step, and the step [slot unit]; (None, 0) where
    the slot enters neither K nor M. K and M being linear in each slot, the difference of
    the two assemblies over the step is the exact derivative."""
    zone = parse_zone_parameter(slot)
    if zone is not None:
        # The parameter is the zone's value, base * factor: doubling the factor adds base * factor.
        name, k = zone
        factors = list(getattr(spec, ZONE_SLOTS[name]))
        if not 1 <= k <= len(factors):
            raise ModelError(f"'{slot}': the model has {len(factors)} {name} zones")
        step = float(getattr(spec, name)) * factors[k - 1]
        factors[k - 1] *= 2.0
        return spec.with_changes(**{ZONE_SLOTS[name]: tuple(factors)}), step
    if slot == "damping_ratio":
        return None, 0.0
    if slot.startswith(("left_", "right_")) and getattr(spec, slot.split("_")[0]) != "spring":
        return None, 0.0
    value = float(getattr(spec, slot))
    step = abs(value) if value != 0 else 1.0
    return spec.with_changes(**{slot: value + step}), step


def sensor_matrix(spec: BeamSpec, sensors_x: Sequence[float]) -> np.ndarray:
    """S with w(x_s) = S[s] @ u for all-DOF vectors u (Hermite interpolation), shape (p, n_dof)."""
    n_dof = 2 * (spec.elements + 1)
    h = spec.length / spec.elements
    S = np.zeros((len(sensors_x), n_dof))
    for s, x in enumerate(sensors_x):
        e, xi = locate(float(x), spec.length, spec.elements)
        N, _ = hermite_shape(xi, h)
        S[s, 2 * e : 2 * e + 4] = N
    return S


def _band(A: np.ndarray, w: int = BANDWIDTH) -> np.ndarray:
    """The diagonals of A within w of the main one, in LAPACK's general band layout:
    ab[w + i - j, j] = A[i, j], shape (2 w + 1, n) (``scipy.linalg.solve_banded``)."""
    n = A.shape[0]
    ab = np.zeros((2 * w + 1, n))
    for d in range(-w, w + 1):
        if d >= 0:
            ab[w - d, d:] = np.diagonal(A, d)
        else:
            ab[w - d, : n + d] = np.diagonal(A, d)
    return ab


def _band_matvec(ab: np.ndarray, x: np.ndarray, w: int = BANDWIDTH) -> np.ndarray:
    """A @ x for A in the band layout of :func:`_band`; x of shape (n,) or (n, m)."""
    n = ab.shape[1]
    y = np.zeros_like(x, dtype=float)
    extra = (slice(None),) + (None,) * (x.ndim - 1)
    for d in range(-w, w + 1):
        row = ab[w - d]
        if d >= 0:
            y[: n - d] += row[d:][extra] * x[d:]
        else:
            y[-d:] += row[: n + d][extra] * x[: n + d]
    return y


def _nelson_banded(
    Kb: np.ndarray,
    Mb: np.ndarray,
    lam: float,
    phi: np.ndarray,
    dKb: list[np.ndarray],
    dMb: list[np.ndarray],
    dlam: np.ndarray,
) -> np.ndarray:
    """Nelson's eigenvector derivatives of one mode for every slot, shape (n, k), in band storage.

    The component k of largest |phi| is held at v_k = 0 by replacing row and column k of
    K - lam M by those of the identity (and rhs_k by 0), which leaves the band intact and
    the other components' equations as in the reduced system of :func:`_nelson`.
    """
    w = BANDWIDTH
    n = len(phi)
    Mphi = _band_matvec(Mb, phi)
    rhs = np.stack([-(_band_matvec(dK - lam * dM, phi) - dl * Mphi) for dK, dM, dl in zip(dKb, dMb, dlam)], axis=1)
    A = Kb - lam * Mb
    k = int(np.argmax(np.abs(phi)))
    for d in range(-w, w + 1):
        # Row k: A[k, k + d] sits at ab[w - d, k + d]; column k: A[k - d, k] at ab[w - d, k].
        if 0 <= k + d < n:
            A[w - d, k + d] = 0.0
        A[w + d, k] = 0.0 if d != 0 else 1.0
    rhs[k] = 0.0
    v = scipy.linalg.solve_banded((w, w), A, rhs, overwrite_ab=True, overwrite_b=True, check_finite=False)
    c = -(Mphi @ v) - 0.5 * np.array([phi @ _band_matvec(dM, phi) for dM in dMb])
    return v + phi[:, None] * c[None, :]


def _nelson(
    Kf: np.ndarray, Mf: np.ndarray, lam: float, phi: np.ndarray, dK: np.ndarray, dM: np.ndarray, dlam: float
) -> np.ndarray:
    rhs = -(dK - lam * dM - dlam * Mf) @ phi
    A = Kf - lam * Mf
    k = int(np.argmax(np.abs(phi)))
    keep = np.r_[0:k, k + 1 : len(phi)]
    v = np.zeros_like(phi)
    v[keep] = scipy.linalg.solve(A[np.ix_(keep, keep)], rhs[keep], assume_a="sym")
    c = -phi @ Mf @ v - 0.5 * phi @ dM @ phi
    return v + c * phi


def modal_sensitivities(
    spec: BeamSpec, parameters: Sequence[str], n_modes: int, sensors_x: Sequence[float] | None = None
) -> ModalSensitivity:
    """The first ``n_modes`` elastic modes and their analytic derivatives.

    Parameters
    ----------
    spec : BeamSpec
        The model at the parameter values.
    parameters : sequence of str
        Slots to differentiate with respect to (each of :data:`SENSITIVE_SLOTS`).
    n_modes : int
        Number of elastic modes.
    sensors_x : sequence of float, optional
        Sensor positions [m] (default the spec's).
    """
    sensors = tuple(spec.sensors_x if sensors_x is None else sensors_x)
    # The elastic modes and the rigid-body modes the supports leave (springs count as none).
    sol = solve_modes(spec, n_modes + expected_rigid_body_modes(spec))
    asm = sol.assembly
    r = sol.rigid_body_modes
    n = min(n_modes, len(sol.omega) - r)
    T = asm.T
    # T has orthonormal columns (a selection, or a null-space basis for off-node supports).
    Q = sol.vectors[asm.free, r : r + n] if asm.free is not None else T.T @ sol.vectors[:, r : r + n]
    lam = sol.omega[r : r + n] ** 2
    gaps = np.diff(lam) / np.maximum(lam[1:], 1e-300)
    if np.any(gaps < 1e-8):
        raise ModelError("repeated eigenvalues: Nelson's method needs distinct elastic frequencies")
    if asm.free is not None:
        # T selects DOFs: the reduced matrices are slices, banded (module docstring).
        S = sensor_matrix(spec, sensors)[:, asm.free]
        d_lambda, d_shapes = _banded_derivatives(spec, parameters, asm, Q, lam, S)
    else:
        S = sensor_matrix(spec, sensors) @ T
        d_lambda, d_shapes = _dense_derivatives(spec, parameters, asm, Q, lam, S)
    return ModalSensitivity(np.sqrt(lam), (S @ Q).T, d_lambda, d_shapes, tuple(parameters), r)


def _banded_derivatives(
    spec: BeamSpec, parameters: Sequence[str], asm: BeamAssembly, Q: np.ndarray, lam: np.ndarray, S: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """d lambda (n, k) and d(shapes at the sensors) (n, p, k) with band storage (T a selection)."""
    n = len(lam)
    free = asm.free
    assert free is not None
    d_lambda = np.zeros((n, len(parameters)))
    d_shapes = np.zeros((n, S.shape[0], len(parameters)))
    # Band storage from the start: the dense pair costs O(n^2) to build and to slice.
    Kfull, Mfull = assemble_banded(spec)
    Kb, Mb = reduce_band(Kfull, free), reduce_band(Mfull, free)
    columns, dKb, dMb = [], [], []
    for j, slot in enumerate(parameters):
        if parse_zone_parameter(slot) is None and slot not in SENSITIVE_SLOTS:
            matrix_derivatives(spec, slot, asm)  # the refusal of an unknown slot
        moved, step = _moved(spec, slot)
        if moved is None:
            continue
        Kmoved, Mmoved = assemble_banded(moved)
        dK, dM = (Kmoved - Kfull) / step, (Mmoved - Mfull) / step
        if not (dK.any() or dM.any()):
            continue
        columns.append(j)
        dKb.append(reduce_band(dK, free))
        dMb.append(reduce_band(dM, free))
    if not columns:
        return d_lambda, d_shapes
    for i in range(n):
        phi = Q[:, i]
        dl = np.array([phi @ _band_matvec(dK - lam[i] * dM, phi) for dK, dM in zip(dKb, dMb)])
        d_lambda[i, columns] = dl
        d_shapes[i][:, columns] = S @ _nelson_banded(Kb, Mb, lam[i], phi, dKb, dMb, dl)
    return d_lambda, d_shapes


def _dense_derivatives(
    spec: BeamSpec, parameters: Sequence[str], asm: BeamAssembly, Q: np.ndarray, lam: np.ndarray, S: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """d lambda and d shapes with dense matrices (T a null-space basis: supports between nodes)."""
    n = len(lam)
    T = asm.T
    Kf, Mf = asm.K_free, asm.M_free
    d_lambda = np.zeros((n, len(parameters)))
    d_shapes = np.zeros((n, S.shape[0], len(parameters)))
    for j, slot in enumerate(parameters):
        dK, dM = matrix_derivatives(spec, slot, asm)
        dKf, dMf = T.T @ dK @ T, T.T @ dM @ T
        if not (dKf.any() or dMf.any()):
            continue
        for i in range(n):
            phi = Q[:, i]
            dl = float(phi @ (dKf - lam[i] * dMf) @ phi)
            d_lambda[i, j] = dl
            d_shapes[i, :, j] = S @ _nelson(Kf, Mf, lam[i], phi, dKf, dMf, dl)
    return d_lambda, d_shapes
