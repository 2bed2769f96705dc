"""The probe on request: its waveform over the band, its bounds, the event it logs, and the
identification window taking it as a known input."""

import numpy as np
import pytest
import scipy.signal

from cmr_kb.errors import InputFormatError
from cmr_kb.loop import parse_scenario, run_scenario, shipped_scenarios_dir
from cmr_kb.loop.probe import probe_band, probe_waveform

SHIPPED = shipped_scenarios_dir() / "signals_siso.toml"
TEXT = SHIPPED.read_text()


@pytest.mark.parametrize("signal", ["chirp", "burst"])
def test_the_probe_has_unit_peak_and_its_power_in_the_band(signal):
    fs, band = 500.0, (1.0, 100.0)
    x = probe_waveform(signal, fs, 2.0, band, seed=1)
    assert len(x) == 1000 and np.abs(x).max() == pytest.approx(1.0)
    # Tapered: it starts and ends at rest.
    assert abs(x[0]) < 1e-12 and abs(x[-1]) < 1e-3
    f, P = scipy.signal.periodogram(x, fs)
    inside = (f >= band[0]) & (f <= band[1])
    # A 4th-order band-pass and a log chirp over the band: at least 95% of the power in it.
    assert P[inside].sum() / P.sum() > 0.95


def test_the_band_covers_the_first_modes_of_the_model_space():
    assert probe_band([2.0, 7.0], [80.0, 130.0], 500.0) == pytest.approx((1.0, 156.0))
    assert probe_band([2.0], [130.0], 300.0) == pytest.approx((1.0, 120.0))  # below 0.4 fs


def test_an_amplitude_above_the_actuator_limit_is_refused(tmp_path):
    text = TEXT.replace("amplitude = 0.02 ", "amplitude = 2.0  ")
    path = tmp_path / "s.toml"
    path.write_text(text)
    line = next(i for i, row in enumerate(text.splitlines(), start=1) if row.startswith("amplitude"))
    with pytest.raises(InputFormatError) as info:
        parse_scenario(text, path)
    assert f"{path}:{line}: probe.amplitude" in str(info.value)


def test_a_probe_is_sent_on_request_logged_and_bounded(tmp_path):
    # The cantilever, then at 3 s the tip mass; windows of 2 s: those that straddle the change
    # are refused, the monitor requests a probe after probe_after = 3 of them.
    text = TEXT.replace("duration = 48.0", "duration = 8.0").replace("window_s = 5.0", "window_s = 2.0")
    text = text.replace("t = 12.0", "t = 3.0")
    text = text[: text.index("[[configuration]]\nt = 24.0")] + text[text.index("[controller]") :]
    text = text.replace('methods = ["cmr", "est", "fixed"]', 'methods = ["cmr"]')
    loaded = parse_scenario(text, tmp_path / "probe.toml")
    run = run_scenario(loaded)
    events = run.runs["cmr"].log.events
    requested = [e["t"] for e in events if e["type"] == "decision" and e.get("kind") == "request_probe"]
    probes = [e for e in events if e["type"] == "probe"]
    assert requested and probes and probes[0]["t"] == pytest.approx(requested[0])
    probe = probes[0]
    assert probe["signal"] == "chirp" and probe["duration_s"] == 2.0
    # Bounded by the scenario's amplitude, and by the actuator limit less the feedback's peak.
    assert 0 < probe["amplitude"] <= 0.02 and probe["amplitude"] <= probe["headroom"] <= 1.0
    lo, hi = probe["band_hz"]
    assert lo < 2.5 / 2 and hi > 1.2 * 80  # the model space's first and fourth modes
    # The commands the loop applied carry the probe: the input over the probe's 2 s is larger.
    u = run.runs["cmr"].inputs[0]
    k = int(round(probe["t"] / run.dt)) + 1
    during = np.abs(u[k : k + int(2.0 / run.dt)]).max()
    assert during > 0.5 * probe["amplitude"]
