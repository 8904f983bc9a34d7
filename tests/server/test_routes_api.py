"""Routes and treatment segments over HTTP on real PostGIS, with known geometry."""

from __future__ import annotations

import uuid
from datetime import UTC, datetime, timedelta

import numpy as np
import pytest
from fastapi.testclient import TestClient

from server.models import Role
from tests.server.fleet import Accounts, iso
from tests.server.map_seed import PROJ, create_route, route_line

OP = Role.OPERATOR


def curve_xy(radius_m: float = 200.0, step_m: float = 2.0) -> np.ndarray:
    """600 m north, a 90° right arc of ``radius_m`` (turning east), 600 m east."""
    pts = [(0.0, y) for y in np.arange(0.0, 600.0, step_m)]
    pts += [
        (radius_m * (1 - np.cos(a)), 600 + radius_m * np.sin(a))
        for a in np.arange(0.0, np.pi / 2, step_m / radius_m)
    ]
    pts += [(radius_m + x, 600 + radius_m) for x in np.arange(0.0, 600.0, step_m)]
    return np.asarray(pts)


def upload_track(
    client: TestClient,
    accounts: Accounts,
    xy: np.ndarray,
    run: str,
    alt_m: np.ndarray | None = None,
) -> int:
    lon, lat = PROJ.inverse(xy[:, 0], xy[:, 1])
    t0 = datetime.now(UTC) - timedelta(hours=2)
    obs = [
        {"t": iso(t0 + timedelta(seconds=0.2 * i)), "lat": float(la), "lon": float(lo), "mu": 0.7}
        for i, (lo, la) in enumerate(zip(lon, lat, strict=True))
    ]
    if alt_m is not None:  # NaN: this point's fix had no altitude
        for o, z in zip(obs, alt_m, strict=True):
            if np.isfinite(z):
                o["alt_m"] = round(float(z), 1)
    r = client.post(
        "/api/v1/uploads",
        json={"batch_id": str(uuid.uuid4()), "run_id": run, "observations": obs},
        headers=accounts.headers(Role.TRUCK),
    )
    assert r.status_code in (200, 201), r.text
    return int(r.json()["run_id"])


def test_route_from_a_run_gets_one_auto_curve_of_the_right_radius(
    client: TestClient, accounts: Accounts
) -> None:
    rng = np.random.default_rng(4)
    xy = curve_xy()
    run_id = upload_track(client, accounts, xy + rng.normal(0.0, 0.5, xy.shape), "curve-run")
    r = client.post(
        "/api/v1/routes/from-run",
        json={"run_id": run_id, "name": "county 12"},
        headers=accounts.headers(OP),
    )
    assert r.status_code == 201, r.text
    route = r.json()
    np.testing.assert_allclose(route["length_m"], 1200 + 100 * np.pi, rtol=0.01)
    assert route["piece_count"] == int(np.ceil(route["length_m"] / 50))
    assert route["has_elevation"] is False
    (curve,) = route["segments"]
    assert (curve["kind"], curve["source"], curve["params"]["direction"]) == (
        "curve",
        "auto",
        "right",
    )
    np.testing.assert_allclose(curve["params"]["radius_m"], 200.0, rtol=0.05)
    assert 560 <= curve["start_m"] <= 610 and 900 <= curve["end_m"] <= 960
    assert len(curve["geometry"]["coordinates"]) >= 2


def test_a_recorded_track_with_altitude_gets_a_grade_segment(
    client: TestClient, accounts: Accounts
) -> None:
    y = np.arange(0.0, 3200.0, 10.0)
    z = 250 + np.clip(y - 1000, 0, 1200) * 0.06
    lon, lat = PROJ.inverse(0 * y, y)
    coords = [[float(a), float(b), float(c)] for a, b, c in zip(lon, lat, z, strict=True)]
    r = client.post(
        "/api/v1/routes",
        json={
            "name": "hill",
            "geometry": {"type": "LineString", "coordinates": coords},
            "auto_segments": True,
        },
        headers=accounts.headers(OP),
    )
    assert r.status_code == 201, r.text
    (grade,) = r.json()["segments"]
    assert grade["kind"] == "grade" and r.json()["has_elevation"] is True
    np.testing.assert_allclose(grade["params"]["grade_pct"], 6.0, atol=0.5)
    np.testing.assert_allclose([grade["start_m"], grade["end_m"]], [1000, 2200], atol=120)


