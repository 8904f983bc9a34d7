"""Cutting a route's line into road pieces of at most 50 m: the cells of the friction map.

Pieces are equal in length along a route (a 120 m route gives three 40 m pieces), measured
in the one route metric (:mod:`domain.route_metric`). Pure functions.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from domain.route_metric import RouteMetric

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
    """Length in metres of a lon/lat(/z) polyline (horizontal, ``domain.route_metric``)."""
    return _metric(coords).length_m


def _metric(coords: Sequence[Sequence[float]]) -> RouteMetric:
    if len(coords) < 2:
        raise ValueError(f"a route line needs at least 2 points, got {len(coords)}")
    arr = np.asarray([(c[0], c[1]) for c in coords], dtype=float)
    if not np.all(np.isfinite(arr)):
        raise ValueError("route line has a coordinate that is not a finite number")
    return RouteMetric(arr)


def cut_into_pieces(
    coords: Sequence[Sequence[float]], max_length_m: float = PIECE_MAX_M
) -> list[RoadPiece]:
    """Equal pieces of at most ``max_length_m`` covering the whole line, in order."""
    if max_length_m <= 0:
        raise ValueError(f"max_length_m must be > 0, got {max_length_m}")
    metric = _metric(coords)
    total = metric.length_m
    if total <= 0:
        raise ValueError("route line has zero length")
    n = max(1, math.ceil(round(total, 3) / max_length_m))  # to the mm: no sliver piece
    step = total / n
    pieces = []
    for k in range(n):
        a, b = k * step, total if k == n - 1 else (k + 1) * step
        pieces.append(RoadPiece(k, round(a, 3), round(b, 3), tuple(metric.sub_coords(a, b))))
    return pieces


def sub_line(
    coords: Sequence[Sequence[float]], start_m: float, end_m: float
) -> list[tuple[float, float]]:
    """The part of a lon/lat line from ``start_m`` to ``end_m`` along it (clamped)."""
    return _metric(coords).sub_coords(start_m, end_m)
