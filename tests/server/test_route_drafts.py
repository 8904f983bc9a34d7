"""A truck's map-creation recording becomes a route with auto curves and its marks."""

from __future__ import annotations

import math

from fastapi.testclient import TestClient
from pyproj import Geod

from server.models.users import Role
from tests.server.fleet import Accounts

GEOD = Geod(ellps="WGS84")


def _recorded_track() -> list[list[float]]:
    """400 m straight east, a 90° right curve of radius 200 m, 400 m straight south."""
    lon, lat, heading = -93.2, 45.0, 90.0
    pts = [[lon, lat, 280.0]]
    legs = [(400.0, 0.0)] + [(200 * math.pi / 2 / 60, 90 / 60)] * 60 + [(400.0, 0.0)]
    for length, turn in legs:
        steps = max(1, round(length / 5))
        for _ in range(steps):
            heading += turn / steps / 2
            lon, lat, _ = GEOD.fwd(lon, lat, heading, length / steps)
            heading += turn / steps / 2
            pts.append([lon, lat, 280.0])
    return pts


def _draft(track: list[list[float]], marks: list[tuple[str, int]]) -> dict:
    features = [
        {
            "type": "Feature",
            "geometry": {"type": "LineString", "coordinates": track},
            "properties": {"kind": "route", "truck": "plow-1"},
        }
    ]
    for kind, i in marks:
        features.append(
            {
                "type": "Feature",
                "geometry": {"type": "Point", "coordinates": track[i][:2]},
                "properties": {"kind": kind, "t": 1765620000.0 + i},
            }
        )
    return {"type": "FeatureCollection", "features": features}


def test_truck_draft_becomes_a_route_with_auto_curve_and_marks(
    client: TestClient, accounts: Accounts
) -> None:
    token = accounts.truck("plow-1")
    track = _recorded_track()
    body = _draft(track, [("stop_sign", len(track) - 1), ("bridge", 40)])
    r = client.post(
        "/api/v1/routes/drafts", json=body, headers={"Authorization": f"Bearer {token}"}
    )
    assert r.status_code == 201, r.text
    route = r.json()
    assert route["name"].startswith("Draft from plow-1")
    assert route["truck_ids"] == [accounts.truck_ids["plow-1"]]
    kinds = sorted(s["kind"] for s in route["segments"])
    assert "curve" in kinds and "stop_sign" in kinds and "bridge" in kinds
    curve = next(s for s in route["segments"] if s["kind"] == "curve")
    assert curve["source"] == "auto"
    assert abs(curve["params"]["radius_m"] - 200) < 20
    stop = next(s for s in route["segments"] if s["kind"] == "stop_sign")
    assert stop["source"] == "manual"
    assert stop["end_m"] == route["length_m"] or abs(stop["end_m"] - route["length_m"]) < 1
    assert abs(stop["end_m"] - stop["start_m"] - 30) < 1  # 30 m before the stop, none after
    bridge = next(s for s in route["segments"] if s["kind"] == "bridge")
    assert abs(bridge["start_m"] - (200 - 30)) < 3 and abs(bridge["end_m"] - (200 + 10)) < 3
    # a draft arrives for review: unpublished, and not in the truck's package
    assert route["published"] is None
    assert [c["change"] for c in route["unpublished_changes"]] == ["unpublished"]
    pkg = client.get(
        "/api/v1/routes/packages/mine", headers={"Authorization": f"Bearer {token}"}
    ).json()
    assert pkg["routes"] == []
    listed = client.get("/api/v1/routes", headers=accounts.headers(Role.OPERATOR)).json()
    assert [r["published_version"] for r in listed["items"]] == [None]


def test_only_trucks_send_drafts_and_bad_marks_are_named(
    client: TestClient, accounts: Accounts
) -> None:
    body = _draft(_recorded_track(), [("stop_sign", 3)])
    assert client.post("/api/v1/routes/drafts", json=body).status_code == 401
    operator = accounts.headers(Role.OPERATOR)
    assert client.post("/api/v1/routes/drafts", json=body, headers=operator).status_code == 403
    token = accounts.truck("plow-1")
    bad = _draft(_recorded_track(), [("pothole", 3)])
    r = client.post("/api/v1/routes/drafts", json=bad, headers={"Authorization": f"Bearer {token}"})
    assert r.status_code == 422
    assert "features[1].properties.kind" in r.text and "pothole" in r.text
    assert client.get("/api/v1/routes", headers=operator).json()["items"] == []
