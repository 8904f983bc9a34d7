"""The whole chains: streaming equals batch, causality, missing data, accelerometer failure."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pytest
from scipy import signal

from edge_agent.calibration import Calibration
from edge_agent.estimator import METHODS, EstimatorConfig, make_estimator

RATE_HZ = 250.0
LOAD_N = 900.0


@dataclass(frozen=True)
class Facts:
    sample_rate_hz: float = RATE_HZ
    vertical_load_n: float = LOAD_N


def synthetic_run(
    seed: int, seconds: float = 12.0, sign: float = -1.0, ice: tuple[float, float] = (6.0, 9.0)
) -> dict[str, np.ndarray]:
    """A friction wheel over dry asphalt with an ice patch (independent of the simulator).

    Dynamic vertical load from a 1.5 Hz and a 10 Hz road resonance, the lateral force
    mu * F_z, a load cell of sign ``sign`` with an offset, and a weaving truck.
    """
    rng = np.random.default_rng(seed)
    n = int(seconds * RATE_HZ)
    t = 1_765_620_000.0 + np.arange(n) / RATE_HZ
    b1, a1 = signal.butter(2, [1.0, 2.0], btype="band", fs=RATE_HZ)
    b2, a2 = signal.butter(2, [8.0, 12.0], btype="band", fs=RATE_HZ)
    z = 3.0 * signal.lfilter(b1, a1, rng.normal(size=n)) + 2.0 * signal.lfilter(
        b2, a2, rng.normal(size=n)
    )
    s = t - t[0]
    mu = np.where((s >= ice[0]) & (s < ice[1]), 0.2, 0.85)
    acc_lat = 1.5 * np.sin(2 * np.pi * 0.3 * s)
    force = (
        sign * (mu * LOAD_N * (1.0 + 0.08 * z) + 20.0 * acc_lat) + 35.0 + 5.0 * rng.normal(size=n)
    )
    acc_vert = 1.5 * np.concatenate([z[2:], z[-2:]]) + 0.05 * rng.normal(size=n)
    return {
        "t": t,
        "force": force,
        "acc_vert": acc_vert,
        "acc_lat": acc_lat + 0.02 * rng.normal(size=n),
        "acc_long": 0.3 * np.sin(2 * np.pi * 0.05 * s),
        "mu": mu,
    }


def _run(method: str, r: dict[str, np.ndarray], cal: Calibration | None = None):
    est = make_estimator(method, Facts(), cal)
    return est.run(r["t"], r["force"], r["acc_vert"], r["acc_lat"], r["acc_long"])


def _calibration() -> Calibration:
    # the synthetic truck's true map: mu = (f - 35) / (sign * 900), sign = -1
    return Calibration(a=1.0 / LOAD_N, b=-35.0, lateral_gain=-20.0 / LOAD_N * -1.0)


def _with_trouble(r: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    r = {k: v.copy() for k, v in r.items()}
    r["force"][:3] = np.nan  # no force yet at the start
    r["force"][700:705] = np.nan
    r["acc_vert"][1200:1500] = r["acc_vert"][1199]  # stuck accelerometer
    r["acc_lat"][2000:2003] = np.nan
    r["t"][1800:] += 0.5  # a gap of half a second in the samples
    return r


@pytest.mark.parametrize("method", METHODS)
def test_step_equals_run_equals_chunks(method: str) -> None:
    r = _with_trouble(synthetic_run(1, seconds=10.0))
    batch = _run(method, r, _calibration())
    est = make_estimator(method, Facts(), _calibration())
    stepped = [
        est.step(*vals)
        for vals in zip(r["t"], r["force"], r["acc_vert"], r["acc_lat"], r["acc_long"], strict=True)
    ]
    np.testing.assert_allclose([e.mu for e in stepped], batch.mu, rtol=1e-9, atol=1e-9)
    np.testing.assert_array_equal([e.low_friction for e in stepped], batch.low_friction)
    np.testing.assert_array_equal([e.accel_ok for e in stepped], batch.accel_ok)
    est2 = make_estimator(method, Facts(), _calibration())
    parts = [0, 1, 250, 251, 1190, 1800, 1801, 2500]
    mus = []
    for lo, hi in zip(parts, [*parts[1:], len(r["t"])], strict=True):
        sl = slice(lo, hi)
        out = est2.run(r["t"][sl], r["force"][sl], r["acc_vert"][sl], r["acc_lat"][sl])
        mus.append(out.mu)
    np.testing.assert_allclose(np.concatenate(mus), batch.mu, rtol=1e-9, atol=1e-9)
    assert np.isnan(batch.mu[:3]).all() and not np.isnan(batch.mu[250:]).any()


@pytest.mark.parametrize("method", METHODS)
def test_output_never_depends_on_later_samples(method: str) -> None:
    r = synthetic_run(2, seconds=8.0)
    base = _run(method, r, _calibration())
    k = 1400
    r2 = {key: v.copy() for key, v in r.items()}
    for key in ("force", "acc_vert", "acc_lat", "acc_long"):
        r2[key][k + 1 :] = -r2[key][k + 1 :] * 7.0 + 100.0
    again = _run(method, r2, _calibration())
    np.testing.assert_array_equal(again.mu[: k + 1], base.mu[: k + 1])
    np.testing.assert_array_equal(again.low_friction[: k + 1], base.low_friction[: k + 1])
    assert not np.array_equal(again.mu[k + 1 :], base.mu[k + 1 :])


def test_longitudinal_acceleration_cannot_move_mu() -> None:
    r = synthetic_run(3)
    base = _run("lms", r)
    r["acc_long"] = np.random.default_rng(4).normal(size=r["t"].size) * 5.0
    np.testing.assert_array_equal(_run("lms", r).mu, base.mu)


@pytest.mark.parametrize("method", METHODS)
def test_ice_patch_is_detected_and_dry_road_is_not(method: str) -> None:
    r = synthetic_run(5, seconds=14.0)
    out = _run(method, r, _calibration())
    s = r["t"] - r["t"][0]
    ons = [sw.t - r["t"][0] for sw in out.decisions if sw.on]
    assert len(ons) == 1, ons
    assert 6.0 <= ons[0] < 6.0 + (0.8 if method == "lowpass" else 0.25)
    steady = (s > 2.0) & (s < 5.5)
    assert np.mean(np.abs(out.mu[steady] - 0.85)) < 0.06


def test_meta_only_scaling_finds_the_mounting_sign() -> None:
    for sign in (-1.0, 1.0):
        r = synthetic_run(6, sign=sign)
        out = _run("lms", r)
        s = r["t"] - r["t"][0]
        # no calibration: mu = |f| / F_z, about right (the synthetic offset is 35 N)
        assert np.mean(out.mu[(s > 2) & (s < 5.5)]) == pytest.approx(0.85, abs=0.06)


def test_accelerometer_failure_falls_back_to_bqmf() -> None:
    r = synthetic_run(7, seconds=14.0)
    r["acc_vert"][int(4 * RATE_HZ) :] = np.nan  # the accelerometer dies at 4 s
    r["acc_lat"][int(4 * RATE_HZ) :] = np.nan
    out = _run("lms", r, _calibration())
    s = r["t"] - r["t"][0]
    assert out.accel_ok[s < 4.0].all() and not out.accel_ok[s >= 4.0].any()
    ons = [sw.t - r["t"][0] for sw in out.decisions if sw.on]
    assert len(ons) == 1 and 6.0 <= ons[0] < 6.4
    assert not np.isnan(out.mu[250:]).any()


def _lift_offs(
    r: dict[str, np.ndarray], air_mu: float = 0.0, rebuild_s: float = 0.0, ms: int = 60
) -> dict[str, np.ndarray]:
    """The wheel leaves the road for ``ms``, five times: the load cell reads its zero
    offset by ``air_mu`` and the wheel's lateral inertia, then the force rebuilds over
    ``rebuild_s`` (the tyre's relaxation length over the speed) to the road's."""
    r = {k: v.copy() for k, v in r.items()}
    n_air = int(round(ms * RATE_HZ / 1000))
    for t0 in (2.5, 3.5, 4.5, 5.5, 7.0):
        k = int(t0 * RATE_HZ)
        # the synthetic load cell's sign is -1; 20 kg of lateral mass
        air = 35.0 - air_mu * LOAD_N - 20.0 * r["acc_lat"][k : k + n_air]
        r["force"][k : k + n_air] = air + 5.0 * np.random.default_rng(k).normal(size=n_air)
        if rebuild_s > 0:
            m = int(round(5 * rebuild_s * RATE_HZ))
            w = 1.0 - np.exp(-np.arange(1, m + 1) / (rebuild_s * RATE_HZ))
            sl = slice(k + n_air, k + n_air + m)
            r["force"][sl] = air[-1] + w * (r["force"][sl] - air[-1])
    return r


def _switch_ons(r: dict[str, np.ndarray], cfg: EstimatorConfig | None = None) -> list[float]:
    est = make_estimator("lms", Facts(), _calibration(), cfg)
    out = est.run(r["t"], r["force"], r["acc_vert"], r["acc_lat"], r["acc_long"])
    return [sw.t - r["t"][0] for sw in out.decisions if sw.on]


def test_wheel_lift_off_is_not_ice_and_the_gate_streams_like_the_batch() -> None:
    from dataclasses import replace

    r = _lift_offs(synthetic_run(8, seconds=10.0, ice=(20.0, 21.0)))
    assert not _switch_ons(r)
    # without the unloaded-wheel gate the same lift-offs look like ice
    ungated = replace(EstimatorConfig(), unloaded_mu=-math.inf, rebuild_rise_mu=math.inf)
    assert _switch_ons(r, ungated)
    # step, run and chunks agree on the gated decision
    _assert_low_streams_like_chunks(
        r, replace(EstimatorConfig(), detector_z=0.8), [0, 625, 630, 1127, 1500]
    )


def _assert_low_streams_like_chunks(
    r: dict[str, np.ndarray], cfg: EstimatorConfig, parts: list[int]
) -> None:
    """The applicator command sample by sample equals the one from ``run`` in chunks."""
    est = make_estimator("lms", Facts(), _calibration(), cfg)
    stepped = [
        est.step(*vals)
        for vals in zip(r["t"], r["force"], r["acc_vert"], r["acc_lat"], r["acc_long"], strict=True)
    ]
    est2 = make_estimator("lms", Facts(), _calibration(), cfg)
    low = []
    for lo, hi in zip(parts, [*parts[1:], len(r["t"])], strict=True):
        sl = slice(lo, hi)
        low.append(
            est2.run(r["t"][sl], r["force"][sl], r["acc_vert"][sl], r["acc_lat"][sl]).low_friction
        )
    np.testing.assert_array_equal([e.low_friction for e in stepped], np.concatenate(low))


def _hopping_on(r: dict[str, np.ndarray], t0: float, t1: float) -> dict[str, np.ndarray]:
    """From t0 to t1 the wheel is in the air for 60 ms of every 100 ms (a rough patch)."""
    r = {k: v.copy() for k, v in r.items()}
    for k in range(int(t0 * RATE_HZ), int(t1 * RATE_HZ), 25):
        r["force"][k : k + 15] = 35.0 + 5.0 * np.random.default_rng(k).normal(size=15)
    return r


def test_a_wheel_hopping_on_ice_is_not_muted_by_the_unloaded_gate() -> None:
    """The unloaded-wheel gate holds the windows' LOW back after every lift-off; on a patch
    where the wheel hops all the time it would mute them for the whole patch (too short
    for the 1 s sign test). The force of the loaded samples between the hops reads ice,
    so the gate lifts and the patch is found; the dry landings stay gated (the lift-off
    test above), and step, run and chunks agree."""
    from dataclasses import replace

    r = _hopping_on(synthetic_run(10, seconds=10.0, ice=(6.0, 6.6)), 6.0, 6.6)
    ons = [sw.t - r["t"][0] for sw in _run("lms", r, _calibration()).decisions if sw.on]
    assert len(ons) == 1 and 6.0 <= ons[0] < 6.6, ons
    no_lift = replace(EstimatorConfig(), loaded_window_s=0.0)
    est = make_estimator("lms", Facts(), _calibration(), no_lift)
    muted = est.run(r["t"], r["force"], r["acc_vert"], r["acc_lat"], r["acc_long"])
    assert not [sw for sw in muted.decisions if sw.on and sw.t - r["t"][0] < 6.6]
    _assert_low_streams_like_chunks(r, EstimatorConfig(), [0, 60, 124, 1500, 1530, 1560])


def test_a_wheel_in_the_air_reading_below_zero_is_unloaded() -> None:
    """The calibration's map puts the load cell's zero a few hundredths off: a wheel in the
    air that reads -0.06 is as unloaded as one that reads 0 (the gate is one-sided)."""
    from dataclasses import replace

    r = _lift_offs(synthetic_run(8, seconds=10.0, ice=(20.0, 21.0)), air_mu=-0.06)
    only_gate = replace(EstimatorConfig(), rebuild_rise_mu=math.inf)
    assert not _switch_ons(r, only_gate)
    assert _switch_ons(r, replace(only_gate, unloaded_mu=-math.inf))


def test_a_landing_the_gate_misses_is_held_while_the_force_rebuilds() -> None:
    """A 12 ms lift-off; the load cell's zero reads 0.06 (above the unloaded gate); the
    force rebuilds over 35 ms: the fast estimate dips behind the rising force, and only the
    rebuild test keeps that from an ice decision. Ice after it is still found."""
    from dataclasses import replace

    r = _lift_offs(
        synthetic_run(8, seconds=12.0, ice=(9.0, 11.0)), air_mu=0.06, rebuild_s=0.035, ms=12
    )
    ons = _switch_ons(r)
    assert len(ons) == 1 and 9.0 <= ons[0] < 9.2
    assert min(_switch_ons(r, replace(EstimatorConfig(), rebuild_rise_mu=math.inf))) < 8.0


def test_method_correction_is_not_shrunk_by_the_estimates_noise() -> None:
    """The per-method affine correction must not pull mu toward the mean when the raw
    estimate is noisy (regression dilution): fitted raw-on-labels and inverted."""
    from frictionlab.fitting import _affine

    rng = np.random.default_rng(5)
    target = np.repeat([0.85, 0.15, 0.85, 0.45], 2000)
    raw = 1.1 * target - 0.02 + rng.normal(0.0, 0.15, target.size)  # noisy, gain error
    gain, offset, sigma = _affine(raw, target)
    assert gain == pytest.approx(1 / 1.1, rel=0.02)
    assert offset == pytest.approx(0.02 / 1.1, abs=0.01)
    corrected_high = gain * np.mean(raw[target == 0.85]) + offset
    assert corrected_high == pytest.approx(0.85, abs=0.01)
    assert sigma == pytest.approx(0.15 / 1.1, rel=0.1)


def test_start_up_has_no_dead_time_and_a_gap_only_refills_the_windows() -> None:
    """No fixed dead time at start: the online noise starts from a cautious prior, so ice
    under the wheel from the first sample is reported well before the old 1.0 s dead
    time, and a dry start does not switch on. After a gap the windows refill
    (``warmup_s``)."""
    cfg = EstimatorConfig()
    assert cfg.startup_s == 0.0 and cfg.noise_online
    r = synthetic_run(3, seconds=8.0, ice=(0.0, 3.0))  # on ice from the first sample
    first_on = next(s.t for s in _run("lms", r, _calibration()).decisions if s.on) - r["t"][0]
    assert 0.0 < first_on < 0.5
    dry = synthetic_run(3, seconds=8.0, ice=(9.0, 9.0))
    assert not [s for s in _run("lms", dry, _calibration()).decisions if s.on]
    r2 = synthetic_run(3, seconds=8.0, ice=(5.0, 8.0))
    r2["t"][1250:] += 0.5  # a gap at 5 s, right where the ice starts
    on = [s.t for s in _run("lms", r2, _calibration()).decisions if s.on]
    gap_end = r2["t"][1250]
    assert on and cfg.warmup_s <= on[0] - gap_end < cfg.warmup_s + 0.2


def test_a_quiet_accelerometer_on_a_loaded_wheel_is_a_smooth_road_not_a_standstill() -> None:
    """On a smooth road the accelerometer can stay under the rolling floor while the truck
    drives (ISO class A roads on the randomized set: 80 % of the time); the lateral force
    then still says the wheel rolls, and the ice patch must be found. A standing wheel
    (no slip: no lateral force) with the same quiet accelerometer decides nothing, and
    neither does driving off, while the force builds from zero."""
    from dataclasses import replace

    r = synthetic_run(9, seconds=10.0, ice=(5.0, 8.0))
    r["acc_vert"] = 0.02 * r["acc_vert"]
    r["force"] = np.where(np.isfinite(r["force"]), -(r["mu"] * LOAD_N) + 35.0, np.nan)
    r["force"] += 2.0 * np.random.default_rng(9).normal(size=r["t"].size)
    assert np.std(r["acc_vert"]) < EstimatorConfig().rolling_floor_ms2
    on = [s.t - r["t"][0] for s in _run("lms", r, _calibration()).decisions if s.on]
    assert on and 5.0 <= on[0] < 5.2, on
    # the accelerometer alone (the old gate) took the quiet road for a standstill
    est = make_estimator(
        "lms", Facts(), _calibration(), replace(EstimatorConfig(), standstill_mu=np.inf)
    )
    old = est.run(r["t"], r["force"], r["acc_vert"], r["acc_lat"], r["acc_long"])
    assert not [s for s in old.decisions if s.on]
    # standing: the load cell reads its zero (the offset), the accelerometer is quiet;
    # then driving off on dry road: the force builds from zero over 1 s (every low
    # value on the way) before the accelerometer wakes up
    stand = {k: v.copy() for k, v in r.items()}
    s = r["t"] - r["t"][0]
    ramp = np.clip((s - 4.0) / 1.0, 0.0, 1.0)
    stand["force"] = 35.0 - 0.85 * LOAD_N * ramp
    stand["force"] += 2.0 * np.random.default_rng(10).normal(size=r["t"].size)
    stand["acc_lat"] = 0.01 * stand["acc_lat"]
    out = _run("lms", stand, _calibration())
    assert not out.decisions
    # step agrees with run
    est = make_estimator("lms", Facts(), _calibration())
    stepped = [
        est.step(*vals).low_friction
        for vals in zip(r["t"], r["force"], r["acc_vert"], r["acc_lat"], r["acc_long"], strict=True)
    ]
    np.testing.assert_array_equal(stepped, _run("lms", r, _calibration()).low_friction)


def _curvy_run(seed: int, seconds: float = 60.0) -> dict[str, np.ndarray]:
    """Dry road with 10 s curves (2 m/s^2, left then right) and short patches inside the
    first two curves, then a patch-free stretch of curves: the synthetic truck above."""
    rng = np.random.default_rng(seed)
    n = int(seconds * RATE_HZ)
    t = 1_765_620_000.0 + np.arange(n) / RATE_HZ
    s = t - t[0]
    b2, a2 = signal.butter(2, [8.0, 12.0], btype="band", fs=RATE_HZ)
    z = 2.0 * signal.lfilter(b2, a2, rng.normal(size=n))
    acc_lat = 2.0 * np.sin(2 * np.pi * s / 20.0)
    mu = np.full(n, 0.85)
    for start in (2.0, 5.0, 8.0, 22.0, 25.0, 28.0):
        mu[(s >= start) & (s < start + 1.0)] = 0.3
    force = -(mu * LOAD_N * (1.0 + 0.08 * z) + 20.0 * acc_lat) + 35.0 + 5.0 * rng.normal(size=n)
    return {
        "t": t,
        "force": force,
        "acc_vert": 1.5 * np.concatenate([z[2:], z[-2:]]) + 0.05 * rng.normal(size=n),
        "acc_lat": acc_lat + 0.02 * rng.normal(size=n),
        "acc_long": np.zeros(n),
        "mu": mu,
    }


@pytest.mark.parametrize("method", ["lms", "xcorr", "bqmf"])
def test_friction_changes_in_curves_cannot_teach_a_calibrated_lateral_gain(method: str) -> None:
    # patches inside curves used to pull the online lateral gain off the calibrated one
    # (0.022 -> 0.012 here; 3-6x off, sign flipped, on the randomized trucks): the
    # later dry curves then read up to 0.04 off. The calibrated gain now stays.
    r = _curvy_run(21)
    cal = _calibration()
    est = make_estimator(method, Facts(), cal)
    out = est.run(r["t"], r["force"], r["acc_vert"], r["acc_lat"], r["acc_long"])
    assert est.core.lateral.gain == cal.lateral_gain  # type: ignore[attr-defined]
    late = (r["t"] - r["t"][0]) > 42.0  # dry curves after the patches
    assert np.max(np.abs(out.mu[late] - 0.85)) < 0.01


def test_a_truck_without_a_fitted_lateral_gain_still_learns_it() -> None:
    r = _curvy_run(22)
    s = r["t"] - r["t"][0]
    dry = s > 40.0  # the patch-free curves only
    cal = Calibration(a=1.0 / LOAD_N, b=-35.0)  # labelled run without steering: gain 0
    est = make_estimator("lms", Facts(), cal)
    est.run(r["t"][dry], r["force"][dry], r["acc_vert"][dry], r["acc_lat"][dry])
    learned = est.core.lateral.gain  # type: ignore[attr-defined]
    assert 0.5 * _calibration().lateral_gain < learned < 1.5 * _calibration().lateral_gain


def test_moving_min_steps_like_it_runs() -> None:
    from edge_agent.estimator.window import MovingMin

    x = np.random.default_rng(3).normal(size=300)
    a, b = MovingMin(10), MovingMin(10)
    stepped = [a.step(v) for v in x]
    chunks = [b.run(x[lo:hi]) for lo, hi in ((0, 3), (3, 4), (4, 150), (150, 300))]
    np.testing.assert_array_equal(stepped, np.concatenate(chunks))
    assert stepped[20] == x[11:21].min() and stepped[2] == x[:3].min()


def test_a_wheel_in_the_air_in_a_curve_is_unloaded() -> None:
    """In the air the load cell reads the wheel's lateral inertia (here 4 m/s² in a curve:
    0.09 in mu units, above the gate); the gate looks at the force without it."""
    r = _lift_offs(synthetic_run(8, seconds=10.0, ice=(20.0, 21.0)), air_mu=0.0, ms=60)
    s = r["t"] - r["t"][0]
    curve = np.zeros(s.size)
    for t0 in (2.5, 3.5, 4.5, 5.5, 7.0):
        curve[(s > t0 - 0.25) & (s < t0 + 0.3)] = 4.0
    r["acc_lat"] = r["acc_lat"] + curve
    r["force"] = r["force"] - 20.0 * curve  # the inertia, in the air and on the road
    assert not _switch_ons(r)
    est = make_estimator("lms", Facts(), _calibration())
    est.lateral_gain = 0.0  # a gate blind to the inertia
    out = est.run(r["t"], r["force"], r["acc_vert"], r["acc_lat"], r["acc_long"])
    assert [sw for sw in out.decisions if sw.on]
