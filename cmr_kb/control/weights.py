"""State weights Q for the modal state z = [eta; eta_dot] (Eq. 17)."""

from __future__ import annotations

import numpy as np

from cmr_kb.errors import DesignError

__all__ = ["energy_weight", "inverse_eigenvalue_weight", "state_weight", "Q_CHOICES"]

Q_CHOICES = ("energy", "inverse-eig")


def _reference_lambda(omega: np.ndarray) -> float:
    elastic = omega[omega > 0]
    if elastic.size == 0:
        raise DesignError("the model has no elastic mode to scale the weights with")
    return float(elastic[0] ** 2)


def energy_weight(omega: np.ndarray) -> np.ndarray:
    """Q with z'Qz the plant energy, Eq. (17): E = 1/2 (eta' Lambda eta + eta_dot' eta_dot).

    A rigid-body mode stores no strain energy, so its displacement would go
    unweighted and (A, Q^1/2) would not be detectable; it is weighted with the
    first elastic eigenvalue instead.
    """
    omega = np.asarray(omega, dtype=float)
    lam = np.where(omega > 0, omega**2, _reference_lambda(omega))
    return 0.5 * np.diag(np.concatenate([lam, np.ones_like(lam)]))


def inverse_eigenvalue_weight(omega: np.ndarray) -> np.ndarray:
    """Diagonal Q inversely proportional to the squared eigenvalues (the moment-rate example, Sec. VI).

    Mode i gets (lambda_1 / lambda_i)^2 on eta_i and on eta_dot_i, lambda = omega^2,
    so the first elastic mode has weight 1; rigid-body modes get weight 1.
    """
    omega = np.asarray(omega, dtype=float)
    lam1 = _reference_lambda(omega)
    lam = np.where(omega > 0, omega**2, lam1)
    q = (lam1 / lam) ** 2
    return np.diag(np.concatenate([q, q]))


def state_weight(kind: str, omega: np.ndarray) -> np.ndarray:
    """Q by name: "energy" (Eq. 17) or "inverse-eig"."""
    if kind == "energy":
        return energy_weight(omega)
    if kind == "inverse-eig":
        return inverse_eigenvalue_weight(omega)
    raise DesignError(f"unknown state weight {kind!r}; choose one of {', '.join(Q_CHOICES)}")
