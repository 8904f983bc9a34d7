"""Material accounting against the real server: spread rates on the truck API, the optional
rate in the upload, and GET /api/v1/fleet/material with figures checked by hand.

The run (``material_seed``): 1 km north at 10 m/s; ice (μ 0.2) on 300-375 m, a bridge
segment on 600-700 m; the applicator on at the wheel from 300 to 380 m and from 600 to
700 m, landing 0.37 m further on. At 100 kg per lane-km (0.1 kg/m):

* on low μ: from 300.37 to the ice's end 374.333 m = 73.963 m → 7.3963 kg;
* waste: 374.333-380.37 m (6.037 m) and 700-700.37 m (0.37 m) → 0.6407 kg;
* on the segment: 600.37-700 m = 99.63 m → 9.963 kg;
* always on: the 999 m driven → 99.9 kg.
"""

from __future__ import annotations

from datetime import UTC, datetime, timedelta

import pytest
from fastapi.testclient import TestClient

from domain.units import KG_PER_LB, M_PER_MI
from server.models import Role
from server.services import material
from server.settings import Settings
from tests.server.fleet import Accounts, iso
from tests.server.map_seed import RunPlan, create_route
from tests.server.material_seed import LAND_SHIFT_M, low_edges, upload

T0 = datetime(2026, 12, 16, 6, 0, tzinfo=UTC)
ICE = (300.0, 375.0)
BRIDGE = (600.0, 700.0)
TOL_KG = 0.01  # 0.1 m of road at 0.1 kg/m


def _setup(client: TestClient, accounts: Accounts) -> int:
    route = create_route(client, accounts)
    r = client.post(
        f"/api/v1/routes/{route['id']}/segments",
        json={"kind": "bridge", "start_m": BRIDGE[0], "end_m": BRIDGE[1]},
        headers=accounts.headers(Role.OPERATOR),
    )
    assert r.status_code == 201, r.text
    return int(route["id"])


def _set_rate(client: TestClient, accounts: Accounts, truck: str, **body) -> dict:
    accounts.truck(truck)
    r = client.post(
        f"/api/v1/trucks/{accounts.truck_ids[truck]}/spread-rates",
        json=body,
        headers=accounts.headers(Role.ADMIN),
    )
    assert r.status_code == 201, r.text
    return r.json()


def _plan(start: datetime = T0, on_off_m=((300.0, 380.0), (600.0, 700.0))) -> RunPlan:
    return RunPlan(start=start, mu_at=[(*ICE, 0.2)], on_off_m=on_off_m, noise=0.0)


def _material(client: TestClient, accounts: Accounts, **q) -> dict:
    q.setdefault("since", iso(T0 - timedelta(hours=1)))
    q.setdefault("until", iso(T0 + timedelta(hours=1)))
    r = client.get("/api/v1/fleet/material", params=q, headers=accounts.headers(Role.SUPERVISOR))
    assert r.status_code == 200, r.text
    return r.json()


def test_a_known_rate_times_known_lengths(client: TestClient, accounts: Accounts) -> None:
    route_id = _setup(client, accounts)
    _set_rate(
        client,
        accounts,
        "plow-1",
        material="salt",
        kg_per_lane_km=100,
        valid_from=iso(T0 - timedelta(days=1)),
    )
    upload(client, accounts.headers(Role.TRUCK, "plow-1"), _plan(), "r1")
    body = _material(client, accounts)
    [row] = body["rows"]
    ice_end = low_edges(*ICE)[1]
    on_low_m = ice_end - (ICE[0] + LAND_SHIFT_M)
    waste_m = (380.0 + LAND_SHIFT_M - ice_end) + LAND_SHIFT_M
    seg_m = BRIDGE[1] - (BRIDGE[0] + LAND_SHIFT_M)
    assert (row["truck"], row["route_id"], row["material"], row["passes"]) == (
        "plow-1",
        route_id,
        "salt",
        1,
    )
    assert row["on_low_mu_kg"] == pytest.approx(on_low_m * 0.1, abs=TOL_KG)
    assert row["on_segments_kg"] == pytest.approx(seg_m * 0.1, abs=TOL_KG)
    assert row["waste_kg"] == pytest.approx(waste_m * 0.1, abs=TOL_KG)
    assert row["material_kg"] == pytest.approx(18.0, abs=TOL_KG)  # 180 m landed
    assert row["lane_km_treated"] == pytest.approx(0.180, abs=1e-4)
    assert row["km_driven"] == pytest.approx(0.999, abs=1e-4)
    assert row["always_on_kg"] == pytest.approx(99.9, abs=TOL_KG)
    assert row["saved_kg"] == pytest.approx(99.9 - 18.0, abs=TOL_KG)
    assert row["saved_share"] == pytest.approx(81.9 / 99.9, abs=1e-3)
    low_m = ice_end - low_edges(*ICE)[0]
    assert row["low_mu_lane_km"] == pytest.approx(low_m / 1000, abs=1e-5)
    assert row["low_mu_treated_share"] == pytest.approx(on_low_m / low_m, abs=1e-3)
    assert row["unrated_lane_km"] == 0
    total = body["total"]
    parts = total["on_low_mu_kg"] + total["on_segments_kg"] + total["waste_kg"]
    assert parts == pytest.approx(total["material_kg"], abs=1e-3)
    assert body["trucks"][0]["material_kg"] == row["material_kg"]
    # the fleet figures carry the same (their window is whole hours: 05:00 to 07:00 here)
    fig = client.get(
        "/api/v1/maps/figures",
        params={"since": iso(T0 - timedelta(minutes=30)), "until": iso(T0 + timedelta(minutes=5))},
        headers=accounts.headers(Role.SUPERVISOR),
    ).json()
    assert fig["material"] == body["total"]
    assert fig["trucks"][0]["material"]["waste_kg"] == row["waste_kg"]


