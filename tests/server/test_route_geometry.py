"""Curvature and grade from GPS tracks of known geometry (report §3.6 automatic segments)."""

from __future__ import annotations

import numpy as np
import pytest

from domain.vocabulary import SegmentKind
from server.services.route_geometry import (
    GeometryParams,
    LocalProjection,
    auto_segments,
    fit_circle_radius,
    profile_track,
)

PROJ = LocalProjection(-93.2, 45.0)
SPACING_M = 12.0  # 1 Hz fixes at 43 km/h


def curve_track(radius_m: float, turn_rad: float = np.pi / 2) -> np.ndarray:
    """600 m east, a left arc of ``radius_m`` turning ``turn_rad``, 600 m straight on."""
    pts = [(x, 0.0) for x in np.arange(0.0, 600.0, SPACING_M)]
    pts += [
        (600 + radius_m * np.sin(a), radius_m * (1 - np.cos(a)))
        for a in np.arange(0.0, turn_rad, SPACING_M / radius_m)
    ]
    ex, ey = 600 + radius_m * np.sin(turn_rad), radius_m * (1 - np.cos(turn_rad))
    pts += [
        (ex + v * np.cos(turn_rad), ey + v * np.sin(turn_rad))
        for v in np.arange(0.0, 600.0, SPACING_M)
    ]
    return np.asarray(pts)


def hill_track(grade_pct: float, length_m: float) -> tuple[np.ndarray, np.ndarray]:
    """Straight east: 1000 m flat, ``length_m`` at ``grade_pct``, 1000 m flat."""
    x = np.arange(0.0, length_m + 2000.0, 10.0)
    z = 250.0 + np.clip(x - 1000.0, 0.0, length_m) * grade_pct / 100
    return x, z


