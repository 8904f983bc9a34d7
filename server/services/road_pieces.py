"""Cutting a route's line into road pieces of at most 50 m: the cells of the friction map.

Pieces are equal in length along a route (a 120 m route gives three 40 m pieces), measured
in a local transverse Mercator (see :mod:`server.services.route_geometry`). Pure functions.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from shapely import LineString
from shapely.ops import substring

from server.services.route_geometry import LocalProjection

PIECE_MAX_M = 50.0


@dataclass(frozen=True)
class RoadPiece:
    """Piece ``seq`` of a route from ``start_m`` to ``end_m`` along it; ``coords`` lon/lat."""

    seq: int
    start_m: float
    end_m: float
    coords: tuple[tuple[float, float], ...]

    @property
    def length_m(self) -> float:
        return self.end_m - self.start_m

    def wkt(self) -> str:
        return "LINESTRING(" + ", ".join(f"{lon:.8f} {lat:.8f}" for lon, lat in self.coords) + ")"


def line_length_m(coords: Sequence[Sequence[float]]) -> float:
    """Length in metres of a lon/lat(/z) polyline (horizontal, local projection)."""
    return float(_metric_line(coords)[0].length)


def _metric_line(coords: Sequence[Sequence[float]]) -> tuple[LineString, LocalProjection]:
    if len(coords) < 2:
        raise ValueError(f"a route line needs at least 2 points, got {len(coords)}")
    arr = np.asarray([(c[0], c[1]) for c in coords], dtype=float)
    if not np.all(np.isfinite(arr)):
        raise ValueError("route line has a coordinate that is not a finite number")
    proj = LocalProjection.centred_on(arr[:, 0], arr[:, 1])
    x, y = proj.forward(arr[:, 0], arr[:, 1])
    return LineString(np.column_stack([x, y])), proj


def cut_into_pieces(
    coords: Sequence[Sequence[float]], max_length_m: float = PIECE_MAX_M
) -> list[RoadPiece]:
    """Equal pieces of at most ``max_length_m`` covering the whole line, in order."""
    if max_length_m <= 0:
        raise ValueError(f"max_length_m must be > 0, got {max_length_m}")
    line, proj = _metric_line(coords)
    total = line.length
    if total <= 0:
        raise ValueError("route line has zero length")
    n = max(1, math.ceil(round(total, 3) / max_length_m))  # to the mm: no sliver piece
    step = total / n
    pieces = []
    for k in range(n):
        a, b = k * step, total if k == n - 1 else (k + 1) * step
        part = substring(line, a, b)
        xy = np.asarray(part.coords)[:, :2]
        lon, lat = proj.inverse(xy[:, 0], xy[:, 1])
        pieces.append(
            RoadPiece(
                k, round(a, 3), round(b, 3), tuple(zip(lon.tolist(), lat.tolist(), strict=True))
            )
        )
    return pieces


def sub_line(
    coords: Sequence[Sequence[float]], start_m: float, end_m: float
) -> list[tuple[float, float]]:
    """The part of a lon/lat line from ``start_m`` to ``end_m`` along it (clamped)."""
    line, proj = _metric_line(coords)
    a = max(0.0, min(start_m, line.length))
    b = max(a, min(end_m, line.length))
    part = substring(line, a, b)
    xy = (
        np.asarray(part.coords)[:, :2]
        if part.geom_type == "LineString"
        else np.asarray([part.coords[0], part.coords[0]])
    )
    lon, lat = proj.inverse(xy[:, 0], xy[:, 1])
    return list(zip(lon.tolist(), lat.tolist(), strict=True))
