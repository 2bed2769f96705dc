"""The matrix-level model handed to controller design: symmetric M, C, K at NM sensor DOFs (MCKID).

The paper's identification program (MCKID, Sec. II) returns mass, damping and
stiffness matrices in physical coordinates from modal data.  Here they follow
from the identified form and parameters: with Phi the (NM x NM) matrix whose
columns are the first NM elastic mode shapes (mass-normalized) at NM sensor
positions, Omega = diag(omega_i) and Z = diag(zeta_i),

    M = Phi^-T Phi^-1,   K = Phi^-T Omega^2 Phi^-1,   C = Phi^-T (2 Z Omega) Phi^-1,

so Phi' M Phi = I, Phi' K Phi = Omega^2 and Phi' C Phi = 2 Z Omega: the model's
eigensolution is the identified modes, M and K are symmetric positive
definite (the elastic modes only: rigid-body modes are not among the NM modes
of J) and C is symmetric.  The NM sensors are those of the packet chosen by
QR factorization with column pivoting of the shape matrix, which keeps Phi as
well conditioned as the sensors allow.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np
import scipy.linalg

from cmr_kb.errors import ModelError
from cmr_kb.kb.frames import KnowledgeBase
from cmr_kb.structures.modal import modal_response
from cmr_kb.structures.spec import spec_for_frame

__all__ = ["ReducedModel", "reduced_model", "write_reduced_model"]


@dataclass(frozen=True)
class ReducedModel:
    """M, C, K of order NM at NM sensor DOFs, and the modes they reproduce.

    Attributes
    ----------
    M, C, K : ndarray, shape (NM, NM)
        Mass [kg], damping [N s/m], stiffness [N/m] in the displacements at ``dofs_x``.
    dofs_x : tuple of float
        Positions of the NM transverse-displacement DOFs [m].
    omega : ndarray, shape (NM,)
        The identified natural frequencies [rad/s].
    zeta : ndarray, shape (NM,)
        Modal damping ratios.
    shapes : ndarray, shape (NM, NM)
        Mass-normalized mode shapes at ``dofs_x``, one row per mode.
    condition : float
        Condition number of the shape matrix at the chosen DOFs.
    """

    M: np.ndarray
    C: np.ndarray
    K: np.ndarray
    dofs_x: tuple[float, ...]
    omega: np.ndarray
    zeta: np.ndarray
    shapes: np.ndarray
    condition: float

    def to_dict(self) -> dict[str, Any]:
        return {
            "order": len(self.dofs_x),
            "dofs_x": list(self.dofs_x),
            "condition": self.condition,
            "frequencies_hz": [float(w / (2 * np.pi)) for w in self.omega],
        }


def reduced_model(
    kb: KnowledgeBase,
    frame: str,
    parameters: Mapping[str, Any] | None = None,
    n_modes: int | None = None,
    sensors_x: Sequence[float] | None = None,
    damping: Sequence[float] | np.ndarray | None = None,
) -> ReducedModel:
    """The MCKID model of ``frame`` at ``parameters``.

    Parameters
    ----------
    kb, frame, parameters
        The identified form and its parameter set (slot overrides).
    n_modes : int, optional
        NM (default the knowledge file's ``modes``).
    sensors_x : sequence of float, optional
        Candidate DOF positions [m] (default the frame's sensors); NM of them are used.
    damping : sequence or ndarray of float, optional
        Modal damping ratio per mode (default the model's ``damping_ratio`` for all).
    """
    nm = int(n_modes or kb.header.modes)
    spec = spec_for_frame(kb, frame, parameters)
    candidates = tuple(float(x) for x in (sensors_x if sensors_x is not None else spec.sensors_x))
    if len(candidates) < nm:
        raise ModelError(f"an order-{nm} model needs at least {nm} sensor positions, not {len(candidates)}")
    resp = modal_response(spec, nm, candidates)
    if len(resp.omega) < nm:
        raise ModelError(f"model {frame} has only {len(resp.omega)} elastic modes")
    shapes_all = np.asarray(resp.shapes)  # (nm, p)
    _, _, pivots = scipy.linalg.qr(shapes_all, pivoting=True, mode="economic")
    chosen = np.sort(pivots[:nm])
    Phi = shapes_all[:, chosen].T  # columns: modes at the chosen DOFs
    condition = float(np.linalg.cond(Phi))
    if not np.isfinite(condition) or condition > 1e8:
        raise ModelError("the sensors cannot tell the modes apart (singular shape matrix)")
    omega = np.asarray(resp.omega, dtype=float)
    zeta = np.full(nm, spec.damping_ratio) if damping is None else np.asarray(damping, dtype=float)[:nm]
    if len(zeta) < nm or np.any((zeta < 0) | (zeta >= 1)):
        raise ModelError("damping: one ratio in [0, 1) per mode")
    Pinv = np.linalg.inv(Phi)

    def congruence(diagonal: np.ndarray) -> np.ndarray:
        A = Pinv.T @ np.diag(diagonal) @ Pinv
        return 0.5 * (A + A.T)

    M = congruence(np.ones(nm))
    K = congruence(omega**2)
    C = congruence(2 * zeta * omega)
    return ReducedModel(M, C, K, tuple(candidates[i] for i in chosen), omega, zeta, Phi.T.copy(), condition)


def write_reduced_model(model: ReducedModel, path: str | Path) -> None:
    """Write ``M``, ``C``, ``K``, ``dofs_x`` (and ``omega``, ``zeta``) to an ``.npz`` file, atomically."""
    from cmr_kb.inputs import atomic_output

    path = Path(path)
    if path.suffix.lower() != ".npz":
        raise ModelError(f"{path}: the MCK model is written as .npz")
    if not path.parent.is_dir():
        raise ModelError(f"{path}: the directory {path.parent} does not exist")
    with atomic_output(path) as tmp:
        with open(tmp, "wb") as handle:
            np.savez(
                handle,
                M=model.M,
                C=model.C,
                K=model.K,
                dofs_x=np.array(model.dofs_x),
                omega=model.omega,
                zeta=model.zeta,
            )