def lonlat(xy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    return PROJ.inverse(xy[:, 0], xy[:, 1])


def test_local_projection_round_trips_and_is_metric() -> None:
    lon, lat = PROJ.inverse([0.0, 1000.0], [0.0, 0.0])
    x, y = PROJ.forward(lon, lat)
    np.testing.assert_allclose(x, [0.0, 1000.0], atol=1e-6)
    np.testing.assert_allclose(lon[0], -93.2, atol=1e-9)
    assert lon[1] > lon[0]  # east is +x


def test_arc_of_200_m_is_one_left_curve_with_radius_within_5_percent() -> None:
    _, segs = auto_segments(*lonlat(curve_track(200.0)))
    assert [s.kind for s in segs] == [SegmentKind.CURVE]
    (curve,) = segs
    assert curve.params["direction"] == "left"
    np.testing.assert_allclose(curve.params["radius_m"], 200.0, rtol=0.05)
    # the segment covers the arc (600 .. 914 m) and not much more
    assert curve.start_m <= 610 and curve.end_m >= 900
    assert curve.start_m >= 540 and curve.end_m <= 975


def test_arc_under_3_m_gps_noise_is_still_one_curve_near_200_m() -> None:
    rng = np.random.default_rng(7)
    track = curve_track(200.0)
    _, segs = auto_segments(*lonlat(track + rng.normal(0.0, 3.0, track.shape)))
    assert [s.kind for s in segs] == [SegmentKind.CURVE]
    # white 3 m noise per 12 m fix limits the fit to about ±5 %; allow 10 %
    np.testing.assert_allclose(segs[0].params["radius_m"], 200.0, rtol=0.10)


def test_right_turn_is_marked_right() -> None:
    track = curve_track(150.0)
    track[:, 1] *= -1  # mirror: the same arc turning right
    _, segs = auto_segments(*lonlat(track))
    assert [s.params["direction"] for s in segs] == ["right"]
    np.testing.assert_allclose(segs[0].params["radius_m"], 150.0, rtol=0.05)


def test_gentle_curve_above_the_radius_threshold_is_no_segment() -> None:
    _, segs = auto_segments(*lonlat(curve_track(800.0, turn_rad=0.6)))
    assert segs == []
    _, segs = auto_segments(
        *lonlat(curve_track(800.0, turn_rad=0.6)), params=GeometryParams(curve_radius_max_m=1000)
    )
    assert [s.kind for s in segs] == [SegmentKind.CURVE]


def test_six_percent_grade_found_within_half_a_point() -> None:
    x, z = hill_track(6.0, 1200.0)
    prof, segs = auto_segments(*PROJ.inverse(x, 0 * x), z)
    assert [s.kind for s in segs] == [SegmentKind.GRADE]
    np.testing.assert_allclose(segs[0].params["grade_pct"], 6.0, atol=0.5)
    assert prof.grade_pct is not None
    assert 950 <= segs[0].start_m <= 1100 and 2100 <= segs[0].end_m <= 2250


def test_six_percent_grade_under_gps_and_altitude_noise() -> None:
    rng = np.random.default_rng(11)
    x, z = hill_track(6.0, 1200.0)
    xy = np.column_stack([x, 0 * x]) + rng.normal(0.0, 3.0, (x.size, 2))
    _, segs = auto_segments(*lonlat(xy), z + rng.normal(0.0, 5.0, z.size))
    assert [s.kind for s in segs] == [SegmentKind.GRADE]
    np.testing.assert_allclose(segs[0].params["grade_pct"], 6.0, atol=0.5)


def test_downhill_grade_is_negative() -> None:
    x, z = hill_track(-7.0, 600.0)
    _, segs = auto_segments(*PROJ.inverse(x, 0 * x), z)
    assert len(segs) == 1 and segs[0].params["grade_pct"] < 0
    np.testing.assert_allclose(segs[0].params["grade_pct"], -7.0, atol=0.5)


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_noise_invents_no_curves_or_grades_on_a_flat_straight_road(seed: int) -> None:
    rng = np.random.default_rng(seed)
    x = np.arange(0.0, 8000.0, SPACING_M)
    xy = np.column_stack([x, 0 * x]) + rng.normal(0.0, 3.0, (x.size, 2))
    alt = 300.0 + rng.normal(0.0, 5.0, x.size)
    prof, segs = auto_segments(*lonlat(xy), alt)
    assert segs == []
    np.testing.assert_allclose(prof.length_m, 8000.0, rtol=0.01)  # noise does not inflate s


def test_a_straight_road_gets_no_curve_and_zero_curvature() -> None:
    x = np.arange(0.0, 3000.0, SPACING_M)
    prof, segs = auto_segments(*PROJ.inverse(x, 0.5 * x))
    assert segs == []
    np.testing.assert_allclose(prof.curvature_per_m, 0.0, atol=1e-5)


def test_standing_still_jitter_is_thinned_out() -> None:
    rng = np.random.default_rng(5)
    x = np.arange(0.0, 2000.0, SPACING_M)
    xy = np.column_stack([x, 0 * x])
    stop = np.full((60, 2), [1000.0, 0.0]) + rng.normal(0.0, 0.5, (60, 2))  # a minute at a stop
    track = np.concatenate([xy[x < 1000], stop, xy[x >= 1000]])
    _, segs = auto_segments(*lonlat(track))
    assert segs == []


def test_circle_fit_recovers_radius() -> None:
    a = np.linspace(0, 1.0, 30)
    np.testing.assert_allclose(fit_circle_radius(5 + 75 * np.cos(a), -3 + 75 * np.sin(a)), 75.0)


def test_bad_tracks_are_named() -> None:
    with pytest.raises(ValueError, match="at least 3"):
        profile_track([-93.0, -93.0], [45.0, 45.0])
    with pytest.raises(ValueError, match=r"lat\[1\] is not a finite"):
        profile_track([-93.0, -93.001, -93.002], [45.0, float("nan"), 45.0])
    with pytest.raises(ValueError, match="alt must have"):
        profile_track([-93.0, -93.01, -93.02], [45.0, 45.0, 45.0], [1.0])
    with pytest.raises(ValueError, match="step_m must be > 0"):
        GeometryParams(step_m=0)
