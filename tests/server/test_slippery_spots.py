"""Slippery spots along a run and their treatment from where material landed (§3.1, §3.3)."""

from __future__ import annotations

import numpy as np
import pytest

from server.services.route_geometry import LocalProjection
from server.services.slippery_spots import (
    TreatmentStatus,
    coverage,
    find_stretches,
    landed_intervals_m,
    on_intervals_from_events,
    on_intervals_from_flags,
    run_distance_m,
    treated_mask,
)

SPEED_MPS = 10.0
RATE_HZ = 10.0


def seeded_run(seed: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """t, s, μ at 10 Hz and 10 m/s over 1 km; ice (μ 0.2) from 300 m to 375 m."""
    rng = np.random.default_rng(seed)
    t = np.arange(0.0, 100.0, 1 / RATE_HZ)
    s = SPEED_MPS * t
    mu = np.where((s >= 300) & (s < 375), 0.2, 0.8) + rng.normal(0.0, 0.03, t.size)
    return t, s, mu


def test_a_seeded_stretch_of_ice_is_one_spot_of_the_right_length() -> None:
    _, s, mu = seeded_run(3)
    (spot,) = find_stretches(s, mu, 0.4)
    np.testing.assert_allclose([spot.start_m, spot.end_m], [300.0, 375.0], atol=1.0)
    np.testing.assert_allclose(spot.length_m, 75.0, atol=1.0)
    assert spot.min_mu < 0.3


def test_ends_are_interpolated_where_mu_crosses_the_threshold() -> None:
    s = np.array([0.0, 10, 20, 30, 40])
    mu = np.array([0.8, 0.6, 0.2, 0.2, 0.5])
    (spot,) = find_stretches(s, mu, 0.4)
    np.testing.assert_allclose([spot.start_m, spot.end_m], [15.0, 36.6667], atol=1e-3)


def test_one_noisy_sample_does_not_split_and_far_spots_stay_apart() -> None:
    s = np.arange(0.0, 100.0, 1.0)
    mu = np.full(s.size, 0.8)
    mu[10:30] = 0.2
    mu[20] = 0.5  # one sample above the threshold inside the ice
    mu[60:70] = 0.3
    spots = find_stretches(s, mu, 0.4, merge_gap_m=5.0)
    assert len(spots) == 2
    np.testing.assert_allclose(spots[0].length_m, 20.0, atol=1.0)
    assert len(find_stretches(s, mu, 0.4, merge_gap_m=0.0)) == 3


def test_a_gap_in_the_data_splits_a_spot() -> None:
    s = np.array([0.0, 1, 2, 3, 400, 401, 402])
    mu = np.array([0.8, 0.2, 0.2, 0.2, 0.2, 0.2, 0.8])
    spots = find_stretches(s, mu, 0.4, max_sample_gap_m=100.0)
    assert len(spots) == 2
    assert spots[0].end_m == 3.0 and spots[1].start_m == 400.0


def test_zero_delay_speed_covers_the_spot_fully() -> None:
    """v · delay = wheel-to-applicator distance: material lands from the spot's start."""
    t, s, mu = seeded_run(4)
    (spot,) = find_stretches(s, mu, 0.4)
    on = on_intervals_from_flags(t, mu < 0.4)
    landed = landed_intervals_m(t, s, on, wheel_to_applicator_m=6.0, delay_s=0.6)
    cov = coverage(spot.start_m, spot.end_m, landed)
    assert cov.status is TreatmentStatus.FULLY
    assert cov.untreated_m <= 0.5


def test_a_long_delay_leaves_the_first_metres_untreated() -> None:
    t, s, mu = seeded_run(5)
    (spot,) = find_stretches(s, mu, 0.4)
    on = on_intervals_from_flags(t, mu < 0.4)
    # 2.1 s delay at 10 m/s = 21 m, minus the 6 m the applicator trails: 15 m untreated
    landed = landed_intervals_m(t, s, on, wheel_to_applicator_m=6.0, delay_s=2.1)
    cov = coverage(spot.start_m, spot.end_m, landed)
    assert cov.status is TreatmentStatus.PARTLY
    np.testing.assert_allclose(cov.untreated_m, 15.0, atol=1.0)
    np.testing.assert_allclose(cov.untreated[0][0], spot.start_m, atol=1e-9)


def test_applicator_on_for_half_the_spot_is_partly_with_half_untreated() -> None:
    t, s, _ = seeded_run(6)
    events = [(30.0, True), (33.75, False)]  # wheel at 300 m .. 337.5 m
    on = on_intervals_from_events(events, t_end_s=t[-1])
    landed = landed_intervals_m(t, s, on, wheel_to_applicator_m=0.0, delay_s=0.0)
    cov = coverage(300.0, 375.0, landed)
    assert cov.status is TreatmentStatus.PARTLY
    np.testing.assert_allclose([cov.treated_m, cov.untreated_m], [37.5, 37.5], atol=1e-6)
    assert cov.untreated == ((337.5, 375.0),)


def test_no_material_is_not_treated_and_material_elsewhere_does_not_count() -> None:
    cov = coverage(100.0, 150.0, [(0.0, 90.0), (160.0, 200.0)])
    assert cov.status is TreatmentStatus.NOT and cov.untreated_m == 50.0
    assert coverage(100.0, 150.0, []).status is TreatmentStatus.NOT


def test_events_flags_and_masks() -> None:
    assert on_intervals_from_events([(5, True), (3, True), (9, False), (12, True)], 20) == [
        (3, 9),
        (12, 20),
    ]
    assert on_intervals_from_flags([0, 1, 2, 3, 4], [0, 1, 1, 0, 1]) == [(1, 3), (4, 4)]
    mask = treated_mask([0, 5, 10, 15], [(4, 11)])
    assert mask.tolist() == [False, True, True, False]
    with pytest.raises(ValueError, match="must be >= 0"):
        landed_intervals_m([0, 1], [0, 1], [], wheel_to_applicator_m=-1, delay_s=0)


def test_run_distance_is_geodesic_metres() -> None:
    proj = LocalProjection(-93.2, 45.0)
    lon, lat = proj.inverse([0.0, 300.0, 300.0], [0.0, 0.0, 400.0])
    np.testing.assert_allclose(run_distance_m(lon, lat), [0.0, 300.0, 700.0], rtol=1e-4)


def test_unordered_distances_are_refused_with_the_index() -> None:
    with pytest.raises(ValueError, match=r"s_m\[2\] decreases"):
        find_stretches([0.0, 2.0, 1.0], [0.1, 0.1, 0.1])
