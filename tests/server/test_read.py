"""Read side: trucks with last state and report age, runs with paging, a run's track."""

from __future__ import annotations

from datetime import UTC, datetime, timedelta

import numpy as np
from fastapi.testclient import TestClient
from pyproj import Geod

from server.models import Role
from tests.server.fleet import Accounts, body, make_batch


def _upload(client: TestClient, accounts: Accounts, batch: dict, truck: str = "plow-1") -> dict:
    headers = {**accounts.headers(Role.TRUCK, truck), "Content-Type": "application/json"}
    r = client.post("/api/v1/uploads", content=body(batch), headers=headers)
    assert r.status_code == 201, r.text
    return r.json()


def test_trucks_list_shows_last_position_state_and_age(
    client: TestClient, accounts: Accounts
) -> None:
    accounts.truck("plow-2")  # never reported
    batch = make_batch(12, start=datetime.now(UTC) - timedelta(minutes=5))
    last = batch["observations"][-1]
    last.update(applicator_on=True, applicator_reason="lookahead", mu=0.21)
    _upload(client, accounts, batch)
    trucks = client.get("/api/v1/trucks", headers=accounts.headers(Role.SUPERVISOR)).json()
    assert [t["name"] for t in trucks] == ["plow-1", "plow-2"]
    state = trucks[0]["state"]
    assert state["position"] == {"lat": last["lat"], "lon": last["lon"]}
    assert state["applicator_on"] is True and state["applicator_reason"] == "lookahead"
    np.testing.assert_allclose(state["mu"], 0.21, rtol=1e-6)
    assert 0 <= state["last_report_age_s"] < 60
    assert trucks[0]["wheel_to_applicator_m"] == 3.5
    assert (
        trucks[1]["state"]["position"] is None and trucks[1]["state"]["last_report_age_s"] is None
    )
    one = client.get(f"/api/v1/trucks/{trucks[0]['id']}", headers=accounts.headers(Role.OPERATOR))
    assert one.json()["state"]["position"] == state["position"]
    assert (
        client.get("/api/v1/trucks/9999", headers=accounts.headers(Role.ADMIN)).status_code == 404
    )


def test_admin_creates_and_edits_trucks(client: TestClient, accounts: Accounts) -> None:
    admin = accounts.headers(Role.ADMIN)
    spec = {"name": "plow-9", "applicator_kind": "conventional", "wheel_to_applicator_m": 4.2}
    r = client.post("/api/v1/trucks", json=spec, headers=admin)
    assert r.status_code == 201 and r.json()["token"].startswith("fmt_")
    truck_id = r.json()["id"]
    assert client.post("/api/v1/trucks", json=spec, headers=admin).status_code == 409
    r = client.patch(
        f"/api/v1/trucks/{truck_id}", json={"wheel_to_applicator_m": 5.0}, headers=admin
    )
    assert r.status_code == 200 and r.json()["wheel_to_applicator_m"] == 5.0
    assert "token" not in client.get(f"/api/v1/trucks/{truck_id}", headers=admin).json()
    r = client.patch(f"/api/v1/trucks/{truck_id}", json={"route_id": 12345}, headers=admin)
    assert r.status_code == 422 and "route_id" in r.json()["detail"]
    bad = client.post("/api/v1/trucks", json={**spec, "applicator_kind": "bucket"}, headers=admin)
    assert bad.status_code == 422 and bad.json()["errors"][0]["field"] == "applicator_kind"


def test_runs_list_filters_and_pages(client: TestClient, accounts: Accounts) -> None:
    now = datetime.now(UTC)
    for i in range(3):
        _upload(client, accounts, make_batch(5, run_id=f"r{i}", start=now - timedelta(hours=5 - i)))
    _upload(
        client, accounts, make_batch(5, run_id="other", start=now - timedelta(hours=1)), "plow-2"
    )
    sup = accounts.headers(Role.SUPERVISOR)
    page = client.get("/api/v1/runs", params={"limit": 2}, headers=sup).json()
    assert page["total"] == 4 and len(page["items"]) == 2
    assert [r["client_run_id"] for r in page["items"]] == ["other", "r2"]  # newest first
    truck1 = accounts.truck_ids["plow-1"]
    mine = client.get("/api/v1/runs", params={"truck_id": truck1}, headers=sup).json()
    assert [r["client_run_id"] for r in mine["items"]] == ["r2", "r1", "r0"]
    since = (now - timedelta(hours=3, minutes=30)).isoformat()
    recent = client.get(
        "/api/v1/runs", params={"truck_id": truck1, "since": since}, headers=sup
    ).json()
    assert [r["client_run_id"] for r in recent["items"]] == ["r2"]
    bad = client.get("/api/v1/runs", params={"limit": 0}, headers=sup)
    assert bad.status_code == 422 and bad.json()["errors"][0]["field"] == "limit"


def test_track_is_geojson_with_mu_profile_and_distances(
    client: TestClient, accounts: Accounts
) -> None:
    batch = make_batch(30, seed=7)
    ack = _upload(client, accounts, batch)
    r = client.get(f"/api/v1/runs/{ack['run_id']}/track", headers=accounts.headers(Role.SUPERVISOR))
    assert r.status_code == 200
    feature = r.json()
    assert feature["type"] == "Feature" and feature["geometry"]["type"] == "LineString"
    coords = np.array(feature["geometry"]["coordinates"])
    obs = batch["observations"]
    np.testing.assert_allclose(coords, [[o["lon"], o["lat"]] for o in obs], atol=1e-9)
    profile = feature["properties"]["coordinateProperties"]
    np.testing.assert_allclose(profile["mu"], [o["mu"] for o in obs], rtol=1e-6)
    _, _, steps = Geod(ellps="WGS84").inv(
        coords[:-1, 0], coords[:-1, 1], coords[1:, 0], coords[1:, 1]
    )
    expected = np.concatenate([[0.0], np.cumsum(steps)])
    np.testing.assert_allclose(profile["distance_m"], expected, rtol=1e-3)
    np.testing.assert_allclose(feature["properties"]["length_m"], expected[-1], rtol=1e-3)
    assert profile["applicator_on"] == [o["applicator_on"] for o in obs]
    np.testing.assert_allclose(
        feature["properties"]["mu_min"], min(o["mu"] for o in obs), rtol=1e-6
    )
    missing = client.get("/api/v1/runs/424242/track", headers=accounts.headers(Role.SUPERVISOR))
    assert missing.status_code == 404 and missing.json()["title"] == "Not found"
