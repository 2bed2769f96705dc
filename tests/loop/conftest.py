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


def sampled_delayed_poles(form, G, dt):
    """Continuous-equivalent poles s = ln(z) / dt [1/s] of u[k] = -G y[k-1] on the form's
    continuous modal model, discretized here with its own matrix exponential (not the form's
    Ad, Bd): the loop's poles from the plant's equations of motion alone."""
    A, B, C = form.ss.A, form.ss.B, form.ss.C
    n, m = A.shape[0], B.shape[1]
    aug = np.zeros((n + m, n + m))
    aug[:n, :n], aug[:n, n:] = A, B
    E = scipy.linalg.expm(aug * dt)
    loop = np.block([[E[:n, :n], E[:n, n:]], [-G @ C, np.zeros((m, m))]])
    z = np.linalg.eigvals(loop)
    z = z[np.abs(z) > 1e-12]
    return np.log(z.astype(complex)) / dt
