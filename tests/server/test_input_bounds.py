"""Bad input never answers 500: each case schemathesis found is a 4xx naming the field.

Four causes were found (integers beyond the column's range, NUL in text, NaN/Infinity and
null where a value is needed, times that overflow); plus loose types a truck or person
never sends (``"45.0"`` for a number, ``true`` for μ, ``0.5`` for a time).
"""

from __future__ import annotations

import json
from typing import Any

import pytest
from fastapi.testclient import TestClient
from sqlalchemy import text
from sqlalchemy.orm import Session

from server.models import Role
from tests.server.fleet import Accounts, body, counts, make_batch

LINE = {"type": "LineString", "coordinates": [[-93.265, 44.977], [-93.265, 44.987]]}


def _fields(r: Any) -> list[str]:
    return [e["field"] for e in r.json()["errors"]]


def _route(client: TestClient, headers: dict[str, str]) -> int:
    r = client.post("/api/v1/routes", json={"name": "R1", "geometry": LINE}, headers=headers)
    assert r.status_code == 201, r.text
    return int(r.json()["id"])


@pytest.mark.parametrize(
    ("path", "field"),
    [
        ("/api/v1/runs/99999999999999999999", "run_id"),
        ("/api/v1/runs?offset=9223372036854775808", "offset"),
        ("/api/v1/maps/pieces?route_id=-580104076303484416", "route_id"),
        ("/api/v1/trucks/2147483648", "truck_id"),
        ("/api/v1/routes/2147483648/segments/1", "route_id"),
        ("/api/v1/maps/runs/99999999999999999999/export.csv", "run_id"),
        ("/api/v1/routes/packages/99999999999", "truck_id"),
        ("/api/v1/maps/spots?offset=9223372036854775808", "offset"),
        (
            "/api/v1/maps/observations?cursor=2026-01-01T00:00:00%2B00:00|99999999999999999999",
            "cursor",
        ),
        ("/api/v1/maps/pieces?until=0001-01-01T00:00:00Z", "until"),
        ("/api/v1/runs?until=0.5", "until"),
        ("/api/v1/maps/figures?since=9999-12-31T23:59:59Z", "since"),
        ("/api/v1/maps/spots?min_length_m=nan", "min_length_m"),
    ],
)
def test_out_of_range_query_and_path_values_are_422_naming_them(
    client: TestClient, accounts: Accounts, path: str, field: str
) -> None:
    r = client.get(path, headers=accounts.headers(Role.ADMIN))
    assert r.status_code == 422, r.text
    assert any(f.endswith(field) for f in _fields(r)), r.json()


def test_user_patch_with_a_huge_id_is_422(client: TestClient, accounts: Accounts) -> None:
    r = client.patch(
        "/api/v1/users/99999999999999999999",
        json={"is_active": False},
        headers=accounts.headers(Role.ADMIN),
    )
    assert r.status_code == 422, r.text
    assert _fields(r) == ["user_id"]


NUL = "a\x00b"


def test_nul_in_any_text_is_422_and_stores_nothing(
    client: TestClient, accounts: Accounts, session: Session
) -> None:
    admin = accounts.headers(Role.ADMIN)
    route_id = _route(client, admin)
    seg = {"kind": "stop_sign", "start_m": 10, "end_m": 20}
    cases: list[tuple[str, str, dict[str, Any], str]] = [
        ("post", "/api/v1/routes", {"name": NUL, "geometry": LINE}, "name"),
        (
            "post",
            "/api/v1/routes",
            {"name": "x", "description": NUL, "geometry": LINE},
            "description",
        ),
        ("patch", f"/api/v1/routes/{route_id}", {"name": NUL}, "name"),
        (
            "post",
            f"/api/v1/routes/{route_id}/segments",
            {**seg, "params": {"note": NUL}},
            "params.note",
        ),
        ("post", f"/api/v1/routes/{route_id}/segments", {**seg, "params": {NUL: 1}}, "params"),
        (
            "post",
            "/api/v1/trucks",
            {"name": NUL, "applicator_kind": "conventional", "wheel_to_applicator_m": 3},
            "name",
        ),
        (
            "post",
            "/api/v1/users",
            {"username": NUL, "password": "12345678", "role": "operator"},
            "username",
        ),
        ("post", "/api/v1/auth/token", {"username": NUL, "password": "x"}, "username"),
    ]
    for method, url, payload, field in cases:
        r = client.request(method, url, json=payload, headers=admin)
        assert r.status_code == 422, (url, r.text)
        assert any(f.startswith(field) for f in _fields(r)), (url, r.json())
    stored = session.execute(text("SELECT count(*) FROM treatment_segments")).scalar_one()
    assert stored == 0
    truck = accounts.headers(Role.TRUCK)
    before = counts(session)
    for key in ("run_id", "calibration_id"):
        batch = make_batch(5)
        batch[key] = NUL
        r = client.post(
            "/api/v1/uploads",
            content=body(batch),
            headers={**truck, "Content-Type": "application/json"},
        )
        assert r.status_code == 422, r.text
        assert _fields(r) == [key]
    assert counts(session) == before


