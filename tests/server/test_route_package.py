"""Route packages: a truck's routes, enabled segments and recent spots, with an ETag."""

from __future__ import annotations

from datetime import UTC, datetime, timedelta

import numpy as np
from fastapi.testclient import TestClient

from edge_agent.gps.geo import bearing_deg, destination
from edge_agent.runtime.route import ZoneTracker, parse_package
from server.models import Role
from tests.server.fleet import Accounts
from tests.server.map_seed import ICE, RunPlan, create_route, upload_run

MINE = "/api/v1/routes/packages/mine"


def _setup(client: TestClient, accounts: Accounts) -> dict:
    route = create_route(client, accounts)
    rid = route["id"]
    op = accounts.headers(Role.OPERATOR)
    segs = [
        client.post(
            f"/api/v1/routes/{rid}/segments",
            json={"kind": kind, "start_m": a, "end_m": b, "enabled": enabled},
            headers=op,
        ).json()
        for kind, a, b, enabled in (("stop_sign", 100, 130, True), ("bridge", 600, 680, False))
    ]
    accounts.truck("plow-1")
    accounts.truck("plow-9")  # drives nothing
    r = client.put(
        f"/api/v1/routes/{rid}/trucks",
        json={"truck_ids": [accounts.truck_ids["plow-1"]]},
        headers=op,
    )
    assert r.status_code == 200 and r.json()["truck_ids"] == [accounts.truck_ids["plow-1"]]
    upload_run(
        client,
        accounts.headers(Role.TRUCK, "plow-9"),
        RunPlan(datetime.now(UTC) - timedelta(hours=2), [(ICE[0], ICE[1], 0.2)], seed=7),
        "ice",
    )
    assert client.post(f"/api/v1/routes/{rid}/publish", headers=op).status_code == 200
    return {"route": route, "segments": segs}


def test_package_has_enabled_segments_and_the_fleets_spots_on_the_route(
    client: TestClient, accounts: Accounts
) -> None:
    data = _setup(client, accounts)
    r = client.get(MINE, headers=accounts.headers(Role.TRUCK, "plow-1"))
    assert r.status_code == 200, r.text
    pkg = r.json()
    assert pkg["format"] == "route-package/1" and pkg["version"] == 1
    assert r.headers["etag"] == pkg["etag"]
    (route,) = pkg["routes"]
    assert route["id"] == data["route"]["id"]
    np.testing.assert_allclose(route["length_m"], 1000.0, rtol=1e-3)
    assert [s["kind"] for s in route["segments"]] == ["stop_sign"]  # the bridge is disabled
    (spot,) = pkg["slippery_spots"]  # seen by another truck, on this truck's route
    assert spot["route_id"] == route["id"] and spot["treatment"] == "not"
    np.testing.assert_allclose([spot["start_m"], spot["end_m"]], ICE, atol=1.0)
    other = client.get(MINE, headers=accounts.headers(Role.TRUCK, "plow-9")).json()
    assert other["routes"] == [] and other["slippery_spots"] == []


def test_etag_gives_304_until_a_publication_makes_a_new_version(
    client: TestClient, accounts: Accounts
) -> None:
    data = _setup(client, accounts)
    truck = accounts.headers(Role.TRUCK, "plow-1")
    op = accounts.headers(Role.OPERATOR)
    first = client.get(MINE, headers=truck)
    etag = first.headers["etag"]
    again = client.get(MINE, headers={**truck, "If-None-Match": etag})
    assert again.status_code == 304 and again.content == b"" and again.headers["etag"] == etag
    # an operator saves a segment edit: the working copy changes, the package does not
    rid, seg = data["route"]["id"], data["segments"][1]
    r = client.patch(
        f"/api/v1/routes/{rid}/segments/{seg['id']}", json={"enabled": True}, headers=op
    )
    assert r.status_code == 200
    saved = client.get(MINE, headers={**truck, "If-None-Match": etag})
    assert saved.status_code == 304
    route = client.get(f"/api/v1/routes/{rid}", headers=op).json()
    (change,) = route["unpublished_changes"]
    assert change["change"] == "changed" and change["kind"] == "bridge"
    assert change["segment_id"] == seg["id"] and "now used" in change["detail"]
    # publishing makes the next version, which the truck then gets
    published = client.post(f"/api/v1/routes/{rid}/publish", headers=op).json()
    assert published["changed"] is True and published["published"]["version"] == 2
    assert published["published"]["published_by"] == "operator-user"
    assert published["version"] == 2
    changed = client.get(MINE, headers={**truck, "If-None-Match": etag})
    assert changed.status_code == 200
    assert changed.json()["version"] == 2 and changed.headers["etag"] != etag
    (pkg_route,) = changed.json()["routes"]
    assert pkg_route["version"] == 2
    assert [s["kind"] for s in pkg_route["segments"]] == ["stop_sign", "bridge"]
    stable = client.get(MINE, headers={**truck, "If-None-Match": changed.headers["etag"]})
    assert stable.status_code == 304
    route = client.get(f"/api/v1/routes/{rid}", headers=op).json()
    assert route["package_version"] == 2 and route["unpublished_changes"] == []
    # the truck's request is recorded: the editor can say who has version 2
    (fetch,) = route["published"]["fetched_by"]
    assert fetch["truck_name"] == "plow-1" and fetch["truck_id"] == accounts.truck_ids["plow-1"]
    # publishing an unchanged copy makes no new version
    again_pub = client.post(f"/api/v1/routes/{rid}/publish", headers=op).json()
    assert again_pub["changed"] is False and again_pub["published"]["version"] == 2


