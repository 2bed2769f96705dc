"""State carry-over at a switch: the energy account against a direct finite-element computation."""

import numpy as np
import pytest
import scipy.linalg

from cmr_kb.loop.simulation import build_plant_form, carried_fields, carry_over, modal_energy

SETTINGS = dict(sensing="disp-vel", pairs=1, damping_ratio=0.005, dt=1 / 500, modes_below_hz=225.0)


@pytest.fixture(scope="module")
def forms(beams_kb):
    return {
        name: build_plant_form(beams_kb, name, {"EI": 8.505}, **SETTINGS)
        for name in ("ClFree", "ClMass", "ClSupp", "Supported", "PinFree", "ClSprg")
    }


def _state(form, seed=0):
    rng = np.random.default_rng(seed)
    n = form.n_modes
    # A field dominated by the low modes, like a knocked beam's.
    scale = 1 / (1 + np.arange(n)) ** 2
    return np.concatenate([1e-3 * scale * rng.standard_normal(n), 1e-2 * scale * rng.standard_normal(n)])


def _fields(form, z):
    n = form.n_modes
    return form.Phi @ z[:n], form.Phi @ z[n:]


def _modal_sum_rtol(form, u):
    """The relative round-off of an energy summed over all modes of ``form`` for the field ``u``.

    The shifted inverse eigenproblem gives lambda_i = omega_i^2 to eps (omega_i / omega_1)^2
    relative, up to 1e9 eps for the highest modes of an 80-element beam; weighted by the
    field's strain energy per mode that is eps times the energy-weighted mean of
    (omega_i / omega_1)^2 (4e-10 for ClSupp -> Supported), and a factor 10 covers the
    eigenvectors' part in the modal coordinates.
    """
    solution = form.plant.solution
    omega = solution.omega[solution.rigid_body_modes :]
    eta = solution.vectors[:, solution.rigid_body_modes :].T @ (form.M @ u)
    energy = omega**2 * eta**2
    return 10 * np.finfo(float).eps * float(energy @ (omega / omega[0]) ** 2 / energy.sum())


def _constrained_dofs(form):
    """DOFs the form holds at zero (the columns of T select the free ones)."""
    return np.nonzero(~np.any(np.abs(form.T) > 0, axis=1))[0]


def test_a_new_support_stops_the_tip_and_the_energy_is_accounted(forms):
    old, new = forms["ClMass"], forms["ClSupp"]
    z = _state(old)
    u, v = _fields(old, z)
    z_new, account = carry_over(old, z, new, t=3.0)
    # Before: from the old plant's full matrices, not its modal sums.
    assert account.kinetic_before == pytest.approx(0.5 * v @ old.M @ v, rel=1e-9)
    assert account.potential_before == pytest.approx(0.5 * u @ old.K @ u, rel=1e-9)
    # After (all modes): constrained minimization with Lagrange multipliers on the tip DOF,
    # velocity in the new M norm, displacement in the new K norm (a KKT solve, no eigenvectors).
    fixed = _constrained_dofs(new)
    assert 2 * 80 in fixed  # the pinned tip's w
    n_dof = new.M.shape[0]
    Cm = np.eye(n_dof)[fixed]

    def kkt(W, x):
        A = np.block([[W, Cm.T], [Cm, np.zeros((len(fixed), len(fixed)))]])
        return scipy.linalg.solve(A, np.concatenate([W @ x, np.zeros(len(fixed))]))[:n_dof]

    v_p = kkt(new.M, v)
    u_p = kkt(new.K + 1e-9 * new.M, u)
    assert account.kinetic_projected == pytest.approx(0.5 * v_p @ new.M @ v_p, rel=1e-7)
    assert account.potential_projected == pytest.approx(0.5 * u_p @ new.K @ u_p, rel=1e-6)
    # The support takes energy out; the kept modes hold the rest but a little.
    assert account.projected < account.before
    assert 0 < account.projected - account.after < 0.2 * account.projected
    assert modal_energy(new, z_new) == pytest.approx((account.kinetic_after, account.potential_after))
    # The carried fields are the projected ones, up to the modes the simulation drops.
    u_new, v_new = _fields(new, z_new)
    assert abs(u_new[2 * 80]) < 1e-12 and abs(v_new[2 * 80]) < 1e-12
    # (in the energy norm: the M-projection leaves a slope kink one element long at the support)
    d = v_new - v_p
    assert d @ new.M @ d < 0.2 * (v_p @ new.M @ v_p)


