"""CSRF (cookie-authenticated state changes from another origin are refused), security
headers, and the log-in page's ``next`` that never leads off the origin."""

from __future__ import annotations

import pytest
from fastapi.testclient import TestClient

from server.middleware.security import content_security_policy
from server.models import Role
from server.security import safe_next_path
from tests.server.fleet import PASSWORD, Accounts

OWN = "http://testserver"


def _admin_cookie(client: TestClient, accounts: Accounts) -> int:
    """Log the client in as an admin (cookie) and return a truck id to act on."""
    accounts.user(Role.ADMIN, "ada")
    accounts.truck("plow-1")
    r = client.post(
        "/api/v1/auth/login",
        json={"username": "ada", "password": PASSWORD},
        headers={"Origin": OWN},
    )
    assert r.status_code == 200, r.text
    return accounts.truck_ids["plow-1"]


@pytest.mark.parametrize(
    "headers",
    [
        {"Origin": "http://testserver:8081"},  # a page on another port of the same host
        {"Origin": "http://evil.example"},
        {"Origin": "null"},  # sandboxed frame, data: URL
        {"Referer": "http://testserver:9000/attack.html"},
        {"Sec-Fetch-Site": "same-site", "Origin": OWN},  # browsers' own verdict wins
        {"Sec-Fetch-Site": "cross-site"},
    ],
    ids=["other-port", "other-host", "null", "referer-other-port", "same-site", "cross-site"],
)
def test_cookie_state_change_from_another_origin_is_refused(
    client: TestClient, accounts: Accounts, headers: dict[str, str]
) -> None:
    truck_id = _admin_cookie(client, accounts)
    token_before = accounts.truck_tokens["plow-1"]
    r = client.post(f"/api/v1/trucks/{truck_id}/token", headers=headers)
    assert r.status_code == 403, r.text
    assert r.headers["content-type"].startswith("application/problem+json")
    assert "cross-origin" in r.json()["detail"]
    # nothing changed: the old truck token still uploads-authenticates
    me = client.get("/api/v1/auth/me", headers={"Authorization": f"Bearer {token_before}"})
    assert me.status_code == 200 and me.json()["role"] == "truck"


def test_cookie_state_change_from_our_own_pages_works(
    client: TestClient, accounts: Accounts
) -> None:
    truck_id = _admin_cookie(client, accounts)
    for headers in (
        {"Origin": OWN},
        {"Origin": OWN, "Sec-Fetch-Site": "same-origin"},
        {"Referer": OWN + "/map"},
    ):
        r = client.post(f"/api/v1/trucks/{truck_id}/token", headers=headers)
        assert r.status_code == 200, (headers, r.text)


def test_log_in_from_another_origin_is_refused(client: TestClient, accounts: Accounts) -> None:
    """Login CSRF: a cross-site form must not log the browser into the attacker's account."""
    accounts.user(Role.OPERATOR, "mallory")
    r = client.post(
        "/api/v1/auth/login",
        data={"username": "mallory", "password": PASSWORD},
        headers={"Origin": "http://127.0.0.1:8666"},
    )
    assert r.status_code == 403
    assert "set-cookie" not in r.headers


def test_bearer_token_requests_are_exempt(client: TestClient, accounts: Accounts) -> None:
    admin = accounts.headers(Role.ADMIN)
    accounts.truck("plow-1")
    truck_id = accounts.truck_ids["plow-1"]
    r = client.post(
        f"/api/v1/trucks/{truck_id}/token", headers={**admin, "Origin": "http://elsewhere"}
    )
    assert r.status_code == 200


def test_another_authorization_scheme_does_not_exempt_the_cookie(
    client: TestClient, accounts: Accounts
) -> None:
    truck_id = _admin_cookie(client, accounts)
    r = client.post(
        f"/api/v1/trucks/{truck_id}/token",
        headers={"Authorization": "Basic eDp5", "Origin": "http://evil.example"},
    )
    assert r.status_code == 403


def test_reads_are_not_refused(client: TestClient, accounts: Accounts) -> None:
    _admin_cookie(client, accounts)
    r = client.get("/api/v1/trucks", headers={"Origin": "http://evil.example"})
    assert r.status_code == 200


def test_security_headers_on_pages_api_and_static(client: TestClient) -> None:
    for path in ("/login", "/health", "/api/v1/auth/me", "/static/js/login.js", "/nope"):
        r = client.get(path)
        assert r.headers["x-content-type-options"] == "nosniff", path
        assert r.headers["x-frame-options"] == "DENY", path
        assert r.headers["referrer-policy"] == "same-origin", path
        csp = r.headers["content-security-policy"]
        assert "frame-ancestors 'none'" in csp, path
        assert "script-src 'self';" in csp and "unsafe-eval" not in csp, path
    refused = client.post("/api/v1/auth/logout", headers={"Origin": "http://evil.example"})
    assert refused.status_code == 403 and refused.headers["x-frame-options"] == "DENY"


def test_folium_pages_get_a_csp_that_allows_only_their_inline_script(client: TestClient) -> None:
    r = client.get("/pages/snapshot.html", follow_redirects=False)
    csp = r.headers["content-security-policy"]
    assert "script-src 'self' 'unsafe-inline'" in csp
    assert "frame-ancestors 'none'" in csp and "connect-src 'self'" in csp


def test_csp_allows_the_configured_tile_server() -> None:
    csp = content_security_policy("/map", "https://tile.example.org/{z}/{x}/{y}.png")
    assert "img-src 'self' data: blob: https://tile.example.org;" in csp
    csp = content_security_policy("/map", "https://{s}.tile.example.org/{z}/{x}/{y}.png")
    assert "img-src 'self' data: blob: https://*.tile.example.org;" in csp


NEXT_VARIANTS = [
    "/%5Cevil.example",
    "/%5C%5Cevil.example",
    "/%09/evil.example",
    "/%0D%0A/evil.example",
    "%2F%2Fevil.example",
    "//evil.example",
    "https://evil.example",
    "https:evil.example",
    "/\\evil.example",
    "javascript:alert(1)",
]


@pytest.mark.parametrize("raw", NEXT_VARIANTS)
def test_login_page_never_offers_a_next_off_the_origin(client: TestClient, raw: str) -> None:
    r = client.get(f"/login?next={raw}", follow_redirects=False)
    assert r.status_code == 303 and r.headers["location"] == "/login"


@pytest.mark.parametrize(
    "target, expected",
    [
        ("/runs/3?x=1#top", "/runs/3?x=1#top"),
        ("/map", "/map"),
        ("/\\evil.example", "/map"),
        ("/\t/evil.example", "/map"),
        ("/\r\n/evil.example", "/map"),
        ("//evil.example", "/map"),
        ("https://evil.example/", "/map"),
        ("map", "/map"),
        (None, "/map"),
    ],
)
def test_safe_next_path(target: str | None, expected: str) -> None:
    assert safe_next_path(target) == expected


def test_login_page_keeps_a_same_origin_next(client: TestClient) -> None:
    r = client.get("/login?next=%2Fruns%2F3", follow_redirects=False)
    assert r.status_code == 200
