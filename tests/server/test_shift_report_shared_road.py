"""The shift report on road that two routes share, against the real server and PostGIS.

Route ``spur`` runs north beside 200-700 m of route ``arterial``, drawn 2 m east of it (two
routes digitised along one road), and then 400 m east; the two share that road. A run on
the arterial is nearest to it and one on the spur nearest to the spur (the route each
observation is attributed to), but both are within 15 m of both. Each route has its own
bridge segment over the same bridge (arterial 400-500 m, spur 200-300 m: north 400-500 m).

Run 1 (plow-1, 06:00) drives the arterial, ice on 420-460 m north (on the shared road,
treated: applicator 390-510 m) and on 850-880 m (arterial only, untreated). Run 2 (plow-2,
06:10) drives the spur: the same ice on the shared road (no applicator there) and ice on
the east leg at 750-780 m along the spur (treated: applicator 745-785 m). Both runs report
100 kg per lane-km.
"""

from __future__ import annotations

from datetime import UTC, datetime, timedelta

import numpy as np
import pytest
from fastapi.testclient import TestClient
from sqlalchemy.orm import Session

from server.models import Role
from server.services import map_refresh
from tests.server.fleet import Accounts, iso
from tests.server.map_seed import SPEED_MPS, RunPlan, create_route, lonlat_at
from tests.server.material_seed import L_M, low_edges, upload

T0 = datetime(2026, 12, 16, 6, 0, tzinfo=UTC)
TB = T0 + timedelta(minutes=10)
WINDOW = {"since": iso(T0 - timedelta(hours=1)), "until": iso(T0 + timedelta(hours=1))}
RATE = 100.0
SPUR_START_N, SPUR_TURN_N, SPUR_EAST_M = 200.0, 700.0, 400.0
SPUR_OFFSET_E = 2.0
"""how far east of the arterial the spur's line runs beside it"""