def test_route_from_a_run_with_gga_altitude_gets_its_grade(
    client: TestClient, accounts: Accounts
) -> None:
    """A straight 3.2 km run climbing 6 % from 1000 m to 2200 m, GPS noise 3 m, altitude
    noise 5 m, every 20th altitude missing: one grade segment of 6 %, no curve."""
    rng = np.random.default_rng(8)
    y = np.arange(0.0, 3200.0, 5.0)
    xy = np.column_stack([0 * y, y]) + rng.normal(0.0, 3.0, (y.size, 2))
    z = 250 + np.clip(y - 1000, 0, 1200) * 0.06 + rng.normal(0.0, 5.0, y.size)
    z[5::20] = np.nan
    run_id = upload_track(client, accounts, xy, "hill-run", alt_m=z)
    page = client.get(
        "/api/v1/maps/observations",
        params={"run_id": run_id, "limit": 5},
        headers=accounts.headers(Role.SUPERVISOR),
    )
    assert page.status_code == 200, page.text
    stored = [f["properties"]["alt_m"] for f in page.json()["features"]]
    assert stored[0] == pytest.approx(z[0], abs=0.06) and stored[1:] == pytest.approx(
        z[1:5], abs=0.06
    )
    r = client.post(
        "/api/v1/routes/from-run",
        json={"run_id": run_id, "name": "hill from gps"},
        headers=accounts.headers(OP),
    )
    assert r.status_code == 201, r.text
    route = r.json()
    assert route["has_elevation"] is True
    (grade,) = route["segments"]
    assert grade["kind"] == "grade" and grade["source"] == "auto"
    np.testing.assert_allclose(grade["params"]["grade_pct"], 6.0, atol=0.5)
    np.testing.assert_allclose([grade["start_m"], grade["end_m"]], [1000, 2200], atol=120)


def test_route_crud_and_roles(client: TestClient, accounts: Accounts) -> None:
    route = create_route(client, accounts)
    assert route["piece_count"] == 20 and route["segments"] == []
    rid = route["id"]
    listed = client.get("/api/v1/routes", headers=accounts.headers(Role.SUPERVISOR)).json()
    assert [r["name"] for r in listed["items"]] == ["north"]
    body = {"name": "x", "geometry": {"type": "LineString", "coordinates": route_line()}}
    assert (
        client.post(
            "/api/v1/routes", json=body, headers=accounts.headers(Role.SUPERVISOR)
        ).status_code
        == 403
    )
    assert (
        client.post("/api/v1/routes", json=body, headers=accounts.headers(Role.TRUCK)).status_code
        == 403
    )
    assert client.post("/api/v1/routes", json=body).status_code == 401
    dup = client.post(
        "/api/v1/routes", json={**body, "name": "north"}, headers=accounts.headers(OP)
    )
    assert dup.status_code == 409 and dup.json()["errors"][0]["field"] == "name"
    r = client.patch(
        f"/api/v1/routes/{rid}", json={"name": "north-2"}, headers=accounts.headers(OP)
    )
    assert r.status_code == 200 and r.json()["name"] == "north-2"
    # a new, shorter line: pieces rebuilt
    r = client.patch(
        f"/api/v1/routes/{rid}",
        json={"geometry": {"type": "LineString", "coordinates": route_line(400.0)}},
        headers=accounts.headers(OP),
    )
    assert r.status_code == 200 and r.json()["piece_count"] == 8
    assert (
        client.delete(
            f"/api/v1/routes/{rid}", headers=accounts.headers(Role.SUPERVISOR)
        ).status_code
        == 403
    )
    assert client.delete(f"/api/v1/routes/{rid}", headers=accounts.headers(OP)).status_code == 204
    gone = client.get(f"/api/v1/routes/{rid}", headers=accounts.headers(OP))
    assert gone.status_code == 404 and gone.headers["content-type"].startswith(
        "application/problem"
    )


def test_bad_route_bodies_name_the_field(client: TestClient, accounts: Accounts) -> None:
    bad = route_line()
    bad[1] = [200.0, 45.0]
    r = client.post(
        "/api/v1/routes",
        json={"name": "bad", "geometry": {"type": "LineString", "coordinates": bad}},
        headers=accounts.headers(OP),
    )
    assert r.status_code == 422 and "coordinates[1]" in r.text
    r = client.post(
        "/api/v1/routes/from-run", json={"run_id": 999, "name": "n"}, headers=accounts.headers(OP)
    )
    assert r.status_code == 422 and r.json()["errors"][0]["field"] == "run_id"
    rid = create_route(client, accounts)["id"]
    r = client.put(
        f"/api/v1/routes/{rid}/trucks", json={"truck_ids": [12345]}, headers=accounts.headers(OP)
    )
    assert r.status_code == 422 and r.json()["errors"][0]["field"] == "truck_ids[0]"


