"""Exports of a run and of a friction-map window as GeoJSON, CSV or GPX (CSV in the
display units, FRICTIONMAP_UNITS: see :mod:`server.services.exports`)."""

from __future__ import annotations

import json
from enum import StrEnum
from typing import Any

from sqlalchemy import text
from sqlalchemy.orm import Session

from domain.units import UnitSystem
from server.errors import NotFoundError
from server.services import exports
from server.services.friction_map import BBox, Window, pieces_features_json


class ExportFormat(StrEnum):
    GEOJSON = "geojson"
    CSV = "csv"
    GPX = "gpx"


MEDIA_TYPES = {
    ExportFormat.GEOJSON: "application/geo+json",
    ExportFormat.CSV: "text/csv; charset=utf-8",
    ExportFormat.GPX: "application/gpx+xml",
}

RUN_COLUMNS = (
    "t",
    "fix_time",
    "received_at",
    "lat",
    "lon",
    "mu",
    "speed_mps",
    "heading_deg",
    "alt_m",
    "applicator_on",
    "applicator_reason",
    "quality",
    "calibration_id",
)
PIECE_COLUMNS = (
    "piece_id",
    "route_id",
    "seq",
    "start_m",
    "end_m",
    "lat",
    "lon",
    "latest_mu",
    "min_mu",
    "observations",
    "last_observed_at",
    "last_truck_id",
    "last_truck",
    "treated",
)


def _run_rows(session: Session, run_id: int) -> tuple[Any, list[dict[str, Any]]]:
    run = session.execute(
        text(
            "SELECT r.id, r.client_run_id, t.name AS truck FROM runs r "
            "JOIN trucks t ON t.id = r.truck_id WHERE r.id = :r"
        ),
        {"r": run_id},
    ).one_or_none()
    if run is None:
        raise NotFoundError(f"run {run_id} does not exist")
    rows = (
        session.execute(
            text(
                "SELECT t, fix_time, received_at, ST_Y(geom) AS lat, ST_X(geom) AS lon, mu, "
                "speed_mps, heading_deg, alt_m, applicator_on, applicator_reason, quality, "
                "calibration_id FROM observations WHERE run_id = :r ORDER BY t"
            ),
            {"r": run_id},
        )
        .mappings()
        .all()
    )
    return run, [dict(r) for r in rows]


def export_run(
    session: Session, run_id: int, fmt: ExportFormat, units: UnitSystem = UnitSystem.US
) -> str:
    """A run's observations in time order (CSV in ``units``)."""
    run, rows = _run_rows(session, run_id)
    if fmt is ExportFormat.CSV:
        return exports.csv_in_units(rows, exports.unit_columns(RUN_COLUMNS, units))
    if fmt is ExportFormat.GPX:
        points = [exports.GpxPoint(r["lat"], r["lon"], r["t"], r["alt_m"], r["mu"]) for r in rows]
        name = f"run {run.id} ({run.client_run_id}) of {run.truck}"
        return exports.gpx_text([exports.GpxTrack(name, [points] if points else [])])
    fc = exports.feature_collection(
        exports.point_features(rows),
        run_id=run.id,
        client_run_id=run.client_run_id,
        truck=run.truck,
    )
    return json.dumps(fc, allow_nan=False)


def export_map(
    session: Session,
    window: Window,
    bbox: BBox | None,
    fmt: ExportFormat,
    units: UnitSystem = UnitSystem.US,
) -> str:
    """The road friction map's pieces in a window (and bbox) (CSV in ``units``)."""
    features = json.loads(pieces_features_json(session, window, bbox))
    if fmt is ExportFormat.GEOJSON:
        return json.dumps(exports.feature_collection(features, **window.members()))
    if fmt is ExportFormat.CSV:
        rows = []
        for f in features:
            coords = f["geometry"]["coordinates"]
            mid = (
                coords[len(coords) // 2]
                if len(coords) > 2
                else [
                    (coords[0][0] + coords[-1][0]) / 2,
                    (coords[0][1] + coords[-1][1]) / 2,
                ]
            )
            rows.append({**f["properties"], "lon": mid[0], "lat": mid[1]})
        return exports.csv_in_units(rows, exports.unit_columns(PIECE_COLUMNS, units))
    tracks: dict[int, exports.GpxTrack] = {}
    for f in features:
        p = f["properties"]
        trk = tracks.setdefault(p["route_id"], exports.GpxTrack(f"route {p['route_id']}"))
        trk.segments.append(
            [
                exports.GpxPoint(c[1], c[0], None, None, p["latest_mu"])
                for c in f["geometry"]["coordinates"]
            ]
        )
    return exports.gpx_text(list(tracks.values()))
