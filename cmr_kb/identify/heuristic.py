"""The heuristic model evaluation J of Eq. (56), and a lower bound on it for A*.

For measured modes i (frequency w~_i, shape phi~_i at the sensors) and model
modes j (w_j, phi_j at the same sensors) the cost of pairing i with j is

    c_ij = a * e_ij^2 + b * (1 - MAC(phi~_i, phi_j)),   e_ij = (w_j^2 - w~_i^2) / (w_j w~_i)

the normalized squared-frequency error and the mode-shape term of Eq. (56),
with MAC(u, v) = |u'v|^2 / (u'u v'v), the degree of linear dependence of the
two shapes.  Without measured shapes the second term is absent.

The squared-frequency error is normalized by w_j w~_i rather than by w~_i^2:
for small errors both give e = 2 dw/w, but dividing by the measured value only
makes a model too soft by a factor 2 cost at most 1 per mode and one too stiff
by the same factor 9, which biases every search towards soft models (tip
masses, spring roots).  With w_j w~_i the error is antisymmetric,
e(w, w~) = -e(w~, w).

    J = min over order-preserving alignments of
        sum of c_ij over the paired modes + p * (modes left unpaired)

over the first NM measured modes and the first NM + slack model modes.  An
alignment pairs measured and model modes in frequency order, and may skip a
model mode (a mode the measurement missed) or a measured mode (a spurious one)
at the cost p, the skip penalty; model modes above the last pair are free.  So
a missed or an extra mode spoils one pair only, not every pair after it, and
a model cannot match by sliding its modes past the measured ones for free (a
heavy tip mass makes modes 2-4 of a cantilever look like modes 1-3 of a
clamped-supported beam).  Defining J as this minimum also makes the A* bound
below exact to state.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Iterable

import numpy as np
from numpy.typing import ArrayLike

from cmr_kb.structures.mac import mac, mac_matrix

__all__ = [
    "Weights",
    "Evaluation",
    "mac",
    "mac_matrix",
    "pairing_costs",
    "frequency_error",
    "align_modes",
    "evaluate_j",
    "SubtreeSpread",
    "subtree_spread",
    "lower_bound_j",
]


@dataclass(frozen=True)
class Weights:
    """The weights a (frequency) and b (mode shape) of Eq. (56), and the skip penalty p."""

    a: float = 1.0
    b: float = 1.0
    skip: float = 1.0


@dataclass(frozen=True)
class Evaluation:
    """J of one model against one packet, with the pairing that gives it.

    Attributes
    ----------
    J : float
        Eq. (56) at the best alignment, skip penalties included.
    pairs : tuple of (int, int)
        (measured mode index, model mode index); unpaired modes are absent.
    frequency_terms : tuple of float
        a * e_i^2 per pair, e_i the normalized squared-frequency error.
    shape_terms : tuple of float
        b * (1 - MAC_i) per pair (empty without measured shapes).
    mac : tuple of float
        MAC_i per pair (empty without measured shapes).
    """

    J: float
    pairs: tuple[tuple[int, int], ...]
    frequency_terms: tuple[float, ...]
    shape_terms: tuple[float, ...]
    mac: tuple[float, ...]


def frequency_error(model_omega: ArrayLike, measured_omega: ArrayLike) -> np.ndarray:
    """Normalized squared-frequency error e = (w^2 - w~^2) / (w w~), elementwise."""
    w = np.asarray(model_omega, dtype=float)
    wm = np.asarray(measured_omega, dtype=float)
    return (w**2 - wm**2) / (w * wm)


def pairing_costs(
    measured_omega: ArrayLike,
    measured_shapes: ArrayLike | None,
    model_omega: ArrayLike,
    model_shapes: ArrayLike | None,
    weights: Weights,
) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """Cost matrix c_ij, its frequency part and the MAC matrix (None without shapes)."""
    e = frequency_error(np.asarray(model_omega, dtype=float)[None, :], np.asarray(measured_omega, dtype=float)[:, None])
    freq = weights.a * e**2
    if measured_shapes is None or model_shapes is None:
        return freq, freq, None
    M = mac_matrix(measured_shapes, model_shapes)
    return freq + weights.b * (1.0 - M), freq, M


def align_modes(cost: np.ndarray, skip: float) -> tuple[float, tuple[tuple[int, int], ...]]:
    """Least-cost order-preserving alignment of measured (rows) and model (columns) modes.

    Parameters
    ----------
    cost : ndarray, shape (n, m)
        Pairing cost of measured mode i with model mode j.
    skip : float
        Cost of leaving a measured mode, or a model mode below the last pair, unpaired.

    Returns
    -------
    total : float
        The least total cost.
    pairs : tuple of (i, j)
        The pairs of that alignment, in order.
    """
    n, m = cost.shape
    # Plain floats: the table is small (NM x (NM + slack)) and numpy scalar
    # indexing would dominate the time of every evaluation of J.
    c = cost.tolist()
    D = [[skip * j for j in range(m + 1)]]
    move = [[1] * (m + 1)]  # 0 pair, 1 skip model mode, 2 skip measured mode
    for i in range(1, n + 1):
        row = [skip * i]
        mrow = [2]
        prev = D[i - 1]
        ci = c[i - 1]
        for j in range(1, m + 1):
            pair = prev[j - 1] + ci[j - 1]
            skip_model = row[j - 1] + skip
            skip_measured = prev[j] + skip
            if pair <= skip_model and pair <= skip_measured:
                row.append(pair)
                mrow.append(0)
            elif skip_model <= skip_measured:
                row.append(skip_model)
                mrow.append(1)
            else:
                row.append(skip_measured)
                mrow.append(2)
        D.append(row)
        move.append(mrow)
    # Model modes above the last pair cost nothing: take the best end column.
    last = D[n]
    j = min(range(m + 1), key=last.__getitem__)
    total = float(last[j])
    pairs = []
    i = n
    while i > 0 and j > 0:
        k = move[i][j]
        if k == 0:
            pairs.append((i - 1, j - 1))
            i, j = i - 1, j - 1
        elif k == 1:
            j -= 1
        else:
            i -= 1
    return total, tuple(reversed(pairs))


def evaluate_j(
    measured_omega: ArrayLike,
    measured_shapes: ArrayLike | None,
    model_omega: ArrayLike,
    model_shapes: ArrayLike | None,
    weights: Weights,
) -> Evaluation:
    """J, Eq. (56), of a model against measured modes.

    Parameters
    ----------
    measured_omega : array, shape (nm,)
        Measured natural frequencies [rad/s] (the first NM modes of a packet).
    measured_shapes : array (nm, p) or None
        Measured shapes at p sensors, or None for a frequency-only packet.
    model_omega : array, shape (nq,)
        Model frequencies [rad/s], nq >= nm (NM plus the pairing slack).
    model_shapes : array, shape (nq, p)
        Model shapes at the same sensors.
    weights : Weights
        a and b.
    """
    cost, freq, M = pairing_costs(measured_omega, measured_shapes, model_omega, model_shapes, weights)
    J, pairs = align_modes(cost, weights.skip)
    freq_terms = tuple(float(freq[r, c]) for r, c in pairs)
    if M is None:
        return Evaluation(J, pairs, freq_terms, (), ())
    macs = tuple(float(M[r, c]) for r, c in pairs)
    return Evaluation(J, pairs, freq_terms, tuple(weights.b * (1 - m) for m in macs), macs)


@dataclass(frozen=True)
class SubtreeSpread:
    """How far the responses of a set of models reach from one reference model.

    Per model mode index j: ``ratio_low[j]`` and ``ratio_high[j]`` bound
    w_d,j / w_j over the models d of the set, and ``angle[j]`` bounds the angle
    between phi_d,j and phi_j [rad], arccos(sqrt(MAC)), a metric on lines.
    """

    ratio_low: np.ndarray
    ratio_high: np.ndarray
    angle: np.ndarray


def subtree_spread(
    reference_omega: ArrayLike, reference_shapes: ArrayLike | None, others: Iterable[tuple[ArrayLike, ArrayLike]]
) -> SubtreeSpread:
    """Spread of ``others`` (pairs of omega, shapes) around a reference response.

    The ratios and angles of all models are computed as one array operation:
    a branch of a large net holds hundreds of models, and a per-model loop of
    MACs cost 30 ms per A* expansion on a 1,099-model net.
    """
    w = np.asarray(reference_omega, dtype=float)
    others = list(others)
    if not others:
        return SubtreeSpread(np.ones_like(w), np.ones_like(w), np.zeros_like(w))
    n = len(w)
    ratio = np.vstack([np.asarray(omega, dtype=float)[:n] for omega, _ in others]) / w
    low = np.minimum(1.0, ratio.min(axis=0))
    high = np.maximum(1.0, ratio.max(axis=0))
    ang = np.zeros_like(w)
    if reference_shapes is not None and np.size(reference_shapes):
        ref = np.asarray(reference_shapes, dtype=float)[:n]
        shapes = np.stack([np.asarray(s, dtype=float)[:n] for _, s in others])  # (models, modes, sensors)
        num = np.einsum("mjs,js->mj", shapes, ref) ** 2
        den = np.einsum("mjs,mjs->mj", shapes, shapes) * np.einsum("js,js->j", ref, ref)
        with np.errstate(invalid="ignore", divide="ignore"):
            m = np.where(den > 0, num / den, 0.0)
        ang = np.arccos(np.sqrt(np.clip(m, 0.0, 1.0))).max(axis=0)
    return SubtreeSpread(low, high, ang)


def lower_bound_j(
    measured_omega: ArrayLike,
    measured_shapes: ArrayLike | None,
    reference_omega: ArrayLike,
    reference_shapes: ArrayLike | None,
    spread: SubtreeSpread,
    weights: Weights,
) -> float:
    """A lower bound on J for every model whose response lies within ``spread``.

    For a model d of the set and any alignment, per pair (i, j): e is
    increasing in the model frequency, so e_ij(d) lies between
    e(w_j ratio_low_j, w~_i) and e(w_j ratio_high_j, w~_i), and |e_ij(d)| is at
    least the distance of 0 from that interval; by the triangle inequality for
    angles between lines,

        angle(phi~_i, phi_d,j) >= max(0, angle(phi~_i, phi_j) - spread.angle[j])

    and 1 - MAC = sin^2(angle).  The skip penalties do not depend on the model,
    so the least-cost alignment of these per-pair bounds is below J(d).  The
    bound is admissible for any measurement; A* with it returns the global
    minimum of J over R.
    """
    wm = np.asarray(measured_omega, dtype=float)[:, None]
    w = np.asarray(reference_omega, dtype=float)[None, :]
    e_low = frequency_error(w * spread.ratio_low[None, :], wm)
    e_high = frequency_error(w * spread.ratio_high[None, :], wm)
    gap = np.maximum(0.0, np.maximum(e_low, -e_high))
    bound = weights.a * gap**2
    if measured_shapes is not None and reference_shapes is not None:
        M = mac_matrix(measured_shapes, reference_shapes)
        theta = np.arccos(np.sqrt(M))
        bound = bound + weights.b * np.sin(np.maximum(0.0, theta - spread.angle[None, :])) ** 2
    return align_modes(bound, weights.skip)[0]
