"""Browser log-in with a session cookie, bearer tokens for API clients, accounts."""

from __future__ import annotations

from fastapi.testclient import TestClient

from server.models import Role
from server.security import SESSION_COOKIE, UserTokens
from tests.server.fleet import PASSWORD, Accounts


def test_login_with_json_sets_a_safe_cookie_and_me_follows_it(
    client: TestClient, accounts: Accounts
) -> None:
    accounts.user(Role.SUPERVISOR, "sue")
    r = client.post("/api/v1/auth/login", json={"username": "sue", "password": PASSWORD})
    assert r.status_code == 200, r.text
    assert r.json()["role"] == "supervisor"
    cookie = r.headers["set-cookie"].lower()
    assert SESSION_COOKIE in cookie and "httponly" in cookie and "samesite=lax" in cookie
    me = client.get("/api/v1/auth/me")
    assert me.status_code == 200 and me.json()["name"] == "sue"
    assert client.get("/api/v1/trucks").status_code == 200
    out = client.post("/api/v1/auth/logout")
    assert out.status_code == 204
    assert client.get("/api/v1/auth/me").status_code == 401


def test_login_with_a_form_and_wrong_passwords(client: TestClient, accounts: Accounts) -> None:
    accounts.user(Role.OPERATOR, "otto")
    r = client.post("/api/v1/auth/login", data={"username": "otto", "password": PASSWORD})
    assert r.status_code == 200 and r.json()["username"] == "otto"
    client.cookies.clear()
    for creds in (
        {"username": "otto", "password": "wrong-one"},
        {"username": "nobody", "password": "x"},
    ):
        r = client.post("/api/v1/auth/login", json=creds)
        assert r.status_code == 401
        assert r.json()["detail"] == "wrong username or password"
        assert "set-cookie" not in r.headers
    r = client.post("/api/v1/auth/login", json={"username": "otto"})
    assert r.status_code == 422 and r.json()["errors"][0]["field"] == "password"
    r = client.post("/api/v1/auth/login", content=b"x", headers={"Content-Type": "text/plain"})
    assert r.status_code == 415


def test_api_token_for_clients_and_forged_or_wrong_purpose_tokens(
    client: TestClient, accounts: Accounts
) -> None:
    accounts.user(Role.ADMIN, "ada")
    r = client.post("/api/v1/auth/token", data={"username": "ada", "password": PASSWORD})
    assert r.status_code == 200
    token = r.json()["access_token"]
    assert token.startswith("fmu_") and r.json()["token_type"] == "bearer"
    me = client.get("/api/v1/auth/me", headers={"Authorization": f"Bearer {token}"})
    assert me.json()["role"] == "admin"
    forged = UserTokens("another-key").issue(accounts.user_ids["ada"], "api", version=0)
    assert (
        client.get("/api/v1/auth/me", headers={"Authorization": f"Bearer {forged}"}).status_code
        == 401
    )
    session_value = UserTokens(accounts.secret_key).issue(
        accounts.user_ids["ada"], "session", version=0
    )
    wrong_use = {"Authorization": f"Bearer {session_value}"}
    assert client.get("/api/v1/auth/me", headers=wrong_use).status_code == 401
    client.cookies.set(SESSION_COOKIE, "garbage")
    assert client.get("/api/v1/auth/me").status_code == 401


def test_deactivated_user_is_locked_out_at_once(client: TestClient, accounts: Accounts) -> None:
    admin = accounts.headers(Role.ADMIN)
    sup = accounts.headers(Role.SUPERVISOR)
    assert client.get("/api/v1/trucks", headers=sup).status_code == 200
    uid = accounts.user_ids["supervisor-user"]
    r = client.patch(f"/api/v1/users/{uid}", json={"is_active": False}, headers=admin)
    assert r.status_code == 200 and r.json()["is_active"] is False
    assert client.get("/api/v1/trucks", headers=sup).status_code == 401
    r = client.post(
        "/api/v1/auth/login", json={"username": "supervisor-user", "password": PASSWORD}
    )
    assert r.status_code == 401


def test_users_admin_create_list_and_last_admin_guard(
    client: TestClient, accounts: Accounts
) -> None:
    admin = accounts.headers(Role.ADMIN)
    r = client.post(
        "/api/v1/users",
        json={"username": "val", "password": "long-enough", "role": "operator"},
        headers=admin,
    )
    assert r.status_code == 201 and r.json()["role"] == "operator" and "password" not in r.text
    dup = client.post(
        "/api/v1/users",
        json={"username": "val", "password": "long-enough", "role": "operator"},
        headers=admin,
    )
    assert dup.status_code == 409
    short = client.post(
        "/api/v1/users",
        json={"username": "w", "password": "short", "role": "operator"},
        headers=admin,
    )
    assert short.status_code == 422 and short.json()["errors"][0]["field"] == "password"
    truck_user = client.post(
        "/api/v1/users",
        json={"username": "t", "password": "long-enough", "role": "truck"},
        headers=admin,
    )
    assert truck_user.status_code == 422
    names = [u["username"] for u in client.get("/api/v1/users", headers=admin).json()]
    assert names == ["admin-user", "val"]
    me = accounts.user_ids["admin-user"]
    r = client.patch(f"/api/v1/users/{me}", json={"role": "supervisor"}, headers=admin)
    assert r.status_code == 409 and "last active admin" in r.json()["detail"]
    r = client.patch("/api/v1/users/99999", json={"is_active": False}, headers=admin)
    assert r.status_code == 404
