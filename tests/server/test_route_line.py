"""Route lines made from recorded 1 Hz drives follow the road: corners, stops, loops."""

from __future__ import annotations

import numpy as np
import pytest
from shapely import LineString, Point

from server.services.route_geometry import (
    LineParams,
    cut_loops,
    jitter_m,
    route_from_track,
    route_line_xy,
)
from tests.server.drives import CITY, CITY_LONG, PROJ, Drive, Leg, drive


def _line(d: Drive) -> LineString:
    x, y, _ = route_line_xy(d.x_m, d.y_m)
    return LineString(np.column_stack([x, y]))


def _off_m(line: LineString, d: Drive) -> np.ndarray:
    return np.asarray([line.distance(Point(a, b)) for a, b in zip(d.x_m, d.y_m, strict=True)])


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_city_drive_with_stops_is_within_1_percent_and_2_percent_off(seed: int) -> None:
    d = drive(CITY, seed=seed)
    line = _line(d)
    assert abs(line.length / d.road_driven.length - 1) < 0.01
    off = _off_m(line, d)
    assert np.mean(off[d.moving] > 10.0) <= 0.02
    # the line lies on the road within the GPS bias (σ 2.5 m a side) everywhere
    assert line.hausdorff_distance(d.road_driven) < 15.0


@pytest.mark.parametrize("lot_after_m", [1500.0, 5000.0])
def test_parking_lot_loop_is_cut_and_the_rest_stays_on_the_road(lot_after_m: float) -> None:
    d = drive(CITY_LONG, seed=5, lot_after_m=lot_after_m)
    line = _line(d)
    assert abs(line.length / d.road_driven.length - 1) < 0.01  # the 94 m loop is gone
    off = _off_m(line, d)
    assert np.mean(off[d.moving] > 10.0) <= 0.02
    assert np.all(off[d.moving & ~d.in_loop] < 10.0)
    assert off[d.in_loop].max() > 20.0  # the loop's far side: not on the line


def test_a_sharp_city_corner_is_kept() -> None:
    """A 90° turn of 12 m radius, no noise: the line passes within 2 m of the arc's middle."""
    d = drive([Leg(200.0), Leg(200.0, 90.0, radius_m=12.0)], bias_m=0.0, jitter_m=0.0)
    line = _line(d)
    apex = Point(200.0 + 12 * np.sin(np.pi / 4), 12 * (1 - np.cos(np.pi / 4)))
    assert line.distance(apex) < 2.0
    assert abs(line.length / d.road_driven.length - 1) < 0.005


def test_standstill_jitter_adds_no_length() -> None:
    rng = np.random.default_rng(3)
    x = np.concatenate(
        [np.arange(0, 300, 10.0), 300 + rng.normal(0, 1.5, 120), 300 + np.arange(10, 300, 10.0)]
    )
    y = np.concatenate([np.zeros(30), rng.normal(0, 1.5, 120), np.zeros(29)])
    lx, ly, keep = route_line_xy(x, y)
    assert LineString(np.column_stack([lx, ly])).length == pytest.approx(590.0, abs=3.0)
    assert keep.size < 70


def test_out_and_back_is_kept_a_loop_is_cut() -> None:
    """Driving a dead end and back (heading reversed) is road; a turning circle is not."""
    out = np.arange(0.0, 500.0, 10.0)
    x = np.concatenate([out, out[::-1]])
    y = np.concatenate([np.zeros(out.size), np.full(out.size, 4.0)])
    assert cut_loops(x, y, LineParams()).size == x.size
    a = np.linspace(0, 2 * np.pi, 20, endpoint=False)
    x2 = np.concatenate(
        [np.arange(0.0, 100.0, 5.0), 100 + 12 * np.sin(a), np.arange(100.0, 200.0, 5.0)]
    )
    y2 = np.concatenate([np.zeros(20), 12 - 12 * np.cos(a), np.zeros(20)])
    kept = cut_loops(x2, y2, LineParams())
    assert np.all(y2[kept] < 5.0)


def test_jitter_estimate() -> None:
    rng = np.random.default_rng(2)
    x = np.arange(0, 2000, 8.0)
    assert jitter_m(x + rng.normal(0, 2, x.size), rng.normal(0, 2, x.size)) == pytest.approx(
        2.0, rel=0.2
    )


def test_route_from_track_in_lon_lat_with_median_altitude() -> None:
    d = drive(CITY, seed=4)
    lon, lat = d.lonlat()
    z = 300.0 + 0 * d.z_m
    z[50] = 400.0  # one wild GGA altitude
    track = route_from_track(lon, lat, z)
    coords = np.asarray(track.coords)
    assert coords.shape[1] == 3 and np.all(np.abs(coords[:, 2] - 300.0) < 1e-6)
    x, y = PROJ.forward(coords[:, 0], coords[:, 1])
    assert abs(LineString(np.column_stack([x, y])).length / d.road_driven.length - 1) < 0.01
    with pytest.raises(ValueError, match="at least 2"):
        route_from_track([lon[0]] * 5, [lat[0]] * 5)