def test_a_released_constraint_keeps_the_fields_and_the_energy(forms):
    # Unlocking the joint (clamped -> pinned root, same EI and mass): the old fields are
    # admissible, so nothing changes but the modal basis.
    old, new = forms["ClSupp"], forms["Supported"]
    z = _state(old, seed=1)
    u, v = _fields(old, z)
    z_new, account = carry_over(old, z, new)
    # The energy after projection is summed over all the new form's modes.
    assert account.projected == pytest.approx(account.before, rel=_modal_sum_rtol(new, u))
    u_new, v_new = _fields(new, z_new)
    # The fields themselves carry over, up to the new modes above the simulated band: what
    # those miss is M-orthogonal to what the kept modes hold (Pythagoras in the energy norm).
    d = v_new - v
    missed = 0.5 * d @ new.M @ d
    assert missed == pytest.approx(account.kinetic_projected - account.kinetic_after, rel=1e-6)
    assert missed < 0.05 * account.kinetic_before


def _orthonormality_defect(form):
    """max |Phi' M Phi - I| over all the form's modes: how far a sum over the solver's modes can
    be from the quantity it expands (measured 1e-7 for ClFree, from its highest modes)."""
    vectors = form.plant.solution.vectors
    return float(np.abs(vectors.T @ form.M @ vectors - np.eye(vectors.shape[1])).max())


def _quadratic_roundoff(A, x):
    """A bound on the round-off of x' A x in floating point, 2 n eps |x|' |A| |x| (n the DOFs;
    a matrix-vector product and a dot product, each within n eps of the exact sum of |terms|)."""
    return 2 * len(x) * np.finfo(float).eps * float(np.abs(x) @ np.abs(A) @ np.abs(x))


def _solve_roundoff(form):
    """Relative round-off of a field solved with the form's mass on its free DOFs: 10 eps
    cond(T' M T) (1e-8 at 80 elements: the slopes' mass scales with h^2)."""
    T = form.T
    return 10 * np.finfo(float).eps * float(np.linalg.cond(T.T @ form.M @ T))


def _tip_sums(form, power):
    """Sum over all the form's modes of phi_i(tip)^2 / omega_i^power: the tip's inverse effective
    mass [1/kg] (power 0) or its static compliance [m/N] (power 2) on the form's admissible space."""
    solution = form.plant.solution
    phi_tip = solution.vectors[2 * 80]
    return float(np.sum(phi_tip**2 / solution.omega**power))


def test_a_payload_picked_up_keeps_the_momentum(forms):
    """ClFree -> ClMass: the payload joins at rest, an inelastic impact of the payload (m) with the
    beam's effective mass at the tip (m_eff = 1 / sum phi_i(tip)^2 over the cantilever's modes):
    the tip's velocity falls to v_tip / (1 + m / m_eff) and the kinetic energy by
    1/2 m m_eff / (m + m_eff) v_tip^2 (the two-body impact formula, not the code's solve)."""
    old, new = forms["ClFree"], forms["ClMass"]
    z = _state(old, seed=2)
    u, v = _fields(old, z)
    _, account = carry_over(old, z, new)
    _, v_all = carried_fields(old, new, u, v)
    tip, m = 2 * 80, 0.04
    m_eff = 1 / _tip_sums(old, 0)
    # m_eff is a sum over the solver's modes, true to their orthonormality defect.
    assert v_all[tip] == pytest.approx(v[tip] / (1 + m / m_eff), rel=_orthonormality_defect(old))
    loss = 0.5 * m * m_eff / (m + m_eff) * v[tip] ** 2
    # Both energies from the full matrices: the loss (1/3700 of the energy) to the reference's
    # defect and the round-off of the two quadratic forms.
    drop = 0.5 * v @ old.M @ v - 0.5 * v_all @ new.M @ v_all
    assert drop == pytest.approx(loss, rel=_orthonormality_defect(old), abs=_quadratic_roundoff(new.M, v))
    assert account.kinetic_projected < account.kinetic_before
    # The stiffness does not change, so the displacement does not either.
    assert account.potential_projected == pytest.approx(account.potential_before, rel=_modal_sum_rtol(new, u))


