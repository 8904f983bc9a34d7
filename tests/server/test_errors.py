"""A 500 says only that something went wrong (and logs the details); unknown paths are problems."""

from __future__ import annotations

import logging

import pytest
from fastapi import FastAPI
from fastapi.testclient import TestClient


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