def test_lanes_and_rate_history(client: TestClient, accounts: Accounts) -> None:
    """Two lanes double the lane-km and the mass; a rate set after the pass changes nothing."""
    _setup(client, accounts)
    _set_rate(
        client,
        accounts,
        "plow-1",
        material="salt",
        kg_per_lane_km=100,
        lanes=2,
        valid_from=iso(T0 - timedelta(days=1)),
    )
    upload(client, accounts.headers(Role.TRUCK, "plow-1"), _plan(), "r1")
    before = _material(client, accounts)["total"]
    _set_rate(
        client,
        accounts,
        "plow-1",
        material="sand",
        kg_per_lane_km=900,
        valid_from=iso(T0 + timedelta(minutes=30)),
    )
    after = _material(client, accounts)["total"]
    assert before == after
    assert before["material_kg"] == pytest.approx(36.0, abs=2 * TOL_KG)
    assert before["lane_km_treated"] == pytest.approx(0.360, abs=2e-4)
    r = client.get(
        f"/api/v1/trucks/{accounts.truck_ids['plow-1']}/spread-rates",
        headers=accounts.headers(Role.SUPERVISOR),
    )
    assert [x["material"] for x in r.json()] == ["salt", "sand"]


def test_the_controllers_rate_wins_and_no_rate_is_unrated(
    client: TestClient, accounts: Accounts
) -> None:
    _setup(client, accounts)
    _set_rate(
        client,
        accounts,
        "plow-2",
        material="salt",
        kg_per_lane_km=100,
        valid_from=iso(T0 - timedelta(days=1)),
    )
    one_stretch = ((100.0, 200.0),)
    upload(
        client,
        accounts.headers(Role.TRUCK, "plow-2"),
        _plan(on_off_m=one_stretch),
        "r2",
        rate_kg_per_lane_km=250,
    )
    upload(client, accounts.headers(Role.TRUCK, "plow-3"), _plan(on_off_m=one_stretch), "r3")
    rows = {r["truck"]: r for r in _material(client, accounts)["rows"]}
    assert rows["plow-2"]["material_kg"] == pytest.approx(25.0, abs=0.03)  # 100 m × 0.25 kg/m
    assert rows["plow-2"]["always_on_kg"] == pytest.approx(0.999 * 250, abs=0.03)
    assert rows["plow-3"]["material"] == "unspecified"
    assert rows["plow-3"]["material_kg"] == 0
    assert rows["plow-3"]["unrated_lane_km"] == pytest.approx(0.100, abs=1e-4)
    assert rows["plow-3"]["lane_km_treated"] == pytest.approx(0.100, abs=1e-4)


def test_the_shift_window_cuts_passes(client: TestClient, accounts: Accounts) -> None:
    """A window over the first 50 s holds the first 500 m: the ice, not the bridge."""
    _setup(client, accounts)
    _set_rate(
        client,
        accounts,
        "plow-1",
        material="salt",
        kg_per_lane_km=100,
        valid_from=iso(T0 - timedelta(days=1)),
    )
    upload(client, accounts.headers(Role.TRUCK, "plow-1"), _plan(), "r1")
    half = _material(client, accounts, since=iso(T0), until=iso(T0 + timedelta(seconds=50)))
    t = half["total"]
    assert t["km_driven"] == pytest.approx(0.500, abs=2e-3)
    assert t["on_segments_kg"] == 0
    assert t["material_kg"] == pytest.approx(8.0, abs=TOL_KG)
    none = _material(
        client, accounts, since=iso(T0 + timedelta(hours=2)), until=iso(T0 + timedelta(hours=3))
    )
    assert none["rows"] == [] and none["total"]["material_kg"] == 0


