"""Routes and their treatment segments: CRUD, routes from a recorded run, auto segments.

A route's line is kept as given (a drawn line) or made from the GPS track of a run
(``route_geometry.route_from_track``: the fixes less standstill jitter and loops);
its road pieces are rebuilt whenever the line changes. Segment positions ``start_m`` and
``end_m`` are metres along the route line as ``domain.route_metric`` defines them.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from datetime import UTC, datetime
from typing import Any

import numpy as np
from sqlalchemy import text
from sqlalchemy.exc import IntegrityError
from sqlalchemy.orm import Session

from domain.route_metric import RouteMetric
from server.errors import ConflictError, FieldProblem, InvalidInputError, NotFoundError
from server.models.routes import SegmentSource
from server.schemas.routes import (
    AutoSegmentParams,
    LineString,
    RouteCreate,
    RouteFromRun,
    RouteOut,
    RoutePage,
    RoutePatch,
    RouteSummary,
    SegmentIn,
    SegmentOut,
    SegmentPatch,
)
from server.services import map_refresh, piece_state, route_publish
from server.services.road_pieces import cut_into_pieces, line_length_m, sub_line
from server.services.route_geometry import (
    AutoSegment,
    GeometryParams,
    TrackProfile,
    auto_segments,
    route_from_track,
)

Coords = list[list[float]]
FEATURE_HEAD_SQL = """
UPDATE road_pieces SET feature_head = concat(
    '{"type":"Feature","id":', id, ',"geometry":', ST_AsGeoJSON(geom, 6),
    ',"properties":{"piece_id":', id, ',"route_id":', route_id, ',"seq":', seq,
    ',"start_m":', round(start_m::numeric, 2), ',"end_m":', round(end_m::numeric, 2))
