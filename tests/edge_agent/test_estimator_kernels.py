"""The batch paths' compiled filter loops against scipy.signal.

The loops replace ``sosfilt`` / ``lfilter`` in the batch paths so that ``edge-agent
replay`` never imports scipy.signal (issue 15: a second of its start-up; checked in
test_import_boundaries.py); they must give scipy's numbers, in chunks as in one pass.
"""

from __future__ import annotations

import numpy as np
from scipy import signal

from edge_agent.estimator import kernels
from edge_agent.estimator.design import hann
from edge_agent.estimator.lowpass import ButterworthLowpass, LeakyIntegrator
from edge_agent.estimator.window import MovingWeightedSum


def _x(n: int, seed: int = 3) -> np.ndarray:
    return np.random.default_rng(seed).normal(size=n).cumsum() * 0.01 + 0.8


def test_lowpass_run_equals_sosfilt_in_chunks() -> None:
    x = _x(5000)
    lp = ButterworthLowpass(20.0, 250.0)
    want, _ = signal.sosfilt(lp.sos, x, zi=signal.sosfilt_zi(lp.sos) * x[0])
    got = np.concatenate([lp.run(x[:1234]), lp.run(x[1234:1235]), lp.run(x[1235:])])
    np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-14)


def test_first_order_loop_equals_lfilter() -> None:
    x = _x(3000)
    b, a = [0.3, 0.1], [1.0, -0.6]
    want, zf = signal.lfilter(b, a, x, zi=[0.25])
    got, z = kernels.iir1(b[0], b[1], a[1], x, 0.25)
    np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-14)
    assert abs(z - float(zf[0])) < 1e-12
    integ = LeakyIntegrator(1.0, 1.5, 250.0)
    ref, _ = signal.lfilter(integ._b, integ._a, x, zi=[0.0])
    np.testing.assert_allclose(integ.run(x), ref, rtol=1e-12, atol=1e-14)


def test_moving_sums_equal_a_direct_convolution_over_a_long_run() -> None:
    # the boxcar's running sum is re-summed every window: no drift after 10^5 samples
    x = _x(100_000)
    for w in (np.full(100, 0.01), hann(26) / hann(26).sum(), np.full(5, 0.2)):
        ms = MovingWeightedSum(w)
        padded = np.concatenate([np.full(w.size - 1, x[0]), x])
        want = np.convolve(padded, w, mode="valid")
        got = np.concatenate([ms.run(x[:777]), ms.run(x[777:])])
        np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-13)
