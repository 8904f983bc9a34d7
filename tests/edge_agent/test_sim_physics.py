"""The simulator's physics against what the report describes (chapter 2)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.signal import butter, sosfiltfilt, welch

from frictionlab.plot import lag_correlation
from frictionlab.sim import MPH, SimResult, simulate
from frictionlab.sim.dynamics import relax
from frictionlab.sim.truck import TruckParams
from tests.edge_agent.conftest import make_scenario

RATE = 250.0


def _band(x: np.ndarray, lo: float, hi: float) -> np.ndarray:
    return sosfiltfilt(butter(2, (lo, hi), btype="bandpass", fs=RATE, output="sos"), x)


def _steady(result: SimResult, lo_m: float, hi_m: float) -> np.ndarray:
    """Recorded samples with the wheel between two distances."""
    d = result.truth.distance_m[result.truth.recorded]
    return (d >= lo_m) & (d < hi_m)


# -- eq. 2.2: F_lat = μ Fz ------------------------------------------------------------------
def test_lateral_force_over_load_is_mu_on_a_smooth_road() -> None:
    surfaces = [
        {"name": "wet_asphalt", "start_m": 100, "end_m": 160, "transition_m": 2},
        {"name": "hard_ice", "start_m": 160, "end_m": 230, "transition_m": 2},
    ]
    r = simulate(make_scenario(roughness=0.0, surfaces=surfaces, truck={"loadcell_noise_n": 0}))
    tr = r.truth
    np.testing.assert_allclose(tr.fz_n, 900.0, atol=1e-6)  # no roughness: the static load
    for lo, hi, mu in ((20, 95, 0.85), (105, 155, 0.70), (170, 225, 0.15), (240, 295, 0.85)):
        sel = _steady(r, lo, hi)
        ratio = -r.sensors.force_lat_n[sel] / 900.0  # loadcell_sign = -1 by default
        np.testing.assert_allclose(ratio, mu, atol=2e-3)
        np.testing.assert_allclose(tr.mu_true[(tr.distance_m >= lo) & (tr.distance_m < hi)], mu)


def test_lateral_force_follows_mu_times_dynamic_load_on_a_rough_road() -> None:
    r = simulate(make_scenario(roughness="B", length_m=400, truck={"load_sensitivity": 0.0}))
    tr = r.truth
    sel = tr.distance_m > 20
    assert tr.fz_n[sel].std() > 50.0  # the vertical load really varies
    # the mean load is the static load: the servo holds it
    assert tr.fz_n[sel].mean() == pytest.approx(900.0, rel=0.01)
    # mean of F over mean of Fz is μ (the relaxation only delays, it does not scale)
    np.testing.assert_allclose(tr.force_lat_n[sel].mean() / tr.fz_n[sel].mean(), 0.85, rtol=5e-3)


def test_mu_ramps_over_the_transition_length() -> None:
    surfaces = [{"name": "hard_ice", "start_m": 100, "end_m": 200, "transition_m": 10}]
    tr = simulate(make_scenario(roughness=0.0, surfaces=surfaces)).truth
    for d, mu in ((99.0, 0.85), (102.5, 0.85 - 0.25 * 0.7), (105.0, 0.5), (110.5, 0.15)):
        k = int(np.argmin(np.abs(tr.distance_m - d)))
        assert tr.mu_true[k] == pytest.approx(mu, abs=0.01), d
    assert tr.surface[int(np.argmin(np.abs(tr.distance_m - 150)))] == "hard_ice"
    assert tr.surface[int(np.argmin(np.abs(tr.distance_m - 50)))] == "dry_asphalt"


def test_relaxation_length_lags_the_force_in_distance() -> None:
    fs, v, sigma = 1000.0, 10.0, 0.2
    target = np.r_[np.zeros(1000), np.ones(1000)]
    y = relax(target, np.full(target.size, v), fs, sigma)
    k63 = int(np.argmax(y >= 1 - np.exp(-1))) - 1000  # samples after the step
    assert k63 / fs * v == pytest.approx(sigma, abs=0.011)
    still = relax(target, np.zeros(target.size), fs, sigma)
    assert np.all(still == 0.0)  # a standing tyre holds its force


# -- Figure 2.5: the two noise bands ---------------------------------------------------------
def test_force_spectrum_has_a_body_band_and_a_wheel_hop_band() -> None:
    r = simulate(make_scenario(length_m=1500, mph=30))
    f, p = welch(r.sensors.force_lat_n - r.sensors.force_lat_n.mean(), fs=RATE, nperseg=2048)

    def level(lo: float, hi: float) -> float:
        return float(p[(f >= lo) & (f <= hi)].mean())

    body, valley, hop, high = level(1.0, 2.0), level(3.5, 5.0), level(8.5, 11.5), level(25, 40)
    assert body > 5 * valley and hop > 2 * valley and hop > 10 * high
    f_hop = f[(f > 6) & (f < 15)][np.argmax(p[(f > 6) & (f < 15)])]
    assert 8.5 <= f_hop <= 11.5
    assert TruckParams().wheel_hop_hz == pytest.approx(10.0, abs=0.3)


# -- Figure 2.10: the accelerometer leads the force ---------------------------------------
@pytest.mark.parametrize("mph", [20, 30, 40])
def test_vertical_accelerometer_leads_the_load_cell_by_a_few_samples(mph: float) -> None:
    r = simulate(make_scenario(length_m=600, mph=mph))
    u = _band(r.sensors.acc_vert_ms2, 0.5, 10.0)
    d = _band(r.sensors.force_lat_n, 0.5, 10.0)
    lags, cc = lag_correlation(u, d)
    best = int(lags[np.argmax(np.abs(cc))])
    assert 2 <= best <= 8, best
    assert np.abs(cc).max() > 0.5


# -- §2.11: noise grows with speed -------------------------------------------------------------
def test_force_noise_grows_with_speed_on_the_same_road() -> None:
    stds = []
    for mph in (20, 30, 40):
        r = simulate(make_scenario(length_m=800, mph=mph))
        sel = _steady(r, 20, 780)
        stds.append(float(_band(r.sensors.force_lat_n, 0.3, 30.0)[sel].std()))
    assert stds[0] < stds[1] < stds[2], stds
    assert stds[2] > 1.2 * stds[0]


# -- §2.12 a: longitudinal acceleration does not reach the load cell -----------------------
def test_braking_and_accelerating_leave_the_force_alone() -> None:
    speed = {"unit": "mph", "by_time": [[0, 30], [5, 30], [15, 5], [20, 5], [30, 30], [36, 30]]}
    r = simulate(make_scenario(roughness=0.0, length_m=600, speed=speed))
    tr = r.truth
    moving = tr.speed_mps > 2.0
    accel = moving & (np.abs(tr.a_long_ms2) > 1.0)
    cruise = moving & (np.abs(tr.a_long_ms2) < 0.05)
    assert accel.sum() > 1000 and cruise.sum() > 1000
    f = r.sensors.force_lat_n
    assert f[accel].mean() == pytest.approx(f[cruise].mean(), rel=2e-3)
    assert f[accel].std() < 5.0  # sensor noise only
    # the longitudinal accelerometer does see it
    braking = tr.a_long_ms2 < -1.0
    assert r.sensors.acc_long_ms2[braking].mean() == pytest.approx(
        tr.a_long_ms2[braking].mean(), abs=0.05
    )
    assert tr.a_long_ms2[braking].mean() < -1.05


def test_standing_start_builds_the_force_within_a_metre() -> None:
    speed = {"unit": "mph", "by_time": [[0, 0], [2, 0], [12, 30], [14, 30]]}
    r = simulate(make_scenario(roughness=0.0, speed=speed, truck={"loadcell_noise_n": 0}))
    tr = r.truth
    standing = tr.t - tr.t[0] < 1.0
    assert abs(r.sensors.force_lat_n[standing]).max() < 1e-6  # no slip, no force
    after = tr.distance_m > 1.0
    np.testing.assert_allclose(-r.sensors.force_lat_n[after] / 900, 0.85, atol=0.01)


# -- §2.12 b: steering adds the wheel assembly's inertia -------------------------------------
@pytest.mark.parametrize("lat_sign", [1, -1])
def test_weaving_adds_m_times_a_lat_which_the_lateral_accelerometer_sees(lat_sign: int) -> None:
    weave = [{"start_m": 30, "end_m": 380, "amplitude_ms2": 2.5, "period_s": 3.0}]
    truck = {"accel_lat_sign": lat_sign, "loadcell_sign": 1}
    r = simulate(make_scenario(roughness=0.0, length_m=400, mph=25, weave=weave, truck=truck))
    s = r.sensors
    slope = np.polyfit(s.acc_lat_ms2, s.force_lat_n, 1)[0]
    assert slope == pytest.approx(-40.0 * lat_sign, rel=0.03)  # lateral_mass_kg = 40
    assert s.acc_lat_ms2.std() == pytest.approx(2.5 / np.sqrt(2), rel=0.15)
    # the vertical accelerometer is not much affected
    assert abs(np.corrcoef(s.acc_vert_ms2, s.acc_lat_ms2)[0, 1]) < 0.1


def test_curves_give_v_squared_kappa() -> None:
    road = {
        "points": [[45.0, -93.0, 280.0], [45.0, -92.99, 280.0], [45.006, -92.99, 280.0]],
        "roughness_gd0": 0.0,
        "curve_smoothing_m": 25.0,
    }
    r = simulate(make_scenario(road=road, speed={"mph": 25, "max_lat_accel_ms2": 2.0}))
    tr = r.truth
    assert 1.5 < tr.a_lat_ms2.max() <= 2.05  # a left-hand curve, speed limited to 2 m/s²
    assert tr.speed_mps.min() < 25 * MPH - 1.0


# -- §2.13: lift-off lowers the mean force -------------------------------------------------
def test_load_variance_lowers_the_mean_lateral_force() -> None:
    """The mean-variance relation the BQMF exploits: rougher road, less mean force."""
    means, lifts = [], []
    for cls in ("A", "C", "E"):
        r = simulate(make_scenario(roughness=cls, mph=45, length_m=600))
        sel = r.truth.distance_m > 20
        assert r.truth.fz_n[sel].mean() == pytest.approx(900.0, rel=0.02)  # load is conserved
        means.append(float(r.truth.force_lat_n[sel].mean()))
        lifts.append(r.summary["lift_off_fraction"])
    assert means[0] > means[1] > means[2]
    assert means[2] < 0.95 * means[0]
    assert lifts[0] == 0.0 and lifts[2] > 0.01


def test_the_wheel_in_the_air_has_no_load_and_no_lateral_force() -> None:
    r = simulate(make_scenario(roughness="E", mph=45, length_m=300, truck={"loadcell_delay_s": 0}))
    tr = r.truth
    air = tr.fz_n == 0.0
    assert air.any()
    np.testing.assert_allclose(tr.force_lat_n[air], 0.0, atol=1e-6)


# -- the truck's variations ------------------------------------------------------------------
def test_mounting_offset_gain_and_meta_load_error() -> None:
    truck = {
        "loadcell_sign": 1,
        "loadcell_offset_n": 40.0,
        "loadcell_gain_error": 0.05,
        "loadcell_noise_n": 0.0,
        "meta_load_error": 0.03,
    }
    r = simulate(make_scenario(roughness=0.0, truck=truck))
    np.testing.assert_allclose(r.sensors.force_lat_n[200:], 0.85 * 900 * 1.05 + 40, rtol=1e-3)
    assert r.meta.vertical_load_n == pytest.approx(927.0)
    assert r.summary["true_vertical_load_n"] == 900.0


def test_accelerometer_body_coupling_sets_how_much_body_motion_it_sees() -> None:
    low = simulate(make_scenario(truck={"accel_body_coupling": 0.0}, length_m=600))
    high = simulate(make_scenario(truck={"accel_body_coupling": 0.8}, length_m=600))

    def share(r: SimResult) -> float:
        a = r.sensors.acc_vert_ms2
        return float(_band(a, 1.0, 2.5).std() / _band(a, 7.0, 14.0).std())

    assert share(high) > 3 * share(low)


def test_grade_shows_on_the_longitudinal_accelerometer() -> None:
    road = {"points": [[45.0, -93.0, 280.0], [45.0, -92.98, 320.0]], "roughness_gd0": 0.0}
    r = simulate(make_scenario(road=road, mph=30))  # ~1.57 km rising 40 m: 2.5 %
    mid = _steady(r, 300, 1200)
    assert r.sensors.acc_long_ms2[mid].mean() == pytest.approx(9.81 * 40 / 1572, rel=0.05)


def test_same_seed_same_run_other_seed_other_road() -> None:
    a, b = simulate(make_scenario(seed=5)), simulate(make_scenario(seed=5))
    c = simulate(make_scenario(seed=6))
    np.testing.assert_array_equal(a.sensors.force_lat_n, b.sensors.force_lat_n)
    assert a.sentences == b.sentences
    assert not np.allclose(a.truth.fz_n, c.truth.fz_n)


def test_skid_pad_speeds_share_one_road() -> None:
    """Same seed, other speed: the vertical load as a function of distance has the same shape."""
    slow, fast = simulate(make_scenario(mph=20)), simulate(make_scenario(mph=22))
    grid = np.linspace(50, 250, 2000)
    fz_slow = np.interp(grid, slow.truth.distance_m, slow.truth.fz_n)
    fz_fast = np.interp(grid, fast.truth.distance_m, fast.truth.fz_n)
    assert np.corrcoef(fz_slow, fz_fast)[0, 1] > 0.8
