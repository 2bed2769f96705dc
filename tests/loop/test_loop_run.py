"""The loop end to end on a short scenario, each method, against independent references."""

import numpy as np
import pytest

from cmr_kb.control import design_controller
from cmr_kb.loop import UNCONTROLLED, run_scenario
from cmr_kb.loop.runner import design_options
from cmr_kb.loop.simulation import build_plant_form, loop_poles


def test_cmr_identifies_the_payload_and_swaps_to_its_design(short_study, short_loaded):
    kb, s = short_loaded.kb, short_loaded.scenario
    cmr = short_study.results["cmr"]
    assert [r.identified_form for r in cmr] == ["ClFree", "ClMass"]
    # The cycle fits the parameters from one packet with 10% noise: the scenario's truth is
    # EI = 8.505 (8% above the knowledge file), rhoA = 0.405, tip mass 0.04.
    ident = [e for e in short_study.run.runs["cmr"].log.events if e["type"] == "identification"]
    found = ident[0]["parameters"]
    assert found["EI"] == pytest.approx(8.505, rel=0.05) and found["rhoA"] == pytest.approx(0.405, rel=0.05)
    assert found["tip_mass"] == pytest.approx(0.04, rel=0.10)
    # The gain in the loop after the change is the design for the identified model at the
    # identified parameters, computed here directly.
    reference = design_controller(kb, "ClMass", parameters=found, simulate=False, **design_options(s)).G
    np.testing.assert_allclose(cmr[1].gain, reference, rtol=1e-9)
    # Packets every 0.25 s from the switch at 1.5 s: the third suspicious one (t = 2.0 s)
    # triggers identification, and the gain enters the loop 0.25 s (latency) later.
    assert cmr[1].swap_delay_s == pytest.approx(0.75)
    assert all(r.stable for r in cmr)
    events = [e["type"] for e in short_study.run.runs["cmr"].log.events]
    assert events.count("identification") == 1 and events.count("swap") == 1 and events.count("switch") == 1


def test_est_keeps_the_a_priori_form_and_distorts_its_parameters(short_study):
    """EST fits the cantilever to a cantilever with a payload: the payload's mass can only go
    into rhoA (truth 0.405 kg/m), and its gain stays further from the ideal than CMR's."""
    est, cmr = short_study.results["est"], short_study.results["cmr"]
    assert [r.identified_form for r in est] == ["ClFree", "ClFree"]
    ident = [e for e in short_study.run.runs["est"].log.events if e["type"] == "identification"]
    assert ident and all(e["model"] == "ClFree" for e in ident)
    assert min(e["parameters"]["rhoA"] for e in ident) > 1.2 * 0.405
    assert est[1].param_error_pct > 3 * cmr[1].param_error_pct
    # At authority (r = auto, sampled design) measured 10.4 % against CMR's 4.3 %.
    assert est[1].gain_error_pct > 2 * cmr[1].gain_error_pct
    assert all(r.stable for r in est)


def test_fixed_keeps_the_initial_design(short_study, short_loaded):
    kb, s = short_loaded.kb, short_loaded.scenario
    initial = design_controller(kb, "ClFree", simulate=False, **design_options(s)).G
    fixed = short_study.results["fixed"]
    for r in fixed:
        np.testing.assert_allclose(r.gain, initial, rtol=1e-12)
        assert r.identified_form == "ClFree" and r.swap_delay_s is None
    # The gain error is Eq. (62) against the design for the true form and parameters.
    ideal = design_controller(kb, "ClMass", parameters={"EI": 8.505}, simulate=False, **design_options(s)).G
    expected = 100 * np.mean(np.abs(initial - ideal) / np.abs(ideal))
    assert fixed[1].gain_error_pct == pytest.approx(expected, rel=1e-9)


