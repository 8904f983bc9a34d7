"""Position between fixes: offline interpolation and causal dead reckoning, with ages."""

from __future__ import annotations

import numpy as np
import pytest

from edge_agent.gps import DeadReckoner, Fix, FixTrack
from edge_agent.gps.geo import bearing_deg, destination, distance_m
from tests.edge_agent.conftest import T0

LAT0, LON0 = 45.2675, -93.7067  # near MnROAD, Albertville MN


def _straight_track(n: int = 10, speed: float = 15.0, course: float = 60.0) -> list[Fix]:
    """Fixes 1 s apart of a truck driving a straight line at constant speed."""
    fixes = []
    for k in range(n):
        lat, lon = destination(LAT0, LON0, course, speed * k)
        fixes.append(Fix(T0 + k, float(lat), float(lon), speed, course, 280.0 + k, 1, 9, 0.9))
    return fixes


def test_interpolation_lies_on_the_line_at_the_right_distance() -> None:
    track = FixTrack(_straight_track())
    p = track.at(T0 + 3.25)
    assert p is not None and p.method == "interpolated"
    d = distance_m(LAT0, LON0, p.lat, p.lon)
    np.testing.assert_allclose(d, 15.0 * 3.25, atol=0.01)
    np.testing.assert_allclose(bearing_deg(LAT0, LON0, p.lat, p.lon), 60.0, atol=0.01)
    assert p.age_s == pytest.approx(0.25) and p.fix_t == T0 + 3
    assert p.altitude_m == pytest.approx(283.25)
    assert p.speed_mps == pytest.approx(15.0)


def test_age_is_to_the_nearer_fix() -> None:
    track = FixTrack(_straight_track())
    p = track.at(T0 + 3.8)
    assert p is not None
    assert p.age_s == pytest.approx(0.2) and p.fix_t == T0 + 4


def test_exactly_at_a_fix() -> None:
    fixes = _straight_track()
    p = FixTrack(fixes).at(fixes[2].t)
    assert p is not None and p.method == "fix" and p.age_s == 0
    assert (p.lat, p.lon) == (fixes[2].lat, fixes[2].lon)


def test_no_position_before_the_first_fix_and_extrapolated_after_the_last() -> None:
    fixes = _straight_track(5)
    track = FixTrack(fixes, max_extrapolation_s=2.0)
    assert track.at(T0 - 0.1) is None
    after = track.at(fixes[-1].t + 1.5)
    assert after is not None and after.method == "extrapolated" and after.age_s == 1.5
    np.testing.assert_allclose(distance_m(LAT0, LON0, after.lat, after.lon), 15 * 5.5, atol=0.02)
    assert track.at(fixes[-1].t + 2.5) is None


def test_no_interpolation_across_an_outage() -> None:
    fixes = _straight_track(10)
    del fixes[3:8]  # 6 s between fixes 2 and 8
    track = FixTrack(fixes, max_gap_s=5.0, max_extrapolation_s=2.0)
    p = track.at(T0 + 3.0)
    assert p is not None and p.method == "extrapolated" and p.age_s == pytest.approx(1.0)
    assert track.at(T0 + 5.0) is None


def test_course_interpolates_the_short_way_round_north() -> None:
    f0 = Fix(T0, LAT0, LON0, 10.0, 350.0)
    f1 = Fix(T0 + 1, LAT0 + 1e-4, LON0, 10.0, 10.0)
    p = FixTrack([f0, f1]).at(T0 + 0.5)
    assert p is not None and p.course_deg == pytest.approx(0.0, abs=1e-9)


def test_at_many_agrees_with_at() -> None:
    fixes = _straight_track(10)
    del fixes[4:7]
    track = FixTrack(fixes, max_gap_s=2.0, max_extrapolation_s=1.5)
    ts = np.linspace(T0 - 1, T0 + 12, 500)
    arr = track.at_many(ts)
    for k, t in enumerate(ts):
        p = track.at(float(t))
        assert arr.valid[k] == (p is not None)
        if p is not None:
            np.testing.assert_allclose([arr.lat[k], arr.lon[k]], [p.lat, p.lon], atol=1e-12)
            assert arr.age_s[k] == pytest.approx(p.age_s)


def test_fixes_must_increase_in_time() -> None:
    fixes = _straight_track(3)
    with pytest.raises(ValueError, match="strictly increasing"):
        FixTrack([fixes[1], fixes[0]])


def test_dead_reckoning_is_causal_and_tracks_a_straight_drive() -> None:
    fixes = _straight_track(10)
    dr = DeadReckoner(max_age_s=3.0)
    assert dr.at(T0) is None
    dr.update(fixes[0])
    for k in range(1, 10):
        for frac in (0.0, 0.4, 0.9):
            t = T0 + k - 1 + frac
            p = dr.at(t)
            assert p is not None and p.fix_t == fixes[k - 1].t
            assert p.age_s == pytest.approx(frac)
            truth = destination(LAT0, LON0, 60.0, 15.0 * (k - 1 + frac))
            np.testing.assert_allclose(distance_m(p.lat, p.lon, *truth), 0.0, atol=0.01)
        dr.update(fixes[k])
    assert dr.at(fixes[-1].t + 3.5) is None
    assert dr.at(fixes[-1].t - 0.5) is None  # earlier than the last fix: not causal


def test_dead_reckoning_holds_a_fix_without_speed() -> None:
    dr = DeadReckoner()
    dr.update(Fix(T0, LAT0, LON0, None, None, 280.0, 1))
    p = dr.at(T0 + 0.7)
    assert p is not None and (p.lat, p.lon) == (LAT0, LON0) and p.age_s == pytest.approx(0.7)


def test_dead_reckoner_ignores_an_older_fix() -> None:
    fixes = _straight_track(3)
    dr = DeadReckoner()
    dr.update(fixes[2])
    dr.update(fixes[1])
    assert dr.last_fix == fixes[2]