WHERE route_id = :r
"""
"""a piece's static GeoJSON, kept so the map only appends the window's values"""


def _wkt_z(coords: Sequence[Sequence[float]]) -> str:
    pts = ", ".join(f"{c[0]:.8f} {c[1]:.8f} {c[2] if len(c) > 2 else 0.0:.2f}" for c in coords)
    return f"LINESTRING Z ({pts})"


def _wkt_2d(coords: Sequence[Sequence[float]]) -> str:
    return "LINESTRING(" + ", ".join(f"{c[0]:.8f} {c[1]:.8f}" for c in coords) + ")"


def _has_elevation(coords: Coords) -> bool:
    return all(len(c) == 3 for c in coords) and any(c[2] != 0 for c in coords)


def _not_found(route_id: int) -> NotFoundError:
    return NotFoundError(f"route {route_id} does not exist")


class RouteLine:
    """A route line, measured and located along in the one route metric
    (``domain.route_metric``: the truck and the editor compute the same ``start_m``)."""

    def __init__(self, coords: Coords) -> None:
        self.metric = RouteMetric(coords)
        self.coords = coords

    @property
    def length_m(self) -> float:
        return self.metric.length_m

    def locate(self, lon: float, lat: float) -> float:
        return self.metric.locate(lon, lat)[0]


# ---- reading ---------------------------------------------------------------------------------


def _route_coords(session: Session, route_id: int) -> Coords:
    gj = session.execute(
        text("SELECT ST_AsGeoJSON(geom, 8) FROM routes WHERE id = :r"), {"r": route_id}
    ).scalar_one_or_none()
    if gj is None:
        raise _not_found(route_id)
    coords: Coords = json.loads(gj)["coordinates"]
    return coords


def _truck_ids(session: Session, route_id: int) -> list[int]:
    return sorted(
        session.execute(
            text(
                "SELECT id FROM trucks WHERE route_id = :r UNION "
                "SELECT truck_id FROM route_assignments WHERE route_id = :r"
            ),
            {"r": route_id},
        ).scalars()
    )


def _segment_out(row: Any) -> SegmentOut:
    return SegmentOut(
        id=row.id,
        route_id=row.route_id,
        kind=row.kind,
        source=row.source,
        start_m=row.start_m,
        end_m=row.end_m,
        length_m=row.end_m - row.start_m,
        params=row.params,
        enabled=row.enabled,
        geometry=LineString(coordinates=json.loads(row.gj)["coordinates"]),
        created_at=row.created_at,
        updated_at=row.updated_at,
    )


_SEGMENT_COLUMNS = (
    "id, route_id, kind, source, start_m, end_m, params, enabled, created_at, updated_at, "
    "ST_AsGeoJSON(geom, 8) AS gj"
)


def list_segments(session: Session, route_id: int) -> list[SegmentOut]:
    _route_coords(session, route_id)
    rows = session.execute(
        text(
            f"SELECT {_SEGMENT_COLUMNS} FROM treatment_segments WHERE route_id = :r "
            "ORDER BY start_m, id"
        ),
        {"r": route_id},
    ).all()
    return [_segment_out(r) for r in rows]


def get_route(session: Session, route_id: int) -> RouteOut:
    row = session.execute(
        text(
            "SELECT id, name, description, created_at, updated_at, ST_AsGeoJSON(geom, 8) AS gj, "
            "(SELECT count(*) FROM road_pieces p WHERE p.route_id = r.id) AS pieces "
            "FROM routes r WHERE id = :r"
        ),
        {"r": route_id},
    ).one_or_none()
    if row is None:
        raise _not_found(route_id)
    coords = json.loads(row.gj)["coordinates"]
    trucks = _truck_ids(session, route_id)
    version = session.execute(
        text("SELECT max(version) FROM route_package_versions WHERE truck_id = ANY(:t)"),
        {"t": trucks},
    ).scalar_one()
    published, changes = route_publish.state(session, route_id)
    return RouteOut(
        id=row.id,
        name=row.name,
        description=row.description,
        length_m=round(line_length_m(coords), 2),
        piece_count=row.pieces,
        has_elevation=_has_elevation(coords),
        geometry=LineString(coordinates=coords),
        truck_ids=trucks,
        package_version=version,
        segments=list_segments(session, route_id),
        published=published,
        unpublished_changes=changes,
        created_at=row.created_at,
        updated_at=row.updated_at,
    )


def list_routes(session: Session) -> RoutePage:
    rows = session.execute(
        text(
            "SELECT r.id, r.name, r.description, r.updated_at, ST_AsGeoJSON(r.geom, 8) AS gj, "
            "(SELECT count(*) FROM treatment_segments s WHERE s.route_id = r.id) AS n, "
            "(SELECT max(version) FROM route_publications p WHERE p.route_id = r.id) AS v "
            "FROM routes r ORDER BY r.name"
        )
    ).all()
    items = [
        RouteSummary(
            id=r.id,
            name=r.name,
            description=r.description,
            length_m=round(line_length_m(json.loads(r.gj)["coordinates"]), 2),
            segment_count=r.n,
            truck_ids=_truck_ids(session, r.id),
            published_version=r.v,
            updated_at=r.updated_at,
        )
        for r in rows
    ]
    return RoutePage(items=items)


# ---- writing ---------------------------------------------------------------------------------


def _touch(session: Session, route_id: int) -> None:
    session.execute(text("UPDATE routes SET updated_at = now() WHERE id = :r"), {"r": route_id})


def _rebuild_pieces(session: Session, route_id: int, coords: Coords) -> None:
    session.execute(text("DELETE FROM road_pieces WHERE route_id = :r"), {"r": route_id})
    rows = [
        {"r": route_id, "seq": p.seq, "a": p.start_m, "b": p.end_m, "wkt": p.wkt()}
        for p in cut_into_pieces(coords)
    ]
    session.execute(
        text(
            "INSERT INTO road_pieces (route_id, seq, start_m, end_m, geom) "
            "VALUES (:r, :seq, :a, :b, ST_GeomFromText(:wkt, 4326))"
        ),
        rows,
    )
    session.execute(text(FEATURE_HEAD_SQL), {"r": route_id})
    piece_state.rebuild_lines(session, route_id)
    map_refresh.queue_runs_near(session, route_id)


def _check_trucks(session: Session, truck_ids: list[int], field: str) -> None:
    have = set(
        session.execute(
            text("SELECT id FROM trucks WHERE id = ANY(:t)"), {"t": truck_ids}
        ).scalars()
    )
    for i, t in enumerate(truck_ids):
        if t not in have:
            raise InvalidInputError(
                f"truck {t} does not exist",
                [
                    FieldProblem(
                        field=f"{field}[{i}]", index=i, message="no such truck", type="not_found"
                    )
                ],
            )


def _set_trucks(session: Session, route_id: int, truck_ids: list[int], field: str) -> None:
    _check_trucks(session, truck_ids, field)
    session.execute(text("DELETE FROM route_assignments WHERE route_id = :r"), {"r": route_id})
    if truck_ids:
        session.execute(
            text("INSERT INTO route_assignments (route_id, truck_id) VALUES (:r, :t)"),
            [{"r": route_id, "t": t} for t in sorted(set(truck_ids))],
        )


def _insert_route(session: Session, name: str, description: str, coords: Coords) -> int:
    try:
        with session.begin_nested():
            route_id: int = session.execute(
                text(
                    "INSERT INTO routes (name, description, geom) "
                    "VALUES (:n, :d, ST_GeomFromText(:wkt, 4326)) RETURNING id"
                ),
                {"n": name, "d": description, "wkt": _wkt_z(coords)},
            ).scalar_one()
    except IntegrityError as exc:
        raise ConflictError(
            f"a route named {name!r} exists already",
            [FieldProblem(field="name", message="route names are unique", type="unique")],
        ) from exc
    return route_id


def _auto_params(p: AutoSegmentParams) -> GeometryParams:
    return GeometryParams(curve_radius_max_m=p.curve_radius_max_m, grade_min_pct=p.grade_min_pct)


def densify(coords: Coords, step_m: float = 5.0) -> Coords:
    """The line with vertices at most ``step_m`` apart (lon/lat/z interpolated linearly),
    so that a line drawn with a few clicks can be profiled like a recorded track."""
    arr = np.asarray([[c[0], c[1], c[2] if len(c) > 2 else 0.0] for c in coords], dtype=float)
    s = RouteLine(coords).metric.cum_m
    su = np.unique(np.concatenate([s, np.arange(0.0, s[-1], step_m)]))
    return np.column_stack([np.interp(su, s, arr[:, k]) for k in range(3)]).tolist()


def _insert_auto_segments(
    session: Session,
    route_id: int,
    route: RouteLine,
    track: Coords,
    params: AutoSegmentParams,
    found: tuple[TrackProfile, list[AutoSegment]] | None = None,
) -> None:
    """Find curves (and grades, when the track has altitude) along ``track`` (or take the
    ones ``found`` already) and store them as ``auto`` segments located on ``route``."""
    if found is None:
        dense = densify(track)
        lon = [c[0] for c in dense]
        lat = [c[1] for c in dense]
        alt = [c[2] for c in dense] if _has_elevation(track) else None
        try:
            found = auto_segments(lon, lat, alt, _auto_params(params))
        except ValueError:
            return  # too short to profile: no curves or grades to find
    prof, segs = found
    p_lon, p_lat = prof.lonlat()
    rows = []
    for seg in segs:
        k = (prof.s_m >= seg.start_m) & (prof.s_m <= seg.end_m)
        part = [[float(a), float(b)] for a, b in zip(p_lon[k], p_lat[k], strict=True)]
        if len(part) < 2:
            continue
        a, b = sorted((route.locate(*part[0]), route.locate(*part[-1])))
        rows.append(_segment_row(route_id, seg.kind.value, a, b, route, seg.params, True))
    if rows:
        _insert_segments(session, rows, SegmentSource.AUTO)


def _segment_row(
    route_id: int,
    kind: str,
    start_m: float,
    end_m: float,
    route: RouteLine,
    params: dict[str, Any],
    enabled: bool,
) -> dict[str, Any]:
    start_m = max(0.0, min(start_m, route.length_m))
    end_m = max(start_m, min(end_m, route.length_m))
    part = sub_line(route.coords, start_m, end_m)
    return {
        "r": route_id,
        "kind": kind,
        "a": round(start_m, 2),
        "b": round(end_m, 2),
        "params": json.dumps(params),
        "en": enabled,
        "wkt": _wkt_2d(part),
    }


def _insert_segments(
    session: Session, rows: list[dict[str, Any]], source: SegmentSource
) -> list[int]:
    ids = []
    for row in rows:
        ids.append(
            session.execute(
                text(
                    "INSERT INTO treatment_segments "
                    "(route_id, kind, geom, start_m, end_m, source, params, enabled) VALUES "
                    "(:r, :kind, ST_GeomFromText(:wkt, 4326), :a, :b, :src, "
                    "CAST(:params AS jsonb), :en) RETURNING id"
                ),
                {**row, "src": source.value},
            ).scalar_one()
        )
    return ids


def create_route(session: Session, data: RouteCreate) -> RouteOut:
    coords = data.geometry.coordinates
    _check_line(coords, "geometry")
    _check_trucks(session, data.truck_ids, "truck_ids")
    route_id = _insert_route(session, data.name, data.description, coords)
    _rebuild_pieces(session, route_id, coords)
    if data.auto_segments:
        _insert_auto_segments(session, route_id, RouteLine(coords), coords, data.auto)
    _set_trucks(session, route_id, data.truck_ids, "truck_ids")
    session.commit()
    return get_route(session, route_id)


def _check_line(coords: Coords, field: str) -> None:
    if line_length_m(coords) < 1.0:
        raise InvalidInputError(
            "the route line is shorter than 1 m",
            [FieldProblem(field=field, message="line too short", type="too_short")],
        )


ALTITUDE_MIN_SHARE = 0.9
"""A run's track gets grades when at least this share of its points has an altitude."""


