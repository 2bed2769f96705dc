"""Closed-loop windows of the loop's own signals: which poles ERA finds, against eigenvalues
computed here from the plant's sampled state matrices and the gain.

One 5 s window of the SISO sequence's cantilever at zeta = 0.005 under the initial
controller (displacement and velocity feedback, roll-off filter, one-sample delay): with
the measured force as the only input, OKID/ERA identifies the closed loop; with the
controller's commands as a second, known input, the open-loop structure, whose modes
the knowledge base's models predict.  Tolerances are the acceptance bounds of a packet
from 5 s at 5% sensor noise: 1% in frequency (a tenth of the 10% the shipped
``frequency_tolerance`` allows a drift) and 25% in damping (5 s is 0.4 of the first
open-loop mode's decay time 1 / (zeta omega) = 12 s).
"""

import numpy as np
import pytest
import scipy.linalg

import cmr_kb.loop.signals as signals_module
from cmr_kb.loop import parse_scenario, run_scenario, shipped_scenarios_dir
from cmr_kb.measure.simulate import TimeData
from cmr_kb.measure.subspace import extract_modes_time
from cmr_kb.threads import with_single_blas_thread

MODES = 4


@pytest.fixture(scope="module")
def window():
    """The loop's signals of one 5 s window (noise-free channels, their noise draws) and the plant."""
    text = (shipped_scenarios_dir() / "signals_siso.toml").read_text()
    text = text.replace("duration = 48.0", "duration = 5.002")
    # The first form alone: one window of the random force.
    text = text[: text.index("[[configuration]]\nt = 12.0")] + text[text.index("[controller]") :]
    loaded = parse_scenario(text, shipped_scenarios_dir() / "one_window.toml")
    seen = []
    original = signals_module.signal_packet

    def spy(*args, **kwargs):
        seen.append((args, kwargs))
        return original(*args, **kwargs)

    try:
        signals_module.signal_packet = spy
        run = run_scenario(loaded, methods=["fixed"])
    finally:
        signals_module.signal_packet = original
    assert len(seen) == 1
    return loaded, run, seen[0]


def _first(poles: np.ndarray, fs: float) -> tuple[np.ndarray, np.ndarray]:
    """Frequencies [Hz] and damping ratios of the first MODES oscillatory discrete poles."""
    lam = np.log(poles[np.abs(poles) > 1e-12].astype(complex)) * fs
    lam = sorted((s for s in lam if s.imag > 1e-6), key=abs)[:MODES]
    return np.array([abs(s) / (2 * np.pi) for s in lam]), np.array([-s.real / abs(s) for s in lam])


def _closed_loop(run, loaded) -> np.ndarray:
    """Eigenvalues of the sampled loop as the runner steps it: z+ = Ad z - Bd G f_prev,
    f = a f_prev + (1 - a) C z, with u[k] = -G f[k-1] (the one-sample delay)."""
    form, G, a = run.forms[0], run.initial.G, run.initial.rolloff_pole
    assert loaded.scenario.controller.delay
    C = form.ss.C
    p = C.shape[0]
    top = np.hstack([form.Ad, -form.Bd @ G])
    bottom = np.hstack([(1 - a) * C, a * np.eye(p)])
    return scipy.linalg.eigvals(np.vstack([top, bottom]))


def _extract(seen, noise: float, with_commands: bool):
    (fs, force, responses, sensors_x, excitation_x, *_), kwargs = seen
    draw = seen[0][7]
    rms = np.sqrt(np.mean(responses**2, axis=1, keepdims=True))
    data = TimeData(fs, force, responses + noise * rms * draw, tuple(sensors_x), "velocity", excitation_x)
    known = kwargs["commands"] if with_commands else None
    extraction = with_single_blas_thread(extract_modes_time)(data, "era", known_inputs=known)
    f = np.array([m.frequency_hz for m in extraction.modes])[:MODES]
    z = np.array([m.damping for m in extraction.modes])[:MODES]
    return fs, f, z


@pytest.mark.parametrize("noise", [0.0, 0.05, 0.10])
def test_with_the_force_alone_era_finds_the_closed_loops_poles(window, noise):
    loaded, run, seen = window
    fs, f, z = _extract(seen, noise, with_commands=False)
    f_ref, z_ref = _first(_closed_loop(run, loaded), fs)
    # The loop moves the first mode: the controller's displacement gain softens it and
    # its velocity gain damps it ten times (the closed-loop poles are not the plant's).
    f_open, z_open = _first(scipy.linalg.eigvals(run.forms[0].Ad), fs)
    assert f_ref[0] < 0.95 * f_open[0] and z_ref[0] > 5 * z_open[0]
    assert len(f) == MODES
    assert f == pytest.approx(f_ref, rel=0.01)
    assert z == pytest.approx(z_ref, rel=0.25)


# Not below 5%: a record with little noise, decimated for the low stage, is nearly no
# finite-order system (the anti-aliasing filter's stopband), and its ARX model is stable only
# at a large ridge or one lag, which lose the first modes (measured at 0% and 1%: 45, 88, 146,
# 218 Hz found).  A limit of the method as it stands, not of the data.
@pytest.mark.parametrize("noise", [0.05, 0.10])
def test_with_the_commands_as_inputs_era_finds_the_open_loop_structure(window, noise):
    loaded, run, seen = window
    fs, f, z = _extract(seen, noise, with_commands=True)
    # The plant's own sampled state matrix: the modes the knowledge base's models predict.
    f_ref, z_ref = _first(scipy.linalg.eigvals(run.forms[0].Ad), fs)
    assert len(f) == MODES
    assert f == pytest.approx(f_ref, rel=0.01)
    assert z == pytest.approx(z_ref, rel=0.25)


def test_the_loops_packet_carries_the_open_loop_modes(window):
    loaded, run, seen = window
    args, kwargs = seen
    made = signals_module.signal_packet(*args, **kwargs)
    assert made.packet is not None
    f_ref, _ = _first(scipy.linalg.eigvals(run.forms[0].Ad), args[0])
    assert made.packet.freq_hz[:MODES] == pytest.approx(f_ref, rel=0.01)
    # The force acts at a sensor (x = 0.7 m), so the shapes have unit modal mass.
    assert made.packet.scaling == "unit_modal_mass" and made.packet.driving_point_x == pytest.approx(0.7)
