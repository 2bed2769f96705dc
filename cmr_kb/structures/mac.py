"""The modal assurance criterion: the degree of linear dependence of two mode shapes."""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

__all__ = ["mac", "mac_matrix"]


def mac(u: ArrayLike, v: ArrayLike) -> float:
    """Modal assurance criterion of two real shape vectors, in [0, 1]."""
    u = np.asarray(u, dtype=float)
    v = np.asarray(v, dtype=float)
    den = float(u @ u) * float(v @ v)
    return 0.0 if den == 0 else float((u @ v) ** 2 / den)


def mac_matrix(U: ArrayLike, V: ArrayLike) -> np.ndarray:
    """MAC of every row of U against every row of V, shape (len(U), len(V))."""
    U = np.asarray(U, dtype=float)
    V = np.asarray(V, dtype=float)
    num = (U @ V.T) ** 2
    den = np.outer(np.einsum("ij,ij->i", U, U), np.einsum("ij,ij->i", V, V))
    with np.errstate(invalid="ignore", divide="ignore"):
        out = np.where(den > 0, num / den, 0.0)
    return np.clip(out, 0.0, 1.0)