def _altitudes(rows: Sequence[Any]) -> list[float] | None:
    """The track's altitudes (gaps filled by interpolation along the points), or None."""
    alt = np.array([np.nan if r[2] is None else float(r[2]) for r in rows])
    have = np.isfinite(alt)
    if not rows or have.mean() < ALTITUDE_MIN_SHARE:
        return None
    k = np.arange(alt.size)
    return np.interp(k, k[have], alt[have]).tolist()


def create_route_from_run(session: Session, data: RouteFromRun) -> RouteOut:
    """A route from a run's GPS track: smoothed, with automatic curve and grade segments.

    Grades come from the observations' GGA altitude when the run has one at (nearly)
    every point; a run uploaded without altitudes gives a route with curves only."""
    exists = session.execute(text("SELECT 1 FROM runs WHERE id = :r"), {"r": data.run_id}).first()
    if exists is None:
        raise InvalidInputError(
            f"run {data.run_id} does not exist",
            [FieldProblem(field="run_id", message="no such run", type="not_found")],
        )
    rows = session.execute(
        text(
            "SELECT ST_X(geom), ST_Y(geom), alt_m FROM observations WHERE run_id = :r "
            "AND (CAST(:a AS timestamptz) IS NULL OR t >= :a) "
            "AND (CAST(:b AS timestamptz) IS NULL OR t <= :b) ORDER BY t"
        ),
        {"r": data.run_id, "a": data.since, "b": data.until},
    ).all()
    lon = np.asarray([r[0] for r in rows], dtype=float)
    lat = np.asarray([r[1] for r in rows], dtype=float)
    alt_list = _altitudes(rows)
    alt = None if alt_list is None else np.asarray(alt_list)
    try:
        track = route_from_track(lon, lat, alt)
        _check_line(track.coords, "run_id")
    except (ValueError, InvalidInputError) as exc:
        raise InvalidInputError(
            f"run {data.run_id} has no usable track in that time: {exc}",
            [FieldProblem(field="run_id", message=str(exc), type="value_error")],
        ) from exc
    coords = track.coords
    k = track.keep  # curves and grades from the fixes the line kept: no loops, no jitter
    try:
        found = auto_segments(
            lon[k], lat[k], None if alt is None else alt[k], _auto_params(data.auto)
        )
    except ValueError:
        found = None  # too short to profile: a route without automatic segments
    _check_trucks(session, data.truck_ids, "truck_ids")
    route_id = _insert_route(session, data.name, data.description, coords)
    _rebuild_pieces(session, route_id, coords)
    if found is not None:
        _insert_auto_segments(session, route_id, RouteLine(coords), coords, data.auto, found)
    _set_trucks(session, route_id, data.truck_ids, "truck_ids")
    session.commit()
    return get_route(session, route_id)


