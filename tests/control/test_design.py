"""Designs on the shipped knowledge base, judged on the actual plant."""

import numpy as np
import pytest
import scipy.linalg

from cmr_kb.control import (
    design_controller,
    energy_weight,
    format_loop_table,
    impulse_response,
    loop_table,
    output_feedback,
    settling_time,
)
from cmr_kb.errors import DesignError, NotStabilizableError


@pytest.fixture(scope="module")
def clmass_design(beams_kb):
    return design_controller(beams_kb, "ClMass", sensing="moment-rate", q="inverse-eig", damping_ratio=0.005, r=1.0)


def test_loaded_cantilever_mimo_moment_rate(clmass_design):
    """Done-when: the shipped cantilever with tip mass, MIMO moment-rate feedback,
    zeta = 0.005: a converged gain, a closed loop stable on the actual plant, and a
    table in the paper's layout."""
    r = clmass_design
    assert r.G.shape == (2, 2)
    assert r.feedback.converged and r.feedback.residual < 1e-9
    assert r.plant_loop.stable and r.design_loop.stable
    assert r.plant.n_states > 300  # the plant keeps all of its modes
    # Every controlled mode is better damped than the uncontrolled structure.
    for row in loop_table(r)[:4]:
        assert row.open_loop.damping == pytest.approx(0.005, rel=1e-9)
        assert row.design.damping > row.open_loop.damping
        assert row.plant.damping > row.open_loop.damping
        assert row.plant.im == pytest.approx(row.design.im, rel=1e-3)  # the fine plant agrees near the design band
    text = format_loop_table(r)
    assert text.splitlines()[0].split()[0] == "order" and len(text.splitlines()) == 5
    assert r.settling_time_s is not None and r.settling_time_s > 0


def test_design_json_has_the_documented_keys(clmass_design):
    data = clmass_design.to_dict()
    assert set(data) >= {"G", "J", "iterations", "design_model", "actual_plant", "settling_time_s"}
    assert set(data["design_model"]) >= {"eigenvalues", "damping", "stable"}
    assert set(data["actual_plant"]) >= {"eigenvalues", "damping", "stable"}
    assert len(data["design_model"]["eigenvalues"]) == 4 and data["actual_plant"]["stable"] is True


