"""Proof of treatment against the real server: the shift report from runs uploaded through
the real upload path, with times checked by hand.

Run A (plow-1, 06:00): ice on 300-375 m with the applicator on only from 320 m (partly
treated), ice on 800-850 m with no applicator (untreated), the bridge segment 600-700 m
treated. Run B (plow-2, 06:10): the same ice on 300-375 m, applicator on 290-390 m (fully
treated), nothing on the bridge. At 10 m/s with L = 3.5 m material lands on road point p
when the wheel is at p + 3.5 m, 0.35 s after the wheel was at p.
"""

from __future__ import annotations

from datetime import UTC, datetime, timedelta

import pytest
from fastapi.testclient import TestClient
from sqlalchemy.orm import Session

from server.models import Role
from server.services import map_refresh
from tests.server.fleet import PASSWORD, Accounts, iso
from tests.server.map_seed import SPEED_MPS, RunPlan, create_route
from tests.server.material_seed import L_M, LAND_SHIFT_M, low_edges, upload

T0 = datetime(2026, 12, 16, 6, 0, tzinfo=UTC)
TB = T0 + timedelta(minutes=10)
WINDOW = {"since": iso(T0 - timedelta(hours=1)), "until": iso(T0 + timedelta(hours=1))}


def _seed(client: TestClient, accounts: Accounts, session: Session) -> int:
    route = create_route(client, accounts)
    r = client.post(
        f"/api/v1/routes/{route['id']}/segments",
        json={"kind": "bridge", "start_m": 600.0, "end_m": 700.0},
        headers=accounts.headers(Role.OPERATOR),
    )
    assert r.status_code == 201, r.text
    ice = [(300.0, 375.0, 0.2), (800.0, 850.0, 0.2)]
    a = RunPlan(start=T0, mu_at=ice, on_off_m=((320.0, 380.0), (600.0, 700.0)), noise=0.0)
    b = RunPlan(start=TB, mu_at=ice[:1], on_off_m=((290.0, 390.0),), noise=0.0)
    upload(client, accounts.headers(Role.TRUCK, "plow-1"), a, "a")
    upload(client, accounts.headers(Role.TRUCK, "plow-2"), b, "b")
    # every run's spots now (a request refreshes only for its time budget: on a loaded
    # machine the second run could still be queued when the report is read)
    map_refresh.refresh_pending(session, client.app.state.settings.mu_threshold)
    return int(route["id"])


def _at(start: datetime, wheel_m: float) -> datetime:
    return start + timedelta(seconds=wheel_m / SPEED_MPS)


def _close(value: str, expected: datetime, tol_s: float = 0.02) -> None:
    got = datetime.fromisoformat(value)
    assert abs((got - expected).total_seconds()) <= tol_s, (got, expected)


