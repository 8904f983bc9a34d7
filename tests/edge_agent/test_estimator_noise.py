"""The online noise stage and the detector bank that uses it: streaming equals batch."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from edge_agent.estimator import EstimatorConfig, make_estimator
from edge_agent.estimator.noise import OnlineNoise
from tests.edge_agent.test_estimator_chain import Facts, _calibration, _with_trouble, synthetic_run

RATE_HZ = 250.0


def _means(y: np.ndarray) -> np.ndarray:
    """Two 'window means' of the estimate: itself and a 5-sample moving mean."""
    return np.stack([y, np.convolve(y, np.full(5, 0.2))[: y.size]])


WINDOWS = (1, 5)


def test_online_noise_step_equals_run_in_chunks() -> None:
    rng = np.random.default_rng(3)
    y = 0.8 + 0.05 * rng.normal(size=1500)
    y[700:] -= 0.6  # a friction change: clipped, it moves the estimate a bounded amount
    ybar = _means(y)
    model = np.full((2, y.size), 0.02**2)
    prior = np.array([0.01, 0.004])

    def make() -> OnlineNoise:
        return OnlineNoise(RATE_HZ, WINDOWS, 2.0, prior, delay_s=0.2)

    batch = make().run(ybar, model)
    stepper = make()
    stepped = np.stack([stepper.step(ybar[:, k], model[:, k]) for k in range(y.size)], axis=1)
    np.testing.assert_allclose(stepped, batch, rtol=1e-12, atol=1e-15)
    chunked = make()
    cuts = ((0, 1), (1, 40), (40, 700), (700, 1500))
    parts = [chunked.run(ybar[:, a:b], model[:, a:b]) for a, b in cuts]
    np.testing.assert_allclose(np.concatenate(parts, axis=1), batch, rtol=1e-12, atol=1e-15)
    # the step of 0.6 = 30 model sigmas counted as at most 4: the variance stays bounded
    assert batch.max() < 0.5 * 16 * 0.02**2 + prior.max()


def test_online_noise_starts_at_the_prior_and_learns_the_road() -> None:
    rng = np.random.default_rng(4)
    prior = np.array([0.05**2, 0.05**2])
    n = int(30 * RATE_HZ)
    model = np.full((2, n), 0.05**2)
    quiet = 0.8 + 0.005 * rng.normal(size=n)
    v = OnlineNoise(RATE_HZ, WINDOWS, 2.0, prior, delay_s=0.5).run(_means(quiet), model)
    # nothing measured for the delay: the prior holds, then it relaxes to the road's noise
    np.testing.assert_allclose(v[:, :125], np.repeat(prior[:, None], 125, axis=1))
    np.testing.assert_allclose(np.sqrt(v[0, -1]), 0.005, rtol=0.2)
    rough = 0.8 + 0.1 * rng.normal(size=n)
    v = OnlineNoise(RATE_HZ, WINDOWS, 2.0, prior, delay_s=0.5).run(_means(rough), model)
    np.testing.assert_allclose(np.sqrt(v[0, -1]), 0.1, rtol=0.2)
    assert v[1, -1] < 0.5 * v[0, -1]  # a longer window's mean is quieter


@pytest.mark.parametrize("method", ["lms", "bqmf"])
def test_chain_with_online_noise_streams_like_the_batch(method: str) -> None:
    cfg = replace(EstimatorConfig(), noise_online=True)
    r = _with_trouble(synthetic_run(1, seconds=10.0))
    batch = make_estimator(method, Facts(), _calibration(), cfg).run(
        r["t"], r["force"], r["acc_vert"], r["acc_lat"], r["acc_long"]
    )
    est = make_estimator(method, Facts(), _calibration(), cfg)
    stepped = [
        est.step(*vals)
        for vals in zip(r["t"], r["force"], r["acc_vert"], r["acc_lat"], r["acc_long"], strict=True)
    ]
    np.testing.assert_allclose([e.mu for e in stepped], batch.mu, rtol=1e-9, atol=1e-9)
    np.testing.assert_array_equal([e.low_friction for e in stepped], batch.low_friction)


def test_online_noise_still_finds_the_ice_patch() -> None:
    cfg = replace(EstimatorConfig(), noise_online=True)
    r = synthetic_run(5, seconds=14.0)
    out = make_estimator("lms", Facts(), _calibration(), cfg).run(
        r["t"], r["force"], r["acc_vert"], r["acc_lat"], r["acc_long"]
    )
    ons = [d.t - r["t"][0] for d in out.decisions if d.on]
    assert len(ons) == 1 and 6.0 <= ons[0] < 6.3, ons


def test_a_window_votes_only_once_it_holds_its_own_samples() -> None:
    """A start on a dip (a hop at the first sample): the padded long windows must not
    claim their full evidence from that one sample; the short ones decide on their own."""
    from edge_agent.estimator.detector import LOW, DetectorBank

    y = np.concatenate([[0.25], np.full(99, 0.8)])
    bank = DetectorBank((5, 25, 100), (0.1, 0.06, 0.04), 0.4, 0.5, z=1.6)
    bank_states = bank.run(y).tolist()
    assert LOW not in bank_states and bank_states[-1] == 1
    stepper = DetectorBank((5, 25, 100), (0.1, 0.06, 0.04), 0.4, 0.5, z=1.6)
    assert [stepper.step(float(v)) for v in y] == bank_states  # HIGH once the 100 is full
    # a real dip (every sample low) is found once the shortest window is full
    low = DetectorBank((5, 25, 100), (0.1, 0.06, 0.04), 0.4, 0.5, z=1.6).run(np.full(30, 0.2))
    assert int(np.argmax(low == LOW)) == 4


def test_vibration_level_is_not_below_the_calibrations_until_its_window_fills() -> None:
    from edge_agent.estimator.vibration import VibrationLevel

    a = np.zeros(300)
    a[0] = 5.0  # a padded window of one sample has no spread: RMS 0
    level, _ = VibrationLevel(RATE_HZ, 3.0, window_s=0.5).run(a)
    assert (level[:124] >= 1.0).all() and level[200] == 0.5
    stepper = VibrationLevel(RATE_HZ, 3.0, window_s=0.5)
    np.testing.assert_array_equal([stepper.step(float(x))[0] for x in a], level)
