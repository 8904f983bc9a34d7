"""Where material landed: the treated stretches of the runs in a time window, as GeoJSON.

The same landing model judges the slippery spots (``map_refresh.refresh_run``): material
commanded at t lands at ``s(t + delay_s) − wheel_to_applicator_m`` along the wheel's path
(report §3.3, ``domain.landing``; ``delay_s`` counts a spinner's fall), with the truck's
own offset, delay and drop height from the trucks table; so a spot listed as "partly treated,
19 m untreated" shows its 19 m as a gap in this layer.
"""

from __future__ import annotations

from dataclasses import dataclass
from datetime import datetime, timedelta
from typing import Any

import numpy as np
from sqlalchemy import text
from sqlalchemy.orm import Session

from server.services import map_refresh
from server.services.friction_map import BBox, Window

MAX_RUNS = 200
"""runs read for one answer at most (a window and bbox with more answer the newest ones)"""


@dataclass(frozen=True)
class Landed:
    """A stretch of road where one run's material landed."""

    run_id: int
    truck_id: int
    t_start: datetime
    t_end: datetime
    length_m: float
    coordinates: list[list[float]]


def _runs_in(session: Session, window: Window, bbox: BBox | None) -> list[int]:
    return list(
        session.execute(
            text(
                "SELECT run_id FROM observations WHERE t >= :since AND t < :until "
                "AND (CAST(:w AS float8) IS NULL OR geom && ST_MakeEnvelope(:w, :s, :e, :n, 4326))"
                " GROUP BY run_id ORDER BY max(t) DESC LIMIT :lim"
            ),
            {
                "since": window.since,
                "until": window.until,
                "lim": MAX_RUNS,
                **dict(zip("wsen", bbox or (None,) * 4, strict=True)),
            },
        ).scalars()
    )


def run_landed(session: Session, run_id: int, window: Window) -> list[Landed]:
    """The run's landed stretches that were laid down within the window."""
    run = map_refresh.load_run(session, run_id)
    if run is None or run.t_s.size < 2:
        return []
    s, landed = map_refresh.run_landing(run)
    t0 = run.t[0]
    out = []
    for a, b in landed:
        a, b = max(a, 0.0), min(b, float(s[-1]))
        if b - a <= 0:
            continue
        t_a, t_b = (t0 + timedelta(seconds=float(x)) for x in np.interp([a, b], s, run.t_s))
        if t_b < window.since or t_a >= window.until:
            continue
        inner = (s > a) & (s < b)
        ss = np.concatenate([[a], s[inner], [b]])
        lon = np.interp(ss, s, run.lon)
        lat = np.interp(ss, s, run.lat)
        coords = [[round(float(x), 7), round(float(y), 7)] for x, y in zip(lon, lat, strict=True)]
        out.append(Landed(run_id, run.truck_id, t_a, t_b, round(b - a, 2), coords))
    return out


def _in_bbox(coords: list[list[float]], bbox: BBox | None) -> bool:
    if bbox is None:
        return True
    w, s, e, n = bbox
    return any(w <= x <= e and s <= y <= n for x, y in coords)


def landed_in(session: Session, window: Window, bbox: BBox | None) -> list[Landed]:
    out: list[Landed] = []
    for run_id in _runs_in(session, window, bbox):
        out.extend(x for x in run_landed(session, run_id, window) if _in_bbox(x.coordinates, bbox))
    return out


def treated_geojson(session: Session, window: Window, bbox: BBox | None) -> dict[str, Any]:
    """The window's landed stretches as a FeatureCollection (one LineString each)."""
    names: dict[int, str] = {
        r.id: r.name for r in session.execute(text("SELECT id, name FROM trucks"))
    }
    features = [
        {
            "type": "Feature",
            "geometry": {"type": "LineString", "coordinates": x.coordinates},
            "properties": {
                "run_id": x.run_id,
                "truck_id": x.truck_id,
                "truck": names.get(x.truck_id),
                "t_start": x.t_start.isoformat(),
                "t_end": x.t_end.isoformat(),
                "length_m": x.length_m,
            },
        }
        for x in landed_in(session, window, bbox)
    ]
    return {"type": "FeatureCollection", "features": features, "meta": window.members()}