def test_unpublished_changes_name_what_differs(client: TestClient, accounts: Accounts) -> None:
    data = _setup(client, accounts)
    rid = data["route"]["id"]
    op = accounts.headers(Role.OPERATOR)
    stop, bridge = data["segments"]
    client.delete(f"/api/v1/routes/{rid}/segments/{stop['id']}", headers=op)
    added = client.post(
        f"/api/v1/routes/{rid}/segments",
        json={"kind": "intersection", "start_m": 300, "end_m": 330},
        headers=op,
    ).json()
    client.patch(f"/api/v1/routes/{rid}/segments/{bridge['id']}", json={"start_m": 590}, headers=op)
    client.patch(f"/api/v1/routes/{rid}", json={"name": "north (new)"}, headers=op)
    route = client.get(f"/api/v1/routes/{rid}", headers=op).json()
    got = {(c["change"], c["segment_id"]) for c in route["unpublished_changes"]}
    assert got == {
        ("renamed", None),
        ("added", added["id"]),
        ("changed", bridge["id"]),
        ("removed", stop["id"]),
    }
    moved = next(c for c in route["unpublished_changes"] if c["change"] == "changed")
    assert "moved" in moved["detail"] and (moved["was_start_m"], moved["start_m"]) == (600, 590)
    # the truck still has the published version: old name, the stop sign
    pkg = client.get(MINE, headers=accounts.headers(Role.TRUCK, "plow-1")).json()
    assert pkg["routes"][0]["name"] == "north"
    assert [s["kind"] for s in pkg["routes"][0]["segments"]] == ["stop_sign"]


def test_who_may_read_packages(client: TestClient, accounts: Accounts) -> None:
    _setup(client, accounts)
    truck_id = accounts.truck_ids["plow-1"]
    by_id = f"/api/v1/routes/packages/{truck_id}"
    assert client.get(by_id, headers=accounts.headers(Role.SUPERVISOR)).status_code == 200
    assert client.get(by_id, headers=accounts.headers(Role.TRUCK, "plow-1")).status_code == 403
    assert client.get(MINE, headers=accounts.headers(Role.SUPERVISOR)).status_code == 403
    assert client.get(MINE).status_code == 401
    missing = client.get("/api/v1/routes/packages/9999", headers=accounts.headers(Role.SUPERVISOR))
    assert missing.status_code == 404


def test_the_truck_reads_the_servers_package_with_the_same_definition(
    client: TestClient, accounts: Accounts
) -> None:
    """Round trip: the server's answer, parsed by the truck (domain.route_package), dumps
    back to the same JSON (no field lost or renamed), and its zones are the server's."""
    data = _setup(client, accounts)
    raw = client.get(MINE, headers=accounts.headers(Role.TRUCK, "plow-1")).json()
    pkg = parse_package(raw)
    assert pkg.model_dump(mode="json") == raw
    (route,) = pkg.routes
    lon0, lat0 = route.geometry.coordinates[0][:2]
    (seg,) = data["segments"][:1]
    # at the route's start, heading along it: the stop sign is 100-130 m ahead
    lon1, lat1 = route.geometry.coordinates[1][:2]
    course = float(bearing_deg(lat0, lon0, lat1, lon1))
    lat, lon = destination(lat0, lon0, course, 1.0)
    zones = ZoneTracker(pkg, ahead_m=400.0).zones(0.0, float(lat), float(lon), course)
    gis = [z for z in zones if z.zone_id == f"segment-{seg['id']}"]
    assert len(gis) == 1
    np.testing.assert_allclose([gis[0].start_m, gis[0].end_m], [99.0, 129.0], atol=1.0)