def test_segments_manual_auto_and_regenerate(client: TestClient, accounts: Accounts) -> None:
    rng = np.random.default_rng(5)
    xy = curve_xy()
    run_id = upload_track(client, accounts, xy + rng.normal(0.0, 0.5, xy.shape), "seg-run")
    route = client.post(
        "/api/v1/routes/from-run",
        json={"run_id": run_id, "name": "c"},
        headers=accounts.headers(OP),
    ).json()
    rid, (auto,) = route["id"], route["segments"]
    base = f"/api/v1/routes/{rid}/segments"
    stop = client.post(
        base, json={"kind": "stop_sign", "start_m": 100, "end_m": 130}, headers=accounts.headers(OP)
    )
    assert stop.status_code == 201, stop.text
    np.testing.assert_allclose(stop.json()["length_m"], 30.0)
    assert stop.json()["source"] == "manual"
    # a bridge given as a line along the route: its ends are projected onto the route
    lon, lat = PROJ.inverse(np.array([3.0, -2.0]), np.array([200.0, 260.0]))
    line = {"type": "LineString", "coordinates": [[lon[0], lat[0]], [lon[1], lat[1]]]}
    bridge = client.post(
        base, json={"kind": "bridge", "geometry": line}, headers=accounts.headers(OP)
    )
    assert bridge.status_code == 201, bridge.text
    np.testing.assert_allclose(
        [bridge.json()["start_m"], bridge.json()["end_m"]], [200, 260], atol=1.5
    )
    bad = client.post(
        base, json={"kind": "bridge", "start_m": 50, "end_m": 10}, headers=accounts.headers(OP)
    )
    assert bad.status_code == 422
    bad = client.post(
        base, json={"kind": "volcano", "start_m": 1, "end_m": 2}, headers=accounts.headers(OP)
    )
    assert bad.status_code == 422 and bad.json()["errors"][0]["field"] == "kind"
    # disabling keeps an auto segment auto; moving it makes it manual
    seg = f"{base}/{auto['id']}"
    r = client.patch(seg, json={"enabled": False}, headers=accounts.headers(OP))
    assert r.json()["enabled"] is False and r.json()["source"] == "auto"
    r = client.patch(seg, json={"start_m": auto["start_m"] - 20}, headers=accounts.headers(OP))
    assert r.json()["source"] == "manual"
    np.testing.assert_allclose(r.json()["start_m"], auto["start_m"] - 20, atol=0.01)
    # regenerating replaces only auto segments: the moved curve (now manual) and the others stay
    r = client.patch(
        f"/api/v1/routes/{rid}", json={"regenerate_auto": True}, headers=accounts.headers(OP)
    )
    kinds = sorted((s["kind"], s["source"]) for s in r.json()["segments"])
    assert kinds == [
        ("bridge", "manual"),
        ("curve", "auto"),
        ("curve", "manual"),
        ("stop_sign", "manual"),
    ]
    assert (
        client.delete(f"{base}/{stop.json()['id']}", headers=accounts.headers(OP)).status_code
        == 204
    )
    assert (
        client.get(f"{base}/{stop.json()['id']}", headers=accounts.headers(OP)).status_code == 404
    )
    other = create_route(client, accounts, name="other")["id"]
    assert (
        client.get(
            f"/api/v1/routes/{other}/segments/{bridge.json()['id']}", headers=accounts.headers(OP)
        ).status_code
        == 404
    )
    fc = client.get("/api/v1/segments", headers=accounts.headers(Role.SUPERVISOR)).json()
    assert fc["type"] == "FeatureCollection" and len(fc["features"]) == 3
    assert {f["properties"]["kind"] for f in fc["features"]} == {"bridge", "curve"}


@pytest.mark.parametrize("radius_m", [150.0, 300.0])
def test_radius_threshold_is_configurable(
    client: TestClient, accounts: Accounts, radius_m: float
) -> None:
    xy = curve_xy(radius_m=radius_m)
    run_id = upload_track(client, accounts, xy, f"r{radius_m}")
    r = client.post(
        "/api/v1/routes/from-run",
        json={"run_id": run_id, "name": f"r{radius_m}", "auto": {"curve_radius_max_m": 250}},
        headers=accounts.headers(OP),
    )
    assert r.status_code == 201, r.text
    assert len(r.json()["segments"]) == (1 if radius_m < 250 else 0)


