"""Time-domain modal identification (ERA, SSI-cov) against independent eigenvalue computations.

References: the eigenvalues of each system's first-order state matrix by
``scipy.linalg.eig`` (a general non-symmetric solver, not the symmetric
eigensolver the plant's modes come from), and the modal damping ratio the
simulation applies.

Conditioning, which sets the tolerances: on the ClMass plant at zeta = 0.005 a
5 s record holds ten periods of the 2.09 Hz first mode, over which it decays
only to exp(-zeta w_1 5 s) = 0.72 of its amplitude.  With acceleration sensors
that mode carries 0.1-1% of each channel's RMS (acceleration weights mode r by
w_r^2), below 5% sensor noise: no method sees it there, so the tests use
velocity sensors, where it carries 1-21%.  Measured over seeds 0-4 with ERA,
the worst errors at 5% noise were 0.13% in frequency and 8.6% in damping (mode
1; modes 2-4 within 0.02% and 3.2%), at 10% noise 0.27% and 15.7%: the tests'
1% and 25% are several times the spread at 5%.
"""

import numpy as np
import pytest
import scipy.linalg

from cmr_kb.errors import CmrKbError, ModelError
from cmr_kb.identify import mac
from cmr_kb.measure import add_noise, make_plant, modal_analysis, simulate_plant, simulate_test
from cmr_kb.measure.simulate import TimeData
from cmr_kb.measure.subspace import MAX_ORDER, era, extract_modes_time
from cmr_kb.threads import with_single_blas_thread

ZETA = 0.005


def _state_matrix_poles(M, K, C):
    """Eigenvalues with positive imaginary part of [[0, I], [-M^-1 K, -M^-1 C]], ascending."""
    n = M.shape[0]
    Minv = np.linalg.inv(M)
    A = np.block([[np.zeros((n, n)), np.eye(n)], [-Minv @ K, -Minv @ C]])
    lam = scipy.linalg.eig(A, right=False)
    lam = lam[lam.imag > 0]
    return lam[np.argsort(np.abs(lam))]


def test_era_recovers_an_analytic_two_dof_system():
    # Two masses on two springs, Rayleigh damping: x'' = -M^-1 (K x + C x') + M^-1 f.
    M = np.diag([2.0, 1.0])
    K = np.array([[3000.0, -1000.0], [-1000.0, 1000.0]])
    C = 0.2 * M + 1e-4 * K
    lam_ref = _state_matrix_poles(M, K, C)
    # Analytic: det(K - w^2 M) = 0 gives 2 w^4 - 5000 w^2 + 2e6 = 0; Rayleigh damping
    # C = a M + b K gives zeta_r = a / (2 w_r) + b w_r / 2 and lambda = -zeta w + j w sqrt(1 - zeta^2).
    w = np.sqrt(np.sort(np.roots([2.0, -5000.0, 2e6])))
    zeta = 0.2 / (2 * w) + 1e-4 * w / 2
    lam_analytic = -zeta * w + 1j * w * np.sqrt(1 - zeta**2)
    assert lam_ref == pytest.approx(lam_analytic, rel=1e-12)
    # The sampled impulse response (force at mass 2, displacement of both masses): exact
    # Markov parameters of the discretized system, Y_k = C_out e^(A_c k dt) B_c.
    fs = 200.0
    Ac = np.block([[np.zeros((2, 2)), np.eye(2)], [-np.linalg.inv(M) @ K, -np.linalg.inv(M) @ C]])
    Bc = np.concatenate([np.zeros(2), np.linalg.inv(M) @ np.array([0.0, 1.0])])[:, None]
    Cout = np.hstack([np.eye(2), np.zeros((2, 2))])
    Ad = scipy.linalg.expm(Ac / fs)
    markov = np.array([Cout @ np.linalg.matrix_power(Ad, k) @ Bc for k in range(1, 61)])
    A, B, Cr = era(markov, order=4, block_rows=25)
    lam = np.log(np.linalg.eigvals(A).astype(complex)) * fs
    lam = lam[lam.imag > 0]
    lam = lam[np.argsort(np.abs(lam))]
    assert lam == pytest.approx(lam_ref, rel=1e-8)
    # The realization reproduces the response it was built from.
    rebuilt = np.array([Cr @ np.linalg.matrix_power(A, k - 1) @ B for k in range(1, 61)])
    assert rebuilt == pytest.approx(markov, abs=1e-10 * np.abs(markov).max())
    # Its shapes are the undamped modes (Rayleigh damping keeps them real).
    _, vectors = scipy.linalg.eigh(K, M)
    mu, psi = np.linalg.eig(A)
    for r in range(2):
        k = int(np.argmin(np.abs(np.log(mu.astype(complex)) * fs - lam[r])))
        assert mac(np.real((Cr @ psi[:, k]) * np.exp(-1j * np.angle((Cr @ psi[:, k])[0]))), vectors[:, r]) > 1 - 1e-10


@pytest.fixture(scope="module")
def clmass_velocity(beams_kb):
    plant = make_plant(beams_kb, "ClMass", damping_ratio=ZETA, sensor="velocity")
    asm = plant.solution.assembly
    Kf, Mf = asm.K_free, asm.M_free
    # Undamped state matrix: its eigenvalues +- j w are the plant's natural frequencies.
    lam = _state_matrix_poles(Mf, Kf, np.zeros_like(Kf))
    return plant, np.abs(lam[:4]) / (2 * np.pi)


