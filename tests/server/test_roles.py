"""The roles matrix: for every endpoint, each role either may (not 401/403) or gets 403.

Adding an endpoint means adding it to MATRIX: a test fails for any API route missing here.
"""

from __future__ import annotations

import pytest
from fastapi import FastAPI
from fastapi.testclient import TestClient

from server.models import Role
from tests.server.fleet import Accounts, body, make_batch

A, OP, S, T = Role.ADMIN, Role.OPERATOR, Role.SUPERVISOR, Role.TRUCK
READERS = {A, OP, S}
PUBLIC = "public"

# (method, path template, roles allowed, or PUBLIC for endpoints that need no login)
MATRIX: list[tuple[str, str, set[Role] | str]] = [
    ("GET", "/health", PUBLIC),
    ("POST", "/api/v1/auth/login", PUBLIC),
    ("POST", "/api/v1/auth/token", PUBLIC),
    ("GET", "/api/v1/auth/me", {A, OP, S, T}),
    ("GET", "/api/v1/users", {A}),
    ("POST", "/api/v1/users", {A}),
    ("PATCH", "/api/v1/users/{user_id}", {A}),
    ("GET", "/api/v1/trucks", READERS),
    ("POST", "/api/v1/trucks", {A}),
    ("GET", "/api/v1/trucks/{truck_id}", READERS),
    ("PATCH", "/api/v1/trucks/{truck_id}", {A}),
    ("POST", "/api/v1/trucks/{truck_id}/token", {A}),
    ("POST", "/api/v1/uploads", {T}),
    ("GET", "/api/v1/runs", READERS),
    ("GET", "/api/v1/runs/{run_id}", READERS),
    ("GET", "/api/v1/runs/{run_id}/track", READERS),
    # issue 18: spread rates, material accounting, proof of treatment
    ("GET", "/api/v1/trucks/{truck_id}/spread-rates", READERS),
    ("POST", "/api/v1/trucks/{truck_id}/spread-rates", {A}),
    ("GET", "/api/v1/fleet/material", READERS),
    ("GET", "/api/v1/fleet/material.csv", READERS),
    ("GET", "/api/v1/fleet/shift-report", READERS),
    ("GET", "/api/v1/fleet/shift-report.csv", READERS),
    ("POST", "/api/v1/auth/logout", PUBLIC),  # last: it ends the caller's tokens
]
"""Routes owned by other issues are listed in their own tests' matrices."""

OTHER_ISSUES_PREFIXES = (
    "/static",
    "/api/v1/maps",
    "/api/v1/routes",
    "/api/v1/segments",
    "/api/v1/fleet/calibration",  # issue 18: tests/server/test_fleet_calibration.py
    "/api/v1/alerts",  # tests/server/test_alerts.py has its matrix
)


def _requests() -> dict[str, dict]:
    """A plausible request body for each endpoint that takes one."""
    return {
        "POST /api/v1/users": {
            "json": {"username": "new-one", "password": "x" * 10, "role": "supervisor"}
        },
        "PATCH /api/v1/users/{user_id}": {"json": {"is_active": True}},
        "POST /api/v1/trucks": {
            "json": {
                "name": "plow-new",
                "applicator_kind": "conventional",
                "wheel_to_applicator_m": 2.0,
            }
        },
        "PATCH /api/v1/trucks/{truck_id}": {"json": {"wheel_to_applicator_m": 3.0}},
        "POST /api/v1/trucks/{truck_id}/spread-rates": {
            "json": {"material": "salt", "kg_per_lane_km": 70.0}
        },
        "POST /api/v1/uploads": {
            "content": body(make_batch(3)),
            "headers": {"Content-Type": "application/json"},
        },
    }


@pytest.mark.parametrize("role", [A, OP, S, T, None], ids=lambda r: r.value if r else "anonymous")
def test_roles_matrix(client: TestClient, accounts: Accounts, role: Role | None) -> None:
    truck_id_headers = accounts.headers(T)
    upload = client.post(
        "/api/v1/uploads",
        content=body(make_batch(3, run_id="seed")),
        headers={**truck_id_headers, "Content-Type": "application/json"},
    )
    run_id = upload.json()["run_id"]
    user_id = accounts.user(S, "someone")
    truck_id = accounts.truck_ids["plow-1"]
    extras = _requests()
    ids = {"run_id": run_id, "user_id": user_id, "truck_id": truck_id}
    caller = accounts.headers(role)
    for method, template, allowed in MATRIX:
        extra = dict(extras.get(f"{method} {template}", {}))
        headers = {**extra.pop("headers", {}), **caller}
        r = client.request(method, template.format(**ids), headers=headers, **extra)
        where = f"{method} {template} as {role}"
        if allowed == PUBLIC:
            assert r.status_code not in (401, 403), where
        elif role is None:
            assert r.status_code == 401, f"{where}: {r.status_code}"
        elif role in allowed:
            assert r.status_code not in (401, 403), f"{where}: {r.status_code} {r.text}"
            assert r.status_code < 400, f"{where}: {r.status_code} {r.text}"
        else:
            assert r.status_code == 403, f"{where}: {r.status_code}"
            assert r.headers["content-type"].startswith("application/problem+json")


def test_every_api_route_is_in_the_matrix(app: FastAPI) -> None:
    listed = {(m, p) for m, p, _ in MATRIX}
    documented = {
        (method.upper(), path)
        for path, operations in app.openapi()["paths"].items()
        if not path.startswith(OTHER_ISSUES_PREFIXES)
        for method in operations
    }
    assert len(documented) >= len(MATRIX) - 1
    assert documented - listed == set(), "add these endpoints to MATRIX with their roles"
    assert listed - documented == set(), "MATRIX lists endpoints the app does not have"