def test_roles_matrix_for_map_and_route_endpoints(client: TestClient, accounts: Accounts) -> None:
    """Each issue-6 endpoint: a role that may (not 401/403) and roles that may not (403)."""
    route = create_route(client, accounts)
    rid = route["id"]
    seg = client.post(
        f"/api/v1/routes/{rid}/segments",
        json={"kind": "bridge", "start_m": 10, "end_m": 20},
        headers=accounts.headers(OP),
    ).json()["id"]
    accounts.truck("plow-1")
    run_id = upload_track(client, accounts, curve_xy()[:200], "roles")
    readers = {Role.ADMIN, Role.OPERATOR, Role.SUPERVISOR}
    editors = {Role.ADMIN, Role.OPERATOR}
    line = {"type": "LineString", "coordinates": route_line()}
    matrix = [
        ("GET", "/api/v1/maps/pieces", readers, None),
        ("GET", "/api/v1/maps/observations", readers, None),
        ("GET", "/api/v1/maps/spots", readers, None),
        ("GET", "/api/v1/maps/figures", readers, None),
        ("GET", "/api/v1/maps/tiles/1/0/0.mvt", readers, None),
        ("GET", "/api/v1/maps/export.csv", readers, None),
        ("GET", f"/api/v1/maps/runs/{run_id}/export.gpx", readers, None),
        ("GET", "/api/v1/segments", readers, None),
        ("GET", "/api/v1/routes", readers, None),
        ("GET", f"/api/v1/routes/{rid}", readers, None),
        ("GET", f"/api/v1/routes/{rid}/segments", readers, None),
        ("GET", f"/api/v1/routes/{rid}/segments/{seg}", readers, None),
        ("PATCH", f"/api/v1/routes/{rid}", editors, {"description": "d"}),
        ("PUT", f"/api/v1/routes/{rid}/trucks", editors, {"truck_ids": []}),
        ("POST", f"/api/v1/routes/{rid}/publish", editors, None),
        (
            "POST",
            f"/api/v1/routes/{rid}/segments",
            editors,
            {"kind": "custom", "start_m": 1, "end_m": 2},
        ),
        ("PATCH", f"/api/v1/routes/{rid}/segments/{seg}", editors, {"enabled": False}),
        ("POST", "/api/v1/routes", editors, {"name": "n-{role}", "geometry": line}),
        ("POST", "/api/v1/routes/from-run", editors, {"run_id": run_id, "name": "r-{role}"}),
        ("GET", f"/api/v1/routes/packages/{accounts.truck_ids['plow-1']}", readers, None),
        ("GET", "/api/v1/routes/packages/mine", {Role.TRUCK}, None),
    ]
    for role in (Role.ADMIN, Role.OPERATOR, Role.SUPERVISOR, Role.TRUCK):
        for method, path, allowed, body in matrix:
            payload = None
            if body is not None:
                payload = {
                    k: v.format(role=role.value) if isinstance(v, str) else v
                    for k, v in body.items()
                }
            r = client.request(method, path, json=payload, headers=accounts.headers(role))
            where = f"{method} {path} as {role.value}"
            if role in allowed:
                assert r.status_code < 400, f"{where}: {r.status_code} {r.text}"
            else:
                assert r.status_code == 403, f"{where}: {r.status_code}"
        assert client.request("GET", matrix[0][1]).status_code == 401
    for path in (f"/api/v1/routes/{rid}/segments/{seg}", f"/api/v1/routes/{rid}"):
        assert client.delete(path, headers=accounts.headers(Role.SUPERVISOR)).status_code == 403
        assert client.delete(path, headers=accounts.headers(Role.TRUCK)).status_code == 403
        assert client.delete(path, headers=accounts.headers(OP)).status_code == 204


def test_a_drawn_line_is_densified_for_auto_segments(
    client: TestClient, accounts: Accounts
) -> None:
    """Five clicks around a 200 m corner: densified, the corner is found; a straight
    two-click line has no segment (and is no error)."""
    a = np.linspace(0, np.pi / 2, 3)
    xy = [(0.0, -400.0), *[(200 * (1 - np.cos(v)), 200 * np.sin(v)) for v in a], (600.0, 200.0)]
    lon, lat = PROJ.inverse(np.array([p[0] for p in xy]), np.array([p[1] for p in xy]))
    coords = [[float(x), float(y)] for x, y in zip(lon, lat, strict=True)]
    r = client.post(
        "/api/v1/routes",
        json={
            "name": "clicks",
            "auto_segments": True,
            "geometry": {"type": "LineString", "coordinates": coords},
        },
        headers=accounts.headers(OP),
    )
    assert r.status_code == 201, r.text
    assert [s["kind"] for s in r.json()["segments"]] == ["curve"]
    r = client.post(
        "/api/v1/routes",
        json={
            "name": "straight",
            "auto_segments": True,
            "geometry": {"type": "LineString", "coordinates": [coords[0], coords[1]]},
        },
        headers=accounts.headers(OP),
    )
    assert r.status_code == 201 and r.json()["segments"] == []
