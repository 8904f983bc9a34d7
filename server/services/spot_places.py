"""Slippery spots grouped by place: one entry per stretch of road, with its passes.

Each pass of a truck over an icy stretch makes one spot (``slippery_spots``); the same two
places seen on eight passes are two places. Spots are the same place when their lines
overlap (within ``SAME_PLACE_M`` of each other for at least ``OVERLAP_SHARE`` of the
shorter one). A place is *open* while its latest pass left some of it untreated; a later
pass clears it when that pass treated it fully, or when material landed (the landing
model of ``treated``) on at least ``CLEARED_SHARE`` of it after the untreated pass. A
supervisor's acknowledgement (who, when, note) is kept on the place's latest untreated
pass, keyed by run and start time so that it survives the map refresh.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from datetime import datetime
from typing import Any

import numpy as np
from shapely import LineString as ShapelyLine
from shapely.ops import unary_union
from sqlalchemy import text
from sqlalchemy.orm import Session

from domain.vocabulary import TreatmentStatus
from server.errors import NotFoundError
from server.schemas.spot_places import SpotAcknowledgement
from server.services import treated
from server.services.friction_map import BBox, Window
from server.services.route_geometry import LocalProjection

SAME_PLACE_M = 8.0
OVERLAP_SHARE = 0.3
CLEARED_SHARE = 0.9
MAX_SPOTS = 2000


@dataclass
class Pass:
    row: Any
    line: ShapelyLine

    @property
    def untreated(self) -> bool:
        return bool(self.row.status != TreatmentStatus.FULLY.value)


@dataclass
class Place:
    passes: list[Pass] = field(default_factory=list)


def _spots(session: Session, window: Window, bbox: BBox | None) -> list[Any]:
    return list(
        session.execute(
            text(
                "SELECT sp.id, sp.run_id, sp.truck_id, tr.name AS truck, sp.t_start, sp.t_end, "
                "sp.length_m, sp.min_mu, sp.status, sp.treated_m, sp.untreated_m, "
                "ST_AsGeoJSON(sp.geom, 7) AS gj FROM slippery_spots sp "
                "JOIN trucks tr ON tr.id = sp.truck_id "
                "WHERE sp.t_end >= :since AND sp.t_start < :until AND (CAST(:w AS float8) IS NULL "
                "OR sp.geom && ST_MakeEnvelope(:w, :s, :e, :n, 4326)) "
                "ORDER BY sp.t_start, sp.id LIMIT :lim"
            ),
            {
                "since": window.since,
                "until": window.until,
                "lim": MAX_SPOTS,
                **dict(zip("wsen", bbox or (None,) * 4, strict=True)),
            },
        ).all()
    )


def _group(passes: list[Pass]) -> list[Place]:
    """Union-find over pairs of passes whose lines overlap."""
    parent = list(range(len(passes)))

    def root(i: int) -> int:
        while parent[i] != i:
            parent[i] = parent[parent[i]]
            i = parent[i]
        return i

    zones = [p.line.buffer(SAME_PLACE_M) for p in passes]
    for i, a in enumerate(passes):
        for j in range(i + 1, len(passes)):
            b = passes[j]
            if not zones[i].intersects(b.line):
                continue
            shorter = max(min(a.line.length, b.line.length), 1.0)
            if b.line.intersection(zones[i]).length >= OVERLAP_SHARE * shorter:
                parent[root(j)] = root(i)
    groups: dict[int, Place] = {}
    for i, p in enumerate(passes):
        groups.setdefault(root(i), Place()).passes.append(p)
    return list(groups.values())


def _acks(session: Session, keys: list[tuple[int, datetime]]) -> dict[tuple[int, datetime], Any]:
    if not keys:
        return {}
    rows = session.execute(
        text(
            "SELECT run_id, spot_t_start, acknowledged_by, acknowledged_at, note "
            "FROM spot_acknowledgements WHERE run_id = ANY(:runs)"
        ),
        {"runs": sorted({k[0] for k in keys})},
    ).all()
    return {(r.run_id, r.spot_t_start): r for r in rows}


def _pass_json(p: Pass) -> dict[str, Any]:
    r = p.row
    return {
        "spot_id": r.id,
        "run_id": r.run_id,
        "truck_id": r.truck_id,
        "truck": r.truck,
        "seen_at": r.t_start.isoformat(),
        "length_m": round(r.length_m, 2),
        "min_mu": r.min_mu,
        "treatment": r.status,
        "treated_m": round(r.treated_m, 2),
        "untreated_m": round(r.untreated_m, 2),
    }


def places_geojson(session: Session, window: Window, bbox: BBox | None) -> dict[str, Any]:
    """Open and cleared places of the window (places whose passes were all treated are
    left out), newest untreated pass first, as a GeoJSON FeatureCollection."""
    rows = _spots(session, window, bbox)
    if not rows:
        return {"type": "FeatureCollection", "features": [], "meta": window.members()}
    coords = [json.loads(r.gj)["coordinates"] for r in rows]
    flat = np.asarray([c for cs in coords for c in cs], dtype=float)
    proj = LocalProjection.centred_on(flat[:, 0], flat[:, 1])

    def local(cs: list[list[float]]) -> ShapelyLine:
        x, y = proj.forward([c[0] for c in cs], [c[1] for c in cs])
        return ShapelyLine(np.column_stack([x, y]))

    passes = [Pass(r, local(c)) for r, c in zip(rows, coords, strict=True)]
    landed = treated.landed_in(session, window, bbox)
    landed_lines = [(x, local(x.coordinates)) for x in landed]
    places = [p for p in _group(passes) if any(x.untreated for x in p.passes)]
    last_bad = {id(p): [x for x in p.passes if x.untreated][-1] for p in places}
    acks = _acks(session, [(b.row.run_id, b.row.t_start) for b in last_bad.values()])
    features = []
    for place in places:
        bad = last_bad[id(place)]
        cleared = _cleared_by(place, bad, landed_lines)
        ack = acks.get((bad.row.run_id, bad.row.t_start))
        features.append(
            {
                "type": "Feature",
                "id": bad.row.id,
                "geometry": {
                    "type": "LineString",
                    "coordinates": json.loads(bad.row.gj)["coordinates"],
                },
                "properties": {
                    **_pass_json(bad),
                    "status": "cleared" if cleared else "open",
                    "cleared_by": cleared,
                    "passes": [_pass_json(x) for x in reversed(place.passes)],
                    "acknowledged": None
                    if ack is None
                    else {
                        "by": ack.acknowledged_by,
                        "at": ack.acknowledged_at.isoformat(),
                        "note": ack.note,
                    },
                },
            }
        )
    names: dict[int, str] = {
        r.id: r.name for r in session.execute(text("SELECT id, name FROM trucks"))
    }
    for f in features:
        if f["properties"]["cleared_by"]:
            c = f["properties"]["cleared_by"]
            c["truck"] = names.get(c["truck_id"])
    features.sort(key=lambda f: f["properties"]["seen_at"], reverse=True)
    return {"type": "FeatureCollection", "features": features, "meta": window.members()}


def _cleared_by(
    place: Place, bad: Pass, landed: list[tuple[treated.Landed, ShapelyLine]]
) -> dict[str, Any] | None:
    """The later pass that treated the place, if one did."""
    later = [x for x in place.passes if x.row.t_start > bad.row.t_start]
    if later and not later[-1].untreated:
        r = later[-1].row
        return {"how": "treated pass", "truck_id": r.truck_id, "at": r.t_start.isoformat()}
    zone = bad.line.buffer(SAME_PLACE_M)
    after = [(x, ln) for x, ln in landed if x.t_start > bad.row.t_end and ln.intersects(zone)]
    if not after:
        return None
    covered = unary_union([ln.buffer(SAME_PLACE_M) for _, ln in after])
    if bad.line.intersection(covered).length >= CLEARED_SHARE * max(bad.line.length, 1e-6):
        first = min(after, key=lambda xl: xl[0].t_start)[0]
        return {
            "how": "material landed",
            "truck_id": first.truck_id,
            "at": first.t_start.isoformat(),
        }
    return None


def acknowledge(session: Session, spot_id: int, by: str, note: str) -> SpotAcknowledgement:
    """Record that ``by`` saw the spot (its place's latest untreated pass)."""
    row = session.execute(
        text("SELECT run_id, t_start FROM slippery_spots WHERE id = :s"), {"s": spot_id}
    ).one_or_none()
    if row is None:
        raise NotFoundError(f"slippery spot {spot_id} does not exist (or the map was refreshed)")
    ack = session.execute(
        text(
            "INSERT INTO spot_acknowledgements (run_id, spot_t_start, acknowledged_by, note) "
            "VALUES (:r, :t, :by, :note) ON CONFLICT (run_id, spot_t_start) DO UPDATE SET "
            "acknowledged_by = :by, note = :note, acknowledged_at = now() "
            "RETURNING acknowledged_by, acknowledged_at, note"
        ),
        {"r": row.run_id, "t": row.t_start, "by": by[:64], "note": note},
    ).one()
    session.commit()
    return SpotAcknowledgement(
        spot_id=spot_id, by=ack.acknowledged_by, at=ack.acknowledged_at, note=ack.note
    )