def test_response_starts_from_the_impulse_and_decays(clmass_design):
    r = clmass_design.response
    v = r.outputs[0]
    assert v[0] > 0  # a positive impulse gives a positive initial velocity
    n = len(v)
    assert np.abs(v[-n // 10 :]).max() < 0.05 * np.abs(v).max()


def test_pinned_root_with_moment_pairs_is_refused(beams_kb):
    with pytest.raises(NotStabilizableError, match="mode at s = 0\\+0j is not reachable"):
        design_controller(beams_kb, "PinFree", sensing="moment-rate", simulate=False)


def test_pinned_root_with_displacement_feedback_is_stabilized(beams_kb):
    r = design_controller(beams_kb, "PinFree", sensing="disp-vel", simulate=False)
    assert r.feedback.start == "search" and r.feedback.converged
    assert r.plant_loop.stable


def test_bad_weights_are_refused(beams_kb):
    with pytest.raises(DesignError, match="r must be a positive number"):
        design_controller(beams_kb, "ClFree", r=-1.0)
    with pytest.raises(DesignError, match="damping_ratio must be in"):
        design_controller(beams_kb, "ClFree", damping_ratio=1.5)


def test_impulse_response_matches_the_matrix_exponential():
    rng = np.random.default_rng(2)
    A = rng.standard_normal((5, 5)) - 3 * np.eye(5)
    z0 = rng.standard_normal(5)
    rows = rng.standard_normal((2, 5))
    t = np.linspace(0, 2, 21)
    out = impulse_response(A, z0, rows, t).outputs
    for k in (0, 7, 20):
        np.testing.assert_allclose(out[:, k], rows @ scipy.linalg.expm(A * t[k]) @ z0, rtol=1e-9, atol=1e-12)


def test_settling_time_of_a_known_envelope():
    t = np.linspace(0, 20, 200001)
    s = np.exp(-0.5 * t)  # reaches 5% at ln(20) / 0.5
    assert settling_time(t, s, 0.05) == pytest.approx(np.log(20) / 0.5, abs=1e-3)
    assert settling_time(t, np.sin(t), 0.05) is None


def test_python_control_export_agrees(clmass_design):
    import control

    sys_cl = clmass_design.closed_loop_control("design")
    poles = np.sort_complex(control.poles(sys_cl))
    A = clmass_design.design.A - clmass_design.design.B @ clmass_design.G @ clmass_design.design.C
    np.testing.assert_allclose(poles, np.sort_complex(np.linalg.eigvals(A)), rtol=1e-10)
    open_loop = clmass_design.design.to_control()
    # Output feedback f = -G y closes the loop exactly as python-control's feedback does.
    closed = control.feedback(open_loop, control.ss([], [], [], clmass_design.G))
    np.testing.assert_allclose(np.sort_complex(control.poles(closed)), poles, rtol=1e-8)


# --- issue 13, section 3 --------------------------------------------------------------------------


def _first_mode_damping(A):
    """Damping ratio of the eigenvalue of least |s| with Im > 0 (numpy directly, not loop_modes)."""
    lam = np.linalg.eigvals(A)
    lam = lam[lam.imag > 0]
    s = lam[np.argmin(np.abs(lam))]
    return -s.real / abs(s)


@pytest.fixture(scope="module")
def clmass_default(beams_kb):
    return design_controller(beams_kb, "ClMass", damping_ratio=0.005, simulate=False)


def test_default_r_gives_a_controller_worth_having(clmass_default):
    """With R = I the first mode went 0.005 -> 0.0211 (energy Q) or 0.006 (inverse-eig Q); the default r
    is the largest r whose design-model closed loop reaches 0.05 on the first mode: check that r reaches
    it and 1.08 r (beyond the bisection's 10^(1/64)) does not, with gains solved here."""
    rep = clmass_default
    assert rep.settings["r_choice"].startswith("auto") and rep.r_choice.reached
    d = rep.design
    for factor, reaches in ((1.0, True), (1.08, False)):
        fb = output_feedback(d.A, d.B, d.C, energy_weight(d.omega), factor * rep.settings["r"] * np.eye(2))
        assert bool(_first_mode_damping(d.A - d.B @ fb.G @ d.C) >= 0.05) is reaches
    assert _first_mode_damping(rep.plant.A - rep.plant.B @ rep.G @ rep.plant.C) > 0.049
    first = rep.added_damping()[0]
    assert first["open_loop"] == pytest.approx(0.005, rel=1e-6) and first["added"] > 0.044
    assert rep.barely_damped_modes() == []


def test_barely_damped_modes_are_flagged(beams_kb):
    rep = design_controller(beams_kb, "ClMass", damping_ratio=0.005, q="inverse-eig", r=1.0, simulate=False)
    # Modes 2 and 3 gain 0.0002 and 0.00005 over 0.005 (within 10 %); 1 and 4 more.
    assert rep.barely_damped_modes() == [2, 3]
    assert "*" in format_loop_table(rep).splitlines()[2]


def test_uncontrolled_column_is_the_plants_open_loop(beams_kb):
    """Design for ClFree, judge on ClMass: the uncontrolled column shows ClMass (13.110 rad/s, the
    value in issue 13), not the design model's 15.504 rad/s."""
    rep = design_controller(beams_kb, "ClFree", plant_frame="ClMass", r=1.0, simulate=False)
    row = loop_table(rep)[0]
    assert row.open_loop.im == pytest.approx(13.110, rel=2e-4)
    assert row.design_open_loop.im == pytest.approx(15.504, rel=2e-4)
    assert rep.to_dict()["actual_plant_open_loop"]["eigenvalues"][0][1] == pytest.approx(13.110, rel=2e-4)


def test_identified_parameters_move_the_design_model_only(beams_kb):
    """EI = 3.0 identified for ClMass (EI = 7.875 in the frame): the design model's first frequency
    scales by sqrt(3 / 7.875) (13.110 -> 8.09 rad/s); the plant stays at 13.110 unless --plant-set."""
    rep = design_controller(beams_kb, "ClMass", parameters={"EI": 3.0}, r=1.0, simulate=False)
    assert rep.open_loop.poles[0].frequency == pytest.approx(13.110 * np.sqrt(3 / 7.875), rel=2e-4)
    assert rep.uncontrolled.poles[0].frequency == pytest.approx(13.110, rel=2e-4)
    assert rep.settings["design_parameters"] == {"EI": 3.0} and rep.settings["plant_parameters"] == {}
    moved = design_controller(beams_kb, "ClMass", plant_parameters={"EI": 3.0}, r=1.0, simulate=False)
    assert moved.uncontrolled.poles[0].frequency == pytest.approx(13.110 * np.sqrt(3 / 7.875), rel=2e-4)
    with pytest.raises(DesignError, match="plant parameters: unknown slot 'foo'"):
        design_controller(beams_kb, "ClMass", plant_parameters={"foo": 1.0}, simulate=False)


def test_settling_time_past_the_old_300_s_window(beams_kb):
    """zeta = 0.0005 and r = 1e10 (G ~ 1e-10): the tip velocity after the impulse is the free response,
    late on the first mode alone, v ~ phi1(x)^2 exp(-zeta w1 t) cos(w_d t); it stays below 5 % of its
    peak v(0) = sum of phi_i(x)^2 over the excited modes from t = ln(phi1^2 / (0.05 v(0))) / (zeta w1),
    about 430 s, which the old window (clipped at 300 s) could not reach."""
    rep = design_controller(beams_kb, "ClMass", damping_ratio=0.0005, r=1e10)
    phi = rep.plant.modal_vector("displacement", 1.0)
    band = rep.plant.omega <= 2.0 * rep.design.omega.max()
    v0 = float(np.sum(phi[band] ** 2))
    w1 = rep.plant.omega[0]
    expected = np.log(phi[0] ** 2 / (0.05 * v0)) / (0.0005 * w1)
    assert expected > 300
    assert rep.settling_time_s == pytest.approx(expected, abs=2 * np.pi / w1)
    assert rep.settling_bound_s is None


def test_explicit_tiny_r_is_refused_and_forty_modes_are_weighted(beams_kb):
    with pytest.raises(DesignError, match=r"r = 1e-12 is outside \[1e-10, 1e\+10\]"):
        design_controller(beams_kb, "ClMass", r=1e-12, simulate=False)
    rep = design_controller(beams_kb, "ClMass", n_modes=40, r=1.0, simulate=False)
    assert rep.feedback.converged and rep.design.n_modes == 40 and rep.plant_loop.stable


def _pointwise_impulse_response(A_c, z0, rows, t):
    """The implementation before issue 12 (every exponential, both of each conjugate pair)."""
    lam, V = np.linalg.eig(A_c)
    coef = np.linalg.solve(V, z0.astype(complex))
    return ((rows @ V) @ (np.exp(np.outer(lam, t)) * coef[:, None])).real


def test_paired_table_impulse_response_matches_the_pointwise_one(clmass_design):
    plant, G = clmass_design.plant, clmass_design.G
    A_c = plant.A - plant.B @ G @ plant.C
    z0 = plant.force_column(1.0)
    rows = np.vstack([plant.velocity_row(1.0), -G @ plant.C])
    t = np.arange(0.0, 6000) * 6.4e-4  # 3 blocks of the table and a partial one
    old = _pointwise_impulse_response(A_c, z0, rows, t)
    new = impulse_response(A_c, z0, rows, t).outputs
    assert np.abs(new - old).max() <= 1e-9 * np.abs(old).max()


def test_r_auto_string_and_none_agree_and_explicit_r_still_works(beams_kb, clmass_default):
    auto = design_controller(beams_kb, "ClMass", damping_ratio=0.005, r="auto", simulate=False)
    assert auto.settings["r"] == clmass_default.settings["r"]
    np.testing.assert_array_equal(auto.G, clmass_default.G)
    given = design_controller(beams_kb, "ClMass", damping_ratio=0.005, r=clmass_default.settings["r"], simulate=False)
    assert given.settings["r_choice"] == "given" and given.r_choice is None
    np.testing.assert_allclose(given.G, clmass_default.G, rtol=1e-8)
    with pytest.raises(DesignError, match="r must be a positive number or 'auto'"):
        design_controller(beams_kb, "ClMass", r="lots", simulate=False)
