"""Packets from the loop's own sensor signals: validation, the extracted modes against the closed
loop's eigenvalues, and CMR swapping on them after a change of form."""

import numpy as np
import pytest

import cmr_kb.loop.signals as signals_module
from cmr_kb.errors import InputFormatError
from cmr_kb.loop import load_scenario, parse_scenario, run_scenario, shipped_scenarios_dir, study
from cmr_kb.loop.simulation import loop_poles

SHIPPED = shipped_scenarios_dir() / "signals_damped.toml"
TEXT = SHIPPED.read_text()


def _line(text, needle):
    return next(i for i, row in enumerate(text.splitlines(), start=1) if row.startswith(needle))


@pytest.mark.parametrize(
    "replace, by, message, needle",
    [
        (
            "random_force = [{ x = 0.7, std = 0.01 }]",
            "random_force = []",
            "measures the response to a random force",
            'source = "signals"',
        ),
        ("window_s = 5.0", "window_s = 200.0", "is not shorter than the run", "window_s"),
        ("window_s = 5.0", "window_s = 0.2", "shorter than packets.period_s", "window_s"),
        ("window_s = 5.0", 'window_s = 5.0\nmethod = "fft"', "packets.method", 'method = "fft"'),
    ],
)
def test_a_signals_scenario_without_what_it_needs_is_refused(tmp_path, replace, by, message, needle):
    text = TEXT.replace(replace, by)
    path = tmp_path / "s.toml"
    path.write_text(text)
    with pytest.raises(InputFormatError) as info:
        parse_scenario(text, path)
    assert message in str(info.value) and f"{path}:{_line(text, needle)}:" in str(info.value)


def test_the_frf_modes_of_a_sensor_window_are_the_closed_loops_eigenvalues(tmp_path, monkeypatch):
    # One form, one 30 s window, H1 FRFs of the force alone: the extracted frequencies and damping
    # against the eigenvalues of the sampled closed loop (plant modes with the initial gain and the
    # one-sample delay), the system from the force to the responses.
    text = TEXT.replace("duration = 120.0", "duration = 32.0")
    text = text.replace("window_s = 5.0\nperiod_s = 0.5", 'window_s = 30.0\nperiod_s = 10.0\nmethod = "frf"')
    text = text[: text.index("[[configuration]]\nt = 40.0")] + text[text.index("[controller]") :]
    path = tmp_path / "one.toml"
    path.write_text(text)
    loaded = load_scenario(path)
    seen = []
    real = signals_module.signal_packet
    monkeypatch.setattr(signals_module, "signal_packet", lambda *a, **k: seen.append(real(*a, **k)) or seen[-1])
    run = run_scenario(loaded, methods=["fixed"])
    assert len(seen) == 1 and seen[0].packet is not None
    packet = seen[0].packet
    poles = loop_poles(run.forms[0], run.initial.G, loaded.scenario.controller.delay, run.initial.rolloff_pole)
    structural = sorted((p for p in poles if p.imag > 0 and abs(p.imag) < 2 * np.pi * 90), key=lambda p: p.imag)
    expected_hz = np.array([abs(p) / (2 * np.pi) for p in structural[: len(packet.omega)]])
    expected_zeta = np.array([-p.real / abs(p) for p in structural[: len(packet.omega)]])
    # The frequencies within 1% (segments of 12 s: lines 0.083 Hz apart); all four modes found.
    assert len(packet.omega) == 4
    assert packet.freq_hz == pytest.approx(expected_hz, rel=0.01)
    # Welch's Hann window smears a peak narrower than a few lines: damping comes out high
    # (the extraction warns so), never low.
    assert np.all(packet.damping >= expected_zeta * 0.95)


def test_cmr_swaps_on_packets_from_its_own_sensor_data(tmp_path):
    # The shipped scenario with its change at 10 s instead of 40 s and 20 s in all, to keep the
    # test short (every 0.5 s a 5 s window through ERA); the same windows after the change.
    text = TEXT.replace("duration = 120.0", "duration = 20.0").replace("t = 40.0", "t = 10.0")
    path = tmp_path / "short.toml"
    path.write_text(text)
    result = study(run_scenario(load_scenario(path)))
    cmr = result.results["cmr"]
    assert [c.identified_form for c in cmr] == ["ClFree", "ClSupp"]
    after = cmr[1]
    # Stable.  The parameters come from one 5 s window: on the shipped scenario the gain was
    # 11.9% and the parameters 8.3% from their ideal, here 29% (another noise realization).
    assert after.stable
    # Not before a 5 s window has cleared the change (the windows that straddle it are refused),
    # and within 10 s of it.
    assert 5.0 <= after.swap_delay_s <= 10.0
    events = result.run.runs["cmr"].log.events
    swaps = [e for e in events if e["type"] == "swap"]
    assert [e["to"] for e in swaps] == ["ClSupp"]
    identified = [e for e in events if e["type"] == "identification"]
    assert identified and identified[-1]["model"] == "ClSupp" and identified[-1]["t"] - 5.0 >= 10.0
