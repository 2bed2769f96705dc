"""One short scenario run, shared by the loop tests (it takes a few CPU seconds)."""

from pathlib import Path

import numpy as np
import pytest
import scipy.linalg

from cmr_kb.loop import load_scenario, run_scenario, study

SHORT = Path(__file__).with_name("short.toml")


@pytest.fixture(scope="session")
def short_loaded():
    return load_scenario(SHORT)


@pytest.fixture(scope="session")
def short_study(short_loaded):
    return study(run_scenario(short_loaded))


DIVERGING = Path(__file__).with_name("diverging.toml")


@pytest.fixture(scope="session")
def diverging_study():
    return study(run_scenario(load_scenario(DIVERGING)))


def sampled_delayed_poles(form, G, dt, a=0.0):
    """Continuous-equivalent poles s = ln(z) / dt [1/s] of u[k] = -G f[k-1] on the form's
    continuous modal model, discretized here with its own matrix exponential (not the form's
    Ad, Bd): the loop's poles from the plant's equations of motion alone.  f is y through the
    controller's filter f[k] = a f[k-1] + (1 - a) y[k] (a = 0: f = y); state [z; f[k-1]; u held]."""
    A, B, C = form.ss.A, form.ss.B, form.ss.C
    n, m, p = A.shape[0], B.shape[1], C.shape[0]
    aug = np.zeros((n + m, n + m))
    aug[:n, :n], aug[:n, n:] = A, B
    E = scipy.linalg.expm(aug * dt)
    # u held[k+1] = -G f[k] = -G ((1 - a) C z[k] + a f[k-1]);  f[k] becomes the next f[k-1].
    loop = np.block(
        [
            [E[:n, :n], np.zeros((n, p)), E[:n, n:]],
            [(1 - a) * C, a * np.eye(p), np.zeros((p, m))],
            [-(1 - a) * G @ C, -a * G, np.zeros((m, m))],
        ]
    )
    z = np.linalg.eigvals(loop)
    z = z[np.abs(z) > 1e-12]
    return np.log(z.astype(complex)) / dt