def test_route_filter_and_csv_in_us_units(
    client: TestClient, accounts: Accounts, settings: Settings
) -> None:
    route_id = _setup(client, accounts)
    _set_rate(
        client,
        accounts,
        "plow-1",
        material="+brine",
        kg_per_lane_km=100,
        valid_from=iso(T0 - timedelta(days=1)),
    )
    upload(client, accounts.headers(Role.TRUCK, "plow-1"), _plan(), "r1")
    assert _material(client, accounts, route_id=route_id + 1)["rows"] == []
    r = client.get(
        "/api/v1/fleet/material.csv",
        params={"since": iso(T0 - timedelta(hours=1)), "until": iso(T0 + timedelta(hours=1))},
        headers=accounts.headers(Role.SUPERVISOR),
    )
    assert r.status_code == 200 and r.headers["content-type"].startswith("text/csv")
    header, line = r.text.strip().split("\r\n")
    row = dict(zip(header.split(","), line.split(","), strict=True))
    assert settings.units.value == "us"
    assert row["material"] == "'+brine"  # a formula trigger is neutralised
    assert float(row["material_lb"]) == pytest.approx(18.0 / KG_PER_LB, abs=0.05)
    assert float(row["lane_mi_treated"]) == pytest.approx(180 / M_PER_MI, abs=1e-3)
    assert float(row["always_on_lb"]) == pytest.approx(99.9 / KG_PER_LB, abs=0.05)


def test_bad_input_is_a_4xx_naming_it(client: TestClient, accounts: Accounts) -> None:
    accounts.truck("plow-1")
    tid = accounts.truck_ids["plow-1"]
    url = f"/api/v1/trucks/{tid}/spread-rates"
    admin = accounts.headers(Role.ADMIN)
    r = client.post(url, json={"material": "salt", "kg_per_lane_km": -1}, headers=admin)
    assert r.status_code == 422 and "kg_per_lane_km" in r.text
    r = client.post(url, json={"material": "=cmd", "kg_per_lane_km": 1}, headers=admin)
    assert r.status_code == 422 and "material" in r.text
    r = client.post(
        url,
        json={"material": "salt", "kg_per_lane_km": 1},
        headers=accounts.headers(Role.SUPERVISOR),
    )
    assert r.status_code == 403
    r = client.post(
        "/api/v1/trucks/999/spread-rates",
        json={"material": "salt", "kg_per_lane_km": 1},
        headers=admin,
    )
    assert r.status_code == 404
    body = {"material": "salt", "kg_per_lane_km": 1, "valid_from": iso(T0)}
    assert client.post(url, json=body, headers=admin).status_code == 201
    r = client.post(url, json=body, headers=admin)
    assert r.status_code == 409 and "already has a rate" in r.text
    r = client.get(
        "/api/v1/fleet/material",
        headers=accounts.headers(Role.SUPERVISOR),
        params={"since": iso(T0 - timedelta(days=40)), "until": iso(T0)},
    )
    assert r.status_code == 422 and "31 days" in r.text


def test_upload_refuses_an_implausible_rate_and_keeps_nothing(
    client: TestClient, accounts: Accounts
) -> None:
    headers = accounts.headers(Role.TRUCK, "plow-1")
    obs = [
        {
            "t": iso(T0 + timedelta(seconds=i)),
            "lat": 45.0,
            "lon": -93.0,
            "mu": 0.5,
            "spread_rate_kg_per_lane_km": 100 if i else 5000,
        }
        for i in range(3)
    ]
    r = client.post(
        "/api/v1/uploads",
        headers=headers,
        json={
            "batch_id": "6f1c0f3e-7c43-4b59-9a55-0d7c9c6f0a01",
            "run_id": "x",
            "observations": obs,
        },
    )
    assert r.status_code == 422
    assert "observations[0].spread_rate_kg_per_lane_km" in r.text
    r = client.get("/api/v1/runs", headers=accounts.headers(Role.SUPERVISOR))
    assert r.json()["items"] == []


