"""A route from a run on real PostGIS: a quarter hour of 1 Hz city driving with stops, a
parking-lot loop and a hill gives a line on the road and consistent segments."""

from __future__ import annotations

import uuid
from datetime import UTC, datetime, timedelta

import numpy as np
from fastapi.testclient import TestClient
from shapely import LineString, Point

from server.models import Role
from tests.server.drives import CITY_LONG, PROJ, Drive, drive
from tests.server.fleet import Accounts, iso


def upload_drive(client: TestClient, accounts: Accounts, d: Drive, run: str) -> int:
    lon, lat = d.lonlat()
    t0 = datetime.now(UTC) - timedelta(hours=3)
    obs = [
        {
            "t": iso(t0 + timedelta(seconds=float(t))),
            "lat": float(la),
            "lon": float(lo),
            "mu": 0.7,
            "alt_m": round(float(z), 1),
        }
        for t, lo, la, z in zip(d.t_s, lon, lat, d.z_m, strict=True)
    ]
    r = client.post(
        "/api/v1/uploads",
        json={"batch_id": str(uuid.uuid4()), "run_id": run, "observations": obs},
        headers=accounts.headers(Role.TRUCK),
    )
    assert r.status_code in (200, 201), r.text
    return int(r.json()["run_id"])


def test_route_from_a_city_drive_follows_the_road(client: TestClient, accounts: Accounts) -> None:
    d = drive(CITY_LONG, seed=11, lot_after_m=5000.0)
    run_id = upload_drive(client, accounts, d, "city-drive")
    r = client.post(
        "/api/v1/routes/from-run",
        json={"run_id": run_id, "name": "city"},
        headers=accounts.headers(Role.OPERATOR),
    )
    assert r.status_code == 201, r.text
    route = r.json()
    truth = d.road_driven.length
    assert abs(route["length_m"] / truth - 1) <= 0.01, (route["length_m"], truth)
    coords = np.asarray(route["geometry"]["coordinates"])
    x, y = PROJ.forward(coords[:, 0], coords[:, 1])
    line = LineString(np.column_stack([x, y]))
    off = np.asarray([line.distance(Point(a, b)) for a, b in zip(d.x_m, d.y_m, strict=True)])
    assert np.mean(off[d.moving] > 10.0) <= 0.02
    for seg in route["segments"]:
        p = seg["params"]
        if seg["kind"] == "curve":
            assert 12.0 <= p["min_radius_m"] <= p["radius_m"], p
        else:
            assert abs(p["max_grade_pct"]) >= abs(p["grade_pct"]), p
