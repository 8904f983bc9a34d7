"""No known signing key, and sessions that end: log-out, password, role, deactivation, expiry."""

from __future__ import annotations

import stat
from pathlib import Path

import pytest
from fastapi.testclient import TestClient
from itsdangerous import URLSafeTimedSerializer

from server.app import create_app
from server.models import Role
from server.security import (
    API_TOKEN_MAX_AGE_S,
    SESSION_COOKIE,
    SESSION_MAX_AGE_S,
    USER_TOKEN_PREFIX,
    InsecureSecretKeyError,
    UserTokens,
    load_or_create_secret_key,
)
from server.settings import Settings
from tests.server.fleet import PASSWORD, Accounts

ORIGIN = {"Origin": "http://testserver"}


def test_the_published_default_key_signs_nothing() -> None:
    for key in ("change-me-in-production", "change-me", ""):
        with pytest.raises(InsecureSecretKeyError, match="FRICTIONMAP_SECRET_KEY"):
            UserTokens(key)


def test_the_server_refuses_to_start_with_a_published_key(settings: Settings) -> None:
    published = settings.model_copy(update={"secret_key": "change-me-in-production"})
    with pytest.raises(InsecureSecretKeyError, match="FRICTIONMAP_SECRET_KEY"):
        create_app(published)


def test_unset_key_is_generated_private_and_kept(settings: Settings, tmp_path: Path) -> None:
    unset = settings.model_copy(update={"secret_key": "", "data_dir": tmp_path / "data"})
    first = create_app(unset).state.settings.secret_key
    key_file = tmp_path / "data" / "secret_key"
    assert stat.S_IMODE(key_file.stat().st_mode) == 0o600
    assert len(first) >= 40 and first == key_file.read_text().strip()
    assert create_app(unset).state.settings.secret_key == first  # reused on the next start
    other = settings.model_copy(update={"secret_key": "", "data_dir": tmp_path / "other"})
    assert create_app(other).state.settings.secret_key != first  # random per installation


def test_a_generated_key_file_left_readable_is_made_private(tmp_path: Path) -> None:
    key = load_or_create_secret_key(tmp_path)
    (tmp_path / "secret_key").chmod(0o644)
    assert load_or_create_secret_key(tmp_path) == key
    assert stat.S_IMODE((tmp_path / "secret_key").stat().st_mode) == 0o600


def test_tokens_signed_with_the_published_default_are_refused(
    client: TestClient, accounts: Accounts
) -> None:
    """The issue's forgery: a token signed with the old default key must not read users."""
    uid = accounts.user(Role.ADMIN, "ada")
    signer = URLSafeTimedSerializer("change-me-in-production", salt="frictionmap.api")
    token = USER_TOKEN_PREFIX + signer.dumps({"uid": uid, "ver": 0})
    r = client.get("/api/v1/users", headers={"Authorization": f"Bearer {token}"})
    assert r.status_code == 401


def _login(client: TestClient, username: str) -> None:
    r = client.post(
        "/api/v1/auth/login", json={"username": username, "password": PASSWORD}, headers=ORIGIN
    )
    assert r.status_code == 200, r.text


def test_logout_ends_the_cookie_even_when_it_is_replayed(
    client: TestClient, accounts: Accounts
) -> None:
    accounts.user(Role.SUPERVISOR, "sue")
    _login(client, "sue")
    cookie = client.cookies[SESSION_COOKIE]
    bearer = accounts.headers(Role.SUPERVISOR, "sue")
    assert client.get("/api/v1/auth/me").status_code == 200
    assert client.post("/api/v1/auth/logout", headers=ORIGIN).status_code == 204
    client.cookies.set(SESSION_COOKIE, cookie)  # the stolen or saved cookie, replayed
    r = client.get("/api/v1/auth/me")
    assert r.status_code == 401 and "ended" in r.json()["detail"]
    assert client.get("/api/v1/auth/me", headers=bearer).status_code == 401
    client.cookies.clear()
    _login(client, "sue")  # a new log-in works again
    assert client.get("/api/v1/auth/me").status_code == 200


@pytest.mark.parametrize(
    "change",
    [{"password": "a-new-long-password"}, {"role": "operator"}, {"is_active": False}],
    ids=["password", "role", "deactivation"],
)
def test_an_admin_change_ends_the_users_sessions_and_tokens(
    client: TestClient, accounts: Accounts, change: dict[str, object]
) -> None:
    admin = accounts.headers(Role.ADMIN)
    accounts.user(Role.SUPERVISOR, "sue")
    _login(client, "sue")
    bearer = accounts.headers(Role.SUPERVISOR, "sue")
    assert client.get("/api/v1/auth/me", headers=bearer).status_code == 200
    uid = accounts.user_ids["sue"]
    r = client.patch(f"/api/v1/users/{uid}", json=change, headers=admin)
    assert r.status_code == 200, r.text
    assert client.get("/api/v1/auth/me", headers=bearer).status_code == 401
    assert client.get("/api/v1/auth/me").status_code == 401  # the cookie too
    assert client.get("/api/v1/trucks", headers=admin).status_code == 200  # not the admin's


def test_a_change_that_changes_nothing_keeps_sessions(
    client: TestClient, accounts: Accounts
) -> None:
    admin = accounts.headers(Role.ADMIN)
    bearer = accounts.headers(Role.SUPERVISOR, "sue")
    uid = accounts.user_ids["sue"]
    r = client.patch(
        f"/api/v1/users/{uid}", json={"role": "supervisor", "is_active": True}, headers=admin
    )
    assert r.status_code == 200
    assert client.get("/api/v1/auth/me", headers=bearer).status_code == 200


def test_logout_with_a_bearer_token_ends_it(client: TestClient, accounts: Accounts) -> None:
    bearer = accounts.headers(Role.OPERATOR)
    assert client.post("/api/v1/auth/logout", headers=bearer).status_code == 204
    assert client.get("/api/v1/auth/me", headers=bearer).status_code == 401


class Clock:
    def __init__(self) -> None:
        self.now = 1_800_000_000.0

    def __call__(self) -> float:
        return self.now


def test_tokens_expire_after_their_stated_lifetime() -> None:
    clock = Clock()
    tokens = UserTokens("a-test-key-nobody-knows", clock=clock)
    session, api = tokens.issue(7, "session", version=3), tokens.issue(7, "api", version=3)
    clock.now += SESSION_MAX_AGE_S
    claims = tokens.read(session, "session")
    assert claims is not None and (claims.user_id, claims.version) == (7, 3)
    clock.now += 1
    assert tokens.read(session, "session") is None
    assert tokens.read(api, "api") is not None
    clock.now += API_TOKEN_MAX_AGE_S - SESSION_MAX_AGE_S
    assert tokens.read(api, "api") is None
