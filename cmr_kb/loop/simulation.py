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
carry over onto the new plant's admissible space (T: its free DOFs), which honours a
support the new form adds:

- the velocity in the new mass matrix's inner product, P_M = T (T' M T)^-1 T' M (over
  all modes of the new plant this is Phi Phi' M): the support absorbs the momentum
  of the point it stops, kinetic energy can only fall (or rise when a payload is added
  moving with the tip, since the velocity field carries over);
- the displacement in the new stiffness matrix's inner product, P_K = T (T' K T)^-1 T' K:
  the beam is deformed quasi-statically to meet the support.  Projecting it with M
  instead leaves a kink one element long at the support, whose strain energy grows
  with the mesh (24x the beam's energy at ClMass -> ClSupp in the default scenario).

Where the new form has rigid-body modes (T' K T singular), the stiffness does not fix
the displacement's rigid-body part: it is taken from the mass inner product (the limit
of the projection in K + s M as s -> 0), by the bordered system

    [[T' K T, T' M R], [R' M T, 0]] [q; lambda] = [T' K u; R' M u],   u_new = T q,

with R the new form's rigid-body modes.  Solving with K + s M for a small s instead
leaves that part to round-off (the system's condition number is about 1/s): after a
release into a pinned-free form it differed by more than its own size between one and
two BLAS threads.  An admissible field is left unchanged by either projection.  The
energy before, after the projection (all modes) and in the modes the simulation keeps
is reported.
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

__all__ = ["PlantForm", "EnergyAccount", "build_plant_form", "carry_over", "discrete_loop", "loop_poles",
           "response_point", "modal_energy"]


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
        return self.plant.solution.vectors[:, :self.n_modes]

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


def build_plant_form(kb: KnowledgeBase, frame: str, overrides: dict[str, Any], *, sensing: str, pairs: int | None,
                     damping_ratio: float, dt: float, modes_below_hz: float, elements: int | None = None,
                     disturbance_x: Sequence[float] = (), response_x: float | None = None) -> PlantForm:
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
    aug[:2 * keep, :2 * keep] = ss.A
    aug[:2 * keep, 2 * keep:2 * keep + m] = ss.B
    aug[:2 * keep, 2 * keep + m:] = W
    E = scipy.linalg.expm(aug * dt)
    asm = assemble(plant.spec)
    x_r = response_point(plant.spec.length, plant.spec.right, plant.spec.actuators_x, response_x)
    return PlantForm(frame, dict(overrides), plant, ss, W, E[:2 * keep, :2 * keep], E[:2 * keep, 2 * keep:2 * keep + m],
                     E[:2 * keep, 2 * keep + m:], dt, asm.M, asm.K, asm.T, x_r, ss.velocity_row(x_r))


def modal_energy(form: PlantForm, z: np.ndarray) -> tuple[float, float]:
    """Kinetic and potential energy [J] of modal state z (mass-normalized modes)."""
    n = form.n_modes
    eta, eta_dot = z[:n], z[n:]
    return 0.5 * float(eta_dot @ eta_dot), 0.5 * float((form.ss.omega**2 * eta) @ eta)


@dataclass(frozen=True)
class EnergyAccount:
    """Energy [J] at a switch: before, after projection onto the new form, and in its kept modes.

    ``removed_by_change = before - projected``: what the new constraint or mass change
    takes out (a support that stops the tip, a payload released); ``outside_kept_modes``:
    projected energy in modes above the simulation band.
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
        return {"t": self.t, "from": self.from_form, "to": self.to_form, "energy_before_J": self.before,
                "energy_projected_J": self.projected, "energy_after_J": self.after,
                "removed_by_change_J": self.before - self.projected,
                "outside_kept_modes_J": self.projected - self.after,
                "kinetic_before_J": self.kinetic_before, "kinetic_after_J": self.kinetic_after,
                "potential_before_J": self.potential_before, "potential_after_J": self.potential_after}


def carry_over(old: PlantForm, z: np.ndarray, new: PlantForm, t: float = 0.0) -> tuple[np.ndarray, EnergyAccount]:
    """The new form's modal state holding the old displacement and velocity fields, and the energy account."""
    if old.M.shape != new.M.shape:
        raise ModelError(f"forms {old.frame} and {new.frame} have different meshes; the fields cannot carry over")
    n_old = old.n_modes
    u = old.Phi @ z[:n_old]
    v = old.Phi @ z[n_old:]
    Phi_all = new.plant.solution.vectors
    omega_all = new.plant.solution.omega
    rigid = new.plant.solution.rigid_body_modes
    # With no constraint at all (a free-free form) every field is admissible: nothing to project.
    if new.T.shape[0] == new.T.shape[1]:
        u_new = u
    elif rigid:
        u_new = _project_with_rigid_body(new.T, new.K, new.M, Phi_all[:, :rigid], u)
    else:
        u_new = _project(new.T, new.K, u)
    # Modal coordinates of admissible fields: eta = Phi' M x (Phi' M Phi = I over all modes).
    eta_all = Phi_all.T @ (new.M @ u_new)
    eta_dot_all = Phi_all.T @ (new.M @ v)
    n = new.n_modes
    z_new = np.concatenate([eta_all[:n], eta_dot_all[:n]])
    kb, pb = modal_energy(old, z)
    ka, pa = modal_energy(new, z_new)
    account = EnergyAccount(t, old.frame, new.frame, kb, pb, 0.5 * float(eta_dot_all @ eta_dot_all),
                            0.5 * float((omega_all**2 * eta_all) @ eta_all), ka, pa)
    return z_new, account


def _project(T: np.ndarray, W: np.ndarray, x: np.ndarray) -> np.ndarray:
    """The W-orthogonal projection of x onto range(T)."""
    return T @ np.linalg.solve(T.T @ W @ T, T.T @ (W @ x))


def _project_with_rigid_body(T: np.ndarray, K: np.ndarray, M: np.ndarray, R: np.ndarray,
                             x: np.ndarray) -> np.ndarray:
    """The K-orthogonal projection of x onto range(T), its rigid-body part that of the M-orthogonal one.

    ``R`` holds the rigid-body modes (all DOFs, in range(T), mass-normalized), along which
    T' K T is singular; the bordered system fixes their coordinates R' M x_new to R' M x.
    The constraint rows are scaled to the stiffness block so that the system's condition
    number is that of T' K T on its elastic part.
    """
    A = T.T @ K @ T
    B = T.T @ M @ R
    scale = float(np.abs(A).max()) / max(float(np.abs(B).max()), 1e-300)
    r = R.shape[1]
    bordered = np.block([[A, scale * B], [scale * B.T, np.zeros((r, r))]])
    rhs = np.concatenate([T.T @ (K @ x), scale * (R.T @ (M @ x))])
    return T @ np.linalg.solve(bordered, rhs)[:A.shape[0]]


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
