"""Welch FRF estimation from one short-time FFT per channel, against scipy.signal.csd / welch.

The reference is the textbook estimator written with scipy's own spectral
routines (one csd and one welch call per sensor), as cmr_kb computed it before
issue 12: H1 = S_fy / S_ff, H2 = S_yy / S_yf, gamma^2 = |S_fy|^2 / (S_ff S_yy).
"""

import numpy as np
import pytest
import scipy.fft
import scipy.signal

from cmr_kb.measure import TimeData, estimate_frf, excitation, fast_segment_length, modal_analysis


def _reference(force, responses, fs, nperseg, estimator, window="hann"):
    kw = dict(fs=fs, window=window, nperseg=nperseg)
    freq, S_ff = scipy.signal.welch(force, **kw)
    H, coh = [], []
    for y in responses:
        _, S_fy = scipy.signal.csd(force, y, **kw)
        _, S_yy = scipy.signal.welch(y, **kw)
        H.append(S_fy / S_ff if estimator == "H1" else S_yy / np.conj(S_fy))
        coh.append(np.abs(S_fy) ** 2 / (S_ff * S_yy))
    return freq, np.array(H), np.array(coh)


def _test_data(n, fs=500.0, sensors=3, seed=3):
    force = excitation("random", fs, n / fs, seed=seed)[:n]
    rng = np.random.default_rng(seed)
    responses = []
    for k in range(sensors):
        b, a = scipy.signal.butter(2, 20.0 + 15 * k, fs=fs)
        y = scipy.signal.lfilter(b, a, force) + 0.05 * rng.standard_normal(n)
        responses.append(y + 0.3 * (k + 1))  # an offset: the per-segment mean removal matters
    return TimeData(fs, force, np.array(responses), tuple(range(1, sensors + 1)), "displacement", 1.0)


@pytest.mark.parametrize("n, nperseg", [(20000, 1024), (20000, 4444), (13333, 2963), (5001, 5001), (6000, 777)])
@pytest.mark.parametrize("estimator", ["H1", "H2"])
def test_one_stft_per_channel_matches_csd_and_welch(n, nperseg, estimator):
    data = _test_data(n)
    frf = estimate_frf(data, estimator, nperseg=nperseg)
    freq, H, coh = _reference(data.force, data.responses, data.fs, nperseg, estimator)
    np.testing.assert_array_equal(frf.f, freq)
    np.testing.assert_allclose(frf.H, H, rtol=1e-9, atol=0)
    np.testing.assert_allclose(frf.coherence, coh, rtol=1e-9, atol=0)


def test_other_scipy_windows_match_too():
    data = _test_data(8000, sensors=2)
    frf = estimate_frf(data, "H1", nperseg=1500, window="hamming")
    _, H, coh = _reference(data.force, data.responses, data.fs, 1500, "H1", window="hamming")
    np.testing.assert_allclose(frf.H, H, rtol=1e-9, atol=0)
    np.testing.assert_allclose(frf.coherence, coh, rtol=1e-9, atol=0)


def _is_5_smooth(k):
    for p in (2, 3, 5):
        while k % p == 0:
            k //= p
    return k == 1


@pytest.mark.parametrize("target", [64, 97, 7500, 13333, 55424, 100003])
def test_fast_segment_length_is_the_largest_5_smooth_length_not_above_the_target(target):
    k = fast_segment_length(target)
    assert _is_5_smooth(k) and k <= target
    # Brute force: no 5-smooth number between k and the target.
    assert not any(_is_5_smooth(j) for j in range(k + 1, target + 1))
    assert scipy.fft.next_fast_len(k, real=True) == k


def test_default_segment_length_is_fast_and_keeps_the_averages():
    # 13333 = 67 x 199 (an eighth of 106664) and 60000 / 4.5 in the pipeline: both rounded down.
    data = _test_data(106664, sensors=1)
    frf = estimate_frf(data)
    nperseg = 2 * (len(frf.f) - 1)
    assert nperseg == 13122 == fast_segment_length(106664 // 8)  # 2 x 3^8
    freq, H, _ = _reference(data.force, data.responses, data.fs, 13122, "H1")
    np.testing.assert_allclose(frf.H, H, rtol=1e-9, atol=0)
    pipeline_frf, _ = modal_analysis(_test_data(60000, sensors=1))
    assert 2 * (len(pipeline_frf.f) - 1) == fast_segment_length(13333) == 13122
    # Welch segments at 50% overlap: (n - nperseg) // hop + 1 is still 8.
    assert (60000 - 13122) // (13122 - 13122 // 2) + 1 >= 8


def _impulse_by_sorting(force):
    """The definition: the fewest samples holding 95% of the energy, from the sorted energies."""
    energy = np.sort(np.asarray(force, dtype=float) ** 2)[::-1]
    total = energy.sum()
    if total == 0:
        return False
    needed = int(np.searchsorted(np.cumsum(energy), 0.95 * total)) + 1
    return needed <= max(0.01 * len(energy), 1)


def test_impulse_detection_by_partition_agrees_with_sorting():
    from cmr_kb.measure import is_impulse_record

    rng = np.random.default_rng(7)
    n = 10000
    cases = [np.zeros(n), rng.standard_normal(n), np.zeros(50)]
    for width in (1, 5, 60, 99, 100, 101, 150):  # around 1% of the record
        f = 0.01 * rng.standard_normal(n)
        f[100 : 100 + width] = 10.0
        cases.append(f)
    pulse = np.zeros(50)
    pulse[3] = 1.0
    cases.append(pulse)
    outcomes = [is_impulse_record(f) for f in cases]
    assert outcomes == [_impulse_by_sorting(f) for f in cases]
    assert True in outcomes and False in outcomes


def test_channels_in_small_batches_give_the_same_spectra(monkeypatch):
    import cmr_kb.measure.frf as frf_module

    data = _test_data(6000, sensors=5)
    whole = estimate_frf(data, nperseg=1000)
    monkeypatch.setattr(frf_module, "_BATCH_BYTES", 1)  # one channel per batch
    batched = estimate_frf(data, nperseg=1000)
    np.testing.assert_array_equal(batched.H, whole.H)
    _, H, _ = _reference(data.force, data.responses, data.fs, 1000, "H1")
    np.testing.assert_allclose(batched.H, H, rtol=1e-9, atol=0)
