"""Exact natural frequencies of Euler-Bernoulli frames: dynamic stiffness and Wittrick-Williams.

An independent reference for cmr_kb.structures.frame_fe/frame_modal: no finite
element, no shape function, no eigen-solver of the project. Each member (or each of
``split`` equal pieces of it) is represented by its exact harmonic dynamic stiffness
D(omega), the matrix that maps end displacements (a1, w1, theta1, a2, w2, theta2)
of a motion at frequency omega to end forces. With nu = omega sqrt(rhoA / EA) and
beta^4 = rhoA omega^2 / EI, lambda = beta L (Banerjee, "Dynamic stiffness
formulation for structural elements", Comput. Struct. 63 (1997); Williams and
Wittrick, Int. J. Mech. Sci. 12 (1970)):

    axial:    EA nu / sin(nu L) [[cos nu L, -1], [-1, cos nu L]]              (R1)

    bending:  EI / delta, delta = 1 - cos(lambda) cosh(lambda), with          (R2)
      d11 = d33 =  beta^3 (cos sinh + sin cosh)      d12 = -d34 = beta^2 sin sinh
      d13 =       -beta^3 (sin + sinh)               d14 = -d23 = beta^2 (cosh - cos)
      d22 = d44 =  beta (sin cosh - cos sinh)        d24 =        beta (sinh - sin)

Wittrick-Williams: the number of natural frequencies below omega is

    J(omega) = sum over pieces of J0 + s{D(omega)},                           (R3)

s{D} the number of negative eigenvalues of the assembled, supported D(omega), J0
the number of frequencies of the piece with both ends clamped below omega:
floor(nu L / pi) axially and i - (1 - (-1)^i sgn(delta)) / 2, i = floor(lambda / pi),
in bending. Bisection on J then brackets each frequency to 1e-13 relative, and the
null vector of D(omega_n) is the exact mode shape at the nodes.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from cmr_kb.structures.frame_spec import FrameSpec


def member_dynamic_stiffness(EA: float, EI: float, rhoA: float, L: float, omega: float) -> np.ndarray:
    """Eqs. (R1, R2) in member axes, DOFs (a1, w1, theta1, a2, w2, theta2), shape (6, 6)."""
    D = np.zeros((6, 6))
    nu = omega * math.sqrt(rhoA / EA)
    if nu * L < 1e-6:
        D[np.ix_([0, 3], [0, 3])] = EA / L * np.array([[1.0, -1.0], [-1.0, 1.0]])
    else:
        x = nu * L
        D[np.ix_([0, 3], [0, 3])] = EA * nu / math.sin(x) * np.array([[math.cos(x), -1.0], [-1.0, math.cos(x)]])
    beta = (rhoA * omega**2 / EI) ** 0.25
    lam = beta * L
    if lam < 1e-3:
        # The static limit: Eq. (R2) loses its digits to cancellation as lambda -> 0.
        b = (
            EI
            / L**3
            * np.array(
                [
                    [12, 6 * L, -12, 6 * L],
                    [6 * L, 4 * L * L, -6 * L, 2 * L * L],
                    [-12, -6 * L, 12, -6 * L],
                    [6 * L, 2 * L * L, -6 * L, 4 * L * L],
                ]
            )
        )
    else:
        c, s, ch, sh = math.cos(lam), math.sin(lam), math.cosh(lam), math.sinh(lam)
        delta = 1.0 - c * ch
        d11 = beta**3 * (c * sh + s * ch)
        d12 = beta**2 * s * sh
        d13 = -(beta**3) * (s + sh)
        d14 = beta**2 * (ch - c)
        d22 = beta * (s * ch - c * sh)
        d24 = beta * (sh - s)
        b = (
            EI
            / delta
            * np.array([[d11, d12, d13, d14], [d12, d22, -d14, d24], [d13, -d14, d11, -d12], [d14, d24, -d12, d22]])
        )
    D[np.ix_([1, 2, 4, 5], [1, 2, 4, 5])] = b
    return D


def clamped_count(EA: float, EI: float, rhoA: float, L: float, omega: float) -> int:
    """J0 of one piece: its clamped-clamped frequencies below omega, axial and bending (Eq. R3)."""
    nu_L = omega * math.sqrt(rhoA / EA) * L
    lam = (rhoA * omega**2 / EI) ** 0.25 * L
    i = math.floor(lam / math.pi)
    sign = math.copysign(1.0, 1.0 - math.cos(lam) * math.cosh(lam))
    return math.floor(nu_L / math.pi) + int(i - (1 - (-1) ** i * sign) / 2)


@dataclass
class _Piece:
    EA: float
    EI: float
    rhoA: float
    L: float
    c: float
    s: float
    dofs: list[int]  # (u1, v1, theta1, u2, v2, theta2) global


class DynamicStiffnessModel:
    """A frame spec as exact pieces: each member cut into ``split`` equal pieces and at its point masses.

    ``points`` lists, per DSM node, (member, s) of one member through it, so shapes can be
    compared with the finite-element model at the same places.
    """

    def __init__(self, spec: FrameSpec, split: int = 1):
        self.spec = spec
        n = 0

        def take(k: int) -> list[int]:
            nonlocal n
            n += k
            return list(range(n - k, n))

        uv: dict[str, list[int]] = {node.name: take(2) for node in spec.nodes}
        unrigid = [j for j in spec.joints if not (j.kind == "rigid" or (j.kind == "motor" and j.locked))]
        base = {node.name: take(1)[0] for node in spec.nodes}  # each node's first-side rotation
        own: dict[tuple[str, str], int] = {}
        self.couplings: list[tuple[int, int, float, float, float]] = []  # (first, second, k, J_r, n)
        for joint in unrigid:
            theta = take(1)[0]
            for name in joint.members:
                own[(joint.node, name)] = theta
            k = joint.stiffness if joint.kind in ("spring", "motor") else 0.0
            self.couplings.append((base[joint.node], theta, k, joint.rotor_inertia, joint.gear_ratio))
        self.locked_rotors = [(base[j.node], j.rotor_inertia) for j in spec.joints if j not in unrigid]
        self.pieces: list[_Piece] = []
        self.points: list[tuple[str, float, list[int]]] = []  # (member, s, (u, v) DOFs)
        self.masses: list[tuple[list[int], float, float]] = []  # (u, v, theta), m, J
        for m in spec.members:
            a, b = spec.node(m.start), spec.node(m.end)
            L = math.hypot(b.x - a.x, b.y - a.y)
            c, s = (b.x - a.x) / L, (b.y - a.y) / L
            cuts = {L * k / split for k in range(1, split)}
            cuts |= {pm.s for pm in spec.masses if pm.member == m.name and 0 < pm.s < L}
            stations = [0.0, *sorted(cuts), L]
            nodes = [[*uv[m.start], own.get((m.start, m.name), base[m.start])]]
            nodes += [take(3) for _ in stations[1:-1]]
            nodes.append([*uv[m.end], own.get((m.end, m.name), base[m.end])])
            for k in range(len(stations) - 1):
                self.pieces.append(
                    _Piece(m.EA, m.EI, m.rhoA, stations[k + 1] - stations[k], c, s, nodes[k] + nodes[k + 1])
                )
            for st, dofs in zip(stations, nodes):
                self.points.append((m.name, st, dofs[:2]))
                for pm in spec.masses:
                    if pm.member == m.name and abs(pm.s - st) <= 1e-12 * L:
                        self.masses.append((dofs, pm.m, pm.J))
        for pm in spec.masses:
            if pm.node is not None:
                self.masses.append(([*uv[pm.node], base[pm.node]], pm.m, pm.J))
        self.n = n
        # The supported coordinates: u = T q.
        T = np.eye(n)
        drop: list[int] = []
        self.springs: list[tuple[int, float]] = []
        for sup in spec.supports:
            u, v = uv[sup.node]
            if sup.kind in ("clamped", "pinned"):
                drop += [u, v]
            if sup.kind in ("clamped", "sliding"):
                drop.append(base[sup.node])
            if sup.kind in ("roller", "sliding"):
                nx, ny = sup.normal
                T[[u, v], u] = (-ny, nx)  # keeps the tangent
                drop.append(v)
            if sup.kind == "spring":
                self.springs += [(u, sup.kx), (v, sup.ky), (base[sup.node], sup.kr)]
        # Coordinates nothing acts on (the first side of a joint whose members all turn with it).
        touched = {d for p in self.pieces for d in p.dofs}
        touched |= {d for f, sec, k, J, _ in self.couplings for d in (f, sec) if k > 0 or J > 0}
        touched |= {d for d, k in self.springs if k > 0} | {r for r, _ in self.locked_rotors}
        touched |= {dofs[2] for dofs, _, J in self.masses if J > 0}
        keep = [i for i in range(n) if i not in set(drop) and i in touched]
        self.T = T[:, keep]

    def matrix(self, omega: float) -> np.ndarray:
        """The supported dynamic stiffness T' D(omega) T."""
        D = np.zeros((self.n, self.n))
        for p in self.pieces:
            R = np.array([[p.c, p.s, 0.0], [-p.s, p.c, 0.0], [0.0, 0.0, 1.0]])
            Tp = np.kron(np.eye(2), R)
            D[np.ix_(p.dofs, p.dofs)] += Tp.T @ member_dynamic_stiffness(p.EA, p.EI, p.rhoA, p.L, omega) @ Tp
        w2 = omega**2
        for first, second, k, J, ratio in self.couplings:
            idx = [first, second]
            r = np.array([1.0 - ratio, ratio])
            D[np.ix_(idx, idx)] += k * np.array([[1.0, -1.0], [-1.0, 1.0]]) - w2 * J * np.outer(r, r)
        for theta, J in self.locked_rotors:
            D[theta, theta] -= w2 * J
        for dofs, m, J in self.masses:
            D[dofs[0], dofs[0]] -= w2 * m
            D[dofs[1], dofs[1]] -= w2 * m
            D[dofs[2], dofs[2]] -= w2 * J
        for dof, k in self.springs:
            D[dof, dof] += k
        return self.T.T @ D @ self.T

    def count(self, omega: float) -> int:
        """J(omega) of Eq. (R3): natural frequencies below omega."""
        j0 = sum(clamped_count(p.EA, p.EI, p.rhoA, p.L, omega) for p in self.pieces)
        D = self.matrix(omega)
        # S D S has D's inertia (Sylvester) and entries of order 1: an axial stiffness
        # EA / L a million times the bending terms then costs no digits of the count.
        scale = 1.0 / np.sqrt(np.maximum(np.abs(np.diag(D)), 1e-300))
        return j0 + int(np.sum(np.linalg.eigvalsh(scale[:, None] * D * scale[None, :]) < 0))

    def frequencies(self, n: int, omega_low: float) -> tuple[np.ndarray, int]:
        """The first ``n`` frequencies above zero [rad/s] and the count of zero ones (those below ``omega_low``)."""
        zero = self.count(omega_low)
        hi = 2 * omega_low
        while self.count(hi) < zero + n:
            hi *= 2
        out = []
        for k in range(zero + 1, zero + n + 1):
            lo, up = omega_low, hi
            while up - lo > 1e-13 * up:
                mid = 0.5 * (lo + up)
                if self.count(mid) >= k:
                    up = mid
                else:
                    lo = mid
            out.append(0.5 * (lo + up))
        return np.array(out), zero

    def shape(self, omega: float) -> np.ndarray:
        """(u, v) at every point of ``points`` in the mode at ``omega`` (a frequency), shape (2 n_points,)."""
        values, vectors = np.linalg.eigh(self.matrix(omega))
        full = self.T @ vectors[:, np.argmin(np.abs(values))]
        return np.concatenate([full[dofs] for _, _, dofs in self.points])
