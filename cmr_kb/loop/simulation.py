"""The actual plant in the loop: exact sampled modal dynamics, form switches with state carry-over.

Each form of the actual plant is the fine-mesh plant of :func:`cmr_kb.measure.make_plant`
(4x the frame's elements, modal damping), in modal state form z = [eta; eta_dot]
(Eqs. 13-15) with the controller's own instrumentation (:func:`cmr_kb.control.instrumentation`)
and the disturbance forces as extra inputs.  Modes above ``modes_below_hz`` are left
out, as :mod:`cmr_kb.measure.simulate` leaves out modes above 0.45 fs.  The
controller samples y every dt and holds u (zero-order hold), so the discretization

    z[k+1] = Ad z[k] + Bd [u[k]; w[k]],   [[Ad, Bd], [0, I]] = expm([[A, B], [0, 0]] dt)

is exact.  With a one-sample computation delay, u[k] = -G y[k-1].

At a switch the displacement field u = Phi eta and the velocity field v = Phi eta_dot
carry over onto the new plant's admissible space (T: its free DOFs) by a map that cannot
raise the energy (:func:`carry_over`, Eqs. C1-C3):

- the velocity keeps the momentum of the mass the two forms share, in every admissible
  direction (an inelastic impact): a new support absorbs the momentum of the point it stops,
  a payload picked up joins at rest, a released one takes its momentum along;
- the displacement is the new form's configuration of least total potential energy under the
  elastic load that held the shared structure in u: the beam is deformed quasi-statically to
  meet a new support, a spring that engages does so unstressed, and a rigid-body
  displacement carries no load into a form that holds it (a joint locks at the angle it is at).
  Where the new form has rigid-body modes, inertia relief balances the load's rigid-body part
  and the rigid-body coordinates are kept in the mass inner product, by a bordered solve.

The energy before, after the carry-over (all modes) and in the modes the simulation keeps
is reported; the kept modes' energy never exceeds the energy before.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Sequence

import numpy as np
import scipy.linalg

from cmr_kb.control import ModalStateSpace, instrumentation, modal_state_space
from cmr_kb.control.rolloff import filtered_blocks
from cmr_kb.errors import ModelError
from cmr_kb.kb import KnowledgeBase
from cmr_kb.measure import Plant, make_plant
from cmr_kb.structures import assemble

__all__ = [
    "PlantForm",
    "EnergyAccount",
    "build_plant_form",
    "carry_over",
    "carried_fields",
    "discrete_loop",
    "loop_poles",
    "response_point",
    "modal_energy",
    "shared_part",
]


@dataclass
class PlantForm:
    """One form of the actual plant, ready for the sampled loop.

    Attributes
    ----------
    frame, overrides :
        What it is.
    plant : Plant
        The fine-mesh plant.
    ss : ModalStateSpace
        Kept modes with the controller's actuators and sensors.
    W : ndarray, shape (2n, d)
        Input columns of the disturbance forces (one per random-force position).
    Ad, Bd, Wd : ndarray
        Exact ZOH discretization at ``dt``: z+ = Ad z + Bd u + Wd w.
    dt : float
        Controller sample time [s].
    M, K : ndarray
        Full-DOF mass and stiffness matrices (constrained DOFs included).
    T : ndarray
        Map from the free DOFs to all DOFs (constraints of the form).
    response_x : float
        Where "tip velocity" is read [m].
    velocity_row : ndarray
        Velocity at ``response_x`` per state.
    """

    frame: str
    overrides: dict[str, Any]
    plant: Plant
    ss: ModalStateSpace
    W: np.ndarray
    Ad: np.ndarray
    Bd: np.ndarray
    Wd: np.ndarray
    dt: float
    M: np.ndarray
    K: np.ndarray
    T: np.ndarray
    response_x: float
    velocity_row: np.ndarray = field(repr=False)

    @property
    def n_modes(self) -> int:
        return self.ss.n_modes

    @property
    def Phi(self) -> np.ndarray:
        """Kept modes on all DOFs."""
        return self.plant.solution.vectors[:, : self.n_modes]

    @property
    def first_elastic_omega(self) -> float:
        omega = self.plant.solution.omega
        return float(omega[omega > 0][0])


def response_point(length: float, right_end: str, actuators_x: Sequence[float], requested: float | None) -> float:
    """Where tip velocity is read: the requested point, else the tip, else (tip held) the outermost actuator."""
    if requested is not None:
        return float(requested)
    # As the design's impulse response does: a held tip does not move.
    return max(actuators_x) if right_end in ("pinned", "clamped") else float(length)


def build_plant_form(
    kb: KnowledgeBase,
    frame: str,
    overrides: dict[str, Any],
    *,
    sensing: str,
    pairs: int | None,
    damping_ratio: float,
    dt: float,
    modes_below_hz: float,
    elements: int | None = None,
    disturbance_x: Sequence[float] = (),
    response_x: float | None = None,
) -> PlantForm:
    """The actual plant of one configuration, discretized for a controller sampling every ``dt`` [s]."""
    plant = make_plant(kb, frame, overrides, elements=elements, damping_ratio=damping_ratio)
    sol = plant.solution
    keep = int(np.count_nonzero(sol.omega < 2 * np.pi * modes_below_hz))
    if keep == 0:
        raise ModelError(f"{frame}: no plant mode below {modes_below_hz:g} Hz")
    actuators, sensors = instrumentation(sensing, plant.spec.actuators_x, pairs)
    ss = modal_state_space(sol, actuators, sensors, n_modes=keep)
    W = np.column_stack([ss.force_column(x) for x in disturbance_x]) if disturbance_x else np.zeros((2 * keep, 0))
    m, d = ss.B.shape[1], W.shape[1]
    aug = np.zeros((2 * keep + m + d, 2 * keep + m + d))
    aug[: 2 * keep, : 2 * keep] = ss.A
    aug[: 2 * keep, 2 * keep : 2 * keep + m] = ss.B
    aug[: 2 * keep, 2 * keep + m :] = W
    E = scipy.linalg.expm(aug * dt)
    asm = assemble(plant.spec)
    x_r = response_point(plant.spec.length, plant.spec.right, plant.spec.actuators_x, response_x)
    return PlantForm(
        frame,
        dict(overrides),
        plant,
        ss,
        W,
        E[: 2 * keep, : 2 * keep],
        E[: 2 * keep, 2 * keep : 2 * keep + m],
        E[: 2 * keep, 2 * keep + m :],
        dt,
        asm.M,
        asm.K,
        asm.T,
        x_r,
        ss.velocity_row(x_r),
    )


def modal_energy(form: PlantForm, z: np.ndarray) -> tuple[float, float]:
    """Kinetic and potential energy [J] of modal state z (mass-normalized modes).

    With eta the kept modes' coordinates, T = 1/2 eta_dot' eta_dot and
    V = 1/2 eta' Omega^2 eta (Eq. 17's plant energy, split).
    """
    n = form.n_modes
    eta, eta_dot = z[:n], z[n:]
    return 0.5 * float(eta_dot @ eta_dot), 0.5 * float((form.ss.omega**2 * eta) @ eta)


@dataclass(frozen=True)
class EnergyAccount:
    """Energy [J] at a switch: before, after the carry-over onto the new form, and in its kept modes.

    ``before`` is the old form's energy of its state (kept modes, Eq. 17); ``projected`` the new
    form's energy of the carried fields over all its modes; ``after`` that of the state the
    simulation goes on with (kept modes).  ``removed_by_change = before - projected``: what the
    change takes out (a support that stops a point, a payload picked up at rest or released, a
    spring that engages); ``outside_kept_modes = projected - after``: what the modes above the
    simulation band would hold.  ``scaled_by`` is the factor the kept-mode state was scaled by to
    keep ``after <= before`` against round-off (1 when the map itself kept it, as it does
    analytically; see :func:`carry_over`).
    """

    t: float
    from_form: str
    to_form: str
    kinetic_before: float
    potential_before: float
    kinetic_projected: float
    potential_projected: float
    kinetic_after: float
    potential_after: float
    scaled_by: float = 1.0

    @property
    def before(self) -> float:
        return self.kinetic_before + self.potential_before

    @property
    def projected(self) -> float:
        return self.kinetic_projected + self.potential_projected

    @property
    def after(self) -> float:
        return self.kinetic_after + self.potential_after

    def to_dict(self) -> dict[str, Any]:
        return {
            "t": self.t,
            "from": self.from_form,
            "to": self.to_form,
            "energy_before_j": self.before,
            "energy_projected_j": self.projected,
            "energy_after_j": self.after,
            "removed_by_change_j": self.before - self.projected,
            "outside_kept_modes_j": self.projected - self.after,
            "kinetic_before_j": self.kinetic_before,
            "kinetic_after_j": self.kinetic_after,
            "potential_before_j": self.potential_before,
            "potential_after_j": self.potential_after,
            "scaled_by": self.scaled_by,
        }


def carry_over(old: PlantForm, z: np.ndarray, new: PlantForm, t: float = 0.0) -> tuple[np.ndarray, EnergyAccount]:
    """The new form's modal state after a switch from ``old``, and the energy account.

    The map from the old fields (u, v) = (Phi eta, Phi eta_dot) [m, m/s and rad, rad/s on all
    DOFs] to the new ones (u+, v+) = (T q_u, T q_v) in the new admissible space range(T) cannot
    raise the energy 1/2 v' M v + 1/2 u' K u [J].

    Parameters
    ----------
    old, new : PlantForm
        The forms before and after the switch, on the same mesh.
    z : ndarray, shape (2 n_old,)
        The old modal state [eta; eta_dot].
    t : float
        Time of the switch [s], for the account.

    Returns
    -------
    z_new : ndarray, shape (2 n_new,)
        The new form's kept-mode state.
    account : EnergyAccount

    Raises
    ------
    ModelError
        When the forms have different meshes.

    Notes
    -----
    Let M_s, K_s be what the two forms' mass and stiffness share (:func:`shared_part`): the old
    matrix less what leaves, M_s = M_o + min(M_n - M_o, 0) (spectral negative part), so that
    M_s <= M_o and M_s <= M_n; the same for K.  What joins (M_n - M_s, a payload picked up;
    K_n - K_s, a spring that engages) joins at rest and unstressed; what leaves (M_o - M_s, a
    released payload; K_o - K_s, a spring let go) takes its momentum and energy along.

    Velocity, an inelastic impact: the impulses of a new support act on the DOFs it holds, so
    the momentum of the shared mass is kept in every admissible direction,

        T' M_n T q_v = T' M_s v,                                                    (C1)

    the mass-inner-product projection of v when the mass does not change.  Kinetic energy
    cannot rise: 1/2 v+' M_n v+ = max_w [w' M_s v - 1/2 w' M_n w] over admissible w (the maximum
    of a concave quadratic, reached at (C1)), and for any w, w' M_s v - 1/2 w' M_n w
    <= w' M_s v - 1/2 w' M_s w <= 1/2 v' M_s v <= 1/2 v' M_o v (M_n >= M_s >= 0, then
    (w - v)' M_s (w - v) >= 0, then M_s <= M_o).

    Displacement, the static dual: the new structure takes the configuration of least total
    potential energy 1/2 w' K_n w - w' f under the elastic load f = K_s u that held the shared
    structure in u,

        T' K_n T q_u = T' K_s u,                                                    (C2)

    the stiffness-inner-product projection of u when the stiffness does not change (the beam is
    deformed quasi-statically to meet a new support; projecting with M instead leaves a kink one
    element long whose strain energy grows with the mesh).  An admissible u is left as it is
    unless stiffness joins.  A spring that engages is unstressed, so a displacement it would
    strain is partly given up (two springs in series: the energy falls by 1/2 k_s delta^2, k_s
    the spring in series with the beam's stiffness at the spring, delta its deflection there).
    Strain energy cannot rise, by the argument above with K for M.  A rigid-body displacement of
    the old form carries no load (K_s u = 0 for K_s <= K_o) and so no strain into the new one:
    a joint that locks locks at the angle it is at.

    Where the new form has rigid-body modes R (all DOFs, mass-normalized; T' K_n T singular),
    a load with a component along them has no static equilibrium; inertia relief balances it
    with the d'Alembert forces M_n R lambda of a rigid-body acceleration lambda, and the
    rigid-body coordinates of u are kept in the mass inner product (the limit of (C2) in
    K_n + s M_n as s -> 0):

        [[T' K_n T, T' M_n R], [R' M_n T, 0]] [q_u; lambda] = [T' K_s u; R' M_n u].   (C3)

    The strain energy 1/2 q_u' T' K_n T q_u is again the maximum of
    q' T' K_s u - 1/2 q' T' K_n T q over the q with R' M_n T q = 0 (on those the d'Alembert load
    does no work), so the bound holds.  Solving with K_n + s M_n for a small s instead leaves the
    rigid part to round-off (condition number about 1/s).

    The kept modes hold at most all the modes' energy (mass-normalized modes, K-orthogonal), so
    after <= projected <= before in exact arithmetic whenever M_s and K_s are positive
    semi-definite: always when what leaves was part of the old matrix (a point mass or spring
    removed, the beam's EI or rhoA lowered) or nothing leaves, which covers every pair of forms
    of the shipped knowledge files.  A change that lowers one part and raises another that does
    not commute with it can leave S indefinite, and round-off in the eigenvectors'
    orthonormality (about 1e-6 over all modes of a form with a rigid-body mode) can give
    after > before by a little; then the kept-mode state is scaled by sqrt(before / after),
    reported as ``scaled_by``, so that no switch creates energy.
    """
    if old.M.shape != new.M.shape:
        raise ModelError(f"forms {old.frame} and {new.frame} have different meshes; the fields cannot carry over")
    n_old = old.n_modes
    u = old.Phi @ z[:n_old]
    v = old.Phi @ z[n_old:]
    u_new, v_new = carried_fields(old, new, u, v)
    Phi_all = new.plant.solution.vectors
    omega_all = new.plant.solution.omega
    # Modal coordinates of admissible fields: eta = Phi' M x (Phi' M Phi = I over all modes).
    eta_all = Phi_all.T @ (new.M @ u_new)
    eta_dot_all = Phi_all.T @ (new.M @ v_new)
    n = new.n_modes
    z_new = np.concatenate([eta_all[:n], eta_dot_all[:n]])
    kb, pb = modal_energy(old, z)
    ka, pa = modal_energy(new, z_new)
    scale = 1.0
    if ka + pa > kb + pb:
        # Only round-off or a shared part that is not semi-definite gets here (see Notes); the
        # factor below 1 by a few eps keeps the rounded energy of the scaled state at or below.
        scale = float(np.sqrt((kb + pb) / (ka + pa)) * (1.0 - 4 * np.finfo(float).eps))
        z_new = scale * z_new
        ka, pa = modal_energy(new, z_new)
    account = EnergyAccount(
        t,
        old.frame,
        new.frame,
        kb,
        pb,
        0.5 * float(eta_dot_all @ eta_dot_all),
        0.5 * float((omega_all**2 * eta_all) @ eta_all),
        ka,
        pa,
        scale,
    )
    return z_new, account


def carried_fields(old: PlantForm, new: PlantForm, u: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The fields the new form takes from the old one's at a switch, Eqs. (C1)-(C3) of :func:`carry_over`.

    Parameters
    ----------
    old, new : PlantForm
        The forms before and after the switch, on the same mesh.
    u, v : ndarray, shape (n_dof,)
        The old displacement [m, rad] and velocity [m/s, rad/s] on all DOFs.

    Returns
    -------
    u_new, v_new : ndarray, shape (n_dof,)
        The new form's admissible displacement and velocity on all DOFs (all its modes; the
        simulation keeps those below its band).
    """
    T = new.T
    M_shared = shared_part(old.M, new.M)
    K_shared = shared_part(old.K, new.K)
    A_m = T.T @ new.M @ T
    v_new = T @ np.linalg.solve(A_m, T.T @ (M_shared @ v))
    rigid = new.plant.solution.rigid_body_modes
    if rigid:
        R = new.plant.solution.vectors[:, :rigid]
        u_new = _inertia_relief(T, new.K, new.M, R, K_shared @ u, R.T @ (new.M @ u))
    else:
        u_new = T @ np.linalg.solve(T.T @ new.K @ T, T.T @ (K_shared @ u))
    return u_new, v_new


def shared_part(old: np.ndarray, new: np.ndarray) -> np.ndarray:
    """What two forms' mass (or stiffness) matrices share: the old matrix less what leaves.

    S = A_o + min(A_n - A_o, 0), the negative part taken on the spectrum of the change, so that
    S <= A_o and S <= A_n in the Loewner order.  A change on the diagonal alone (a point mass or
    a spring at a node's DOF) is taken entrywise, which is the same exactly and keeps S sparse.

    Parameters
    ----------
    old, new : ndarray, shape (n_dof, n_dof)
        Symmetric full-DOF matrices A_o, A_n (mass [kg, kg m^2] or stiffness [N/m, N m/rad]).

    Returns
    -------
    ndarray, shape (n_dof, n_dof)
        S; ``old`` itself when the matrices are equal.
    """
    change = new - old
    if not np.any(change):
        return old
    off = change - np.diag(np.diag(change))
    if not np.any(off):
        return old + np.diag(np.minimum(np.diag(change), 0.0))
    w, V = np.linalg.eigh(0.5 * (change + change.T))
    return old + (V * np.minimum(w, 0.0)) @ V.T


def _inertia_relief(
    T: np.ndarray, K: np.ndarray, M: np.ndarray, R: np.ndarray, load: np.ndarray, rigid_coordinates: np.ndarray
) -> np.ndarray:
    """The admissible field x = T q with T' K T q + T' M R lambda = T' load and R' M x = the
    given rigid-body coordinates: Eq. (C3) of :func:`carry_over`.

    ``R`` holds the rigid-body modes (all DOFs, in range(T), mass-normalized), along which
    T' K T is singular.  The constraint rows are scaled to the stiffness block so that the
    system's condition number is that of T' K T on its elastic part.
    """
    A = T.T @ K @ T
    B = T.T @ M @ R
    scale = float(np.abs(A).max()) / max(float(np.abs(B).max()), 1e-300)
    r = R.shape[1]
    bordered = np.block([[A, scale * B], [scale * B.T, np.zeros((r, r))]])
    rhs = np.concatenate([T.T @ load, scale * rigid_coordinates])
    return T @ np.linalg.solve(bordered, rhs)[: A.shape[0]]


def discrete_loop(form: PlantForm, G: np.ndarray | None, delay: bool, rolloff_pole: float = 0.0) -> np.ndarray:
    """State matrix of the sampled closed loop: the plant, the controller's roll-off filter when
    ``rolloff_pole`` > 0 (:mod:`cmr_kb.control.rolloff`), and the held input under a delay."""
    m = form.Bd.shape[1]
    Gm = np.zeros((m, form.ss.C.shape[0])) if G is None else np.asarray(G)
    if rolloff_pole > 0.0:
        Ad, E, F = filtered_blocks(form.Ad, form.ss.C, rolloff_pole)
        Bd = E @ form.Bd
    else:
        Ad, Bd, F = form.Ad, form.Bd, form.ss.C
    if not delay:
        return Ad - Bd @ Gm @ F
    top = np.hstack([Ad, Bd])
    bottom = np.hstack([-Gm @ F, np.zeros((m, m))])
    return np.vstack([top, bottom])


def loop_poles(form: PlantForm, G: np.ndarray | None, delay: bool, rolloff_pole: float = 0.0) -> np.ndarray:
    """Closed-loop poles s = ln(z) / dt [1/s] of the sampled loop (poles at z = 0 left out)."""
    zs = np.linalg.eigvals(discrete_loop(form, G, delay, rolloff_pole))
    zs = zs[np.abs(zs) > 1e-12]
    return np.log(zs.astype(complex)) / form.dt
