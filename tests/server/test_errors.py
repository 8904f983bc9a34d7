"""A 500 says only that something went wrong (and logs the details); unknown paths are problems."""

from __future__ import annotations

import logging
import socket

import pytest
from fastapi import FastAPI
from fastapi.testclient import TestClient

from server.settings import Settings


def test_unexpected_error_is_a_bare_500_and_is_logged(
    app: FastAPI, caplog: pytest.LogCaptureFixture
) -> None:
    @app.get("/boom")
    def boom() -> None:
        raise RuntimeError("database password is hunter2")

    with TestClient(app, raise_server_exceptions=False) as client, caplog.at_level(logging.ERROR):
        r = client.get("/boom")
    assert r.status_code == 500
    assert r.json() == {
        "type": "/problems/internal",
        "title": "Internal server error",
        "status": 500,
        "detail": "Something went wrong.",
        "errors": [],
    }
    assert "hunter2" not in r.text
    assert any("hunter2" in (rec.exc_text or str(rec.exc_info)) for rec in caplog.records)


def test_unknown_path_and_method_are_problems(client: TestClient) -> None:
    r = client.get("/api/v1/nope")
    assert r.status_code == 404 and r.headers["content-type"].startswith("application/problem+json")
    r = client.delete("/api/v1/uploads")
    assert r.status_code == 405 and r.json()["status"] == 405


@pytest.mark.parametrize(
    ("method", "path", "allow"),
    [
        ("DELETE", "/api/v1/uploads", "POST"),
        ("DELETE", "/api/v1/routes", "GET, POST"),  # two routes share the path
        ("PUT", "/api/v1/routes/1", "DELETE, GET, PATCH"),
        ("POST", "/api/v1/trucks/1", "GET, PATCH"),
    ],
)
def test_405_names_every_allowed_method(
    client: TestClient, method: str, path: str, allow: str
) -> None:
    r = client.request(method, path)
    assert r.status_code == 405, r.text
    assert r.headers["allow"] == allow
    assert r.json()["type"] == "/problems/method-not-allowed"
    assert allow in r.json()["detail"]


def test_database_outage_is_503_with_retry_after(
    settings: Settings, caplog: pytest.LogCaptureFixture
) -> None:
    from server.app import create_app
    from server.errors import DATABASE_RETRY_AFTER_S

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]  # closed again: nothing listens there
    dead = settings.model_copy(
        update={"database_url": f"postgresql+psycopg://nobody@127.0.0.1:{port}/frictionmap"}
    )
    with TestClient(create_app(dead)) as client, caplog.at_level(logging.ERROR):
        for path in ("/api/v1/trucks", "/api/v1/maps/pieces"):
            r = client.get(path, headers={"Authorization": "Bearer fmt_x"})
            assert r.status_code == 503, r.text
            assert r.headers["retry-after"] == str(DATABASE_RETRY_AFTER_S)
            assert r.json()["type"] == "/problems/database-unavailable"
            assert "127.0.0.1" not in r.text  # details are logged, not answered
    assert any("database unavailable" in rec.getMessage() for rec in caplog.records)