def test_a_spring_that_engages_is_unstressed(forms):
    """ClFree -> ClSprg: the tip spring (k = 400 N/m) engages at rest length, so the new form takes
    the configuration of least energy under the load that held the cantilever: the spring in
    series with the beam's static compliance at the tip (c = sum phi_i(tip)^2 / omega_i^2) takes
    the tip deflection to delta / (1 + k c) and the strain energy down by 1/2 k / (1 + k c) delta^2."""
    old, new = forms["ClFree"], forms["ClSprg"]
    z = _state(old, seed=5)
    u, v = _fields(old, z)
    _, account = carry_over(old, z, new)
    u_all, v_all = carried_fields(old, new, u, v)
    tip, k = 2 * 80, 400.0
    c = _tip_sums(old, 2)
    # c is a sum over the solver's modes, true to their orthonormality defect (measured 9e-9 off
    # the direct solve for the compliance, within the defect 1e-7).
    assert u_all[tip] == pytest.approx(u[tip] / (1 + k * c), rel=_orthonormality_defect(old))
    loss = 0.5 * k / (1 + k * c) * u[tip] ** 2
    drop = 0.5 * u @ old.K @ u - 0.5 * u_all @ new.K @ u_all
    assert drop == pytest.approx(loss, rel=_orthonormality_defect(old), abs=_quadratic_roundoff(new.K, u))
    assert account.potential_projected < account.potential_before
    # The mass does not change: the velocity field carries over as it is, to the solve's round-off.
    np.testing.assert_allclose(v_all, v, rtol=0, atol=_solve_roundoff(new) * np.abs(v).max())


def test_a_joint_that_locks_stops_the_rigid_body_motion_and_keeps_no_rigid_displacement(beams_kb, forms):
    """SMass -> ClSprg with the link turning about its pin: the joint locks at the angle it is at
    (a rigid rotation holds no load, so nothing strains the clamped beam or the tip spring), and
    the clamp absorbs the momentum of what it stops: the velocity is the new mass's projection onto
    the clamped space, computed here by a constrained minimization with Lagrange multipliers on the
    root's DOFs.  The rotation is built from the node positions, not taken from the solver."""
    old = build_plant_form(beams_kb, "SMass", {"EI": 8.505}, **SETTINGS)
    new = build_plant_form(beams_kb, "ClSprg", {"EI": 8.505}, **SETTINGS)
    nodes = old.M.shape[0] // 2
    rotation = np.zeros(old.M.shape[0])
    rotation[0::2] = np.linspace(0.0, old.plant.spec.length, nodes)
    rotation[1::2] = 1.0
    u = 0.05 * rotation  # 0.05 rad about the pin
    v = 0.5 * rotation  # 0.5 rad/s
    u_all, v_all = carried_fields(old, new, u, v)
    # K u is round-off for a rigid rotation (measured 1e-9 N at most), so what the locked beam
    # keeps is of that order (measured 8e-12 m), where keeping the rotation would store 0.5 J in
    # the tip spring.
    assert np.abs(u_all).max() < 1e-9 * np.abs(u).max()
    fixed = _constrained_dofs(new)
    assert list(fixed) == [0, 1]
    n_dof = new.M.shape[0]
    Cm = np.eye(n_dof)[fixed]
    A = np.block([[new.M, Cm.T], [Cm, np.zeros((2, 2))]])
    v_p = scipy.linalg.solve(A, np.concatenate([new.M @ v, np.zeros(2)]))[:n_dof]
    np.testing.assert_allclose(v_all, v_p, rtol=0, atol=_solve_roundoff(new) * np.abs(v_p).max())
    before = 0.5 * v @ old.M @ v
    after = 0.5 * v_p @ new.M @ v_p
    assert after < before  # the released payload and the stopped root take energy out


def test_a_form_with_a_rigid_body_mode_takes_the_rigid_part_of_the_fields_from_the_mass(forms):
    """Unlocking the root and freeing the tip (ClSupp -> PinFree): the stiffness does not fix the
    rotation about the pin, so the displacement's rigid-body coordinate is that of the mass
    projection, as the velocity's is.  Reference: the rotation about the pin built from the node
    positions (w = x, slope 1 at every node), mass-normalized, not the solver's mode."""
    old, new = forms["ClSupp"], forms["PinFree"]
    assert new.plant.solution.rigid_body_modes == 1
    z = _state(old, seed=4)
    u, v = _fields(old, z)
    z_new, account = carry_over(old, z, new)
    nodes = new.M.shape[0] // 2
    rotation = np.zeros(new.M.shape[0])
    rotation[0::2] = np.linspace(0.0, new.plant.spec.length, nodes)
    rotation[1::2] = 1.0
    rotation /= np.sqrt(rotation @ new.M @ rotation)
    sign = np.sign(rotation @ new.M @ new.plant.solution.vectors[:, 0])
    # The solver's rigid-body mode is the rotation to round-off, so the coordinates agree to
    # about 1e-11 (measured); the old fields are admissible in the new form.
    assert z_new[0] == pytest.approx(sign * rotation @ new.M @ u, rel=1e-9)
    assert z_new[new.n_modes] == pytest.approx(sign * rotation @ new.M @ v, rel=1e-9)
    # Nothing is removed from an admissible field; the modal sum over the solver's modes (mass
    # orthonormal to about 1e-6 in this form) holds its energy to 1e-8 (measured 6e-9).
    assert account.projected == pytest.approx(account.before, rel=1e-7)