@pytest.mark.parametrize("noise", [0.0, 0.05])
@pytest.mark.parametrize("seed", [0, 3])
def test_era_first_four_modes_from_5_s_at_zeta_0_005(beams_kb, clmass_velocity, noise, seed):
    plant, f_ref = clmass_velocity
    data = simulate_test(beams_kb, plant, duration=5.0, noise=noise, seed=seed)
    _, extraction = modal_analysis(data, method="era")
    f = np.array([m.frequency_hz for m in extraction.modes])
    z = np.array([m.damping for m in extraction.modes])
    assert len(f) == 4
    assert f == pytest.approx(f_ref, rel=0.01)
    assert z == pytest.approx(np.full(4, ZETA), rel=0.25)
    # Shapes at unit modal mass from the driving point (a sensor at the force, x = 0.4).
    true = plant.solution.displacement_at(list(plant.sensors_x))[:, :4].T
    for m, phi in zip(extraction.modes, true):
        assert mac(m.shape, phi) > 0.99
        assert np.linalg.norm(m.shape) == pytest.approx(np.linalg.norm(phi), rel=0.05)
    assert extraction.mass_scaled and extraction.stabilization is not None


def test_era_on_a_hammer_blow(beams_kb, clmass_velocity):
    # One blow (a 3-sample half-sine), 10 s of decay, 5% sensor noise.  The response after
    # the blow is a free decay, which an initial state would give as well: the record is
    # taken to start at rest, or the residues are not determined.
    plant, f_ref = clmass_velocity
    data = simulate_test(beams_kb, plant, kind="impulse", duration=10.0, noise=0.05, seed=0)
    _, extraction = modal_analysis(data, method="era")
    assert [m.frequency_hz for m in extraction.modes] == pytest.approx(f_ref, rel=0.01)
    assert [m.damping for m in extraction.modes] == pytest.approx(np.full(4, ZETA), rel=0.25)
    true = plant.solution.displacement_at(list(plant.sensors_x))[:, :4].T
    for m, phi in zip(extraction.modes, true):
        assert mac(m.shape, phi) > 0.99
    # The unit-modal-mass scale of this record is not asserted: simulate_test puts the blow
    # on the record's first samples, and the simulation, band-limited and at rest at t = 0,
    # leaves out the part of the interpolated force before t = 0, so the structure does not
    # see the force the samples say (scale 5% low for modes 1-2, 35-50% high for mode 4
    # even without noise).  With a pre-trigger of 40 samples it is right:
    force = np.zeros_like(data.force)
    force[40:43] = data.force[:3]
    clean = simulate_plant(plant, force, data.fs)
    rng = np.random.default_rng(1)
    noisy = TimeData(
        clean.fs,
        clean.force,
        add_noise(clean.responses, 0.05, rng),
        clean.sensors_x,
        clean.sensor_kind,
        clean.excitation_x,
    )
    _, extraction = modal_analysis(noisy, method="era")
    assert len(extraction.modes) == 4
    for m, phi in zip(extraction.modes, true):
        assert mac(m.shape, phi) > 0.99
        assert np.linalg.norm(m.shape) == pytest.approx(np.linalg.norm(phi), rel=0.05)


def test_ssi_on_the_responses_alone_of_a_long_stationary_record(beams_kb, clmass_velocity):
    # Outputs only (no force channel): no refinement and no scaling.  From responses alone
    # the damping is known only as well as the covariances are, and their error falls with
    # the record length over the correlation time 1 / (zeta w) (15 s for the first mode):
    # on 5 s windows SSI-cov missed mode 1 and was off by 70-170% in damping even without
    # sensor noise.  So 240 s, after 60 s for the start from rest to die out (measured over
    # seeds 0-2 at 5% noise: frequencies within 0.2%, damping within 45% for modes 1-2 and
    # 5% for modes 3-4).
    plant, f_ref = clmass_velocity
    data = simulate_test(beams_kb, plant, duration=300.0, noise=0.05, seed=0)
    start = int(60 * data.fs)
    blind = TimeData(
        data.fs,
        np.zeros(len(data.force) - start),
        data.responses[:, start:],
        data.sensors_x,
        data.sensor_kind,
        data.excitation_x,
    )
    extraction = with_single_blas_thread(extract_modes_time)(blind, "ssi")
    f = np.array([m.frequency_hz for m in extraction.modes])
    z = np.array([m.damping for m in extraction.modes])
    assert len(f) == 4  # one per mode: the clusters of one shape are merged
    nearest = [int(np.argmin(np.abs(f - ref))) for ref in f_ref]
    assert f[nearest] == pytest.approx(f_ref, rel=0.01)
    assert z[nearest[:2]] == pytest.approx(np.full(2, ZETA), rel=0.6)
    assert z[nearest[2:]] == pytest.approx(np.full(2, ZETA), rel=0.25)
    assert not extraction.mass_scaled and extraction.driving_point_x is None
    packet = extraction.packet()
    assert packet.scaling == "unit_length" and packet.coherence is None
    assert all(np.linalg.norm(s) == pytest.approx(1.0) for s in packet.shapes)


def test_era_refuses_frfs_a_silent_force_and_unbounded_sizes(beams_kb, clmass_velocity):
    plant, _ = clmass_velocity
    data = simulate_test(beams_kb, plant, duration=2.0, seed=0)
    frf, _ = modal_analysis(data)
    with pytest.raises(ModelError, match="time data"):
        modal_analysis(frf, method="era")
    blind = TimeData(
        data.fs, np.zeros_like(data.force), data.responses, data.sensors_x, data.sensor_kind, data.excitation_x
    )
    with pytest.raises(ModelError, match="measured force"):
        extract_modes_time(blind, "era")
    with pytest.raises(ModelError, match="max_order"):
        extract_modes_time(data, "ssi", max_order=MAX_ORDER + 2)
    with pytest.raises(ModelError, match="block_rows"):
        extract_modes_time(data, "ssi", block_rows=10**6)
    with pytest.raises(CmrKbError, match="unknown"):
        extract_modes_time(data, "n4sid")