def update_route(session: Session, route_id: int, data: RoutePatch) -> RouteOut:
    old = _route_coords(session, route_id)
    if data.name is not None or data.description is not None:
        try:
            with session.begin_nested():
                session.execute(
                    text(
                        "UPDATE routes SET name = coalesce(:n, name), "
                        "description = coalesce(:d, description) WHERE id = :r"
                    ),
                    {"n": data.name, "d": data.description, "r": route_id},
                )
        except IntegrityError as exc:
            raise ConflictError(
                f"a route named {data.name!r} exists already",
                [FieldProblem(field="name", message="route names are unique", type="unique")],
            ) from exc
    coords = old
    if data.geometry is not None:
        coords = data.geometry.coordinates
        _check_line(coords, "geometry")
        session.execute(
            text("UPDATE routes SET geom = ST_GeomFromText(:wkt, 4326) WHERE id = :r"),
            {"wkt": _wkt_z(coords), "r": route_id},
        )
        _rebuild_pieces(session, route_id, coords)
        _relocate_segments(session, route_id, RouteLine(coords))
    if data.regenerate_auto:
        session.execute(
            text("DELETE FROM treatment_segments WHERE route_id = :r AND source = 'auto'"),
            {"r": route_id},
        )
        _insert_auto_segments(session, route_id, RouteLine(coords), coords, data.auto)
    _touch(session, route_id)
    session.commit()
    return get_route(session, route_id)


