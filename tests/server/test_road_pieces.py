"""Routes are cut into equal road pieces of at most 50 m."""

from __future__ import annotations

import numpy as np
import pytest

from server.services.road_pieces import cut_into_pieces, line_length_m, sub_line
from server.services.route_geometry import LocalProjection

PROJ = LocalProjection(-93.2, 45.0)


def _line(xy: list[tuple[float, float]]) -> list[tuple[float, float]]:
    arr = np.asarray(xy, dtype=float)
    lon, lat = PROJ.inverse(arr[:, 0], arr[:, 1])
    return list(zip(lon.tolist(), lat.tolist(), strict=True))


def test_an_l_shaped_route_is_cut_into_equal_pieces_of_at_most_50_m() -> None:
    line = _line([(0, 0), (300, 0), (300, 130)])  # 430 m
    pieces = cut_into_pieces(line)
    assert len(pieces) == 9  # ceil(430 / 50)
    lengths = [p.length_m for p in pieces]
    np.testing.assert_allclose(lengths, 430 / 9, rtol=1e-3)
    assert max(lengths) <= 50.0
    assert [p.seq for p in pieces] == list(range(9))
    np.testing.assert_allclose(pieces[-1].end_m, 430.0, rtol=1e-4)
    # pieces join end to start, and each piece measures its own length
    for a, b in zip(pieces, pieces[1:], strict=False):
        np.testing.assert_allclose(a.coords[-1], b.coords[0], atol=1e-9)
    np.testing.assert_allclose([line_length_m(p.coords) for p in pieces], lengths, rtol=1e-3)
    # the piece over the corner keeps the corner vertex
    corner = next(p for p in pieces if p.start_m < 300 < p.end_m)
    assert len(corner.coords) == 3


def test_a_short_route_is_one_piece_and_an_exact_multiple_has_no_sliver() -> None:
    assert len(cut_into_pieces(_line([(0, 0), (20, 0)]))) == 1
    pieces = cut_into_pieces(_line([(0, 0), (100, 0)]))
    assert len(pieces) == 2
    np.testing.assert_allclose([p.length_m for p in pieces], [50, 50], rtol=1e-4)


def test_sub_line_and_bad_lines() -> None:
    line = _line([(0, 0), (300, 0)])
    part = sub_line(line, 100, 160)
    np.testing.assert_allclose(line_length_m(part), 60.0, rtol=1e-4)
    with pytest.raises(ValueError, match="at least 2 points"):
        cut_into_pieces(line[:1])
    with pytest.raises(ValueError, match="zero length"):
        cut_into_pieces([line[0], line[0]])
    with pytest.raises(ValueError, match="max_length_m"):
        cut_into_pieces(line, 0)
    assert "LINESTRING(" in cut_into_pieces(line)[0].wkt()


def test_observations_snap_to_the_nearest_piece_of_each_route_within_tolerance() -> None:
    from shapely import LineString

    from server.services.map_refresh import snap_to_pieces

    # route 1: two pieces east along y=0; route 2: one piece along y=8 over the first
    geoms = np.asarray(
        [
            LineString([(0, 0), (50, 0)]),
            LineString([(50, 0), (100, 0)]),
            LineString([(0, 8), (50, 8)]),
        ],
        dtype=object,
    )
    routes = np.asarray([1, 1, 2])
    x = np.asarray([10.0, 70.0, 49.0, 10.0])
    y = np.asarray([1.0, -2.0, 0.0, 40.0])  # the last is 32 m off every route
    obs, piece = snap_to_pieces(x, y, geoms, routes, 15.0)
    pairs = sorted(zip(obs.tolist(), piece.tolist(), strict=True))
    assert pairs == [(0, 0), (0, 2), (1, 1), (2, 0), (2, 2)]