def test_segments_are_the_published_ones_and_edits_are_seen(
    client: TestClient, accounts: Accounts
) -> None:
    """Published: the trucks' version counts; unpublished edits wait for the next
    publication. A never-published route's working copy counts at once."""
    route_id = _setup(client, accounts)
    _set_rate(
        client,
        accounts,
        "plow-1",
        material="salt",
        kg_per_lane_km=100,
        valid_from=iso(T0 - timedelta(days=1)),
    )
    upload(client, accounts.headers(Role.TRUCK, "plow-1"), _plan(), "r1")
    seg_kg = (BRIDGE[1] - BRIDGE[0] - LAND_SHIFT_M) * 0.1
    assert _material(client, accounts)["total"]["on_segments_kg"] == pytest.approx(
        seg_kg, abs=TOL_KG
    )
    op = accounts.headers(Role.OPERATOR)
    segs = client.get(f"/api/v1/routes/{route_id}/segments", headers=op).json()
    [bridge] = segs["items"] if isinstance(segs, dict) else segs
    r = client.delete(f"/api/v1/routes/{route_id}/segments/{bridge['id']}", headers=op)
    assert r.status_code == 204, r.text
    # the working copy counts while the route was never published: the bridge is gone
    gone = _material(client, accounts)["total"]
    assert gone["on_segments_kg"] == 0
    assert gone["waste_kg"] == pytest.approx(0.6407 + seg_kg, abs=TOL_KG)
    # published with a new segment, the publication counts; a later unpublished edit not
    body = {"kind": "curve", "start_m": 100.0, "end_m": 400.0}
    assert (
        client.post(f"/api/v1/routes/{route_id}/segments", json=body, headers=op).status_code == 201
    )
    assert client.post(f"/api/v1/routes/{route_id}/publish", headers=op).status_code == 200
    published = _material(client, accounts)["total"]
    # the ice (on low μ either way) lies in the curve; 374.33-380.37 m now counts as segment
    ice_end = low_edges(*ICE)[1]
    assert published["on_segments_kg"] == pytest.approx(
        (380.0 + LAND_SHIFT_M - ice_end) * 0.1, abs=TOL_KG
    )
    segs = client.get(f"/api/v1/routes/{route_id}/segments", headers=op).json()
    [curve] = segs["items"] if isinstance(segs, dict) else segs
    r = client.delete(f"/api/v1/routes/{route_id}/segments/{curve['id']}", headers=op)
    assert r.status_code == 204
    assert _material(client, accounts)["total"] == published


def test_the_reported_rate_is_part_of_the_batch_content(
    client: TestClient, accounts: Accounts
) -> None:
    """A retry with the same rate is a duplicate; the same batch id with another rate is a
    conflict (the rate is stored content)."""
    headers = accounts.headers(Role.TRUCK, "plow-1")
    obs = [{"t": iso(T0), "lat": 45.0, "lon": -93.0, "mu": 0.5, "spread_rate_kg_per_lane_km": 80}]
    batch = {"batch_id": "0b0c9a57-3f0e-4d8a-9f59-4f8e8a1b2c3d", "run_id": "x", "observations": obs}
    assert client.post("/api/v1/uploads", json=batch, headers=headers).status_code == 201
    again = client.post("/api/v1/uploads", json=batch, headers=headers)
    assert again.status_code == 200 and again.json()["duplicate"] is True
    obs[0]["spread_rate_kg_per_lane_km"] = 90
    assert client.post("/api/v1/uploads", json=batch, headers=headers).status_code == 409


def test_a_window_with_more_runs_than_counted_is_refused_not_cut_short(
    client: TestClient, accounts: Accounts, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Past ``MAX_RUNS`` runs the answer would be partial: the material endpoint says so
    with a 422 naming the window, and the map's figures carry ``material: null`` (the page
    shows no numbers rather than a part of them)."""
    _setup(client, accounts)
    _set_rate(client, accounts, "plow-1", material="salt", kg_per_lane_km=100)
    headers = accounts.headers(Role.TRUCK, "plow-1")
    upload(client, headers, _plan(), "r1")
    upload(client, headers, _plan(T0 + timedelta(minutes=10)), "r2")
    window = {"since": iso(T0 - timedelta(hours=1)), "until": iso(T0 + timedelta(hours=1))}
    assert len(_material(client, accounts)["rows"]) >= 1  # two runs: counted
    monkeypatch.setattr(material, "MAX_RUNS", 1)
    r = client.get(
        "/api/v1/fleet/material", params=window, headers=accounts.headers(Role.SUPERVISOR)
    )
    assert r.status_code == 422, r.text
    assert "more than 1 runs" in r.text and r.json()["errors"][0]["field"] == "since"
    fig = client.get(
        "/api/v1/maps/figures", params=window, headers=accounts.headers(Role.SUPERVISOR)
    )
    assert fig.status_code == 200, fig.text
    assert fig.json()["material"] is None
    assert fig.json()["km_driven"] > 0  # the rest of the figures are still there