def _relocate_segments(session: Session, route_id: int, route: RouteLine) -> None:
    """After the line changed: project each segment's ends onto the new line."""
    rows = session.execute(
        text(
            "SELECT id, ST_X(ST_StartPoint(geom)) AS x0, ST_Y(ST_StartPoint(geom)) AS y0, "
            "ST_X(ST_EndPoint(geom)) AS x1, ST_Y(ST_EndPoint(geom)) AS y1 "
            "FROM treatment_segments WHERE route_id = :r"
        ),
        {"r": route_id},
    ).all()
    for r in rows:
        a, b = sorted((route.locate(r.x0, r.y0), route.locate(r.x1, r.y1)))
        part = sub_line(route.coords, a, b)
        session.execute(
            text(
                "UPDATE treatment_segments SET start_m = :a, end_m = :b, "
                "geom = ST_GeomFromText(:wkt, 4326), updated_at = now() WHERE id = :id"
            ),
            {"a": round(a, 2), "b": round(b, 2), "wkt": _wkt_2d(part), "id": r.id},
        )


def delete_route(session: Session, route_id: int) -> None:
    deleted = session.execute(
        text("DELETE FROM routes WHERE id = :r RETURNING id"), {"r": route_id}
    ).first()
    if deleted is None:
        raise _not_found(route_id)
    session.commit()


def assign_trucks(session: Session, route_id: int, truck_ids: list[int]) -> RouteOut:
    _route_coords(session, route_id)
    _set_trucks(session, route_id, truck_ids, "truck_ids")
    _touch(session, route_id)
    session.commit()
    return get_route(session, route_id)


# ---- segments --------------------------------------------------------------------------------


def _locate_segment(
    route: RouteLine, start_m: float | None, end_m: float | None, geometry: LineString | None
) -> tuple[float, float]:
    if start_m is not None and end_m is not None:
        a, b = start_m, end_m
    else:
        assert geometry is not None
        c = geometry.coordinates
        a, b = sorted((route.locate(c[0][0], c[0][1]), route.locate(c[-1][0], c[-1][1])))
    if a > route.length_m + 0.5:
        raise InvalidInputError(
            f"start_m {a:.1f} is beyond the end of the route ({route.length_m:.1f} m)",
            [FieldProblem(field="start_m", message="beyond the route's end", type="out_of_range")],
        )
    return a, b


