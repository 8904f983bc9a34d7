"""The route-geometry table of docs/maps.md: per real capture (and synthetic drive), the
route line's length error, the share of moving fixes off it, and the grades and curves.

    .venv/bin/python bench/maps/route_captures.py            # print the table
    .venv/bin/python bench/maps/route_captures.py --write    # and put it in docs/maps.md

Real captures are the gpsd receiver logs in tests/data/nmea (BSD-2-Clause, see their
README) and a GPX written from one of them, read back as the import endpoint reads it.
For a real capture there is no surveyed road: its length reference is the drive through
its own fixes with standstill left out (fixes under 6 m from the last kept one dropped),
so the length error says what the line-making adds or cuts. For a synthetic drive
(tests/server/drives.py) the reference is the true road.
"""

from __future__ import annotations

import argparse
import re
import sys
from dataclasses import dataclass
from pathlib import Path

import gpxpy.gpx
import numpy as np
from shapely import LineString, Point

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

from domain.route_metric import RouteMetric  # noqa: E402
from edge_agent.gps.nmea import parse_nmea  # noqa: E402
from server.services.route_geometry import (  # noqa: E402
    LineParams,
    LocalProjection,
    auto_segments,
    route_from_track,
    thin_track,
)
from server.services.route_import import RouteFile, read_route_file  # noqa: E402
from tests.server.drives import CITY, CITY_LONG, Drive, Leg, drive  # noqa: E402

NMEA = ROOT / "tests" / "data" / "nmea"
DOC = ROOT / "docs" / "maps.md"
START, END = "<!-- route-captures:start -->", "<!-- route-captures:end -->"
OFF_M = 10.0
MOVING_MPS = 1.0


@dataclass
class Row:
    name: str
    fixes: int
    moving: int
    reference: str
    length_m: float | None = None
    error_pct: float | None = None
    off_pct: float | None = None
    grades: str = "–"
    curves: str = "–"
    note: str = ""


def _segments(lon: np.ndarray, lat: np.ndarray, alt: np.ndarray | None) -> tuple[str, str]:
    try:
        _, segs = auto_segments(lon, lat, alt)
    except ValueError as exc:
        return f"none ({exc})", "none"
    grades = [s.params for s in segs if s.kind == "grade"]
    curves = [s.params for s in segs if s.kind == "curve"]
    g = ", ".join(f"{p['grade_pct']:+.1f} % (max {p['max_grade_pct']:+.1f})" for p in grades)
    c = "none"
    if curves:
        r = [float(p["radius_m"]) for p in curves]
        rmin = min(float(p["min_radius_m"]) for p in curves)
        c = f"{len(curves)}: radius {min(r):.0f}–{max(r):.0f} m, min_radius_m ≥ {rmin:.0f} m"
    if alt is None:
        g = "no altitude"
    return g or "none", c


def _measure(
    name: str,
    lon: np.ndarray,
    lat: np.ndarray,
    alt: np.ndarray | None,
    speed: np.ndarray,
    reference_m: float | None,
    reference: str,
) -> Row:
    row = Row(name, lon.size, int(np.count_nonzero(speed > MOVING_MPS)), reference)
    try:
        track = route_from_track(lon, lat, alt)
    except ValueError as exc:
        row.note = f"no route: {exc}"
        return row
    coords = np.asarray(track.coords)
    row.length_m = RouteMetric(coords[:, :2]).length_m
    proj = LocalProjection.centred_on(lon, lat)
    x, y = proj.forward(lon, lat)
    if reference_m is None:
        keep = thin_track(x, y, LineParams().min_step_m)
        reference_m = RouteMetric(np.column_stack([lon[keep], lat[keep]])).length_m
    if reference_m > 0:
        row.error_pct = 100.0 * (row.length_m / reference_m - 1.0)
    lx, ly = proj.forward(coords[:, 0], coords[:, 1])
    line = LineString(np.column_stack([lx, ly]))
    off = np.asarray([line.distance(Point(a, b)) for a, b in zip(x, y, strict=True)])
    moving = speed > MOVING_MPS
    if moving.any():
        row.off_pct = 100.0 * float(np.mean(off[moving] > OFF_M))
    row.grades, row.curves = _segments(lon, lat, alt)
    return row


