"""Grades from altitude against distance: receiver steps and standstill noise make none;
a real descent reads its grade. Curve and grade parameters agree with each other."""

from __future__ import annotations

import numpy as np
import pytest
from shapely import Point

from domain.vocabulary import SegmentKind
from server.services.route_geometry import (
    MIN_TRUCK_RADIUS_M,
    GeometryParams,
    auto_segments,
    remove_altitude_steps,
    route_from_track,
)
from tests.server.drives import CITY_LONG, Drive, Leg, drive


def _stepped_stop(step_m: float = 48.0, seed: int = 3) -> tuple[Drive, np.ndarray]:
    """Flat straight road, a 90 s stop in the middle (creeping at most 0.5 m/s) during
    which the receiver's altitude jumps by ``step_m`` and stays there."""
    d = drive([Leg(1200.0), Leg(1200.0, 0.1, stop_s=90.0)], seed=seed, alt_noise_m=2.0)
    stopped = np.flatnonzero(d.speed_mps < 0.6)
    z = d.z_m.copy()
    z[stopped[len(stopped) // 2] :] += step_m
    return d, z


def test_altitude_step_while_stopped_makes_no_grade() -> None:
    d, z = _stepped_stop()
    prof, segs = auto_segments(*d.lonlat(), z)
    assert [s for s in segs if s.kind == SegmentKind.GRADE] == []
    assert prof.grade_pct is not None and np.abs(prof.grade_pct).max() < 4.0


def test_a_slice_around_the_step_makes_no_grade_either() -> None:
    d, z = _stepped_stop()
    stopped = np.flatnonzero(d.speed_mps < 0.6)
    mid = stopped[len(stopped) // 2]
    cut = slice(max(0, mid - 125), mid + 125)  # 250 fixes around the step
    lon, lat = d.lonlat()
    prof, segs = auto_segments(lon[cut], lat[cut], z[cut])
    assert [s for s in segs if s.kind == SegmentKind.GRADE] == []
    if prof.grade_pct is not None:
        assert np.abs(prof.grade_pct).max() < 15.0


def test_short_slice_gets_no_grade_at_all() -> None:
    d, z = _stepped_stop()
    lon, lat = d.lonlat()
    prof, _ = auto_segments(lon[:12], lat[:12], z[:12])  # ~120 m: below the fitting distance
    assert prof.grade_pct is None


@pytest.mark.parametrize("seed", [1, 2, 3, 4])
def test_a_9_6_percent_descent_reads_9_6_within_1(seed: int) -> None:
    d = drive(
        [Leg(800.0), Leg(1000.0, 20.0, radius_m=400.0, grade_pct=-9.6), Leg(800.0, -20.0, 400.0)],
        seed=seed,
        alt_noise_m=2.0,
        cruise_mps=15.0,
    )
    _, segs = auto_segments(*d.lonlat(), d.z_m)
    (grade,) = [s for s in segs if s.kind == SegmentKind.GRADE]
    assert grade.params["grade_pct"] == pytest.approx(-9.6, abs=1.0)
    assert abs(float(grade.params["max_grade_pct"])) >= abs(float(grade.params["grade_pct"]))
    assert float(grade.params["max_grade_pct"]) < 0


def test_a_descent_with_a_step_in_it_still_reads_its_grade() -> None:
    d = drive([Leg(600.0), Leg(1200.0, 1.0, grade_pct=-9.6), Leg(600.0)], seed=6)
    z = d.z_m.copy()
    z[d.t_s > d.t_s[-1] / 2] -= 30.0  # the receiver loses 30 m mid-descent
    _, segs = auto_segments(*d.lonlat(), z)
    (grade,) = [s for s in segs if s.kind == SegmentKind.GRADE]
    assert grade.params["grade_pct"] == pytest.approx(-9.6, abs=1.0)


def test_step_removal_keeps_a_true_steep_grade() -> None:
    """A real 12 % ramp sampled every 5 m is no step: nothing is taken out."""
    s = np.arange(0.0, 2000.0, 5.0)
    z = 300 + 0.12 * np.clip(s - 500, 0, 1000)
    np.testing.assert_allclose(remove_altitude_steps(z, GeometryParams()), z)


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_segment_parameters_are_consistent_on_a_city_drive(seed: int) -> None:
    legs = [Leg(600.0, grade_pct=6.0), *CITY_LONG, Leg(600.0, 90.0, grade_pct=-7.0)]
    d = drive(legs, seed=seed, lot_after_m=2000.0, lot_radius_m=8.0)
    _, segs = auto_segments(*d.lonlat(), d.z_m)
    assert any(s.kind == SegmentKind.CURVE for s in segs)
    for seg in segs:
        p = seg.params
        if seg.kind == SegmentKind.CURVE:
            assert MIN_TRUCK_RADIUS_M <= float(p["min_radius_m"]) <= float(p["radius_m"]), p
        else:
            assert abs(float(p["max_grade_pct"])) >= abs(float(p["grade_pct"])), p
            assert np.sign(float(p["max_grade_pct"])) == np.sign(float(p["grade_pct"]))
            assert abs(float(p["grade_pct"])) <= 15.0


@pytest.mark.parametrize("laps", [1, 3])
@pytest.mark.parametrize("lot_radius_m", [6.0, 10.0, 15.0])
def test_a_parking_lot_loop_makes_no_curve(lot_radius_m: float, laps: int) -> None:
    """A straight road with loops through a lot at 600 m: the route from the run cuts them,
    and neither its fixes nor the whole track give a curve segment (the old code made a
    15.6 m curve with a min_radius_m of 323 m from three 15 m laps)."""
    d = drive([Leg(1200.0)], seed=2, lot_after_m=600.0, lot_radius_m=lot_radius_m, lot_laps=laps)
    lon, lat = d.lonlat()
    keep = route_from_track(lon, lat).keep
    road = d.road
    on_road = [road.distance(Point(d.x_true_m[i], d.y_true_m[i])) < 5.0 for i in keep]
    assert all(on_road)  # no kept fix is inside the lot (a loop fix at the exit is on the road)
    for lo, la in ((lon[keep], lat[keep]), (lon, lat)):
        _, segs = auto_segments(lo, la)
        assert [s.params for s in segs if s.kind == SegmentKind.CURVE] == []