def test_uncontrolled_impulse_response_matches_the_modal_sum(short_loaded):
    """The sampled plant against the analytic free decay of each damped mode after a knock."""
    kb, s = short_loaded.kb, short_loaded.scenario
    form = build_plant_form(
        kb, "ClFree", {"EI": 8.505}, sensing="disp-vel", pairs=1, damping_ratio=0.005, dt=1 / 200, modes_below_hz=90.0
    )
    sol = form.plant.solution
    n = form.n_modes
    x_imp, amplitude, t0 = 0.7, 0.01, 0.05
    dt = 1 / 200
    t = np.arange(round(t0 / dt), round(1.5 / dt)) * dt - t0
    zeta = 0.005
    v = np.zeros_like(t)
    for i in range(n):
        w = sol.omega[i]
        wd = w * np.sqrt(1 - zeta**2)
        gain = sol.displacement_at([1.0])[0, i] * sol.displacement_at([x_imp])[0, i] * amplitude
        v += gain * np.exp(-zeta * w * t) * (np.cos(wd * t) - zeta / np.sqrt(1 - zeta**2) * np.sin(wd * t))
    # The random force is on in the scenario: compare with a run without it.
    s_quiet = s.model_copy(update={"disturbance": s.disturbance.model_copy(update={"random_force": []})})
    quiet = run_scenario(type(short_loaded)(s_quiet, kb, None), ["fixed"]).runs[UNCONTROLLED]
    measured = quiet.velocity[(quiet.t >= t0) & (quiet.t < 1.5)]
    np.testing.assert_allclose(measured, v, atol=1e-9 * np.abs(v).max() + 1e-12, rtol=1e-6)


def test_sampled_loop_poles_approach_the_continuous_closed_loop(short_loaded):
    """At a high rate without delay, the sampled loop's low poles are those of A - B G C."""
    kb = short_loaded.kb
    # r = 1 as when the test was written; the default r (auto) gains more, and the sampled
    # loop then departs further from the continuous one at this rate.
    report = design_controller(kb, "ClFree", sensing="disp-vel", pairs=1, damping_ratio=0.005, r=1.0, simulate=False)
    form = build_plant_form(
        kb, "ClFree", {}, sensing="disp-vel", pairs=1, damping_ratio=0.005, dt=1e-4, modes_below_hz=2000.0
    )
    sampled = sorted((p for p in loop_poles(form, report.G, delay=False) if p.imag > 0), key=abs)[:3]
    continuous = report.plant_loop.poles[:3]
    for s_, p in zip(sampled, continuous):
        assert s_.real == pytest.approx(p.re, rel=2e-2)
        assert s_.imag == pytest.approx(p.im, rel=1e-4)


def test_disturbances_and_noise_are_identical_across_methods(short_loaded, short_study):
    both = short_study.run
    alone = run_scenario(short_loaded, ["fixed"])
    np.testing.assert_array_equal(both.inputs.force, alone.inputs.force)
    np.testing.assert_array_equal(both.inputs.sensor_noise, alone.inputs.sensor_noise)
    for (k1, p1), (k2, p2) in zip(both.inputs.packets, alone.inputs.packets):
        assert k1 == k2
        np.testing.assert_array_equal(p1.omega, p2.omega)
        np.testing.assert_array_equal(p1.shapes, p2.shapes)
    # The same Fixed run whether CMR runs beside it or not ...
    np.testing.assert_array_equal(both.runs["fixed"].velocity, alone.runs["fixed"].velocity)
    # ... and CMR and Fixed are the same loop until CMR's first swap.
    first_swap = both.runs["cmr"].epochs[1].t
    before = both.runs["cmr"].t < first_swap
    np.testing.assert_array_equal(both.runs["cmr"].velocity[before], both.runs["fixed"].velocity[before])
    assert not np.array_equal(both.runs["cmr"].velocity, both.runs["fixed"].velocity)
    # A different seed changes the inputs.
    other = run_scenario(short_loaded, ["fixed"], seed=8)
    assert not np.array_equal(other.inputs.force, both.inputs.force)
