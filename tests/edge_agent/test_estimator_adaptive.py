"""LMS canceller, likelihood-ratio detector, applicator decision, accelerometer health."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from scipy import signal

from edge_agent.estimator.decision import ApplicatorDecision
from edge_agent.estimator.detector import HIGH, LOW, UNDECIDED, LikelihoodRatioDetector
from edge_agent.estimator.health import AccelHealth
from edge_agent.estimator.kernels import KERNELS_ENV
from edge_agent.estimator.lms import LmsCanceller

REPO_ROOT = Path(__file__).resolve().parents[2]


def _coloured(rng: np.random.Generator, n: int) -> np.ndarray:
    return np.asarray(signal.lfilter([1.0], [1.0, -0.7], rng.normal(size=n)))


def _wiener(d: np.ndarray, u: np.ndarray, n_taps: int) -> np.ndarray:
    """Least-squares (Wiener) solution [bias, h_0..h_{m-1}] from the data."""
    rows = np.column_stack(
        [np.ones(u.size - n_taps)] + [u[n_taps - k : u.size - k] for k in range(n_taps)]
    )
    sol, *_ = np.linalg.lstsq(rows, d[n_taps:], rcond=None)
    return np.asarray(sol)


@pytest.mark.parametrize("normalized,step", [(False, 0.005), (True, 0.01)])
def test_lms_converges_to_the_wiener_solution(normalized: bool, step: float) -> None:
    rng = np.random.default_rng(11)
    n = 60_000
    u = _coloured(rng, n)
    h_true = np.array([0.6, -0.3, 0.15, 0.05])
    d = 2.0 + signal.lfilter(h_true, [1.0], u) + 0.05 * rng.normal(size=n)
    lms = LmsCanceller(4, step=step, bias_step=0.002, normalized=normalized)
    lms.run(d, u)
    want = _wiener(d, u, 4)
    np.testing.assert_allclose(lms.weights, want[1:], atol=0.02)
    assert lms.bias == pytest.approx(want[0], abs=0.02)


def test_lms_bias_tap_tracks_a_step_in_the_static_force() -> None:
    rng = np.random.default_rng(12)
    n = 4000
    u = _coloured(rng, n)
    mu = np.where(np.arange(n) < 2000, 0.85, 0.2)
    d = mu + 0.1 * mu * u  # the vibration's share scales with friction too (§2.9)
    out = LmsCanceller(4, step=0.02, bias_step=0.08, normalized=True).run(d, u)
    assert np.mean(out.bias[1900:2000]) == pytest.approx(0.85, abs=0.02)
    assert np.mean(out.bias[2100:2300]) == pytest.approx(0.2, abs=0.02)
    # and it crossed 0.4 within 20 samples (80 ms at 250 Hz) of the step
    assert np.argmax(out.bias[2000:] < 0.4) < 20


def test_lms_step_equals_run_and_chunks() -> None:
    rng = np.random.default_rng(13)
    u = rng.normal(size=700)
    x = rng.normal(size=700)
    d = 1.0 + 0.3 * u + 0.2 * x
    a = LmsCanceller(4, 0.01, 0.05, normalized=True, lateral_step=0.01)
    b = LmsCanceller(4, 0.01, 0.05, normalized=True, lateral_step=0.01)
    stepped = [a.step(di, ui, xi)[0] for di, ui, xi in zip(d, u, x, strict=True)]
    ran = np.concatenate(
        [b.run(d[:100], u[:100], x[:100]).bias, b.run(d[100:], u[100:], x[100:]).bias]
    )
    np.testing.assert_array_equal(stepped, ran)
    assert b.lateral_gain == pytest.approx(0.2, abs=0.05)


def test_lms_frozen_taps_do_not_adapt() -> None:
    lms = LmsCanceller(4, 0.01, 0.05, normalized=True)
    lms.run(np.ones(100), np.ones(100) * 3.0, adapt=np.zeros(100, dtype=bool))
    assert lms.weights == [0.0, 0.0, 0.0, 0.0]


def _detector() -> LikelihoodRatioDetector:
    return LikelihoodRatioDetector(
        10, mu_low=0.4, mu_high=0.5, lambda_threshold=6.0, sigma_floor=0.03
    )


def test_detector_fires_on_a_step_of_known_size() -> None:
    rng = np.random.default_rng(14)
    y = np.concatenate([0.85 + 0.03 * rng.normal(size=1000), 0.2 + 0.03 * rng.normal(size=200)])
    state = _detector().run(y)
    first_low = int(np.argmax(state == LOW))
    # the window mean must pass 0.4 minus the significance margin: about half a window
    assert 1000 <= first_low <= 1000 + 10
    assert np.all(state[1010:] == LOW)
    assert np.all(state[20:1000] == HIGH)


def test_detector_silent_on_stationary_noise_near_the_threshold() -> None:
    rng = np.random.default_rng(15)
    y = 0.45 + 0.03 * rng.normal(size=50_000)  # between the two levels: never decide
    state = _detector().run(y)
    assert np.count_nonzero(state == LOW) == 0
    y2 = 0.7 + 0.05 * rng.normal(size=50_000)
    assert np.count_nonzero(_detector().run(y2) == LOW) == 0


def test_detector_step_equals_run() -> None:
    y = np.random.default_rng(16).uniform(0.1, 0.9, size=3000)
    a, b = _detector(), _detector()
    np.testing.assert_array_equal(
        [a.step(v) for v in y], np.concatenate([b.run(y[:7]), b.run(y[7:])])
    )
    assert UNDECIDED in set(a.run(y).tolist())


def test_decision_hysteresis_and_min_on_time() -> None:
    t = np.arange(0, 3, 0.004)
    state = np.zeros(t.size, dtype=np.int8)
    state[(t >= 1.0) & (t < 1.1)] = LOW
    state[(t >= 1.1)] = HIGH  # recovers at once, but min_on_s holds it for 0.5 s
    on, decisions = ApplicatorDecision(min_on_s=0.5).run(t, state)
    assert [s.on for s in decisions] == [True, False]
    assert decisions[0].t == pytest.approx(1.0)
    assert decisions[1].t == pytest.approx(1.5, abs=0.005)
    assert on[(t > 1.0) & (t < 1.49)].all() and not on[t > 1.51].any()
    d = ApplicatorDecision(min_on_s=0.5)
    stepped = [d.step(float(ti), int(si)) for ti, si in zip(t, state, strict=True)]
    assert [s for s in stepped if s is not None] == decisions


def test_health_flags_nan_stuck_and_dead_and_recovers() -> None:
    rate = 250.0
    rng = np.random.default_rng(17)
    a = rng.normal(size=2500)
    a[500:510] = np.nan
    a[1000:1300] = 0.0  # dead: zeros
    h = AccelHealth(rate, stuck_s=0.5, recover_s=1.0)
    ok = h.run(a)
    assert ok[:500].all()
    assert not ok[500:759].any() and ok[759:1000].all()  # NaN, then 1 s to recover
    assert ok[1000:1125].all() and not ok[1125:1549].any()  # stuck for 0.5 s: bad
    assert ok[1549:].all()
    h2 = AccelHealth(rate, stuck_s=0.5, recover_s=1.0)
    np.testing.assert_array_equal([h2.step(v) for v in a], ok)


@pytest.mark.parametrize("spacing", [1, 3, 8])
def test_lms_spaced_taps_step_equals_run_and_identify(spacing: int) -> None:
    rng = np.random.default_rng(18)
    n = 30_000
    u = _coloured(rng, n)
    lagged = np.concatenate([np.zeros(spacing), u[:-spacing]])
    d = 1.0 + 0.5 * u - 0.25 * lagged + 0.01 * rng.normal(size=n)
    a = LmsCanceller(4, 0.02, 0.01, normalized=True, tap_spacing=spacing)
    b = LmsCanceller(4, 0.02, 0.01, normalized=True, tap_spacing=spacing)
    stepped = [a.step(di, ui)[0] for di, ui in zip(d[:3000], u[:3000], strict=True)]
    ran = np.concatenate([b.run(d[:1], u[:1]).bias, b.run(d[1:1000], u[1:1000]).bias])
    ran = np.concatenate([ran, b.run(d[1000:3000], u[1000:3000]).bias])
    np.testing.assert_array_equal(stepped, ran)
    b.run(d[3000:], u[3000:])
    np.testing.assert_allclose(b.weights, [0.5, -0.25, 0.0, 0.0], atol=0.03)


def test_bank_fires_fast_on_a_big_drop_slowly_on_a_small_one_never_above() -> None:
    from edge_agent.estimator.detector import DetectorBank

    rng = np.random.default_rng(19)
    bank = DetectorBank((5, 25, 100), (0.1, 0.06, 0.04), 0.4, 0.5, z=2.0)
    noise = 0.02 * rng.normal(size=3000)
    big = np.where(np.arange(3000) < 1000, 0.85, 0.15) + noise
    small = np.where(np.arange(3000) < 1000, 0.85, 0.36) + noise
    above = 0.45 + 0.03 * rng.normal(size=3000)
    first_big = int(np.argmax(bank.run(big) == LOW))
    bank.reset()
    first_small = int(np.argmax(bank.run(small) == LOW))
    bank.reset()
    assert 1000 <= first_big <= 1006  # the 5-sample window, at once
    assert 1050 < first_small <= 1150  # only the longest, quietest window
    assert not (bank.run(above) == LOW).any()
    # vibration raises the noise model: the small drop is no longer significant
    bank.reset()
    assert not (bank.run(small, np.full(3000, 3.0)) == LOW).any()
    b2 = DetectorBank((5, 25, 100), (0.1, 0.06, 0.04), 0.4, 0.5, z=2.0)
    vib = rng.uniform(0.5, 2.0, size=3000)
    stepped = [b2.step(y, v) for y, v in zip(small, vib, strict=True)]
    bank.reset()
    np.testing.assert_array_equal(stepped, bank.run(small, vib))


def test_vibration_level_and_rolling_gate() -> None:
    from edge_agent.estimator.vibration import VibrationLevel

    rng = np.random.default_rng(20)
    a = np.concatenate([0.05 * rng.normal(size=500), 3.0 * rng.normal(size=1000)])
    v = VibrationLevel(250.0, reference_rms_ms2=3.0, window_s=0.5)
    level, rolling = v.run(a)
    assert not rolling[100:500].any() and rolling[700:].all()  # standing, then rolling
    assert np.median(level[800:]) == pytest.approx(1.0, abs=0.1)
    v2 = VibrationLevel(250.0, reference_rms_ms2=3.0, window_s=0.5)
    stepped = [v2.step(x) for x in a]
    np.testing.assert_allclose([s[0] for s in stepped], level, rtol=1e-9)


def test_restarting_average_restarts_and_holds() -> None:
    from edge_agent.estimator.smoother import RestartingAverage

    x = np.concatenate([np.full(100, 0.8), np.full(100, 0.2)])
    restart = np.zeros(200, dtype=bool)
    restart[100] = True
    hold = np.zeros(200, dtype=bool)
    hold[150:160] = True
    y = RestartingAverage(50).run(x, restart, hold)
    assert y[99] == pytest.approx(0.8) and y[100] == pytest.approx(0.2)
    r = RestartingAverage(50)
    stepped = [r.step(a, b, c) for a, b, c in zip(x, restart, hold, strict=True)]
    np.testing.assert_allclose(stepped, y, rtol=1e-12)
    # chunked runs continue the state
    r2 = RestartingAverage(50)
    parts = [r2.run(x[a:b], restart[a:b], hold[a:b]) for a, b in [(0, 37), (37, 155), (155, 200)]]
    np.testing.assert_allclose(np.concatenate(parts), y, rtol=1e-12)
    # without the restart the mean of the last 50 samples takes its time
    assert RestartingAverage(50).run(x)[110] > 0.6


def test_leaky_integrator_integrates_above_its_corner() -> None:
    from edge_agent.estimator.lowpass import LeakyIntegrator

    rate, f = 250.0, 8.0
    t = np.arange(5000) / rate
    y = LeakyIntegrator(1.0, 1.5, rate).run(np.cos(2 * np.pi * f * t))
    # |w_r / (j w + w_c)| at 8 Hz with w_r = 2 pi 1.5, w_c = 2 pi 1
    assert np.max(np.abs(y[2500:])) == pytest.approx(1.5 / np.hypot(8.0, 1.0), rel=0.02)
    li = LeakyIntegrator(1.0, 1.5, rate)
    np.testing.assert_allclose(
        [li.step(v) for v in np.cos(t)], LeakyIntegrator(1.0, 1.5, rate).run(np.cos(t)), rtol=1e-12
    )


def test_lateral_canceller_learns_the_gain_from_steering() -> None:
    from edge_agent.estimator.maneuver import LateralCanceller

    rate = 250.0
    rng = np.random.default_rng(21)
    t = np.arange(int(60 * rate)) / rate
    x = 2.5 * np.sin(2 * np.pi * t / 3.0) + 0.3 * rng.normal(size=t.size)
    d = 0.85 - 0.044 * x + 0.05 * rng.normal(size=t.size)
    lc = LateralCanceller(0.0, rate, step=0.002)
    out = lc.run(d, x)
    assert lc.gain == pytest.approx(-0.044, abs=0.006)
    assert np.std(out[-2500:] - 0.85) < 0.06
    lc2 = LateralCanceller(0.0, rate, step=0.002)
    np.testing.assert_allclose(
        [lc2.step(a, b) for a, b in zip(d[:3000], x[:3000], strict=True)], out[:3000], rtol=1e-12
    )


def test_bank_uses_the_fallback_noise_while_the_chain_falls_back() -> None:
    from edge_agent.estimator.detector import DetectorBank

    rng = np.random.default_rng(21)
    small = np.where(np.arange(3000) < 1000, 0.85, 0.36) + 0.02 * rng.normal(size=3000)
    fb = np.arange(3000) >= 1500
    bank = DetectorBank(
        (5, 25, 100), (0.1, 0.06, 0.04), 0.4, 0.5, z=2.0, fallback_rel_noise=(0.3, 0.3, 0.3)
    )
    states = bank.run(small, None, fb)
    assert (states[1100:1500] == LOW).any()  # the main estimate's noise: significant
    assert not (states[1600:] == LOW).any()  # the noisier fallback's: not
    b2 = DetectorBank(
        (5, 25, 100), (0.1, 0.06, 0.04), 0.4, 0.5, z=2.0, fallback_rel_noise=(0.3, 0.3, 0.3)
    )
    vib = rng.uniform(0.5, 2.0, size=3000)
    stepped = [b2.step(y, v, f) for y, v, f in zip(small, vib, fb, strict=True)]
    bank.reset()
    np.testing.assert_array_equal(stepped, bank.run(small, vib, fb))


def test_compiled_loops_work_where_no_cache_can_be_written() -> None:
    """A read-only install run by a user without a home: numba finds no cache location;
    the loops are then compiled for the process and give the streaming numbers."""
    code = """