@pytest.mark.parametrize("value", ["NaN", "Infinity", "-Infinity"])
def test_non_finite_segment_params_are_422(
    client: TestClient, accounts: Accounts, value: str
) -> None:
    admin = accounts.headers(Role.ADMIN)
    route_id = _route(client, admin)
    raw = '{"kind": "stop_sign", "start_m": 1, "end_m": 2, "params": {"rate": VALUE}}'
    raw = raw.replace("VALUE", value)
    r = client.post(
        f"/api/v1/routes/{route_id}/segments",
        content=raw,
        headers={**admin, "Content-Type": "application/json"},
    )
    assert r.status_code == 422, r.text
    assert _fields(r)[0].startswith("params.rate")


@pytest.mark.parametrize(
    ("payload", "field"),
    [
        ({"applicator_kind": None}, "applicator_kind"),
        ({"name": None}, "name"),
        ({"is_active": None}, "is_active"),
        ({"wheel_to_applicator_m": "3.5"}, "wheel_to_applicator_m"),
        ({"route_id": 99999999999}, "route_id"),
        ({"name": "${alert(1)}"}, "name"),
        ({"name": "<img src=x onerror=alert(1)>"}, "name"),
    ],
)
def test_truck_patch_refuses_null_loose_and_hostile_values(
    client: TestClient, accounts: Accounts, session: Session, payload: dict[str, Any], field: str
) -> None:
    accounts.truck("plow-1")
    truck_id = accounts.truck_ids["plow-1"]
    r = client.patch(
        f"/api/v1/trucks/{truck_id}", json=payload, headers=accounts.headers(Role.ADMIN)
    )
    assert r.status_code == 422, r.text
    assert _fields(r) == [field]
    name = session.execute(text("SELECT name FROM trucks WHERE id = :i"), {"i": truck_id})
    assert name.scalar_one() == "plow-1"


def test_truck_rename_applies_the_create_rule_and_route_id_null_unassigns(
    client: TestClient, accounts: Accounts
) -> None:
    accounts.truck("plow-1")
    truck_id = accounts.truck_ids["plow-1"]
    admin = accounts.headers(Role.ADMIN)
    r = client.patch(
        f"/api/v1/trucks/{truck_id}", json={"name": "Plow 7.b", "route_id": None}, headers=admin
    )
    assert r.status_code == 200, r.text
    assert r.json()["name"] == "Plow 7.b" and r.json()["route_id"] is None


@pytest.mark.parametrize(
    ("where", "value", "field"),
    [
        ("lat", "45.0", "observations[2].lat"),
        ("mu", True, "observations[2].mu"),
        ("applicator_on", 1, "observations[2].applicator_on"),
        ("t", 1767225600, "observations[2].t"),
        ("t", "1767225600.5", "observations[2].t"),
    ],
)
def test_upload_refuses_loose_types(
    client: TestClient, accounts: Accounts, session: Session, where: str, value: Any, field: str
) -> None:
    batch = make_batch(5)
    batch["observations"][2][where] = value
    r = client.post(
        "/api/v1/uploads",
        content=json.dumps(batch),
        headers={**accounts.headers(Role.TRUCK), "Content-Type": "application/json"},
    )
    assert r.status_code == 422, r.text
    assert _fields(r) == [field]
    assert counts(session)["observations"] == 0


def test_loose_types_in_json_bodies_are_422(client: TestClient, accounts: Accounts) -> None:
    admin = accounts.headers(Role.ADMIN)
    route_id = _route(client, admin)
    bad_line = {"type": "LineString", "coordinates": [["-93.2", "44.9"], [-93.2, 45.0]]}
    cases = [
        ("/api/v1/routes", {"name": "x", "geometry": bad_line}, "geometry.coordinates[0][0]"),
        ("/api/v1/routes", {"name": "x", "geometry": LINE, "truck_ids": ["1"]}, "truck_ids[0]"),
        (
            f"/api/v1/routes/{route_id}/segments",
            {"kind": "stop_sign", "start_m": "1", "end_m": 2},
            "start_m",
        ),
        ("/api/v1/routes/from-run", {"run_id": 1, "name": "x", "until": 0.5}, "until"),
    ]
    for url, payload, field in cases:
        r = client.post(url, json=payload, headers=admin)
        assert r.status_code == 422, (url, r.text)
        assert field in _fields(r), (url, r.json())


def test_a_nul_in_a_log_in_form_is_422_not_500(client: TestClient) -> None:
    """The OAuth2 form's fields go through the log-in body's rules, so the answer names
    the field (not the errors.py net's anonymous "(text)")."""
    r = client.post("/api/v1/auth/token", data={"username": NUL, "password": "x"})
    assert r.status_code == 422, r.text
    assert _fields(r) == ["username"], r.json()


@pytest.mark.parametrize("kind", [[], {"a": 1}, None, "volcano"])
def test_a_draft_mark_of_no_known_kind_is_422(
    client: TestClient, accounts: Accounts, kind: Any
) -> None:
    draft = {
        "type": "FeatureCollection",
        "features": [
            {"type": "Feature", "geometry": LINE, "properties": {"kind": "route"}},
            {
                "type": "Feature",
                "geometry": {"type": "Point", "coordinates": [-93.265, 44.98]},
                "properties": {"kind": kind},
            },
        ],
    }
    r = client.post("/api/v1/routes/drafts", json=draft, headers=accounts.headers(Role.TRUCK))
    assert r.status_code == 422, r.text
    assert "features[1].properties.kind" in r.text
