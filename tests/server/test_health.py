"""/health reports the real database and PostGIS versions."""

from __future__ import annotations

from fastapi.testclient import TestClient

from server.app import create_app
from server.settings import Settings


def test_health_reports_versions(settings: Settings) -> None:
    with TestClient(create_app(settings)) as client:
        body = client.get("/health").json()
    assert body["status"] == "ok"
    assert body["database"].split(".")[0].isdigit()
    assert body["postgis"].startswith("3.")
    assert body["migration"] is not None
