"""The divergence watch: a real unstable pole switches the feedback off in time, a stable loop never does.

References: a synthetic exponential; a lightly damped two-mode structure simulated here by
scipy (knocks, random force, sensor noise); the release of a joint in a short scenario, whose
unstable pole is computed here from the plant's equations of motion.
"""

import math

import numpy as np
import pytest
import scipy.signal

from cmr_kb.loop import load_scenario, run_scenario, study
from cmr_kb.loop.guard import DIVERGENCE_FACTOR, DivergenceWatch
from cmr_kb.rules import EventLog
from tests.loop.conftest import sampled_delayed_poles

RELEASE = __import__("pathlib").Path(__file__).with_name("release.toml")


def test_a_real_unstable_pole_trips_the_watch_and_its_rate_is_reported():
    dt, sigma, omega1 = 1 / 500, 30.0, 15.5
    log = EventLog(None)
    watch = DivergenceWatch([(0, 1)], dt, log)
    watch.arm(omega1)
    rng = np.random.default_rng(0)
    tripped = None
    for k in range(2000):
        w = 1e-3 * math.exp(sigma * k * dt) + 1e-7 * rng.standard_normal()
        if watch.runaway(k * dt, np.array([w, sigma * w])) is not None:
            tripped = k * dt
            break
    # Growth to 4x from the run's start, and at least the window (an eighth of the period).
    window = round(0.125 * 2 * math.pi / omega1 / dt) * dt
    assert tripped is not None and tripped <= max(math.log(DIVERGENCE_FACTOR) / sigma, window) + 3 * dt
    event = next(e for e in log.events if e["type"] == "feedback_off")
    assert event["growth_rate"] == pytest.approx(sigma, rel=0.02)
    # Disarmed once tripped.
    assert watch.runaway(tripped + dt, np.array([1.0, 30.0])) is None


def test_a_stable_lightly_damped_structure_never_trips_it():
    # Two modes (2.5 and 15.5 Hz, zeta 0.005 and 0.01) of a collocated pair, knocked every 2 s,
    # pushed by a random force and read with noise: one minute at 500 Hz.
    dt = 1 / 500
    t = np.arange(0, 60, dt)
    rng = np.random.default_rng(3)
    force = 0.002 * rng.standard_normal(t.size)
    for knock in np.arange(0.5, 60, 2.0):
        force[int(knock / dt)] += 0.05 / dt
    w = np.zeros(t.size)
    v = np.zeros(t.size)
    for f_hz, zeta, phi in ((2.5, 0.005, 1.0), (15.5, 0.01, 0.7)):
        wn = 2 * math.pi * f_hz
        system = scipy.signal.StateSpace(
            [[0, 1], [-(wn**2), -2 * zeta * wn]], [[0], [phi]], [[phi, 0], [0, phi]], [[0], [0]]
        )
        _, out, _ = scipy.signal.lsim(system, force, t)
        w += out[:, 0]
        v += out[:, 1]
    w += 1e-6 * rng.standard_normal(t.size)
    v += 1e-5 * rng.standard_normal(t.size)
    log = EventLog(None)
    watch = DivergenceWatch([(0, 1)], dt, log)
    watch.arm(2 * math.pi * 2.5)
    assert all(watch.runaway(tk, np.array([wk, vk])) is None for tk, wk, vk in zip(t, w, v))


@pytest.fixture(scope="module")
def release():
    return study(run_scenario(load_scenario(RELEASE)))


def test_a_released_joint_is_caught_before_it_diverges_and_cmr_recovers(release):
    run = release.run
    cmr, fixed = release.results["cmr"], release.results["fixed"]
    events = list(run.runs["cmr"].log.events)
    off = next(e for e in events if e["type"] == "feedback_off")
    # The ClSupp gain on the pinned-free plant (the loop's equations of motion, discretized
    # here): one real pole in the right half-plane, whose rate the watch measured.
    epoch = run.runs["cmr"].epoch_at(1.5)
    poles = sampled_delayed_poles(run.forms[1], epoch.G, run.dt, epoch.rolloff_pole)
    unstable = poles[poles.real > 0]
    assert len(unstable) == 1 and abs(unstable[0].imag) < 1e-9
    assert off["growth_rate"] == pytest.approx(unstable[0].real, rel=0.05)
    assert 1.5 < off["t"] < 1.5 + 0.1
    # CMR identifies the freed form and its gain holds it; Fixed stays off (the rigid-body mode
    # left at rest on the unit circle), neither diverges.
    assert cmr[1].identified_form == "PinFree" and cmr[1].stable and cmr[1].first_mode_damping >= 0.04
    assert not fixed[1].diverged and not np.any(fixed[1].gain)
    assert run.runs["cmr"].diverged_at is None and run.runs["fixed"].diverged_at is None
