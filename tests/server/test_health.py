"""/health: ok/not ok for anyone; the database, PostGIS and migration versions only for users."""

from __future__ import annotations

from fastapi.testclient import TestClient

from server.app import create_app
from server.models import Role
from server.security import UserTokens
from server.settings import Settings
from tests.server.fleet import Accounts


def test_anonymous_health_says_only_ok(client: TestClient) -> None:
    r = client.get("/health")
    assert r.status_code == 200
    assert r.json() == {"status": "ok"}


def test_signed_in_health_reports_versions(client: TestClient, accounts: Accounts) -> None:
    body = client.get("/health", headers=accounts.headers(Role.SUPERVISOR)).json()
    assert body["status"] == "ok"
    assert body["database"].split(".")[0].isdigit()
    assert body["postgis"].startswith("3.")
    assert body["migration"] is not None
    # a truck token is not a person: it gets the anonymous answer
    assert client.get("/health", headers=accounts.headers(Role.TRUCK)).json() == {"status": "ok"}
    # a stale or forged credential is anonymous here, not a 401 (load balancers send none)
    stale = client.get("/health", headers={"Authorization": "Bearer fmu_forged"})
    assert stale.status_code == 200 and stale.json() == {"status": "ok"}


def test_health_says_not_ok_when_the_database_is_gone(settings: Settings) -> None:
    gone = settings.model_copy(
        update={"database_url": "postgresql+psycopg://nobody@127.0.0.1:9/none"}
    )
    token = UserTokens(settings.secret_key).issue(1, "api", version=0)
    with TestClient(create_app(gone)) as client:
        for headers in ({}, {"Authorization": f"Bearer {token}"}):
            r = client.get("/health", headers=headers)
            assert r.status_code == 503, r.text
            assert r.json() == {"status": "not ok"}