def test_segments_and_low_mu_stretches_with_their_times(
    client: TestClient, accounts: Accounts, session: Session
) -> None:
    route_id = _seed(client, accounts, session)
    r = client.get(
        "/api/v1/fleet/shift-report", params=WINDOW, headers=accounts.headers(Role.SUPERVISOR)
    )
    assert r.status_code == 200, r.text
    body = r.json()
    [route] = body["routes"]
    assert route["route_id"] == route_id
    [bridge] = route["segments"]
    first, second = bridge["passes"]
    assert (first["truck"], first["treatment"]) == ("plow-1", "fully")
    assert first["untreated_m"] == pytest.approx(LAND_SHIFT_M, abs=0.02)
    _close(first["entered_at"], _at(T0, 600.0))
    # the first material on the bridge: at 600.37 m, when the wheel was 3.5 m further
    landed_at = _at(T0, 600.0 + LAND_SHIFT_M + L_M)
    _close(first["treated_at"], landed_at)
    assert (second["truck"], second["treatment"], second["treated_at"]) == ("plow-2", "not", None)

    ice_a, ice_far, ice_b = route["low_mu"]
    start, _ = low_edges(300.0, 375.0)
    assert (ice_a["truck"], ice_a["treatment"], ice_a["status"]) == (
        "plow-1",
        "partly",
        "treated later",
    )
    assert ice_a["untreated_m"] == pytest.approx(320.0 + LAND_SHIFT_M - start, abs=0.05)
    _close(ice_a["detected_at"], _at(T0, start))
    # first material on it: at 320.37 m, landing when the wheel was at 323.87 m
    expect_delay_s = (320.0 + LAND_SHIFT_M + L_M - start) / SPEED_MPS
    assert ice_a["detection_to_treatment_s"] == pytest.approx(expect_delay_s, abs=0.1)
    assert ice_a["later"]["truck"] == "plow-2"
    assert ice_a["later"]["how"] == "treated pass"
    _close(ice_a["later"]["at"], _at(TB, start))

    assert (ice_far["truck"], ice_far["treatment"], ice_far["status"]) == (
        "plow-1",
        "not",
        "untreated",
    )
    assert ice_far["later"] is None and ice_far["detection_to_treatment_s"] is None

    assert (ice_b["truck"], ice_b["treatment"], ice_b["status"]) == ("plow-2", "fully", "treated")
    assert ice_b["detection_to_treatment_s"] == pytest.approx(L_M / SPEED_MPS, abs=0.02)

    trucks = {t["truck"]: t for t in body["trucks"]}
    assert trucks["plow-1"]["low_mu_untreated"] == 1
    assert trucks["plow-1"]["low_mu_treated_later"] == 1
    assert trucks["plow-2"]["low_mu_treated"] == 1
    assert trucks["plow-2"]["segment_passes_fully_treated"] == 0


def test_truck_filter_csv_and_the_printable_page(
    client: TestClient, accounts: Accounts, session: Session
) -> None:
    _seed(client, accounts, session)
    sup = accounts.headers(Role.SUPERVISOR)
    one = client.get(
        "/api/v1/fleet/shift-report",
        params={**WINDOW, "truck_id": accounts.truck_ids["plow-2"]},
        headers=sup,
    ).json()
    assert {t["truck"] for t in one["trucks"]} == {"plow-2"}
    r = client.get("/api/v1/fleet/shift-report.csv", params=WINDOW, headers=sup)
    assert r.status_code == 200 and r.headers["content-type"].startswith("text/csv")
    lines = r.text.strip().split("\r\n")
    header = lines[0].split(",")
    assert "length_ft" in header and "detection_to_treatment_s" in header
    whats = [dict(zip(header, ln.split(","), strict=False))["what"] for ln in lines[1:]]
    assert whats == ["segment", "segment", "low_mu", "low_mu", "low_mu"]

    assert (
        client.get("/pages/shift-report.html", params=WINDOW, follow_redirects=False).status_code
        == 303
    )
    accounts.user(Role.SUPERVISOR)
    r = client.post(
        "/api/v1/auth/login", data={"username": "supervisor-user", "password": PASSWORD}
    )
    assert r.status_code in (200, 204), r.text
    page = client.get("/pages/shift-report.html", params=WINDOW)
    assert page.status_code == 200
    assert page.text.count('data-status="untreated"') == 1
    assert page.text.count('data-status="treated later"') == 1
    assert "/api/v1/fleet/shift-report.csv?since=" in page.text


def test_bad_window_is_a_422(client: TestClient, accounts: Accounts) -> None:
    r = client.get(
        "/api/v1/fleet/shift-report",
        params={"since": iso(T0), "until": iso(T0 - timedelta(hours=1))},
        headers=accounts.headers(Role.SUPERVISOR),
    )
    assert r.status_code == 422 and "since" in r.text
    r = client.get(
        "/api/v1/fleet/shift-report",
        params={**WINDOW, "route_id": 0},
        headers=accounts.headers(Role.SUPERVISOR),
    )
    assert r.status_code == 422 and "route_id" in r.text