def _spur_path(s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(north, east) of the spur's wheel at distance ``s`` along it."""
    leg = SPUR_TURN_N - SPUR_START_N
    return SPUR_START_N + np.minimum(s, leg), SPUR_OFFSET_E + np.maximum(s - leg, 0.0)


def _spur_line() -> list[list[float]]:
    north = np.array([SPUR_START_N, SPUR_TURN_N, SPUR_TURN_N])
    lon, lat = lonlat_at(north, SPUR_OFFSET_E + np.array([0.0, 0.0, SPUR_EAST_M]))
    return [[float(a), float(b), 250.0] for a, b in zip(lon, lat, strict=True)]


def _segment(client: TestClient, accounts: Accounts, route_id: int, a: float, b: float) -> int:
    r = client.post(
        f"/api/v1/routes/{route_id}/segments",
        json={"kind": "bridge", "start_m": a, "end_m": b},
        headers=accounts.headers(Role.OPERATOR),
    )
    assert r.status_code == 201, r.text
    return int(r.json()["id"])


def _seed(
    client: TestClient,
    accounts: Accounts,
    session: Session,
    bridges: tuple[str, ...] = ("arterial", "spur"),
) -> dict[str, dict[str, int]]:
    """The two routes (with a bridge segment on those named) and the two runs."""
    spur = create_route(
        client, accounts, "spur", geometry={"type": "LineString", "coordinates": _spur_line()}
    )
    arterial = create_route(client, accounts, "arterial")
    ids = {"spur": {"route": spur["id"]}, "arterial": {"route": arterial["id"]}}
    for name, (a, b) in {"arterial": (400.0, 500.0), "spur": (200.0, 300.0)}.items():
        if name in bridges:
            ids[name]["bridge"] = _segment(client, accounts, ids[name]["route"], a, b)
    one = RunPlan(
        start=T0, mu_at=[(420.0, 460.0, 0.2), (850.0, 880.0, 0.2)], on_off_m=((390.0, 510.0),)
    )
    two = RunPlan(
        start=TB,
        mu_at=[(220.0, 260.0, 0.2), (750.0, 780.0, 0.2)],
        on_off_m=((745.0, 785.0),),
        length_m=SPUR_TURN_N - SPUR_START_N + SPUR_EAST_M,
    )
    for plan, truck, run, path in ((one, "plow-1", "a", None), (two, "plow-2", "b", _spur_path)):
        plan.noise = 0.0
        h = accounts.headers(Role.TRUCK, truck)
        upload(client, h, plan, run, rate_kg_per_lane_km=RATE, path=path)
    map_refresh.refresh_pending(session, client.app.state.settings.mu_threshold)  # all spots
    return ids


def _report(client: TestClient, accounts: Accounts, **params: object) -> dict:
    r = client.get(
        "/api/v1/fleet/shift-report",
        params={**WINDOW, **params},
        headers=accounts.headers(Role.SUPERVISOR),
    )
    assert r.status_code == 200, r.text
    return r.json()


def _low(route: dict) -> list[tuple[str, str, float]]:
    """(truck, status, the wheel's distance from its run's start at detection)."""
    return [
        (
            x["truck"],
            x["status"],
            (
                datetime.fromisoformat(x["detected_at"]) - (T0 if x["truck"] == "plow-1" else TB)
            ).total_seconds()
            * SPEED_MPS,
        )
        for x in route["low_mu"]
    ]


def test_a_pass_over_shared_road_counts_for_both_routes(
    client: TestClient, accounts: Accounts, session: Session
) -> None:
    ids = _seed(client, accounts, session)
    body = _report(client, accounts)
    routes = {r["route"]: r for r in body["routes"]}
    assert set(routes) == {"spur", "arterial"}

    for name in ("arterial", "spur"):
        [bridge] = routes[name]["segments"]
        assert bridge["segment_id"] == ids[name]["bridge"]
        first, second = bridge["passes"]
        assert (first["truck"], first["treatment"]) == ("plow-1", "fully"), name
        assert first["untreated_m"] == pytest.approx(0.0, abs=0.02)
        assert (second["truck"], second["treatment"]) == ("plow-2", "not"), name
        # the same physical bridge, entered at 400 m north by either route's measure
        entered = datetime.fromisoformat(first["entered_at"]) - T0
        assert entered.total_seconds() == pytest.approx(400.0 / SPEED_MPS, abs=0.02)

    shared, _ = low_edges(420.0, 460.0)
    far, _ = low_edges(850.0, 880.0)
    east, _ = low_edges(750.0, 780.0)
    shared_b, _ = low_edges(220.0, 260.0)
    arterial, spur = _low(routes["arterial"]), _low(routes["spur"])
    assert [x[:2] for x in arterial] == [
        ("plow-1", "treated"),
        ("plow-1", "untreated"),
        ("plow-2", "untreated"),
    ]
    np.testing.assert_allclose([x[2] for x in arterial], [shared, far, shared_b], atol=0.05)
    assert [x[:2] for x in spur] == [
        ("plow-1", "treated"),
        ("plow-2", "untreated"),
        ("plow-2", "treated"),
    ]
    np.testing.assert_allclose([x[2] for x in spur], [shared, shared_b, east], atol=0.05)
    # the same stretch (one spot) in both reports, with the same figures
    by_spot = {x["spot_id"]: x for x in routes["arterial"]["low_mu"]}
    for x in routes["spur"]["low_mu"]:
        if x["spot_id"] in by_spot:
            assert x == by_spot[x["spot_id"]]
    treated = routes["spur"]["low_mu"][2]
    assert treated["detection_to_treatment_s"] == pytest.approx(L_M / SPEED_MPS, abs=0.02)

    # fleet-wide: each pass over the bridge and each stretch once
    trucks = {t["truck"]: t for t in body["trucks"]}
    assert trucks["plow-1"] | {"truck_id": 0} == {
        "truck_id": 0,
        "truck": "plow-1",
        "segment_passes": 1,
        "segment_passes_fully_treated": 1,
        "low_mu_stretches": 2,
        "low_mu_treated": 1,
        "low_mu_treated_later": 0,
        "low_mu_untreated": 1,
    }
    assert trucks["plow-2"] | {"truck_id": 0} == {
        "truck_id": 0,
        "truck": "plow-2",
        "segment_passes": 1,
        "segment_passes_fully_treated": 0,
        "low_mu_stretches": 2,
        "low_mu_treated": 1,
        "low_mu_treated_later": 0,
        "low_mu_untreated": 1,
    }


def test_one_route_report_covers_its_shared_road(
    client: TestClient, accounts: Accounts, session: Session
) -> None:
    ids = _seed(client, accounts, session)
    body = _report(client, accounts, route_id=ids["arterial"]["route"])
    [route] = body["routes"]
    assert route["route"] == "arterial"
    assert [p["truck"] for p in route["segments"][0]["passes"]] == ["plow-1", "plow-2"]
    trucks = {t["truck"]: t for t in body["trucks"]}
    assert (trucks["plow-2"]["low_mu_stretches"], trucks["plow-2"]["segment_passes"]) == (1, 1)
    assert trucks["plow-1"]["low_mu_stretches"] == 2

    r = client.get(
        "/api/v1/fleet/shift-report.csv", params=WINDOW, headers=accounts.headers(Role.SUPERVISOR)
    )
    assert r.status_code == 200, r.text
    lines = r.text.strip().split("\r\n")
    header = lines[0].split(",")
    rows = [dict(zip(header, ln.split(","), strict=False)) for ln in lines[1:]]
    per_route = {
        name: sorted((x["what"], x["truck"]) for x in rows if x["route"] == name)
        for name in ("arterial", "spur")
    }
    assert per_route["arterial"] == [
        ("low_mu", "plow-1"),
        ("low_mu", "plow-1"),
        ("low_mu", "plow-2"),
        ("segment", "plow-1"),
        ("segment", "plow-2"),
    ]
    assert per_route["spur"] == [
        ("low_mu", "plow-1"),
        ("low_mu", "plow-2"),
        ("low_mu", "plow-2"),
        ("segment", "plow-1"),
        ("segment", "plow-2"),
    ]


def test_material_is_counted_once_fleet_wide(
    client: TestClient, accounts: Accounts, session: Session
) -> None:
    """Material is split by the nearest route, so a shared stretch's material is in one
    route's row and the rows add up to the fleet total: 120 m + 40 m at 100 kg/lane-km."""
    _seed(client, accounts, session)
    r = client.get(
        "/api/v1/fleet/material", params=WINDOW, headers=accounts.headers(Role.SUPERVISOR)
    )
    assert r.status_code == 200, r.text
    body = r.json()
    expected_kg = (120.0 + 40.0) / 1000.0 * RATE
    assert body["total"]["material_kg"] == pytest.approx(expected_kg, abs=0.01)
    assert sum(x["material_kg"] for x in body["rows"]) == pytest.approx(expected_kg, abs=0.01)


def test_material_on_the_other_routes_segment_is_not_waste(
    client: TestClient, accounts: Accounts, session: Session
) -> None:
    """Only the spur has the bridge as a segment, and plow-1 drives the arterial (its
    nearest route): its material on the bridge is on a segment all the same. Landed
    390.37-510.37 m: ice 419.67-459.33 m (low_edges), the rest of 400-500 m on the bridge,
    20 m outside it (waste)."""
    _seed(client, accounts, session, bridges=("spur",))
    body = _report(client, accounts)
    [spur] = [r for r in body["routes"] if r["route"] == "spur"]
    assert [p["truck"] for p in spur["segments"][0]["passes"]] == ["plow-1", "plow-2"]
    assert all(not r["segments"] for r in body["routes"] if r["route"] == "arterial")
    r = client.get(
        "/api/v1/fleet/material", params=WINDOW, headers=accounts.headers(Role.SUPERVISOR)
    )
    assert r.status_code == 200, r.text
    [plow1] = [t for t in r.json()["trucks"] if t["truck"] == "plow-1"]
    ice_a, ice_b = low_edges(420.0, 460.0)
    kg_per_m = RATE / 1000.0
    assert plow1["material_kg"] == pytest.approx(120.0 * kg_per_m, abs=0.01)
    assert plow1["on_low_mu_kg"] == pytest.approx((ice_b - ice_a) * kg_per_m, abs=0.01)
    assert plow1["on_segments_kg"] == pytest.approx((100.0 - (ice_b - ice_a)) * kg_per_m, abs=0.01)
    assert plow1["waste_kg"] == pytest.approx(20.0 * kg_per_m, abs=0.01)