import numba.core.caching as caching
for locator in caching.CacheImpl._locator_classes:
    locator.from_function = classmethod(lambda cls, f, s: None)
import numpy as np
from edge_agent.estimator import kernels
from edge_agent.estimator.lms import LmsCanceller
rng = np.random.default_rng(2)
u = rng.normal(size=300)
d = 0.8 + 0.2 * u
a, b = LmsCanceller(normalized=True), LmsCanceller(normalized=True)
stepped = [a.step(di, ui)[0] for di, ui in zip(d, u)]
assert np.array_equal(stepped, b.run(d, u).bias)
print(type(kernels.lms4_loop._cache).__name__)
"""
    done = subprocess.run(
        [sys.executable, "-c", code],
        cwd=REPO_ROOT,
        capture_output=True,
        text=True,
        timeout=120,
        env={**os.environ, KERNELS_ENV: "jit"},  # numba's path, even where the AOT build is
    )
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() == "NullCache"


def test_sign_test_finds_a_long_patch_under_noise_the_windows_need_a_wide_margin_for() -> None:
    """Snow at 0.30 under an estimate whose window means are as noisy as on an ISO class D
    road: the mean-based windows never find it; the sign test does once 80 % of its 1 s
    window lies below the threshold. Short deep dips (landings) on dry road never fill
    it, and while the wheel is unloaded only the sign test may say LOW."""
    from edge_agent.estimator.detector import DetectorBank

    rng = np.random.default_rng(23)
    n = 5000
    b, a = signal.butter(2, 3.0, fs=250.0)
    coloured = signal.lfilter(b, a, rng.normal(size=n))
    noise = 0.08 * coloured / np.std(coloured)
    snow = np.where(np.arange(n) < 2000, 0.85, 0.30) + noise
    rel = (0.6, 0.6, 0.6)  # window-mean sigma 0.24 at mu_r: the windows see nothing

    def bank(sign_n: int) -> DetectorBank:
        return DetectorBank((5, 25, 100), rel, 0.4, 0.5, z=1.6, sign_window_n=sign_n)

    assert not (bank(0).run(snow) == LOW).any()
    states = bank(250).run(snow)
    first = int(np.argmax(states == LOW))
    assert 2000 + 200 <= first <= 2000 + 500  # 80 % of 250 samples below 0.4: 0.8-2 s
    dry = 0.85 + noise
    for k in range(300, n, 400):  # a landing's dip every 1.6 s, 0.1 s deep to 0.1
        dry[k : k + 25] = 0.1
    assert not (bank(250).run(dry) == LOW).any()
    # unloaded: the windows' LOW is dropped, the sign test's kept
    ice = np.where(np.arange(n) < 2000, 0.85, 0.15) + 0.01 * rng.normal(size=n)
    unloaded = np.ones(n, dtype=bool)
    assert not (bank(0).run(ice, None, None, unloaded) == LOW).any()
    gated = bank(250).run(ice, None, None, unloaded)
    assert (gated == LOW).any() and int(np.argmax(gated == LOW)) >= 2000 + 199
    # step() gives the same states, with the flags changing
    flags = rng.uniform(size=n) < 0.3
    vib = rng.uniform(0.5, 2.0, size=n)
    stepper = bank(250)
    stepped = [stepper.step(y, v, False, f) for y, v, f in zip(snow, vib, flags, strict=True)]
    np.testing.assert_array_equal(stepped, bank(250).run(snow, vib, None, flags))
