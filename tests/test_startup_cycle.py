"""The adaptive cycle without the actual plant, and the loop's own verification of each gain (issue 12).

The actual plant (the family meshed 4x finer, all its modes: 320 states for the
shipped link) is a simulation's truth that a real controller never sees.  The
design step leaves it unsolved until asked for; the loop checks each gain on the
plant form it enters.
"""

from pathlib import Path

import numpy as np
import pytest
import scipy.linalg
import scipy.optimize

from cmr_kb.control import design_controller
from cmr_kb.kb import default_knowledge_path, load_knowledge
from cmr_kb.loop import load_scenario, run_scenario
from cmr_kb.loop.runner import design_options
from cmr_kb.loop.simulation import build_plant_form

SHORT = Path(__file__).resolve().parent / "loop" / "short.toml"


def test_the_actual_plant_is_solved_on_first_use_and_as_before():
    kb = load_knowledge(default_knowledge_path())
    report = design_controller(kb, "ClMass", damping_ratio=0.005, r=1.0, simulate=False)
    assert not {"plant", "plant_loop", "plant_open_loop"} & set(vars(report))  # nothing solved yet
    # The reference: the 80-element plant's closed loop, its eigenvalues by scipy (LAPACK geev)
    # rather than the project's loop_modes, and the undamped open loop by the FE solve's omega.
    plant = report.plant
    assert report.plant_spec.elements == 80 and plant.n_states == 320
    closed = scipy.linalg.eigvals(plant.A - plant.B @ report.G @ plant.C)
    poles = np.array([complex(p.re, p.im) for p in report.plant_loop.poles])
    expected = closed[closed.imag >= 0]
    np.testing.assert_allclose(np.sort_complex(poles), np.sort_complex(expected), rtol=1e-9)
    # The eigenvalues reach |s| = 1e7 1/s, so each carries an absolute round-off of about eps |A| = 1e-9.
    assert report.plant_loop.stable
    assert report.plant_loop.spectral_abscissa == pytest.approx(closed.real.max(), abs=1e-8)
    # The open loop: the first root of the tip-mass frequency equation 1 + cos x cosh x
    # + mu x (cos x sinh x - sin x cosh x) = 0 (mu = m / (rhoA L) = 0.04 / 0.405; EI = 7.875 N m^2,
    # rhoA = 0.405 kg/m, L = 1 m, the shipped ClMass), at zeta = 0.005.
    mu = 0.04 / 0.405
    x = scipy.optimize.brentq(
        lambda x: 1 + np.cos(x) * np.cosh(x) + mu * x * (np.cos(x) * np.sinh(x) - np.sin(x) * np.cosh(x)), 1.0, 2.0
    )
    first = report.plant_open_loop.poles[0]
    assert first.frequency == pytest.approx(x**2 * np.sqrt(7.875 / 0.405), rel=1e-5)
    assert first.damping == pytest.approx(0.005, rel=1e-9)


def test_the_loop_verifies_each_gain_on_the_plant_it_enters():
    loaded = load_scenario(SHORT)
    s, kb = loaded.scenario, loaded.kb
    run = run_scenario(loaded, methods=["cmr"])
    events = list(run.runs["cmr"].log.events)
    assert all("plant_stable" not in e for e in events if e["type"] == "design")  # the monitor does not know it
    active = [e for e in events if e["type"] == "gain_active"]
    assert [e["model"] for e in active] == ["ClMass"]
    # The reference: the ClMass plant form (EI = 8.505, the scenario's second configuration),
    # built here, closed with the logged gain, its eigenvalues by scipy.
    c = s.controller
    form = build_plant_form(
        kb,
        "ClMass",
        {"EI": 8.505},
        sensing=c.sensing,
        pairs=c.pairs,
        damping_ratio=s.damping_ratio,
        dt=1.0 / c.rate_hz,
        modes_below_hz=s.plant.modes_below_hz,
        elements=s.plant.elements,
        disturbance_x=[rf.x for rf in s.disturbance.random_force],
        response_x=s.response_x,
    )
    G = np.asarray(active[0]["G"], dtype=float)
    # The loop as it runs: sampled with the one-sample delay and the controller's output filter
    # f[k] = a f[k-1] + (1 - a) y[k], a = exp(-omega_c T) from the logged corner (state [z; f[k-1];
    # u held]), s = ln(z) / dt.
    m, p = G.shape
    a = np.exp(-active[0]["rolloff_rad_s"] / c.rate_hz)
    n = form.Ad.shape[0]
    loop = np.block(
        [
            [form.Ad, np.zeros((n, p)), form.Bd],
            [(1 - a) * form.ss.C, a * np.eye(p), np.zeros((p, m))],
            [-(1 - a) * G @ form.ss.C, -a * G, np.zeros((m, m))],
        ]
    )
    zs = scipy.linalg.eigvals(loop)
    abscissa = float((np.log(zs[np.abs(zs) > 1e-300].astype(complex)) * c.rate_hz).real.max())
    assert active[0]["actual_abscissa"] == pytest.approx(abscissa, rel=1e-9)
    assert active[0]["actual_stable"] is (abscissa < 0) and abscissa < 0
    # The same gain as designed for the identified parameters (the loop changes no result).
    found = next(e for e in events if e["type"] == "identification")["parameters"]
    reference = design_controller(kb, "ClMass", parameters=found, simulate=False, **design_options(s)).G
    np.testing.assert_allclose(G, reference, rtol=1e-9)