def capture_rows() -> list[Row]:
    rows = []
    for path in sorted(NMEA.glob("*.log")):
        fixes, _ = parse_nmea(path.read_text(encoding="utf-8").splitlines())
        if not fixes:
            rows.append(Row(path.name, 0, 0, "–", note="no fixes"))
            continue
        lon = np.asarray([f.lon for f in fixes])
        lat = np.asarray([f.lat for f in fixes])
        alts = [f.altitude_m for f in fixes]
        alt = None if any(a is None for a in alts) else np.asarray(alts, dtype=float)
        speed = np.asarray([f.speed_mps if f.speed_mps is not None else np.nan for f in fixes])
        if np.isnan(speed).any():  # no RMC speed: from the fixes themselves
            t = np.asarray([f.t for f in fixes])
            d = np.concatenate([[0.0], np.hypot(*np.diff(np.column_stack([lon, lat]), axis=0).T)])
            speed = np.concatenate([[0.0], d[1:] * 111_000 / np.maximum(np.diff(t), 1e-9)])
        rows.append(_measure(path.name, lon, lat, alt, speed, None, "own fixes"))
    return rows


def gpx_row() -> Row:
    """The u-blox capture written as a GPX track and read back by the import reader."""
    fixes, _ = parse_nmea((NMEA / "gpsd-nl2008u.log").read_text(encoding="utf-8").splitlines())
    gpx = gpxpy.gpx.GPX()
    trk = gpxpy.gpx.GPXTrack()
    trk.segments.append(
        gpxpy.gpx.GPXTrackSegment(
            [gpxpy.gpx.GPXTrackPoint(f.lat, f.lon, elevation=f.altitude_m) for f in fixes]
        )
    )
    gpx.tracks.append(trk)
    coords = np.asarray(read_route_file(RouteFile("nl2008u.gpx", gpx.to_xml().encode()), 10**7))
    lon = np.asarray([f.lon for f in fixes])
    lat = np.asarray([f.lat for f in fixes])
    moving = np.asarray([(f.speed_mps or 0.0) > MOVING_MPS for f in fixes])
    ref = RouteMetric(np.column_stack([lon, lat])).length_m
    row = Row("gpsd-nl2008u.log as GPX (import)", len(fixes), int(moving.sum()), "own fixes")
    row.length_m = RouteMetric(coords[:, :2]).length_m
    row.error_pct = 100.0 * (row.length_m / ref - 1.0) if ref > 0 else None
    proj = LocalProjection.centred_on(lon, lat)
    lx, ly = proj.forward(coords[:, 0], coords[:, 1])
    line = LineString(np.column_stack([lx, ly]))
    x, y = proj.forward(lon, lat)
    off = np.asarray([line.distance(Point(a, b)) for a, b in zip(x, y, strict=True)])
    row.off_pct = 100.0 * float(np.mean(off[moving] > OFF_M)) if moving.any() else None
    row.grades, row.curves = _segments(coords[:, 0], coords[:, 1], coords[:, 2])
    return row


def synthetic_rows() -> list[Row]:
    drives: list[tuple[str, Drive]] = [
        ("synthetic: city 3 km, 4 stops", drive(CITY, seed=1)),
        ("synthetic: city 9.6 km, 94 m lot loop", drive(CITY_LONG, seed=5, lot_after_m=5000)),
        (
            "synthetic: 9.6 % descent, 30 m altitude step",
            _stepped(drive([Leg(600.0), Leg(1200.0, 1.0, grade_pct=-9.6), Leg(600.0)], seed=6)),
        ),
    ]
    rows = []
    for name, d in drives:
        lon, lat = d.lonlat()
        rows.append(_measure(name, lon, lat, d.z_m, d.speed_mps, d.road_driven.length, "true road"))
    return rows


def _stepped(d: Drive) -> Drive:
    d.z_m = d.z_m.copy()
    d.z_m[d.t_s > d.t_s[-1] / 2] -= 30.0
    return d


def _fmt(v: float | None, spec: str) -> str:
    return "–" if v is None else format(v, spec) + " %"


def table(rows: list[Row]) -> str:
    head = (
        "| track | fixes (moving) | length reference | route length | length error "
        "| moving fixes > 10 m off | grades | curves |\n"
        "| --- | --- | --- | --- | --- | --- | --- | --- |\n"
    )
    body = ""
    for r in rows:
        length = f"{r.length_m:.1f} m" if r.length_m is not None else r.note
        body += (
            f"| {r.name} | {r.fixes} ({r.moving}) | {r.reference} | {length} "
            f"| {_fmt(r.error_pct, '+.2f')} | {_fmt(r.off_pct, '.1f')} "
            f"| {r.grades} | {r.curves} |\n"
        )
    return head + body


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--write", action="store_true", help=f"replace the table in {DOC.name}")
    args = ap.parse_args()
    text = table([*capture_rows(), gpx_row(), *synthetic_rows()])
    print(text)
    if args.write:
        doc = DOC.read_text(encoding="utf-8")
        block = f"{START}\n{text}{END}"
        new, n = re.subn(re.escape(START) + ".*?" + re.escape(END), block, doc, flags=re.S)
        if n != 1:
            raise SystemExit(f"{DOC}: put the markers {START} / {END} where the table goes")
        DOC.write_text(new, encoding="utf-8")


if __name__ == "__main__":
    main()