def add_segment(session: Session, route_id: int, data: SegmentIn) -> SegmentOut:
    route = RouteLine(_route_coords(session, route_id))
    a, b = _locate_segment(route, data.start_m, data.end_m, data.geometry)
    row = _segment_row(route_id, data.kind.value, a, b, route, data.params, data.enabled)
    (seg_id,) = _insert_segments(session, [row], SegmentSource.MANUAL)
    _touch(session, route_id)
    session.commit()
    return get_segment(session, route_id, seg_id)


def get_segment(session: Session, route_id: int, segment_id: int) -> SegmentOut:
    row = session.execute(
        text(f"SELECT {_SEGMENT_COLUMNS} FROM treatment_segments WHERE id = :s AND route_id = :r"),
        {"s": segment_id, "r": route_id},
    ).one_or_none()
    if row is None:
        raise NotFoundError(f"route {route_id} has no segment {segment_id}")
    return _segment_out(row)


def update_segment(
    session: Session, route_id: int, segment_id: int, data: SegmentPatch
) -> SegmentOut:
    """Change a segment. Moving an ``auto`` segment makes it ``manual`` (an operator's
    decision that regenerating the automatic segments must not undo)."""
    old = get_segment(session, route_id, segment_id)
    route = RouteLine(_route_coords(session, route_id))
    moved = data.start_m is not None or data.end_m is not None or data.geometry is not None
    if data.geometry is not None and data.start_m is None and data.end_m is None:
        a, b = _locate_segment(route, None, None, data.geometry)
    else:
        a = data.start_m if data.start_m is not None else old.start_m
        b = data.end_m if data.end_m is not None else old.end_m
    if b < a:
        raise InvalidInputError(
            f"end_m {b} is before start_m {a}",
            [FieldProblem(field="end_m", message="before start_m", type="out_of_order")],
        )
    kind = (data.kind or old.kind).value
    params = data.params if data.params is not None else old.params
    enabled = data.enabled if data.enabled is not None else old.enabled
    row = _segment_row(route_id, kind, a, b, route, params, enabled)
    source = SegmentSource.MANUAL.value if moved else old.source
    session.execute(
        text(
            "UPDATE treatment_segments SET kind = :kind, start_m = :a, end_m = :b, "
            "geom = ST_GeomFromText(:wkt, 4326), params = CAST(:params AS jsonb), "
            "enabled = :en, source = :src, updated_at = now() WHERE id = :id"
        ),
        {**row, "src": source, "id": segment_id},
    )
    _touch(session, route_id)
    session.commit()
    return get_segment(session, route_id, segment_id)


def delete_segment(session: Session, route_id: int, segment_id: int) -> None:
    gone = session.execute(
        text("DELETE FROM treatment_segments WHERE id = :s AND route_id = :r RETURNING id"),
        {"s": segment_id, "r": route_id},
    ).first()
    if gone is None:
        raise NotFoundError(f"route {route_id} has no segment {segment_id}")
    _touch(session, route_id)
    session.commit()


def segments_geojson(
    session: Session, bbox: tuple[float, float, float, float] | None
) -> dict[str, Any]:
    """Every treatment segment (in a bbox) as a GeoJSON FeatureCollection, for maps."""
    rows = session.execute(
        text(
            f"SELECT {_SEGMENT_COLUMNS} FROM treatment_segments WHERE "
            "(CAST(:w AS float8) IS NULL OR geom && ST_MakeEnvelope(:w, :s, :e, :n, 4326)) "
            "ORDER BY route_id, start_m"
        ),
        dict(zip("wsen", bbox or (None,) * 4, strict=True)),
    ).all()
    features = []
    for r in rows:
        seg = _segment_out(r)
        props = seg.model_dump(mode="json", exclude={"geometry"})
        features.append(
            {
                "type": "Feature",
                "id": seg.id,
                "geometry": seg.geometry.model_dump(),
                "properties": props,
            }
        )
    return {
        "type": "FeatureCollection",
        "features": features,
        "generated_at": datetime.now(UTC).isoformat(),
    }
