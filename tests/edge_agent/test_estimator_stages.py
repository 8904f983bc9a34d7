"""Known-answer, streaming-equals-batch and causality tests of the estimator stages."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import signal
from scipy.signal import windows

from edge_agent.estimator import design
from edge_agent.estimator.bqmf import BiasedQuadraticMeanFilter, hann_weights
from edge_agent.estimator.lowpass import ButterworthLowpass, ExponentialSmoother
from edge_agent.estimator.window import MovingWeightedSum
from edge_agent.estimator.xcorr import XcorrCanceller

RATE_HZ = 250.0


def _chunks(x: np.ndarray, sizes: list[int]) -> list[np.ndarray]:
    out, i = [], 0
    for s in sizes:
        out.append(x[i : i + s])
        i += s
    out.append(x[i:])
    return out


def test_lowpass_matches_scipy_design_and_passes_dc() -> None:
    lp = ButterworthLowpass(5.0, RATE_HZ)
    np.testing.assert_allclose(lp.sos, signal.butter(2, 5.0, fs=RATE_HZ, output="sos"))
    y = lp.run(np.full(500, -812.4))
    np.testing.assert_allclose(y, -812.4, rtol=1e-12)


def test_lowpass_attenuates_above_cutoff() -> None:
    t = np.arange(5000) / RATE_HZ
    lp = ButterworthLowpass(5.0, RATE_HZ)
    y = lp.run(np.sin(2 * np.pi * 40.0 * t))
    # digital 2nd-order Butterworth (bilinear, prewarped): |H| = 1/sqrt(1 + r^4)
    r = np.tan(np.pi * 40.0 / RATE_HZ) / np.tan(np.pi * 5.0 / RATE_HZ)
    assert np.max(np.abs(y[1000:])) == pytest.approx(1 / np.sqrt(1 + r**4), rel=0.01)


def test_lowpass_step_run_and_chunks_agree() -> None:
    x = np.random.default_rng(1).normal(size=2000).cumsum()
    one = ButterworthLowpass(5.0, RATE_HZ).run(x)
    lp = ButterworthLowpass(5.0, RATE_HZ)
    chunked = np.concatenate([lp.run(c) for c in _chunks(x, [1, 7, 300, 2])])
    lp2 = ButterworthLowpass(5.0, RATE_HZ)
    mixed = (
        [lp2.step(v) for v in x[:100]]
        + list(lp2.run(x[100:1500]))
        + [lp2.step(v) for v in x[1500:]]
    )
    np.testing.assert_allclose(chunked, one, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(mixed, one, rtol=1e-12, atol=1e-12)


def test_lowpass_rejects_cutoff_above_nyquist() -> None:
    with pytest.raises(ValueError, match="cutoff_hz must be in"):
        ButterworthLowpass(200.0, RATE_HZ)


def test_smoother_step_equals_run() -> None:
    x = np.random.default_rng(2).normal(size=500)
    a = ExponentialSmoother(0.1)
    b = ExponentialSmoother(0.1)
    np.testing.assert_allclose(
        [a.step(v) for v in x], b.run(x[:200]).tolist() + b.run(x[200:]).tolist(), rtol=1e-12
    )


def test_moving_sum_is_the_window_dot_product_and_chunks_agree() -> None:
    rng = np.random.default_rng(3)
    w = rng.uniform(size=9)
    x = rng.normal(size=300)
    s = MovingWeightedSum(w)
    got = np.concatenate([s.run(c) for c in _chunks(x, [4, 50, 3])])
    padded = np.concatenate([np.full(8, x[0]), x])
    want = [np.dot(w, padded[i : i + 9][::-1]) for i in range(300)]
    np.testing.assert_allclose(got, want, rtol=1e-12)
    s2 = MovingWeightedSum(w)
    np.testing.assert_allclose([s2.step(v) for v in x], want, rtol=1e-12)


def test_bqmf_is_eq_2_21_with_weighted_mean_and_variance() -> None:
    rng = np.random.default_rng(4)
    m, k = 50, 0.3
    x = -0.8 + 0.1 * rng.normal(size=400)
    y = BiasedQuadraticMeanFilter(m, k).run(x)
    w = hann_weights(m)
    j = 300
    win = x[j - m + 1 : j + 1][::-1]  # newest first, as the weights
    mean = np.dot(w, win)
    var = np.dot(w, (win - mean) ** 2)
    np.testing.assert_allclose(y[j], -np.sqrt(var + (mean + k) ** 2) - k, rtol=1e-12)


def test_bqmf_on_a_signal_of_known_mean_and_variance() -> None:
    rng = np.random.default_rng(5)
    mean, sigma, k = -0.8, 0.2, 0.5
    x = mean + sigma * rng.normal(size=200_000)
    y = BiasedQuadraticMeanFilter(100, k).run(x)
    want = -np.sqrt(sigma**2 + (mean + k) ** 2) - k  # eq. 2.21
    # eq. 2.20 takes the square root of a mean: the sample mean of y is within
    # ~1e-3 of eq. 2.21 for a window of 100 and this spread
    assert np.mean(y[200:]) == pytest.approx(want, abs=3e-3)
    # and the bias makes a difference: the plain QMF (K=0) gives another number
    assert abs(np.mean(BiasedQuadraticMeanFilter(100, 0.0).run(x)[200:]) - want) > 0.02


def test_bqmf_step_equals_run() -> None:
    x = np.random.default_rng(6).normal(size=400) - 1.0
    a = BiasedQuadraticMeanFilter(50, 0.4)
    b = BiasedQuadraticMeanFilter(50, 0.4)
    np.testing.assert_allclose(
        [a.step(v) for v in x], np.concatenate([b.run(x[:17]), b.run(x[17:])]), rtol=1e-12
    )


def test_xcorr_finds_the_delay_and_cancels_the_vibration() -> None:
    rng = np.random.default_rng(7)
    n = 3000
    u = signal.lfilter([1.0], [1.0, -0.9], rng.normal(size=n))
    delay = 2
    d = 0.8 - 0.05 * np.concatenate([np.zeros(delay), u[:-delay]]) + 0.001 * rng.normal(size=n)
    xc = XcorrCanceller(125, scale=0.05)
    out = xc.run(d, u)
    # output lags 3 samples; after the window fills the vibration is gone
    assert np.std(out[500:]) < 0.1 * np.std(d[500:])
    np.testing.assert_allclose(np.mean(out[500:]), 0.8, atol=2e-3)


def test_xcorr_step_equals_run_and_is_causal() -> None:
    rng = np.random.default_rng(8)
    d = rng.normal(size=600)
    u = rng.normal(size=600)
    a = XcorrCanceller(40, 0.3)
    b = XcorrCanceller(40, 0.3)
    stepped = [a.step(di, ui) for di, ui in zip(d, u, strict=True)]
    ran = np.concatenate([b.run(d[:5], u[:5]), b.run(d[5:333], u[5:333]), b.run(d[333:], u[333:])])
    np.testing.assert_allclose(stepped, ran, rtol=1e-9, atol=1e-12)
    d2, u2 = d.copy(), u.copy()
    d2[400:] += 100.0
    u2[400:] -= 50.0
    again = XcorrCanceller(40, 0.3).run(d2, u2)
    np.testing.assert_array_equal(again[:400], XcorrCanceller(40, 0.3).run(d, u)[:400])


def test_the_truck_side_filter_designs_are_scipys_bit_for_bit() -> None:
    """edge_agent.estimator.design makes scipy.signal's coefficients without importing it
    (77 MB on the truck); equal to the last bit, so the estimates are unchanged."""
    for fs in (100.0, 125.0, 200.0, 250.0, 1000.0):
        for fc in (0.1, 0.5, 1.0, 1.5, 5.0, 7.3, 10.0, 20.0, 45.0):
            ref = signal.butter(2, fc, btype="low", fs=fs, output="sos")
            mine = design.butter2_lowpass_sos(fc, fs)
            assert np.array_equal(ref, mine), (fc, fs)
            assert np.array_equal(signal.sosfilt_zi(ref), design.sosfilt_zi(mine)), (fc, fs)
        for corner_hz, scale_hz in ((1.0, 1.5), (0.5, 3.0), (2.0, 0.7)):
            wc, wr = 2 * np.pi * corner_hz, 2 * np.pi * scale_hz
            for r, m in zip(
                signal.bilinear([wr], [1.0, wc], fs=fs),
                design.bilinear([wr], [1.0, wc], fs=fs),
                strict=True,
            ):
                assert np.array_equal(r, m), (corner_hz, scale_hz, fs)
    for m in range(0, 300):
        assert np.array_equal(windows.hann(m, sym=True), design.hann(m)), m
    with pytest.raises(ValueError, match="half the sample rate"):
        design.butter2_lowpass_sos(130.0, 250.0)
